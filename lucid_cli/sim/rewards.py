"""Named task-reward terms of the LLC curriculum (reference/algorithms.md; TokenHSI carry,
HumanVLA rearrangement). Each term maps a RewardState (one row per env: NumPy arrays, or torch
tensors on the env's device) to (n,) values of the same kind; the env sums `weight * term` over
the weights its config names (the curriculum stage picks them). Shaping terms lie in [0, 1] and saturate to 1 once their phase is done;
`power` and `object_speed` are penalties (>= 0) and take negative weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from lucid_cli.arrays import device, namespace

from lucid_cli.errors import LucidError


@dataclass(frozen=True)
class RewardParams:
    """`sim.rewards`: the shaping constants (configs/base.yaml holds the values and their meaning)."""

    walk_speed: float        # m/s
    near_object: float       # m
    hands_radius: float      # m
    lift_height: float       # m
    carry_speed: float       # m/s
    place_xy: float          # m
    place_z: float           # m
    retreat_distance: float  # m
    object_speed_max: float  # m/s
    front_width: float       # m


@dataclass
class RewardState:
    """What the reward terms read; world frame, metres, seconds."""

    root_pos: np.ndarray        # (n, 3)
    root_vel: np.ndarray        # (n, 3)
    root_prev: np.ndarray       # (n, 3) root position one control step earlier
    heading: np.ndarray         # (n, 2) unit xy vector the root faces
    dt: float                   # s per control step
    hands_pos: np.ndarray       # (n, 2, 3) right hand, left hand (humanoid.HAND_IDX order)
    obj_pos: np.ndarray         # (n, 3) active object centre
    obj_mat: np.ndarray         # (n, 3, 3) its rotation (box frame to world)
    obj_half: np.ndarray        # (n, 3) its half side lengths
    obj_vel: np.ndarray         # (n, 3)
    obj_init_pos: np.ndarray    # (n, 3) where the active object started this subtask
    goal_pos: np.ndarray        # (n, 3) active object's goal centre
    waypoint: np.ndarray        # (n, 2) current guidance waypoint (offset applied)
    in_post: np.ndarray         # (n,) bool: guidance is on the carry path
    lifted: np.ndarray          # (n,) bool: active object lifted above its start
    placed: np.ndarray          # (n,) bool: active object placed (phase complete)
    just_placed: np.ndarray     # (n,) bool: an object became placed this step
    prev_pos: np.ndarray        # (n, 3) the last placed object (retreat), any if has_prev False
    has_prev: np.ndarray        # (n,) bool
    power: np.ndarray           # (n,) sum |tau * qdot| over the hinges, W


def _xy_norm(v: np.ndarray) -> np.ndarray:
    xp = namespace(v)
    return xp.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)


def _over_goal(s: RewardState, p: RewardParams) -> np.ndarray:
    """(n,) bool: the active object's centre within place_xy of its goal, in xy."""
    return _xy_norm(s.goal_pos - s.obj_pos) < p.place_xy


def _speed_toward(vel: np.ndarray, frm: np.ndarray, to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(speed of vel along the xy direction frm -> to, xy distance)."""
    xp = namespace(vel)
    d = to[..., :2] - frm[..., :2]
    dist = _xy_norm(d)
    u = d / xp.maximum(dist, 1e-6)[..., None]
    return (vel[..., 0] * u[..., 0] + vel[..., 1] * u[..., 1]), dist


def walk(s: RewardState, p: RewardParams) -> np.ndarray:
    """Approach the active object, as ASE's location task: 0.5 position + 0.4 speed + 0.1 facing.

    position exp(-0.5 d^2) pulls from any distance; speed exp(-4 max(v* - v, 0)^2) is one-sided
    (faster than v* is not punished) with v the root's displacement toward the object over the
    last control step; facing max(<heading, direction>, 0). Within near_object speed and facing
    count as met; the whole term is 1 once the object is lifted or placed.
    """
    xp = namespace(s.root_pos)
    v, dist = _speed_toward((s.root_pos - s.root_prev) / s.dt, s.root_pos, s.obj_pos)
    d = s.obj_pos[:, :2] - s.root_pos[:, :2]
    facing = xp.maximum((s.heading * d).sum(axis=-1) / xp.maximum(dist, 1e-6), 0.0)
    speed = xp.exp(-4.0 * xp.maximum(p.walk_speed - v, 0.0) ** 2)
    near = dist < p.near_object
    r = 0.5 * xp.exp(-0.5 * dist ** 2) + 0.4 * xp.where(near, 1.0, speed) + 0.1 * xp.where(near, 1.0, facing)
    return xp.where(s.lifted | s.placed, 1.0, r)


def approach(s: RewardState, p: RewardParams) -> np.ndarray:
    """Speed toward the active object, linear up to walk_speed: clip(v / walk_speed, 0, 1), v as in
    `walk`. Standing still earns 0 and every step toward the object earns in proportion, where
    walk's exp terms give a standing policy almost no gradient (0.15 per m/s at v = 0, 3.5 m away:
    the budget of the CPU profiles; docs/BENCHMARKS.md). 1 within near_object, lifted or placed.
    """
    xp = namespace(s.root_pos)
    v, dist = _speed_toward((s.root_pos - s.root_prev) / s.dt, s.root_pos, s.obj_pos)
    r = xp.clip(v / p.walk_speed, 0.0, 1.0)
    return xp.where(s.lifted | s.placed | (dist < p.near_object), 1.0, r)


def front(s: RewardState, p: RewardParams) -> np.ndarray:
    """The object straight ahead once near it: exp(-(y / front_width)^2) for its centre's offset y
    to the root's left or right, while it lies ahead and within near_object; 0 farther or behind,
    1 once lifted or placed. `walk` counts facing as met within near_object (ASE), but the pickup
    prior starts only with the box in front (sim.pickup.lateral): measured in evaluation, the
    controller stopped with its box a median 0.26 m to the side (docs/BENCHMARKS.md)."""
    xp = namespace(s.root_pos)
    d = s.obj_pos[:, :2] - s.root_pos[:, :2]
    ahead = (s.heading * d).sum(axis=-1)
    side = s.heading[:, 0] * d[:, 1] - s.heading[:, 1] * d[:, 0]
    near = _xy_norm(d) < p.near_object
    r = xp.where(near & (ahead > 0), xp.exp(-(side / p.front_width) ** 2), 0.0)
    return xp.where(s.lifted | s.placed, 1.0, r)


def hands(s: RewardState, p: RewardParams) -> np.ndarray:
    """Hands on the object: exp(-5 ||mean(hands) - object||^2) within hands_radius of the root."""
    xp = namespace(s.root_pos)
    err = xp.sum((s.hands_pos.mean(axis=1) - s.obj_pos) ** 2, axis=-1)
    near = _xy_norm(s.obj_pos - s.root_pos) < p.hands_radius
    return xp.where(s.placed, 1.0, xp.where(near, xp.exp(-5.0 * err), 0.0))


def across_axis(heading: np.ndarray, box_mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k (n,), along (n, 2)): the box's horizontal axis (0 = x, 1 = y) closest to the root's
    left-right direction, and both axes' projections on the root's left: where hands close."""
    xp = namespace(heading)
    left = xp.stack([-heading[:, 1], heading[:, 0]], axis=-1)          # the root's left, xy
    along = xp.sum(box_mat[:, :2, :2] * left[:, :, None], axis=1)      # box x and y axes on it
    return xp.argmax(xp.abs(along), axis=1), along


def grasp(s: RewardState, p: RewardParams) -> np.ndarray:
    """Hands on two opposite side faces: exp(-10 (||right - R||^2 + ||left - L||^2)), where L and R
    are the centres of the faces along the box's horizontal axis closest to the root's left-right
    direction (L on the root's left); within hands_radius of the root, 1 once lifted or placed.
    Where the grip assist clamps (sim/grip.py); `hands` rewards only the hands' midpoint."""
    xp = namespace(s.root_pos)
    k, along = across_axis(s.heading, s.obj_mat)
    rows = xp.arange(k.shape[0], device=device(k))
    sign = xp.sign(along[rows, k]) + (along[rows, k] == 0)              # toward the left, never 0
    out = (sign * s.obj_half[rows, k])[:, None] * s.obj_mat[rows, :, k]  # centre -> left face, world
    err = xp.sum((s.hands_pos[:, 1] - (s.obj_pos + out)) ** 2, axis=-1) + \
        xp.sum((s.hands_pos[:, 0] - (s.obj_pos - out)) ** 2, axis=-1)
    near = _xy_norm(s.obj_pos - s.root_pos) < p.hands_radius
    return xp.where(s.lifted | s.placed, 1.0, xp.where(near, xp.exp(-10.0 * err), 0.0))


def lift(s: RewardState, p: RewardParams) -> np.ndarray:
    """Object height gain over lift_height, clipped to [0, 1]; 1 once placed or while the object is
    within place_xy of its goal, so lowering it onto the goal costs nothing (paying for height
    there, fine-tunes of the shipped controller began fewer set-downs; exempting all of
    near_object let boxes drop short of the goal for free: docs/BENCHMARKS.md, twenty-second stint)."""
    xp = namespace(s.root_pos)
    gain = xp.clip((s.obj_pos[:, 2] - s.obj_init_pos[:, 2]) / p.lift_height, 0.0, 1.0)
    return xp.where(s.placed | _over_goal(s, p), 1.0, gain)


def carry(s: RewardState, p: RewardParams) -> np.ndarray:
    """Object toward the waypoint (while lifted; stops kicking) and close to its goal."""
    xp = namespace(s.root_pos)
    target = xp.where(s.in_post[:, None], s.waypoint, s.goal_pos[:, :2])
    v, _ = _speed_toward(s.obj_vel, s.obj_pos, target)
    r_vel = xp.where(s.lifted & (v > 0), xp.exp(-5.0 * (p.carry_speed - v) ** 2), 0.0)
    goal_dist = _xy_norm(s.goal_pos - s.obj_pos)
    r_vel = xp.where(goal_dist < p.near_object, 1.0, r_vel)  # near the goal: speed no longer asked
    r_pos = xp.exp(-10.0 * xp.sum((s.goal_pos - s.obj_pos) ** 2, axis=-1))
    return xp.where(s.placed, 1.0, 0.5 * r_vel + 0.5 * r_pos)


def transport(s: RewardState, p: RewardParams) -> np.ndarray:
    """The lifted object to its goal, in the location form `walk` uses for the root (ASE):
    0.5 exp(-0.5 d^2) + 0.4 exp(-4 max(v* - v, 0)^2) + 0.1 exp(-10 e^2), d the object's xy
    distance to its goal, v its speed toward the waypoint (the goal off the carry path), v* =
    walk_speed (the box moves at the carrier's pace), e the 3-D distance to the goal. It counts
    while lifted or within near_object of the goal (lowering it there is allowed), where speed
    is met; 1 once placed. `carry` (TokenHSI) peaks at 1.5 m/s and is ~0 beyond 0.7 m: holding
    the box still earns nearly as much as carrying it at the gait's 0.8 m/s (docs/BENCHMARKS.md)."""
    xp = namespace(s.root_pos)
    target = xp.where(s.in_post[:, None], s.waypoint, s.goal_pos[:, :2])
    v, _ = _speed_toward(s.obj_vel, s.obj_pos, target)
    d = _xy_norm(s.goal_pos - s.obj_pos)
    near = d < p.near_object
    speed = xp.where(near, 1.0, xp.exp(-4.0 * xp.maximum(p.walk_speed - v, 0.0) ** 2))
    exact = xp.exp(-10.0 * xp.sum((s.goal_pos - s.obj_pos) ** 2, axis=-1))
    r = xp.where(s.lifted | near, 0.5 * xp.exp(-0.5 * d ** 2) + 0.4 * speed + 0.1 * exact, 0.0)
    return xp.where(s.placed, 1.0, r)


def carry_facing(s: RewardState, p: RewardParams) -> np.ndarray:
    """Face the carry path while the object is lifted: (1 + cos e) / 2, e the angle between the
    root's heading and its direction to the waypoint (the goal off the carry path); 1 within
    near_object of the goal or once placed, 0 on the floor. Why: from the hands, the trained
    controllers walked the box away from its goal with the heading error growing (74 -> 120 deg
    in 20 s, docs/BENCHMARKS.md), and `carry`/`transport` pay nothing for turning until the box
    already moves toward the goal; ASE's facing term max(cos e, 0) is flat beyond 90 deg."""
    xp = namespace(s.root_pos)
    target = xp.where(s.in_post[:, None], s.waypoint, s.goal_pos[:, :2])
    d = target - s.root_pos[:, :2]
    cos = (s.heading * d).sum(axis=-1) / xp.maximum(_xy_norm(d), 1e-6)
    near = _xy_norm(s.goal_pos - s.obj_pos) < p.near_object
    r = xp.where(near, 1.0, xp.where(s.lifted, 0.5 * (1.0 + cos), 0.0))
    return xp.where(s.placed, 1.0, r)


def place(s: RewardState, p: RewardParams) -> np.ndarray:
    """1 when the object rests at its goal: height within place_z and xy within place_xy."""
    xp = namespace(s.root_pos)
    ok = (xp.abs(s.obj_pos[:, 2] - s.goal_pos[:, 2]) < p.place_z) & _over_goal(s, p)
    return xp.where(s.placed | ok, 1.0, 0.0)


def retreat(s: RewardState, p: RewardParams) -> np.ndarray:
    """After a placement: move away from the placed object (saturates beyond retreat_distance)."""
    xp = namespace(s.root_pos)
    v, dist = _speed_toward(s.root_vel, s.prev_pos, s.root_pos)  # speed away from prev object
    r = xp.where(v > 0, xp.exp(-5.0 * (p.walk_speed - v) ** 2), 0.0)
    r = xp.where(dist > p.retreat_distance, 1.0, r)
    return xp.where(s.has_prev, r, 0.0)


def bonus(s: RewardState, p: RewardParams) -> np.ndarray:
    """Subtask-completion bonus: 1 on the step an object becomes placed."""
    xp = namespace(s.root_pos)
    return xp.astype(s.just_placed, s.root_pos.dtype)


def power(s: RewardState, p: RewardParams) -> np.ndarray:
    """Mechanical power sum |tau * qdot| (W); use a negative weight (ASE-style 0.0005)."""
    return s.power


def object_speed(s: RewardState, p: RewardParams) -> np.ndarray:
    """Object speed above object_speed_max (m/s); use a negative weight."""
    xp = namespace(s.root_pos)
    return xp.maximum(xp.linalg.vector_norm(s.obj_vel, axis=-1) - p.object_speed_max, 0.0)


TERMS = {"walk": walk, "approach": approach, "front": front, "hands": hands, "grasp": grasp, "lift": lift, "carry": carry, "transport": transport,
         "carry_facing": carry_facing, "place": place,
         "retreat": retreat, "bonus": bonus, "power": power, "object_speed": object_speed}


def check_weights(weights: dict) -> dict:
    """Validate a {term: weight} mapping against TERMS."""
    for name in weights:
        if name not in TERMS:
            raise LucidError(f"reward_weights: unknown term {name!r}; known: {', '.join(TERMS)}")
    return {k: float(v) for k, v in weights.items()}


def compute(s: RewardState, weights: dict, params: RewardParams) -> tuple[np.ndarray, dict]:
    """Weighted sum of the named terms and each term's (unweighted) values."""
    xp = namespace(s.root_pos)
    total = xp.zeros(s.root_pos.shape[0], dtype=s.root_pos.dtype, device=device(s.root_pos))
    terms = {}
    for name, w in weights.items():
        terms[name] = TERMS[name](s, params)
        total += w * terms[name]
    return total, terms
