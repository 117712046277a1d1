"""The `lucid` command line: run the DAG, inspect and verify the store, benchmark."""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.table import Table

from lucid_cli.config.choices import BACKENDS
from lucid_cli.errors import ArtifactError, LucidError

app = typer.Typer(no_args_is_help=True, help="LUCID on MuJoCo: hierarchical model-based RL for humanoid loco-manipulation.")
bench_app = typer.Typer(no_args_is_help=True, help="Throughput benchmarks, printed as ratios measured in one run.")
app.add_typer(bench_app, name="bench")
checkpoint_app = typer.Typer(no_args_is_help=True, help="Carry an LLC stage's training between machines (pretrained/).")
app.add_typer(checkpoint_app, name="checkpoint")
console = Console()
err_console = Console(stderr=True)

STATE_STYLE = {"cached": "green", "stale": "yellow", "missing": "red", "not built": "dim", "corrupt": "bold red"}


def _print_versions(value: bool) -> None:
    if value:
        from lucid_cli.versions import versions

        for name, version in versions().items():
            print(f"{name} {version}")
        raise typer.Exit()


@app.callback()
def _global_options(
    version: bool = typer.Option(False, "--version", callback=_print_versions, is_eager=True,
                                 help="print the versions of lucid and of the libraries that shape results, then exit"),
):
    pass  # the app's help is Typer(help=...); --version acts in its callback


def _store_root() -> Path:
    return Path(os.environ.get("LUCID_STORE", "artifacts"))


def _executor(name: str, address: str | None, quiet: bool = False):
    """The engine that builds the plan: `local` (this process) or `ray` (a task per stage)."""
    from lucid_cli.pipeline.executor import LocalExecutor

    if name == "local":
        if address:
            raise LucidError("--address names a Ray cluster; use it with --executor ray")
        return LocalExecutor()
    if name == "ray":
        from lucid_cli.pipeline.ray_executor import RayExecutor

        return RayExecutor(address, console=None if quiet else console)
    raise LucidError(f"unknown executor {name!r}; choose local or ray")


def _engine(profile: str, overrides: list[str] | None = None, seed: int | None = None, ablations: list[str] | None = None,
            quiet: bool = False, executor=None):
    from lucid_cli.config import load_config
    from lucid_cli.pipeline import Engine, Registry, Store

    cfg = load_config(profile, overrides=overrides, seed=seed, ablations=ablations)
    registry = Registry.discover(os.environ.get("LUCID_STAGES", "stages"))
    return Engine(registry, Store(_store_root()), cfg, executor=executor, console=Console(quiet=True) if quiet else console)


def _fail(e: LucidError) -> None:
    from rich.markup import escape

    err_console.print(f"[bold red]error:[/] {escape(str(e))}", highlight=False, soft_wrap=True)  # '[ray]' is text
    raise typer.Exit(getattr(e, "exit_code", 2))


def _sigterm_as_interrupt() -> None:
    """SIGTERM (a scheduler, `kill`) ends a build the way Ctrl-C does: one line, work kept."""
    import signal

    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _headline(metrics: dict, n: int = 3) -> str:
    flat = [(k, v) for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in flat[:n])


def _complete_profiles(incomplete: str) -> list[str]:
    from lucid_cli.config import list_profiles

    return [p for p in list_profiles() if p.startswith(incomplete)]


def _complete_ablations(incomplete: str) -> list[str]:
    from lucid_cli.config import default_config_dir

    return sorted(p.stem for p in (default_config_dir() / "ablations").glob("*.yaml") if p.stem.startswith(incomplete))


def _complete_stages(incomplete: str) -> list[str]:
    from lucid_cli.pipeline import Registry

    return [s for s in Registry.discover(os.environ.get("LUCID_STAGES", "stages")).order if s.startswith(incomplete)]


ProfileOpt = typer.Option("demo", "--profile", "-p", help="configs/profiles/<name>.yaml", autocompletion=_complete_profiles)
SetOpt = typer.Option(None, "--set", help="override a knob: KEY=VALUE (repeatable)")
SeedOpt = typer.Option(None, "--seed", help="master seed")
AblOpt = typer.Option(None, "--ablation", help="configs/ablations/<name>.yaml overlay (repeatable)", autocompletion=_complete_ablations)
ExecOpt = typer.Option("local", "--executor", help="local (one stage after another, here) or ray (independent stages at once; pip install -e '.\\[ray]')",
                       autocompletion=lambda incomplete: [e for e in ("local", "ray") if e.startswith(incomplete)])
AddressOpt = typer.Option(None, "--address", help="with --executor ray: the cluster's address (default: start a local Ray on this machine)")


@app.command()
def run(
    stage: Optional[str] = typer.Option(None, "--stage", "-s", help="build this stage and whatever upstream is missing or stale", autocompletion=_complete_stages),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    ablation: Optional[List[str]] = AblOpt,
    force: bool = typer.Option(False, "--force", help="rebuild the named stage (every stage without --stage)"),
    executor: str = ExecOpt,
    address: Optional[str] = AddressOpt,
    nproc: Optional[int] = typer.Option(None, "--nproc", min=1, help="data-parallel ranks for the LLC stages (= --set llc.ppo.num_processes=N; part of their keys)"),
    as_json: bool = typer.Option(False, "--json", help="print only a JSON summary: each stage's key and folder"),
):
    """Run the DAG (default: every stage) for a profile."""
    _sigterm_as_interrupt()
    if nproc is not None:
        set_ = [*(set_ or []), f"llc.ppo.num_processes={nproc}"]
    try:
        eng = _engine(profile, set_, seed, ablation, quiet=as_json, executor=_executor(executor, address, quiet=as_json))
        t0 = time.time()
        done = eng.run(stage, force=force)
    except LucidError as e:
        _fail(e)
    wall = time.time() - t0
    if as_json:
        print(json.dumps({"profile": profile, "store": str(_store_root()), "wall_s": round(wall, 3),
                          "stages": [{"name": n, "key": a.key, "path": str(a.path)} for n, a in done.items()]}, indent=2))
        return
    console.print(f"[bold]done[/]: {len(done)} stage(s) in {wall:.1f}s, profile {profile}, store {_store_root()}")


@app.command()
def status(
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    ablation: Optional[List[str]] = AblOpt,
    as_json: bool = typer.Option(False, "--json", help="machine-readable output"),
):
    """The DAG: each stage's key, state (cached / stale / missing / not built), why, metrics."""
    try:
        eng = _engine(profile, set_, seed, ablation, quiet=True)
        rows = eng.status()
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps({"profile": profile, "stages": [r.as_dict() for r in rows]}, indent=2))
        return
    t = Table(title=f"lucid status · profile {profile} · store {_store_root().resolve()}")
    for col in ("stage", "key", "state", "why / metrics", "created", "time"):
        t.add_column(col, overflow="fold")
    for r in rows:
        detail = "; ".join(r.why) if r.state in ("stale", "not built", "corrupt") else _headline(r.metrics)
        wall = f"{r.wall_time_s:.1f}s" if r.wall_time_s is not None else ""
        t.add_row(r.name, r.key[:12], f"[{STATE_STYLE[r.state]}]{r.state}[/]", detail, r.created, wall)
    console.print(t)


@app.command()
def show(
    target: str = typer.Argument(..., help="a stage name (its artifact under this config) or an artifact key prefix"),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    as_json: bool = typer.Option(False, "--json", help="print the manifest as JSON"),
):
    """Print one artifact's manifest and metrics."""
    try:
        eng = _engine(profile, set_, seed, quiet=True)
        art = eng.artifact(target) if target in eng.registry.stages else eng.store.find(target)
    except LucidError as e:
        _fail(e)
    m = art.manifest
    if as_json:
        print(json.dumps(m, indent=2, sort_keys=True))
        return
    console.print(f"[bold]{m['stage']}[/] {m['key']}\n  path {art.path}\n  created {m.get('created')} in {m.get('wall_time_s')}s, git {m.get('git_commit')}, host {m.get('host')}")
    t = Table(title="metrics")
    t.add_column("metric")
    t.add_column("value")
    for k, v in m.get("metrics", {}).items():
        t.add_row(k, json.dumps(v) if not isinstance(v, str) else v)
    console.print(t)
    t = Table(title="files")
    t.add_column("file")
    t.add_column("bytes", justify="right")
    t.add_column("sha256")
    for name, meta in m["files"].items():
        t.add_row(name, str(meta["size"]), meta["sha256"][:16])
    console.print(t)


@app.command()
def verify(as_json: bool = typer.Option(False, "--json", help="print the result as JSON")):
    """Re-hash every artifact in the store and name any corrupt one."""
    from lucid_cli.pipeline import Store
    from lucid_cli.pipeline.store import Artifact

    try:
        store = Store(_store_root())
    except LucidError as e:
        _fail(e)
    corrupt, count = [], 0
    for s in store.stages():
        for d in store.headless(s):
            count += 1
            corrupt.append({"stage": s, "key": d.name, "problems": ["manifest.json is missing"]})
            if not as_json:
                err_console.print(f"[red]corrupt[/] {s}/{d.name[:12]}: manifest.json is missing; `lucid clean` removes it")
        for k in store.keys(s):
            count += 1
            try:
                m = store.read_manifest(s, k)
                problems = Artifact(s, k, store.dir(s, k), m).problems(full=True)
            except ArtifactError:
                problems = ["manifest.json is corrupt"]
            if problems:
                corrupt.append({"stage": s, "key": k, "problems": problems})
                if not as_json:
                    err_console.print(f"[red]corrupt[/] {s}/{k[:12]}: {'; '.join(problems)}; rebuild with `lucid run --stage {s} --force`")
    if as_json:
        print(json.dumps({"artifacts": count, "corrupt": corrupt}, indent=2))
    else:
        console.print(f"verified {count} artifact(s): {count - len(corrupt)} ok, {len(corrupt)} corrupt")
    if corrupt:
        raise typer.Exit(1)


@app.command()
def clean(
    dry_run: bool = typer.Option(False, "--dry-run", help="only list what would be removed, and why"),
    older_than: Optional[float] = typer.Option(None, "--older-than", help="first forget runs (their roots) last used more than DAYS ago"),
    keep_last: Optional[int] = typer.Option(None, "--keep-last", help="first forget every run but the N most recently used"),
    as_json: bool = typer.Option(False, "--json", help="print what was (or would be) removed as JSON"),
):
    """Remove artifacts that no run uses (no profile's latest ref, no recorded run's roots), and
    leftovers of crashed writes. Every `lucid run`/`ablate` records the artifacts it used."""
    from lucid_cli.pipeline import Store

    try:
        store = Store(_store_root())
    except LucidError as e:
        _fail(e)
    if keep_last is not None and keep_last < 0:
        _fail(LucidError(f"--keep-last {keep_last}: give a count of runs >= 0"))
    runs = store.stale_runs(None if older_than is None else older_than * 86400.0, keep_last)
    found = store.garbage(forget=runs)
    if not dry_run:
        store.forget_runs(runs)
        for p, _ in found:
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
    verb = "would remove" if dry_run else "removed"
    if as_json:
        print(json.dumps({"dry_run": dry_run, "forgotten_runs" if not dry_run else "would_forget_runs": runs,
                          "removed" if not dry_run else "would_remove": [{"path": str(p), "why": why} for p, why in found]},
                         indent=2))
        return
    for run in runs:
        console.print(f"{'would forget' if dry_run else 'forgot'} run {run} (outside the retention policy)")
    for p, why in found:
        console.print(f"{verb} {p}: {why}")
    console.print(f"{len(found)} path(s) {'to remove' if dry_run else 'removed'}")


@app.command()
def report(
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    out: Path = typer.Option(Path("report"), "--out", help="folder the report is written to"),
    as_json: bool = typer.Option(False, "--json", help="print only a JSON summary: the files written"),
):
    """Regenerate every paper table and figure from the artifacts (never trains)."""
    from rich.console import Console as _Console

    from lucid_cli.report import report_command

    try:
        files = report_command(profile=profile, out_dir=out, store_root=_store_root(), overrides=set_, seed=seed,
                               console=_Console(quiet=True) if as_json else console)
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps({"profile": profile, "out": str(out.resolve()), "files": sorted(str(p) for p in files)}, indent=2))


@app.command()
def ablate(
    which: str = typer.Argument(..., help="wm | latent", autocompletion=lambda incomplete: [w for w in ("wm", "latent") if w.startswith(incomplete)]),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    executor: str = ExecOpt,
    address: Optional[str] = AddressOpt,
    as_json: bool = typer.Option(False, "--json", help="print only a JSON summary: one row per variant"),
):
    """Paper ablations: `wm` (MF vs WM HLC, sparse and dense) or `latent` (structured vs unstructured)."""
    from rich.console import Console as _Console

    from lucid_cli.evaluation.ablation import ablate_command

    _sigterm_as_interrupt()
    try:
        rows = ablate_command(which, profile=profile, store_root=_store_root(), overrides=set_, seed=seed,
                              console=_Console(quiet=True) if as_json else console,
                              executor=_executor(executor, address, quiet=as_json))
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps({"which": which, "profile": profile, "variants": rows}, indent=2, default=str))


@checkpoint_app.command("save")
def checkpoint_save(
    stage: str = typer.Option("llc_carry", "--stage", "-s", help="LLC curriculum stage"),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    to: Path = typer.Option(Path("pretrained"), "--to", help="folder for <stage>-<profile>.pt and its provenance .json"),
    as_json: bool = typer.Option(False, "--json", help="print the file's path and provenance as JSON"),
):
    """Copy a stage's newest checkpoint (finished or in progress) with its provenance."""
    from lucid_cli.llc import snapshot
    from lucid_cli.pipeline.engine import _git_commit

    try:
        prov = snapshot.save(_engine(profile, set_, seed, quiet=True), stage, to, _git_commit())
        pt, _ = snapshot.paths(to, stage, profile)
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps({"file": str(pt), "provenance": prov}, indent=2, default=str))
    else:
        console.print(f"saved {pt}: {prov['iterations']} iterations, {prov['samples']} samples, key {prov['key'][:12]}")


@checkpoint_app.command("restore")
def checkpoint_restore(
    file: Path = typer.Argument(..., help="a .pt written by `lucid checkpoint save`"),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    as_json: bool = typer.Option(False, "--json", help="print the stage and the resume point as JSON"),
):
    """Make a saved checkpoint the resume point of its stage, so `lucid run` continues it."""
    from lucid_cli.llc import snapshot

    try:
        stage = snapshot.stage_of(file)
        target = snapshot.restore(_engine(profile, set_, seed, quiet=True), stage, file)
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps({"file": str(file), "stage": stage, "resume_point": str(target)}, indent=2))
    else:
        console.print(f"restored {file} as {target}; `lucid run --stage {stage} --profile {profile}` resumes from it")


@checkpoint_app.command("eval")
def checkpoint_eval(
    file: Path = typer.Argument(..., help="a stage checkpoint: pretrained/<stage>-<profile>.pt, a policy.pt or a resume point"),
    stage: str = typer.Option("llc_carry", "--stage", "-s", help="the curriculum stage whose tasks and rewards apply"),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    seeds: int = typer.Option(1, "--seeds", min=1, help="seeds pooled: the first from the tasks' own starts, the others jittered "
                                                    "by evaluate.start_jitter (one seed's 62 episodes are too few to rank checkpoints)"),
    as_json: bool = typer.Option(False, "--json"),
):
    """The oracle driving this LLC on the ID split: per-skill success, falls, SR_k (evaluation episodes)."""
    from lucid_cli.llc.skill_eval import evaluate_seeds
    from lucid_cli.llc.stages import load_training_tasks
    from lucid_cli.llc.train import STAGE_KEYS

    try:
        if stage not in STAGE_KEYS:
            raise LucidError(f"--stage {stage!r}: use one of {sorted(STAGE_KEYS)}")
        eng = _engine(profile, set_, seed, quiet=True)
        objects = int(eng.cfg["llc"][STAGE_KEYS[stage]]["objects_per_episode"])
        tasks = load_training_tasks(eng.artifact("tasks").path, objects)
        res = evaluate_seeds(file, eng.cfg, stage, tasks, seeds, seed=int(eng.cfg.get("seed", 0)))
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps(res, indent=2))
        return
    rows = [{"skill": k, "success": v, "segments": res["skill_segments"][k]} for k, v in res["skill_success"].items()]
    n = res["episodes"]
    _print_bench(f"{file.name}: {n} episodes of the ID tasks ({seeds} seed(s)), {res['horizon_s']} s each", rows, False)
    console.print(f"falls per episode {res['falls_per_episode']}, first episode fell {res['first_fell']} ± {_se(res['first_fell'], n)}, "
                  + ", ".join(f"SR{k} {v} ± {_se(v, n)}" for k, v in res["sr"].items()))
    console.print("per attempt (± one binomial standard error): " + ", ".join(
        f"{k} {v['succeeded']} of {v['attempts']} ({v['share']} ± {_se(v['share'], v['attempts'])}; {v['fell']} fell)"
        for k, v in res["per_attempt"].items()))


def _se(p: float | None, n: int) -> str:
    """One binomial standard error of a share p of n, as text (what a difference must exceed)."""
    return "-" if p is None or n == 0 else f"{(p * (1 - p) / n) ** 0.5:.3f}"


@app.command()
def tb(
    stages: Optional[List[str]] = typer.Argument(None, help="stages whose curves to show (default: every built stage that has some)",
                                                 autocompletion=_complete_stages),
    profile: str = ProfileOpt,
    set_: Optional[List[str]] = SetOpt,
    seed: Optional[int] = SeedOpt,
    port: int = typer.Option(6006, help="TensorBoard's port"),
    dry_run: bool = typer.Option(False, "--print", help="print the TensorBoard command instead of starting it"),
    as_json: bool = typer.Option(False, "--json", help="print the stages' curve folders as JSON instead of starting TensorBoard"),
):
    """Open TensorBoard on the selected stages' artifacts under this config, one run per stage."""
    import subprocess

    try:
        eng = _engine(profile, set_, seed, quiet=True)
        folders = {}
        for name in stages or list(eng.registry.order):
            if name not in eng.registry.stages:
                raise LucidError(f"unknown stage {name!r}; choose one of: {', '.join(eng.registry.order)}")
            try:
                art = eng.artifact(name)
            except ArtifactError:
                if stages:  # named: say how to build it
                    raise
                continue
            if (art.path / "tb").is_dir():
                folders[name] = art.path / "tb"
            elif stages:
                raise LucidError(f"stage {name} wrote no TensorBoard curves (stages that do: llc_*, wm_pretrain, hlc_train)")
        if not folders:
            raise LucidError(f"no built stage of profile {profile} has curves; run `lucid run --profile {profile}` first")
    except LucidError as e:
        _fail(e)
    cmd = [sys.executable, "-m", "tensorboard.main", "--logdir_spec", ",".join(f"{k}:{v}" for k, v in folders.items()),
           "--port", str(port)]
    if as_json:
        print(json.dumps({"profile": profile, "folders": {k: str(v) for k, v in folders.items()}, "command": cmd}, indent=2))
    elif dry_run:
        print(" ".join(cmd))
    else:
        raise typer.Exit(subprocess.call(cmd))


@app.command()
def view(
    target: str = typer.Argument(..., help="a .rrd file, a folder holding some, or a stage name (e.g. motion, evaluate)"),
    profile: str = ProfileOpt,
):
    """Open recordings in the rerun viewer; a stage name opens that stage's artifact."""
    from lucid_cli.recording import open_recording

    try:
        path = Path(target)
        if not path.exists():
            eng = _engine(profile, quiet=True)
            if target in eng.registry.stages:
                path = eng.artifact(target).path
        open_recording(path)
    except LucidError as e:
        _fail(e)


def _print_bench(title: str, rows: list[dict], as_json: bool, payload: dict | None = None) -> None:
    if as_json:
        print(json.dumps(payload if payload is not None else {"results": rows}, indent=2))
        return
    t = Table(title=title)
    cols = list(dict.fromkeys(c for r in rows for c in r))  # rows may carry extra columns
    for col in cols:
        t.add_column(col, justify="right")
    for r in rows:
        t.add_row(*["" if c not in r else f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols])
    console.print(t)


@bench_app.command("pipeline")
def bench_pipeline(
    profile: str = ProfileOpt,
    repeats: int = typer.Option(5, help="timed repetitions"),
    as_json: bool = typer.Option(False, "--json"),
):
    """Engine overhead on the real eleven-stage DAG: `status` and a fully cached `run`."""
    from lucid_cli.bench.pipeline import bench_pipeline as bench

    try:
        res = bench(profile, repeats)
    except LucidError as e:
        _fail(e)
    _print_bench("lucid bench pipeline (engine work only, ms)", res["results"], as_json, res)


@bench_app.command("executor")
def bench_executor(
    which: str = typer.Argument("wm", help="the ablation whose variants are timed: wm | latent"),
    profile: str = typer.Option("smoke", "--profile", "-p", help="configs/profiles/<name>.yaml", autocompletion=_complete_profiles),
    set_: Optional[List[str]] = SetOpt,
    as_json: bool = typer.Option(False, "--json"),
):
    """`lucid ablate` wall time, local executor vs Ray, on the variants' own stages (ratio)."""
    from lucid_cli.bench.executor import bench_executor as bench

    try:
        res = bench(which, profile, set_)
    except LucidError as e:
        _fail(e)
    _print_bench(f"lucid bench executor · ablate {which} · profile {profile} · {res['cpus']} CPUs", res["results"], as_json, res)


@bench_app.command("sim")
def bench_sim(
    envs: List[int] = typer.Option([16, 64, 256], "--envs", help="env counts (repeatable)"),
    steps: int = typer.Option(200, help="control steps per measurement"),
    backend: str = typer.Option("cpu", "--backend", help="cpu (mujoco.batch) | warp (MuJoCo Warp; a GPU, or slowly the CPU)"),
    as_json: bool = typer.Option(False, "--json"),
):
    """Full env control steps/s vs raw physics on the same model (same backend), as a ratio."""
    from lucid_cli.bench.sim import bench_sim as bench

    try:
        if backend not in BACKENDS:
            raise LucidError(f"--backend {backend!r}: use one of {', '.join(BACKENDS)}")
        res = bench(envs_list=tuple(envs), steps=steps, backend=backend)
    except LucidError as e:
        _fail(e)
    _print_bench("lucid bench sim (control steps/s)", res["results"], as_json, res)


@bench_app.command("train")
def bench_train(
    profile: str = typer.Option("cpu", "--profile", "-p", help="the profile whose LLC sizes are timed"),
    iterations: int = typer.Option(3, help="AMP-PPO iterations to time"),
    nproc: Optional[List[int]] = typer.Option(None, "--nproc", min=1, help="instead: samples/s at these data-parallel rank counts, in one run (repeatable)"),
    as_json: bool = typer.Option(False, "--json"),
):
    """LLC training samples/s, collection and update apart, and the physics/policy/update shares."""
    from lucid_cli.bench.train import bench_processes, bench_train
    from lucid_cli.config import load_config

    try:
        if nproc:
            res = bench_processes(load_config(profile), iterations=iterations, counts=tuple(nproc))
        else:
            res = bench_train(load_config(profile), iterations=iterations)
    except LucidError as e:
        _fail(e)
    _print_bench(f"lucid bench train (profile {profile}{', by rank count' if nproc else ''})", res["results"], as_json, res)


@bench_app.command("wm")
def bench_wm(
    size: List[str] = typer.Option(["cpu", "paper"], "--size", help="profiles whose WM sizes are timed (repeatable)"),
    updates: int = typer.Option(30, help="timed updates per size"),
    as_json: bool = typer.Option(False, "--json"),
):
    """World-model updates/s at the given profiles' sizes."""
    from lucid_cli.bench.wm import bench_wm as bench

    try:
        res = bench(sizes=tuple(size), updates=updates)
    except LucidError as e:
        _fail(e)
    _print_bench("lucid bench wm", res["results"], as_json, res)


@bench_app.command("hlc")
def bench_hlc(
    size: List[str] = typer.Option(["cpu", "paper"], "--size", help="profiles whose HLC sizes are timed (repeatable)"),
    iters: int = typer.Option(5, help="timed imagination updates per size"),
    real: bool = typer.Option(True, "--real/--no-real", help="also time real macro steps through a frozen LLC"),
    as_json: bool = typer.Option(False, "--json"),
):
    """Imagined transitions/s, and real macro transitions/s through the frozen LLC."""
    from lucid_cli.bench.hlc import bench_hlc as bench

    try:
        res = bench(sizes=tuple(size), iters=iters, real=real)
    except LucidError as e:
        _fail(e)
    if as_json:
        print(json.dumps(res, indent=2))
        return
    _print_bench("lucid bench hlc: imagination", res["imagined"], False)
    if res.get("real"):
        _print_bench("lucid bench hlc: real macro steps through the frozen LLC", res["real"], False)


def main() -> None:  # pragma: no cover - console entry point
    try:
        app()
    except LucidError as e:
        err_console.print(f"[bold red]error:[/] {e}")
        sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
