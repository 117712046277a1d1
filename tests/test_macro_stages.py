"""The three macro-level stage bodies end to end on a stand-in frozen LLC (no LLC training):
prefill writes the buffer and an MCAP log whose counts match it, wm_pretrain beats the
persistence baseline and passes the buffer on, hlc_train trains, checkpoints and resumes."""

import json
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from lucid_cli.config import base_config, load_config
from lucid_cli.pipeline.context import Context
from lucid_cli.hlc.actor_critic import Actor
from lucid_cli.llc.export import INTERFACE_VERSION, obs_layout
from lucid_cli.macro.stages import run_hlc_train, run_prefill, run_wm_pretrain
from lucid_cli.sim.env import EnvConfig, LlcEnv
from lucid_cli.wm import FIELDS, MacroBuffer, WorldModel, read_mcap_counts
from scenes import TWO_BOX_TASK  # tests/fixtures

TASK = {**TWO_BOX_TASK, "id": "s0"}


class _Slump(nn.Module):
    """Stand-in LLC: PD targets pulled toward one side, so humanoids fall and episodes end."""

    def forward(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return torch.full_like(obs[:, :28], -0.8) + 0.0 * latent[:, :1]


class _Art:
    def __init__(self, path: Path):
        self.path, self.key, self.manifest = Path(path), "0" * 64, {}

    def file(self, name: str) -> Path:
        return self.path / name


@contextmanager
def _progress(total, desc):
    yield lambda n=1, info="": None


@pytest.fixture
def upstream(tmp_path):
    cfg = load_config("smoke")
    cfg["sim"].update(max_boxes=2, max_furniture=1, episode_steps=40)
    cfg["run"].update(threads=1, progress=False)
    cfg["macro"]["k_steps"] = 10
    cfg["macro"]["seconds_per_object"] = 40 / 30 / len(TASK["move"])  # 40-step episodes
    tasks = tmp_path / "tasks"
    (tasks / "id").mkdir(parents=True)
    (tasks / "id" / "s0.json").write_text(json.dumps(TASK))
    llc = tmp_path / "llc"
    llc.mkdir()
    dim = int(cfg["llc"]["latent"]["dim"])
    env = LlcEnv(EnvConfig.from_config(cfg["sim"], num_envs=1, threads=1, latent_dim=dim), [TASK])
    lay = obs_layout(env)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.script(_Slump()).save(str(llc / "llc.ts"))
    (llc / "interface.json").write_text(json.dumps({
        "version": INTERFACE_VERSION, "files": {"torchscript": "llc.ts"},
        "obs": {"group": "policy", "size": lay["groups"]["policy"], "fields": lay["policy_fields"]},
        "latent": {"kind": "structured", "dim": dim, "n_skills": 5, "sigma_z": 0.1}, "skills": ["l", "f", "t", "r", "x"], "oracle": base_config()["llc"]["latent"]["oracle"],
    }))
    return cfg, {"tasks": _Art(tasks), "llc_export": _Art(llc)}


def _ctx(tmp_path, name, cfg, inputs):
    out, work = tmp_path / name / "out", tmp_path / name / "work"
    out.mkdir(parents=True, exist_ok=True)
    work.mkdir(parents=True, exist_ok=True)
    ctx = Context(stage=name, key="test", cfg=cfg, out=out, work=work, inputs=inputs, profile="test", seed=0)
    ctx.progress = _progress
    return ctx


def test_prefill_wm_pretrain_hlc_train_end_to_end(tmp_path, upstream):
    cfg, inputs = upstream
    cfg["prefill"].update(transitions=120, num_envs=4)
    pre = run_prefill(_ctx(tmp_path, "prefill", cfg, inputs))
    out = tmp_path / "prefill" / "out"
    buf = MacroBuffer.load(out / "buffer.npz")
    assert pre["transitions"] == len(buf) == 120 and pre["episodes_finished"] > 2
    assert read_mcap_counts(out / "transitions.mcap") == {"/macro/transitions": len(buf)}
    assert set(np.unique(buf.data["oracle"])) <= set(range(5))

    cfg["wm"].update(pretrain_updates=150, batch_size=64, learning_rate=1e-3, holdout=0.25)
    wm_m = run_wm_pretrain(_ctx(tmp_path, "wm", cfg, {"prefill": _Art(out)}))
    assert wm_m["beats_persistence"] and wm_m["one_step_rmse"] < wm_m["persistence_rmse"]
    ev = json.loads((tmp_path / "wm" / "out" / "eval.json").read_text())
    assert len(ev["one_step"]["rmse_per_dim"]) == len(ev["dims"]) == 19

    cfg["hlc"].update(iterations=3, checkpoint_every=1)
    ctx = _ctx(tmp_path, "hlc", cfg, {**inputs, "wm_pretrain": _Art(tmp_path / "wm" / "out")})
    m = run_hlc_train(ctx)
    assert m["iterations"] == 3 and m["buffer_size"] == 120 + 3 * cfg["hlc"]["num_envs"]
    Actor.load(ctx.out / "actor.pt")
    WorldModel.load(ctx.out / "wm.pt")
    assert len((ctx.out / "history.jsonl").read_text().splitlines()) == 3
    assert list((ctx.out / "tb").glob("events.out.tfevents.*"))  # the curves stay in the artifact
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(next((ctx.out / "tb").glob("events.out.tfevents.*"))))
    ea.Reload()
    assert {t.split("/")[0] for t in ea.Tags()["scalars"]} == {"hlc", "wm"}
    n = cfg["hlc"]["num_envs"]
    assert [e.step for e in ea.Scalars("hlc/actor/loss")] == [120 + n, 120 + 2 * n, 120 + 3 * n]  # real transitions
    assert list((tmp_path / "wm" / "out" / "tb").glob("events.out.tfevents.*"))
    hp = EventAccumulator(str(next((ctx.out / "tb" / "hparams").glob("events.out.tfevents.*"))))
    hp.Reload()  # the stage's knobs and final metrics, TensorBoard's HPARAMS tab
    assert "final/real_transitions" in hp.Tags()["scalars"]
    cfg["hlc"]["iterations"] = 4  # a rerun on the same work folder resumes where it stopped
    again = run_hlc_train(ctx)
    assert again["resumed_from"] == 3 and again["iterations"] == 4

    cfg["hlc"].update(algo="mf", iterations=2, mf_rollout=2)  # the MF ablation on the same upstream
    cfg["macro"]["reward"] = "sparse"
    mf = run_hlc_train(_ctx(tmp_path, "hlc_mf", cfg, {**inputs, "wm_pretrain": _Art(tmp_path / "wm" / "out")}))
    assert mf["algo"] == "mf" and mf["iterations"] == 2 and mf["wm_loss"] is None


def test_training_and_evaluation_episodes_share_one_horizon_and_time_normaliser(tmp_path, upstream):
    """prefill/hlc_train and evaluate build their envs in different places; both must end an
    episode after macro.seconds_per_object per object and scale s^H's time_frac by that budget."""
    from lucid_cli.evaluation.stage import default_env_factory
    from lucid_cli.macro.stages import _env
    from lucid_cli.sim.macro_state import CONT_NAMES

    cfg, inputs = upstream
    cfg["macro"]["seconds_per_object"] = 1.0  # 60 control steps for two objects; sim.episode_steps is 40
    ctx = _ctx(tmp_path, "h", cfg, inputs)
    train_env, eval_env = _env(ctx, 2), default_env_factory(ctx)([TASK, TASK], 0)
    expected = int(np.ceil(cfg["macro"]["seconds_per_object"] * len(TASK["move"]) * 30 - 1e-9))
    assert list(train_env.env.horizon) == list(eval_env.env.horizon) == [expected] * 2
    col = CONT_NAMES.index("time_frac")
    for env in (train_env, eval_env):
        env.reset()
        out = env.step(torch.zeros(2, dtype=torch.long), torch.zeros(2, 2), torch.ones(2))
        # one macro step of k control steps: time_frac = k / horizon in both
        assert torch.allclose(out.s_c_next[:, col], torch.full((2,), cfg["macro"]["k_steps"] / expected))


def test_evaluation_seeds_start_from_different_poses_and_training_from_the_tasks(tmp_path, upstream):
    from lucid_cli.evaluation.stage import default_env_factory
    from lucid_cli.macro.stages import _env

    cfg, inputs = upstream
    ctx = _ctx(tmp_path, "j", cfg, inputs)
    make = default_env_factory(ctx)
    starts = {}
    for seed in (0, 0, 1):
        env = make([TASK, TASK], seed)
        env.reset()
        st = env.env.state()
        starts.setdefault(seed, []).append((st["qpos"][:, :2].copy(), st["box_pos"][:, 0, :2].copy()))
    (r0, b0), (r0b, b0b) = starts[0]
    (r1, b1), = starts[1]
    assert np.array_equal(r0, r0b) and np.array_equal(b0, b0b)            # a seed replays its episodes
    jit = cfg["evaluate"]["start_jitter"]
    assert 0 < np.abs(r1 - r0).max() <= 2 * jit["root_xy"] + 1e-6          # another seed starts elsewhere
    assert not np.allclose(b0, b1) and np.abs(b1 - b0).max() <= 2 * jit["box_xy"] + 0.05
    train = _env(ctx, 2)
    train.reset()
    assert np.allclose(train.env.state()["qpos"][:, :2], TASK["robot"]["init_pos"][:2])  # no jitter in training


def test_mf_at_lucids_budget_learns_from_as_many_real_transitions_as_lucid():
    from lucid_cli.macro.stages import mf_iterations_at_lucid_budget, real_transitions

    hlc = {"algo": "mf", "iterations": 400, "collect_steps": 1, "mf_rollout": 16}
    lucid = real_transitions({**hlc, "algo": "wm"}, 400, 64, prefilled=20000)
    assert lucid == 20000 + 400 * 64
    its = mf_iterations_at_lucid_budget(hlc, 64, prefilled=20000)
    mf = real_transitions(hlc, its, 64, prefilled=20000)   # MF ignores the prefill buffer
    assert its == 45 and lucid <= mf < lucid + 16 * 64      # the smallest MF budget that is not less
