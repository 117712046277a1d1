"""A small synthetic VecEnv for the LLC's learning machinery (not a humanoid stand-in).

A 2-D point mass pushed by its action must reach a goal. It speaks the same contract the
humanoid env does for the LLC: TensorDict groups `policy`, `latent`, `critic`;
`extras["amp_obs"]` (a 10-step window of per-step features, computed before auto-reset);
`extras["time_outs"]`; `skill_state()` with the oracle's inputs. Its "reference motion" is
steady straight-line motion at 1 m/s, so a random policy's jittery windows are easy to tell apart.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict
from rsl_rl.env import VecEnv

from helpers import env_config


FEAT = 4  # per-step AMP features: velocity (2) + acceleration (2)
HISTORY = 10
DT = 0.1


class PointMassEnv(VecEnv):
    def __init__(self, num_envs: int = 8, latent_dim: int = 8, n_skills: int = 5, max_steps: int = 40, seed: int = 0,
                 nan_at_step: int | None = None, distance_field: bool = False):
        self.num_envs, self.num_actions, self.max_episode_length = num_envs, 2, max_steps
        # base.yaml's thresholds (the skill metrics read them); none of its physics is used
        self.device, self.cfg = "cpu", env_config(num_envs=num_envs)
        self.g = torch.Generator().manual_seed(seed)
        self.pos = torch.zeros(num_envs, 2)
        self.vel = torch.zeros(num_envs, 2)
        self.goal = torch.zeros(num_envs, 2)
        self.feat_hist = torch.zeros(num_envs, HISTORY, FEAT)
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.latent = torch.zeros(num_envs, latent_dim)
        # distance_field: one more observed field, as an env knob that adds one (sim.pickup.observe) does
        self.distance_field = distance_field
        self.obs_layout = [("goal_rel", 2), ("vel", 2)] + ([("distance", 1)] if distance_field else [])
        self.amp_obs_dim = FEAT * HISTORY
        self.nan_at_step, self.total_steps = nan_at_step, 0
        self._reset(torch.arange(num_envs))

    def set_latent(self, z: torch.Tensor) -> None:
        """The skill latent shown in the `latent` group (the LLC trainer's SkillEnv sets it)."""
        self.latent = z.clone()

    def _reset(self, ids: torch.Tensor) -> None:
        n = ids.numel()
        if n == 0:
            return
        self.pos[ids] = 0.0
        self.vel[ids] = 0.0
        ang = torch.rand(n, generator=self.g) * 2 * math.pi
        self.goal[ids] = 2.0 * torch.stack([ang.cos(), ang.sin()], -1)
        self.feat_hist[ids] = 0.0
        self.episode_length_buf[ids] = 0

    def skill_state(self) -> dict[str, torch.Tensor]:
        """The oracle's inputs: the point is the 'root', the goal stands in for the object."""
        root = torch.cat([self.pos, torch.full((self.num_envs, 1), 0.9)], -1)
        obj = torch.cat([self.goal, torch.full((self.num_envs, 1), 0.2)], -1)
        return {
            "root_pos": root, "hands_pos": root, "object_pos": obj,
            "object_rest_z": torch.full((self.num_envs,), 0.2), "goal_pos": obj + 10.0,
            "placed": torch.zeros(self.num_envs, dtype=torch.bool),
        }

    def get_observations(self) -> TensorDict:
        policy = torch.cat([self.goal - self.pos, self.vel], -1)
        if self.distance_field:
            policy = torch.cat([policy, (self.goal - self.pos).norm(dim=-1, keepdim=True)], -1)
        if self.nan_at_step is not None and self.total_steps >= self.nan_at_step:
            policy = policy.clone()
            policy[0, 0] = float("nan")
        return TensorDict({"policy": policy, "latent": self.latent, "critic": policy.clone()}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        a = actions.clamp(-1.0, 1.0)
        new_vel = 0.7 * self.vel + 0.6 * a
        acc = (new_vel - self.vel) / DT
        self.vel = new_vel
        self.pos = self.pos + DT * self.vel
        self.feat_hist = torch.roll(self.feat_hist, -1, dims=1)
        self.feat_hist[:, -1] = torch.cat([self.vel, 0.1 * acc], -1)
        amp_obs = self.feat_hist.flatten(1).clone()  # before the reset below
        dist = (self.goal - self.pos).norm(dim=-1)
        reward = torch.exp(-dist.pow(2))
        self.episode_length_buf += 1
        self.total_steps += 1
        fell = self.pos.norm(dim=-1) > 5.0
        time_out = self.episode_length_buf >= self.max_episode_length
        done = fell | time_out
        self._reset(done.nonzero().squeeze(-1))
        extras = {"time_outs": time_out & ~fell, "amp_obs": amp_obs, "log": {"/toy/goal_dist": dist.mean()}}
        return self.get_observations(), reward, done.long(), extras


def demo_windows(n: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Reference windows: constant 1 m/s heading with a slow turn, zero-ish acceleration."""
    g = generator or torch.Generator().manual_seed(123)
    ang0 = torch.rand(n, 1, generator=g) * 2 * math.pi
    turn = (torch.rand(n, 1, generator=g) - 0.5) * 0.1
    ang = ang0 + turn * torch.arange(HISTORY + 1).float()
    vel = torch.stack([ang.cos(), ang.sin()], -1)  # (n, H+1, 2)
    acc = (vel[:, 1:] - vel[:, :-1]) / DT
    return torch.cat([vel[:, 1:], 0.1 * acc], -1).flatten(1)


def random_policy_windows(n_envs: int = 64, steps: int = 20, seed: int = 0) -> torch.Tensor:
    env = PointMassEnv(n_envs, seed=seed)
    g = torch.Generator().manual_seed(seed)
    out = []
    for t in range(steps):
        _, _, _, extras = env.step(torch.rand(n_envs, 2, generator=g) * 2 - 1)
        if t >= HISTORY:
            out.append(extras["amp_obs"])
    return torch.cat(out)


def test_toy_env_contract():
    env = PointMassEnv(4)
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "latent", "critic"}
    _, rew, done, extras = env.step(torch.zeros(4, 2))
    assert rew.shape == (4,) and done.shape == (4,)
    assert extras["amp_obs"].shape == (4, env.amp_obs_dim)
    assert demo_windows(3).shape == (3, env.amp_obs_dim)
