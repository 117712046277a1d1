"""The 28-DoF humanoid: its MJCF, its names in qpos order, and the action -> PD-target map.

Facts come from reference/humanoid.md (AMP/ASE/HumanVLA humanoid). The MJCF lives in
assets/humanoid.xml; this module loads it as an `mujoco.MjSpec` so scene.py can add the
floor, furniture and boxes around it.

qpos layout of the humanoid (first in every scene): root position (3), root quaternion
(w, x, y, z) (4), then the 28 hinges in HINGE_NAMES order. qvel: root linear velocity (world
frame, 3), root angular velocity (body frame, MuJoCo's free-joint convention, 3), 28 hinges.
"""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco
import numpy as np

ASSET = Path(__file__).parent / "assets" / "humanoid.xml"

# 12 joints in qpos order; 3-hinge joints are three sequential hinges x, y, z.
JOINTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("abdomen", ("abdomen_x", "abdomen_y", "abdomen_z")),
    ("neck", ("neck_x", "neck_y", "neck_z")),
    ("right_shoulder", ("right_shoulder_x", "right_shoulder_y", "right_shoulder_z")),
    ("right_elbow", ("right_elbow",)),
    ("left_shoulder", ("left_shoulder_x", "left_shoulder_y", "left_shoulder_z")),
    ("left_elbow", ("left_elbow",)),
    ("right_hip", ("right_hip_x", "right_hip_y", "right_hip_z")),
    ("right_knee", ("right_knee",)),
    ("right_ankle", ("right_ankle_x", "right_ankle_y", "right_ankle_z")),
    ("left_hip", ("left_hip_x", "left_hip_y", "left_hip_z")),
    ("left_knee", ("left_knee",)),
    ("left_ankle", ("left_ankle_x", "left_ankle_y", "left_ankle_z")),
)
JOINT_NAMES = tuple(j for j, _ in JOINTS)
HINGE_NAMES = tuple(h for _, hs in JOINTS for h in hs)
NUM_HINGES = len(HINGE_NAMES)  # 28
# (start, count) of each joint's hinges in the 28-hinge vector
JOINT_SLICES = tuple(
    (sum(len(hs) for _, hs in JOINTS[:i]), len(JOINTS[i][1])) for i in range(len(JOINTS))
)

# 15 bodies in MuJoCo body order (ids 1..15 in every scene: the humanoid is added first).
BODY_NAMES = (
    "pelvis", "torso", "head",
    "right_upper_arm", "right_lower_arm", "right_hand",
    "left_upper_arm", "left_lower_arm", "left_hand",
    "right_thigh", "right_shin", "right_foot",
    "left_thigh", "left_shin", "left_foot",
)
NUM_BODIES = len(BODY_NAMES)  # 15
KEY_BODIES = ("right_hand", "left_hand", "right_foot", "left_foot")  # AMP key bodies (ASE order)
KEY_BODY_IDX = tuple(BODY_NAMES.index(b) for b in KEY_BODIES)
HAND_IDX = (BODY_NAMES.index("right_hand"), BODY_NAMES.index("left_hand"))
FOOT_IDX = (BODY_NAMES.index("right_foot"), BODY_NAMES.index("left_foot"))
HEAD_IDX = BODY_NAMES.index("head")
ROOT_BODY_ID = 1  # the pelvis's MuJoCo body id in every scene (world is 0)

NQ = 7 + NUM_HINGES  # 35
NV = 6 + NUM_HINGES  # 34
TOTAL_MASS = 48.9  # kg (humanoid.md)

# The standing pose (radians): the rest stance of the procedural clips (motion/procedural.py,
# pelvis at STAND_Z 0.86 m, feet flat), so default-pose resets start on the reference data;
# tests/test_env.py checks it against a locomotion clip's first frame.
DEFAULT_HINGES = {"right_elbow": -0.35, "left_elbow": -0.35,
                  "right_hip_y": -0.2242, "left_hip_y": -0.2242, "right_knee": 0.4548, "left_knee": 0.4548,
                  "right_ankle_y": -0.2306, "left_ankle_y": -0.2306,
                  "right_shoulder_x": -0.12, "left_shoulder_x": 0.12}


def humanoid_spec() -> mujoco.MjSpec:
    """A fresh MjSpec of the humanoid alone (no floor)."""
    return mujoco.MjSpec.from_file(str(ASSET))


@functools.cache
def _humanoid_model() -> mujoco.MjModel:
    return humanoid_spec().compile()


def hinge_ranges() -> np.ndarray:
    """(28, 2) joint limits in radians, HINGE_NAMES order."""
    m = _humanoid_model()
    return np.array([m.joint(h).range for h in HINGE_NAMES], dtype=np.float64)


@functools.cache
def _pd_map() -> tuple[np.ndarray, np.ndarray]:
    rng = hinge_ranges()
    offset = np.zeros(NUM_HINGES)
    scale = np.zeros(NUM_HINGES)
    for start, count in JOINT_SLICES:
        lo, hi = rng[start:start + count, 0], rng[start:start + count, 1]
        if count == 3:
            # humanoid.md: 3-hinge joints offset 0, scale min(1.2 max|limit|, pi)
            scale[start:start + 3] = min(1.2 * float(np.max(np.abs(rng[start:start + 3]))), np.pi)
        else:
            # 1-hinge joints: offset = middle of the range, scale 0.7 (hi - lo)
            offset[start] = 0.5 * (lo[0] + hi[0])
            scale[start] = 0.7 * (hi[0] - lo[0])
    return offset, scale


def pd_offset() -> np.ndarray:
    """(28,) PD-target offset in radians."""
    return _pd_map()[0].copy()


def pd_scale() -> np.ndarray:
    """(28,) PD-target scale in radians per unit action."""
    return _pd_map()[1].copy()


def action_to_target(action: np.ndarray) -> np.ndarray:
    """PD targets (radians) = offset + scale * action; action (..., 28), clipped to [-1, 1]."""
    offset, scale = _pd_map()
    return offset + scale * np.clip(action, -1.0, 1.0)


def target_to_action(target: np.ndarray) -> np.ndarray:
    """Inverse of action_to_target (unclipped): the action that asks for these PD targets."""
    offset, scale = _pd_map()
    return (np.asarray(target) - offset) / scale


def default_hinges() -> np.ndarray:
    """(28,) hinge angles of the standing default pose."""
    q = np.zeros(NUM_HINGES)
    for name, value in DEFAULT_HINGES.items():
        q[HINGE_NAMES.index(name)] = value
    return q


@functools.cache
def _default_qpos() -> np.ndarray:
    m = _humanoid_model()
    d = mujoco.MjData(m)
    d.qpos[:] = 0.0
    d.qpos[3] = 1.0
    d.qpos[7:] = default_hinges()
    mujoco.mj_kinematics(m, d)
    # lowest point of the feet boxes: put the soles 2 mm above the floor
    lowest = np.inf
    for foot in ("right_foot", "left_foot"):
        g = m.geom(foot)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = d.geom_xpos[g.id] + (corners * g.size) @ d.geom_xmat[g.id].reshape(3, 3).T
        lowest = min(lowest, pts[:, 2].min())
    q = d.qpos.copy()
    q[2] += 0.002 - lowest
    return q


def default_qpos() -> np.ndarray:
    """(35,) standing default: root at the origin's xy, facing +x, feet on the floor."""
    return _default_qpos().copy()
