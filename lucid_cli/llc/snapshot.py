"""Shipped LLC checkpoints: a long curriculum-stage run, carried between machines through git.

LLC training takes hours to days here, longer than one working stint, and the store is not in
git. `save` copies a stage's newest checkpoint (the finished artifact's policy.pt, else the
newest resume point in its work dir) to `<dest>/<stage>-<profile>.pt` beside a provenance JSON
(artifact key, the key's inputs, samples, iterations, last metrics, code commit, machine).
`restore` puts such a file back as the resume point of the same key, so `lucid run` goes on
where the last stint stopped (optimiser state and history included); a file made under other
inputs is refused with the difference named. The same file serves `llc.init_from`, which
starts a new run (another profile, e.g. demo) from its weights.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from pathlib import Path

import torch

from lucid_cli.errors import LucidError
from lucid_cli.llc.train import STAGE_KEYS, checkpoints
from lucid_cli.pipeline.keys import explain_change
from lucid_cli.pipeline.store import sha256_file
from lucid_cli.versions import versions


def paths(dest: Path, stage: str, profile: str) -> tuple[Path, Path]:
    """(<dest>/<stage>-<profile>.pt, its provenance .json)."""
    base = Path(dest) / f"{stage}-{profile}"
    return base.with_suffix(".pt"), base.with_suffix(".json")


def stage_of(src: Path) -> str:
    """The stage a saved checkpoint belongs to, from its provenance file."""
    meta = Path(src).with_suffix(".json")
    try:
        return json.loads(meta.read_text())["stage"]
    except (OSError, ValueError, KeyError):
        raise LucidError(f"restore: no readable provenance {meta} beside {src}; `lucid checkpoint save` writes both") from None


def _newest(engine, stage: str) -> tuple[Path, bool]:
    key = engine.keys[stage]
    if engine.store.has(stage, key):
        return engine.store.load(stage, key).file("policy.pt"), True
    kept = checkpoints(engine.store.work_dir(stage, key))
    if not kept:
        raise LucidError(f"{stage}: no checkpoint for key {key[:12]} in {engine.store.root}; "
                         f"run `lucid run --stage {stage}` first (it checkpoints every llc.ppo.save_interval iterations)")
    return kept[-1][1], False


def save(engine, stage: str, dest: Path, commit: str) -> dict:
    """Copy the newest checkpoint of `stage` under the engine's config to dest; returns the provenance."""
    if stage not in STAGE_KEYS:
        raise LucidError(f"snapshot: {stage!r} is not an LLC curriculum stage; use one of {sorted(STAGE_KEYS)}")
    src, finished = _newest(engine, stage)
    ckpt = torch.load(src, weights_only=False, map_location="cpu")
    history = ckpt.get("infos", {}).get("history", [])
    pt, meta = paths(dest, stage, engine.profile)
    pt.parent.mkdir(parents=True, exist_ok=True)
    tmp = pt.with_suffix(".pt.tmp")
    # the exact-resume state (env rows, AMP replay: ~100 MB on the cpu profile) stays in the
    # store; a shipped file carries weights, optimisers and history, and resumes from fresh resets
    ckpt.pop("resume", None)
    torch.save(ckpt, tmp)
    tmp.replace(pt)
    last = history[-1] if history else {}
    provenance = {
        "stage": stage,
        "profile": engine.profile,
        "key": engine.keys[stage],
        "inputs": engine.inputs[stage],
        "finished": finished,
        "iterations": int(ckpt["iter"]) + 1,
        "samples": last.get("samples"),
        "train_wall_s": round(sum(r.get("collect_s", 0.0) + r.get("learn_s", 0.0) for r in history), 1),
        "last": {k: last.get(k) for k in ("task_reward", "style_reward", "fall_rate", "skill_success",
                                          "disc_acc_demo", "disc_acc_policy")},
        "sha256": sha256_file(pt),
        "code_commit": commit,
        "saved": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "host": {"machine": platform.machine(), "python": platform.python_version(), "cpus": os.cpu_count()},
        "versions": versions(),
    }
    meta.write_text(json.dumps(provenance, indent=1) + "\n")
    return provenance


def restore(engine, stage: str, src: Path) -> Path:
    """Install a saved checkpoint as the resume point of `stage`'s current key; returns its path."""
    src = Path(src)
    meta = src.with_suffix(".json")
    if not src.is_file() or not meta.is_file():
        raise LucidError(f"restore: {src} (and its {meta.name}) not found; `lucid checkpoint save` makes both")
    provenance = json.loads(meta.read_text())
    if provenance.get("sha256") != sha256_file(src):
        raise LucidError(f"restore: {src} does not match the sha256 in {meta.name}; the file is damaged or was edited")
    key = engine.keys[stage]
    if provenance.get("key") != key:
        why = explain_change(provenance.get("inputs", {}), engine.inputs[stage]) or ["inputs differ"]
        raise LucidError(f"restore: {src.name} was trained under other inputs than {stage} {key[:12]} "
                         f"({'; '.join(why[:3])}); use the same profile and --set values, or start from it with llc.init_from")
    it = provenance["iterations"] - 1
    work = engine.store.work_dir(stage, key)
    newer = [i for i, _ in checkpoints(work) if i > it]
    if newer:  # resume takes the newest checkpoint, so this one would be ignored
        raise LucidError(f"restore: {work} already holds iteration {max(newer)}, newer than {src.name}'s {it}; "
                         "`lucid run` resumes from that one (delete it to go back)")
    work.mkdir(parents=True, exist_ok=True)
    target = work / f"model_{it}.pt"
    shutil.copyfile(src, target)
    return target
