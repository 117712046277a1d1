"""The leg gait prior (sim.gait): the stride, the residual action space, the phase and the blend."""

import os

import numpy as np
import pytest
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

from lucid_cli.errors import LucidError  # noqa: E402
from lucid_cli.llc.export import obs_layout  # noqa: E402
from lucid_cli.sim import gait as G  # noqa: E402
from lucid_cli.sim import humanoid as H  # noqa: E402
from lucid_cli.sim.env import POLICY_DIM, LlcEnv  # noqa: E402
from tests.test_env import make_task, small_cfg  # noqa: E402

DT = 4 / 120.0  # the control step of sim.timestep and sim.substeps


def test_the_stride_is_one_period_of_the_walk_and_phase_of_inverts_it():
    cyc = G.gait_cycle(0.8, DT)
    assert 0.8 <= cyc.frames * DT <= 1.4  # two steps of 0.4-0.7 s
    legs = cyc.stride[:, G.LEG_SLICE]
    # looping closes: the jump from the last frame to the first is an ordinary frame-to-frame step
    steps = np.abs(np.diff(legs, axis=0)).max(axis=1)
    assert np.abs(legs[0] - legs[-1]).max() <= 2.0 * steps.max()
    assert np.ptp(legs, axis=0).max() > 0.3  # the legs do swing (a stand pose would pass the above)
    k = np.arange(cyc.frames)
    assert np.allclose(cyc.phase_of(cyc.stride), k / cyc.frames)


def test_a_walk_speed_outside_the_clips_is_refused_by_name():
    with pytest.raises(LucidError, match="sim.gait.speed"):
        G.gait_cycle(3.0, DT)


def test_turning_curvatures_up_to_three_rad_per_m_build_and_past_it_are_refused_by_name():
    assert G.gait_cycle(0.8, DT, 2.0).left is not None  # the sweep's 2.0 (docs/BENCHMARKS.md, twenty-first stint)
    with pytest.raises(LucidError, match=r"sim.gait.steer 3.5: .* \(0, 3\] rad/m"):
        G.gait_cycle(0.8, DT, 3.5)


def test_reference_blends_only_the_legs_from_the_stand_pose_to_the_stride():
    cyc = G.gait_cycle(0.8, DT)
    phase = np.array([0.0, 0.0, 0.25, 0.25])
    ref = cyc.reference(phase, np.array([0.0, 1.0, 1.0, 0.5]))
    assert np.allclose(ref[0], cyc.stand)                                # weight 0: standing
    assert np.allclose(ref[1, G.LEG_SLICE], cyc.stride[0, G.LEG_SLICE])   # weight 1: the stride
    assert np.allclose(ref[:, :G.LEG_SLICE.start], cyc.stand[:G.LEG_SLICE.start])  # upper body stands
    assert np.allclose(ref[3], 0.5 * (ref[2] + cyc.stand))               # linear in the weight


def test_turning_strides_are_phase_aligned_and_blend_in_by_the_steer():
    cyc = G.gait_cycle(0.8, DT, 1.0)
    straight = G.gait_cycle(0.8, DT)
    assert cyc.left.shape == cyc.right.shape == straight.stride.shape and straight.left is None
    legs = G.LEG_SLICE
    step = np.abs(np.diff(straight.stride[:, legs], axis=0)).max()
    for turn in (cyc.left, cyc.right):  # frame 0 is the straight stride's frame 0, and it does turn
        assert np.abs(turn[0, legs] - straight.stride[0, legs]).max() <= 2.0 * step
        assert np.abs(turn[:, legs] - straight.stride[:, legs]).max() > 0.1
    hip_z = [H.HINGE_NAMES.index("right_hip_z"), H.HINGE_NAMES.index("left_hip_z")]
    yaw_l, yaw_r = (np.mean(t[:, hip_z] - straight.stride[:, hip_z]) for t in (cyc.left, cyc.right))
    assert yaw_l * yaw_r < 0  # the two turns rotate the hips opposite ways
    phase, w = np.full(4, 5 / cyc.frames), np.ones(4)  # on frame 5: no interpolation
    ref = cyc.reference(phase, w, np.array([0.0, 1.0, -1.0, 0.5]))
    assert np.allclose(ref[0], straight.reference(phase[:1], w[:1])[0])   # no error: straight
    assert np.allclose(ref[1, legs], cyc.left[5, legs]) and np.allclose(ref[2, legs], cyc.right[5, legs])
    assert np.allclose(ref[3], 0.5 * (ref[0] + ref[1]))                    # linear in the steer
    assert np.allclose(ref[:, :legs.start], cyc.stand[:legs.start])        # upper body untouched
    assert np.allclose(cyc.reference(phase, w), straight.reference(phase, w))  # no steer given: straight


def test_steering_is_the_heading_error_to_the_waypoint_saturating_at_45_degrees():
    root, yaw = np.zeros((5, 2)), np.zeros(5)
    wp = np.array([[2.0, 0.0], [1.0, 1.0], [1.0, -1.0], [-1.0, 0.1], [2.0, np.tan(np.pi / 8) * 2.0]])
    assert np.allclose(G.steering(root, yaw, wp), [0.0, 1.0, -1.0, 1.0, 0.5])
    assert np.allclose(G.steering(root, np.full(5, np.pi / 2), np.array([[0.0, 3.0]] * 5)), 0.0)  # heading counts


def test_a_steering_gait_env_turns_its_reference_toward_a_waypoint_to_the_side():
    env = LlcEnv(small_cfg(num_envs=1, gait={"speed": 0.8, "steer": 1.0}), [make_task()])
    env._gait_w[:] = 1.0
    S = env._S
    env.offset[:] = [[0.0, 3.0]]  # guidance pulled to the humanoid's left
    steer = G.steering(S["root_pos"][:, :2], S["yaw"], env._waypoint())
    assert steer[0] > 0.5
    phase = env._phase.copy()
    env.step(torch.zeros(1, 28))
    ctrl = env.backend.bind("ctrl")[:, :H.NUM_HINGES]
    assert np.allclose(ctrl, env._gait.reference(phase, np.ones(1), steer))
    assert not np.allclose(ctrl, env._gait.reference(phase, np.ones(1)))


def test_gait_env_acts_as_a_residual_on_the_reference_and_shows_phase_and_weight():
    env = LlcEnv(small_cfg(num_envs=2, gait={"speed": 0.8}), [make_task()])
    obs = env.get_observations()
    assert obs["policy"].shape[1] == POLICY_DIM + G.OBS_DIM
    assert obs_layout(env)["policy_fields"][-1]["name"] == "gait"
    phase, weight = env._phase.copy(), env._gait_w.copy()
    env.step(torch.zeros(2, 28))
    ctrl = env.backend.bind("ctrl")[:, :H.NUM_HINGES]
    assert np.allclose(ctrl, env._gait.reference(phase, weight))        # zero action = the reference
    assert np.allclose(env._phase, (phase + 1 / env._gait.frames) % 1)
    # the box is 1.6 m away, beyond stop_radius: the blend ramps toward walking, by one step's share
    assert np.allclose(env._gait_w, np.minimum(weight + DT / 0.5, 1.0))
    p = env.get_observations()["policy"][:, -3:].numpy()
    angle = 2 * np.pi * env._phase
    assert np.allclose(p, np.stack([np.sin(angle), np.cos(angle), env._gait_w], axis=1), atol=1e-6)


def test_gait_blends_out_within_stop_radius_and_is_off_by_default():
    near = LlcEnv(small_cfg(num_envs=1, gait={"speed": 0.8, "stop_radius": 5.0}), [make_task()])
    near._gait_w[:] = 1.0
    near.step(torch.zeros(1, 28))
    assert np.allclose(near._gait_w, 1.0 - DT / 0.5)
    plain = LlcEnv(small_cfg(num_envs=1), [make_task()])
    assert plain.get_observations()["policy"].shape[1] == POLICY_DIM
    a = torch.full((1, 28), 0.1)
    plain.step(a)
    assert np.allclose(plain.backend.bind("ctrl")[:, :H.NUM_HINGES], H.action_to_target(a.numpy()))


def test_with_stop_on_route_off_the_stride_blends_out_only_at_the_end_of_a_leg():
    """A waypoint on the way moves on when its tracker passes it; standing still there (a carried
    box passing it wide of waypoint_radius) never moved on."""
    env = LlcEnv(small_cfg(num_envs=1, gait={"speed": 0.8, "stop_radius": 5.0, "stop_on_route": False}), [make_task()])
    env._gait_w[:] = 1.0
    env.step(torch.zeros(1, 28))
    assert int(env.task.wp_index[0]) == 0          # the first of pre's two waypoints, within stop_radius
    assert np.allclose(env._gait_w, 1.0)
    env.task.wp_index[:] = 1                       # pre's last: the box itself
    env.step(torch.zeros(1, 28))
    assert np.allclose(env._gait_w, 1.0 - DT / 0.5)


def test_training_wheels_fade_linearly_over_decay_samples():
    env = LlcEnv(small_cfg(num_envs=1, assist={"fraction": 1.0, "decay_samples": 1000}), [make_task()])
    xfrc = env.backend.bind("xfrc_applied")[:, H.ROOT_BODY_ID]
    env.step(torch.zeros(1, 28))
    full = xfrc.copy()
    assert np.abs(full).sum() > 0
    env.set_assist_fade(500)
    env._S = env._read()
    env._assist_push(env._S)
    env._assist_balance(env._assist_fade)
    half = xfrc.copy()
    env.set_assist_fade(1000)
    env.step(torch.zeros(1, 28))
    assert not xfrc.any()                                   # decay_samples reached: off
    assert env._assist_fade == 0.0 and 0 < np.abs(half).sum()
    env.set_assist_fade(0)
    assert env._assist_fade == 1.0
    never = LlcEnv(small_cfg(num_envs=1, assist={"fraction": 1.0}), [make_task()])
    never.set_assist_fade(10 ** 9)
    assert never._assist_fade == 1.0                        # decay_samples 0: never fades


def test_the_stride_walks_under_training_wheels_without_falls_or_divergence():
    """The upright torque is set before every substep: held over the control step instead, the
    damper diverged under action noise (docs/BENCHMARKS.md, "Gait prior")."""
    env = LlcEnv(small_cfg(num_envs=4, episode_steps=400, gait={"speed": 0.8},
                           assist={"fraction": 1.0, "gain": 0.0, "balance_kp": 1500.0, "balance_kd": 30.0}),
                 [make_task(robot=(-3.0, 0.5))])
    start = env.state()["qpos"][:, :2].copy()
    g = torch.Generator().manual_seed(0)
    falls = 0
    for _ in range(120):
        _, _, _, extras = env.step(0.05 * torch.randn(4, 28, generator=g))
        falls += int(extras["terminated"].sum() + extras["diverged"].sum())
    assert falls == 0
    # from a standing start the stride steps off (it veers: steering is the policy's to learn)
    assert (np.linalg.norm(env.state()["qpos"][:, :2] - start, axis=1) > 1.0).all()
