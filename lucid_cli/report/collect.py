"""Find the artifacts a report needs in the store, without building anything.

Each report role (see build.ROLES) is one stage under one config: the profile, plus the
ablation overlays of that variant. Its key comes from the engine exactly as `lucid run` would
compute it, so a report names the very artifacts a run made (or the command that makes them).
"""

from __future__ import annotations

import os
from pathlib import Path

from rich.console import Console

from lucid_cli.evaluation.ablation import VARIANTS
from lucid_cli.report.build import build_report, default_command


def role_overlays() -> dict[str, tuple[str, list[str]]]:
    """role -> (stage, ablation overlays)."""
    roles = {"evaluate": ("evaluate", []), "wm_pretrain": ("wm_pretrain", []), "llc_chain": ("llc_chain", [])}
    for which, variants in VARIANTS.items():
        for name, overlays in variants.items():
            roles[f"{which}/{name}"] = ("evaluate", list(overlays))
    return roles


def collect_inputs(
    profile: str,
    store_root: Path | str,
    overrides: list[str] | None = None,
    seed: int | None = None,
    stages: str = "stages",
    config_dir: Path | None = None,
) -> dict:
    """The `inputs` dict of build_report for this profile: every role's key, and its path when
    the store holds it (a corrupt artifact raises ArtifactError naming the fix)."""
    from lucid_cli.config import load_config
    from lucid_cli.pipeline import Engine, Registry, Store

    registry = Registry.discover(stages)
    store = Store(store_root)
    quiet = Console(quiet=True)
    artifacts = {}
    for role, (stage, overlays) in role_overlays().items():
        cfg = load_config(profile, overrides=overrides, ablations=overlays, seed=seed, config_dir=config_dir)
        eng = Engine(registry, store, cfg, console=quiet)
        key = eng.keys.get(stage, "")  # a registry without the stage: always missing
        path = str(store.load(stage, key).path) if key and store.has(stage, key) else None
        artifacts[role] = {"stage": stage, "key": key, "path": path, "ablations": overlays,
                           "command": default_command(role, profile)}
    main = load_config(profile, overrides=overrides, seed=seed, config_dir=config_dir)
    return {"profile": profile, "artifacts": artifacts, "filmstrip_frames": int(main.get("report", {}).get("filmstrip_frames", 6))}


def report_command(
    profile: str = "demo",
    out_dir: Path | str = "report",
    store_root: Path | str | None = None,
    overrides: list[str] | None = None,
    seed: int | None = None,
    console: Console | None = None,
) -> list[Path]:
    """`lucid report`: collect this profile's artifacts and write the report; never trains."""
    root = store_root or os.environ.get("LUCID_STORE", "artifacts")
    stages = os.environ.get("LUCID_STAGES", "stages")
    inputs = collect_inputs(profile, root, overrides=overrides, seed=seed, stages=stages)
    console = console or Console()
    files = build_report(inputs, Path(out_dir), console=console)
    console.print(f"[bold green]report[/] written to {Path(out_dir).resolve()}/README.md")
    return files


def inputs_from_artifacts(profile: str, artifacts: dict, filmstrip_frames: int = 6) -> dict:
    """The `inputs` of build_report for the report stage: only its own upstream artifacts
    (evaluate, wm_pretrain, llc_chain), each also filling the ablation role its config is (so a default
    run fills wm/<algo>_<reward> and latent/<kind>); the other variants are listed as missing."""
    refs: dict[str, dict] = {}
    for name, art in artifacts.items():
        refs[name] = {"stage": art.stage, "key": art.key, "path": str(art.path), "ablations": []}
    ev = artifacts.get("evaluate")
    if ev is not None and "results.json" in ev.manifest.get("files", {}):
        import json

        res = json.loads(ev.file("results.json").read_text())
        algo, reward, kind = res.get("hlc_algo"), res.get("macro_reward"), res.get("latent_kind")
        if algo and reward:
            refs[f"wm/{algo}_{reward}"] = dict(refs["evaluate"])
        if kind and algo == "wm":
            refs[f"latent/{kind}"] = dict(refs["evaluate"])
    return {"profile": profile, "artifacts": refs, "filmstrip_frames": int(filmstrip_frames)}
