"""Build the motion library from the `motion` config section (what the `motion` stage runs)."""

from __future__ import annotations

from typing import Callable

from lucid_cli.errors import ConfigError, LucidError
from lucid_cli.motion.clip import SKILLS, Clip
from lucid_cli.motion.library import MotionLibrary
from lucid_cli.motion.loaders import deepmimic_path, load_clip
from lucid_cli.motion.procedural import skill_clips
from lucid_cli.motion.quality import clip_quality
from lucid_cli.pipeline.keys import require_file


def _sources(cfg: dict) -> list[tuple[str, Callable[[], list[Clip]]]]:
    """(label, loader) per configured source; a loader returns clips or raises LucidError."""
    fps = float(cfg["fps"])
    out = []
    for src in cfg["sources"]:
        if src == "procedural":
            for skill in SKILLS:
                out.append((f"procedural:{skill}", lambda s=skill: skill_clips(
                    s, int(cfg["clips_per_skill"]), fps, cfg["walk_speeds"], cfg["box_sizes"], cfg["surface_heights"])))
        elif src == "deepmimic":
            for name in cfg["deepmimic_clips"]:
                out.append((f"deepmimic:{name}", lambda n=name: [load_clip(deepmimic_path(n), "locomotion", fps)]))
        else:  # relative to the checkout, as the key hashes it
            skill, path = _file_source(src)
            out.append((src, lambda p=path, s=skill: [load_clip(require_file("motion.sources", p, MISSING_FIX), s, fps)]))
    return out


MISSING_FIX = "fix the path (relative paths start at the checkout) or drop the entry"


def _file_source(src: str) -> tuple[str, str] | None:
    """(skill, path) of a mocap entry: "path" (a locomotion clip) or "skill:path"; None for the
    keywords procedural and deepmimic."""
    if src in ("procedural", "deepmimic"):
        return None
    head, sep, rest = src.partition(":")
    return (head, rest) if sep and head in SKILLS else ("locomotion", src)


def check_sources_exist(cfg: dict) -> None:
    """A named mocap file that is absent is a config error, even with skip_bad (which covers
    files that exist but cannot be read as clips)."""
    for src in cfg["sources"]:
        if (entry := _file_source(src)) is not None:
            require_file("motion.sources", entry[1], MISSING_FIX)


def build_library(cfg: dict, control_dt: float | None = None, progress=None) -> tuple[MotionLibrary, list[dict]]:
    """All clips of the configured sources with their quality metrics, and the skipped ones.

    cfg is the `motion` section; control_dt (s), when given, must match 1 / fps so AMP demo
    windows step like the env. `progress(n, info)` is called per source."""
    fps = float(cfg["fps"])
    if fps <= 0:
        raise ConfigError(f"motion.fps = {fps}: the frame rate must be positive")
    if control_dt is not None and abs(control_dt * fps - 1.0) > 1e-6:
        raise ConfigError(f"motion.fps = {fps} but the LLC steps every {control_dt:.6f} s; set motion.fps to "
                          f"{1.0 / control_dt:g} so demo windows match the env's")
    if not cfg["sources"]:
        raise ConfigError("motion.sources is empty: list procedural, deepmimic or mocap file paths")
    check_sources_exist(cfg)
    clips: list[Clip] = []
    skipped: list[dict] = []
    for label, loader in _sources(cfg):
        try:
            got = loader()
        except LucidError as e:
            if not cfg["skip_bad"]:
                raise
            skipped.append({"source": label, "error": str(e)})
            got = []
        clips.extend(got)
        if progress is not None:
            progress(1, label)
    if not clips:
        raise ConfigError("no motion clip loaded (all sources failed: " + "; ".join(s["error"] for s in skipped) + ")")
    quality = [clip_quality(c) for c in clips]
    return MotionLibrary(clips, quality=quality), skipped


def count_sources(cfg: dict) -> int:
    return len(_sources(cfg))
