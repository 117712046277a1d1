"""The LLC trains under HLC-style guidance (llc.guidance): offsets and closed gates it will see
from the HLC once frozen."""

import numpy as np
import torch

from helpers import env_config
from lucid_cli.config import base_config
from lucid_cli.llc.skill_env import GuidanceSampler, SkillEnv


def test_guidance_draws_cover_the_hlc_range_and_hold_for_the_configured_steps():
    g = GuidanceSampler(4000, offset_max=0.5, offset_prob=0.5, gate_closed_prob=0.1, hold_min=10, hold_max=60, seed=0)
    g.reset(np.arange(4000))
    assert not g.offset.any() and g.gate.all()              # a fresh episode starts unguided
    changes, prev = np.zeros(4000), g.offset.copy()
    for _ in range(60):                                      # every env redraws within hold_max steps
        offset, gate = g.step()
        changes += (offset != prev).any(axis=1)
        prev = offset.copy()
    norm = np.linalg.norm(offset, axis=1)
    assert norm.max() <= 0.5 + 1e-9
    assert 0.45 < (norm > 0).mean() < 0.55                   # offset_prob
    assert 0.08 < (~gate).mean() < 0.12                      # gate_closed_prob
    assert 0.45 < (norm[norm > 0] < 0.5 / np.sqrt(2)).mean() < 0.55  # uniform over the disc: half its area lies inside R/sqrt(2)
    assert changes.max() <= 60 // 10 + 1                     # held at least hold_min steps


class _GuidedToyEnv:
    """Just enough of an env for SkillEnv: oracle inputs, latent and guidance setters."""

    num_envs, num_actions, device, max_episode_length = 8, 2, "cpu", 100

    def __init__(self):
        self.cfg = env_config(num_envs=self.num_envs)  # base.yaml's thresholds and guidance bound (0.5 m)
        self.episode_length_buf = torch.zeros(8, dtype=torch.long)
        self.seen = []

    def skill_state(self):
        z = torch.zeros(8, 3)
        return {"root_pos": z, "hands_pos": torch.zeros(8, 2, 3), "object_pos": z + 3.0, "object_rest_z": torch.zeros(8),
                "goal_pos": z + 5.0, "placed": torch.zeros(8, dtype=torch.bool)}

    def set_latent(self, z):
        pass

    def set_guidance(self, offset=None, gate=None):
        self.seen.append((np.array(offset), np.array(gate)))

    def get_observations(self):
        return {}

    def step(self, actions):
        return {}, torch.zeros(8), torch.zeros(8, dtype=torch.long), {}


def test_skill_env_hands_the_guidance_to_the_env_each_step_and_only_when_configured():
    latent = {**base_config()["llc"]["latent"], "dim": 8}
    env = _GuidedToyEnv()
    wrapped = SkillEnv(env, latent, guidance_cfg={"offset_prob": 1.0, "gate_closed_prob": 0.0, "hold_min": 1, "hold_max": 2})
    for _ in range(3):
        wrapped.step(torch.zeros(8, 2))
    offset, gate = env.seen[-1]
    assert len(env.seen) == 4 and (np.linalg.norm(offset, axis=1) > 0).all() and gate.all()
    env2 = _GuidedToyEnv()
    SkillEnv(env2, latent, guidance_cfg={"offset_prob": 0.0, "gate_closed_prob": 0.0, "hold_min": 1, "hold_max": 2}).step(torch.zeros(8, 2))
    assert env2.seen == []                                   # switched off: the env's guidance is left alone
