"""Executors decide where and when the stages of a plan are built; the engine decides what.

A plan is a list of `Step`s in dependency order, possibly from several engines (the variants of
an ablation share upstream artifacts). The local executor builds them one after another in
this process; `RayExecutor` (pipeline/ray_executor.py) runs every step whose inputs are ready
as a Ray task. Both return one artifact per step, in the plan's order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from lucid_cli.pipeline.engine import Engine
    from lucid_cli.pipeline.store import Artifact


@dataclass(frozen=True)
class Step:
    engine: "Engine"  # whose config, keys and store the step belongs to
    name: str
    key: str
    force: bool = False

    @property
    def depends(self) -> list[tuple[str, str]]:
        """(stage, key) of the artifacts this step reads."""
        return [(d, self.engine.keys[d]) for d in self.engine.registry.get(self.name).depends]


class Executor(Protocol):
    def build(self, steps: list[Step]) -> list["Artifact"]: ...


class LocalExecutor:
    """In this process, in plan order; a key already built earlier in the plan is loaded."""

    def build(self, steps: list[Step]) -> list["Artifact"]:
        built: set[tuple[str, str]] = set()
        out = []
        for s in steps:
            out.append(s.engine.build_stage(s.name, s.force and (s.name, s.key) not in built))
            built.add((s.name, s.key))
        return out
