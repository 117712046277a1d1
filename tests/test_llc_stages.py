"""The smoke curriculum through the pipeline: three stages on the humanoid env, each warm-started
from the last, then the export that later stages load."""

import json

import pytest
import torch
from rich.console import Console

from lucid_cli.config import load_config
from lucid_cli.llc.export import load_llc, obs_layout
from lucid_cli.pipeline import Engine, Registry, Store


def test_smoke_curriculum_and_export(tmp_path):
    cfg = load_config("smoke")
    engine = Engine(Registry.discover(), Store(tmp_path), cfg, console=Console(quiet=True))
    done = engine.run("llc_export")
    carry, rearrange, chain = (done[s].manifest["metrics"] for s in ("llc_carry", "llc_rearrange", "llc_chain"))
    for m, stage in ((carry, "carry"), (rearrange, "rearrange"), (chain, "chain")):
        assert m["iterations"] == cfg["llc"][stage]["iterations"]
        assert m["task_reward"] is not None and m["style_reward"] is not None
    assert carry["warm_start"] is None
    assert rearrange["warm_start"] == f"llc_carry/{done['llc_carry'].key[:12]}"
    assert chain["warm_start"] == f"llc_rearrange/{done['llc_rearrange'].key[:12]}"
    history = json.loads(done["llc_chain"].file("history.json").read_text())
    assert len(history) == cfg["llc"]["chain"]["iterations"]
    # every stage is measured in evaluation episodes: one env per ID task, the stage's objects
    for stage, objects in (("llc_carry", 1), ("llc_rearrange", 1), ("llc_chain", 2)):
        ev = json.loads(done[stage].file("eval.json").read_text())
        assert ev == done[stage].manifest["metrics"]["eval"]
        assert ev["episodes"] == cfg["tasks"]["n_id"] and ev["objects"] == objects
        assert ev["horizon_s"] == pytest.approx(cfg["sim"]["episode_steps"] / 30.0)
        assert set(ev["sr"]) == {str(k) for k in range(1, objects + 1)} and 0 <= ev["first_fell"] <= 1
        assert sum(ev["skill_segments"].values()) >= ev["episodes"]
        assert 0 <= ev["approach_m"]["closest"] <= ev["approach_m"]["start"]
        assert set(ev["per_attempt"]) == {"locomotion", "fetch", "carry"}
        assert all(0 <= a["succeeded"] + a["fell"] <= a["attempts"] for a in ev["per_attempt"].values())
        # each fall is charged to at most one skill: the attempts follow one another
        assert sum(a["fell"] for a in ev["per_attempt"].values()) <= round(ev["falls_per_episode"] * ev["episodes"])

    # `lucid checkpoint eval --seeds 2`: seed 0 from the tasks' own starts, seed 1 jittered, pooled
    from lucid_cli.llc.skill_eval import evaluate_seeds, evaluate_skills, pool
    from lucid_cli.llc.stages import load_training_tasks

    chain_tasks, policy = load_training_tasks(done["tasks"].path, 2), done["llc_chain"].file("policy.pt")
    pooled = evaluate_seeds(policy, cfg, "llc_chain", chain_tasks, seeds=2)
    own = evaluate_skills(policy, cfg, "llc_chain", chain_tasks, seed=0)
    moved = evaluate_skills(policy, cfg, "llc_chain", chain_tasks, seed=1, start_jitter=cfg["evaluate"]["start_jitter"])
    assert pooled == pool([own, moved]) and pooled["episodes"] == 2 * cfg["tasks"]["n_id"]
    assert moved["approach_m"]["start"] != own["approach_m"]["start"]  # the second seed starts elsewhere

    export = done["llc_export"]
    assert export.manifest["metrics"]["max_abs_diff_onnx"] < 1e-5
    interface = json.loads(export.file("interface.json").read_text())
    assert interface["obs"]["size"] == 273 and interface["num_actions"] == 28
    assert [f["name"] for f in interface["obs"]["fields"]][:2] == ["root_height", "body_pos"]
    assert abs(interface["control_rate_hz"] - 30.0) < 1e-6

    # the frozen LLC drives the real env it was trained on
    from lucid_cli.sim.env import EnvConfig, LlcEnv
    from lucid_cli.llc.stages import load_training_tasks

    env = LlcEnv(EnvConfig.from_config(cfg["sim"], num_envs=2, latent_dim=cfg["llc"]["latent"]["dim"]), load_training_tasks(done["tasks"].path, 1))
    llc = load_llc(export.path, env_layout=obs_layout(env))
    actions = llc.act(env.get_observations()["policy"], llc.command_latent(torch.tensor([0, 1])))
    assert actions.shape == (2, 28) and torch.isfinite(actions).all()

    # a second run is fully cached
    again = engine.run("llc_export")
    assert again["llc_chain"].key == done["llc_chain"].key


def test_the_carry_stage_trains_on_two_ranks_through_the_engine(tmp_path):
    """`--nproc 2` on the real stage: its env factory and demo source reach the spawned rank."""
    cfg = load_config("smoke", overrides=["llc.ppo.num_processes=2"])
    engine = Engine(Registry.discover(), Store(tmp_path), cfg, console=Console(quiet=True))
    carry = engine.run("llc_carry")["llc_carry"].manifest["metrics"]
    ppo = cfg["llc"]["ppo"]
    assert carry["samples"] == 2 * cfg["llc"]["carry"]["iterations"] * ppo["num_envs"] * ppo["num_steps_per_env"]
