"""`--executor ray`: every step whose inputs are ready runs as a Ray task, so independent
branches (ablation variants, seeds, evaluation shards) run at once.

The guarantees stay the engine's, because a task runs the engine's own `build_stage` in the
worker: the key is re-hashed there and must equal the driver's, the per-key flock makes one
builder per key across processes, and the artifact lands by the store's atomic rename. The driver
then loads it and records its refs. Several machines need one store on a filesystem they all
mount; `RayExecutor` checks that every node sees the driver's store before it submits anything.
"""

from __future__ import annotations

import os
import platform
import sys
import uuid
from pathlib import Path

from lucid_cli.errors import Interrupted, LucidError, StageError
from lucid_cli.pipeline.executor import Step

CANCEL_WAIT_S = 30.0  # how long cancelled tasks get to remove their temp folders
# the driver's settings a worker must share: store, stage package, config folder, test hooks
FORWARDED_ENV = ("LUCID_", "GIT_PYTHON_REFRESH")


def _ray():
    try:
        import ray
    except ImportError:
        raise LucidError("--executor ray needs Ray: pip install -e '.[ray]' (or use the default local executor)") from None
    return ray


def resources_of(step: Step) -> dict:
    """Ray task options of one stage: `run.ray`'s defaults, then its `stages` entry for it."""
    ray_cfg = dict((step.engine.cfg.get("run", {}) or {}).get("ray") or {})
    per_stage = ray_cfg.pop("stages", None) or {}
    ray_cfg.update(per_stage.get(step.name) or {})
    unknown = set(ray_cfg) - {"num_cpus", "num_gpus", "memory"}
    if unknown:
        raise LucidError(f"run.ray.stages.{step.name}: unknown resource {sorted(unknown)[0]!r}; use num_cpus, num_gpus or memory")
    return {k: v for k, v in ray_cfg.items() if v or k == "num_cpus"}


def build_remote(job: dict) -> dict:
    """The body of one Ray task: the engine's build of one stage, in the worker process."""
    for k, v in job["env"].items():
        os.environ[k] = v
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        # Ray cancels a running task with an interrupt of this thread; a worker that inherited an
        # ignored SIGINT would never see it and finish the stage (seen in full test runs)
        signal.signal(signal.SIGINT, signal.default_int_handler)
    from rich.console import Console

    from lucid_cli.pipeline import Engine, Registry, Store

    run = {**job["cfg"].get("run", {}), "progress": True}  # plain lines, not bars (no terminal here)
    if not run.get("threads"):  # physics threads = the task's CPUs, not every core: tasks run side by side
        run["threads"] = max(1, int(job["num_cpus"]))
    cfg = {**job["cfg"], "run": run}
    # stderr: Ray forwards it to the driver's stderr, so a driver's --json stdout stays parseable
    console = Console(stderr=True, width=120, quiet=job["quiet"])
    engine = Engine(Registry.discover(job["package"]), Store(job["store"]), cfg, console=console, parallel_map=ray_map)
    name, key = job["name"], job["key"]
    if engine.keys[name] != key:
        raise LucidError(f"stage {name}: this worker hashes key {engine.keys[name][:12]}, the driver {key[:12]}; "
                         f"install the same code on every node")
    try:
        art = engine.build_stage(name, job["force"])
    except LucidError as e:  # the engine's one-line message, with where it happened
        raise type(e)(f"{e} [Ray worker pid {os.getpid()} on {platform.node()}]") from None
    return {"key": art.key, "pid": os.getpid()}


def ray_map(fn, items):
    """`fn` over `items` as Ray tasks of one CPU each (a stage body's independent work, such as
    evaluation shards), yielding results in the items' order; the first failure is raised."""
    import ray

    remote = ray.remote(num_cpus=1, max_retries=0)(fn)
    refs = [remote.remote(item) for item in items]
    taken = 0
    try:
        for ref in refs:
            yield ray.get(ref)
            taken += 1
    finally:  # a failure or Ctrl-C: the rest is not needed any more
        cancel_unfinished(ray, refs[taken:])


def cancel_unfinished(ray, refs: list) -> list:
    """Cancel the tasks of `refs` that have not finished; returns those. A cancel that meets a
    task's completion inside Ray can abort the driver (ray 2.61: "Check failed: it !=
    submissible_tasks_.end() Tried to complete task that was not pending", seen in a full test
    run after every shard had returned), so finished tasks are left alone."""
    if not refs:
        return []
    _, running = ray.wait(list(refs), num_returns=len(refs), timeout=0)
    for ref in running:
        ray.cancel(ref, force=False)
    return running


def blind_nodes(root: Path, nodes: list[dict], reads) -> list[str]:
    """The addresses of `nodes` that cannot see the store at `root`: a token is written there and
    `reads(node, path, expected) -> bool` asks each node to read it back; the token is removed."""
    token = Path(root) / f".ray-check-{uuid.uuid4().hex}"
    token.write_text(token.name)
    try:
        return [n["NodeManagerAddress"] for n in nodes if not reads(n, str(token), token.name)]
    finally:
        token.unlink(missing_ok=True)


def _check_shared_store(ray, root: Path) -> None:
    """Refuse a store that some node of the cluster cannot see (a local instance has one node)."""
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    if len(nodes) <= 1:
        return
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    @ray.remote(num_cpus=0)
    def sees(path: str, expect: str) -> bool:
        try:
            return Path(path).read_text() == expect
        except OSError:
            return False

    def reads(node: dict, path: str, expect: str) -> bool:
        pinned = NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)
        return bool(ray.get(sees.options(scheduling_strategy=pinned).remote(path, expect)))

    blind = blind_nodes(root, nodes, reads)
    if blind:
        raise LucidError(f"store {root} is not visible on Ray node(s) {', '.join(blind)}; put LUCID_STORE on a "
                         f"filesystem every node mounts at the same path")


class RayExecutor:
    """Submit ready steps as Ray tasks; without `address`, start a local Ray sized to this machine."""

    def __init__(self, address: str | None = None, console=None):
        self.address = address
        self.console = console
        self._checked: set[Path] = set()

    def _connect(self):
        ray = _ray()
        if not ray.is_initialized():
            opts: dict = {"include_dashboard": False, "configure_logging": False}
            if self.address:
                opts["address"] = self.address
            else:  # a local instance's workers import what the driver imports, from the same paths
                path = os.pathsep.join(os.path.abspath(p) for p in sys.path if p)
                opts["runtime_env"] = {"env_vars": {"PYTHONPATH": path}}
            try:
                ray.init(**opts)
            except ConnectionError as e:
                raise LucidError(f"cannot reach the Ray cluster at {self.address} ({e}); start it with `ray start --head` "
                                 f"or drop --address for a local instance") from None
        return ray

    def _say(self, text: str) -> None:
        if self.console is not None:
            self.console.print(text, highlight=False)

    def build(self, steps: list[Step]) -> list:
        ray = self._connect()
        for root in {s.engine.store.root.resolve() for s in steps} - self._checked:
            _check_shared_store(ray, root)
            self._checked.add(root)
        remote = ray.remote(max_retries=0)(build_remote)
        env = {k: v for k, v in os.environ.items() if k.startswith(FORWARDED_ENV)}
        done: dict[tuple[str, str], object] = {}
        flying: dict = {}  # ObjectRef -> step
        pending = list(steps)
        try:
            while pending or flying:
                for s in list(pending):
                    nk = (s.name, s.key)
                    if any(d not in done for d in s.depends) or nk in {(f.name, f.key) for f in flying.values()}:
                        continue
                    pending.remove(s)
                    if nk in done or (not s.force and s.engine.store.has(*nk)):
                        done[nk] = s.engine.build_stage(s.name)  # cached: load and record, no task
                        continue
                    res = resources_of(s)
                    flying[remote.options(name=f"lucid:{s.name}", **res).remote(self._job(s, env, res))] = s
                    self._say(f"[cyan]→[/] {s.name:<14} {s.key[:12]}  submitted to Ray ({res})")
                if not flying:
                    if pending:  # unreachable for plans from Engine.plan: dependencies come first
                        raise LucidError(f"stage {pending[0].name}: its inputs are not in this plan")
                    break
                ready, _ = ray.wait(list(flying), num_returns=1)
                s = flying.pop(ready[0])
                try:
                    ray.get(ready[0])
                except ray.exceptions.RayTaskError as e:
                    self._cancel(ray, flying)
                    if isinstance(e.cause, LucidError):  # the engine's message, naming stage and worker
                        raise e.cause from None
                    raise StageError(f"stage {s.name} failed in its Ray task: {str(e).splitlines()[-1][:300]}") from None
                except ray.exceptions.RayError as e:  # the worker died (OOM, node lost): no traceback of ours
                    self._cancel(ray, flying)
                    raise StageError(f"stage {s.name} failed: its Ray task was lost ({type(e).__name__}: "
                                     f"{str(e).splitlines()[0][:200]}); finished stages are kept, rerun to retry") from None
                done[(s.name, s.key)] = s.engine.adopt(s.name)  # the worker printed its own "built in" line
        except KeyboardInterrupt:
            names = sorted({f.name for f in flying.values()})
            self._cancel(ray, flying)
            raise Interrupted(f"interrupted; cancelled the Ray tasks of {', '.join(names) or 'no stage'}; "
                              f"finished stages are kept, rerun the same command to resume") from None
        return [done[(s.name, s.key)] for s in steps]

    def _job(self, s: Step, env: dict, res: dict) -> dict:
        """What a worker needs to run the engine's build of step `s` (plain, picklable values)."""
        return {"cfg": s.engine.cfg, "package": s.engine.registry.get(s.name).module.rpartition(".")[0],
                "store": str(s.engine.store.root.resolve()), "name": s.name, "key": s.key, "force": s.force,
                "env": env, "quiet": self.console is None, "num_cpus": res.get("num_cpus", 1)}

    @staticmethod
    def _cancel(ray, flying: dict) -> None:
        """Ctrl-C in each running task (its engine then removes the temp folder and keeps the
        checkpoints); wait a little for them to finish doing so. Ray raises it between bytecodes,
        so a body stuck in one long C call sees it only when that call returns."""
        refs = cancel_unfinished(ray, list(flying))
        if refs:
            ray.wait(refs, num_returns=len(refs), timeout=CANCEL_WAIT_S)
        flying.clear()
