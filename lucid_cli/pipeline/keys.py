"""Artifact keys: sha256 of the canonical JSON of everything that shapes a stage's output.

Hashed before the run (DVC once hashed after the command and mislinked mid-run edits), from
declared inputs only, so untracked knobs (log level, thread count) never cause reruns.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from lucid_cli.config import flatten, get_path
from lucid_cli.errors import ConfigError
from lucid_cli.pipeline.registry import Stage
from lucid_cli.pipeline.store import sha256_file


_CHECKOUT = Path(__file__).resolve().parents[2]  # lucid_cli/pipeline/keys.py in a checkout


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def stage_inputs(stage: Stage, cfg: dict, upstream_keys: dict[str, str]) -> dict:
    """The exact dictionary that is hashed; stored in the manifest so staleness can be explained."""
    inputs = {
        "stage": stage.name,
        "version": stage.version,
        "config": {path: get_path(cfg, path) for path in stage.config},
        "seed": cfg.get("seed") if stage.seeded else None,
        "depends": {d: upstream_keys[d] for d in stage.depends},
    }
    # torch's intra-op thread count changes float reduction order, hence learned weights: it is an
    # input (mujoco.batch's `run.threads` is bit-identical at any count and is not)
    inputs["torch_threads"] = (cfg.get("run") or {}).get("torch_threads")
    if stage.files:  # only stages that name files carry the field, so other keys are unchanged
        inputs["files"] = {path: file_digest(path, get_path(cfg, path)) for path in stage.files}
    return inputs


def resolve_file(value: str) -> Path | None:
    """A file-valued knob as a path: None for "none"/"". Relative paths start at the checkout
    root (the folder holding configs/), so a config names the same file from any folder; an
    installed package, which has no checkout, starts them at the current folder."""
    if value in (None, "", "none"):
        return None
    path = Path(value).expanduser()
    if path.is_absolute():
        return path
    return (_CHECKOUT if (_CHECKOUT / "configs").is_dir() else Path.cwd()) / path


def require_file(knob: str, value: str, fix: str | None = None) -> Path | None:
    """resolve_file, refusing a path that names no file (the stage that reads it calls this)."""
    path = resolve_file(value)
    if path is not None and not path.is_file():
        raise ConfigError(f"{knob}: file {path} not found; {fix or f'fix the path or set {knob}=none'}")
    return path


def source_path(entry: str) -> str | None:
    """The file part of a list entry such as motion.sources': "path" or "skill:path"; None for a
    keyword entry (no "/" and no extension, e.g. "procedural")."""
    head, sep, rest = entry.partition(":")
    path = rest if sep and head.isidentifier() else entry
    return path if ("/" in path or Path(path).suffix) else None


def file_digest(knob: str, value):
    """sha256 of the file a knob names (None when it names none); for a list knob, {entry:
    digest} over its file entries (source_path). A missing file hashes as "missing:<path>":
    `status` still shows the DAG, and the stage refuses to run (require_file)."""
    if isinstance(value, list):
        return {e: file_digest(knob, source_path(e)) for e in value if source_path(e) is not None}
    path = resolve_file(value)
    if path is None:
        return None
    return sha256_file(path) if path.is_file() else f"missing:{path}"


def key_of(inputs: dict) -> str:
    return hashlib.sha256(canonical_json(inputs).encode()).hexdigest()


def explain_change(old: dict, new: dict) -> list[str]:
    """Human-readable reasons why `old` inputs no longer match `new` ones."""
    why: list[str] = []
    if old.get("version") != new.get("version"):
        why.append(f"stage version {old.get('version')} -> {new.get('version')}")
    if old.get("seed") != new.get("seed"):
        why.append(f"seed {old.get('seed')} -> {new.get('seed')}")
    if old.get("torch_threads") != new.get("torch_threads"):
        why.append(f"run.torch_threads {old.get('torch_threads')} -> {new.get('torch_threads')}")
    a, b = flatten(old.get("config", {})), flatten(new.get("config", {}))
    for path in sorted(set(a) | set(b)):
        if a.get(path, "<absent>") != b.get(path, "<absent>"):
            why.append(f"{path}: {a.get(path, '<absent>')!r} -> {b.get(path, '<absent>')!r}")
    for knob in sorted(set(old.get("files", {})) | set(new.get("files", {}))):
        fo, fn = old.get("files", {}).get(knob), new.get("files", {}).get(knob)
        if fo != fn:
            why.append(f"{knob} file content {str(fo)[:8]} -> {str(fn)[:8]}")
    for dep in sorted(set(old.get("depends", {})) | set(new.get("depends", {}))):
        ko, kn = old.get("depends", {}).get(dep), new.get("depends", {}).get(dep)
        if ko != kn:
            why.append(f"upstream {dep} {str(ko)[:8]} -> {str(kn)[:8]}")
    return why
