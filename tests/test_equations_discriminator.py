"""The AMP discriminator (lucid_cli/llc/discriminator.py): the style reward of Eq. 2 and the
discriminator loss on hand-set weights with hand-computed values, and the replay buffer's
contract. Issue 13: a deliberately wrong equation must fail a test."""

import math

import pytest
import torch

from lucid_cli.llc.discriminator import Discriminator, ReplayBuffer

NORM = 1.01  # a fresh EmpiricalNormalization maps x to (x - 0) / (1 + 0.01)


def _sp(x):
    return math.log1p(math.exp(x))  # softplus: BCE(logit, 0) = sp(logit), BCE(logit, 1) = sp(-logit)


def _disc_one_hidden():
    """trunk = ReLU([2 x1, x2]), logit = 0.5 relu(2 x1) - relu(x2): every loss term is hand-computable."""
    disc = Discriminator(3, [2])
    with torch.no_grad():
        disc.trunk[0].weight.copy_(torch.tensor([[2.0, 0, 0], [0, 1.0, 0]]))
        disc.trunk[0].bias.zero_()
        disc.logit.weight.copy_(torch.tensor([[0.5, -1.0]]))
        disc.logit.bias.zero_()
    return disc


def test_style_reward_is_minus_log_one_minus_d_clipped_and_scaled():
    """Eq. 2: r_D = -log(max(1 - sigmoid(logit), 1e-4)) * scale = softplus(logit) * scale below the clip."""
    disc = Discriminator(3, [])
    x = torch.zeros(1, 3)
    for bias, expected in [(0.0, math.log(2.0)), (-3.0, _sp(-3.0)), (2.0, _sp(2.0)), (20.0, -math.log(1e-4))]:
        with torch.no_grad():
            disc.logit.weight.zero_()
            disc.logit.bias.fill_(bias)
        assert disc.style_reward(x, scale=2.5).item() == pytest.approx(2.5 * expected, rel=1e-4), bias
    assert disc.style_reward(x).item() == pytest.approx(-math.log(1e-4), rel=1e-4)  # scale defaults to 1


def test_discriminator_loss_terms_on_hand_set_weights():
    """Loss = BCE(demo=1, policy=0) averaged over both + w_gp * GP(demo) + w_logit ||w_logit||^2 + w_wd sum ||W||^2."""
    disc = _disc_one_hidden()
    demo = NORM * torch.tensor([[1.0, 0.5, 0.0], [0.0, -1.0, 0.0], [0.5, 0.25, 0.0]])             # logits 0.5, 0, 0.25
    policy = NORM * torch.tensor([[0.0, 2.0, 0.0], [0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [3.0, 0.0, 0.0]])  # logits -2, 0, 0.5, 3
    total, terms = disc.loss(demo, policy, grad_penalty=3.0, logit_reg=0.5, weight_decay=0.25)
    bce = 0.5 * ((_sp(-0.5) + _sp(0.0) + _sp(-0.25)) / 3 + (_sp(-2.0) + _sp(0.0) + _sp(0.5) + _sp(3.0)) / 4)
    gp = (2.0 + 0.0 + 2.0) / 3      # |d logit / d x|^2: [1, -1, 0] where both ReLUs are on, 0 where both are off
    logit_l2 = 0.25 + 1.0           # logit weights
    decay = (4.0 + 1.0) + logit_l2  # squared trunk weights + logit weights
    assert terms["disc_bce"].item() == pytest.approx(bce, rel=1e-5)
    assert terms["disc_grad_penalty"].item() == pytest.approx(gp, rel=1e-5)
    assert terms["disc_logit_l2"].item() == pytest.approx(logit_l2, rel=1e-6)
    assert total.item() == pytest.approx(bce + 3.0 * gp + 0.5 * logit_l2 + 0.25 * decay, rel=1e-5)
    # accuracies: a demo window is right when its logit is > 0, a policy window when < 0 (0 is neither)
    assert terms["disc_acc_demo"].item() == pytest.approx(2 / 3) and terms["disc_acc_policy"].item() == 0.25
    assert all(not t.requires_grad for t in terms.values())  # logged terms carry no graph
    assert total.requires_grad


def test_gradient_penalty_is_squared_input_gradient_of_a_linear_logit():
    """For logit = w . x + b the penalty is ||w||^2 at every demo window."""
    disc = Discriminator(4, [])
    with torch.no_grad():
        disc.logit.weight.copy_(torch.tensor([[1.0, -2.0, 0.5, 0.0]]))
    gp = disc.gradient_penalty(torch.randn(6, 4, generator=torch.Generator().manual_seed(0)))
    assert gp.item() == pytest.approx(1 + 4 + 0.25)


def test_forward_normalizes_raw_windows_and_logits_are_per_window():
    """forward(x) = logits_normalized(normalize(x)), shape (B,), using the running statistics."""
    disc = _disc_one_hidden()
    disc.update_normalization(torch.tensor([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]]))  # mean 1, std 1
    logits = disc(torch.tensor([[3.02, 1.0, 5.0], [1.0, 3.02, 0.0]]))
    assert logits.shape == (2,)
    assert logits.tolist() == pytest.approx([2.0, -2.0], abs=1e-5)


def test_ase_encoder_gives_unit_latents_and_structured_has_none():
    """q(s) is a unit vector of encoder_dim (encoder reward <q, z>); no head without an encoder_dim."""
    torch.manual_seed(0)
    disc = Discriminator(5, [8], encoder_dim=4)
    w = disc.encoder.weight
    assert w.abs().max() <= 0.1 and w.min() < 0 < w.max() and torch.equal(disc.encoder.bias, torch.zeros(4))  # U(-0.1, 0.1)
    assert Discriminator(5, [8], encoder_dim=1).encoder is not None  # any positive encoder_dim gets a head
    q = disc.encode(torch.randn(7, 5))
    assert q.shape == (7, 4) and torch.allclose(q.norm(dim=-1), torch.ones(7), atol=1e-6)
    assert torch.equal(Discriminator(5, [8]).logit.bias, torch.zeros(1))
    with pytest.raises(RuntimeError):
        Discriminator(5, [8]).encode(torch.randn(2, 5))


def test_replay_buffer_fills_in_order_then_overflow_follows_keep_prob():
    """Until full, windows are stored in arrival order; after that keep_prob=0 keeps none, 1 keeps all."""
    buf = ReplayBuffer(5, 1, keep_prob=0.0, seed=0)
    buf.insert(torch.tensor([[1.0], [2.0], [3.0]]))
    assert buf.size == 3
    buf.insert(torch.tensor([[4.0], [5.0], [6.0], [7.0]]))
    assert buf.size == 5 and buf.data[:, 0].tolist() == [1, 2, 3, 4, 5]
    buf.insert(torch.full((50, 1), 9.0))
    assert buf.data[:, 0].tolist() == [1, 2, 3, 4, 5]
    keep_all = ReplayBuffer(5, 1, keep_prob=1.0, seed=0)
    keep_all.insert(torch.zeros(5, 1))
    keep_all.insert(torch.full((200, 1), 9.0))
    assert keep_all.data[:, 0].tolist() == [9.0] * 5  # 200 kept draws into 5 slots hit every slot
    for _ in range(40):  # one window per insert (a single env) is considered as well
        keep_all.insert(torch.full((1, 1), 7.0))
    assert keep_all.data[:, 0].tolist() == [7.0] * 5


def test_replay_buffer_samples_only_filled_rows_and_round_trips_its_state():
    """sample never returns the unfilled zero rows; state_dict/load_state_dict restore the filled part."""
    buf = ReplayBuffer(10, 2, seed=0)
    buf.insert(torch.ones(3, 2))
    assert torch.equal(buf.sample(100), torch.ones(100, 2))
    buf.insert(torch.tensor([[2.0, 2.0]]))
    st = buf.state_dict()
    assert st["size"] == 4 and st["data"].shape == (4, 2)
    other = ReplayBuffer(10, 2, seed=1)
    other.load_state_dict(st)
    assert other.size == 4 and torch.equal(other.data[:4], buf.data[:4])
    small = ReplayBuffer(2, 2, seed=0)
    small.load_state_dict(st)  # a smaller buffer keeps the first `capacity` rows
    assert small.size == 2 and torch.equal(small.data, torch.ones(2, 2))
    buf.data[0] = 5.0
    assert (buf.sample(200)[:, 0] == 5.0).any()  # the first row is drawn too


def test_replay_buffer_is_reproducible_from_its_seed():
    """The same seed and inserts give the same contents and samples, whatever the global RNG did."""
    def run(global_seed):
        torch.manual_seed(global_seed)
        b = ReplayBuffer(8, 1, keep_prob=0.3, seed=3)
        b.insert(torch.arange(8.0).reshape(8, 1))
        torch.manual_seed(global_seed + 1)
        b.insert(torch.arange(100.0, 140.0).reshape(40, 1))
        return b.data.clone(), b.sample(16)
    (d1, s1), (d2, s2) = run(0), run(5)
    assert torch.equal(d1, d2) and torch.equal(s1, s2)
