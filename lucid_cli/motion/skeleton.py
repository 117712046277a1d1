"""The humanoid's geometry for synthesis and retargeting: poses to qpos, analytic limb IK.

Everything is read from the project's MJCF (lucid_cli/sim/assets/humanoid.xml), so a clip made
here and a simulated state share one skeleton. A 3-hinge joint is Rx(a) Ry(b) Rz(c) in
declaration order (as mj_kinematics composes sequential hinges, and as
sim.kinematics.joint_rotations computes it); `euler_xyz` is its exact inverse.
Rotation matrices act on column vectors; quaternions are (w, x, y, z).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lucid_cli.sim import humanoid as H
from lucid_cli.sim.kinematics import mat_to_quat, quat_to_mat


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rot_xyz(angles) -> np.ndarray:
    """Rx(a) Ry(b) Rz(c): the rotation of a joint with sequential hinges x, y, z."""
    return rot_x(angles[0]) @ rot_y(angles[1]) @ rot_z(angles[2])


def euler_xyz(R: np.ndarray, lo: np.ndarray, hi: np.ndarray, prev: np.ndarray | None = None) -> np.ndarray:
    """Angles (a, b, c) with Rx(a) Ry(b) Rz(c) = R, exactly.

    Of the two solutions, take the one inside [lo, hi] (or least outside it), then the one
    nearest `prev` so a clip stays continuous through b = +-90 deg.
    """
    sb = min(1.0, max(-1.0, float(R[0, 2])))
    b = math.asin(sb)
    if math.cos(b) > 1e-7:
        a = math.atan2(-R[1, 2], R[2, 2])
        c = math.atan2(-R[0, 1], R[0, 0])
    else:  # gimbal: only a + c (or a - c) is defined; keep c from the previous frame
        c = 0.0 if prev is None else float(prev[2])
        M = R @ rot_z(c).T @ rot_y(b).T
        a = math.atan2(M[2, 1], M[1, 1])
    ref = (0.0, 0.0, 0.0) if prev is None else tuple(float(v) for v in prev)
    lo = tuple(float(v) for v in lo)
    hi = tuple(float(v) for v in hi)
    best, best_cost = None, math.inf
    for cand in ((a, b, c), (a + math.pi, math.pi - b, c + math.pi)):
        x, cost = [], 0.0
        for k in range(3):
            # the 2-pi wrap nearest the reference, or one inside the range if that is not
            near = ref[k] + (cand[k] - ref[k] + math.pi) % _TWO_PI - math.pi
            pick, pick_score = near, math.inf
            for v in (near - _TWO_PI, near, near + _TWO_PI):
                out = max(lo[k] - v, 0.0, v - hi[k])
                score = (1e3 if out > 1e-9 else 0.0) + abs(v - ref[k])
                if score < pick_score:
                    pick, pick_score = v, score
            x.append(pick)
            cost += 1e3 * max(lo[k] - pick, 0.0, pick - hi[k]) + abs(pick - ref[k])
        if cost < best_cost:
            best, best_cost = x, cost
    return np.array(best)


_TWO_PI = 2 * math.pi


def _cross(a, b) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal columns (p, s', p x s') with s' = secondary made orthogonal to p."""
    p = primary / np.sqrt(primary @ primary)
    s = secondary - (secondary @ p) * p
    n = np.sqrt(s @ s)
    if n < 1e-9:  # secondary parallel to the limb: any perpendicular will do
        s = _cross(p, np.array([0.0, 1.0, 0.0] if abs(p[1]) < 0.9 else [1.0, 0.0, 0.0]))
        n = np.sqrt(s @ s)
    s = s / n
    return np.stack([p, s, _cross(p, s)], axis=1)


@dataclass(frozen=True)
class Limb:
    """A 3-hinge root joint, a 1-hinge middle joint (about y) and the segment lengths."""

    root_body: str
    offset: np.ndarray  # root joint position in the parent body frame
    upper: float  # root joint -> middle joint (along -z at rest)
    lower: float  # middle joint -> end body (along -z at rest)
    root_hinges: slice  # indices into the 28-hinge vector
    mid_hinge: int
    end_hinges: slice | None  # ankle (legs); None for arms

    @property
    def reach(self) -> float:
        return self.upper + self.lower


class Skeleton:
    """Geometry and limits of the humanoid MJCF, and pose -> qpos assembly."""

    def __init__(self, model: mujoco.MjModel | None = None):
        m = model if model is not None else humanoid_model()
        self.model = m
        assert np.allclose(m.body_quat[1:16], [1, 0, 0, 0]), "synthesis assumes unrotated body frames"
        self.ranges = np.array([m.joint(h).range for h in H.HINGE_NAMES], dtype=np.float64)
        idx = {n: i for i, n in enumerate(H.HINGE_NAMES)}
        pos = {n: np.array(m.body(n).pos) for n in H.BODY_NAMES}
        self.torso_offset = pos["torso"]
        self.head_offset = pos["head"]

        def limb(root, mid, end, j_root, j_mid, j_end):
            for b in (mid, end):
                assert np.allclose(pos[b][:2], 0) and pos[b][2] < 0, "limbs hang along -z at rest"
            i = idx[f"{j_root}_x"]
            return Limb(root, pos[root], -pos[mid][2], -pos[end][2], slice(i, i + 3), idx[j_mid],
                        None if j_end is None else slice(idx[f"{j_end}_x"], idx[f"{j_end}_x"] + 3))

        self.legs = {s: limb(f"{s}_thigh", f"{s}_shin", f"{s}_foot", f"{s}_hip", f"{s}_knee", f"{s}_ankle")
                     for s in ("right", "left")}
        self.arms = {s: limb(f"{s}_upper_arm", f"{s}_lower_arm", f"{s}_hand", f"{s}_shoulder", f"{s}_elbow", None)
                     for s in ("right", "left")}
        self.abdomen = slice(idx["abdomen_x"], idx["abdomen_x"] + 3)
        self.neck = slice(idx["neck_x"], idx["neck_x"] + 3)
        # foot sole: lowest face of the foot box in the foot frame
        g = m.geom("right_foot")
        self.sole_offset = float(-(g.pos[2] - g.size[2]))  # foot origin height above a flat sole
        self.foot_box = (np.array(g.pos), np.array(g.size))
        self.hand_radius = float(m.geom("right_hand").size[0])

    # -- forward pieces -------------------------------------------------------------------
    def torso_frame(self, root_pos, root_R, abdomen) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of the torso body."""
        return root_pos + root_R @ self.torso_offset, root_R @ rot_xyz(abdomen)

    def shoulder(self, side: str, torso_pos, torso_R) -> np.ndarray:
        return torso_pos + torso_R @ self.arms[side].offset

    def hip(self, side: str, root_pos, root_R) -> np.ndarray:
        return root_pos + root_R @ self.legs[side].offset

    # -- inverse pieces -------------------------------------------------------------------
    def _two_link(self, limb: Limb, base_R, joint_pos, target, pole, mid_sign: float, prev):
        """Root-joint angles and middle angle so the limb end reaches `target` (world).

        `pole` (world) is where the limb's local +x axis should point (the knee's forward
        side, or the front of the upper arm); mid_sign is +1 for knees (bend to +y angles)
        and -1 for elbows. Returns (root angles (3), middle angle, reached distance error).
        """
        t_world = target - joint_pos
        d = float(np.linalg.norm(t_world))
        L1, L2 = limb.upper, limb.lower
        d_c = float(np.clip(d, abs(L1 - L2) + 1e-6, L1 + L2 - 1e-9))
        cos_k = (d_c ** 2 - L1 ** 2 - L2 ** 2) / (2 * L1 * L2)
        k = mid_sign * float(np.arccos(np.clip(cos_k, -1.0, 1.0)))
        # end position in the root-joint frame after the middle rotation
        v = np.array([-L2 * np.sin(k), 0.0, -L1 - L2 * np.cos(k)])
        t_local = base_R.T @ t_world
        if d < 1e-9:
            t_local = np.array([0.0, 0.0, -1.0])
        U = _frame(v, np.array([1.0, 0.0, 0.0]))
        W = _frame(t_local, base_R.T @ pole)
        R = W @ U.T
        lo, hi = self.ranges[limb.root_hinges, 0], self.ranges[limb.root_hinges, 1]
        prev_root = None if prev is None else prev[limb.root_hinges]
        angles = euler_xyz(R, lo, hi, prev_root)
        return angles, k, R, abs(d - d_c)

    def solve_leg(self, side: str, root_pos, root_R, foot_pos, foot_R, hinges: np.ndarray, prev=None,
                  pole=None) -> float:
        """Write hip, knee and ankle angles into `hinges` so the foot body reaches
        (foot_pos, foot_R); returns the position error (m) left when out of reach. The knee
        bends toward `pole` (world), by default between the foot's and the pelvis's forward
        so hip and ankle share a twist."""
        limb = self.legs[side]
        forward = foot_R[:, 0] + np.array([root_R[0, 0], root_R[1, 0], 0.0]) if pole is None else pole
        root_angles, k, R_hip, err = self._two_link(limb, root_R, self.hip(side, root_pos, root_R), foot_pos,
                                                    forward, +1.0, prev)
        hinges[limb.root_hinges] = root_angles
        hinges[limb.mid_hinge] = k
        R_shin = root_R @ rot_xyz(root_angles) @ rot_y(k)
        lo, hi = self.ranges[limb.end_hinges, 0], self.ranges[limb.end_hinges, 1]
        prev_end = None if prev is None else prev[limb.end_hinges]
        hinges[limb.end_hinges] = euler_xyz(R_shin.T @ foot_R, lo, hi, prev_end)
        return err

    def solve_arm(self, side: str, torso_pos, torso_R, hand_pos, pole, hinges: np.ndarray, prev=None) -> float:
        """Write shoulder and elbow angles so the hand reaches hand_pos (world); `pole` is the
        world direction the upper arm's front (+x) faces, the elbow bends away from it."""
        limb = self.arms[side]
        root_angles, k, _, err = self._two_link(limb, torso_R, self.shoulder(side, torso_pos, torso_R), hand_pos,
                                                pole, -1.0, prev)
        hinges[limb.root_hinges] = root_angles
        hinges[limb.mid_hinge] = k
        return err

    @staticmethod
    def qpos(root_pos, root_R, hinges) -> np.ndarray:
        """(35,) humanoid qpos: root position, root quaternion (w, x, y, z), 28 hinges."""
        return np.concatenate([root_pos, mat_to_quat(root_R), hinges])


@functools.cache
def humanoid_model() -> mujoco.MjModel:
    """The humanoid alone (no floor), compiled once per process."""
    return H.humanoid_spec().compile()


@functools.cache
def skeleton() -> Skeleton:
    return Skeleton()
