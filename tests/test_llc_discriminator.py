"""The adversarial motion prior: separation, reward ordering, gradient penalty, replay buffer."""

import torch

from lucid_cli.llc.discriminator import Discriminator, ReplayBuffer
from test_llc_toy_env import demo_windows, random_policy_windows


def test_discriminator_separates_demo_from_random_policy_and_reward_orders_them():
    torch.manual_seed(0)
    demo = demo_windows(512)
    policy = random_policy_windows(n_envs=64, steps=18)[:512]
    disc = Discriminator(demo.shape[1], [64, 32])
    disc.update_normalization(torch.cat([demo, policy]))
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    for _ in range(150):
        loss, terms = disc.loss(demo, policy, grad_penalty=5.0, logit_reg=0.01, weight_decay=1e-4)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        acc_demo = (disc(demo) > 0).float().mean().item()
        acc_policy = (disc(policy) < 0).float().mean().item()
    assert acc_demo > 0.9 and acc_policy > 0.9, (acc_demo, acc_policy)
    r_demo, r_policy = disc.style_reward(demo, 2.0), disc.style_reward(policy, 2.0)
    assert r_demo.mean() > r_policy.mean() + 0.5
    # the reward is the clipped non-saturating form: bounded by -log(1e-4) * scale
    assert r_demo.max() <= -torch.log(torch.tensor(1e-4)) * 2.0 + 1e-5 and r_policy.min() >= 0


def test_gradient_penalty_matches_finite_differences():
    torch.manual_seed(1)
    disc = Discriminator(6, [16, 8]).double()
    x = torch.randn(5, 6, dtype=torch.float64)
    # d logit / d x by central differences
    h = 1e-6
    fd = torch.zeros_like(x)
    with torch.no_grad():
        for j in range(x.shape[1]):
            e = torch.zeros_like(x)
            e[:, j] = h
            fd[:, j] = (disc.logits_normalized(x + e) - disc.logits_normalized(x - e)) / (2 * h)
    gp = disc.gradient_penalty(x)
    assert torch.allclose(gp, fd.pow(2).sum(-1).mean(), rtol=1e-6, atol=1e-9)
    # and its gradient with respect to the weights (what training follows) matches too
    w = disc.trunk[0].weight
    disc.zero_grad()
    gp.backward()
    analytic = w.grad.clone()
    for (i, j) in [(0, 0), (3, 2), (7, 5), (15, 1)]:
        with torch.no_grad():
            w[i, j] += h
        up = disc.gradient_penalty(x).item()
        with torch.no_grad():
            w[i, j] -= 2 * h
        down = disc.gradient_penalty(x).item()
        with torch.no_grad():
            w[i, j] += h
        assert abs((up - down) / (2 * h) - analytic[i, j].item()) < 1e-5 * max(1.0, abs(analytic[i, j].item()))


def test_logit_layer_initialised_uniform_in_unit_interval():
    disc = Discriminator(10, [256])
    w = disc.logit.weight
    assert w.min() >= -1 and w.max() <= 1 and w.abs().mean() > 0.3  # U(-1, 1) has mean |w| 0.5


def test_replay_buffer_fills_then_keeps_few_new_samples():
    buf = ReplayBuffer(100, 3, keep_prob=0.01, seed=0)
    buf.insert(torch.zeros(100, 3))
    assert buf.size == 100
    buf.insert(torch.ones(10_000, 3))
    replaced = (buf.data[:, 0] == 1).sum().item()
    # about 100 kept draws into 100 slots (collisions allowed): a minority, never all
    assert 20 < replaced < 90
    assert buf.sample(7).shape == (7, 3)
