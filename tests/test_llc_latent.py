"""The structured latent of Eq. 3, the ASE variant, and the oracle psi."""

import torch

from lucid_cli.llc.latent import (
    FETCH, LOCOMOTION, RELEASE, SKILLS, TRANSIT, TRANSPORT, LatentSampler, codebook, skill_of_latent,
    structured_latent,
)
from helpers import oracle_thresholds
from lucid_cli.llc.oracle import oracle_skill

TH = oracle_thresholds()  # base.yaml's


def test_structured_latent_is_unit_and_scaled_one_hot():
    g = torch.Generator().manual_seed(0)
    skill = torch.tensor([0, 1, 2, 3, 4, 2])
    eps = torch.randn(6, 59, generator=g)
    sigma = 0.3
    z = structured_latent(skill, eps, sigma, 5)
    assert z.shape == (6, 64)
    assert torch.allclose(z.norm(dim=-1), torch.ones(6), atol=1e-6)
    scale = 1.0 / torch.sqrt(1.0 + sigma**2 * eps.pow(2).sum(-1))
    expected_head = torch.nn.functional.one_hot(skill, 5).float() * scale[:, None]
    assert torch.allclose(z[:, :5], expected_head, atol=1e-6)
    assert torch.allclose(z[:, 5:], sigma * eps * scale[:, None], atol=1e-6)
    assert torch.equal(skill_of_latent(z, 5), skill)


def test_sampler_resamples_eps_on_schedule_and_follows_skill():
    s = LatentSampler("structured", 3, dim=16, n_skills=5, sigma_z=0.1, resample_min=3, resample_max=4, seed=0)
    skill = torch.tensor([0, 1, 4])
    zs = [s.step(skill) for _ in range(7)]
    tail = [z[:, 5:] for z in zs]
    assert torch.equal(tail[0], tail[1]) and torch.equal(tail[1], tail[2])  # held for 3 steps
    assert not torch.equal(tail[2], tail[3])  # redrawn on the 4th
    assert torch.equal(skill_of_latent(zs[-1], 5), skill)
    z_new = s.step(torch.tensor([2, 2, 2]))  # a skill switch changes the anchor immediately
    assert torch.equal(skill_of_latent(z_new, 5), torch.tensor([2, 2, 2]))


def test_unstructured_latent_and_codebook():
    s = LatentSampler("unstructured", 4, dim=64, n_skills=5, seed=0)
    z = s.step()
    assert torch.allclose(z.norm(dim=-1), torch.ones(4), atol=1e-6)
    book = codebook(5, 64, seed=7)
    assert book.shape == (5, 64) and torch.allclose(book.norm(dim=-1), torch.ones(5), atol=1e-6)
    assert torch.equal(book, codebook(5, 64, seed=7)) and not torch.equal(book, codebook(5, 64, seed=8))


def _state(root, hands, obj, rest_z, goal, placed):
    t = lambda v: torch.tensor([v], dtype=torch.float32)
    return dict(root_pos=t(root), hands_pos=t(hands), object_pos=t(obj), object_rest_z=torch.tensor([rest_z]),
                goal_pos=t(goal), placed=torch.tensor([placed]))


def test_oracle_labels_hand_made_phase_states():
    goal = [4.0, 0.0, 0.2]
    cases = {
        # far from the box
        LOCOMOTION: _state([0, 0, 0.9], [[0, 0.2, 0.9], [0, -0.2, 0.9]], [2.0, 0, 0.2], 0.2, goal, False),
        # 0.4 m from the box, box on the floor
        FETCH: _state([1.6, 0, 0.9], [[1.8, 0.2, 0.5], [1.8, -0.2, 0.5]], [2.0, 0, 0.2], 0.2, goal, False),
        # box 0.5 m up between the hands, halfway to the goal
        TRANSPORT: _state([2.5, 0, 0.9], [[2.9, 0.2, 0.7], [2.9, -0.2, 0.7]], [3.0, 0, 0.7], 0.2, goal, False),
        # box within 0.3 m of the goal in xy
        RELEASE: _state([3.5, 0, 0.9], [[3.8, 0.2, 0.5], [3.8, -0.2, 0.5]], [3.8, 0.1, 0.4], 0.2, goal, False),
        # placed, humanoid still next to it
        TRANSIT: _state([3.5, 0, 0.9], [[3.7, 0.2, 0.9], [3.7, -0.2, 0.9]], [4.0, 0, 0.2], 0.2, goal, True),
    }
    for expected, state in cases.items():
        assert oracle_skill(**state, thresholds=TH).item() == expected, SKILLS[expected]
    # placed and walked off beyond transit_clear: heading on is locomotion
    far = _state([2.0, 0, 0.9], [[2, 0.2, 0.9], [2, -0.2, 0.9]], [4.0, 0, 0.2], 0.2, goal, True)
    assert oracle_skill(**far, thresholds=TH).item() == LOCOMOTION
    # a box in the air without hands on it (kicked) is not transport
    kicked = _state([1.7, 0, 0.9], [[1.6, 0.2, 0.9], [1.6, -0.2, 0.9]], [2.1, 0, 0.6], 0.2, goal, False)
    assert oracle_skill(**kicked, thresholds=TH).item() == FETCH
    # crouched at a large box, the root 0.8 m back: the hands on it make it fetch (as the fetch clips are)
    crouched = _state([1.2, 0, 0.4], [[1.75, 0.3, 0.3], [1.75, -0.3, 0.3]], [2.0, 0, 0.25], 0.25, goal, False)
    assert oracle_skill(**crouched, thresholds=TH).item() == FETCH
    assert oracle_skill(**crouched, thresholds=oracle_thresholds(hold=0.2)).item() == LOCOMOTION
    # thresholds come from config
    assert oracle_skill(**cases[FETCH], thresholds=oracle_thresholds(near=0.3, hold=0.3)).item() == LOCOMOTION


def test_oracle_is_batched():
    states = [
        _state([0, 0, 0.9], [0, 0, 0.9], [2.0, 0, 0.2], 0.2, [4, 0, 0.2], False),
        _state([1.6, 0, 0.9], [1.8, 0, 0.5], [2.0, 0, 0.2], 0.2, [4, 0, 0.2], False),
    ]
    batch = {k: torch.cat([s[k] for s in states]) for k in states[0]}
    assert oracle_skill(**batch, thresholds=TH).tolist() == [LOCOMOTION, FETCH]


def test_oracle_gives_transit_after_a_chain_moved_on_to_the_next_object():
    # object A was placed at (4, 0); the env already made B (at (8, 0)) active
    state = _state([3.6, 0, 0.9], [3.6, 0, 0.9], [8.0, 0, 0.2], 0.2, [9, 0, 0.2], False)
    prev = torch.tensor([[4.0, 0.0, 0.2]])
    assert oracle_skill(**state, thresholds=TH, prev_object_pos=prev, has_prev=torch.tensor([True])).item() == TRANSIT
    walked_off = _state([5.8, 0, 0.9], [5.8, 0, 0.9], [8.0, 0, 0.2], 0.2, [9, 0, 0.2], False)
    assert oracle_skill(**walked_off, thresholds=TH, prev_object_pos=prev, has_prev=torch.tensor([True])).item() == LOCOMOTION
