"""AMP features: exact joint rotations, sim == kinematic, heading invariance."""

import mujoco
import numpy as np

from lucid_cli.motion.amp_features import (AMP_FEATURE_DIM, AMP_LAYOUT, amp_features_from_qpos,
                                           amp_features_from_state)
from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K
from lucid_cli.sim.scene import build_scene

CHILD = {"abdomen": "torso", "neck": "head", "right_shoulder": "right_upper_arm",
         "right_elbow": "right_lower_arm", "left_shoulder": "left_upper_arm",
         "left_elbow": "left_lower_arm", "right_hip": "right_thigh", "right_knee": "right_shin",
         "right_ankle": "right_foot", "left_hip": "left_thigh", "left_knee": "left_shin",
         "left_ankle": "left_foot"}


def _random_qpos(rng, n):
    lo, hi = H.hinge_ranges().T
    q = np.zeros((n, 35))
    q[:, :3] = rng.normal(size=(n, 3))
    quat = rng.normal(size=(n, 4))
    q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    q[:, 7:] = rng.uniform(lo, hi, size=(n, 28))
    return q


def test_layout_sums_to_125():
    assert sum(n for _, n in AMP_LAYOUT.values()) == AMP_FEATURE_DIM == 125
    ends = sorted((o, o + n) for o, n in AMP_LAYOUT.values())
    assert all(a[1] == b[0] for a, b in zip(ends, ends[1:]))


def test_joint_rotations_match_mujoco_body_frames():
    rng = np.random.default_rng(1)
    qpos = _random_qpos(rng, 8)
    _, xquat = K.forward_kinematics(qpos)
    rot = K.joint_rotations(qpos[:, 7:])
    parent_of = H.humanoid_spec().compile().body_parentid  # MuJoCo body ids (pelvis = 1)
    for j, (joint, child) in enumerate(CHILD.items()):
        c = H.BODY_NAMES.index(child)
        parent = parent_of[c + 1] - 1
        local = K.quat_mul(K.quat_conj(xquat[:, parent]), xquat[:, c])
        np.testing.assert_allclose(K.tan_norm(local), K.tan_norm(rot[:, j]), atol=1e-9,
                                   err_msg=joint)
        np.testing.assert_allclose(K.tan_norm(local), K.joint_tan_norm(qpos[:, 7:])[:, j],
                                   atol=1e-9, err_msg=joint)


def test_simulated_features_equal_kinematic_features():
    model, _ = build_scene(1, 1)
    data = mujoco.MjData(model)
    data.qpos[:35] = H.default_qpos()
    rng = np.random.default_rng(0)
    for _ in range(45):  # a few random control steps so velocities and poses are non-trivial
        data.ctrl[:] = H.action_to_target(rng.uniform(-0.5, 0.5, 28))
        for _ in range(4):
            mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    key_sim = data.xpos[[1 + i for i in H.KEY_BODY_IDX]]
    sim = amp_features_from_state(data.qpos[:35], data.qvel[:34], key_sim)
    kin = amp_features_from_qpos(data.qpos[:35].copy(), data.qvel[:34].copy())[0]
    assert sim.shape == (125,) and np.isfinite(sim).all()
    np.testing.assert_allclose(sim, kin, atol=1e-5)
    # root angular velocity: body-frame qvel converted to the world, then the heading frame
    o, n = AMP_LAYOUT["root_ang_vel"]
    world = data.qvel[3:6] @ data.xmat[1].reshape(3, 3).T
    yaw = K.heading(data.qpos[3:7])
    np.testing.assert_allclose(sim[o:o + n], K.to_heading_frame(world, yaw), atol=1e-5)
    # root orientation and key bodies, computed the long way
    o, n = AMP_LAYOUT["root_rot"]
    np.testing.assert_allclose(sim[o:o + n], K.tan_norm(K.remove_heading(data.qpos[3:7])), atol=1e-6)
    o, n = AMP_LAYOUT["key_pos"]
    np.testing.assert_allclose(sim[o:o + n].reshape(4, 3),
                               K.to_heading_frame(key_sim - data.qpos[:3], yaw), atol=1e-6)
    assert sim[0] == np.float32(data.qpos[2])


def test_features_invariant_to_heading_and_horizontal_shift():
    rng = np.random.default_rng(2)
    qpos = _random_qpos(rng, 4)
    qvel = rng.normal(size=(4, 34))
    yaw = 1.1
    spin = K.yaw_quat(np.array(yaw))
    moved = qpos.copy()
    moved[:, :2] += [3.0, -2.0]
    moved[:, :3] = K.quat_rotate(spin, moved[:, :3])
    moved[:, 3:7] = K.quat_mul(spin, qpos[:, 3:7])
    vel = qvel.copy()
    vel[:, :3] = K.quat_rotate(spin, qvel[:, :3])  # linear velocity is world-frame; angular is body-frame
    a = amp_features_from_qpos(qpos, qvel)
    b = amp_features_from_qpos(moved, vel)
    np.testing.assert_allclose(a, b, atol=1e-5)
    assert not np.allclose(a[0], a[1])


def test_the_envs_window_after_a_reference_reset_is_the_librarys_demo_window_of_that_frame(tmp_path):
    """The discriminator compares env windows (newest first) with library demo windows (stored
    oldest first, flipped by llc.stages.motion_sources): for a reset onto a clip frame, the two
    must be the same numbers in the same order, through the production samplers."""
    import torch

    from lucid_cli.llc.stages import motion_sources
    from lucid_cli.motion.library import MotionLibrary
    from lucid_cli.motion.procedural import locomotion_clip
    from lucid_cli.sim.env import LlcEnv
    from helpers import env_config
    from scenes import TWO_BOX_TASK

    lib = MotionLibrary([locomotion_clip(30.0, 1.0, 0, "walk")])
    lib.save(tmp_path)
    history = 3
    demo, rsi = motion_sources(tmp_path, ["locomotion"], seed=0, history=history)
    env = LlcEnv(env_config(num_envs=4, max_boxes=2, max_furniture=2, threads=1, task_mode="fixed", latent_dim=8,
                           amp_history=history, rsi_fraction=1.0), [TWO_BOX_TASK], rsi_sampler=rsi)
    clip = lib.clips[0]
    for i in range(4):
        # which frame did the reset draw? the one whose joint angles the env now holds
        frame = int(np.argmin(np.abs(clip.qpos[:, 7:] - env.state()["qpos"][i, 7:35]).sum(axis=1)))
        want = lib.window(0, frame, history)[::-1]                     # newest first, as demo() flips it
        got = env.amp_hist[i]
        assert np.allclose(got, want, atol=2e-3), (i, frame, np.abs(got - want).max())
    w = demo(5).reshape(5, history, AMP_FEATURE_DIM)
    frames = [[int(np.argmin(np.abs(lib.features[0] - w[k, j].numpy()).sum(axis=1))) for j in range(history)] for k in range(5)]
    assert all(f[0] >= f[1] >= f[2] for f in frames) and any(f[0] > f[2] for f in frames)  # newest step first
    assert torch.is_tensor(w)
