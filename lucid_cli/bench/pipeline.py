"""Engine overhead on the real DAG: building the plan and status, and a fully cached run.

Only the engine is timed. To time a cached run before every stage body exists, the benchmark
fills a throw-away store (a temp folder) with one small artifact per stage under that stage's
real key; nothing is written to the user's store.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from rich.console import Console

from lucid_cli.config import load_config
from lucid_cli.pipeline import Engine, Registry, Store


HASH_MB = 64  # MiB re-hashed to time input verification (the demo's inputs are a few MB per stage)


def _best_ms(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def bench_pipeline(profile: str = "demo", repeats: int = 5) -> dict:
    cfg = load_config(profile)
    registry = Registry.discover(os.environ.get("LUCID_STAGES", "stages"))
    quiet = Console(quiet=True)
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(Path(tmp))
        eng = Engine(registry, store, cfg, console=quiet)
        for name in registry.order:
            d = store.new_tmp(name)
            (d / "payload.bin").write_bytes(os.urandom(1 << 16))
            store.commit(d, name, eng.keys[name], {"key": eng.keys[name], "stage": name, "inputs": eng.inputs[name], "metrics": {}})
        status_ms = _best_ms(lambda: Engine(registry, store, cfg, console=quiet).status(), repeats)
        cached_ms = _best_ms(lambda: Engine(registry, store, cfg, console=quiet).run(), repeats)
        # what a build pays before its body runs: re-hashing the files it will read
        d = store.new_tmp("rehash")
        (d / "payload.bin").write_bytes(os.urandom(HASH_MB << 20))
        art = store.commit(d, "rehash", "0" * 64, {"key": "0" * 64, "stage": "rehash", "inputs": {}, "metrics": {}})
        rehash_ms = _best_ms(lambda: art.problems(full=True), repeats)
    return {
        "profile": profile,
        "stages": len(registry.order),
        "results": [
            {"operation": "status", "stages": len(registry.order), "best_ms": status_ms},
            {"operation": "cached run", "stages": len(registry.order), "best_ms": cached_ms},
            {"operation": f"input re-hash before a build ({HASH_MB} MiB)", "stages": 1, "best_ms": rehash_ms,
             "mb_per_s": HASH_MB / (rehash_ms / 1e3)},
        ],
    }
