"""Actor, distributional critic and their losses (paper Eq. 7-9; DreamerV3 details in algorithms.md).

Both networks read s^H = (s^c normalized by running statistics, s^f as 0/1). The goal g of
pi_H(a | s^H, g) enters through s^H, whose continuous part holds goal-relative quantities.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from lucid_cli.hlc.distribution import ActionDist, HLAction
from lucid_cli.hlc.returns import TwoHot
from lucid_cli.nets import RunningNorm, SpecModule, mlp


class Actor(SpecModule):
    DESCRIPTION, REBUILD = "HLC actor", "rebuild it with `lucid run --stage hlc_train --force`"

    def __init__(self, d_c: int, d_f: int, n_skills: int, offset_max: float, hidden):
        super().__init__()
        self.d_c, self.d_f, self.n_skills, self.offset_max = int(d_c), int(d_f), int(n_skills), float(offset_max)
        self.hidden = [int(h) for h in hidden]
        self.norm = RunningNorm(self.d_c)
        self.net = mlp(self.d_c + self.d_f, self.hidden, self.n_skills + 2 + 2 + 1, dreamer=True)

    def spec(self) -> dict:
        return {"d_c": self.d_c, "d_f": self.d_f, "n_skills": self.n_skills, "offset_max": self.offset_max, "hidden": self.hidden}

    def forward(self, s_c: torch.Tensor, s_f: torch.Tensor) -> ActionDist:
        out = self.net(torch.cat([self.norm.normalize(s_c), s_f], -1))
        n = self.n_skills
        return ActionDist(out[..., :n], out[..., n:n + 2], out[..., n + 2:n + 4], out[..., n + 4], self.offset_max)

    @torch.no_grad()
    def act(self, s_c: torch.Tensor, s_f: torch.Tensor, deterministic: bool = False) -> HLAction:
        d = self(s_c, s_f)
        return d.mode() if deterministic else d.sample()


class Critic(nn.Module):
    """Distributional value: logits over two-hot bins in symlog space, output layer zero-initialized."""

    def __init__(self, d_c: int, d_f: int, hidden, bins: int):
        super().__init__()
        self.norm = RunningNorm(d_c)
        self.net = mlp(d_c + d_f, hidden, bins, dreamer=True, zero_out=True)
        self.twohot = TwoHot(bins)

    def logits(self, s_c, s_f) -> torch.Tensor:
        return self.net(torch.cat([self.norm.normalize(s_c), s_f], -1))

    def value(self, s_c, s_f) -> torch.Tensor:
        return self.twohot.decode(self.logits(s_c, s_f))


def twohot_ce(logits: torch.Tensor, target: torch.Tensor, twohot: TwoHot) -> torch.Tensor:
    """Cross-entropy of softmax(logits) to two-hot(target), per element."""
    return -(twohot.encode(target) * torch.log_softmax(logits, -1)).sum(-1)


def critic_loss(critic: Critic, slow: Critic, s_c, s_f, returns, weight, slow_weight: float = 1.0) -> tuple[torch.Tensor, dict]:
    """Two-hot CE to sg(V^lambda) plus the slow critic regularizer (CE to two-hot of its mean), weighted by d_t."""
    logits = critic.logits(s_c, s_f)
    with torch.no_grad():
        slow_mean = slow.value(s_c, s_f)
    ce = twohot_ce(logits, returns.detach(), critic.twohot)
    reg = twohot_ce(logits, slow_mean, critic.twohot)
    loss = (weight.detach() * (ce + slow_weight * reg)).mean()
    return loss, {"critic/loss": float(loss.detach()), "critic/ce": float(ce.detach().mean()), "critic/slow_reg": float(reg.detach().mean())}


def actor_loss(dist: ActionDist, action: HLAction, advantage: torch.Tensor, weight: torch.Tensor, entropy_coef: float) -> tuple[torch.Tensor, dict]:
    """-sum_t d_t [sg(A_t) log pi(a_t | s_t) + eta H_t], REINFORCE for every component.

    Inputs are (Q, B) (or (B,)); the sum runs over the leading time axis, the mean over the batch.
    """
    logp = dist.log_prob(action)
    ent = dist.entropy()
    per_step = -weight.detach() * (advantage.detach() * logp + entropy_coef * ent)
    loss = per_step.sum(0).mean() if per_step.dim() > 1 else per_step.mean()
    parts = dist.entropy_parts()
    return loss, {
        "actor/loss": float(loss.detach()),
        "actor/entropy": float(ent.detach().mean()),
        "actor/entropy_skill": float(parts["skill"].detach().mean()),
        "actor/entropy_offset": float(parts["offset"].detach().mean()),
        "actor/entropy_gate": float(parts["gate"].detach().mean()),
    }


def bc_loss(dist: ActionDist, oracle_skill: torch.Tensor, heads: str) -> torch.Tensor:
    """Behaviour cloning toward the oracle: heads "skill" (the paper), -log pi(c = psi(s) | s);
    "all", -log pi(psi(s), offset 0, gate open | s), the whole action the oracle plays in
    evaluation (a short HLC run whose reward is never seen otherwise keeps the untrained gate,
    which closes the waypoint advance: docs/DEVIATIONS.md)."""
    if heads == "skill":
        return -dist.skill.log_prob(oracle_skill.long()).mean()
    parts = dist.log_prob_parts(HLAction.of_skill(oracle_skill))
    return -(parts["skill"] + parts["offset"] + parts["gate"]).mean()


def make_slow(critic: Critic) -> Critic:
    slow = copy.deepcopy(critic)
    for p in slow.parameters():
        p.requires_grad_(False)
    return slow


@torch.no_grad()
def ema_update(slow: nn.Module, fast: nn.Module, rate: float) -> None:
    """slow <- (1 - rate) slow + rate fast, for parameters and running-statistic buffers alike."""
    for ps, pf in zip(slow.parameters(), fast.parameters()):
        ps.lerp_(pf, rate)
    for bs, bf in zip(slow.buffers(), fast.buffers()):
        bs.copy_(bf)
