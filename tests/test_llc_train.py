"""AMP-PPO stage training on the toy VecEnv: completes, resumes, warm-starts, stops on NaN."""

import contextlib
import json

import pytest
import torch

from lucid_cli.config import load_config
from lucid_cli.errors import LucidError
from lucid_cli.motion.amp_features import AMP_FEATURE_DIM
from lucid_cli.llc.train import checkpoints, train_stage
from test_llc_toy_env import PointMassEnv, demo_windows

LATENT = 8


def _cfg(iterations=3, **ppo):
    cfg = load_config("smoke")
    cfg["llc"]["latent"]["dim"] = LATENT
    for stage in ("carry", "rearrange", "chain"):
        cfg["llc"][stage]["iterations"] = iterations
    cfg["llc"]["ppo"].update({"save_interval": 1, **ppo})
    cfg["llc"]["policy"]["init_action"] = "zero"
    cfg["run"]["progress"] = False
    return cfg


def _env(n, **kw):
    return PointMassEnv(n, latent_dim=LATENT, **kw)


class Interrupt(Exception):
    pass


def _interrupting_progress(at_iteration):
    @contextlib.contextmanager
    def progress(total, desc):
        seen = {"n": 0}

        def advance(n=1, info=""):
            seen["n"] += n
            if seen["n"] > at_iteration:
                raise Interrupt()

        yield advance

    return progress


def test_stage_completes_and_writes_its_files(tmp_path):
    metrics = train_stage("llc_carry", _cfg(3), _env, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    assert metrics["iterations"] == 3 and metrics["samples"] == 3 * 8 * 8
    for name in ("policy.pt", "history.json", "learning_curve.png"):
        assert (tmp_path / "o" / name).is_file()
    assert list((tmp_path / "o" / "tb").glob("events.out.tfevents.*"))
    assert set(metrics["skill_success"]) == {"locomotion", "fetch", "transport", "release", "transit"}
    for key in ("task_reward", "style_reward", "disc_acc_demo", "disc_acc_policy"):
        assert metrics[key] is not None

def test_training_wheels_fade_on_the_runs_samples_also_after_a_resume(tmp_path):
    seen = []

    class Assisted(PointMassEnv):
        def set_assist_fade(self, samples):
            seen.append(samples)

    make = lambda n: Assisted(n, latent_dim=LATENT)
    with pytest.raises(Interrupt):
        train_stage("llc_carry", _cfg(4), make, demo_windows(500), None, tmp_path / "w", tmp_path / "o",
                    progress=_interrupting_progress(2))
    assert seen[:3] == [0, 64, 128]                          # 8 envs x 8 steps per iteration
    seen.clear()
    train_stage("llc_carry", _cfg(4), make, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    assert seen[0] == 128 and seen[-1] == 4 * 64             # resumed at iteration 2, not at 0


def test_tensorboard_curves_are_namespaced_and_plotted_against_samples(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from lucid_cli.llc.train import tb_tag

    train_stage("llc_carry", _cfg(3), lambda n: _env(n, max_steps=5), demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    ea = EventAccumulator(str(next((tmp_path / "o" / "tb").glob("events.out.tfevents.*"))))
    ea.Reload()
    tags = ea.Tags()["scalars"]
    assert {t.split("/")[0] for t in tags} == {"llc", "sim"}             # rsl-rl's own tags too
    assert "llc/reward/task" in tags and "llc/disc/acc_demo" in tags and "llc/episode_length" in tags
    assert "llc/loss/surrogate" in tags and "llc/perf/total_fps" in tags
    for tag in ("llc/reward/task", "llc/loss/surrogate", "llc/train/mean_episode_length"):
        assert [e.step for e in ea.Scalars(tag)] == [64, 128, 192], tag  # samples, 8 envs x 8 steps
    assert tb_tag("/sim/falls") == "sim/falls" and tb_tag("/reward/walk") == "sim/reward/walk"


@pytest.mark.parametrize("desired_kl, moves", [(1e-9, "down"), (1e3, "up")])
def test_adaptive_schedule_moves_the_learning_rate_with_the_kl(tmp_path, desired_kl, moves):
    # KL is measured from the second minibatch on (the first runs under the rollout policy)
    cfg = _cfg(3, schedule="adaptive", desired_kl=desired_kl, learning_rate=1e-3, num_learning_epochs=3, num_mini_batches=2)
    train_stage("llc_carry", cfg, _env, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    ckpt = torch.load(max((tmp_path / "w").glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1])), weights_only=False)
    lr = ckpt["optimizer_state_dict"]["param_groups"][0]["lr"]
    disc_lr = ckpt["disc_optimizer_state_dict"]["param_groups"][0]["lr"]
    assert (lr < 1e-3) if moves == "down" else (lr > 1e-3)
    assert disc_lr == 1e-3  # the discriminator keeps its own, constant rate


def test_history_records_the_mean_length_of_finished_episodes(tmp_path):
    train_stage("llc_carry", _cfg(3), lambda n: _env(n, max_steps=5), demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    history = json.loads((tmp_path / "o" / "history.json").read_text())
    assert [round(r["episode_length"]) for r in history] == [5, 5, 5]  # time-outs at max_steps, each counted
    policy = torch.load(tmp_path / "o" / "policy.pt", weights_only=False)
    assert "discriminator_state_dict" in policy and policy["meta"]["obs_layout"]["groups"]["latent"] == LATENT


def test_interrupted_run_resumes_from_its_checkpoint_iteration(tmp_path):
    cfg = _cfg(5)
    with pytest.raises(Interrupt):
        # the bar advances after iteration 2 is logged, i.e. before its checkpoint is written
        train_stage("llc_carry", cfg, _env, demo_windows(500), None, tmp_path / "w", tmp_path / "o",
                    progress=_interrupting_progress(2))
    saved = [it for it, _ in checkpoints(tmp_path / "w")]
    assert max(saved) == 1
    metrics = train_stage("llc_carry", cfg, _env, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    assert metrics["resumed_from_iteration"] == 1
    history = json.loads((tmp_path / "o" / "history.json").read_text())
    assert [r["iteration"] for r in history] == [0, 1, 2, 3, 4]
    assert metrics["iterations"] == 5


def test_warm_start_carries_the_previous_stage_weights(tmp_path):
    train_stage("llc_carry", _cfg(2), _env, demo_windows(500), None, tmp_path / "w1", tmp_path / "o1")
    first = torch.load(tmp_path / "o1" / "policy.pt", weights_only=False)
    # with a zero learning rate the warm-started actor and discriminator must come out unchanged
    metrics = train_stage("llc_rearrange", _cfg(1, learning_rate=0.0), _env, demo_windows(500),
                          tmp_path / "o1" / "policy.pt", tmp_path / "w2", tmp_path / "o2")
    assert metrics["warm_start"].endswith("policy.pt") and metrics["widened_inputs"] == []
    second = torch.load(tmp_path / "o2" / "policy.pt", weights_only=False)
    for key in ("actor_state_dict", "discriminator_state_dict"):
        for name, value in first[key].items():
            if "normalizer" not in name and value.is_floating_point():
                assert torch.equal(value, second[key][name]), (key, name)


def test_a_warm_start_explores_with_this_configs_action_std_not_the_checkpoints(tmp_path):
    train_stage("llc_carry", _cfg(1), _env, demo_windows(300), None, tmp_path / "w1", tmp_path / "o1")
    cfg = _cfg(1, learning_rate=0.0)
    cfg["llc"]["policy"]["action_std"] = 0.123
    train_stage("llc_rearrange", cfg, _env, demo_windows(300), tmp_path / "o1" / "policy.pt", tmp_path / "w2", tmp_path / "o2")
    std = torch.load(tmp_path / "o2" / "policy.pt", weights_only=False)["actor_state_dict"]["distribution.std_param"]
    assert torch.allclose(std, torch.full_like(std, 0.123))


def test_nan_observation_stops_with_term_and_iteration_and_keeps_checkpoint(tmp_path):
    cfg = _cfg(6)
    cfg["llc"]["ppo"]["num_steps_per_env"] = 4
    with pytest.raises(LucidError) as err:
        # 8 envs x 4 steps: a NaN from env step 10 arrives in iteration 2
        train_stage("llc_carry", cfg, lambda n: _env(n, nan_at_step=10), demo_windows(500), None,
                    tmp_path / "w", tmp_path / "o")
    msg = str(err.value)
    assert "observation group 'policy'" in msg and "iteration 2" in msg and "model_1.pt" in msg
    assert [it for it, _ in checkpoints(tmp_path / "w")][-1] == 1


def test_unstructured_latent_trains_with_encoder_and_diversity(tmp_path):
    cfg = _cfg(2)
    cfg["llc"]["latent"]["kind"] = "unstructured"
    metrics = train_stage("llc_carry", cfg, _env, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    history = json.loads((tmp_path / "o" / "history.json").read_text())
    assert "encoder" in history[-1]["losses"] and "diversity" in history[-1]["losses"]
    assert metrics["iterations"] == 2


def test_default_pose_init_starts_the_actor_at_the_given_action(tmp_path):
    cfg = _cfg(1, learning_rate=0.0)
    cfg["llc"]["policy"]["init_action"] = "default_pose"
    hold = torch.tensor([0.3, -0.6])
    train_stage("llc_carry", cfg, _env, demo_windows(300), None, tmp_path / "w", tmp_path / "o", default_action=hold)
    from lucid_cli.llc.export import rebuild_actor

    actor = rebuild_actor(torch.load(tmp_path / "o" / "policy.pt", weights_only=False))
    obs, z = torch.randn(16, 4), torch.nn.functional.normalize(torch.randn(16, LATENT), dim=-1)
    with torch.no_grad():
        actions = actor.forward_split(obs, z)
    assert (actions - hold).abs().max() < 0.05
    with pytest.raises(LucidError, match="init_action"):
        train_stage("llc_carry", cfg, _env, demo_windows(300), None, tmp_path / "w2", tmp_path / "o2")


def test_a_checkpoint_from_before_a_new_observation_field_is_widened_and_acts_as_before(tmp_path):
    from lucid_cli.llc.export import rebuild_actor
    from lucid_cli.llc.models import widen_state_inputs

    train_stage("llc_carry", _cfg(1), _env, demo_windows(500), None, tmp_path / "w1", tmp_path / "o1")
    first = torch.load(tmp_path / "o1" / "policy.pt", weights_only=False)
    metrics = train_stage("llc_rearrange", _cfg(1, learning_rate=0.0), lambda n: _env(n, distance_field=True),
                          demo_windows(500), tmp_path / "o1" / "policy.pt", tmp_path / "w2", tmp_path / "o2")
    assert metrics["widened_inputs"] == ["distance"]
    second = torch.load(tmp_path / "o2" / "policy.pt", weights_only=False)
    for key in ("actor_state_dict", "critic_state_dict"):
        old, new = first[key]["mlp.0.weight"], second[key]["mlp.0.weight"]
        assert new.shape[1] == old.shape[1] + 1 and not new[:, 4].any()            # the new input starts unused
        assert torch.equal(new[:, :4], old[:, :4]) and torch.equal(new[:, 5:], old[:, 4:])
    # the widened actor's actions on any value of the new field are the old actor's
    widened = {**first, "actor_state_dict": widen_state_inputs(first["actor_state_dict"], 4, 1),
               "meta": {**first["meta"], "obs_layout": {"groups": {"policy": 5, "latent": LATENT}}}}
    norm = {k: widened["actor_state_dict"][f"obs_normalizer.{k}"][0] for k in ("_mean", "_var", "_std")}
    assert (norm["_mean"][4], norm["_var"][4], norm["_std"][4]) == (0.0, 1.0, 1.0)  # the new input as it comes
    assert torch.equal(norm["_mean"][5:], first["actor_state_dict"]["obs_normalizer._mean"][0, 4:])
    obs, z = torch.randn(16, 5) * 3, torch.nn.functional.normalize(torch.randn(16, LATENT), dim=-1)
    with torch.no_grad():
        assert torch.allclose(rebuild_actor(widened).forward_split(obs, z),
                              rebuild_actor(first).forward_split(obs[:, :4], z), atol=1e-6)


def test_a_warm_start_of_other_network_sizes_is_refused_in_one_line(tmp_path):
    train_stage("llc_carry", _cfg(1), _env, demo_windows(500), None, tmp_path / "w1", tmp_path / "o1")
    wider = _cfg(1)
    wider["llc"]["policy"]["actor_hidden"] = [48, 48]
    with pytest.raises(LucidError, match=r"does not fit this config's networks.*llc.init_from=none"):
        train_stage("llc_carry", wider, _env, demo_windows(500), tmp_path / "o1" / "policy.pt",
                    tmp_path / "w2", tmp_path / "o2")


def test_a_two_rank_stage_writes_one_policy_and_counts_both_ranks_samples(tmp_path):
    seeds = []

    def make(n, rank=0, world=1):
        seeds.append((rank, world))
        return _env(n, seed=rank)

    metrics = train_stage("llc_carry", _cfg(3, num_processes=2), make, demo_windows(500), None, tmp_path / "w", tmp_path / "o")
    assert metrics["iterations"] == 3 and metrics["samples"] == 2 * 3 * 8 * 8
    assert json.loads((tmp_path / "o" / "history.json").read_text())[-1]["samples"] == 2 * 3 * 8 * 8
    assert (tmp_path / "o" / "policy.pt").is_file()
    assert len(list((tmp_path / "w").glob("events.out.tfevents.*"))) == 1, "only rank 0 logs"
    assert seeds == [(0, 2)], "the launching process is rank 0 of 2 (rank 1 runs in its own process)"


def _llc_env_factory(cfg):
    from lucid_cli.sim.env import EnvConfig, LlcEnv
    from test_env import make_task

    def make(n):
        env_cfg = EnvConfig.from_config(cfg["sim"], num_envs=n, threads=1, latent_dim=LATENT, episode_steps=12,
                                        rsi_fraction=0.0, seed=3, reward_weights={"walk": 1.0})
        return LlcEnv(env_cfg, [make_task(), make_task("t1", box=0.5)])

    return make


def _weights(path):
    policy = torch.load(path, weights_only=False)
    return {f"{group}.{name}": value for group in ("actor_state_dict", "critic_state_dict", "discriminator_state_dict")
            for name, value in policy[group].items()}


def test_a_run_interrupted_and_resumed_commits_the_same_weights_as_an_uninterrupted_one(tmp_path):
    """Exact resume (lucid_cli/llc/resume.py): the checkpoint carries the env's physics and task
    state, the AMP replay and every random stream, so the resumed run is the same computation."""
    cfg = _cfg(4)
    cfg["llc"]["ppo"].update(num_envs=4, num_steps_per_env=6)
    cfg["llc"]["amp"].update(replay_size=30, demo_batch=16)   # the replay fills and starts replacing
    make = _llc_env_factory(cfg)
    demo = torch.randn(200, int(cfg["sim"]["amp_history"]) * AMP_FEATURE_DIM)
    train_stage("llc_carry", cfg, make, demo, None, tmp_path / "w1", tmp_path / "o1")
    with pytest.raises(Interrupt):
        train_stage("llc_carry", cfg, make, demo, None, tmp_path / "w2", tmp_path / "o2",
                    progress=_interrupting_progress(2))
    assert max(it for it, _ in checkpoints(tmp_path / "w2")) == 1
    resumed = train_stage("llc_carry", cfg, make, demo, None, tmp_path / "w2", tmp_path / "o2")
    assert resumed["resumed_from_iteration"] == 1
    straight, again = _weights(tmp_path / "o1" / "policy.pt"), _weights(tmp_path / "o2" / "policy.pt")
    assert straight.keys() == again.keys()
    assert all(torch.equal(straight[k], again[k]) for k in straight), [k for k in straight if not torch.equal(straight[k], again[k])]
    drop = ("collect_s", "learn_s")   # wall-clock timings are the only difference in the history
    rows = lambda out: [{k: v for k, v in r.items() if k not in drop} for r in json.loads((out / "history.json").read_text())]
    assert rows(tmp_path / "o1") == rows(tmp_path / "o2")
