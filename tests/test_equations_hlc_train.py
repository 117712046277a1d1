"""Algorithm 1's loop (lucid_cli/hlc/train.py) and the model-free baseline's returns and loss
(lucid_cli/hlc/mf.py), checked term by term on small inputs so a wrong line fails a test.
Fast: tiny nets on the synthetic chain env (lucid_cli/macro/synthetic.py)."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from helpers import ac_config, ppo_config
from lucid_cli.config import base_config, load_config
from lucid_cli.errors import LucidError
from lucid_cli.hlc import mf as MF
from lucid_cli.hlc import train as T
from lucid_cli.hlc.dreamer import ActorCritic
from lucid_cli.hlc.returns import lambda_returns
from lucid_cli.macro import Collector, MacroReward, random_policy
from lucid_cli.macro.synthetic import ChainMacroEnv
from lucid_cli.wm import MacroBuffer, WMTrainer, WorldModel
from lucid_cli.wm.buffer import WM_FIELDS

BASE = load_config("paper")  # base.yaml's hlc and wm sections: the paper profile overrides neither
HLC = {**BASE["hlc"], **dict(algo="wm", iterations=3, collect_steps=2, batch_size=2, seq_len=3, imagine_horizon=4, hidden=[16],
           bc_start=0.8, bc_decay_iters=4, updates_per_iter=3, wm_updates=2, checkpoint_every=2,
           mf_rollout=3, mf_epochs=2, mf_minibatches=2, buffer_capacity=10_000)}
WM_CFG = {**BASE["wm"], "learning_rate": 1e-3, "batch_size": 7}
ENVS = 4


def prefilled(envs=ENVS, steps=5, seed=0):
    env = ChainMacroEnv(envs, seed=seed)
    rows, _ = Collector(env, MacroReward(env.layout, "dense")).collect(
        random_policy(5, 0.5, 0.3, torch.Generator().manual_seed(seed)), steps)
    buf = MacroBuffer(3, 3)
    buf.add(rows)
    return ChainMacroEnv(envs, seed=seed + 1), buf


def run(monkeypatch=None, cfg=None, work_dir=None, envs=ENVS, calls=None, advance=None):
    """train_hlc on the chain env with HLC (+ cfg); `calls` (a dict) records what the loop called."""
    torch.manual_seed(0)
    env, buf = prefilled(envs)
    wm = WorldModel(3, 3, 5, 0.5, [16])
    reward = MacroReward(env.layout, "dense")
    if calls is not None:
        wm_update, ac_update, sample = WMTrainer.update, ActorCritic.update_imagined, MacroBuffer.sample

        def count_wm(self, batch):
            calls.setdefault("wm", []).append({k: tuple(v.shape) for k, v in batch.items()})
            return wm_update(self, batch)

        def count_ac(self, traj, oracle=None, beta=0.0):
            calls.setdefault("ac", []).append((tuple(traj["s_c"].shape), tuple(oracle.shape), beta))
            return ac_update(self, traj, oracle, beta)

        monkeypatch.setattr(WMTrainer, "update", count_wm)
        monkeypatch.setattr(ActorCritic, "update_imagined", count_ac)
    prefill_last_episode = int(buf.data["episode"].max())
    res = T.train_hlc(env, wm, buf, reward, {**HLC, **(cfg or {})}, WM_CFG, seed=0, work_dir=work_dir, advance=advance)
    return res, prefill_last_episode


def test_beta_bc_is_linear_from_start_to_zero_and_zero_without_a_decay():
    assert [T.beta_bc(k, 0.8, 4) for k in range(6)] == pytest.approx([0.8, 0.6, 0.4, 0.2, 0.0, 0.0])
    assert T.beta_bc(0, 1.0, 0) == 0.0 and T.beta_bc(3, 1.0, -1) == 0.0
    assert [T.beta_bc(k, 0.8, 1) for k in range(2)] == [0.8, 0.0]      # one iteration of BC, then none


def test_the_seed_decides_the_run_and_nothing_else_does():
    first, _ = run(cfg={"iterations": 2})
    again, _ = run(cfg={"iterations": 2})
    assert first.history == again.history
    torch.manual_seed(0)
    env, buf = prefilled()
    other = T.train_hlc(env, WorldModel(3, 3, 5, 0.5, [16]), buf, MacroReward(env.layout, "dense"),
                        {**HLC, "iterations": 2}, WM_CFG, seed=1)
    assert other.history[-1]["wm/loss"] != first.history[-1]["wm/loss"]


def test_each_iteration_collects_updates_the_wm_and_then_the_actor_critic_as_configured(monkeypatch):
    calls = {}
    res, _ = run(monkeypatch, calls=calls)
    n0 = 5 * ENVS
    # 3 iterations x wm_updates 2, batches of wm.batch_size with the WM's fields only
    assert len(calls["wm"]) == 6 and all(set(b) == set(WM_FIELDS) for b in calls["wm"])
    assert all(b["s_c"] == (7, 3) for b in calls["wm"])
    # 3 x updates_per_iter 3 imagination batches of batch_size x seq_len starts, horizon 4 (+ the start)
    assert len(calls["ac"]) == 9
    assert {c[0] for c in calls["ac"]} == {(5, 6, 3)} and {c[1] for c in calls["ac"]} == {(6,)}
    assert [c[2] for c in calls["ac"]] == pytest.approx([0.8] * 3 + [0.6] * 3 + [0.4] * 3)  # beta of each iteration
    assert [m["beta_bc"] for m in res.history] == pytest.approx([0.8, 0.6, 0.4])
    # collect_steps 2 per env per iteration go into the buffer and into the real count
    assert len(res.buffer) == n0 + 3 * 2 * ENVS
    assert [m["real/transitions"] for m in res.history] == [n0 + 8 * (k + 1) for k in range(3)]
    assert [m["buffer/size"] for m in res.history] == [n0 + 8 * (k + 1) for k in range(3)]
    assert [m["iteration"] for m in res.history] == [0, 1, 2]


def test_new_episodes_continue_the_prefill_ids_and_the_capacity_refreshes_fifo():
    res, prefill_last = run(cfg={"buffer_capacity": 25})
    assert len(res.buffer) == 25                      # 20 prefilled + 24 collected, the oldest 19 gone
    new = res.buffer.data["episode"][-3 * 2 * ENVS:]
    assert new.min() == prefill_last + 1              # the first collected episodes take the next ids


def test_the_loop_builds_its_world_model_trainer_from_the_wm_section_and_logs_every_iteration(monkeypatch):
    built, stats = [], []

    class Recording(WMTrainer):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            built.append(self)

    real_collect = Collector.collect

    def collect(self, policy, steps):
        rows, cstats = real_collect(self, policy, steps)
        stats.append(cstats["reward_per_step"])
        return rows, cstats

    torch.manual_seed(0)
    _, buf = prefilled()
    env = ChainMacroEnv(ENVS, max_steps=2, seed=1)           # episodes end within the run
    monkeypatch.setattr(T, "WMTrainer", Recording)
    monkeypatch.setattr(Collector, "collect", collect)
    logged, bars = [], []
    wm_cfg = {**WM_CFG, "learning_rate": 7e-4, "grad_clip": 3.0, "lambda_flags": 0.5, "lambda_cont": 2.0}
    res = T.train_hlc(env, WorldModel(3, 3, 5, 0.5, [16]), buf, MacroReward(env.layout, "dense"), {**HLC, "iterations": 2},
                      wm_cfg, seed=0, log=lambda k, m: logged.append((k, m)), advance=lambda n, info: bars.append(info))
    (trainer,) = built
    assert trainer.opt.param_groups[0]["lr"] == 7e-4 and (trainer.grad_clip, trainer.lambda_flags, trainer.lambda_cont) == (3.0, 0.5, 2.0)
    assert logged == list(enumerate(res.history))
    assert [m["real/reward_per_step"] for m in res.history] == pytest.approx(stats)
    assert "real/success" in res.history[-1] and "real/return" in res.history[-1]
    assert bars == [f"SR {m['real/success']:.2f} R {m['real/return']:.2f} beta {m['beta_bc']:.2f}" for m in res.history]


def test_the_mf_baseline_starts_from_an_empty_buffer_with_episode_zero():
    torch.manual_seed(0)
    env = ChainMacroEnv(ENVS, seed=1)
    res = T.train_hlc(env, WorldModel(3, 3, 5, 0.5, [16]), MacroBuffer(3, 3), MacroReward(env.layout, "dense"),
                      {**HLC, "algo": "mf", "iterations": 1}, WM_CFG, seed=0)
    assert res.buffer.data["episode"].min() == 0 and len(res.buffer) == 3 * ENVS
    assert np.isfinite(res.history[0]["real/reward_per_step"])


def test_save_history_writes_one_json_line_per_iteration(tmp_path):
    import json

    T.save_history([{"iteration": 0, "wm/loss": 1.5}, {"iteration": 1}], tmp_path / "h.jsonl")
    assert [json.loads(line) for line in (tmp_path / "h.jsonl").read_text().splitlines()] == [
        {"iteration": 0, "wm/loss": 1.5}, {"iteration": 1}]


def test_the_world_model_learns_inside_the_loop_and_the_agent_starts_from_the_prefills_statistics():
    torch.manual_seed(0)
    env, buf = prefilled()
    wm = WorldModel(3, 3, 5, 0.5, [16])
    before = [p.detach().clone() for p in wm.parameters()]
    res = T.train_hlc(env, wm, buf, MacroReward(env.layout, "dense"), {**HLC, "iterations": 1}, WM_CFG, seed=0)
    assert any(not torch.equal(a, b) for a, b in zip(before, res.wm.parameters()))
    assert res.history[0]["wm/loss"] > 0
    # the actor's input statistics: the prefill buffer, then each collected batch
    assert float(res.agent.actor.norm.count) == pytest.approx(5 * ENVS + 2 * ENVS, abs=1)
    again = T.train_hlc(env, WorldModel(3, 3, 5, 0.5, [16]), prefilled()[1], MacroReward(env.layout, "dense"),
                        {**HLC, "iterations": 0}, WM_CFG, seed=0)
    assert float(again.agent.actor.norm.count) == pytest.approx(5 * ENVS, abs=1)


def test_checkpoints_land_every_checkpoint_every_iterations_and_at_the_end(monkeypatch, tmp_path):
    saved = []
    real = T._checkpoint
    monkeypatch.setattr(T, "_checkpoint", lambda wd, ck, it, buf, state: (saved.append((it, state["iteration"], len(state["history"]))), real(wd, ck, it, buf, state)))
    (tmp_path / "every3").mkdir()
    run(cfg={"iterations": 7, "checkpoint_every": 3}, work_dir=tmp_path / "every3")
    assert saved == [(3, 3, 3), (6, 6, 6), (7, 7, 7)]
    saved.clear()
    run(cfg={"iterations": 5}, work_dir=tmp_path)
    assert saved == [(2, 2, 2), (4, 4, 4), (5, 5, 5)]
    sd = torch.load(tmp_path / "hlc_train.pt", weights_only=False)
    assert sd["buffer_file"] == "buffer-5.npz" and len(MacroBuffer.load(tmp_path / "buffer-5.npz")) == 5 * ENVS + 5 * 2 * ENVS
    assert sorted(p.name for p in tmp_path.glob("*.npz")) == ["buffer-5.npz"]      # older resume points' buffers go


def test_a_resume_restores_the_rng_and_history_and_goes_on_from_the_checkpoint(tmp_path):
    run(cfg={"iterations": 2}, work_dir=tmp_path)
    sd = torch.load(tmp_path / "hlc_train.pt", weights_only=False)
    more, _ = run(cfg={"iterations": 3}, work_dir=tmp_path)
    assert more.resumed_from == 2 and [m["iteration"] for m in more.history] == [0, 1, 2]
    assert more.history[:2] == sd["history"]
    # the numpy generator continued from the saved state: the resumed run's WM batches differ from a fresh seed's
    fresh = np.random.default_rng(0)
    resumed = np.random.default_rng(0)
    resumed.bit_generator.state = sd["rng"]
    assert not np.array_equal(fresh.integers(0, 1000, 10), resumed.integers(0, 1000, 10))


def test_an_unknown_algorithm_is_one_line_naming_the_choices():
    env, buf = prefilled()
    with pytest.raises(LucidError, match="hlc.algo is 'dqn'; use one of wm, mf"):
        T.train_hlc(env, WorldModel(3, 3, 5, 0.5, [16]), buf, None, {**HLC, "algo": "dqn"}, WM_CFG)


def test_the_mf_baseline_collects_mf_rollout_steps_per_iteration_without_imagination(monkeypatch):
    calls = {}
    res, _ = run(monkeypatch, cfg={"algo": "mf", "iterations": 2}, calls=calls)
    assert "ac" not in calls and "wm" not in calls           # no WM update, no imagination
    assert [m["real/transitions"] for m in res.history] == [3 * ENVS, 6 * ENVS]  # the prefill is not its data
    assert len(res.buffer) == 5 * ENVS + 6 * ENVS
    assert [m["beta_bc"] for m in res.history] == pytest.approx([0.8, 0.6]) and "actor/bc" in res.history[0]
    assert "mf/clip_frac" in res.history[0] and "mf/return" in res.history[0]


# ---------------------------------------------------------------- mf: returns and loss

def agent(d_c=3, d_f=3):
    """A small agent whose critic is not zero (a fresh one is, by design, which would hide value terms)."""
    torch.manual_seed(0)
    ag = ActorCritic(d_c, d_f, 5, 0.5, ac_config(hidden=[8]))
    g = torch.Generator().manual_seed(2)
    with torch.no_grad():
        for p in ag.critic.parameters():
            p.copy_(torch.randn(p.shape, generator=g))
    return ag


def rollout(T_=3, B=2, done=None, cont=None, task=None):
    g = torch.Generator().manual_seed(1)
    st = {"s_c": torch.randn(T_, B, 3, generator=g), "s_f": torch.zeros(T_, B, 3),
          "s_c_next": torch.randn(T_, B, 3, generator=g), "s_f_next": torch.zeros(T_, B, 3),
          "done": torch.zeros(T_, B) if done is None else done, "cont": torch.ones(T_, B) if cont is None else cont}
    return st, torch.randn(T_, B, generator=g), torch.zeros(T_, B, dtype=torch.bool) if task is None else task


def test_real_returns_cut_the_value_after_a_completed_task_but_bootstrap_a_time_out():
    done = torch.tensor([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])      # both columns end at t = 1
    task = torch.tensor([[False, False], [True, False], [False, False]])  # column 0 completed, column 1 timed out
    st, reward, task = rollout(done=done, task=task)
    ag = agent()
    ag.scale.p_low, ag.scale.p_high = -2.0, 3.0            # a return scale of about 5 from earlier rollouts
    ret, adv, scale = MF.real_returns(ag, st, reward, task, gamma=0.9, lam=0.8)
    v_next = ag.critic.value(st["s_c_next"], st["s_f_next"]).detach()
    v = ag.critic.value(st["s_c"], st["s_f"]).detach()
    assert v_next.abs().min() > 1e-3 and v.abs().min() > 1e-3 and scale != 1.0   # the value terms show
    assert ret[1, 0] == pytest.approx(float(reward[1, 0]))                        # success: no future value
    assert ret[1, 1] == pytest.approx(float(reward[1, 1] + 0.9 * v_next[1, 1]))   # time-out: v of the true last state
    assert ret[2, 0] == pytest.approx(float(reward[2, 0] + 0.9 * v_next[2, 0]))   # the last step bootstraps
    # before the end the trace mixes v(s_{t+1}) and the next return
    assert ret[0, 0] == pytest.approx(float(reward[0, 0] + 0.9 * (0.2 * v_next[0, 0] + 0.8 * ret[1, 0])))
    expect = lambda_returns(reward, st["cont"] * torch.tensor([[1.0, 1.0], [0.0, 1.0], [1.0, 1.0]]),
                            torch.cat([v_next[:1], v_next]), 0.9, 0.8, done=done)
    assert torch.allclose(ret, expect)
    assert scale == pytest.approx(ag.scale.scale) and torch.allclose(adv, (ret - v) / scale)


def test_the_task_flag_alone_does_not_cut_a_transition_that_did_not_end():
    task = torch.tensor([[True, False], [False, False], [False, False]])   # flagged, but not done
    st, reward, task = rollout(task=task)
    ag = agent()
    ret, _, _ = MF.real_returns(ag, st, reward, task, gamma=0.9, lam=0.8)
    v_next = ag.critic.value(st["s_c_next"], st["s_f_next"]).detach()
    assert ret[0, 0] == pytest.approx(float(reward[0, 0] + 0.9 * (0.2 * v_next[0, 0] + 0.8 * ret[1, 0])))


def test_a_fall_ends_the_trace_without_value_whatever_the_task_flag():
    cont = torch.tensor([[1.0, 1.0], [0.0, 1.0], [1.0, 1.0]])
    done = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    st, reward, task = rollout(done=done, cont=cont, task=torch.ones(3, 2, dtype=torch.bool))
    ret, _, _ = MF.real_returns(agent(), st, reward, task, gamma=0.9, lam=0.8)
    assert ret[1, 0] == pytest.approx(float(reward[1, 0]))


def test_the_surrogate_clips_the_ratio_in_the_direction_of_the_advantage_and_adds_entropy():
    old = torch.full((4,), -0.7)                          # ratios are exp(log_prob - old)
    logp = torch.log(torch.tensor([1.5, 1.5, 0.5, 1.0])) + old
    adv = torch.tensor([1.0, -1.0, -1.0, 2.0])
    ent = torch.tensor([0.5, 0.5, 0.5, 0.5])
    loss, frac = MF.surrogate_loss(logp, old, adv, ent, clip=0.2, entropy_coef=0.1)
    # min(r a, clip(r) a): 1.2 (clipped), -1.5 (not clipped: the pessimistic side), -0.8, 2.0
    assert float(loss) == pytest.approx(-((1.2 - 1.5 - 0.8 + 2.0) / 4 + 0.1 * 0.5))
    assert float(frac) == pytest.approx(0.75)
    logp = logp.clone().requires_grad_(True)
    MF.surrogate_loss(logp, old, adv, ent, 0.2, 0.1)[0].backward()
    assert logp.grad[0] == 0.0 and logp.grad[2] == 0.0 and logp.grad[1] != 0.0   # clipped terms carry no gradient
    more_entropy, _ = MF.surrogate_loss(logp.detach(), old, adv, ent + 1.0, 0.2, 0.1)
    assert float(MF.surrogate_loss(old, old, adv, ent, 0.2, 0.0)[0]) == pytest.approx(-float(adv.mean()))
    assert float(more_entropy) == pytest.approx(float(loss) - 0.1)


def test_task_done_reads_the_all_done_flag_or_every_subtask_flag():
    f = torch.tensor([[[1.0, 0.0, 1.0]], [[1.0, 1.0, 0.0]]])          # (T=2, B=1, 3)
    with_flag = SimpleNamespace(env=SimpleNamespace(layout=SimpleNamespace(task_flag=2, subtask_flags=(0, 1))))
    without = SimpleNamespace(env=SimpleNamespace(layout=SimpleNamespace(task_flag=None, subtask_flags=(0, 1))))
    assert MF.PPOTrainer._task_done(with_flag, {"s_f_next": f}).flatten().tolist() == [True, False]
    assert MF.PPOTrainer._task_done(without, {"s_f_next": f}).flatten().tolist() == [False, True]


def test_ppo_config_takes_its_fields_from_the_hlc_section():
    c = ppo_config(mf_rollout=5, mf_clip=0.1, gamma=0.5, actor_lr=1.0)
    assert (c.mf_rollout, c.mf_clip, c.gamma, c.mf_epochs) == (5, 0.1, 0.5, base_config()["hlc"]["mf_epochs"])


def _tensors(tree, path=""):
    """{path: tensor} of every tensor in a nest of dicts and lists (state dicts, optimiser states)."""
    if isinstance(tree, torch.Tensor):
        return {path: tree}
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, (list, tuple)) else ()
    return {k: v for key, sub in items for k, v in _tensors(sub, f"{path}/{key}").items()}


def test_a_run_stopped_at_a_checkpoint_and_resumed_commits_the_same_models_as_one_that_was_not(tmp_path):
    """Exact resume: the checkpoint carries the envs mid-episode and the collector's bookkeeping
    besides the models, buffer and random streams, so the two runs are the same computation."""
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    small = {"buffer_capacity": 30}                            # FIFO evicts: the buffer size is not the real count
    straight, _ = run(cfg={**small, "iterations": 5}, work_dir=tmp_path / "a")
    run(cfg={**small, "iterations": 3}, work_dir=tmp_path / "b")   # ends with its iteration-3 checkpoint
    calls = []
    resumed, _ = run(cfg={**small, "iterations": 5}, work_dir=tmp_path / "b", advance=lambda n, info="": calls.append((n, info)))
    assert resumed.resumed_from == 3 and calls[0] == (3, "resumed") and len(calls) == 3   # the bar starts at 3
    assert [n for n, _ in calls[1:]] == [1, 1]
    expect = [f"SR {m.get('real/success', 0):.2f} R {m.get('real/return', 0):.2f} beta {m['beta_bc']:.2f}"
              for m in resumed.history[3:]]
    assert [info for _, info in calls[1:]] == expect
    a = _tensors({"agent": straight.agent.state_dict(), "wm": straight.wm.state_dict()})
    b = _tensors({"agent": resumed.agent.state_dict(), "wm": resumed.wm.state_dict()})
    assert a.keys() == b.keys() and len(a) > 10
    assert [k for k in a if not torch.equal(a[k], b[k])] == []
    assert straight.history == resumed.history
    assert all(np.array_equal(straight.buffer.data[k], resumed.buffer.data[k]) for k in straight.buffer.data)


def _mf_iterate(monkeypatch, beta, envs=4, **cfg):
    """One PPOTrainer.iterate on the chain env; records every optimiser step's loss and the loss terms."""
    env = ChainMacroEnv(envs, seed=0)
    ag = agent()
    ag.cfg = ac_config(hidden=[8], slow_critic_weight=0.25)
    seen = {"steps": [], "critic_weight": [], "returns": []}
    step = ag._step

    def record_step(opt, params, loss, clip):
        seen["steps"].append(("actor" if opt is ag.actor_opt else "critic", float(loss.detach())))
        return step(opt, params, loss, clip)

    real_critic_loss, real_returns = MF.critic_loss, MF.real_returns
    monkeypatch.setattr(ag, "_step", record_step)
    monkeypatch.setattr(MF, "critic_loss", lambda *a: (seen["critic_weight"].append(a[-1]), real_critic_loss(*a))[1])
    monkeypatch.setattr(MF, "real_returns", lambda *a: (lambda out: (seen["returns"].append(out[0]), out)[1])(real_returns(*a)))
    monkeypatch.setattr(MF, "surrogate_loss", lambda *a: (torch.tensor(2.0, requires_grad=True), torch.tensor(0.5)))
    monkeypatch.setattr(MF, "bc_loss", lambda dist, oracle, heads: torch.tensor(3.0, requires_grad=True))
    trainer = MF.PPOTrainer(ag, ppo_config(**{"mf_rollout": 3, "mf_epochs": 2, "mf_minibatches": 2, **cfg}))
    rows, m = trainer.iterate(Collector(env, MacroReward(env.layout, "dense")), beta)
    return rows, m, seen


def test_ppo_takes_epochs_x_minibatches_critic_then_actor_steps_with_the_bc_term_weighted_by_beta(monkeypatch):
    rows, m, seen = _mf_iterate(monkeypatch, beta=0.5)
    # 3 steps x 4 envs = 12 transitions, minibatches of 6: 2 per epoch, 2 epochs; critic, then actor
    assert [kind for kind, _ in seen["steps"]] == ["critic", "actor"] * 4
    assert [loss for kind, loss in seen["steps"] if kind == "actor"] == pytest.approx([2.0 + 0.5 * 3.0] * 4)
    assert seen["critic_weight"] == [0.25] * 4                      # the config's slow-critic weight
    assert m["actor/bc"] == 3.0 and m["actor/loss"] == pytest.approx(3.5) and m["mf/clip_frac"] == 0.5
    assert m["critic/grad_norm"] >= 0 and m["actor/grad_norm"] >= 0 and np.isfinite(m["actor/entropy"])
    ret = seen["returns"][0]
    assert m["mf/return"] == pytest.approx(float(ret[0].mean())) and m["return_scale"] > 0
    assert m["real/reward_per_step"] == pytest.approx(float(rows_reward(rows)))
    assert len(rows["s_c"]) == 12 and rows["s_c"].shape == (12, 3)


def rows_reward(rows):
    env = ChainMacroEnv(1)
    from lucid_cli.hlc.distribution import HLAction

    reward = MacroReward(env.layout, "dense")
    a = HLAction(rows["skill"], torch.zeros(len(rows["skill"])), rows["offset"], rows["gate"])
    return reward(rows["s_c"], rows["s_f"], a, rows["s_c_next"], rows["s_f_next"]).mean()


def test_ppo_without_bc_leaves_the_bc_term_out(monkeypatch):
    _, m, seen = _mf_iterate(monkeypatch, beta=0.0)
    assert "actor/bc" not in m
    assert [loss for kind, loss in seen["steps"] if kind == "actor"] == pytest.approx([2.0] * 4)


def test_ppo_minibatches_cover_the_rollout_once_per_epoch(monkeypatch):
    _, _, seen = _mf_iterate(monkeypatch, beta=0.0, mf_minibatches=3, mf_epochs=1)   # 12 / 3 = 4 per minibatch
    assert [kind for kind, _ in seen["steps"]] == ["critic", "actor"] * 3


def test_ppo_trains_on_single_transition_minibatches_when_asked(monkeypatch):
    _, _, seen = _mf_iterate(monkeypatch, beta=0.0, mf_minibatches=12, mf_epochs=1)    # 12 transitions
    assert [kind for kind, _ in seen["steps"]] == ["critic", "actor"] * 12


def test_ppo_leaves_out_a_remainder_too_small_for_a_minibatch(monkeypatch):
    # 11 envs x 1 step, 3 minibatches of 3: the last 2 shuffled transitions wait for the next epoch
    _, _, seen = _mf_iterate(monkeypatch, beta=0.0, envs=11, mf_rollout=1, mf_minibatches=3, mf_epochs=1)
    assert [kind for kind, _ in seen["steps"]] == ["critic", "actor"] * 3


class StatelessChain:
    """The chain env behind a wrapper that cannot give its state (like an env of another project)."""

    def __init__(self, envs):
        self._env = ChainMacroEnv(envs, seed=1)

    def __getattr__(self, name):
        if name in ("state_dict", "load_state_dict"):
            raise AttributeError(name)
        return getattr(self._env, name)


def test_an_env_without_state_resumes_from_fresh_resets(tmp_path):
    torch.manual_seed(0)
    _, buf = prefilled()
    cfg = {**HLC, "iterations": 2, "checkpoint_every": 2}
    reward = MacroReward(ChainMacroEnv.layout, "dense")
    T.train_hlc(StatelessChain(ENVS), WorldModel(3, 3, 5, 0.5, [16]), buf, reward, cfg, WM_CFG, seed=0, work_dir=tmp_path)
    assert torch.load(tmp_path / "hlc_train.pt", weights_only=False)["env_state"] is None
    more = T.train_hlc(StatelessChain(ENVS), WorldModel(3, 3, 5, 0.5, [16]), prefilled()[1], reward, {**cfg, "iterations": 3},
                       WM_CFG, seed=0, work_dir=tmp_path)
    assert more.resumed_from == 2 and len(more.history) == 3
