"""Return machinery of the DreamerV3-style actor-critic (paper Eq. 7-9; algorithms.md).

- symlog / symexp and the two-hot code over bins evenly spaced in symlog space;
- lambda returns V_t = r_t + gamma zeta_t ((1 - lambda) v_{t+1} + lambda V_{t+1}), V_Q = v_Q;
- discount weights d_t = prod_{k<t} gamma zeta_k (d_0 = 1);
- the return scale S = max(1, EMA(P95(V)) - EMA(P5(V))), EMA decay 0.99 from 0.
"""

from __future__ import annotations

import torch


def symlog(x: torch.Tensor) -> torch.Tensor:
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    return torch.sign(x) * torch.expm1(x.abs())


class TwoHot:
    """Two-hot targets over `bins` values evenly spaced on [low, high] in symlog space (DreamerV3: 255 on [-20, 20])."""

    def __init__(self, bins: int = 255, low: float = -20.0, high: float = 20.0):
        self.bins = torch.linspace(low, high, bins)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(...,) real values -> (..., bins) weights on the two neighbouring bins of symlog(x)."""
        bins = self.bins.to(x.device, x.dtype)
        y = symlog(x).clamp(bins[0], bins[-1])
        hi = torch.searchsorted(bins, y.contiguous(), right=False).clamp(1, len(bins) - 1)
        lo = hi - 1
        w_hi = (y - bins[lo]) / (bins[hi] - bins[lo])
        out = torch.zeros(*x.shape, len(bins), device=x.device, dtype=x.dtype)
        out.scatter_(-1, lo.unsqueeze(-1), (1 - w_hi).unsqueeze(-1))
        out.scatter_add_(-1, hi.unsqueeze(-1), w_hi.unsqueeze(-1))
        return out

    def decode(self, logits_or_probs: torch.Tensor, probs: bool = False) -> torch.Tensor:
        """symexp of the expected bin value under softmax(logits) (or given probabilities)."""
        p = logits_or_probs if probs else torch.softmax(logits_or_probs, -1)
        return symexp((p * self.bins.to(p.device, p.dtype)).sum(-1))


def lambda_returns(reward: torch.Tensor, cont: torch.Tensor, value: torch.Tensor, gamma: float, lam: float,
                   done: torch.Tensor | None = None) -> torch.Tensor:
    """reward, cont: (Q, B); value: (Q + 1, B), value[t + 1] = v(s_{t+1}) -> V^lambda (Q, B),
    bootstrapped by V_Q = v_Q (Eq. 7). `done` (Q, B), for real rollouts whose batch rows run on
    across episodes: where done[t], the trace restarts from v(s_{t+1}) instead of V_{t+1}."""
    Q = reward.shape[0]
    out = torch.empty_like(reward)
    nxt = value[Q]
    for t in reversed(range(Q)):
        if done is not None:
            nxt = torch.where(done[t] > 0.5, value[t + 1], nxt)
        nxt = reward[t] + gamma * cont[t] * ((1 - lam) * value[t + 1] + lam * nxt)
        out[t] = nxt
    return out


def discount_weights(cont: torch.Tensor, gamma: float) -> torch.Tensor:
    """cont (Q, B) -> d (Q, B), d_t = prod_{k<t} gamma zeta_k; d_0 = 1."""
    ones = torch.ones_like(cont[:1])
    return torch.cumprod(torch.cat([ones, gamma * cont[:-1]], 0), 0)


class ReturnScale:
    """S = max(1, EMA(P95) - EMA(P5)) of the lambda returns; EMAs start at 0 with decay 0.99."""

    def __init__(self, decay: float = 0.99, low: float = 0.05, high: float = 0.95):
        self.decay, self.low, self.high = decay, low, high
        self.p_low = 0.0
        self.p_high = 0.0

    def update(self, returns: torch.Tensor) -> float:
        flat = returns.detach().reshape(-1).float()
        q = torch.quantile(flat, torch.tensor([self.low, self.high], dtype=flat.dtype, device=flat.device))
        self.p_low = self.decay * self.p_low + (1 - self.decay) * float(q[0])
        self.p_high = self.decay * self.p_high + (1 - self.decay) * float(q[1])
        return self.scale

    @property
    def scale(self) -> float:
        return max(1.0, self.p_high - self.p_low)

    def state_dict(self) -> dict:
        return {"p_low": self.p_low, "p_high": self.p_high}

    def load_state_dict(self, sd: dict) -> None:
        self.p_low, self.p_high = float(sd["p_low"]), float(sd["p_high"])
