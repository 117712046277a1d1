"""HLC learner pieces: returns, discounting, return scale, two-hot, actor loss, BC, schedule."""

import math

import pytest
import torch

from helpers import ac_config
from lucid_cli.hlc.actor_critic import Actor, Critic, actor_loss, bc_loss, critic_loss, make_slow
from lucid_cli.hlc.distribution import ActionDist, HLAction
from lucid_cli.hlc.returns import ReturnScale, TwoHot, discount_weights, lambda_returns, symexp, symlog
from lucid_cli.hlc.train import beta_bc


def test_lambda_returns_match_a_hand_computed_example():
    reward = torch.tensor([[1.0], [2.0]])
    cont = torch.tensor([[1.0], [0.5]])
    value = torch.tensor([[0.0], [1.0], [3.0]])
    ret = lambda_returns(reward, cont, value, gamma=0.9, lam=0.5)
    # V_1 = 2 + 0.9*0.5*(0.5*3 + 0.5*3) = 3.35;  V_0 = 1 + 0.9*1*(0.5*1 + 0.5*3.35) = 2.9575
    assert ret[:, 0].tolist() == pytest.approx([2.9575, 3.35])


def test_lambda_one_is_the_discounted_sum_and_lambda_zero_is_td0():
    reward = torch.tensor([[1.0], [1.0], [1.0]])
    cont = torch.ones(3, 1)
    value = torch.tensor([[5.0], [6.0], [7.0], [10.0]])
    mc = lambda_returns(reward, cont, value, gamma=0.5, lam=1.0)
    assert float(mc[0]) == pytest.approx(1 + 0.5 + 0.25 + 0.125 * 10)
    td = lambda_returns(reward, cont, value, gamma=0.5, lam=0.0)
    assert td[:, 0].tolist() == pytest.approx([1 + 0.5 * 6, 1 + 0.5 * 7, 1 + 0.5 * 10])


def test_discount_weights_are_cumulative_continuation_products():
    cont = torch.tensor([[1.0], [0.5], [0.2]])
    w = discount_weights(cont, gamma=0.9)
    assert w[:, 0].tolist() == pytest.approx([1.0, 0.9, 0.9 * 0.9 * 0.5])


def test_return_scale_tracks_the_p5_p95_spread_by_ema_from_zero():
    s = ReturnScale(decay=0.99)
    x = torch.linspace(0, 100, 101)  # P5 = 5, P95 = 95
    s.update(x)
    assert s.scale == 1.0  # the EMA spread is 0.9 after one update: S = max(1, ...)
    for n in range(2, 4):
        s.update(x)
        assert s.p_high == pytest.approx(95 * (1 - 0.99**n), rel=1e-5)
        assert s.p_low == pytest.approx(5 * (1 - 0.99**n), rel=1e-5)
    for _ in range(997):
        s.update(x)
    assert s.scale == pytest.approx(90 * (1 - 0.99**1000), rel=1e-4)


def test_twohot_round_trips_values_across_magnitudes():
    th = TwoHot(255, -20, 20)
    x = torch.tensor([-3e4, -123.4, -1.0, -0.01, 0.0, 0.3, 2.0, 57.0, 8e5])
    code = th.encode(x)
    assert code.shape == (9, 255)
    assert torch.allclose(code.sum(-1), torch.ones(9))
    assert int((code > 0).sum(-1).max()) <= 2
    back = th.decode(code, probs=True)
    assert torch.allclose(back, x, rtol=1e-4, atol=1e-5)
    assert torch.allclose(symexp(symlog(x)), x, rtol=1e-5)


def test_critic_starts_at_zero_and_fits_a_target():
    c = Critic(3, 2, [32], bins=255)
    s_c, s_f = torch.randn(64, 3), torch.zeros(64, 2)
    assert c.value(s_c, s_f).abs().max() < 1e-5  # zero-initialized output layer: uniform bins, mean 0
    slow = make_slow(c)
    opt = torch.optim.Adam(c.parameters(), lr=1e-2)
    target = torch.full((64,), 7.0)
    for _ in range(200):
        loss, _ = critic_loss(c, slow, s_c, s_f, target, torch.ones(64), slow_weight=0.0)
        opt.zero_grad(); loss.backward(); opt.step()
    assert float(c.value(s_c, s_f).detach().mean()) == pytest.approx(7.0, rel=0.05)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_actor_loss_moves_the_log_prob_with_the_advantage_sign(sign):
    torch.manual_seed(0)
    actor = Actor(3, 2, 5, 0.5, [32])
    s_c, s_f = torch.randn(16, 3), torch.zeros(16, 2)
    a = actor(s_c, s_f).sample()
    before = actor(s_c, s_f).log_prob_parts(a)
    opt = torch.optim.SGD(actor.parameters(), lr=0.05)
    for _ in range(5):
        loss, _ = actor_loss(actor(s_c, s_f), a, torch.full((16,), sign), torch.ones(16), entropy_coef=0.0)
        opt.zero_grad(); loss.backward(); opt.step()
    after = actor(s_c, s_f).log_prob_parts(a)
    for part in ("skill", "offset", "gate"):  # REINFORCE moves every component
        assert sign * float((after[part] - before[part]).detach().mean()) > 0, part


def test_tanh_offset_stays_in_bounds_and_log_prob_is_a_density():
    torch.manual_seed(0)
    d = ActionDist(torch.zeros(1, 5), torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1), offset_max=0.5)
    a = d.sample()
    assert a.offset.abs().max() <= 0.5
    # integrate p(offset_x) over (-0.5, 0.5) numerically for a 1-D slice of the 2-D Gaussian
    xs = torch.linspace(-0.4999, 0.4999, 20001)
    u = torch.atanh(xs / 0.5)
    act = HLAction(torch.zeros(len(xs), dtype=torch.long), torch.stack([u, torch.zeros_like(u)], -1), torch.stack([xs, torch.zeros_like(xs)], -1), torch.zeros(len(xs)))
    dd = ActionDist(torch.zeros(len(xs), 5), torch.zeros(len(xs), 2), torch.zeros(len(xs), 2), torch.zeros(len(xs)), 0.5)
    lp = dd.log_prob_parts(act)["offset"]
    # p(x, y=0) = p_x(x) p_y(0); divide out p_y(0) and integrate over x
    py0 = dd.offset.log_prob(torch.zeros(1, 2))[0, 1] - math.log(0.5)
    mass = torch.trapezoid((lp - py0).exp(), xs)
    assert float(mass) == pytest.approx(1.0, abs=2e-3)


def test_bc_loss_alone_makes_the_skill_head_copy_the_oracle():
    torch.manual_seed(0)
    actor = Actor(3, 2, 5, 0.5, [32])
    s_c, s_f = torch.randn(256, 3), torch.zeros(256, 2)
    oracle = (s_c[:, 0] > 0).long() * 2 + (s_c[:, 1] > 0).long()  # a geometric rule over 4 skills
    opt = torch.optim.Adam(actor.parameters(), lr=3e-3)
    for _ in range(300):
        loss = bc_loss(actor(s_c, s_f), oracle, "skill")
        opt.zero_grad(); loss.backward(); opt.step()
    agree = (actor(s_c, s_f).skill.probs.argmax(-1) == oracle).float().mean()
    assert float(agree) > 0.95


def test_bc_loss_on_all_heads_makes_the_mode_the_oracles_action():
    """hlc.bc_heads all: the deterministic action becomes psi's skill, no offset, the gate open
    (the oracle's evaluation action); on the skill head alone the gate and offset stay untrained."""
    torch.manual_seed(0)
    s_c, s_f = torch.randn(256, 3), torch.zeros(256, 2)
    oracle = (s_c[:, 0] > 0).long() * 2 + (s_c[:, 1] > 0).long()
    for heads in ("skill", "all"):
        torch.manual_seed(1)
        actor = Actor(3, 2, 5, 0.5, [32])
        with torch.no_grad():
            actor.net[-1].bias[-1] = -1.0   # an untrained gate leaning closed, as the demo's HLC ended
        opt = torch.optim.Adam(actor.parameters(), lr=3e-3)
        for _ in range(300):
            loss = bc_loss(actor(s_c, s_f), oracle, heads)
            opt.zero_grad(); loss.backward(); opt.step()
        a = actor.act(s_c, s_f, deterministic=True)
        assert float((a.skill == oracle).float().mean()) > 0.95
        if heads == "all":
            assert float(a.gate.mean()) == 1.0 and float(a.offset.abs().max()) < 0.02
        else:
            assert float(a.gate.mean()) < 0.5


def test_beta_bc_anneals_linearly_to_zero():
    assert [beta_bc(k, 1.0, 4) for k in range(6)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    assert beta_bc(0, 1.0, 0) == 0.0


class _CoinFlipWM:
    """A world model that keeps s^c and predicts every flag as a fair coin."""

    def predict(self, s_c, s_f, skill, offset, gate):
        return {"s_c": s_c, "flag_prob": torch.full_like(s_f, 0.5), "cont": torch.ones(len(s_c))}


def test_imagined_placed_and_done_flags_stay_set_so_a_bonus_is_paid_once():
    from lucid_cli.hlc.dreamer import imagine
    from lucid_cli.macro.reward import MacroLayout, MacroReward

    layout = MacroLayout(("x", "y", "z"), ("near", "placed_0", "placed_1", "all_done"), subtask_flags=(1, 2), task_flag=3)
    reward = MacroReward(layout, "sparse")
    actor = Actor(3, 4, 5, 0.5, [16])
    s_f = torch.tensor([[0.0, 1.0, 0.0, 0.0]]).repeat(256, 1)  # object 0 already placed
    traj = imagine(_CoinFlipWM(), actor, torch.zeros(256, 3), s_f, 12, reward, generator=torch.Generator().manual_seed(0))
    flags = traj["s_f"]  # (13, 256, 4)
    assert bool((flags[:, :, 1] == 1).all())                                    # placed stays placed
    assert bool((flags[1:, :, 2] >= flags[:-1, :, 2]).all())                    # placed_1 never un-sets
    assert bool((flags[1:, :, 3] >= flags[:-1, :, 3]).all())
    assert 0.3 < float(flags[1:, :, 0].mean()) < 0.7                           # non-sticky flags still flip
    paid = traj["reward"].sum(0)                                                # subtask + task bonus
    assert float(paid.max()) <= 2.0 + 1e-6                                      # object 1 once, the task once


def _imagined_batch(q=4, b=64, seed=0):
    """A hand-made imagined trajectory with returns spread wide enough that S > 1 (Eq. 9)."""
    g = torch.Generator().manual_seed(seed)
    actor = Actor(3, 4, 5, 0.5, [16])
    acts = [actor(torch.zeros(b, 3), torch.zeros(b, 4)).sample() for _ in range(q)]
    return {
        "s_c": torch.randn(q + 1, b, 3, generator=g), "s_f": torch.zeros(q + 1, b, 4),
        "action": HLAction(*(torch.stack([getattr(a, f) for a in acts]) for f in ("skill", "u", "offset", "gate"))),
        "reward": 500.0 * torch.randn(q, b, generator=g), "cont": torch.ones(q, b),
    }


def test_imagined_update_feeds_the_actor_return_minus_value_over_the_return_scale(monkeypatch):
    """Eq. 9's advantage: (R^lambda - v(s_t)) / max(1, S), with v from the critic before its step."""
    import copy

    import lucid_cli.hlc.dreamer as D

    agent = D.ActorCritic(3, 4, 5, 0.5, ac_config(hidden=(16, 16)))
    with torch.no_grad():  # a critic whose values are not all zero (its output layer starts at 0)
        agent.critic.net[-1].weight.normal_(0.0, 1.0, generator=torch.Generator().manual_seed(5))
    traj = _imagined_batch()
    traj["cont"][1, :8] = 0.0  # a few imagined episodes end
    with torch.no_grad():
        v = agent.critic.value(traj["s_c"], traj["s_f"])
    assert float(v.abs().min()) > 0
    ret = lambda_returns(traj["reward"], traj["cont"], v, agent.cfg.gamma, agent.cfg.lambda_ret)
    scale = copy.deepcopy(agent.scale).update(ret)
    assert scale > 1.5  # so dividing and multiplying by it differ
    seen = {}
    real = D.actor_loss

    def spy(dist, a, adv, w, entropy_coef):
        seen["adv"] = adv.clone()
        return real(dist, a, adv, w, entropy_coef)

    monkeypatch.setattr(D, "actor_loss", spy)
    m = agent.update_imagined(traj)
    torch.testing.assert_close(seen["adv"], (ret - v[:4]) / scale)
    assert m["imagined/return"] == pytest.approx(float(ret[0].mean()), rel=1e-5)
    assert m["imagined/reward"] == pytest.approx(float(traj["reward"].sum(0).mean()), rel=1e-5)  # per episode
    assert m["imagined/cont"] == pytest.approx(float(traj["cont"].mean()))
    assert m["imagined/value"] == pytest.approx(float(v[0].mean()), rel=1e-5)
    assert m["return_scale"] == pytest.approx(scale)
    assert "actor/bc" not in m  # no BC term unless beta_BC > 0, even with the oracle given
    assert "actor/bc" not in agent.update_imagined(traj, start_oracle=torch.zeros(64, dtype=torch.long))


def test_imagined_update_reports_its_terms_weights_the_slow_critic_and_clones_the_oracle_from_s0():
    """The critic's slow-critic weight comes from the config; the BC term (beta > 0) is the
    cross-entropy of the skill head at the real start states s_0 against the oracle."""
    import lucid_cli.hlc.dreamer as D

    traj = _imagined_batch()
    traj["s_f"] = torch.bernoulli(torch.full((5, 64, 4), 0.5), generator=torch.Generator().manual_seed(3))
    oracle = torch.randint(0, 5, (64,), generator=torch.Generator().manual_seed(4))
    agent = D.ActorCritic(3, 4, 5, 0.5, ac_config(hidden=(16, 16), slow_critic_weight=0.0, gamma=1.0))  # d_t = 1
    with torch.no_grad():
        want_bc = float(bc_loss(agent.actor(traj["s_c"][0], traj["s_f"][0]), oracle, "skill"))
    m = agent.update_imagined(traj, start_oracle=oracle, beta_bc=0.5)
    assert m["actor/bc"] == pytest.approx(want_bc, rel=1e-5)
    assert m["critic/grad_norm"] > 0 and m["actor/grad_norm"] > 0
    assert m["critic/loss"] == pytest.approx(m["critic/ce"], rel=1e-5)  # slow weight 0: no slow-critic term


def test_ac_config_from_the_hlc_section_takes_its_fields_and_ignores_the_rest():
    from lucid_cli.config import base_config
    from lucid_cli.hlc.dreamer import ACConfig

    cfg = ACConfig.from_config({**base_config()["hlc"], "hidden": [16, 8], "gamma": 0.9})
    assert cfg.hidden == (16, 8) and cfg.gamma == 0.9   # hidden as a tuple, the field's type (YAML gives a list)
    assert not hasattr(cfg, "iterations")


def test_actor_critic_takes_its_bins_and_learning_rates_from_the_config():
    from lucid_cli.hlc.dreamer import ActorCritic

    ag = ActorCritic(3, 4, 5, 0.5, ac_config(hidden=(8,), critic_bins=41, actor_lr=5e-4, critic_lr=2e-3))
    assert ag.critic.twohot.bins.numel() == 41
    assert [g["lr"] for g in ag.actor_opt.param_groups] == [5e-4]  # not Adam's default 1e-3
    assert [g["lr"] for g in ag.critic_opt.param_groups] == [2e-3]
    assert ag.actor_opt.param_groups[0]["eps"] == ag.critic_opt.param_groups[0]["eps"] == 1e-5  # DreamerV3


def test_a_non_finite_imagined_loss_stops_with_the_knobs_to_lower():
    from lucid_cli.errors import LucidError
    from lucid_cli.hlc.dreamer import ActorCritic

    ag = ActorCritic(3, 4, 5, 0.5, ac_config(hidden=(8,)))
    traj = _imagined_batch()
    traj["reward"][0, 0] = float("nan")
    before = [p.clone() for p in ag.critic.parameters()]
    with pytest.raises(LucidError, match=r"^HLC actor or critic loss became NaN/inf; lower hlc.actor_lr / hlc.critic_lr "
                                         r"\(the last checkpoint in the stage's work folder is kept\)$"):
        ag.update_imagined(traj)
    assert all(torch.equal(a, b) for a, b in zip(before, ag.critic.parameters()))  # no step was taken


def test_a_saved_actor_rebuilds_from_its_spec_and_a_file_that_does_not_fit_says_how_to_rebuild(tmp_path):
    from lucid_cli.errors import ArtifactError

    actor = Actor(3, 4, 5, 0.5, [8])
    actor.save(tmp_path / "actor.pt")
    back = Actor.load(tmp_path / "actor.pt")
    assert back.spec() == actor.spec() and all(torch.equal(a, b) for a, b in zip(actor.state_dict().values(), back.state_dict().values()))
    ckpt = torch.load(tmp_path / "actor.pt", weights_only=True)
    ckpt["spec"]["hidden"] = [16]                                   # an older layout under a newer spec
    torch.save(ckpt, tmp_path / "old.pt")
    with pytest.raises(ArtifactError, match=r"HLC actor .*old.pt does not fit this version's Actor .*lucid run --stage hlc_train --force"):
        Actor.load(tmp_path / "old.pt")
