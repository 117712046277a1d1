"""The engine on the fixture DAG a -> b -> c: caching, invalidation, integrity, faults."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lucid_cli.cli import app
from lucid_cli.config import load_config
from lucid_cli.pipeline import Engine, Registry, Store
from lucid_cli.pipeline.store import sha256_file

runner = CliRunner()


def lucid(*args: str, code: int = 0):
    res = runner.invoke(app, ["--help"] if not args else list(args))
    assert res.exit_code == code, res.output
    return res


def cli_json(*args):
    return json.loads(lucid(*args, "--json").stdout)


def states(**kw) -> dict:
    extra = [a for k, v in kw.items() for a in ("--set", f"{k.replace('__', '.')}={v}")]
    rows = cli_json("status", "--profile", "test", *extra)["stages"]
    return {r["name"]: r for r in rows}


def test_second_run_of_cached_dag_does_no_work(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")
    assert fixture_dag.runs() == ["a", "b", "c"]
    res = lucid("run", "--stage", "c", "--profile", "test")
    assert fixture_dag.runs() == ["a", "b", "c"]
    assert res.output.count("cached, no work") == 3


def test_changing_one_knob_reruns_exactly_downstream_and_status_says_why(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")
    s = states(b__scale=3.0)
    assert s["a"]["state"] == "cached"
    assert s["b"]["state"] == "stale" and any("b.scale: 2.0 -> 3.0" in w for w in s["b"]["why"])
    assert s["c"]["state"] == "stale" and any(w.startswith("upstream b") for w in s["c"]["why"])
    lucid("run", "--stage", "c", "--profile", "test", "--set", "b.scale=3.0")
    assert fixture_dag.runs() == ["a", "b", "c", "b", "c"]


def test_undeclared_section_changes_nothing(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")
    lucid("run", "--stage", "c", "--profile", "test", "--set", "nobody.x=99")
    assert fixture_dag.runs() == ["a", "b", "c"]


def test_tb_opens_the_curves_of_the_built_stages_and_names_what_is_missing(fixture_dag):
    res = lucid("tb", "--profile", "test", code=2)
    assert "no built stage of profile test has curves; run `lucid run --profile test` first" in res.output
    lucid("run", "--stage", "c", "--profile", "test")
    out = cli_json("tb", "--profile", "test")
    assert list(out["folders"]) == ["c"] and Path(out["folders"]["c"]).name == "tb"
    cmd = out["command"]
    assert cmd[1:3] == ["-m", "tensorboard.main"] and cmd[cmd.index("--logdir_spec") + 1] == f"c:{out['folders']['c']}"
    assert "stage b wrote no TensorBoard curves" in lucid("tb", "b", "--profile", "test", code=2).output
    assert "unknown stage 'z'" in lucid("tb", "z", "--profile", "test", code=2).output
    assert "stage d has no artifact" in lucid("tb", "d", "--profile", "test", code=2).output


def test_force_rebuilds_the_named_stage_only(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")
    lucid("run", "--stage", "b", "--profile", "test", "--force")
    assert fixture_dag.runs() == ["a", "b", "c", "b"]


def test_seed_reruns_only_seeded_stages(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")
    lucid("run", "--stage", "c", "--profile", "test", "--seed", "1")
    assert fixture_dag.runs() == ["a", "b", "c", "b", "c"]  # a is SEEDED = False


def test_profile_and_ablation_overlays_shape_keys(fixture_dag):
    base = load_config("test")
    assert base["c"]["steps"] == 4 and base["a"]["value"] == 1
    assert load_config("test", ablations=["bigger"])["b"]["scale"] == 10.0
    reg = Registry.discover("fixture_stages")
    k1 = Engine(reg, Store(fixture_dag.root), base).keys
    k2 = Engine(reg, Store(fixture_dag.root), load_config("test", ablations=["bigger"])).keys
    assert k1["a"] == k2["a"] and k1["b"] != k2["b"] and k1["c"] != k2["c"]


def test_key_is_stable_across_processes(fixture_dag):
    code = (
        "from lucid_cli.config import load_config; from lucid_cli.pipeline import Engine, Registry, Store;"
        "print(Engine(Registry.discover('fixture_stages'), Store('x'), load_config('test')).keys['c'])"
    )
    keys = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() for _ in range(2)}
    here = Engine(Registry.discover("fixture_stages"), Store("x"), load_config("test")).keys["c"]
    assert keys == {here}


def test_manifest_lists_correct_hashes_and_provenance(fixture_dag):
    lucid("run", "--stage", "b", "--profile", "test")
    m = cli_json("show", "b", "--profile", "test")
    folder = fixture_dag.root / "b" / m["key"]
    assert set(m["files"]) == {"scaled.json"}
    for name, meta in m["files"].items():
        assert meta["sha256"] == sha256_file(folder / name)
        assert meta["size"] == (folder / name).stat().st_size
    assert m["inputs"]["config"] == {"b": {"scale": 2.0}}
    assert m["inputs"]["depends"]["a"] == (fixture_dag.root / "refs" / "test" / "a").read_text().strip()
    for field in ("git_commit", "package_version", "host", "wall_time_s", "created", "metrics"):
        assert field in m
    assert (fixture_dag.root / "refs" / "test" / "b").read_text().strip() == m["key"]


def test_unknown_stage_and_bad_config_are_one_clear_line(fixture_dag, tmp_path, monkeypatch):
    res = lucid("run", "--stage", "bb", "--profile", "test", code=2)
    assert "unknown stage 'bb'" in res.output and "did you mean b?" in res.output
    res = lucid("run", "--profile", "test", "--set", "b.scael=3", code=2)
    assert "unknown config key b.scael" in res.output and "did you mean b.scale" in res.output
    res = lucid("run", "--profile", "test", "--set", "a.value=abc", code=2)
    assert "a.value expects int, got str 'abc'" in res.output
    res = lucid("run", "--profile", "nope", code=2)
    assert "unknown profile 'nope'" in res.output
    cfgs = tmp_path / "cfgs"
    (cfgs / "profiles").mkdir(parents=True)
    (cfgs / "base.yaml").write_text("a:\n  value: 1\n  fail: [oops\n")
    (cfgs / "profiles" / "test.yaml").write_text("")
    monkeypatch.setenv("LUCID_CONFIGS", str(cfgs))
    res = lucid("status", "--profile", "test", code=2)
    assert "malformed YAML at" in res.output and "base.yaml:" in res.output


def test_int_override_widens_to_float(fixture_dag):
    assert load_config("test", overrides=["b.scale=3"])["b"]["scale"] == 3.0
    assert load_config("test", overrides=["b.scale=3e-5"])["b"]["scale"] == 3e-5


def test_stage_failing_half_way_leaves_no_artifact_and_retries(fixture_dag):
    res = lucid("run", "--stage", "c", "--profile", "test", "--set", "a.fail=true", code=2)
    assert "stage a failed" in res.output and "a.fail is set" in res.output
    assert Store(fixture_dag.root).keys("a") == []
    assert not list((fixture_dag.root / "a").glob(".tmp-*"))
    lucid("run", "--stage", "c", "--profile", "test")
    assert fixture_dag.runs() == ["a", "a", "b", "c"]


def _spawn(*args):
    # Ctrl-C's default action in the child even when pytest was started in the background, where
    # the shell leaves SIGINT ignored and a child would inherit that
    return subprocess.Popen([sys.executable, "-m", "lucid_cli.cli", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(pred, timeout=60.0):
    t0 = time.time()
    while not pred():
        assert time.time() - t0 < timeout, "timed out"
        time.sleep(0.05)


def test_killed_write_leaves_no_half_artifact(fixture_dag):
    p = _spawn("run", "--stage", "a", "--profile", "test", "--set", "a.sleep=60")
    _wait_for(lambda: list((fixture_dag.root / "a").glob(".tmp-*/part1.txt")))
    p.send_signal(signal.SIGKILL)
    p.wait()
    store = Store(fixture_dag.root)
    assert store.keys("a") == []
    leftovers = store.garbage()
    assert len(leftovers) == 1 and leftovers[0][0].name.startswith(".tmp-")
    assert leftovers[0][1] == "left by a write whose process is gone"
    lucid("run", "--stage", "a", "--profile", "test")  # another key (a.sleep is hashed) builds fine
    lucid("clean")
    assert not list((fixture_dag.root / "a").glob(".tmp-*"))
    assert len(store.keys("a")) == 1


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_build_says_which_stage_and_how_to_resume(fixture_dag, sig):
    p = _spawn("run", "--stage", "a", "--profile", "test", "--set", "a.sleep=60")
    _wait_for(lambda: list((fixture_dag.root / "a").glob(".tmp-*/part1.txt")))
    p.send_signal(sig)
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 130, out
    assert "interrupted during a (" in out and "rerun" in out and "Traceback" not in out
    assert Store(fixture_dag.root).keys("a") == []  # nothing half-written was committed


def test_corrupt_artifact_is_named_and_refused(fixture_dag):
    lucid("run", "--stage", "b", "--profile", "test")
    m = cli_json("show", "a", "--profile", "test")
    target = fixture_dag.root / "a" / m["key"] / "value.json"
    target.write_text(target.read_text().replace("1", "2"))  # same size, different content
    res = lucid("verify", code=1)
    assert f"a/{m['key'][:12]}" in res.output and "value.json content differs" in res.output
    target.write_text("{}")  # truncated: even the cheap size check refuses it
    assert states()["a"]["state"] == "corrupt"
    res = lucid("run", "--stage", "b", "--profile", "test", code=2)
    assert "is corrupt" in res.output and "value.json" in res.output and "--force" in res.output
    lucid("run", "--stage", "a", "--profile", "test", "--force")
    lucid("verify")


def test_two_racing_runs_build_once(fixture_dag):
    procs = [_spawn("run", "--stage", "a", "--profile", "test", "--set", "a.sleep=3.0") for _ in range(2)]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert fixture_dag.runs() == ["a"]
    assert sum("another run is building it" in o for o in outs) == 1


def test_work_dir_checkpoint_is_resumed(fixture_dag):
    lucid("run", "--stage", "b", "--profile", "test")
    key_c = states()["c"]["key"]
    work = fixture_dag.root / "c" / f".work-{key_c}"
    work.mkdir(parents=True)
    (work / "step.json").write_text(json.dumps({"step": 2}))
    lucid("run", "--stage", "c", "--profile", "test")
    assert cli_json("show", "c", "--profile", "test")["metrics"]["resumed_from"] == 2
    assert not work.exists()  # checkpoints go once the artifact is committed


def test_not_built_stage_fails_clearly_and_shows_in_status(fixture_dag):
    res = lucid("run", "--profile", "test", code=2)
    assert "stage d is not built yet" in res.output
    assert fixture_dag.runs() == ["a", "b", "c"]  # everything before it was built
    s = states()
    assert s["d"]["state"] == "not built" and s["c"]["state"] == "cached"


def test_bench_pipeline_json(fixture_dag):
    out = cli_json("bench", "pipeline", "--profile", "test", "--repeats", "1")
    ops = {r["operation"]: r for r in out["results"]}
    assert {"status", "cached run"} <= set(ops) and out["stages"] == 4
    rehash = next(r for r in out["results"] if r["operation"].startswith("input re-hash"))
    assert rehash["mb_per_s"] > 0
    assert all(r["best_ms"] > 0 for r in ops.values())


def test_piped_progress_prints_plain_lines_with_rate_and_eta():
    import io

    from rich.console import Console

    from lucid_cli.pipeline.context import _plain_progress

    buf = io.StringIO()
    ticks = iter([0.0, 10.0, 30.0, 61.0, 62.0, 130.0])
    with _plain_progress(Console(file=buf, width=200), "llc_carry AMP-PPO", 4, every_s=60.0, clock=lambda: next(ticks)) as advance:
        advance(1)                 # t=10: too soon
        advance(1)                 # t=30: too soon
        advance(1, "iter 3")       # t=61: printed
        advance(1)                 # t=62: the last one is always printed
    lines = buf.getvalue().splitlines()
    assert lines == ["  llc_carry AMP-PPO 3/4 (3.0/min, ETA 00:00:20) iter 3", "  llc_carry AMP-PPO 4/4 (3.9/min, ETA 00:00:00)"]


@pytest.mark.parametrize("damage", [b"\xff\xfe\x00garbage", b"[1, 2, 3]", b'{"files": {"value.json": 7}}'])
def test_a_manifest_of_random_bytes_or_the_wrong_shape_is_named_not_a_traceback(fixture_dag, damage):
    lucid("run", "--stage", "a", "--profile", "test")
    key = cli_json("show", "a", "--profile", "test")["key"]
    (fixture_dag.root / "a" / key / "manifest.json").write_bytes(damage)
    assert states()["a"]["state"] == "corrupt"
    res = lucid("verify", code=1)
    assert "manifest.json is corrupt" in res.output
    res = lucid("run", "--stage", "b", "--profile", "test", code=2)
    assert "corrupt manifest" in res.output and "Traceback" not in res.output


def test_a_store_path_naming_a_file_is_one_line(tmp_path, monkeypatch, fixture_dag):
    f = tmp_path / "not_a_folder"
    f.write_text("x")
    monkeypatch.setenv("LUCID_STORE", str(f))
    res = lucid("status", "--profile", "test", code=2)
    assert "is a file, not a folder" in res.output and "Traceback" not in res.output


def test_a_fully_cached_run_writes_nothing_so_a_read_only_store_serves_it(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test")

    def snapshot():
        return {p: p.stat().st_mtime_ns for p in fixture_dag.root.rglob("*") if ".lock-" not in p.name}

    before = snapshot()
    res = lucid("run", "--stage", "c", "--profile", "test")
    assert res.output.count("cached, no work") == 3
    assert snapshot() == before  # (chmod cannot show it: tests may run as root)


def test_clean_keeps_what_any_run_used_not_only_each_profiles_latest(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test", "--set", "b.scale=3.0")  # an earlier variant of the profile
    lucid("run", "--stage", "c", "--profile", "test")                           # the profile's latest
    store = Store(fixture_dag.root)
    assert len(store.keys("b")) == 2 and len(store.keys("c")) == 2
    lucid("clean")
    assert len(store.keys("b")) == 2 and len(store.keys("c")) == 2               # both runs' artifacts stay
    lucid("run", "--stage", "c", "--profile", "test", "--set", "b.scale=3.0")
    assert fixture_dag.runs() == ["a", "b", "c", "b", "c"]                       # ... so the variant is still cached
    assert "0 path(s) to remove" in lucid("clean", "--dry-run").output
    lucid("clean", "--older-than", "-1")                                         # forget every run
    assert store.keys("b") == [store.get_ref("test", "b")]                       # the profile's latest ref still holds


def test_clean_keep_last_forgets_older_runs_and_dry_run_says_why(fixture_dag):
    lucid("run", "--stage", "c", "--profile", "test", "--set", "b.scale=3.0")  # the older run
    old_run = Store(fixture_dag.root).roots()
    past = time.time() - 3600
    for (run, stage), _ in old_run.items():
        os.utime(fixture_dag.root / "roots" / run / stage, (past, past))
    lucid("run", "--stage", "c", "--profile", "test", "--set", "b.scale=4.0")  # the newer run
    lucid("run", "--stage", "c", "--profile", "test")                           # the newest, the profile's ref
    store = Store(fixture_dag.root)
    assert len(store.keys("c")) == 3
    plan = cli_json("clean", "--keep-last", "2", "--dry-run", "--json")
    assert plan["would_forget_runs"] == sorted({run for run, _ in old_run})
    gone = {Path(e["path"]).parent.name for e in plan["would_remove"] if not Path(e["path"]).name.startswith(".")}
    assert gone == {"b", "c"}                                                     # the old run's own b and c
    assert {e["why"] for e in plan["would_remove"]} >= {"no profile's latest ref and no recorded run uses it"}
    assert len(store.keys("c")) == 3                                              # a dry run removes nothing
    lucid("clean", "--keep-last", "2")
    assert len(store.keys("c")) == 2 and len(store.keys("b")) == 2
    assert "--keep-last -1: give a count" in lucid("clean", "--keep-last", "-1", code=2).output


def test_clean_removes_lock_files_nobody_holds_but_never_a_held_one(fixture_dag):
    import fcntl

    lucid("run", "--stage", "b", "--profile", "test")
    store = Store(fixture_dag.root)
    locks = sorted(fixture_dag.root.glob("*/.lock-*"))
    assert locks                                                                   # builds leave their lock files
    with open(locks[0], "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX)                                           # another process building
        lucid("clean")
        assert locks[0].exists() and not any(p.exists() for p in locks[1:])
    lucid("clean")
    assert not any(p.exists() for p in locks)
    assert store.keys("a") and store.keys("b")                                     # the artifacts stay


def test_a_stage_refuses_an_input_whose_bytes_changed_even_at_the_same_size(fixture_dag):
    lucid("run", "--stage", "b", "--profile", "test")
    key = cli_json("show", "a", "--profile", "test")["key"]
    target = fixture_dag.root / "a" / key / "value.json"
    target.write_text(target.read_text().replace("1", "2"))       # same size: the cheap check passes
    res = lucid("run", "--stage", "b", "--profile", "test", "--force", code=2)
    assert f"would read a/{key[:12]}, which is corrupt" in res.output and "value.json" in res.output
    assert fixture_dag.runs() == ["a", "b"]                        # b was not rebuilt from the damage


def test_torch_threads_join_every_key_and_mujoco_threads_do_not(fixture_dag):
    one = {r["name"]: r["key"] for r in cli_json("status", "--profile", "test", "--set", "run.torch_threads=1")["stages"]}
    two = {r["name"]: r["key"] for r in cli_json("status", "--profile", "test", "--set", "run.torch_threads=2")["stages"]}
    assert all(one[s] != two[s] for s in one)  # float reduction order changes learned weights
    mj = {r["name"]: r["key"] for r in cli_json("status", "--profile", "test", "--set", "run.threads=2")["stages"]}
    default = {r["name"]: r["key"] for r in cli_json("status", "--profile", "test")["stages"]}
    assert mj == default                       # mujoco.batch is bit-identical at any thread count


def test_run_verify_and_clean_speak_json(fixture_dag):
    out = cli_json("run", "--stage", "b", "--profile", "test")
    assert [s["name"] for s in out["stages"]] == ["a", "b"] and all(len(s["key"]) == 64 for s in out["stages"])
    assert cli_json("verify") == {"artifacts": 2, "corrupt": []}
    plan = cli_json("clean", "--dry-run")
    assert plan["dry_run"] is True and plan["would_forget_runs"] == []
    assert all(".lock-" in e["path"] for e in plan["would_remove"])  # only the finished builds' lock files


def test_a_full_disk_is_named_as_such():
    import errno
    from pathlib import Path

    from lucid_cli.pipeline.engine import _disk_full

    assert _disk_full(OSError(errno.ENOSPC, "No space left on device"), Path("/tmp/x"))
    assert not _disk_full(RuntimeError("unexpected pos 62144 vs 62096"), Path("/tmp/x"))  # space is free here
    assert not _disk_full(ValueError("shape mismatch"), Path("/tmp/x"))


def test_clean_removes_work_folders_of_finished_artifacts_and_keeps_resume_points(fixture_dag):
    lucid("run", "--stage", "a", "--profile", "test")
    key = cli_json("show", "a", "--profile", "test")["key"]
    done = fixture_dag.root / "a" / f".work-{key}"
    unfinished = fixture_dag.root / "a" / (".work-" + "f" * 64)
    for d in (done, unfinished):
        d.mkdir()
        (d / "model_5.pt").write_text("x")
    lucid("clean")
    assert not done.exists() and unfinished.exists()


def test_an_artifact_whose_manifest_was_deleted_is_shown_by_verify_and_removed_by_clean(fixture_dag):
    lucid("run", "--stage", "a", "--profile", "test")
    key = cli_json("show", "a", "--profile", "test")["key"]
    (fixture_dag.root / "a" / key / "manifest.json").unlink()
    res = lucid("verify", code=1)
    assert "manifest.json is missing" in res.output
    lucid("clean")
    assert not (fixture_dag.root / "a" / key).exists()


def test_a_stage_body_reading_a_section_its_config_does_not_declare_fails_naming_it():
    import pickle

    from lucid_cli.errors import ConfigError
    from lucid_cli.pipeline.context import config_view

    cfg = load_config("smoke")
    view = config_view(cfg, ["llc.latent", "sim.timestep"], stage="llc_export")
    assert view["llc"]["latent"] == cfg["llc"]["latent"] and view["sim"]["timestep"] == cfg["sim"]["timestep"]
    assert view["run"] == cfg["run"] and view.get("wm") is None        # run knobs are always there; get() asks
    with pytest.raises(ConfigError, match=r"stage llc_export reads config section 'llc.carry', which its CONFIG does not "
                                          r"declare; add 'llc.carry' to CONFIG in stages/llc_export.py"):
        view["llc"]["carry"]
    with pytest.raises(ConfigError, match="section 'wm'"):
        view["wm"]
    with pytest.raises(ConfigError, match="section 'sim.substeps'"):
        pickle.loads(pickle.dumps(view))["sim"]["substeps"]             # as a Ray worker receives it
