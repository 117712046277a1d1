"""Artifact keys: sha256 of the canonical JSON of everything that shapes a stage's output.

Hashed before the run (DVC once hashed after the command and mislinked mid-run edits), from
declared inputs only, so untracked knobs (log level, thread count) never cause reruns.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from lucid_cli.config import flatten, get_path
from lucid_cli.pipeline.registry import Stage


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def stage_inputs(stage: Stage, cfg: dict, upstream_keys: dict[str, str]) -> dict:
    """The exact dictionary that is hashed; stored in the manifest so staleness can be explained."""
    return {
        "stage": stage.name,
        "version": stage.version,
        "config": {path: get_path(cfg, path) for path in stage.config},
        "seed": cfg.get("seed") if stage.seeded else None,
        "depends": {d: upstream_keys[d] for d in stage.depends},
    }


def key_of(inputs: dict) -> str:
    return hashlib.sha256(canonical_json(inputs).encode()).hexdigest()


def explain_change(old: dict, new: dict) -> list[str]:
    """Human-readable reasons why `old` inputs no longer match `new` ones."""
    why: list[str] = []
    if old.get("version") != new.get("version"):
        why.append(f"stage version {old.get('version')} -> {new.get('version')}")
    if old.get("seed") != new.get("seed"):
        why.append(f"seed {old.get('seed')} -> {new.get('seed')}")
    a, b = flatten(old.get("config", {})), flatten(new.get("config", {}))
    for path in sorted(set(a) | set(b)):
        if a.get(path, "<absent>") != b.get(path, "<absent>"):
            why.append(f"{path}: {a.get(path, '<absent>')!r} -> {b.get(path, '<absent>')!r}")
    for dep in sorted(set(old.get("depends", {})) | set(new.get("depends", {}))):
        ko, kn = old.get("depends", {}).get(dep), new.get("depends", {}).get(dep)
        if ko != kn:
            why.append(f"upstream {dep} {str(ko)[:8]} -> {str(kn)[:8]}")
    return why
