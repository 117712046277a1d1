"""The evaluate stage body end to end on the synthetic macro chain (no humanoid needed)."""

import json
from types import SimpleNamespace

from rich.console import Console

from lucid_cli.config import load_config
from lucid_cli.evaluation.stage import run_evaluate
from lucid_cli.hlc.actor_critic import Actor
from lucid_cli.pipeline import Artifact
from lucid_cli.pipeline.context import Context, config_view
from test_evaluation_runner import ChainEvalEnv, _tasks


def test_evaluate_body_writes_what_the_report_reads(tmp_path):
    cfg = load_config("smoke")
    cfg["evaluate"]["methods"] = ["lucid", "mf", "fsm", "oracle"]
    cfg["evaluate"]["probe_envs"] = 20
    view = config_view(cfg, ["sim", "macro", "evaluate"])
    hlc = Artifact("hlc_train", "h" * 64, tmp_path, {"files": {}, "inputs": {"config": {"hlc": {"algo": "wm"}}}})
    llc = Artifact("llc_export", "l" * 64, tmp_path, {"files": {}, "inputs": {"config": {"llc.latent": {"kind": "structured"}}}})
    out = tmp_path / "out"
    out.mkdir()
    ctx = Context(stage="evaluate", key="e" * 64, cfg=view, out=out, work=tmp_path / "work", inputs={"hlc_train": hlc, "llc_export": llc},
                  profile="smoke", seed=0, console=Console(quiet=True))
    actor = Actor(3, 3, 5, 0.5, [16])
    splits = {"id": _tasks(4), "ood": _tasks(2), "ext": []}
    metrics = run_evaluate(ctx, make_env=ChainEvalEnv, actor=actor, splits=splits)
    res = json.loads((out / "results.json").read_text())
    assert set(res["methods"]) == {"lucid", "fsm", "oracle"} and res["skipped"]  # no MF-HLC in a wm config
    assert res["hlc_algo"] == "wm" and res["macro_reward"] == cfg["macro"]["reward"] and res["latent_kind"] == "structured"
    assert metrics["oracle/id/SR2"] == 100.0
    probe = json.loads((out / "probe.json").read_text())
    assert probe["commands"][0] == "locomotion" and len(probe["tsne"]) == probe["n_states"] == 20
    assert (out / "decisions.mcap").stat().st_size > 0 and (out / "episodes.jsonl").is_file()


def test_the_default_env_factory_travels_to_shard_workers(tmp_path):
    """Under --executor ray the shards' env factory is pickled: it must not hold the Context
    (whose console has locks), only plain values."""
    import cloudpickle

    from lucid_cli.evaluation.stage import default_env_factory

    llc = Artifact("llc_export", "l" * 64, tmp_path, {"files": {}})
    ctx = Context(stage="evaluate", key="e" * 64, cfg=config_view(load_config("smoke"), ["sim", "macro", "evaluate"]), out=tmp_path,
                  work=tmp_path, inputs={"llc_export": llc}, profile="smoke", seed=0, console=Console())
    make = cloudpickle.loads(cloudpickle.dumps(default_env_factory(ctx)))
    assert callable(make)
