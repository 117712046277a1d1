"""The world-model loss (paper Eq. 6) and its optimizer step.

    L_WM = ||s^c_hat_{t+1} - s^c_{t+1}||^2 / d_c + lambda_f BCE(s^f_hat_{t+1}, s^f_{t+1}) + lambda_zeta BCE(zeta_hat_t, zeta_t)

The squared error is taken in normalized residual units (the residual's running mean/std), so
every continuous dimension weighs the same whatever its physical scale; the BCE of the flags is
averaged over the d_f flags.
"""

from __future__ import annotations

import torch
from torch import nn

from lucid_cli.wm.model import WorldModel, encode_action


def wm_loss(wm: WorldModel, batch: dict[str, torch.Tensor], lambda_flags: float = 1.0, lambda_cont: float = 1.0) -> tuple[torch.Tensor, dict[str, float]]:
    """batch: s_c, s_f, skill, offset, gate, s_c_next, s_f_next, cont (see MacroBuffer.FIELDS)."""
    a = encode_action(batch["skill"], batch["offset"], batch["gate"], wm.n_skills, wm.offset_max)
    delta_n, flag_logits, cont_logit = wm.heads(batch["s_c"], batch["s_f"], a)
    target_n = wm.delta_norm.normalize(batch["s_c_next"] - batch["s_c"])
    mse = (delta_n - target_n).pow(2).sum(-1).mean() / wm.d_c
    bce = nn.functional.binary_cross_entropy_with_logits
    flags = bce(flag_logits, batch["s_f_next"].float()) if wm.d_f else delta_n.new_zeros(())
    cont = bce(cont_logit, batch["cont"].float())
    loss = mse + lambda_flags * flags + lambda_cont * cont
    return loss, {"wm/loss": float(loss.detach()), "wm/mse": float(mse.detach()), "wm/flag_bce": float(flags.detach()), "wm/cont_bce": float(cont.detach())}


class WMTrainer:
    """Adam on L_WM with gradient-norm clipping; updates the running statistics from each batch."""

    def __init__(self, wm: WorldModel, lr: float = 1e-4, grad_clip: float = 1000.0, lambda_flags: float = 1.0, lambda_cont: float = 1.0):
        self.wm = wm
        self.opt = torch.optim.Adam(wm.parameters(), lr=lr, eps=1e-8)  # DreamerV3: lr 1e-4, eps 1e-8
        self.grad_clip, self.lambda_flags, self.lambda_cont = grad_clip, lambda_flags, lambda_cont

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        self.wm.in_norm.update(batch["s_c"])
        self.wm.delta_norm.update(batch["s_c_next"] - batch["s_c"])
        loss, terms = wm_loss(self.wm, batch, self.lambda_flags, self.lambda_cont)
        if not torch.isfinite(loss):
            from lucid_cli.errors import LucidError

            raise LucidError("world-model loss became NaN/inf; lower wm.learning_rate or check the buffer for NaN states")
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        terms["wm/grad_norm"] = float(nn.utils.clip_grad_norm_(self.wm.parameters(), self.grad_clip))
        self.opt.step()
        return terms

    def state_dict(self) -> dict:
        return {"wm": self.wm.state_dict(), "opt": self.opt.state_dict()}

    def load_state_dict(self, sd: dict) -> None:
        self.wm.load_state_dict(sd["wm"])
        self.opt.load_state_dict(sd["opt"])


def fit(trainer: WMTrainer, buffer, updates: int, batch_size: int, rng, on_step=None) -> dict[str, float]:
    """`updates` single-step regression updates on mini-batches drawn uniformly from `buffer`."""
    from lucid_cli.wm.buffer import WM_FIELDS

    terms: dict[str, float] = {}
    for i in range(updates):
        terms = trainer.update(buffer.sample(batch_size, rng, fields=WM_FIELDS))
        if on_step is not None:
            on_step(i, terms)
    return terms
