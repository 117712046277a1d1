"""The LLC training view of an env: the oracle picks each env's skill from geometry, the latent
sampler turns it into z (Eq. 3, or ASE's prior), and z is written into the env's `latent`
group before the policy acts. Per-skill success and falls are tracked on the way. With a
guidance config, each env also holds a random HLC-style guidance (waypoint offset, gate) for a
random number of steps, so the frozen LLC has seen the HLC's action range (GuidanceSampler).

The env must provide `set_latent(z)` and the oracle's inputs, either as `skill_state()` (a dict
with oracle_skill's argument names) or, like lucid_cli.sim.env.LlcEnv, via `state()` (body_pos,
box_pos, goal_pos, active, placed and, for chains, prev_object_pos and has_prev) plus `obj_start_z`.
"""

from __future__ import annotations

import numpy as np
import torch
from rsl_rl.env import VecEnv

from lucid_cli.llc.latent import LatentSampler
from lucid_cli.llc.metrics import SkillTracker, SuccessRadii
from lucid_cli.llc.oracle import OracleThresholds, oracle_skill

ROOT_BODY = 0  # pelvis is the first body of LlcEnv.state()["body_pos"]


def skill_inputs(env) -> dict[str, torch.Tensor]:
    """The oracle's arguments for every env of a batched env (torch, world frame)."""
    if callable(getattr(env, "skill_state", None)):
        return env.skill_state()
    from lucid_cli.sim import humanoid as H

    st = env.state()
    i = np.arange(env.num_envs)
    act = st["active"]
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)
    out = {
        "root_pos": t(st["body_pos"][:, ROOT_BODY]),
        "hands_pos": t(st["body_pos"][:, list(H.HAND_IDX)]),
        "object_pos": t(st["box_pos"][i, act]),
        "object_rest_z": t(env.task.obj_start_z),
        "goal_pos": t(st["goal_pos"][i, act]),
        "placed": torch.as_tensor(st["placed"][i, act]),
    }
    if "prev_object_pos" in st:
        out["prev_object_pos"] = t(st["prev_object_pos"])
        out["has_prev"] = torch.as_tensor(np.asarray(st["has_prev"]))
    return out


class GuidanceSampler:
    """Per-env guidance held for U[hold_min, hold_max) steps, then redrawn: with probability
    offset_prob a waypoint offset uniform in the disc of radius offset_max (else none), and the
    gate closed with probability gate_closed_prob. A reset env starts with none (open gate)."""

    def __init__(self, n: int, offset_max: float, offset_prob: float, gate_closed_prob: float,
                 hold_min: int, hold_max: int, seed: int = 0):
        if not 1 <= hold_min < hold_max:
            raise ValueError(f"llc.guidance hold range [{hold_min}, {hold_max}) must satisfy 1 <= min < max")
        self.n, self.offset_max = n, float(offset_max)
        self.offset_prob, self.gate_closed_prob = float(offset_prob), float(gate_closed_prob)
        self.hold_min, self.hold_max = int(hold_min), int(hold_max)
        self.rng = np.random.default_rng(seed)
        self.offset = np.zeros((n, 2))
        self.gate = np.ones(n, dtype=bool)
        self.left = np.zeros(n, dtype=np.int64)

    def reset(self, ids: np.ndarray) -> None:
        self.offset[ids], self.gate[ids] = 0.0, True
        self.left[ids] = self.rng.integers(self.hold_min, self.hold_max, size=len(ids))

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        self.left -= 1
        ids = np.flatnonzero(self.left <= 0)
        if len(ids):
            k = len(ids)
            r = self.offset_max * np.sqrt(self.rng.random(k))  # uniform over the disc
            a = self.rng.uniform(0.0, 2 * np.pi, k)
            on = self.rng.random(k) < self.offset_prob
            self.offset[ids] = np.where(on[:, None], np.stack([r * np.cos(a), r * np.sin(a)], -1), 0.0)
            self.gate[ids] = self.rng.random(k) >= self.gate_closed_prob
            self.left[ids] = self.rng.integers(self.hold_min, self.hold_max, size=k)
        return self.offset, self.gate


class SkillEnv(VecEnv):
    def __init__(self, env: VecEnv, latent_cfg: dict, seed: int = 0, guidance_cfg: dict | None = None) -> None:
        self.env = env
        self.thresholds = OracleThresholds.from_config(latent_cfg["oracle"], env.cfg.lift_threshold)
        self.sampler = LatentSampler.from_config(latent_cfg, env.num_envs, seed=seed, device=env.device)
        self.tracker = SkillTracker(env.num_envs, SuccessRadii.of(env.cfg, self.thresholds), self.thresholds, device=env.device)
        self.skill = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
        self.guidance = None
        g = dict(guidance_cfg or {})
        if g and (g["offset_prob"] > 0 or g["gate_closed_prob"] > 0) and hasattr(env, "set_guidance"):
            self.guidance = GuidanceSampler(env.num_envs, env.cfg.guidance_offset_max, g["offset_prob"], g["gate_closed_prob"],
                                            int(g["hold_min"]), int(g["hold_max"]), seed=seed + 1)
            self.guidance.reset(np.arange(env.num_envs))
        self._set_latent()

    num_envs = property(lambda self: self.env.num_envs)
    num_actions = property(lambda self: self.env.num_actions)
    device = property(lambda self: self.env.device)
    cfg = property(lambda self: getattr(self.env, "cfg", {}))
    max_episode_length = property(lambda self: self.env.max_episode_length)

    @property
    def episode_length_buf(self):
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value):
        self.env.episode_length_buf = value

    def _set_latent(self) -> None:
        state = skill_inputs(self.env)
        self.skill = oracle_skill(**state, thresholds=self.thresholds)
        self.tracker.observe(state)
        self.env.set_latent(self.sampler.step(self.skill))
        if self.guidance is not None:
            offset, gate = self.guidance.step()
            self.env.set_guidance(offset=offset, gate=gate)

    def get_observations(self):
        return self.env.get_observations()

    def step(self, actions):
        _, rewards, dones, extras = self.env.step(actions)
        time_outs = extras.get("time_outs", torch.zeros_like(dones))
        self.tracker.episode_end(dones, time_outs)
        done_ids = dones.bool().nonzero(as_tuple=False).squeeze(-1)
        if done_ids.numel():
            self.sampler.reset(done_ids)
            if self.guidance is not None:
                self.guidance.reset(done_ids.cpu().numpy())
        self._set_latent()
        return self.env.get_observations(), rewards, dones, extras
