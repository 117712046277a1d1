"""Grip assist: a box clamped between both hands moves with them (`sim.grip`, off by default).

A documented deviation (docs/DEVIATIONS.md, "Grip assist"): the paper's humanoid holds a box
by friction alone, which takes on the order of 1e8-1e9 samples to learn; on two CPU cores the
gait-prior LLC reached its boxes but lifted none in 12M samples. With the assist, once both
hand centres are within `reach` of the box surface on opposite faces, a spring-damper holds
the box at its grip-time offset from the hands' midpoint (in the heading frame) and carries
its weight; the opposite force goes to the hands, split evenly, so the humanoid still feels
the load. The grip lets go when either hand is farther than `release` from the surface.
This is a force pair on the bodies (no weld constraint), so both physics backends run it.

All functions are pure array functions on batches (NumPy arrays or torch tensors: the env's
array kind, sim/env.py): the env decides grip/release once per control step
(`update`) and applies `forces` before every physics substep (a stiff spring held over a
33 ms control step overshoots).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from lucid_cli.arrays import device, namespace

GRAVITY = 9.81  # m/s^2; the scene's default gravity (-z)


@dataclass(frozen=True)
class GripParams:
    """`sim.grip` (configs/base.yaml holds the values and their meaning: one source)."""

    enabled: bool
    reach: float          # m
    release: float        # m
    stiffness: float      # 1/s^2
    damping: float        # 1/s
    spin_damping: float   # 1/s
    max_accel: float      # m/s^2


def surface_distance(hands: np.ndarray, box_pos: np.ndarray, box_mat: np.ndarray,
                     half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hand centres (n, 2, 3) against boxes (centre (n, 3), rotation (n, 3, 3), half sizes (n, 3)):
    returns the hands in the box frame (n, 2, 3) and their distances to the box surface (n, 2),
    0 inside."""
    xp = namespace(hands)
    local = xp.einsum("nji,nkj->nki", box_mat, hands - box_pos[:, None])
    outside = xp.clip(xp.abs(local) - half[:, None], min=0.0)
    return local, xp.linalg.vector_norm(outside, axis=-1)


def clamped(local: np.ndarray, dist: np.ndarray, half: np.ndarray, reach: float) -> np.ndarray:
    """(n,) bool: both hands within reach of the surface, on opposite faces of a horizontal box
    axis (the box centre between them along x or y of the box frame)."""
    xp = namespace(local)
    touching = xp.all(dist < reach, axis=1)
    opposite = xp.zeros(local.shape[0], dtype=xp.bool, device=device(local))
    for axis in (0, 1):
        a, b = local[:, 0, axis], local[:, 1, axis]
        opposite |= (a * b < 0) & (xp.minimum(xp.abs(a), xp.abs(b)) > 0.5 * half[:, axis])
    return touching & opposite


def update(held: np.ndarray, local: np.ndarray, dist: np.ndarray, half: np.ndarray,
           p: GripParams) -> tuple[np.ndarray, np.ndarray]:
    """One control step of the grip state: (held now, newly gripped). A grip starts on a clamp
    and lasts until a hand leaves `release` of the surface."""
    keep = held & namespace(dist).all(dist < p.release, axis=1)
    start = ~held & clamped(local, dist, half, p.reach)
    return keep | start, start


def heading_frame(yaw: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about z by yaw: heading-frame vectors to world."""
    xp = namespace(yaw)
    c, s = xp.cos(yaw), xp.sin(yaw)
    R = xp.zeros((yaw.shape[0], 3, 3), dtype=yaw.dtype, device=device(yaw))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def forces(held: np.ndarray, offset: np.ndarray, yaw: np.ndarray, hands: np.ndarray,
           hands_vel: np.ndarray, box_pos: np.ndarray, box_vel: np.ndarray, box_spin: np.ndarray,
           pelvis_spin: np.ndarray, mass: np.ndarray, inertia: np.ndarray,
           p: GripParams) -> tuple[np.ndarray, np.ndarray]:
    """The force pair of one substep: (wrench on the box (n, 6): world force then torque, force on
    each hand (n, 3)); zero where not held. `offset` (n, 3) is the box centre minus the hands'
    midpoint at grip time in the heading frame; velocities and spins are world-frame; mass and
    inertia (n,) are the box's mass and mean principal inertia."""
    xp = namespace(hands)
    target = xp.mean(hands, axis=1) + xp.einsum("nij,nj->ni", heading_frame(yaw), offset)
    acc = p.stiffness * (target - box_pos) - p.damping * (box_vel - xp.mean(hands_vel, axis=1))
    norm = xp.linalg.vector_norm(acc, axis=-1, keepdims=True)
    acc *= xp.clip(p.max_accel / xp.clip(norm, min=1e-9), max=1.0)
    acc[:, 2] += GRAVITY  # the hands carry the box's weight
    wrench = xp.zeros((held.shape[0], 6), dtype=hands.dtype, device=device(hands))
    wrench[:, :3] = mass[:, None] * acc
    wrench[:, 3:] = -p.spin_damping * inertia[:, None] * (box_spin - pelvis_spin)
    wrench[~held] = 0.0
    return wrench, -0.5 * wrench[:, :3]
