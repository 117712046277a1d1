"""One reference clip: humanoid qpos over time, the box it handles, and its skill label.

qpos rows are the humanoid's (35,): root position, root quaternion (w, x, y, z), 28 hinges in
sim.humanoid.HINGE_NAMES order. qvel rows (34,) follow MuJoCo's free-joint convention (root
linear velocity in the world frame, angular velocity in the root's body frame) and come from
mj_differentiatePos on the same model, so an env that sets (qpos, qvel) from a clip starts in
exactly the state the library describes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from lucid_cli.config.choices import SKILLS
from lucid_cli.errors import LucidError
from lucid_cli.motion.skeleton import humanoid_model
from lucid_cli.sim import humanoid as H


class ClipError(LucidError):
    """A clip that cannot be loaded or used; the message names the file and the problem."""


@dataclass
class Clip:
    name: str
    skill: str
    fps: float
    qpos: np.ndarray  # (T, 35)
    box_pos: np.ndarray | None = None  # (T, 3) world, box centre
    box_quat: np.ndarray | None = None  # (T, 4) wxyz
    box_size: np.ndarray | None = None  # (3,) full side lengths, m
    held: np.ndarray | None = None  # (T,) bool: both hands on the box
    surface: dict | None = None  # {"height", "center": [x, y], "size": [sx, sy]}: a support the box lands on
    source: str = "procedural"
    qvel: np.ndarray = field(default=None, repr=False)  # (T, 34), set by finalize()
    box_vel: np.ndarray | None = field(default=None, repr=False)  # (T, 6): linear world, angular body

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    @property
    def has_box(self) -> bool:
        return self.box_pos is not None

    def finalize(self) -> "Clip":
        """Validate shapes and values, normalise quaternions, compute velocities."""
        where = f"clip {self.name} ({self.source})"
        if self.skill not in SKILLS:
            raise ClipError(f"{where}: unknown skill {self.skill!r}; use one of {', '.join(SKILLS)}")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ClipError(f"{where}: frame rate {self.fps} is not positive; fix the file's frame time")
        q = np.asarray(self.qpos, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != H.NQ:
            raise ClipError(f"{where}: qpos has shape {q.shape}, expected (T, {H.NQ})")
        if q.shape[0] < 2:
            raise ClipError(f"{where}: only {q.shape[0]} frame(s); a clip needs at least 2")
        if not np.all(np.isfinite(q)):
            bad = int(np.argwhere(~np.isfinite(q))[0, 0])
            raise ClipError(f"{where}: NaN or inf in the pose at frame {bad}; repair or drop the clip")
        q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
        self.qpos = q
        self.qvel = qpos_velocity(q, self.fps)
        if self.has_box:
            self.box_pos = np.asarray(self.box_pos, dtype=np.float64)
            bq = np.asarray(self.box_quat, dtype=np.float64)
            self.box_quat = bq / np.linalg.norm(bq, axis=1, keepdims=True)
            self.box_size = np.asarray(self.box_size, dtype=np.float64)
            self.held = np.zeros(len(q), bool) if self.held is None else np.asarray(self.held, bool)
            if not (np.all(np.isfinite(self.box_pos)) and np.all(np.isfinite(self.box_quat))):
                raise ClipError(f"{where}: NaN in the box trajectory; repair or drop the clip")
            self.box_vel = free_body_velocity(self.box_pos, self.box_quat, self.fps)
        return self


def qpos_velocity(qpos: np.ndarray, fps: float) -> np.ndarray:
    """(T, 34) humanoid qvel by central differences (one-sided at the ends), MuJoCo convention."""
    m = humanoid_model()
    T = len(qpos)
    qvel = np.zeros((T, m.nv))
    for t in range(T):
        a, b = max(t - 1, 0), min(t + 1, T - 1)
        mujoco.mj_differentiatePos(m, qvel[t], (b - a) / fps, qpos[a], qpos[b])
    return qvel


def free_body_velocity(pos: np.ndarray, quat: np.ndarray, fps: float) -> np.ndarray:
    """(T, 6) free-joint velocity of a rigid body: linear (world), angular (body frame)."""
    T = len(pos)
    out = np.zeros((T, 6))
    for t in range(T):
        a, b = max(t - 1, 0), min(t + 1, T - 1)
        dt = (b - a) / fps
        out[t, :3] = (pos[b] - pos[a]) / dt
        w = np.zeros(3)
        mujoco.mju_subQuat(w, quat[b], quat[a])  # quat[a] * exp(w) = quat[b], w in quat[a]'s frame
        out[t, 3:] = w / dt
    return out


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Spherical interpolation of wxyz quaternions, row-wise: q0, q1 (N, 4), u (N,)."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    s = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1 - u, np.sin((1 - u) * theta) / s)
    w1 = np.where(small, u, np.sin(u * theta) / s)
    out = w0[:, None] * q0 + w1[:, None] * q1
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def resample_qpos(qpos: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Resample humanoid qpos (T, 35) to fps_out: positions and hinges linearly, the root
    quaternion by slerp. Hinge angles are unwrapped first so no joint spins the long way."""
    T = len(qpos)
    duration = (T - 1) / fps_in
    n_out = int(np.floor(duration * fps_out + 1e-9)) + 1
    t_out = np.arange(n_out) / fps_out
    x = t_out * fps_in
    i0 = np.clip(np.floor(x).astype(int), 0, T - 1)
    i1 = np.clip(i0 + 1, 0, T - 1)
    u = x - i0
    out = np.empty((n_out, qpos.shape[1]))
    lin = np.concatenate([qpos[:, :3], np.unwrap(qpos[:, 7:], axis=0)], axis=1)
    lin_out = lin[i0] * (1 - u[:, None]) + lin[i1] * u[:, None]
    out[:, :3] = lin_out[:, :3]
    out[:, 7:] = lin_out[:, 3:]
    out[:, 3:7] = slerp(qpos[i0, 3:7], qpos[i1, 3:7], u)
    return out
