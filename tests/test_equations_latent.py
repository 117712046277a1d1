"""The skill latent z (lucid_cli/llc/latent.py, paper Eq. 3 and the ASE ablation): shapes, edge
cases of D_z and the resampling range, per-env independence and seeding. Issue 13."""

import pytest
import torch

from lucid_cli.llc.latent import LatentSampler, skill_of_latent, structured_latent

CFG = {"kind": "structured", "dim": 12, "n_skills": 5, "sigma_z": 0.2, "resample_min": 2, "resample_max": 5}


def test_structured_latent_keeps_all_n_skill_slots_when_the_batch_uses_few_skills():
    """z has D_z = N + dim(eps) entries whatever skills the batch happens to hold (Eq. 3 one-hot over N)."""
    z = structured_latent(torch.tensor([0, 1]), torch.zeros(2, 3), 0.1, 5)
    assert z.shape == (2, 8)
    assert torch.equal(z, torch.tensor([[1.0, 0, 0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0, 0, 0]]))


def test_skill_of_latent_reads_the_anchor_over_any_leading_dims():
    """psi^-1 on a (T, B, D_z) block of latents gives the (T, B) skills (the `...` contract)."""
    skills = torch.tensor([[0, 4, 2], [3, 1, 1]])
    z = structured_latent(skills.reshape(-1), torch.randn(6, 4, generator=torch.Generator().manual_seed(0)), 0.1, 5)
    assert torch.equal(skill_of_latent(z.reshape(2, 3, 9), 5), skills)


def test_sampler_latent_has_dim_entries_for_both_kinds():
    """Both interfaces feed the policy a (num_envs, D_z) unit latent: structured = N + noise, ASE = D_z noise."""
    for kind in ("structured", "unstructured"):
        s = LatentSampler(kind, 3, dim=12, n_skills=5, seed=0)
        z = s.step(torch.tensor([0, 2, 4]))
        assert z.shape == (3, 12), kind
        assert torch.allclose(z.norm(dim=-1), torch.ones(3), atol=1e-6)


def test_latent_dim_equal_to_n_skills_is_allowed_and_gives_the_pure_one_hot():
    """Eq. 3 needs D_z >= N: D_z = N is the noise-free edge case, z = e_c exactly."""
    s = LatentSampler("structured", 2, dim=5, n_skills=5, seed=0)
    assert torch.equal(s.step(torch.tensor([1, 3])), torch.nn.functional.one_hot(torch.tensor([1, 3]), 5).float())
    with pytest.raises(ValueError):
        LatentSampler("structured", 2, dim=4, n_skills=5)


def test_empty_resample_range_is_rejected():
    """U[min, max) must hold at least one value: min == max is a config error, not a later crash."""
    with pytest.raises(ValueError):
        LatentSampler("structured", 2, dim=8, n_skills=5, resample_min=3, resample_max=3)
    with pytest.raises(ValueError):
        LatentSampler("structured", 2, dim=8, n_skills=5, resample_min=0, resample_max=3)
    LatentSampler("structured", 2, dim=8, n_skills=5, resample_min=3, resample_max=4)


def test_envs_reset_together_draw_independent_noise():
    """Each env gets its own eps at reset, not one draw shared across the batch."""
    s = LatentSampler("structured", 4, dim=10, n_skills=5, seed=0)
    noise = s.latent(torch.zeros(4, dtype=torch.long))[:, 5:]
    for i in range(4):
        for j in range(i + 1, 4):
            assert not torch.allclose(noise[i], noise[j])


def test_resetting_a_single_env_redraws_only_its_noise():
    """reset([i]) gives env i a fresh eps (a one-env reset is the common case) and leaves the others."""
    s = LatentSampler("structured", 3, dim=10, n_skills=5, resample_min=50, resample_max=60, seed=0)
    skill = torch.zeros(3, dtype=torch.long)
    before = s.step(skill)
    s.reset(torch.tensor([1]))
    after = s.latent(skill)
    assert not torch.allclose(before[1], after[1])
    assert torch.equal(before[0], after[0]) and torch.equal(before[2], after[2])
    assert 50 <= int(s.steps_left[1]) < 60  # the timer is redrawn from U[50, 60) too


def test_sampler_is_reproducible_from_its_seed_alone():
    """Same seed -> same latents and resample times, whatever the global torch RNG did; seeds differ."""
    def run(seed, global_seed):
        torch.manual_seed(global_seed)
        s = LatentSampler("structured", 3, dim=10, n_skills=5, resample_min=1, resample_max=4, seed=seed)
        torch.manual_seed(global_seed + 1)
        return torch.stack([s.step(torch.tensor([0, 1, 2])) for _ in range(6)]), s.steps_left.clone()
    (a, ta), (b, tb), (c, _) = run(0, 1), run(0, 2), run(1, 1)
    assert torch.equal(a, b) and torch.equal(ta, tb)
    assert not torch.equal(a, c)
    u1 = LatentSampler("unstructured", 3, dim=10, seed=4)
    torch.manual_seed(99)
    u2 = LatentSampler("unstructured", 3, dim=10, seed=4)
    assert torch.equal(u1.step(), u2.step())


def test_from_config_builds_the_configured_sampler():
    """llc.latent config keys reach the sampler (kind, D_z, N, sigma_z, resample range, seed)."""
    s = LatentSampler.from_config(CFG, num_envs=3, seed=7)
    assert (s.kind, s.num_envs, s.dim, s.n_skills, s.sigma_z, s.resample_min, s.resample_max) == ("structured", 3, 12, 5, 0.2, 2, 5)
    ref = LatentSampler("structured", 3, 12, 5, 0.2, 2, 5, seed=7)
    skill = torch.tensor([0, 1, 2])
    assert torch.equal(s.step(skill), ref.step(skill))
    assert s.device == torch.device("cpu")
