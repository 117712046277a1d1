"""The adversarial motion prior: a discriminator over 10-step AMP feature windows.

AMP/ASE choices (algorithms.md): ReLU MLP, linear logit initialised U(-1, 1), inputs normalised
by running mean/std; loss = BCE(demo = 1, policy and replay = 0) + grad-penalty on demo samples
+ logit weight regularisation + weight decay; style reward r_D = -log(max(1 - D, 1e-4)) * scale
(the paper's Eq. 2). For the ASE ablation an encoder head on the same trunk predicts a unit
latent q(s) (encoder reward max(<q, z>, 0)).
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.modules import EmpiricalNormalization

from lucid_cli.nets import mlp


class Discriminator(nn.Module):
    def __init__(self, input_dim: int, hidden_dims: list[int], encoder_dim: int = 0) -> None:
        super().__init__()
        self.input_dim = input_dim
        self.normalizer = EmpiricalNormalization(input_dim)
        self.trunk = mlp(input_dim, hidden_dims)
        last = hidden_dims[-1] if hidden_dims else input_dim
        self.logit = nn.Linear(last, 1)
        # AMP initialises the logit layer uniformly in [-1, 1] with a zero bias.
        nn.init.uniform_(self.logit.weight, -1.0, 1.0)
        nn.init.zeros_(self.logit.bias)
        self.encoder = nn.Linear(last, encoder_dim) if encoder_dim > 0 else None
        if self.encoder is not None:
            nn.init.uniform_(self.encoder.weight, -0.1, 0.1)
            nn.init.zeros_(self.encoder.bias)

    # --- forward pieces -------------------------------------------------------------------
    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return self.normalizer(x)

    def logits_normalized(self, x_norm: torch.Tensor) -> torch.Tensor:
        """Logit (B,) of already normalised windows (the grad penalty differentiates here)."""
        return self.logit(self.trunk(x_norm)).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logit (B,) of raw AMP windows (B, input_dim)."""
        return self.logits_normalized(self.normalize(x))

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """ASE encoder: a unit latent q(s) (B, encoder_dim) of raw windows."""
        if self.encoder is None:
            raise RuntimeError("this discriminator has no encoder head (structured latent)")
        q = self.encoder(self.trunk(self.normalize(x)))
        return F.normalize(q, dim=-1)

    @torch.no_grad()
    def style_reward(self, x: torch.Tensor, scale: float = 1.0) -> torch.Tensor:
        """r_D = -log(max(1 - sigmoid(logit), 1e-4)) * scale, shape (B,)."""
        prob = torch.sigmoid(self(x))
        return -torch.log(torch.clamp(1.0 - prob, min=1e-4)) * scale

    @torch.no_grad()
    def update_normalization(self, x: torch.Tensor) -> None:
        self.normalizer.update(x)

    # --- losses ---------------------------------------------------------------------------
    def gradient_penalty(self, demo_norm: torch.Tensor) -> torch.Tensor:
        """mean_b ||d logit / d x_b||^2 over normalised demo windows (differentiable)."""
        x = demo_norm.detach().requires_grad_(True)
        logit = self.logits_normalized(x)
        (grad,) = torch.autograd.grad(logit.sum(), x, create_graph=True)
        return grad.pow(2).sum(dim=-1).mean()

    def loss(
        self,
        demo: torch.Tensor,
        policy: torch.Tensor,
        grad_penalty: float,
        logit_reg: float,
        weight_decay: float,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Total loss and its named terms for raw demo and policy windows."""
        demo_norm = self.normalize(demo)
        demo_logit = self.logits_normalized(demo_norm)
        policy_logit = self(policy)
        bce = 0.5 * (
            F.binary_cross_entropy_with_logits(demo_logit, torch.ones_like(demo_logit))
            + F.binary_cross_entropy_with_logits(policy_logit, torch.zeros_like(policy_logit))
        )
        gp = self.gradient_penalty(demo_norm)
        logit_l2 = self.logit.weight.pow(2).sum()
        decay = sum(m.weight.pow(2).sum() for m in self.trunk if isinstance(m, nn.Linear)) + logit_l2
        total = bce + grad_penalty * gp + logit_reg * logit_l2 + weight_decay * decay
        with torch.no_grad():
            terms = {
                "disc_bce": bce.detach(),
                "disc_grad_penalty": gp.detach(),
                "disc_logit_l2": logit_l2.detach(),
                "disc_acc_demo": (demo_logit > 0).float().mean(),
                "disc_acc_policy": (policy_logit < 0).float().mean(),
            }
        return total, terms


class ReplayBuffer:
    """Older policy windows for the discriminator. Fills up, then keeps each new sample with
    probability `keep_prob` in a random slot (ASE/AMP keep 0.01), so it spans many iterations."""

    def __init__(self, capacity: int, dim: int, keep_prob: float = 0.01, seed: int = 0, device="cpu") -> None:
        self.capacity, self.keep_prob = int(capacity), float(keep_prob)
        self.data = torch.zeros(self.capacity, dim, device=device)
        self.size = 0
        self.generator = torch.Generator(device=device).manual_seed(seed)

    def insert(self, x: torch.Tensor) -> None:
        x = x.detach().to(self.data.device)
        room = min(self.capacity - self.size, x.shape[0])
        if room > 0:
            self.data[self.size : self.size + room] = x[:room]
            self.size += room
            x = x[room:]
        if x.shape[0] == 0:
            return
        keep = torch.rand(x.shape[0], generator=self.generator, device=self.data.device) < self.keep_prob
        kept = x[keep]
        if kept.shape[0]:
            slots = torch.randint(0, self.capacity, (kept.shape[0],), generator=self.generator, device=self.data.device)
            self.data[slots] = kept

    def sample(self, n: int) -> torch.Tensor:
        idx = torch.randint(0, self.size, (n,), generator=self.generator, device=self.data.device)
        return self.data[idx]

    def state_dict(self) -> dict:
        return {"data": self.data[: self.size].clone(), "size": self.size}

    def load_state_dict(self, state: dict) -> None:
        n = min(int(state["size"]), self.capacity)
        self.data[:n] = state["data"][:n].to(self.data.device)
        self.size = n
