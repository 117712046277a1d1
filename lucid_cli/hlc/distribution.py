"""The high-level action distribution pi_H(a^H | s^H): a^H = (skill c, guidance offset, gate).

- skill: categorical over the N skills, mixed with 1% uniform (DreamerV3's unimix);
- offset: 2-D Gaussian in an unbounded space u, squashed to offset_max * tanh(u) (metres);
- gate: Bernoulli (waypoint advance), also with 1% uniform mixing.

The components are independent given s^H, so log-prob and entropy are sums over them. The
offset's log-prob includes the tanh change of variables; its entropy is the pre-squash Gaussian's
(the squashed one has no closed form), which is what the entropy bonus regularizes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch.distributions import Bernoulli, Categorical, Normal

UNIMIX = 0.01  # DreamerV3: 1% uniform mixed into categorical actions
STD_MIN, STD_MAX = 0.1, 1.0  # DreamerV3's bounded std: (max - min) * sigmoid(x + 2) + min


@dataclass
class HLAction:
    skill: torch.Tensor   # (B,) int64
    u: torch.Tensor       # (B, 2) pre-squash offset
    offset: torch.Tensor  # (B, 2) metres, offset_max * tanh(u)
    gate: torch.Tensor    # (B,) float 0/1

    def index(self, idx) -> "HLAction":
        return HLAction(self.skill[idx], self.u[idx], self.offset[idx], self.gate[idx])

    @classmethod
    def of_skill(cls, skill: torch.Tensor) -> "HLAction":
        """The action psi plays: this skill, no guidance offset (u = 0), the waypoint gate open."""
        skill = skill.long()
        zero = torch.zeros(skill.shape[0], 2, device=skill.device)
        return cls(skill, zero, zero, torch.ones(skill.shape[0], device=skill.device))


def offset_to_u(offset: torch.Tensor, offset_max: float) -> torch.Tensor:
    """Inverse squash, for scoring a stored offset (clipped just inside the bound)."""
    return torch.atanh((offset / offset_max).clamp(-0.999999, 0.999999))


class ActionDist:
    def __init__(self, skill_logits: torch.Tensor, offset_mean: torch.Tensor, offset_std_raw: torch.Tensor, gate_logit: torch.Tensor, offset_max: float):
        n = skill_logits.shape[-1]
        probs = (1 - UNIMIX) * torch.softmax(skill_logits, -1) + UNIMIX / n
        self.skill = Categorical(probs=probs)
        std = (STD_MAX - STD_MIN) * torch.sigmoid(offset_std_raw + 2.0) + STD_MIN
        self.offset = Normal(offset_mean, std)
        self.gate = Bernoulli(probs=(1 - UNIMIX) * torch.sigmoid(gate_logit) + UNIMIX / 2)
        self.offset_max = float(offset_max)

    def sample(self) -> HLAction:
        skill = self.skill.sample()
        u = self.offset.sample()
        gate = self.gate.sample()
        return HLAction(skill, u, self.offset_max * torch.tanh(u), gate)

    def mode(self) -> HLAction:
        skill = self.skill.probs.argmax(-1)
        u = self.offset.mean
        gate = (self.gate.probs > 0.5).float()
        return HLAction(skill, u, self.offset_max * torch.tanh(u), gate)

    def log_prob_parts(self, a: HLAction) -> dict[str, torch.Tensor]:
        # tanh change of variables: log p(offset) = log N(u) - sum log(offset_max * (1 - tanh(u)^2))
        log_det = (math.log(self.offset_max) + 2 * (math.log(2.0) - a.u - torch.nn.functional.softplus(-2 * a.u))).sum(-1)
        return {
            "skill": self.skill.log_prob(a.skill),
            "offset": self.offset.log_prob(a.u).sum(-1) - log_det,
            "gate": self.gate.log_prob(a.gate),
        }

    def log_prob(self, a: HLAction) -> torch.Tensor:
        return sum(self.log_prob_parts(a).values())

    def entropy_parts(self) -> dict[str, torch.Tensor]:
        return {"skill": self.skill.entropy(), "offset": self.offset.entropy().sum(-1), "gate": self.gate.entropy()}

    def entropy(self) -> torch.Tensor:
        return sum(self.entropy_parts().values())
