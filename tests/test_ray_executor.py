"""`--executor ray` on a local Ray instance, on the fixture DAG a -> b -> c: the same keys and
artifacts as the local executor, shared upstream built once, failures and Ctrl-C reported with
the stage, finished work kept."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from lucid_cli.cli import app
from lucid_cli.config import load_config
from lucid_cli.errors import Interrupted, StageError
from lucid_cli.pipeline import Engine, Registry, Store
from lucid_cli.pipeline.store import file_table

ray = pytest.importorskip("ray")  # the dev extra installs it, so CI runs these
from lucid_cli.pipeline.ray_executor import RayExecutor, resources_of  # noqa: E402

runner = CliRunner()


@pytest.fixture(scope="module", autouse=True)
def _one_local_ray():
    """One local instance for the module (it takes seconds to start); the executor starts it."""
    yield
    ray.shutdown()


def _engine(root, overrides=(), executor=None):
    return Engine(Registry.discover("fixture_stages"), Store(root), load_config("test", overrides=list(overrides)),
                  executor=executor, console=Console(quiet=True))


def _contents(store_root, stage: str, key: str) -> dict:
    """An artifact's files and their hashes, less the manifest (it holds times and hosts)."""
    return {k: v for k, v in file_table(Store(store_root).dir(stage, key)).items() if k != "manifest.json"}


def _runs(log) -> list[tuple[str, int]]:
    return [(line.split()[0], int(line.split()[1])) for line in log.read_text().splitlines()] if log.exists() else []


def test_ray_run_builds_the_local_executors_keys_and_artifacts_in_workers(fixture_dag, tmp_path, monkeypatch):
    local_root = tmp_path / "local"
    local = _engine(local_root)
    local.run("c")
    res = runner.invoke(app, ["run", "--stage", "c", "--profile", "test", "--executor", "ray", "--json"])
    assert res.exit_code == 0, res.output
    done = {s["name"]: s["key"] for s in json.loads(res.stdout)["stages"]}
    assert done == {n: local.keys[n] for n in ("a", "b", "c")}
    for name, key in done.items():
        assert _contents(fixture_dag.root, name, key) == _contents(local_root, name, key)
    ray_runs = _runs(tmp_path / "runs.log")[3:]  # after the local executor's three
    assert [n for n, _ in ray_runs] == ["a", "b", "c"]
    assert all(pid != os.getpid() for _, pid in ray_runs), "stages ran in the driver, not in Ray workers"
    # the refs `lucid status` reads were recorded by the driver
    again = runner.invoke(app, ["run", "--stage", "c", "--profile", "test", "--executor", "ray"])
    assert again.exit_code == 0 and again.output.count("cached, no work") == 3
    assert len(_runs(tmp_path / "runs.log")) == 6


def test_variants_in_one_plan_share_their_upstream_artifact(fixture_dag, tmp_path):
    ex = RayExecutor()
    two = _engine(fixture_dag.root, executor=ex), _engine(fixture_dag.root, ["b.scale=3.0"], executor=ex)
    arts = ex.build([s for eng in two for s in eng.plan("c")])
    assert sorted(n for n, _ in _runs(tmp_path / "runs.log")) == ["a", "b", "b", "c", "c"]
    assert [a.key for a in arts] == [eng.keys[n] for eng in two for n in ("a", "b", "c")]
    values = [json.loads(eng.artifact("b").file("scaled.json").read_text())["value"] for eng in two]
    assert values == [2.0, 3.0]


def test_a_failing_stage_is_named_with_its_worker_and_nothing_downstream_runs(fixture_dag, tmp_path):
    eng = _engine(fixture_dag.root, ["a.fail=true"], executor=RayExecutor())
    with pytest.raises(StageError) as err:
        eng.run("c")
    msg = str(err.value)
    assert "stage a failed" in msg and "a.fail is set" in msg and "Ray worker pid" in msg
    assert [n for n, _ in _runs(tmp_path / "runs.log")] == ["a"]
    assert not eng.store.has("a", eng.keys["a"])
    assert (eng.store.work_dir("a", eng.keys["a"]) / "last_error.txt").exists()


def test_ctrl_c_cancels_the_running_task_and_keeps_its_work_folder(fixture_dag, tmp_path, monkeypatch):
    eng = _engine(fixture_dag.root, ["a.sleep=60"], executor=RayExecutor())
    log = tmp_path / "runs.log"
    armed, running, cancelling = threading.Event(), threading.Event(), threading.Event()
    running.set()
    cancel = RayExecutor._cancel

    def noted_cancel(ray, flying):  # on a loaded machine the cancel outlasts the presses' 10 s
        cancelling.set()
        cancel(ray, flying)

    monkeypatch.setattr(RayExecutor, "_cancel", staticmethod(noted_cancel))

    def on_sigint(signum, frame):  # one Ctrl-C per press; none while the executor cancels
        if armed.is_set():
            armed.clear()
            raise KeyboardInterrupt

    def press_ctrl_c_while_a_runs():  # a press Ray's wait loop swallowed is pressed again 10 s later
        deadline = time.time() + 60
        while not _runs(log) and time.time() < deadline:
            time.sleep(0.1)
        while running.is_set() and not cancelling.is_set() and time.time() < deadline + 30:
            armed.set()
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(10.0)

    previous = signal.signal(signal.SIGINT, on_sigint)
    threading.Thread(target=press_ctrl_c_while_a_runs, daemon=True).start()
    t0 = time.time()
    try:
        with pytest.raises(Interrupted, match="cancelled the Ray tasks of a"):
            try:
                eng.run("c")
            finally:
                running.clear()
                armed.clear()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert time.time() - t0 < 50, "the driver waited for the 60 s stage instead of cancelling it"
    assert not eng.store.has("a", eng.keys["a"])
    # the worker removes it on its way out, which Ray may report before it happens: measured in full
    # test runs, up to a minute later. Waiting past the body's 60 s also tells a cancel that never
    # reached the worker, whose body would then have committed its artifact.
    deadline = time.time() + 75
    while list((fixture_dag.root / "a").glob(".tmp-*")) and time.time() < deadline:
        time.sleep(0.5)
    assert not list((fixture_dag.root / "a").glob(".tmp-*")), "the cancelled task left its temp folder"
    assert not eng.store.has("a", eng.keys["a"]), "the cancel never reached the worker: its stage finished"


def test_resources_come_from_run_ray_with_per_stage_overrides(fixture_dag):
    eng = _engine("unused")
    eng.cfg["run"]["ray"] = {"num_cpus": 1, "num_gpus": 0, "memory": 0, "stages": {"b": {"num_cpus": 2, "num_gpus": 1}}}
    a, b, _ = eng.plan("c")
    assert resources_of(a) == {"num_cpus": 1}
    assert resources_of(b) == {"num_cpus": 2, "num_gpus": 1}
    eng.cfg["run"]["ray"]["stages"] = {"b": {"gpus": 1}}
    with pytest.raises(Exception, match="run.ray.stages.b: unknown resource 'gpus'"):
        resources_of(b)


@pytest.mark.parametrize("args, message", [
    (["--executor", "slurm"], "unknown executor 'slurm'; choose local or ray"),
    (["--address", "10.0.0.1:6379"], "--address names a Ray cluster; use it with --executor ray"),
])
def test_a_wrong_executor_choice_is_one_line_and_builds_nothing(fixture_dag, tmp_path, args, message):
    res = runner.invoke(app, ["run", "--stage", "c", "--profile", "test", *args])
    assert res.exit_code == 2 and message in res.output and "Traceback" not in res.output
    assert _runs(tmp_path / "runs.log") == []


def test_evaluation_shards_as_ray_tasks_write_what_one_process_writes(tmp_path):
    from test_evaluation_runner import ChainEvalEnv, _tasks

    from lucid_cli.evaluation.runner import EvalProtocol, FSMPolicy, OraclePolicy, evaluate_methods
    from lucid_cli.pipeline.ray_executor import ray_map

    RayExecutor()._connect()
    proto = EvalProtocol(seeds=(0, 1), threshold=0.3, seconds_per_object=15.0, fsm_dwell=20, k_steps=20, methods=("oracle", "fsm"))
    factories = {"oracle": OraclePolicy, "fsm": lambda env, tasks: FSMPolicy(env, tasks, dwell=20, k_steps=20, lift_threshold=0.1)}
    splits = {"id": _tasks(4), "ood": _tasks(3)}
    pids: dict[str, set] = {"one": set(), "ray": set()}
    results = {}
    for name, mapper in (("one", map), ("ray", ray_map)):
        def spy(fn, items, mapper=mapper, name=name):  # which process played each shard
            for out, pid in mapper(lambda shard: (fn(shard), os.getpid()), items):
                pids[name].add(pid)
                yield out

        results[name] = evaluate_methods(ChainEvalEnv, factories, splits, proto, tmp_path / name, parallel_map=spy)
    assert pids["one"] == {os.getpid()} and os.getpid() not in pids["ray"]
    assert results["one"] == results["ray"]
    for f in ("results.json", "episodes.jsonl", "decisions.mcap"):
        assert (tmp_path / "one" / f).read_bytes() == (tmp_path / "ray" / f).read_bytes(), f


def test_ray_map_cancels_only_what_has_not_finished(monkeypatch):
    """Cancelling a finished task can race its completion inside Ray and abort the driver
    (ray_executor.cancel_unfinished): after every result is in, nothing is cancelled; after a
    failure, only the tasks still running."""
    import ray

    from lucid_cli.pipeline.ray_executor import ray_map

    RayExecutor()._connect()
    cancelled, cancel = [], ray.cancel
    monkeypatch.setattr(ray, "cancel", lambda ref, **kw: cancelled.append(ref))
    assert list(ray_map(lambda x: 2 * x, [1, 2, 3])) == [2, 4, 6]
    assert cancelled == []

    def slow_or_failing(x):
        if x == 0:
            raise ValueError("shard 0 failed")
        time.sleep(30)

    with pytest.raises(Exception, match="shard 0 failed"):
        list(ray_map(slow_or_failing, [0, 1]))
    assert len(cancelled) == 1                   # the sleeping shard, not the failed one
    cancel(cancelled[0])                         # for real: it would hold a worker for 30 s


def test_a_node_that_cannot_read_the_stores_token_is_named(tmp_path):
    from lucid_cli.pipeline.ray_executor import blind_nodes

    seen = []

    def reads(node, path, expected):  # node B mounts another filesystem: it finds no token
        seen.append(Path(path).read_text() == expected)
        return node["NodeManagerAddress"] == "10.0.0.1"

    nodes = [{"NodeManagerAddress": "10.0.0.1"}, {"NodeManagerAddress": "10.0.0.2"}]
    assert blind_nodes(tmp_path, nodes, reads) == ["10.0.0.2"]
    assert seen == [True, True], "the token was not in the store while the nodes looked"
    assert list(tmp_path.iterdir()) == [], "the token was left in the store"
