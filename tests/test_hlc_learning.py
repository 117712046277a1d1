"""THE learning tests, independent of the humanoid: a synthetic two-object chain MDP with known
dynamics and a known optimal policy (lucid_cli.macro.synthetic). World model + imagination
training (Algorithm 1) reaches it; a random policy does not; the MF baseline learns too;
beta_BC = 1 makes the skill head copy the oracle; training resumes from its checkpoint."""

import numpy as np
import pytest
import torch

from lucid_cli.config import load_config
from lucid_cli.macro import Collector, MacroReward, random_policy
from lucid_cli.macro.synthetic import ChainMacroEnv
from lucid_cli.hlc.train import train_hlc
from lucid_cli.wm import MacroBuffer, WMTrainer, WorldModel, fit

BASE = load_config("paper")  # base.yaml's hlc and wm sections: the paper profile overrides neither
HLC = {**BASE["hlc"], **dict(
    algo="wm", iterations=30, collect_steps=1, batch_size=8, seq_len=16, imagine_horizon=12, gamma=0.99,
    lambda_ret=0.95, entropy_coef=3e-4, actor_lr=3e-3, critic_lr=1e-3, hidden=[64, 64], bc_start=0.0,
    bc_decay_iters=0, updates_per_iter=3, wm_updates=1, mf_rollout=8, mf_epochs=4, mf_minibatches=4,
)}
WM = {**BASE["wm"], "learning_rate": 1e-3, "batch_size": 256}


def _prefilled(reward, seed=0):
    env = ChainMacroEnv(32, seed=seed)
    col = Collector(env, reward)
    rows, _ = col.collect(random_policy(5, 0.5, 0.3, torch.Generator().manual_seed(seed)), 20)
    buf = MacroBuffer(3, 3)
    buf.add(rows)
    return env, buf


def _pretrained_wm(buf, seed=0, updates=300):
    torch.manual_seed(seed)
    wm = WorldModel(3, 3, 5, 0.5, [64, 64])
    fit(WMTrainer(wm, lr=1e-3), buf, updates, 128, np.random.default_rng(seed))
    return wm


def _success(policy, reward, seed=123, envs=100):
    col = Collector(ChainMacroEnv(envs, seed=seed), reward)
    col.collect(policy, 16)  # the step limit: every env finishes one episode
    return col.episode_stats()["success"]


def test_imagination_training_reaches_the_optimal_policy_and_random_does_not():
    reward = MacroReward(ChainMacroEnv.layout, "sparse")  # completion bonuses only: the paper's main setting
    env, buf = _prefilled(reward)
    wm = _pretrained_wm(buf)
    n0 = len(buf)
    res = train_hlc(env, wm, buf, reward, HLC, WM, seed=0)
    actor = res.agent.actor
    learned = _success(lambda s_c, s_f, o: actor.act(s_c, s_f, deterministic=True), reward)
    rand = _success(random_policy(5, 0.5, 0.0, torch.Generator().manual_seed(1)), reward)
    oracle = _success(random_policy(5, 0.5, 1.0, torch.Generator().manual_seed(1)), reward)
    assert oracle == 1.0  # the known optimal skill sequence completes every task
    assert learned >= 0.9
    assert rand <= 0.05
    assert len(res.history) == HLC["iterations"] and len(res.buffer) == n0 + 30 * 32  # refreshed with every real transition
    # real data learned from: the prefill buffer, then 32 envs x 1 collect step per iteration
    assert [m["real/transitions"] for m in res.history] == [n0 + 32 * (k + 1) for k in range(30)]
    assert res.history[-1]["imagined/return"] > res.history[0]["imagined/return"]


def test_model_free_ppo_baseline_learns_from_real_transitions():
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    env, buf = _prefilled(reward)
    res = train_hlc(env, _pretrained_wm(buf, updates=10), buf, reward, {**HLC, "algo": "mf", "iterations": 15, "mf_epochs": 2}, WM, seed=0)
    actor = res.agent.actor
    assert _success(lambda s_c, s_f, o: actor.act(s_c, s_f, deterministic=True), reward) >= 0.9
    assert [m["real/transitions"] for m in res.history] == [32 * 8 * (k + 1) for k in range(15)]  # no prefill


def test_beta_bc_one_makes_the_skill_head_copy_the_oracle():
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    env, buf = _prefilled(reward)
    zero = lambda s_c, s_f, a, s_c2, s_f2: torch.zeros(s_c.shape[0])  # no task signal: only BC shapes the skill head
    cfg = {**HLC, "iterations": 25, "updates_per_iter": 2, "batch_size": 4, "bc_start": 1.0, "bc_decay_iters": 10**6}
    res = train_hlc(env, _pretrained_wm(buf, updates=10), buf, zero, cfg, WM, seed=0)
    assert res.history[-1]["beta_bc"] > 0.99
    b = res.buffer.tensors()
    pred = res.agent.actor(b["s_c"], b["s_f"]).skill.probs.argmax(-1)
    assert float((pred == b["oracle"]).float().mean()) > 0.95


def test_a_crash_between_buffer_and_checkpoint_writes_resumes_with_the_matching_buffer(tmp_path):
    """The buffer of a newer iteration written but its checkpoint not yet: the resume must take
    the buffer the checkpoint names, not the newer one (nor a half-written temp file)."""
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    env, buf = _prefilled(reward)
    n0 = len(buf)
    cfg = {**HLC, "iterations": 2, "checkpoint_every": 2, "updates_per_iter": 1}
    train_hlc(env, _pretrained_wm(buf, updates=10), buf, reward, cfg, WM, seed=0, work_dir=tmp_path)
    newer = MacroBuffer(3, 3)
    newer.add({k: v[:5] for k, v in _prefilled(reward, seed=1)[1].tensors().items()})
    newer.save(tmp_path / "buffer-4.npz")                  # the crash: the next buffer landed, its checkpoint did not
    (tmp_path / "buffer.tmp.npz").write_bytes(b"half")     # and a torn temp file
    fresh_env, fresh_buf = _prefilled(reward)
    again = train_hlc(fresh_env, _pretrained_wm(fresh_buf, updates=10), fresh_buf, reward, cfg, WM, seed=0, work_dir=tmp_path)
    assert again.resumed_from == 2 and len(again.buffer) == n0 + 2 * 32


class CountingChain(ChainMacroEnv):
    """The chain env with the macro env's throughput counter."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.control_steps = 0

    def step(self, skill, offset, gate):
        self.control_steps += 1
        return super().step(skill, offset, gate)


def test_the_control_step_count_goes_on_after_a_resume(tmp_path):
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    _, buf = _prefilled(reward)
    cfg = {**HLC, "iterations": 2, "checkpoint_every": 2, "updates_per_iter": 1}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    straight = CountingChain(32)
    train_hlc(straight, _pretrained_wm(buf, updates=10), buf, reward, {**cfg, "iterations": 4}, WM, seed=0, work_dir=tmp_path / "a")
    first = CountingChain(32)
    train_hlc(first, _pretrained_wm(_prefilled(reward)[1], updates=10), _prefilled(reward)[1], reward, cfg, WM, seed=0, work_dir=tmp_path / "b")
    resumed = CountingChain(32)
    train_hlc(resumed, _pretrained_wm(_prefilled(reward)[1], updates=10), _prefilled(reward)[1], reward, {**cfg, "iterations": 4}, WM,
              seed=0, work_dir=tmp_path / "b")
    assert first.control_steps == 2 and resumed.control_steps == straight.control_steps == 4


def test_training_checkpoints_and_resumes(tmp_path):
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    env, buf = _prefilled(reward)
    wm = _pretrained_wm(buf, updates=10)
    n0 = len(buf)
    cfg = {**HLC, "iterations": 4, "checkpoint_every": 2, "updates_per_iter": 1}
    first = train_hlc(env, wm, buf, reward, cfg, WM, seed=0, work_dir=tmp_path)
    assert (tmp_path / "hlc_train.pt").exists() and first.resumed_from == 0
    saved = {k: v.clone() for k, v in first.agent.actor.state_dict().items()}
    fresh_env, fresh_buf = _prefilled(reward)
    again = train_hlc(fresh_env, _pretrained_wm(fresh_buf, updates=10), fresh_buf, reward, {**cfg, "iterations": 4}, WM, seed=0, work_dir=tmp_path)
    assert again.resumed_from == 4 and len(again.history) == 4  # nothing left to do: the checkpoint is loaded as is
    for k, v in saved.items():
        assert torch.equal(v, again.agent.actor.state_dict()[k]), k
    assert torch.equal(again.wm.f_head.weight, first.wm.f_head.weight)
    more = train_hlc(fresh_env, _pretrained_wm(fresh_buf, updates=10), fresh_buf, reward, {**cfg, "iterations": 6}, WM, seed=0, work_dir=tmp_path)
    assert more.resumed_from == 4
    assert [m["iteration"] for m in more.history] == list(range(6))
    assert len(more.buffer) == n0 + 6 * 32  # the checkpointed buffer came back, then grew
    assert sorted(p.name for p in tmp_path.glob("buffer*.npz")) == ["buffer-6.npz"]  # one resume point, one buffer
    assert more.history[-1]["real/transitions"] == n0 + 6 * 32  # the count goes on from the checkpoint
