"""Shipped LLC checkpoints: content-hashed llc.init_from, and save/restore across machines."""

from types import SimpleNamespace

import pytest
import torch

from lucid_cli.errors import ConfigError, LucidError
from lucid_cli.llc import snapshot
from lucid_cli.pipeline.keys import key_of, require_file, stage_inputs
from lucid_cli.pipeline.registry import Stage
from lucid_cli.pipeline.store import Store

STAGE = Stage(name="llc_carry", version=1, depends=(), config=("llc.carry",), run=lambda ctx: {},
              files=("llc.init_from",))


def key_for(init_from) -> str:
    return key_of(stage_inputs(STAGE, {"seed": 0, "llc": {"carry": {"iterations": 3}, "init_from": init_from}}, {}))


def test_init_from_hashes_the_file_content_not_its_name(tmp_path):
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    a.write_bytes(b"weights-1")
    b.write_bytes(b"weights-1")
    assert key_for(str(a)) == key_for(str(b))            # same content, same key
    b.write_bytes(b"weights-2")
    assert key_for(str(a)) != key_for(str(b))            # an edited checkpoint is another input
    assert key_for("none") != key_for(str(a))
    missing = str(tmp_path / "missing.pt")
    assert key_for(missing) not in (key_for("none"), key_for(str(a)))  # status still works
    with pytest.raises(ConfigError, match=r"llc.init_from: file .*missing.pt not found.*llc.init_from=none"):
        require_file("llc.init_from", missing)                          # the stage refuses to run


def fake_engine(root, iterations=3, profile="cpu"):
    cfg = {"seed": 0, "llc": {"carry": {"iterations": iterations}, "init_from": "none"}}
    inputs = stage_inputs(STAGE, cfg, {})
    return SimpleNamespace(keys={"llc_carry": key_of(inputs)}, inputs={"llc_carry": inputs},
                           store=Store(root), profile=profile)


def write_checkpoint(engine, it: int):
    work = engine.store.work_dir("llc_carry", engine.keys["llc_carry"])
    work.mkdir(parents=True)
    history = [{"iteration": i, "samples": (i + 1) * 100, "collect_s": 1.0, "learn_s": 0.5, "fall_rate": 0.5}
               for i in range(it + 1)]
    torch.save({"iter": it, "infos": {"history": history}, "actor_state_dict": {}}, work / f"model_{it}.pt")


def test_save_then_restore_on_a_fresh_store_resumes_the_same_run(tmp_path):
    eng = fake_engine(tmp_path / "store-a")
    write_checkpoint(eng, 4)
    prov = snapshot.save(eng, "llc_carry", tmp_path / "pretrained", commit="abc123")
    assert (prov["iterations"], prov["samples"], prov["train_wall_s"], prov["code_commit"]) == (5, 500, 7.5, "abc123")
    pt, meta = snapshot.paths(tmp_path / "pretrained", "llc_carry", "cpu")
    assert pt.is_file() and meta.is_file() and snapshot.stage_of(pt) == "llc_carry"

    fresh = fake_engine(tmp_path / "store-b")
    target = snapshot.restore(fresh, "llc_carry", pt)
    assert target == fresh.store.work_dir("llc_carry", fresh.keys["llc_carry"]) / "model_4.pt"
    assert torch.load(target, weights_only=False)["iter"] == 4


def test_restore_refuses_other_inputs_and_damaged_files(tmp_path):
    eng = fake_engine(tmp_path / "store")
    write_checkpoint(eng, 1)
    snapshot.save(eng, "llc_carry", tmp_path / "pre", commit="c")
    pt, _ = snapshot.paths(tmp_path / "pre", "llc_carry", "cpu")
    with pytest.raises(LucidError, match=r"other inputs.*llc.carry.iterations: 3 -> 9"):
        snapshot.restore(fake_engine(tmp_path / "other", iterations=9), "llc_carry", pt)
    ahead = fake_engine(tmp_path / "ahead")
    write_checkpoint(ahead, 3)                                   # this store went further already
    with pytest.raises(LucidError, match="already holds iteration 3, newer than"):
        snapshot.restore(ahead, "llc_carry", pt)
    pt.write_bytes(pt.read_bytes() + b"x")
    with pytest.raises(LucidError, match="does not match the sha256"):
        snapshot.restore(fake_engine(tmp_path / "s2"), "llc_carry", pt)


def test_save_without_any_checkpoint_says_how_to_make_one(tmp_path):
    with pytest.raises(LucidError, match=r"no checkpoint .*lucid run --stage llc_carry"):
        snapshot.save(fake_engine(tmp_path / "empty"), "llc_carry", tmp_path / "pre", commit="c")


def test_checkpoint_save_and_restore_print_what_they_did_as_json(tmp_path, monkeypatch):
    import json
    from pathlib import Path

    from typer.testing import CliRunner

    from lucid_cli import cli

    eng = fake_engine(tmp_path / "store-a")
    write_checkpoint(eng, 2)
    monkeypatch.setattr(cli, "_engine", lambda *a, **k: eng)
    res = CliRunner().invoke(cli.app, ["checkpoint", "save", "--profile", "cpu", "--to", str(tmp_path / "p"), "--json"])
    assert res.exit_code == 0, res.output
    saved = json.loads(res.stdout)
    assert Path(saved["file"]).is_file() and saved["provenance"]["iterations"] == 3
    fresh = fake_engine(tmp_path / "store-b")
    monkeypatch.setattr(cli, "_engine", lambda *a, **k: fresh)
    res = CliRunner().invoke(cli.app, ["checkpoint", "restore", saved["file"], "--profile", "cpu", "--json"])
    assert res.exit_code == 0, res.output
    restored = json.loads(res.stdout)
    assert restored["stage"] == "llc_carry" and Path(restored["resume_point"]).name == "model_2.pt"
