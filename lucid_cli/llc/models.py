"""Actor/critic model for rsl-rl that keeps the skill latent z out of input normalisation.

rsl-rl's MLPModel normalises the whole concatenated input; ASE never normalises z (it lies on
the unit sphere and its anchors must stay exact). This subclass normalises the other groups and
appends the latent groups raw (or, for ASE's unstructured latent, through a style MLP).
Input layout: [normalised non-latent groups..., latent groups...].
"""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization
from tensordict import TensorDict

from lucid_cli.nets import mlp

LATENT_GROUP = "latent"


class StyleEmbedding(nn.Module):
    """ASE's actor path for z: an MLP to a tanh style code of z's width (used for the
    unstructured latent; the structured latent goes in as it is)."""

    def __init__(self, dim: int, hidden: list[int]) -> None:
        super().__init__()
        self.net = mlp(dim, hidden, dim, out_act=nn.Tanh)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z)


class LatentMLPModel(MLPModel):
    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        latent_groups: tuple[str, ...] | list[str] = (LATENT_GROUP,),
        latent_embed_hidden: list[int] | None = None,
        **kwargs,
    ) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        self.latent_groups = [g for g in self.obs_groups if g in latent_groups]
        self.state_groups = [g for g in self.obs_groups if g not in latent_groups]
        if not self.state_groups:
            raise ValueError(f"obs set {obs_set!r} has only latent groups; it needs at least one state group")
        self.state_dim = sum(obs[g].shape[-1] for g in self.state_groups)
        self.latent_dim = sum(obs[g].shape[-1] for g in self.latent_groups)
        if self.obs_normalization:
            self.obs_normalizer = EmpiricalNormalization(self.state_dim)
        # identity for the structured latent; ASE's style MLP when hidden sizes are given
        self.latent_embed = StyleEmbedding(self.latent_dim, list(latent_embed_hidden)) if latent_embed_hidden else nn.Identity()

    def _state(self, obs: TensorDict) -> torch.Tensor:
        return torch.cat([obs[g] for g in self.state_groups], dim=-1)

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        z = torch.cat([obs[g] for g in self.latent_groups], dim=-1)
        return torch.cat([self.obs_normalizer(self._state(obs)), self.latent_embed(z)], dim=-1)

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            self.obs_normalizer.update(self._state(obs))

    def forward_split(self, state: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        """Deterministic output for pre-concatenated state (raw) and latent tensors (export path)."""
        out = self.mlp(torch.cat([self.obs_normalizer(state), self.latent_embed(latent)], dim=-1))
        return self.distribution.deterministic_output(out) if self.distribution is not None else out


def widen_state_inputs(state_dict: dict, at: int, width: int) -> dict:
    """A LatentMLPModel state dict with `width` state inputs inserted at index `at`: zero weights
    in the first layer and an identity normaliser (mean 0, var 1) for them, so the model gives
    the same outputs as before whatever the new inputs hold; training then finds their use."""
    out = dict(state_dict)
    for name, fill in (("obs_normalizer._mean", 0.0), ("obs_normalizer._var", 1.0), ("obs_normalizer._std", 1.0)):
        if name in out:
            t = out[name]
            out[name] = torch.cat([t[..., :at], t.new_full((*t.shape[:-1], width), fill), t[..., at:]], dim=-1)
    w = out["mlp.0.weight"]
    out["mlp.0.weight"] = torch.cat([w[:, :at], w.new_zeros(w.shape[0], width), w[:, at:]], dim=1)
    return out
