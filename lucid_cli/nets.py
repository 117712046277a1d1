"""The small neural pieces of the project's own networks (the LLC actor and critic are rsl-rl's):
the one MLP builder, the running normaliser, and save/load by constructor spec.

Two recipes: ReLU blocks (AMP's discriminator, ASE's style embedding) and DreamerV3's
Linear -> LayerNorm -> SiLU blocks (world model, HLC actor and critic). Layers are laid out as
nn.Sequential indices, so checkpoints of either recipe keep their parameter names.
"""

from __future__ import annotations

import torch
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


class RunningNorm(nn.Module):
    """Per-dimension running mean and variance over every batch it is shown (parallel Welford)."""

    def __init__(self, dim: int, eps: float = 1e-4, max_count: float = 1e8):
        super().__init__()
        self.eps = eps
        self.max_count = max_count  # caps the count so the statistics keep tracking a drifting buffer
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        x = x.reshape(-1, x.shape[-1]).to(self.mean)
        n = x.shape[0]
        if n == 0:
            return
        b_mean, b_var = x.mean(0), x.var(0, unbiased=False)
        tot = self.count + n
        delta = b_mean - self.mean
        self.mean += delta * n / tot
        self.var = (self.var * self.count + b_var * n + delta.pow(2) * self.count * n / tot) / tot
        self.count = torch.clamp(tot, max=self.max_count)

    def std(self) -> torch.Tensor:
        return (self.var + self.eps).sqrt()

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std()

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std() + self.mean


class SpecModule(nn.Module):
    """A network saved as its constructor arguments (`spec()`) beside its weights, so an artifact
    rebuilds it without the config that made it; a file that does not fit is one line naming the fix."""

    DESCRIPTION = "network"                  # what the message calls it
    REBUILD = "rebuild the stage that wrote it"
    # subclasses define spec() -> dict: the keyword arguments that rebuild them

    def save(self, path) -> None:
        torch.save({"spec": self.spec(), "state_dict": self.state_dict()}, path)

    @classmethod
    def load(cls, path, map_location="cpu"):
        from lucid_cli.errors import ArtifactError

        ckpt = torch.load(path, map_location=map_location, weights_only=True)
        net = cls(**ckpt["spec"])
        try:
            net.load_state_dict(ckpt["state_dict"])
        except RuntimeError as e:
            lines = str(e).splitlines()
            first = lines[1].strip() if len(lines) > 1 else str(e)
            raise ArtifactError(f"{cls.DESCRIPTION} {path} does not fit this version's {cls.__name__} ({first}); "
                                f"{cls.REBUILD}") from None
        return net
