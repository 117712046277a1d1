"""The compact macro state s^H = (s^c continuous, s^f binary flags) the HLC and WM see.

All vectors are in the humanoid root's heading frame (yaw removed), so s^H does not change
when the whole scene is rotated about z or moved on the floor. "Active object" is the first
object of the task's `move` list that is not placed yet (the last one once all are placed).

Continuous part s^c (CONT_DIM = 19):

| idx | name | meaning (units) |
|---|---|---|
| 0-1 | obj_rel_xy | active object centre minus root, xy (m) |
| 2 | obj_lift | active object centre z minus its z at the subtask start (m) |
| 3-4 | goal_rel_xy | active object's goal minus the object, xy (m) |
| 5 | goal_dz | goal centre z minus object centre z (m) |
| 6-7 | wp_rel_xy | current guidance waypoint (offset applied) minus root, xy (m) |
| 8-9 | root_vel_xy | root linear velocity, xy (m/s) |
| 10 | root_height | root z (m) |
| 11 | root_up | z component of the root's z axis (1 upright, 0 lying) |
| 12 | hands_obj_dist | distance from the hands' midpoint to the object centre (m) |
| 13-14 | obj_vel_xy | active object linear velocity, xy (m/s) |
| 15 | obj_vel_z | active object vertical velocity (m/s) |
| 16-17 | next_rel_xy | next object to move minus root, xy (m); 0 when none |
| 18 | time_frac | episode time used, step / the env's horizon (macro.seconds_per_object x the task's objects) |

Flags s^f (FLAG_DIM = 5 + M_max):

| idx | name | meaning |
|---|---|---|
| 0 | near | root within near_radius (xy) of the active object |
| 1 | lifted | active object more than lift_threshold above its start |
| 2 | holding | lifted and the hands' midpoint within hold_radius of the object |
| 3 | at_target | active object within at_target (xy) of its goal |
| 4 | all_done | every object of the task is placed |
| 5 + k | placed_k | the k-th object of `move` is placed (0 for unused slots) |
"""

from __future__ import annotations

import numpy as np

CONT_NAMES = ("obj_rel_x", "obj_rel_y", "obj_lift", "goal_rel_x", "goal_rel_y", "goal_dz",
              "wp_rel_x", "wp_rel_y", "root_vel_x", "root_vel_y", "root_height", "root_up",
              "hands_obj_dist", "obj_vel_x", "obj_vel_y", "obj_vel_z", "next_rel_x",
              "next_rel_y", "time_frac")
CONT_DIM = len(CONT_NAMES)  # 19
FLAG_BASE = ("near", "lifted", "holding", "at_target", "all_done")


def flag_names(n_boxes: int) -> tuple[str, ...]:
    return FLAG_BASE + tuple(f"placed_{k}" for k in range(n_boxes))


def _hf(v: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """xy of world vectors (n, >=2) in the heading frame (rotate by -yaw)."""
    return np.stack([cos * v[:, 0] + sin * v[:, 1], -sin * v[:, 0] + cos * v[:, 1]], axis=-1)


def compute(*, root_pos, root_vel, root_up, yaw, obj_pos, obj_vel, obj_start_z, goal_pos,
            waypoint, hands_mid, next_pos, has_next, placed, all_done, time_frac,
            near_radius, lift_threshold, hold_radius, at_target) -> tuple[np.ndarray, np.ndarray]:
    """(s^c (n, 19), s^f (n, 5 + M)) as float32 from world-frame arrays (see the tables)."""
    c, s = np.cos(yaw), np.sin(yaw)
    obj_rel = _hf(obj_pos - root_pos, c, s)
    lift = obj_pos[:, 2] - obj_start_z
    cont = np.concatenate([
        obj_rel, lift[:, None],
        _hf(goal_pos - obj_pos, c, s), (goal_pos[:, 2] - obj_pos[:, 2])[:, None],
        _hf(waypoint - root_pos[:, :2], c, s),
        _hf(root_vel, c, s), root_pos[:, 2:3], root_up[:, None],
        np.linalg.norm(hands_mid - obj_pos, axis=-1)[:, None],
        _hf(obj_vel, c, s), obj_vel[:, 2:3],
        np.where(has_next[:, None], _hf(next_pos - root_pos, c, s), 0.0),
        time_frac[:, None],
    ], axis=-1)
    near = np.linalg.norm(obj_rel, axis=-1) < near_radius
    lifted = lift > lift_threshold
    holding = lifted & (np.linalg.norm(hands_mid - obj_pos, axis=-1) < hold_radius)
    at_t = np.linalg.norm(goal_pos[:, :2] - obj_pos[:, :2], axis=-1) < at_target
    flags = np.concatenate([np.stack([near, lifted, holding, at_t, all_done], axis=-1), placed],
                           axis=-1)
    return cont.astype(np.float32), flags.astype(np.float32)


def episode_horizon(seconds_per_object: float, n_objects, control_dt: float):
    """Steps of length dt in an episode whose budget is seconds_per_object per object: the one
    horizon of the macro level, shared by prefill and hlc_train (LlcEnv's time limit and
    time_frac, in control steps) and evaluate (the runner's episode end, in macro steps)."""
    return np.ceil(float(seconds_per_object) * np.asarray(n_objects) / float(control_dt) - 1e-9).astype(np.int64)
