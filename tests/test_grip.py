"""The grip assist (lucid_cli/sim/grip.py, `sim.grip`): when it grips, what it holds, when it lets go."""

import os

import numpy as np
import pytest
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

from lucid_cli.config import load_config  # noqa: E402
from lucid_cli.errors import LucidError  # noqa: E402
from lucid_cli.sim import grip as GR  # noqa: E402
from lucid_cli.sim.env import LlcEnv  # noqa: E402
from helpers import env_config
from test_env import make_task  # noqa: E402

GRIP = {**load_config("paper")["sim"]["grip"], "enabled": True}   # base.yaml's values, switched on
P = GR.GripParams(**GRIP)
HALF = np.array([[0.2, 0.2, 0.2]])
EYE = np.eye(3)[None]


def hands_at(right, left):
    return np.array([[right, left]], float)


def grips(right, left, mat=EYE, held=False, half=HALF):
    local, dist = GR.surface_distance(hands_at(right, left), np.zeros((1, 3)), mat, half)
    now, start = GR.update(np.array([held]), local, dist, half, P)
    return bool(now[0]), bool(start[0])


def test_both_hands_on_opposite_faces_grip_and_one_face_or_one_hand_does_not():
    assert grips([0.0, -0.25, 0.0], [0.0, 0.25, 0.0]) == (True, True)      # y faces, 0.05 off each
    assert grips([-0.25, 0.1, 0.0], [0.25, -0.1, 0.1]) == (True, True)     # x faces
    assert grips([0.25, -0.1, 0.0], [0.25, 0.1, 0.0]) == (False, False)    # both on +x
    assert grips([0.0, -0.25, 0.0], [0.0, 0.6, 0.0]) == (False, False)     # left hand away
    assert grips([0.0, -0.35, 0.0], [0.0, 0.35, 0.0]) == (False, False)    # 0.15 off: beyond reach


def test_the_faces_are_the_boxs_own_so_a_turned_box_is_gripped_in_its_frame():
    slab = np.array([[0.1, 0.3, 0.2]])                    # thin along its own x
    quarter = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])  # its x along world y
    hands = ([0.0, -0.15, 0.0], [0.0, 0.15, 0.0])         # 0.05 off the turned slab's x faces
    assert grips(*hands, mat=quarter, half=slab) == (True, True)
    assert grips(*hands, half=slab) == (False, False)     # unturned: both hands inside, mid-box


def test_a_grip_holds_until_a_hand_leaves_the_release_distance():
    loose = ([0.0, -0.3, 0.0], [0.0, 0.3, 0.0])           # 0.1 off: past reach, inside release
    assert grips(*loose, held=False) == (False, False)
    assert grips(*loose, held=True) == (True, False)
    assert grips([0.0, -0.3, 0.0], [0.0, 0.4, 0.0], held=True) == (False, False)


def test_the_cpu_profiles_grip_holds_through_the_hand_motion_that_lets_a_release_at_reach_go():
    # release = reach let 26 of 35 lifts slide out of the hands (docs/BENCHMARKS.md, fifteenth stint)
    p = GR.GripParams(**load_config("cpu")["sim"]["grip"])
    edge = ([0.0, -0.2 - 0.9 * p.reach, 0.0], [0.0, 0.2 + 0.9 * p.reach, 0.0])    # just inside reach: grips
    out = ([0.0, -0.2 - 0.9 * p.reach, 0.0], [0.0, 0.2 + 1.3 * p.reach, 0.0])     # one hand 0.06 m farther
    for hands, held, expect in ((edge, False, True), (out, True, True)):
        local, dist = GR.surface_distance(hands_at(*hands), np.zeros((1, 3)), EYE, HALF)
        assert bool(GR.update(np.array([held]), local, dist, HALF, p)[0][0]) is expect


def test_a_release_below_reach_is_one_line_naming_both():
    with pytest.raises(LucidError, match="sim.grip.release .* below sim.grip.reach"):
        LlcEnv(env_config(num_envs=1, grip={**GRIP, "reach": 0.2, "release": 0.1}), [make_task()])


def wrench(held=True, box_pos=(0.3, 0.0, 1.0), box_vel=(0.0, 0.0, 0.0), offset=(0.3, 0.0, 0.0),
           yaw=0.0, mass=2.0, p=P):
    hands = np.array([[[0.0, -0.2, 1.0], [0.0, 0.2, 1.0]]])
    return GR.forces(np.array([held]), np.array([offset], float), np.array([yaw]), hands,
                     np.zeros((1, 2, 3)), np.array([box_pos], float), np.array([box_vel], float),
                     np.zeros((1, 3)), np.zeros((1, 3)), np.array([mass]), np.array([0.05]), p)


def test_a_held_box_at_its_offset_gets_its_weight_and_the_hands_the_reaction():
    w, hand = wrench()
    assert w[0, :3] == pytest.approx([0.0, 0.0, 2.0 * GR.GRAVITY])
    assert hand[0] == pytest.approx(-0.5 * w[0, :3])          # each hand carries half
    assert not np.any(wrench(held=False)[0])


def test_the_spring_pulls_toward_the_offset_turned_with_the_heading_and_is_capped():
    w, _ = wrench(box_pos=(0.3, 0.1, 1.0))                   # 0.1 m to the left of its place
    assert w[0, 1] == pytest.approx(-2.0 * P.stiffness * 0.1)
    w, _ = wrench(box_pos=(0.0, 0.3, 1.0), yaw=np.pi / 2)   # turned 90 deg: the offset points +y
    assert w[0, :3] == pytest.approx([0.0, 0.0, 2.0 * GR.GRAVITY], abs=1e-9)
    w, _ = wrench(box_vel=(0.0, 0.0, -1.0))                  # falling: damped upward
    assert w[0, 2] == pytest.approx(2.0 * (GR.GRAVITY + P.damping))
    w, _ = wrench(box_pos=(0.3, 0.0, -9.0))                  # 10 m off: capped at max_accel
    assert w[0, 2] == pytest.approx(2.0 * (GR.GRAVITY + P.max_accel))


def box_between_the_hands(grip):
    """A standing humanoid with a box placed between its hands (default pose), held still."""
    task = make_task()
    task["objects"]["a"].update(size=[0.25, 0.41, 0.25], init_pos=[0.2, 0.0, 0.83])
    env = LlcEnv(env_config(num_envs=1, rsi_fraction=0.0, grip=grip), [task])
    hold = torch.as_tensor((env._hinge_ctrl - env._offset_pd) / env._scale_pd, dtype=torch.float32)
    heights = []
    for _ in range(20):
        _, _, _, extras = env.step(hold)
        heights.append(env.state()["box_pos"][0, 0, 2])
    return np.array(heights), extras["log"]


def test_in_the_env_a_box_between_the_hands_falls_without_the_assist_and_is_held_with_it():
    free, log = box_between_the_hands({})
    held, log_on = box_between_the_hands(GRIP)
    assert free[-1] < 0.2 and "/sim/gripping" not in log       # on the floor (half height 0.125)
    assert np.abs(held - 0.83).max() < 0.03 and log_on["/sim/gripping"] == 1.0


def test_an_unknown_grip_key_is_one_line_naming_the_section():
    with pytest.raises(LucidError, match="sim.grip"):
        LlcEnv(env_config(num_envs=1, grip={**GRIP, "stifness": 1.0}), [make_task()])
