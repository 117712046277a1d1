"""The HLC's equations (lucid_cli/hlc/: returns Eq. 7-9, the action distribution, actor and critic
losses) on hand-computed cases. Issue 13: a deliberately wrong equation must fail a test."""

import math

import pytest
import torch

from lucid_cli.hlc.actor_critic import Actor, Critic, actor_loss, bc_loss, critic_loss, ema_update, make_slow, twohot_ce
from lucid_cli.hlc.distribution import UNIMIX, ActionDist, HLAction, offset_to_u
from lucid_cli.hlc.returns import ReturnScale, TwoHot, discount_weights, lambda_returns, symexp, symlog


# --- returns -----------------------------------------------------------------------------------

def test_symlog_and_symexp_are_odd_log1p_and_expm1():
    """symlog(x) = sign(x) log(1 + |x|), symexp its inverse, on exact values."""
    x = torch.tensor([-(math.e - 1), 0.0, math.e ** 2 - 1])
    assert symlog(x).tolist() == pytest.approx([-1.0, 0.0, 2.0], abs=1e-6)
    assert symexp(torch.tensor([-1.0, 0.0, 2.0])).tolist() == pytest.approx(x.tolist(), rel=1e-6)


def test_twohot_splits_weight_linearly_between_neighbouring_symlog_bins():
    """bins [-2, -1, 0, 1, 2] in symlog space: symlog(x) = 0.25 -> 0.75 on bin 0, 0.25 on bin 1; ends clamp."""
    th = TwoHot(5, -2.0, 2.0)
    x = torch.tensor([math.expm1(0.25), math.e - 1, -math.expm1(1.5), 1e6, -1e6])
    code = th.encode(x)
    expected = torch.tensor([[0, 0, 0.75, 0.25, 0], [0, 0, 0, 1.0, 0], [0.5, 0.5, 0, 0, 0],
                             [0, 0, 0, 0, 1.0], [1.0, 0, 0, 0, 0]])
    assert torch.allclose(code, expected, atol=1e-6)
    # a (Q, B) block encodes to (Q, B, bins)
    assert th.encode(torch.zeros(3, 2)).shape == (3, 2, 5)
    d = TwoHot()
    assert d.bins.shape == (255,) and d.bins[0] == -20.0 and d.bins[-1] == 20.0


def test_twohot_decode_is_symexp_of_the_expected_bin_under_softmax():
    """Logits are softmaxed (uniform logits -> mean bin 0 -> 0); given probs are used as they are."""
    th = TwoHot(5, -2.0, 2.0)
    assert th.decode(torch.zeros(2, 5)).tolist() == pytest.approx([0.0, 0.0], abs=1e-6)
    logits = torch.tensor([0.0, 0.0, 0.0, math.log(3.0), 0.0])  # probs (1, 1, 1, 3, 1) / 7
    assert float(th.decode(logits)) == pytest.approx(math.expm1((-2 - 1 + 3 + 2) / 7), rel=1e-5)
    p = torch.tensor([0.0, 0.0, 0.5, 0.5, 0.0])
    assert float(th.decode(p, probs=True)) == pytest.approx(math.expm1(0.5), rel=1e-6)


def test_lambda_returns_stop_at_a_terminal_and_are_per_column():
    """zeta_t = 0 removes every bootstrap term beyond t; each batch column is independent."""
    reward = torch.tensor([[1.0, 0.0], [2.0, 1.0]])
    cont = torch.tensor([[0.0, 1.0], [1.0, 1.0]])
    value = torch.tensor([[9.0, 0.0], [9.0, 2.0], [9.0, 4.0]])
    ret = lambda_returns(reward, cont, value, gamma=0.5, lam=0.5)
    assert ret[0, 0] == 1.0  # terminal at t=0: only r_0
    v1 = 1 + 0.5 * 4
    assert ret[:, 1].tolist() == pytest.approx([0 + 0.5 * (0.5 * 2 + 0.5 * v1), v1])


def test_lambda_returns_restart_the_trace_where_a_real_episode_ended():
    """done[t] (a row running on into the next episode): V_t bootstraps from v(s_{t+1}) alone,
    never from the next episode's V_{t+1}; cont still scales it."""
    reward = torch.tensor([[1.0], [2.0], [3.0]])
    cont = torch.tensor([[1.0], [0.5], [1.0]])
    value = torch.tensor([[0.0], [4.0], [6.0], [8.0]])
    done = torch.tensor([[0.0], [1.0], [0.0]])
    ret = lambda_returns(reward, cont, value, gamma=0.5, lam=0.5, done=done)
    v2 = 3 + 0.5 * 8
    v1 = 2 + 0.5 * 0.5 * 6  # (1 - lam) v + lam v with v = v(s_2): the trace restarted
    v0 = 1 + 0.5 * (0.5 * 4 + 0.5 * v1)
    assert ret[:, 0].tolist() == pytest.approx([v0, v1, v2])
    assert lambda_returns(reward, cont, value, 0.5, 0.5, done=torch.zeros(3, 1)).tolist() == \
        lambda_returns(reward, cont, value, 0.5, 0.5).tolist()


def test_discount_weights_per_column_and_first_step_always_one():
    """d_0 = 1 whatever zeta_0; d_t = prod_{k<t} gamma zeta_k per column."""
    cont = torch.tensor([[0.0, 1.0], [1.0, 0.5], [1.0, 1.0]])
    w = discount_weights(cont, gamma=0.5)
    assert w.tolist() == [[1.0, 1.0], [0.0, 0.5], [0.0, 0.125]]


def test_return_scale_uses_p5_and_p95_and_survives_a_checkpoint():
    """Defaults decay 0.99, P5/P95; state_dict restores the EMAs (resumed training keeps its scale)."""
    s = ReturnScale()
    assert (s.decay, s.low, s.high) == (0.99, 0.05, 0.95)
    x = torch.linspace(0, 100, 101).reshape(101, 1)
    s.update(x)
    assert (s.p_low, s.p_high) == (pytest.approx(0.05), pytest.approx(0.95))
    fast = ReturnScale(decay=0.0)
    assert fast.update(x) == pytest.approx(90.0)  # no memory: S = P95 - P5
    r = ReturnScale()
    r.load_state_dict(fast.state_dict())
    assert r.scale == pytest.approx(90.0) and r.state_dict() == fast.state_dict()
    assert ReturnScale(decay=0.0).update(torch.zeros(10)) == 1.0  # never below 1


# --- the action distribution ---------------------------------------------------------------

def _dist(skill_logits, mean, std_raw, gate_logit, offset_max=0.5):
    t = lambda v: torch.tensor(v, dtype=torch.float32)
    return ActionDist(t(skill_logits), t(mean), t(std_raw), t(gate_logit), offset_max)


def test_skill_and_gate_mix_one_percent_uniform():
    """p(c) = 0.99 softmax + 0.01 / N; p(gate) = 0.99 sigmoid + 0.005 (DreamerV3 unimix)."""
    assert UNIMIX == 0.01
    d = _dist([[100.0, 0.0, 0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]], [-100.0])
    assert d.skill.probs[0].tolist() == pytest.approx([0.99 + 0.0025, 0.0025, 0.0025, 0.0025], rel=1e-5)
    assert float(d.gate.probs[0]) == pytest.approx(0.005, rel=1e-5)
    d = _dist([[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]], [0.0])
    assert float(d.gate.probs[0]) == pytest.approx(0.5) and d.skill.probs[0].tolist() == pytest.approx([0.5, 0.5])


def test_offset_std_is_bounded_sigmoid_and_offset_is_squashed():
    """std = 0.9 sigmoid(x + 2) + 0.1 in [0.1, 1]; offset = offset_max tanh(u)."""
    d = _dist([[0.0, 0.0]], [[0.3, -0.3]], [[-2.0, 100.0]], [0.0], offset_max=2.0)
    assert d.offset.stddev[0].tolist() == pytest.approx([0.55, 1.0], rel=1e-5)
    assert d.offset.mean[0].tolist() == pytest.approx([0.3, -0.3])
    torch.manual_seed(0)
    a = d.sample()
    assert torch.allclose(a.offset, 2.0 * torch.tanh(a.u))
    m = d.mode()
    assert m.u[0].tolist() == pytest.approx([0.3, -0.3]) and torch.allclose(m.offset, 2.0 * torch.tanh(m.u))


def test_mode_takes_the_argmax_skill_and_the_likelier_gate():
    """The deterministic action: argmax skill, gate 1 iff p(gate) > 0.5."""
    d = _dist([[0.0, 3.0, 1.0], [2.0, 0.0, 0.0]], [[0.0, 0.0]] * 2, [[0.0, 0.0]] * 2, [1.0, -1.0])
    m = d.mode()
    assert m.skill.tolist() == [1, 0] and m.gate.tolist() == [1.0, 0.0]


def test_log_prob_is_the_sum_of_parts_with_the_tanh_jacobian():
    """log pi(a) = log p(c) + log N(u) - sum log(offset_max (1 - tanh(u)^2)) + log p(gate)."""
    d = _dist([[0.0, 1.0, 2.0]], [[0.2, -0.4]], [[0.0, -1.0]], [0.5], offset_max=0.5)
    u = torch.tensor([[0.7, -1.3]])
    a = HLAction(torch.tensor([2]), u, 0.5 * torch.tanh(u), torch.tensor([1.0]))
    parts = d.log_prob_parts(a)
    p = 0.99 * torch.softmax(torch.tensor([0.0, 1.0, 2.0]), -1) + 0.01 / 3
    assert float(parts["skill"]) == pytest.approx(math.log(float(p[2])), rel=1e-5)
    std = [0.9 / (1 + math.exp(-2.0)) + 0.1, 0.9 / (1 + math.exp(-1.0)) + 0.1]
    log_n = sum(-0.5 * ((ui - mi) / si) ** 2 - math.log(si) - 0.5 * math.log(2 * math.pi)
                for ui, mi, si in zip([0.7, -1.3], [0.2, -0.4], std))
    jac = sum(math.log(0.5 * (1 - math.tanh(ui) ** 2)) for ui in [0.7, -1.3])
    assert float(parts["offset"]) == pytest.approx(log_n - jac, rel=1e-5)
    pg = 0.99 / (1 + math.exp(-0.5)) + 0.005
    assert float(parts["gate"]) == pytest.approx(math.log(pg), rel=1e-5)
    assert float(d.log_prob(a)) == pytest.approx(sum(float(v) for v in parts.values()), rel=1e-6)
    # far in the tail the stable Jacobian stays finite where log(1 - tanh^2) would be -inf
    big = torch.tensor([[30.0, -30.0]])
    assert torch.isfinite(d.log_prob(HLAction(torch.tensor([0]), big, 0.5 * torch.tanh(big), torch.tensor([0.0])))).all()


def test_entropy_is_the_sum_of_component_entropies():
    """H = H(categorical) + H(pre-squash Gaussian, summed over 2 dims) + H(Bernoulli)."""
    d = _dist([[0.0, 0.0, 0.0, 0.0]], [[0.0, 0.0]], [[-2.0, -2.0]], [0.0])
    parts = d.entropy_parts()
    assert float(parts["skill"]) == pytest.approx(math.log(4), rel=1e-5)
    assert float(parts["offset"]) == pytest.approx(2 * (0.5 * math.log(2 * math.pi * math.e) + math.log(0.55)), rel=1e-5)
    assert float(parts["gate"]) == pytest.approx(math.log(2), rel=1e-5)
    assert float(d.entropy()) == pytest.approx(sum(float(v) for v in parts.values()), rel=1e-6)


def test_offset_to_u_inverts_the_squash_and_stays_finite_at_the_bound():
    """Stored offsets are scored through atanh(offset / offset_max), clipped just inside +-1."""
    u = torch.tensor([[0.3, -1.2]])
    assert torch.allclose(offset_to_u(0.5 * torch.tanh(u), 0.5), u, atol=1e-5)
    edge = offset_to_u(torch.tensor([[0.5, -0.5]]), 0.5)
    assert torch.isfinite(edge).all() and edge[0, 0] > 7 and edge[0, 1] < -7


def test_hlaction_index_keeps_fields_aligned():
    """Batch plumbing of a^H: every field is indexed together."""
    a = HLAction(torch.tensor([0, 1, 2]), torch.arange(6.0).reshape(3, 2), torch.arange(6.0).reshape(3, 2) / 10,
                 torch.tensor([1.0, 0.0, 1.0]))
    i = a.index(torch.tensor([2, 0]))
    assert i.skill.tolist() == [2, 0] and i.u.tolist() == [[4, 5], [0, 1]] and i.gate.tolist() == [1.0, 1.0]
    assert torch.allclose(i.offset, torch.tensor([[0.4, 0.5], [0.0, 0.1]]))


def test_offset_entropy_is_per_row_not_pooled_over_the_batch():
    """entropy_parts()["offset"] sums the 2 offset dims of each row; pooling the batch would
    make one row's entropy bonus depend on the others."""
    d = _dist([[0.0] * 5, [0.0] * 5], [[0.0, 0.0], [0.0, 0.0]], [[-1.0, -1.0], [1.0, 1.0]], [0.0, 0.0])
    off = d.entropy_parts()["offset"]
    assert off.shape == (2,) and off[1] > off[0]


# --- actor and critic ------------------------------------------------------------------------

def test_actor_head_layout_skill_logits_mean_std_gate():
    """The actor's output vector is [skill logits (N); offset mean (2); std raw (2); gate logit (1)]."""
    actor = Actor(2, 1, 3, 0.5, [4])
    with torch.no_grad():
        actor.net[-1].weight.zero_()
        actor.net[-1].bias.copy_(torch.tensor([0.0, math.log(2.0), 0.0, 0.1, -0.2, -2.0, 100.0, 3.0]))
    d = actor(torch.zeros(2, 2), torch.zeros(2, 1))
    assert d.skill.probs[0].tolist() == pytest.approx([0.99 * 0.25 + 0.01 / 3, 0.99 * 0.5 + 0.01 / 3, 0.99 * 0.25 + 0.01 / 3], rel=1e-5)
    assert d.offset.mean[0].tolist() == pytest.approx([0.1, -0.2])
    assert d.offset.stddev[0].tolist() == pytest.approx([0.55, 1.0], rel=1e-5)
    assert float(d.gate.probs[0].detach()) == pytest.approx(0.99 / (1 + math.exp(-3.0)) + 0.005, rel=1e-5)
    assert d.offset_max == 0.5
    det = actor.act(torch.zeros(2, 2), torch.zeros(2, 1), deterministic=True)
    assert det.skill.tolist() == [1, 1] and det.gate.tolist() == [1.0, 1.0]


def test_actor_checkpoint_round_trips(tmp_path):
    """save/load rebuilds the actor from its spec with the same outputs."""
    torch.manual_seed(0)
    actor = Actor(2, 1, 3, 0.5, [4, 4])
    actor.save(tmp_path / "a.pt")
    back = Actor.load(tmp_path / "a.pt")
    assert back.spec() == {"d_c": 2, "d_f": 1, "n_skills": 3, "offset_max": 0.5, "hidden": [4, 4]}
    x = (torch.randn(3, 2), torch.zeros(3, 1))
    assert torch.equal(actor(*x).skill.probs, back(*x).skill.probs)


def test_twohot_ce_and_critic_loss_on_uniform_logits():
    """With uniform logits CE = log(bins) for any target; loss = mean_t d_t (CE + w_slow CE_slow)."""
    th = TwoHot(5, -2.0, 2.0)
    assert twohot_ce(torch.zeros(3, 5), torch.tensor([0.0, 1.0, -50.0]), th).tolist() == pytest.approx([math.log(5)] * 3, rel=1e-5)
    critic = Critic(2, 1, [4], bins=5)  # zero-initialized output: uniform logits, value 0
    slow = make_slow(critic)
    weight = torch.tensor([1.0, 0.5, 0.0])
    loss, terms = critic_loss(critic, slow, torch.zeros(3, 2), torch.zeros(3, 1), torch.tensor([1.0, -2.0, 3.0]), weight, slow_weight=0.5)
    assert float(loss) == pytest.approx(1.5 / 3 * 1.5 * math.log(5), rel=1e-5)
    assert terms["critic/ce"] == pytest.approx(math.log(5), rel=1e-5) and terms["critic/slow_reg"] == pytest.approx(math.log(5), rel=1e-5)
    default, _ = critic_loss(critic, slow, torch.zeros(3, 2), torch.zeros(3, 1), torch.zeros(3), weight)
    assert float(default) == pytest.approx(1.5 / 3 * 2 * math.log(5), rel=1e-5)


def test_critic_loss_pulls_toward_the_return_and_the_slow_mean():
    """The CE terms differ from log(bins) exactly as the two-hot of each target says."""
    critic = Critic(1, 0, [4], bins=5)
    with torch.no_grad():
        critic.net[-1].bias.copy_(torch.tensor([0.0, 0.0, 0.0, math.log(3.0), 0.0]))
    slow = make_slow(Critic(1, 0, [4], bins=5))  # uniform: slow mean 0 -> two-hot on the middle bin
    ret = torch.tensor([math.expm1(10.0)])      # bins [-20, -10, 0, 10, 20]: two-hot on bin 3 (symlog = 10)
    loss, terms = critic_loss(critic, slow, torch.zeros(1, 1), torch.zeros(1, 0), ret, torch.ones(1), slow_weight=1.0)
    assert terms["critic/ce"] == pytest.approx(-math.log(3 / 7), rel=1e-5)
    assert terms["critic/slow_reg"] == pytest.approx(-math.log(1 / 7), rel=1e-5)
    assert float(loss) == pytest.approx(-math.log(3 / 7) - math.log(1 / 7), rel=1e-5)


def test_actor_loss_sums_over_time_and_averages_over_the_batch():
    """L = mean_b sum_t -d_t (sg(A_t) log pi(a_t) + eta H_t); a (B,) input is a plain mean."""
    torch.manual_seed(0)
    actor = Actor(2, 1, 3, 0.5, [4])
    s_c, s_f = torch.randn(2, 3, 2), torch.zeros(2, 3, 1)
    d = actor(s_c, s_f)
    a = d.sample()
    adv = torch.tensor([[1.0, -2.0, 0.5], [0.0, 3.0, 1.0]])
    w = torch.tensor([[1.0, 1.0, 1.0], [0.9, 0.5, 0.0]])
    loss, terms = actor_loss(d, a, adv, w, entropy_coef=0.1)
    logp, ent = d.log_prob(a).detach(), d.entropy().detach()
    expected = (-w * (adv * logp + 0.1 * ent)).sum(0).mean()
    assert float(loss) == pytest.approx(float(expected), rel=1e-5)
    assert terms["actor/entropy"] == pytest.approx(float(ent.mean()), rel=1e-5)
    assert terms["actor/entropy_skill"] + terms["actor/entropy_offset"] + terms["actor/entropy_gate"] == pytest.approx(terms["actor/entropy"], rel=1e-5)
    d1 = actor(s_c[0], s_f[0])
    l1, _ = actor_loss(d1, a.index(0), adv[0], w[0], entropy_coef=0.1)
    assert float(l1) == pytest.approx(float((-w[0] * (adv[0] * d1.log_prob(a.index(0)) + 0.1 * d1.entropy())).mean()), rel=1e-5)
    # the advantage and weights are constants: gradients flow only through log pi and H
    adv_g = adv.clone().requires_grad_(True)
    loss2, _ = actor_loss(actor(s_c, s_f), a, adv_g, w, 0.1)
    loss2.backward()
    assert adv_g.grad is None


def test_bc_loss_is_minus_log_prob_of_the_oracle_skill():
    """-log pi(c = psi(s)) averaged over the batch, on the unimixed categorical."""
    d = _dist([[0.0, 0.0, 0.0, 0.0], [math.log(3.0), 0.0, 0.0, 0.0]], [[0.0, 0.0]] * 2, [[0.0, 0.0]] * 2, [0.0, 0.0])
    p1 = 0.99 * 3 / 6 + 0.0025
    assert float(bc_loss(d, torch.tensor([2.0, 0.0]), "skill")) == pytest.approx((math.log(4) - math.log(p1)) / 2, rel=1e-5)


def test_bc_loss_on_all_heads_is_minus_log_prob_of_the_oracles_whole_action():
    """hlc.bc_heads all: -log pi(psi(s), offset 0, gate open): the skill's unimixed categorical,
    the squashed Gaussian at u = 0 (tanh's Jacobian there is offset_max per axis) and the gate's
    unimixed Bernoulli at 1."""
    d = _dist([[0.0, 0.0, 0.0, 0.0]], [[0.3, -0.2]], [[0.0, 0.0]], [1.0])
    s = 0.9 / (1 + math.exp(-2.0)) + 0.1
    log_n = sum(-0.5 * math.log(2 * math.pi) - math.log(s) - m * m / (2 * s * s) for m in (0.3, -0.2))
    want = -(math.log(0.25) + log_n - 2 * math.log(0.5) + math.log(0.99 / (1 + math.exp(-1.0)) + 0.005))
    assert float(bc_loss(d, torch.tensor([2.0]), "all")) == pytest.approx(want, rel=1e-5)


def test_slow_critic_is_a_frozen_copy_updated_by_ema():
    """slow <- (1 - r) slow + r fast for weights; running statistics are copied outright."""
    torch.manual_seed(0)
    fast = Critic(2, 1, [4], bins=5)
    slow = make_slow(fast)
    assert all(not p.requires_grad for p in slow.parameters()) and all(p.requires_grad for p in fast.parameters())
    before = [p.clone() for p in slow.parameters()]
    with torch.no_grad():
        for p in fast.parameters():
            p.add_(1.0)
    fast.norm.update(torch.randn(10, 2))
    ema_update(slow, fast, 0.25)
    for b, s, f in zip(before, slow.parameters(), fast.parameters()):
        assert torch.allclose(s, 0.75 * b + 0.25 * f, atol=1e-6)
    assert torch.equal(slow.norm.mean, fast.norm.mean) and torch.equal(slow.norm.count, fast.norm.count)


def test_actor_gate_logit_is_the_last_output_with_the_papers_five_skills():
    """With N = 5 the gate logit sits at index N + 4 = 9 (the last), not among the skill logits."""
    actor = Actor(2, 1, 5, 0.5, [4])
    with torch.no_grad():
        actor.net[-1].weight.zero_()
        actor.net[-1].bias.copy_(torch.tensor([0.0, -50.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 50.0]))
    d = actor(torch.zeros(1, 2), torch.zeros(1, 1))
    assert float(d.gate.probs[0]) > 0.99  # from the +50 at index 9; index 1's -50 would close it


def test_twohot_ce_is_per_element_for_time_by_batch_logits():
    """Imagined values come as (Q, B, bins): the softmax runs over the bins, not the batch axis."""
    th = TwoHot(5, -2.0, 2.0)
    torch.manual_seed(0)
    logits, target = torch.randn(2, 3, 5), torch.randn(2, 3)
    flat = twohot_ce(logits.reshape(6, 5), target.reshape(6), th).reshape(2, 3)
    assert torch.allclose(twohot_ce(logits, target, th), flat, atol=1e-6)


def test_losses_report_their_values_under_the_logged_names():
    """history.jsonl and TensorBoard read these names; a rename silently empties their curves."""
    critic = Critic(2, 1, [4], bins=5)
    _, c = critic_loss(critic, make_slow(critic), torch.zeros(3, 2), torch.zeros(3, 1), torch.zeros(3), torch.ones(3))
    assert set(c) == {"critic/loss", "critic/ce", "critic/slow_reg"}
    actor = Actor(2, 1, 5, 0.5, [4])
    dist = actor(torch.zeros(3, 2), torch.zeros(3, 1))
    _, a = actor_loss(dist, dist.sample(), torch.zeros(3), torch.ones(3), entropy_coef=0.0)
    assert {"actor/loss", "actor/entropy"} <= set(a)


def test_actor_load_refuses_a_checkpoint_that_would_run_code(tmp_path):
    """Actor.load reads tensors only (weights_only): a pickled object is refused, not executed."""
    import pickle

    actor = Actor(2, 1, 3, 0.5, [4])
    actor.save(tmp_path / "a.pt")
    ck = torch.load(tmp_path / "a.pt", weights_only=True)
    torch.save({**ck, "payload": pickle.loads(pickle.dumps(range(3)))}, tmp_path / "b.pt")
    with pytest.raises(Exception):
        Actor.load(tmp_path / "b.pt")
