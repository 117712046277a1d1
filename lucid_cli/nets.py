"""The one MLP builder of the project's own networks (the LLC actor and critic are rsl-rl's).

Two recipes: ReLU blocks (AMP's discriminator, ASE's style embedding) and DreamerV3's
Linear -> LayerNorm -> SiLU blocks (world model, HLC actor and critic). Layers are laid out as
nn.Sequential indices, so checkpoints of either recipe keep their parameter names.
"""

from __future__ import annotations

import torch.nn as nn


def mlp(in_dim: int, hidden, out_dim: int | None = None, *, dreamer: bool = False,
        out_act: type[nn.Module] | None = None, zero_out: bool = False) -> nn.Sequential:
    """Hidden blocks of Linear -> ReLU (or, with `dreamer`, Linear -> LayerNorm -> SiLU), then a
    linear output of out_dim (none when out_dim is None: a trunk), optionally followed by
    out_act; `zero_out` starts the output layer at zero (DreamerV3's critic)."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.LayerNorm(h), nn.SiLU()] if dreamer else [nn.Linear(d, h), nn.ReLU()]
        d = h
    if out_dim is not None:
        out = nn.Linear(d, out_dim)
        if zero_out:
            nn.init.zeros_(out.weight)
            nn.init.zeros_(out.bias)
        layers.append(out)
        if out_act is not None:
            layers.append(out_act())
    return nn.Sequential(*layers)
