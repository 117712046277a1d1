"""Batched rotation utilities. Quaternions are (w, x, y, z), MuJoCo's convention.

Every function broadcasts over leading dimensions, and those the env calls per step take NumPy
arrays or torch tensors alike (lucid_cli/arrays.py picks the namespace; results stay on the
input's device), so one code path serves the cpu backend's NumPy and the warp backend's
device tensors. The heading frame is the world frame
rotated about z by the root's yaw (heading = atan2 of the root x-axis projected on the floor,
as in ASE/AMP); "removing the heading" left-multiplies by the inverse yaw rotation.
"""

from __future__ import annotations

import numpy as np
from lucid_cli.arrays import device, is_torch_array, namespace

from lucid_cli.sim import humanoid as H


def like(const, x):
    """A constant (NumPy array or number) as an array of x's namespace, dtype and device."""
    xp = namespace(x)
    return xp.asarray(const, dtype=x.dtype, device=device(x))


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of wxyz quaternions."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return namespace(a).stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (= inverse for unit quaternions), wxyz."""
    return q * like(_CONJ, q)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit wxyz quaternions q (..., 4)."""
    xp = namespace(v)
    w = q[..., :1]
    u = q[..., 1:]
    u, v = xp.broadcast_arrays(u, v)
    t = 2.0 * xp.linalg.cross(u, v)
    return v + w * t + xp.linalg.cross(u, t)


def quat_rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v by the inverse of unit wxyz quaternions q."""
    return quat_rotate(quat_conj(q), v)


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """wxyz quaternion of a rotation by angle (...) about unit axis (..., 3) or (3,)."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * np.asarray(axis)], axis=-1)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of wxyz quaternions, normalised first (a zero one gives I)."""
    if not is_torch_array(q):
        q = np.asarray(q, dtype=np.float64)  # a tensor keeps its dtype and device
    xp = namespace(q)
    q = q / xp.clip(xp.linalg.vector_norm(q, axis=-1, keepdims=True), min=1e-12)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return xp.stack([
        xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """wxyz quaternion (w >= 0) of one rotation matrix."""
    import mujoco  # only the motion builders call this; the env's hot paths do not

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q if q[0] >= 0 else -q


def heading(q: np.ndarray) -> np.ndarray:
    """Yaw (radians) of wxyz quaternions: atan2 of the rotated x-axis projected on the floor."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # rotated x axis = first column of the rotation matrix
    return namespace(q).atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """wxyz quaternion of a rotation by yaw about +z."""
    half = 0.5 * (yaw if is_torch_array(yaw) else np.asarray(yaw))
    xp = namespace(half)
    zero = xp.zeros_like(half)
    return xp.stack([xp.cos(half), zero, zero, xp.sin(half)], axis=-1)


def remove_heading(q: np.ndarray, yaw: np.ndarray | None = None) -> np.ndarray:
    """The rotation q expressed in its heading frame: yaw_quat(-heading) * q (wxyz)."""
    yaw = heading(q) if yaw is None else yaw
    return quat_mul(yaw_quat(-yaw), q)


def rotate_z(v: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) about z by the angle with cos/sin (broadcast to v[..., 0])."""
    xp = namespace(v)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    rx, ry = cos * x - sin * y, sin * x + cos * y
    return xp.stack([rx, ry, xp.broadcast_to(z, rx.shape)], axis=-1)


def to_heading_frame(v: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World vectors v (..., 3) in the heading frame of yaw (broadcast to v[..., 0]): rotate
    by -yaw. For v (n, k, 3) pass yaw[:, None]."""
    xp = namespace(yaw)
    return rotate_z(v, xp.cos(yaw), -xp.sin(yaw))


def tan_norm(q: np.ndarray) -> np.ndarray:
    """6-D 'tan-norm' of wxyz quaternions: the rotated x and z axes, concatenated (ASE)."""
    xp = namespace(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    tan = xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=-1)
    nrm = xp.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return xp.concat([tan, nrm], axis=-1)


_AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
_HINGE_AXES = np.stack([_AXES[h[-1]] if h[-2] == "_" and h[-1] in "xyz" else _AXES["y"]
                        for h in H.HINGE_NAMES])  # elbows and knees turn about y


def joint_rotations(hinges: np.ndarray) -> np.ndarray:
    """(..., 12, 4) wxyz local rotations of the 12 joints from the 28 hinge angles.

    Exact for our model: a 3-hinge joint is three sequential hinges, so its rotation is the
    product of the axis rotations in declaration order, Rx(a) Ry(b) Rz(c), as mj_kinematics
    composes them; a 1-hinge joint is its single axis rotation.
    """
    per_hinge = quat_from_axis_angle(_HINGE_AXES, hinges)  # (..., 28, 4)
    out = []
    for start, count in H.JOINT_SLICES:
        q = per_hinge[..., start, :]
        for k in range(1, count):
            q = quat_mul(q, per_hinge[..., start + k, :])
        out.append(q)
    return np.stack(out, axis=-2)


class _FK:
    """A humanoid-only MjModel/MjData for forward kinematics of kinematic states."""

    model = None
    data = None


def forward_kinematics(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body positions (N, 15, 3) and wxyz orientations (N, 15, 4) of humanoid qpos (N, 35).

    Runs mj_kinematics on the humanoid MJCF (no floor or objects), so clips and simulated
    states share one definition of the skeleton.
    """
    import mujoco

    if _FK.model is None:
        _FK.model = H.humanoid_spec().compile()
        _FK.data = mujoco.MjData(_FK.model)
    m, d = _FK.model, _FK.data
    qpos = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
    xpos = np.empty((len(qpos), H.NUM_BODIES, 3))
    xquat = np.empty((len(qpos), H.NUM_BODIES, 4))
    for i, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        xpos[i] = d.xpos[1:]
        xquat[i] = d.xquat[1:]
    return xpos, xquat


_TRIPLE = [(k, s) for k, (s, c) in enumerate(H.JOINT_SLICES) if c == 3]
_SINGLE = [(k, s) for k, (s, c) in enumerate(H.JOINT_SLICES) if c == 1]
_T_JOINT = np.array([k for k, _ in _TRIPLE])
_T_HINGE = np.array([s for _, s in _TRIPLE])
_S_JOINT = np.array([k for k, _ in _SINGLE])
_S_HINGE = np.array([s for _, s in _SINGLE])


def joint_tan_norm(hinges: np.ndarray) -> np.ndarray:
    """(..., 12, 6) tan-norm of the 12 joint rotations from the 28 hinge angles.

    Closed form of tan_norm(joint_rotations(hinges)) (same values, far fewer array ops):
    for R = Rx(a) Ry(b) Rz(c) the x axis is (cb cc, ca sc + sa sb cc, sa sc - ca sb cc) and
    the z axis (sb, -sa cb, ca cb); a 1-hinge joint turns about y.
    """
    xp = namespace(hinges)
    cs, sn = xp.cos(hinges), xp.sin(hinges)
    out = xp.empty(tuple(hinges.shape[:-1]) + (12, 6), dtype=hinges.dtype, device=device(hinges))
    ca, sa = cs[..., _T_HINGE], sn[..., _T_HINGE]
    cb, sb = cs[..., _T_HINGE + 1], sn[..., _T_HINGE + 1]
    cc, sc = cs[..., _T_HINGE + 2], sn[..., _T_HINGE + 2]
    sa_sb = sa * sb
    ca_sb = ca * sb
    out[..., _T_JOINT, :] = xp.stack([cb * cc, ca * sc + sa_sb * cc, sa * sc - ca_sb * cc,
                                      sb, -sa * cb, ca * cb], axis=-1)
    c1, s1 = cs[..., _S_HINGE], sn[..., _S_HINGE]
    z = xp.zeros_like(c1)
    out[..., _S_JOINT, :] = xp.stack([c1, z, -s1, s1, z, c1], axis=-1)
    return out
