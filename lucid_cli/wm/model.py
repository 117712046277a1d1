"""The macro-dynamics world model (paper Eq. 5).

    s^c_{t+1} = s^c_t + f(s^H_t, a^H_t)        residual on the continuous task variables
    s^f_{t+1} = sigmoid(g(s^H_t, a^H_t))       probabilities of the binary progress flags
    zeta_t    = sigmoid(h(s^H_t))              continuation: P(the transition does not fail)

f and g share one MLP trunk over (s^H, a^H); h is a separate MLP over s^H only, as the paper
writes it. Continuous inputs are normalized by running mean/std, and f predicts the residual in
units of the residuals' own running mean/std (algorithms.md: "normalize continuous inputs and
residual targets by running statistics"). Flags enter as 0/1, the action as
[onehot(skill); offset / offset_max; gate]. g carries a learnable per-flag skip term
w * (2 s^f_t - 1) (w starts at 3, i.e. p = 0.95 of "unchanged"): flags rarely flip within one
macro step, so the model starts from persistence and learns the flips.
"""

from __future__ import annotations

import torch
from torch import nn

from lucid_cli.nets import RunningNorm, SpecModule, mlp


def encode_action(skill: torch.Tensor, offset: torch.Tensor, gate: torch.Tensor, n_skills: int, offset_max: float) -> torch.Tensor:
    """a^H as the network sees it: (B, N + 3) = [onehot(skill); offset / offset_max; gate]."""
    onehot = nn.functional.one_hot(skill.long(), n_skills).to(offset.dtype)
    return torch.cat([onehot, offset / offset_max, gate.to(offset.dtype).reshape(-1, 1)], dim=-1)


class WorldModel(SpecModule):
    DESCRIPTION, REBUILD = "world model", "rebuild it with `lucid run --stage wm_pretrain --force`"

    def __init__(self, d_c: int, d_f: int, n_skills: int, offset_max: float, hidden: list[int] | tuple[int, ...]):
        super().__init__()
        self.d_c, self.d_f, self.n_skills, self.offset_max = int(d_c), int(d_f), int(n_skills), float(offset_max)
        self.hidden = [int(h) for h in hidden]
        d_a = self.n_skills + 3
        self.trunk = mlp(self.d_c + self.d_f + d_a, self.hidden[:-1], self.hidden[-1], dreamer=True)
        self.trunk_act = nn.Sequential(nn.LayerNorm(self.hidden[-1]), nn.SiLU())
        self.f_head = nn.Linear(self.hidden[-1], self.d_c)  # normalized residual of s^c
        self.g_head = nn.Linear(self.hidden[-1], self.d_f)  # flag logits
        self.flag_skip = nn.Parameter(torch.full((self.d_f,), 3.0))  # persistence prior of g
        self.h_net = mlp(self.d_c + self.d_f, self.hidden, 1, dreamer=True)  # continuation logit, state only
        self.in_norm = RunningNorm(self.d_c)
        self.delta_norm = RunningNorm(self.d_c)

    def spec(self) -> dict:
        """Constructor arguments, saved beside the weights so a checkpoint rebuilds itself."""
        return {"d_c": self.d_c, "d_f": self.d_f, "n_skills": self.n_skills, "offset_max": self.offset_max, "hidden": self.hidden}

    def _state(self, s_c: torch.Tensor, s_f: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.in_norm.normalize(s_c), s_f], dim=-1)

    def heads(self, s_c, s_f, a_enc):
        """Raw outputs: normalized residual (B, d_c), flag logits (B, d_f), continuation logit (B,)."""
        x = self._state(s_c, s_f)
        z = self.trunk_act(self.trunk(torch.cat([x, a_enc], dim=-1)))
        flag_logits = self.g_head(z) + self.flag_skip * (2 * s_f - 1)
        return self.f_head(z), flag_logits, self.h_net(x).squeeze(-1)

    def continuation(self, s_c: torch.Tensor, s_f: torch.Tensor) -> torch.Tensor:
        """zeta_t = sigmoid(h(s_t)) in [0, 1]."""
        return torch.sigmoid(self.h_net(self._state(s_c, s_f)).squeeze(-1))

    def predict(self, s_c, s_f, skill, offset, gate) -> dict[str, torch.Tensor]:
        """One macro step in physical units: next s^c, flag probabilities, continuation of s_t."""
        a = encode_action(skill, offset, gate, self.n_skills, self.offset_max)
        delta_n, flag_logits, cont_logit = self.heads(s_c, s_f, a)
        return {
            "s_c": s_c + self.delta_norm.denormalize(delta_n),
            "flag_prob": torch.sigmoid(flag_logits),
            "cont": torch.sigmoid(cont_logit),
        }
