"""The single AMP feature function, shared by the simulator env and the motion library.

Per control step, 125 values (reference/humanoid.md, ASE/AMP order):

| offset | size | feature |
|---|---|---|
| 0 | 1 | root height (m) |
| 1 | 6 | root orientation with heading removed, tan-norm (x and z axes) |
| 7 | 3 | root linear velocity in the heading frame (m/s) |
| 10 | 3 | root angular velocity in the heading frame (rad/s) |
| 13 | 72 | the 12 joints' local rotations, tan-norm each, JOINT_NAMES order |
| 85 | 28 | the 28 hinge velocities (rad/s), HINGE_NAMES order |
| 113 | 12 | key bodies (right hand, left hand, right foot, left foot) relative to the root, heading frame |

Joint rotations are composed exactly from the hinge angles (kinematics.joint_tan_norm), so a
simulated state and a kinematic clip with the same angles give the same features.
Quaternions are (w, x, y, z). The discriminator sees AMP_HISTORY consecutive steps.
"""

from __future__ import annotations

import numpy as np
from lucid_cli.arrays import device, namespace

from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K

AMP_FEATURE_DIM = 125
AMP_LAYOUT = {
    "root_height": (0, 1),
    "root_rot": (1, 6),
    "root_lin_vel": (7, 3),
    "root_ang_vel": (10, 3),
    "joint_rot": (13, 72),
    "hinge_vel": (85, 28),
    "key_pos": (113, 12),
}


def amp_features(root_pos: np.ndarray, root_quat: np.ndarray, root_lin_vel: np.ndarray,
                 root_ang_vel: np.ndarray, hinge_pos: np.ndarray, hinge_vel: np.ndarray,
                 key_pos: np.ndarray) -> np.ndarray:
    """AMP features (..., 125), float32, of NumPy arrays or torch tensors (on their device).

    Args (all world frame, leading dims broadcast):
      root_pos (..., 3); root_quat (..., 4) wxyz; root_lin_vel (..., 3);
      root_ang_vel (..., 3) world-frame angular velocity (MuJoCo's free-joint qvel[3:6] is
      body-frame: use amp_features_from_state for raw qpos/qvel);
      hinge_pos, hinge_vel (..., 28); key_pos (..., 4, 3) KEY_BODIES world positions.
    """
    xp = namespace(root_pos)
    yaw = K.heading(root_quat)
    lead = tuple(root_pos.shape[:-1])
    # the vectors to turn into the heading frame, turned at once: the root's x and z axes
    # (= tan-norm of the heading-removed root rotation), its velocities, the key bodies
    vecs = xp.concat([
        xp.reshape(K.tan_norm(root_quat), (*lead, 2, 3)), root_lin_vel[..., None, :],
        root_ang_vel[..., None, :], key_pos - root_pos[..., None, :]], axis=-2)  # (..., 8, 3)
    c, s = xp.cos(yaw)[..., None], xp.sin(yaw)[..., None]
    out = xp.empty((*lead, AMP_FEATURE_DIM), dtype=xp.float32, device=device(root_pos))
    turned = xp.empty(vecs.shape, dtype=vecs.dtype, device=device(vecs))
    turned[..., 0] = c * vecs[..., 0] + s * vecs[..., 1]
    turned[..., 1] = c * vecs[..., 1] - s * vecs[..., 0]
    turned[..., 2] = vecs[..., 2]
    out[..., 0] = root_pos[..., 2]
    out[..., 1:13] = xp.reshape(turned[..., :4, :], (*lead, 12))   # root rot 6, lin vel 3, ang vel 3
    out[..., 13:85] = xp.reshape(K.joint_tan_norm(hinge_pos), (*lead, 72))  # exact hinge composition
    out[..., 85:113] = hinge_vel
    out[..., 113:125] = xp.reshape(turned[..., 4:, :], (*lead, 12))
    return out


def amp_features_from_state(qpos: np.ndarray, qvel: np.ndarray, key_pos: np.ndarray) -> np.ndarray:
    """AMP features from MjData-like humanoid arrays: qpos (..., 35), qvel (..., 34) with
    MuJoCo's free-joint convention (linear world-frame, angular body-frame), key_pos (..., 4, 3).
    """
    quat = qpos[..., 3:7]
    ang_world = K.quat_rotate(quat, qvel[..., 3:6])
    return amp_features(qpos[..., :3], quat, qvel[..., :3], ang_world,
                        qpos[..., 7:35], qvel[..., 6:34], key_pos)


def amp_features_from_qpos(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """AMP features of kinematic states (N, 35) / (N, 34): key bodies by forward kinematics."""
    xpos, _ = K.forward_kinematics(qpos)
    return amp_features_from_state(np.atleast_2d(qpos), np.atleast_2d(qvel),
                                   xpos[:, list(H.KEY_BODY_IDX)])
