"""The skill latent z the LLC is conditioned on.

Two interfaces share one sampler:

- ``structured`` (the paper's Eq. 3): z = normalize([e_c; sigma_z * eps]), eps ~ N(0, I_{Dz-N}),
  with the skill c supplied per step (by the oracle during LLC training, by the HLC later).
- ``unstructured`` (ASE, the ablation): z = normalize(N(0, I_Dz)) on the unit sphere, the skill is
  ignored; at export a seeded codebook of N unit latents becomes the HLC's command set.

In both, the noise part (eps, or the whole z for ASE) is redrawn at reset and then every
U[resample_min, resample_max) control steps (ASE: U[1, 150)).
"""

from __future__ import annotations

import torch

from lucid_cli.config.choices import LATENT_KINDS, SKILLS

LOCOMOTION, FETCH, TRANSPORT, RELEASE, TRANSIT = range(5)


def structured_latent(skill: torch.Tensor, eps: torch.Tensor, sigma_z: float, n_skills: int) -> torch.Tensor:
    """Eq. 3: z = [e_c; sigma_z eps] / ||[e_c; sigma_z eps]||.  skill (B,) long, eps (B, Dz - N)."""
    onehot = torch.nn.functional.one_hot(skill.long(), n_skills).to(eps.dtype)
    z = torch.cat([onehot, sigma_z * eps], dim=-1)
    return z / z.norm(dim=-1, keepdim=True)


def hypersphere_latent(n: int, dim: int, generator: torch.Generator | None = None, device="cpu") -> torch.Tensor:
    """ASE's prior: a normalized standard Gaussian, uniform on the unit sphere."""
    z = torch.randn(n, dim, generator=generator, device=device)
    return z / z.norm(dim=-1, keepdim=True)


def codebook(n_skills: int, dim: int, seed: int) -> torch.Tensor:
    """The unstructured interface's command set: N unit latents from a seeded generator."""
    g = torch.Generator().manual_seed(int(seed))
    return hypersphere_latent(n_skills, dim, generator=g)


def skill_of_latent(z: torch.Tensor, n_skills: int) -> torch.Tensor:
    """The anchor a structured latent encodes (argmax over its first N dims)."""
    return z[..., :n_skills].argmax(dim=-1)


class LatentSampler:
    """Per-environment latent state for a batch of envs.

    Call ``reset(env_ids)`` when envs reset and ``step(skill)`` once per control step; ``step``
    returns the (num_envs, dim) latent to feed the policy this step.
    """

    def __init__(
        self,
        kind: str,
        num_envs: int,
        dim: int = 64,
        n_skills: int = 5,
        sigma_z: float = 0.1,
        resample_min: int = 1,
        resample_max: int = 150,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        if kind not in LATENT_KINDS:
            raise ValueError(f"latent kind {kind!r} is not one of {LATENT_KINDS}")
        if dim < n_skills:
            raise ValueError(f"latent dim {dim} must be >= n_skills {n_skills} (Eq. 3 needs D_z >= N)")
        if not 1 <= resample_min < resample_max:
            raise ValueError(f"resample range [{resample_min}, {resample_max}) must satisfy 1 <= min < max")
        self.kind, self.num_envs, self.dim, self.n_skills = kind, num_envs, dim, n_skills
        self.sigma_z, self.resample_min, self.resample_max = sigma_z, resample_min, resample_max
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device).manual_seed(int(seed))
        noise_dim = dim - n_skills if kind == "structured" else dim
        self.noise = torch.zeros(num_envs, noise_dim, device=self.device)
        self.steps_left = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.reset(torch.arange(num_envs, device=self.device))

    @classmethod
    def from_config(cls, latent_cfg: dict, num_envs: int, seed: int, device="cpu") -> "LatentSampler":
        return cls(
            latent_cfg["kind"], num_envs, latent_cfg["dim"], latent_cfg["n_skills"], latent_cfg["sigma_z"],
            latent_cfg["resample_min"], latent_cfg["resample_max"], seed=seed, device=device,
        )

    def _draw(self, ids: torch.Tensor) -> None:
        n = int(ids.numel())
        if n == 0:
            return
        eps = torch.randn(n, self.noise.shape[1], generator=self.generator, device=self.device)
        if self.kind == "unstructured":
            eps = eps / eps.norm(dim=-1, keepdim=True)
        self.noise[ids] = eps
        self.steps_left[ids] = torch.randint(
            self.resample_min, self.resample_max, (n,), generator=self.generator, device=self.device
        )

    def reset(self, env_ids: torch.Tensor) -> None:
        self._draw(env_ids.to(self.device).long())

    def step(self, skill: torch.Tensor | None = None) -> torch.Tensor:
        """Advance every env's resampling timer by one step and return this step's latent."""
        due = (self.steps_left <= 0).nonzero(as_tuple=False).squeeze(-1)
        self._draw(due)
        self.steps_left -= 1
        return self.latent(skill)

    def latent(self, skill: torch.Tensor | None = None) -> torch.Tensor:
        """The current latent without advancing the timers."""
        if self.kind == "unstructured":
            return self.noise.clone()
        if skill is None:
            raise ValueError("the structured latent needs a skill index per env (Eq. 3)")
        return structured_latent(skill.to(self.device), self.noise, self.sigma_z, self.n_skills)
