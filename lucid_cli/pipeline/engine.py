"""Resolve the DAG for one config, decide what is cached, stale or missing, and build the rest."""

from __future__ import annotations

import datetime as dt
import json
import math
import platform
import shutil
import subprocess
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console

from lucid_cli import __version__
from lucid_cli.errors import ArtifactError, Interrupted, LucidError, NotBuiltError, StageError
from lucid_cli.pipeline.context import Context, config_view
from lucid_cli.pipeline.executor import Executor, LocalExecutor, Step
from lucid_cli.pipeline.keys import explain_change, key_of, stage_inputs
from lucid_cli.pipeline.registry import Registry
from lucid_cli.pipeline.store import Artifact, Store
from lucid_cli.threads import torch_threads
from lucid_cli.versions import versions


@dataclass
class StageStatus:
    name: str
    key: str
    state: str  # cached | stale | missing | not built | corrupt
    why: list[str] = field(default_factory=list)
    created: str = ""
    wall_time_s: float | None = None
    metrics: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return self.__dict__.copy()


def _git_commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "-uno"], capture_output=True, text=True, timeout=5)
        if sha.returncode != 0:
            return "unknown"
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _finite(obj):
    """JSON-safe metrics: NaN/inf become None so a manifest always parses."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if hasattr(obj, "item"):  # numpy / torch scalars
        return _finite(obj.item())
    return obj


def _disk_full(e: BaseException, where: Path) -> bool:
    """A write that failed for want of space (errno 28, or torch's zip writer: "unexpected pos")."""
    if isinstance(e, OSError) and e.errno == 28:
        return True
    if "unexpected pos" in str(e) or "No space left" in str(e):
        try:
            return shutil.disk_usage(where.parent).free < (64 << 20)
        except OSError:
            return True
    return False


def _resume_hint(work: Path) -> str:
    """What a rerun resumes from: the newest checkpoint file in the stage's work folder."""
    files = [p for p in Path(work).glob("*") if p.is_file() and p.suffix in (".pt", ".npz", ".json")]
    if not files:
        return "no checkpoint was written yet, so a rerun starts this stage again"
    newest = max(files, key=lambda p: p.stat().st_mtime)
    return f"rerun the same command to resume from {newest.name} in {work}"


class Engine:
    def __init__(self, registry: Registry, store: Store, cfg: dict, executor: Executor | None = None, console: Console | None = None,
                 parallel_map=map):
        self.registry = registry
        self.parallel_map = parallel_map  # what stage bodies map independent work with (Context.parallel_map)
        self.store = store
        self.cfg = cfg
        self.profile = cfg.get("profile", "default")
        self.executor = executor or LocalExecutor()
        self.console = console or Console()
        self.inputs: dict[str, dict] = {}
        self.keys: dict[str, str] = {}
        # this run's identity for `clean`: the whole config but the untracked `run` knobs
        self.run_id = key_of({k: v for k, v in cfg.items() if k != "run"})[:16]
        for name in registry.order:  # keys of all stages, hashed before anything runs
            stage = registry.stages[name]
            self.inputs[name] = stage_inputs(stage, cfg, self.keys)
            self.keys[name] = key_of(self.inputs[name])

    def _use(self, name: str, key: str) -> None:
        """This run uses artifact name/key: the profile's latest ref, and a root `clean` keeps."""
        self.store.set_root(self.run_id, name, key)
        self.store.set_ref(self.profile, name, key)

    # -- status --------------------------------------------------------------------------
    def status_of(self, name: str) -> StageStatus:
        stage = self.registry.get(name)
        key = self.keys[name]
        if self.store.has(name, key):
            try:
                m = self.store.load(name, key).manifest  # size check: a damaged artifact is not "cached"
            except ArtifactError as e:
                return StageStatus(name, key, "corrupt", why=[str(e)])
            return StageStatus(name, key, "cached", created=m.get("created", ""), wall_time_s=m.get("wall_time_s"), metrics=m.get("metrics", {}))
        if not stage.built:
            return StageStatus(name, key, "not built", why=[f"arrives with {getattr(stage.run, 'issue', 'a later issue')}"])
        ref = self.store.get_ref(self.profile, name)
        if ref and ref != key and self.store.has(name, ref):
            try:
                old = self.store.read_manifest(name, ref)
            except ArtifactError:
                old = {}
            why = explain_change(old.get("inputs", {}), self.inputs[name]) or ["inputs changed"]
            return StageStatus(name, key, "stale", why=why, created=old.get("created", ""), metrics=old.get("metrics", {}))
        return StageStatus(name, key, "missing")

    def status(self) -> list[StageStatus]:
        return [self.status_of(n) for n in self.registry.order]

    # -- running -------------------------------------------------------------------------
    def plan(self, target: str | None = None, force: bool = False) -> list["Step"]:
        """The stages `run(target, force)` needs, in DAG order; the executor decides where and
        when each is built. `force` rebuilds the target (every stage when no target is named)."""
        names = self.registry.upstream(target) if target else list(self.registry.order)
        forced = set(names) if (force and not target) else ({target} if force else set())
        return [Step(self, n, self.keys[n], n in forced) for n in names]

    def run(self, target: str | None = None, force: bool = False) -> dict[str, Artifact]:
        """Build `target` (default: every stage) and whatever upstream is missing."""
        steps = self.plan(target, force)
        return dict(zip((s.name for s in steps), self.executor.build(steps)))

    def build_stage(self, name: str, force: bool = False) -> Artifact:
        """Load stage `name` if it is cached, else build it under its per-key lock. Its inputs
        must be in the store already: the executor runs stages in dependency order."""
        stage = self.registry.get(name)
        key = self.keys[name]
        if self.store.has(name, key) and not force:
            art = self.adopt(name)
            self.console.print(f"[green]✓[/] {name:<14} {key[:12]}  cached, no work")
            return art
        if not stage.built:
            stage.run(None)  # raises NotBuiltError with the stage's message
        waited = []
        with self.store.lock(name, key, on_wait=lambda: (waited.append(1), self.console.print(f"[yellow]…[/] {name:<14} {key[:12]}  another run is building it; waiting"))):
            if self.store.has(name, key) and (not force or waited):
                art = self.adopt(name)
                self.console.print(f"[green]✓[/] {name:<14} {key[:12]}  built by the other run")
                return art
            return self._build(stage, key)

    def adopt(self, name: str) -> Artifact:
        """The stored artifact of `name` for this run (cached, or just built by another process):
        load it (size check) and record its use."""
        key = self.keys[name]
        art = self.store.load(name, key)
        self._use(name, key)
        return art

    def _build(self, stage, key: str) -> Artifact:
        name = stage.name
        inputs = {d: self.artifact(d) for d in stage.depends}
        for d, art in inputs.items():  # re-hash what the body will read: damage must not spread
            bad = art.problems(full=True)
            if bad:
                raise ArtifactError(f"stage {name} would read {d}/{art.key[:12]}, which is corrupt ({bad[0]}); "
                                    f"rebuild it with `lucid run --stage {d} --force`")
        tmp = self.store.new_tmp(name)
        work = self.store.work_dir(name, key)
        work.mkdir(parents=True, exist_ok=True)
        ctx = Context(
            stage=name, key=key, cfg=config_view(self.cfg, stage.config + stage.files, stage=name), out=tmp, work=work,
            inputs=inputs, profile=self.profile, seed=int(self.cfg.get("seed", 0)), console=self.console,
            parallel_map=self.parallel_map,
        )
        self.console.print(f"[cyan]▶[/] {name:<14} {key[:12]}  building")
        t0 = time.time()
        try:
            with torch_threads(self.cfg.get("run", {}).get("torch_threads")):
                metrics = stage.run(ctx) or {}
        except BaseException as e:
            shutil.rmtree(tmp, ignore_errors=True)
            if isinstance(e, KeyboardInterrupt):
                raise Interrupted(f"interrupted during {name} ({key[:12]}); {_resume_hint(work)}") from None
            if isinstance(e, SystemExit):
                raise
            (work / "last_error.txt").write_text(traceback.format_exc())
            if isinstance(e, NotBuiltError):
                raise
            detail = str(e) if isinstance(e, LucidError) else f"{type(e).__name__}: {e}"
            if _disk_full(e, tmp):
                detail += f" (the disk holding {self.store.root} looks full: free space there, then rerun)"
            raise StageError(
                f"stage {name} failed: {detail} (traceback in {work / 'last_error.txt'}; "
                f"finished stages are kept, rerun to retry)"
            ) from e
        wall = time.time() - t0
        manifest = {
            "key": key,
            "stage": name,
            "version": stage.version,
            "inputs": self.inputs[name],
            "profile": self.profile,
            "metrics": _finite(metrics),
            "wall_time_s": round(wall, 3),
            "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "git_commit": _git_commit(),
            "package_version": __version__,
            "versions": versions(),
            "host": platform.node(),
            "python": platform.python_version(),
        }
        art = self.store.commit(tmp, name, key, manifest)
        shutil.rmtree(work, ignore_errors=True)  # checkpoints are no longer needed
        self._use(name, key)
        self.console.print(f"[green]✓[/] {name:<14} {key[:12]}  built in {wall:.1f}s")
        return art

    def artifact(self, name: str) -> Artifact:
        """The cached artifact of `name` under this config; refuses missing or corrupt ones."""
        key = self.keys[self.registry.get(name).name]
        if not self.store.has(name, key):
            raise ArtifactError(f"stage {name} has no artifact for this config; run `lucid run --stage {name} --profile {self.profile}`")
        return self.store.load(name, key)
