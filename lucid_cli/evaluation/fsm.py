"""A TokenHSI-style finite-state adapter over our frozen LLC (the paper's scripted baseline).

Each object gets the same fixed skill plan, locomotion -> fetch -> transport -> release ->
transit. A stage ends when its distance (`stage_distance`) has stayed below `radius` (0.3 m)
for `dwell` consecutive control steps (tasks.md: 20 at test time); then the next stage starts.
After the last stage of an object the adapter hands off to the next object. The paper's
baselines reset the humanoid to a favourable pose at each handoff: with `reset_at_handoff` the
handoff happens as soon as release ends (transit is skipped, the humanoid is teleported by the
runner, which reads `FSMStep.handoff`); without it the humanoid walks through transit itself.

Everything here is batched numpy logic over distances, with no simulator, so it is testable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lucid_cli.llc.latent import FETCH, LOCOMOTION, RELEASE, TRANSIT, TRANSPORT

PLAN = (LOCOMOTION, FETCH, TRANSPORT, RELEASE, TRANSIT)
RADIUS = 0.3  # m, TokenHSI adapter's switching distance (tasks.md)
APPROACH_REACH = 0.4  # m: the locomotion stage ends this far short of the object centre (arm's reach)


@dataclass
class FSMStep:
    skill: np.ndarray  # (B,) int, the skill to command this step
    advanced: np.ndarray  # (B,) bool, a stage ended on this step
    handoff: np.ndarray  # (B,) bool, the active object changed on this step (teleport now if resetting)
    done: np.ndarray  # (B,) bool, every object of the task has been handed off


class SkillFSM:
    """Per-env stage, object index and dwell counter for a batch of B episodes."""

    def __init__(self, n_objects: np.ndarray | list[int], dwell: int = 20, radius: float = RADIUS, reset_at_handoff: bool = True):
        self.n_objects = np.asarray(n_objects, dtype=int)
        self.dwell = int(dwell)
        self.radius = float(radius)
        self.reset_at_handoff = bool(reset_at_handoff)
        # with a handoff reset, release is the last stage; otherwise transit is
        self.last_stage = PLAN.index(RELEASE) if reset_at_handoff else PLAN.index(TRANSIT)
        b = len(self.n_objects)
        self.stage = np.zeros(b, dtype=int)
        self.obj = np.zeros(b, dtype=int)
        self.count = np.zeros(b, dtype=int)

    @property
    def skill(self) -> np.ndarray:
        return np.asarray(PLAN)[self.stage]

    @property
    def done(self) -> np.ndarray:
        return self.obj >= self.n_objects

    def reset(self, env_ids: np.ndarray | None = None) -> None:
        ids = slice(None) if env_ids is None else np.asarray(env_ids)
        self.stage[ids] = 0
        self.obj[ids] = 0
        self.count[ids] = 0

    def step(self, distance: np.ndarray, n_steps: int = 1) -> FSMStep:
        """Advance on this step's stage distances (B,) m; finished envs stay finished.

        `n_steps` control steps elapsed with that distance (a macro step counts K of them)."""
        d = np.asarray(distance, dtype=float)
        live = ~self.done
        below = (d < self.radius) & live
        self.count = np.where(below, self.count + int(n_steps), 0)
        advanced = self.count >= self.dwell
        self.count[advanced] = 0
        handoff = advanced & (self.stage == self.last_stage)
        self.stage = np.where(advanced & ~handoff, self.stage + 1, self.stage)
        self.stage[handoff] = 0
        self.obj[handoff] += 1
        return FSMStep(skill=self.skill.copy(), advanced=advanced, handoff=handoff, done=self.done.copy())


def stage_distance(skill: np.ndarray, root_obj: np.ndarray, obj_goal: np.ndarray, lift: np.ndarray,
                   hand_obj: np.ndarray, held: np.ndarray, placed: np.ndarray, obj_index: np.ndarray,
                   lift_threshold: float) -> np.ndarray:
    """The distance (B,) m each env's current stage must bring below the radius, from what the
    compact state s^H shows (all (B,); distances in m, `placed` the count of placed objects):

    locomotion: root to object less APPROACH_REACH (0 once within arm's reach);
    fetch:      hands to object, once the object is lift_threshold above rest (else inf);
    transport:  object to goal (xy), while held (else inf);
    release:    0 once the env counts more objects placed than the FSM has handed off (else inf);
    transit:    0 (s^H has no placed-object geometry: transit lasts the dwell).
    """
    table = np.stack([
        np.maximum(0.0, root_obj - APPROACH_REACH),
        np.where(lift > lift_threshold, hand_obj, np.inf),
        np.where(held, obj_goal, np.inf),
        np.where(placed > obj_index, 0.0, np.inf),
        np.zeros(len(skill)),
    ], axis=1)  # PLAN order == skill index
    return table[np.arange(len(skill)), np.asarray(skill, dtype=int)]
