"""Each env's progress through its task, and the one rule that moves it on.

`TaskState` is everything about a task that a control step changes (which object is active,
which are placed, where along its guidance path the env is, what it placed last); `advance`
is the step's task logic as a pure function of that state, the task's tables and what the
physics shows, returning the next state and the step's events. The env (sim/env.py) owns one
`TaskState`, calls `advance` once per control step between the physics and the reward, and
resets rows with `TaskState.reset`. The arrays are NumPy (cpu backend) or torch tensors on the
env's device (warp backend); `advance` works on either.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from lucid_cli.arrays import device, namespace


@dataclass
class TaskState:
    """Per-env task progress (n envs, M object slots)."""

    active: np.ndarray       # (n,) int: index in the move order of the object being worked on
    placed: np.ndarray       # (n, M) bool: objects placed (each counts once)
    wp_index: np.ndarray     # (n,) int: the guidance waypoint reached on the active object's path
    obj_start_z: np.ndarray  # (n,) m: the active object's resting height (lift is measured from it)
    prev_pos: np.ndarray     # (n, 3): the object placed last (the retreat term moves away from it)
    has_prev: np.ndarray     # (n,) bool: an object has been placed this episode

    @classmethod
    def zeros(cls, n: int, m: int, like=None) -> "TaskState":
        """Nothing placed anywhere; NumPy arrays, or arrays of `like`'s namespace, device and float dtype."""
        xp, dev = (np, None) if like is None else (namespace(like), device(like))
        real = xp.float64 if like is None else like.dtype
        z = functools.partial(xp.zeros, device=dev)
        return cls(z(n, dtype=xp.int64), z((n, m), dtype=xp.bool), z(n, dtype=xp.int64),
                   z(n, dtype=real), z((n, 3), dtype=real), z(n, dtype=xp.bool))

    def reset(self, ids: np.ndarray, rest_z: np.ndarray) -> None:
        """Rows ids back to the first object, nothing placed, with its resting height rest_z."""
        self.active[ids] = 0
        self.placed[ids] = False
        self.wp_index[ids] = 0
        self.prev_pos[ids] = 0.0
        self.has_prev[ids] = False
        self.obj_start_z[ids] = rest_z


def nearest_post(path: np.ndarray, npre: np.ndarray, nlast: np.ndarray, obj_xy: np.ndarray) -> np.ndarray:
    """(n,) index of the `post` waypoint nearest each object: path (n, P, 2) one object's waypoints
    per row, npre and nlast (n,) its `pre` count and last index, obj_xy (n, 2)."""
    xp = namespace(path)
    gap = xp.linalg.vector_norm(path - obj_xy[:, None, :2], axis=-1)   # (n, P)
    j = xp.arange(path.shape[1], device=device(path))
    return xp.argmin(xp.where((j < npre[:, None]) | (j > nlast[:, None]), float("inf"), gap), axis=1)


def start_waypoint(npre: np.ndarray, nlast: np.ndarray, lifted: np.ndarray, near: np.ndarray,
                   nearest_post: np.ndarray) -> np.ndarray:
    """The waypoint a reset row starts on: when its object starts lifted (a reference-state start
    in a carry or a set-down), the `post` waypoint nearest the object (`nearest_post`); the last
    of `pre` (beside the object) when the humanoid starts near it (in a pick-up); else the first.
    Starting every row on the first `pre` waypoint sent a carry start back along the approach
    path (measured: a median 2.6 m away, often behind the humanoid), and the first `post` one sent
    a set-down start a metre from its goal back to the box (docs/BENCHMARKS.md)."""
    xp = namespace(npre)
    index = xp.where(lifted, nearest_post, xp.where(near, npre - 1, 0))
    return xp.clip(index, 0, nlast)


REST_SPEED = 0.05  # m/s: a box slower than this has come to rest (a set-down lowers it at about 0.3 m/s)


@dataclass(frozen=True)
class Thresholds:
    """The env's task thresholds (EnvConfig's sim knobs of the same names; base.yaml explains them)."""

    lift_threshold: float
    place_xy: float
    place_z: float
    place_speed: float
    waypoint_radius: float
    follow_dropped: bool  # sim.follow_dropped: the guidance goes back to a box dropped on its way


@dataclass(frozen=True)
class Events:
    """What a step did to the task, per env (n,) bool."""

    lifted: np.ndarray        # the active object is above its resting height by lift_threshold
    just_placed: np.ndarray   # an object became placed this step
    switched: np.ndarray      # the active object changed (the next one in the move order)
    in_post: np.ndarray       # the guidance is on the carry path (after `pre`)
    placed_active: np.ndarray  # the (new) active object is placed
    dropped: np.ndarray       # with follow_dropped: the carried object came back to rest short of its goal; the
                              # guidance is back on the last `pre` waypoint, which the env moves to where it lies


def advance(task: TaskState, *, paths: np.ndarray, npre: np.ndarray, nlast: np.ndarray, goal_pos: np.ndarray,
            n_move: np.ndarray, obj_pos: np.ndarray, obj_speed: np.ndarray, feet_xy: np.ndarray,
            box_z: np.ndarray, offset: np.ndarray, gate: np.ndarray, th: Thresholds) -> tuple[TaskState, Events]:
    """The next task state and this step's events; `task` is not changed.

    Tables (per env): paths (n, M, P, 2) each object's `pre` then `post` waypoints, npre and
    nlast (n, M) the count of `pre` waypoints and the last index, goal_pos (n, M, 3), n_move (n,).
    Physics: obj_pos (n, 3) and obj_speed (n,) of the active object, feet_xy (n, 2) the feet's
    midpoint, box_z (n, M) every object slot's height now. Guidance: offset (n, 2), gate (n,).

    Rules: the active object is placed when it rests (slower than place_speed) within place_xy
    of its goal in xy and place_z in height. The waypoint advances while the gate is open and the
    tracker (the feet on `pre`, the object on `post`) is within waypoint_radius of it; the last
    `pre` waypoint (beside the object) is passed only once the object is lifted. A placement
    makes the next object of the move order active, at its first waypoint, with its current
    height as its resting height. With `follow_dropped`, an object on `post` that is no longer
    lifted, not placed and at rest (REST_SPEED) is `dropped`: the guidance goes back to the last
    `pre` waypoint, and a lift there resumes `post` at the waypoint nearest the object (not the
    first, which may lie behind where it was dropped). Without it the guidance stayed on `post`
    and walked the humanoid on without its box (docs/BENCHMARKS.md, fourteenth stint).
    """
    xp = namespace(obj_pos)
    i = xp.arange(task.active.shape[0], device=device(obj_pos))
    act = task.active
    goal = goal_pos[i, act]
    lifted = obj_pos[:, 2] - task.obj_start_z > th.lift_threshold
    ok = (xp.linalg.vector_norm(obj_pos[:, :2] - goal[:, :2], axis=-1) < th.place_xy) & \
         (xp.abs(obj_pos[:, 2] - goal[:, 2]) < th.place_z) & (obj_speed < th.place_speed) & \
         (act < n_move) & ~task.placed[i, act]
    placed = xp.asarray(task.placed, copy=True)
    placed[i[ok], act[ok]] = True
    # guidance: follow `pre` with the feet, then (once lifted) `post` with the object
    wp = paths[i, act, task.wp_index] + offset
    in_post = task.wp_index >= npre[i, act]
    tracker = xp.where(in_post[:, None], obj_pos[:, :2], feet_xy)
    near = xp.linalg.vector_norm(tracker - wp, axis=-1) < th.waypoint_radius
    at_last_pre = task.wp_index == npre[i, act] - 1
    step = gate & (task.wp_index < nlast[i, act]) & xp.where(at_last_pre, lifted, near)
    wp_index = task.wp_index + xp.astype(step, task.wp_index.dtype)
    dropped = xp.zeros_like(ok)
    if th.follow_dropped:
        resume = xp.astype(nearest_post(paths[i, act], npre[i, act], nlast[i, act], obj_pos), wp_index.dtype)
        wp_index = xp.where(step & at_last_pre, resume, wp_index)
        # at rest and not placed (this step or before): a box lowered by a set-down is still moving
        dropped = in_post & ~lifted & ~placed[i, act] & (obj_speed < REST_SPEED)
        wp_index = xp.where(dropped, npre[i, act] - 1, wp_index)
    prev_pos, has_prev = xp.asarray(task.prev_pos, copy=True), task.has_prev | ok
    prev_pos[ok] = obj_pos[ok]
    # next subtask: the first unplaced object in `move` order
    switched = ok & (act + 1 < n_move)
    active, obj_start_z = act, task.obj_start_z
    if bool(xp.any(switched)):
        active = xp.where(switched, act + 1, act)
        wp_index = xp.where(switched, 0, wp_index)
        obj_start_z = xp.where(switched, box_z[i, active], obj_start_z)
        lifted = lifted & ~switched  # the next object starts at rest
    nxt = replace(task, active=active, placed=placed, wp_index=wp_index, obj_start_z=obj_start_z,
                  prev_pos=prev_pos, has_prev=has_prev)
    return nxt, Events(lifted=lifted, just_placed=xp.asarray(ok, copy=True), switched=switched,
                       in_post=wp_index >= npre[i, active], placed_active=placed[i, active], dropped=dropped)
