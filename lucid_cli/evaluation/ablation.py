"""`lucid ablate wm|latent`: the paper's ablations as variants of one DAG.

Each variant is the profile plus overlays from configs/ablations/. The engine keys every stage
by its own config sections, so variants share every upstream artifact whose key does not change:
the five `wm` variants share one frozen LLC and prefill buffer (only hlc_train and evaluate
differ); `latent` retrains the LLC chain for the unstructured interface.
"""

from __future__ import annotations

import json
from typing import Callable

from rich.console import Console
from rich.table import Table as RichTable

# every variant that is not the main config: its evaluate plays its own HLC only (the row reads
# nothing else; the main evaluate holds the baselines), a third of the episodes
OWN_HLC_ONLY = "variant_methods"

# variant name -> ablation overlays (configs/ablations/<name>.yaml), in the paper's row order.
# wm_sparse and structured are the main DAG's config: they reuse its evaluate artifact.
VARIANTS: dict[str, dict[str, list[str]]] = {
    "wm": {  # paper Table 2
        "mf_sparse": ["mf_sparse", OWN_HLC_ONLY],
        "mf_dense": ["mf_dense", OWN_HLC_ONLY],
        "wm_sparse": ["wm_sparse"],
        "wm_dense": ["wm_dense", OWN_HLC_ONLY],
        "mf_sparse_budget": ["mf_sparse_budget", OWN_HLC_ONLY],  # ours: MF at LUCID's real-sample budget
    },
    "latent": {  # paper Table 3 (structured is the default interface)
        "structured": [],
        "unstructured": ["unstructured", OWN_HLC_ONLY],
    },
}
SUMMARY = (("id", "SR1"), ("id", "SR2"), ("ood", "SR1"), ("ood", "SR2"), ("id", "APE"), ("ood", "APE"))


def summary_row(variant: str, overlays: list[str], key: str, results: dict) -> dict:
    """One row: the variant's HLC ("lucid" method) on ID and OOD, (mean, std) per metric."""
    hlc = results["methods"]["lucid"]
    row = {"variant": variant, "overlays": list(overlays), "evaluate_key": key, "hlc_algo": results.get("hlc_algo")}
    for split, metric in SUMMARY:
        v = (hlc.get(split) or {}).get(metric)
        row[f"{split}.{metric}"] = None if v is None else (v["mean"], v["std"])
    return row


def run_ablation(which: str, profile: str, engine_factory: Callable, console: Console | None = None) -> list[dict]:
    """Build and evaluate every variant of `which` ("wm" | "latent"); return the summary rows.

    `engine_factory(ablations: list[str]) -> Engine` makes the engine of one variant (the CLI
    passes its store, profile, --set and --seed through it). Cached variants do no work.
    """
    from lucid_cli.errors import LucidError

    if which not in VARIANTS:
        raise LucidError(f"unknown ablation {which!r}; choose one of: {', '.join(VARIANTS)}")
    console = console or Console()
    engines = {}
    for variant, overlays in VARIANTS[which].items():
        console.print(f"[bold]ablate {which}[/]: variant {variant} (overlays: {', '.join(overlays) or 'none'})")
        engines[variant] = engine_factory(list(overlays))
    # one plan for all variants: shared upstream keys are built once, and an executor that runs
    # stages at once (Ray) runs the variants' own stages side by side
    steps = [s for eng in engines.values() for s in eng.plan("evaluate")]
    next(iter(engines.values())).executor.build(steps)
    rows = []
    for variant, eng in engines.items():
        art = eng.artifact("evaluate")
        results = json.loads(art.file("results.json").read_text())
        rows.append(summary_row(variant, VARIANTS[which][variant], art.key, results))
    console.print(summary_table(which, profile, rows))
    return rows


def summary_table(which: str, profile: str, rows: list[dict]) -> RichTable:
    t = RichTable(title=f"lucid ablate {which} · profile {profile}")
    t.add_column("variant")
    for split, metric in SUMMARY:
        t.add_column(f"{split.upper()} {metric}", justify="right")
    t.add_column("evaluate key")
    digits = {"SR1": 1, "SR2": 1, "APE": 2}
    for r in rows:
        cells = []
        for split, metric in SUMMARY:
            v = r[f"{split}.{metric}"]
            d = digits[metric]
            cells.append("n/a" if v is None or v[0] is None else (f"{v[0]:.{d}f}" + ("" if v[1] is None else f" ± {v[1]:.{d}f}")))
        t.add_row(r["variant"], *cells, r["evaluate_key"][:12])
    return t


def ablate_command(
    which: str,
    profile: str = "demo",
    store_root=None,
    overrides: list[str] | None = None,
    seed: int | None = None,
    console: Console | None = None,
    executor=None,
) -> list[dict]:
    """`lucid ablate wm|latent`: build every variant in the store ($LUCID_STORE, default
    artifacts/) with the stages of $LUCID_STAGES (default stages), print and return the rows."""
    import os
    from pathlib import Path

    from lucid_cli.config import load_config
    from lucid_cli.pipeline import Engine, Registry, Store

    console = console or Console()
    registry = Registry.discover(os.environ.get("LUCID_STAGES", "stages"))
    store = Store(Path(store_root or os.environ.get("LUCID_STORE", "artifacts")))

    def factory(ablations: list[str]):
        cfg = load_config(profile, overrides=overrides, ablations=ablations, seed=seed)
        return Engine(registry, store, cfg, executor=executor, console=console)

    return run_ablation(which, profile, factory, console=console)
