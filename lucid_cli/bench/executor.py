"""`lucid bench executor`: `lucid ablate` wall time with the local executor and with Ray, in one run.

The variants' shared upstream (tasks, motion, the LLC, prefill, ...) is built once, locally, in a
throw-away store; the store is copied, and the rest of the ablation (each variant's own stages)
is timed on one copy with the local executor and on the other with `RayExecutor`, whose local
instance is started before the clock starts. Both must produce the same artifact keys.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

from rich.console import Console

from lucid_cli.config import load_config
from lucid_cli.errors import LucidError
from lucid_cli.pipeline import Engine, Registry, Store


def _engines(which: str, profile: str, root: Path, executor, overrides: list[str] | None) -> list[Engine]:
    from lucid_cli.evaluation.ablation import VARIANTS

    if which not in VARIANTS:
        raise LucidError(f"unknown ablation {which!r}; choose one of: {', '.join(VARIANTS)}")
    registry = Registry.discover(os.environ.get("LUCID_STAGES", "stages"))
    quiet = Console(quiet=True)
    return [Engine(registry, Store(root), load_config(profile, overrides=overrides, ablations=list(ov)), executor=executor, console=quiet)
            for ov in VARIANTS[which].values()]


def _steps(engines: list[Engine]):
    return [s for eng in engines for s in eng.plan("evaluate")]


def bench_executor(which: str = "wm", profile: str = "smoke", overrides: list[str] | None = None) -> dict:
    from lucid_cli.pipeline.executor import LocalExecutor
    from lucid_cli.pipeline.ray_executor import RayExecutor

    local, ray_ex = LocalExecutor(), RayExecutor()
    with tempfile.TemporaryDirectory(prefix="lucid-bench-executor-") as tmp:
        shared_root, ray_root = Path(tmp) / "local", Path(tmp) / "ray"
        engines = _engines(which, profile, shared_root, local, overrides)
        plans = [{(s.name, s.key) for s in eng.plan("evaluate")} for eng in engines]
        shared = set.intersection(*plans)
        t0 = time.perf_counter()
        local.build([s for s in _steps(engines[:1]) if (s.name, s.key) in shared])
        shared_s = time.perf_counter() - t0
        shutil.copytree(shared_root, ray_root, symlinks=True)

        t0 = time.perf_counter()
        local_keys = [a.key for a in local.build(_steps(engines))]
        local_s = time.perf_counter() - t0

        ray_ex._connect()  # the instance's start-up is not the executor's work
        ray_engines = _engines(which, profile, ray_root, ray_ex, overrides)
        t0 = time.perf_counter()
        ray_keys = [a.key for a in ray_ex.build(_steps(ray_engines))]
        ray_s = time.perf_counter() - t0
    if local_keys != ray_keys:
        raise LucidError("bench executor: the Ray executor built other keys than the local one")
    own = sorted({name for plan in plans for name, key in plan - shared})
    return {"which": which, "profile": profile, "cpus": os.cpu_count(), "shared_stages_s": round(shared_s, 1),
            "variants": len(engines), "timed_stages": own,
            "results": [{"executor": "local", "wall_s": round(local_s, 1), "ratio_to_local": 1.0},
                        {"executor": "ray", "wall_s": round(ray_s, 1), "ratio_to_local": round(ray_s / local_s, 3)}]}
