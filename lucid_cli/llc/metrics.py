"""Per-skill success and fall rate from the oracle's view of training rollouts.

A *segment* is a maximal run of steps in one env with the same oracle skill. When it ends
(skill change, fall, time-out) it counts as a success if the skill's goal was met during it
(issue 5's definitions; each radius is a config knob, `SuccessRadii.of` names it):

    locomotion  the root came within `reach` (xy) of the object           (llc.latent.oracle.near, 0.5 m)
    fetch       the object rose more than `lift` above its rest height     (sim.lift_threshold, 0.1 m)
    transport   the object came within `transport` (xy) of its goal         (sim.at_target, 0.3 m)
    release     the object came within `release_xy` (xy) of its goal and
                `release_z` of its height                                   (sim.place_xy 0.2 m, place_z 5 cm)
    transit     the root gained `transit_gain` of xy distance from the
                object since the segment began                              (sim.rewards.retreat_distance, 1 m)
"""

from __future__ import annotations

import torch

from dataclasses import dataclass

from lucid_cli.llc.latent import FETCH, LOCOMOTION, RELEASE, SKILLS, TRANSIT, TRANSPORT
from lucid_cli.llc.oracle import OracleThresholds, oracle_skill



@dataclass(frozen=True)
class SuccessRadii:
    """When a segment of each skill counts as done (module docstring), in metres."""

    reach: float
    lift: float
    transport: float
    release_xy: float
    release_z: float
    transit_gain: float

    @classmethod
    def of(cls, env_cfg, thresholds: OracleThresholds) -> "SuccessRadii":
        """From the env's config (sim/env.EnvConfig) and psi's thresholds: one source each."""
        return cls(thresholds.near, thresholds.lift, env_cfg.at_target, env_cfg.place_xy, env_cfg.place_z,
                   env_cfg.rewards.retreat_distance)


def _transit_distance(state: dict[str, torch.Tensor]) -> torch.Tensor:
    """Root xy distance from the object transit walks away from: the previously placed one in a
    chain (the env has already moved on to the next), else the active one."""
    obj = state["object_pos"]
    if state.get("prev_object_pos") is not None and state.get("has_prev") is not None:
        use_prev = state["has_prev"].bool() & ~state["placed"].bool()
        obj = torch.where(use_prev[:, None], state["prev_object_pos"], obj)
    return (state["root_pos"][:, :2] - obj[:, :2]).norm(dim=-1)


def _goal_met(state: dict[str, torch.Tensor], start_dist: torch.Tensor, r: SuccessRadii) -> torch.Tensor:
    """(B, 5) bool: would a segment of each skill count as done in this state."""
    root, obj, goal = state["root_pos"], state["object_pos"], state["goal_pos"]
    root_obj = (root[:, :2] - obj[:, :2]).norm(dim=-1)
    obj_goal = (obj[:, :2] - goal[:, :2]).norm(dim=-1)
    met = torch.zeros(root.shape[0], len(SKILLS), dtype=torch.bool, device=root.device)
    met[:, LOCOMOTION] = root_obj < r.reach
    met[:, FETCH] = (obj[:, 2] - state["object_rest_z"]) > r.lift
    met[:, TRANSPORT] = obj_goal < r.transport
    met[:, RELEASE] = (obj_goal < r.release_xy) & ((obj[:, 2] - goal[:, 2]).abs() < r.release_z)
    met[:, TRANSIT] = (_transit_distance(state) - start_dist) > r.transit_gain
    return met


class SkillTracker:
    def __init__(self, num_envs: int, radii: SuccessRadii, thresholds: OracleThresholds, device="cpu") -> None:
        self.radii, self.thresholds = radii, thresholds
        self.skill = torch.full((num_envs,), -1, dtype=torch.long, device=device)
        self.met = torch.zeros(num_envs, dtype=torch.bool, device=device)
        self.start_dist = torch.zeros(num_envs, device=device)
        self.clear_counts()

    def clear_counts(self) -> None:
        self.segments = torch.zeros(len(SKILLS), dtype=torch.long)
        self.successes = torch.zeros(len(SKILLS), dtype=torch.long)
        self.episodes = 0
        self.falls = 0

    def _close(self, ids: torch.Tensor) -> None:
        ids = ids[self.skill[ids] >= 0]
        if ids.numel() == 0:
            return
        self.segments += torch.bincount(self.skill[ids].cpu(), minlength=len(SKILLS))
        self.successes += torch.bincount(self.skill[ids][self.met[ids]].cpu(), minlength=len(SKILLS))
        self.skill[ids] = -1

    def _credit(self, state: dict[str, torch.Tensor]) -> None:
        met = _goal_met(state, self.start_dist, self.radii)
        self.met |= met.gather(1, self.skill.clamp(min=0).unsqueeze(1)).squeeze(1) & (self.skill >= 0)

    def observe(self, state: dict[str, torch.Tensor]) -> None:
        """Feed the state of every env before its step's action (after resets). The state that
        ends a segment (e.g. the step the root comes near the object) still counts for it."""
        self._credit(state)
        skill = oracle_skill(**state, thresholds=self.thresholds)
        changed = (skill != self.skill).nonzero(as_tuple=False).squeeze(-1)
        self._close(changed)
        self.skill[changed] = skill[changed]
        self.met[changed] = False
        self.start_dist[changed] = _transit_distance(state)[changed]
        self._credit(state)

    def episode_end(self, dones: torch.Tensor, time_outs: torch.Tensor, terminal_state: dict | None = None) -> None:
        """Close the segments of envs that ended this step; a non-time-out end is a fall."""
        ids = dones.bool().nonzero(as_tuple=False).squeeze(-1)
        if ids.numel() == 0:
            return
        if terminal_state is not None:
            met = _goal_met(terminal_state, self.start_dist, self.radii)
            self.met |= met.gather(1, self.skill.clamp(min=0).unsqueeze(1)).squeeze(1) & dones.bool()
        self.episodes += int(ids.numel())
        self.falls += int((dones.bool() & ~time_outs.bool()).sum())
        self._close(ids)

    def summary(self) -> dict:
        success = {
            name: (float(self.successes[i]) / float(self.segments[i]) if self.segments[i] > 0 else None)
            for i, name in enumerate(SKILLS)
        }
        return {
            "skill_success": success,
            "skill_segments": {name: int(self.segments[i]) for i, name in enumerate(SKILLS)},
            "fall_rate": (self.falls / self.episodes) if self.episodes else None,
            "episodes": self.episodes,
        }
