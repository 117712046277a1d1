"""Executors run one stage body. The local one calls it in this process; a cluster executor
(Slurm, Ray) implements the same `execute` and returns the same metrics dictionary."""

from __future__ import annotations

from typing import Protocol


class Executor(Protocol):
    def execute(self, stage, ctx) -> dict: ...


class LocalExecutor:
    def execute(self, stage, ctx) -> dict:
        return stage.run(ctx) or {}
