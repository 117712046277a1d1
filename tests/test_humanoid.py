"""The humanoid model matches reference/humanoid.md and stands."""

import mujoco
import numpy as np
import pytest

from lucid_cli.sim import humanoid as H
from lucid_cli.sim.scene import build_scene

# joint: (ranges in degrees per hinge, kp, kd, torque limit, armature) -- humanoid.md table
JOINT_TABLE = {
    "abdomen": ([(-60, 60), (-60, 90), (-50, 50)], 1000, 100, 200, 0.02),
    "neck": ([(-50, 50), (-40, 60), (-45, 45)], 100, 10, 50, 0.01),
    "right_shoulder": ([(-180, 45), (-180, 60), (-90, 90)], 400, 40, 100, 0.02),
    "right_elbow": ([(-160, 0)], 300, 30, 70, 0.01),
    "left_shoulder": ([(-45, 180), (-180, 60), (-90, 90)], 400, 40, 100, 0.02),
    "left_elbow": ([(-160, 0)], 300, 30, 70, 0.01),
    "right_hip": ([(-60, 15), (-140, 60), (-60, 35)], 500, 50, 200, 0.02),
    "right_knee": ([(0, 160)], 500, 50, 150, 0.02),
    "right_ankle": ([(-30, 30), (-55, 55), (-40, 40)], 400, 40, 90, 0.01),
    "left_hip": ([(-15, 60), (-140, 60), (-35, 60)], 500, 50, 200, 0.02),
    "left_knee": ([(0, 160)], 500, 50, 150, 0.02),
    "left_ankle": ([(-30, 30), (-55, 55), (-40, 40)], 400, 40, 90, 0.01),
}
BODY_MASS = {"pelvis": 10.0, "torso": 12.01, "head": 3.88, "right_upper_arm": 1.5,
             "right_lower_arm": 1.0, "right_hand": 0.5, "right_thigh": 4.5, "right_shin": 3.0,
             "right_foot": 1.0}


@pytest.fixture(scope="module")
def model():
    return H.humanoid_spec().compile()


def test_counts_and_order(model):
    assert model.nbody - 1 == H.NUM_BODIES == 15
    hinges = [model.joint(i) for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == 28 and model.nq == 35 and model.nv == 34 and model.nu == 28
    assert [h.name for h in hinges] == list(H.HINGE_NAMES)
    assert [model.body(i).name for i in range(1, 16)] == list(H.BODY_NAMES)
    # qpos order after the free root is the hinge order
    assert [model.joint(h).qposadr[0] for h in H.HINGE_NAMES] == list(range(7, 35))
    assert len(H.JOINTS) == 12


def test_masses(model):
    assert abs(model.body_mass.sum() - 48.9) < 0.5
    for body, mass in BODY_MASS.items():
        assert model.body(body).mass[0] == pytest.approx(mass, abs=1e-3)
        mirror = body.replace("right", "left")
        assert model.body(mirror).mass[0] == pytest.approx(mass, abs=1e-3)


def test_ranges_gains_armature(model):
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == pytest.approx(1 / 120)
    for joint, hinges in H.JOINTS:
        ranges, kp, kd, tau, arm = JOINT_TABLE[joint]
        for hinge, (lo, hi) in zip(hinges, ranges):
            j = model.joint(hinge)
            np.testing.assert_allclose(np.degrees(j.range), [lo, hi], atol=1e-6)
            assert j.armature[0] == pytest.approx(arm)
            assert j.stiffness[0] == 0  # no joint springs
            a = model.actuator(hinge)
            assert a.trnid[0] == j.id
            assert a.gainprm[0] == kp and a.biasprm[1] == -kp
            # D gain kd = 0.9 kd on the (torque-limited) drive + 0.1 kd passive joint damping
            damper = model.dof_damping[j.dofadr[0]]
            assert -a.biasprm[2] + damper == pytest.approx(kd)
            assert damper == pytest.approx(0.1 * kd)
            np.testing.assert_allclose(a.forcerange, [-tau, tau])
            assert a.forcelimited[0]


def test_action_mapping():
    scale, offset = H.pd_scale(), H.pd_offset()
    by_joint = {j: scale[s] for j, (s, _) in zip(H.JOINT_NAMES, H.JOINT_SLICES)}
    for joint, expected in [("abdomen", 1.885), ("neck", 1.257), ("right_shoulder", 3.142),
                            ("right_hip", 2.932), ("left_ankle", 1.152), ("right_elbow", 1.955),
                            ("left_knee", 1.955)]:
        assert by_joint[joint] == pytest.approx(expected, abs=1e-3)
    assert offset[H.HINGE_NAMES.index("right_elbow")] == pytest.approx(-1.396, abs=1e-3)
    assert offset[H.HINGE_NAMES.index("left_knee")] == pytest.approx(1.396, abs=1e-3)
    a = np.random.default_rng(0).uniform(-1, 1, (5, 28))
    np.testing.assert_allclose(H.target_to_action(H.action_to_target(a)), a)
    np.testing.assert_allclose(H.action_to_target(np.full(28, 5.0)), offset + scale)  # clipped


def test_default_pose_stands_for_one_second():
    model, _ = build_scene(0, 0)
    data = mujoco.MjData(model)
    data.qpos[:35] = H.default_qpos()
    # the action that asks the PD drives to hold the default pose
    hold = H.target_to_action(H.default_hinges())
    data.ctrl[:] = H.action_to_target(hold)
    mujoco.mj_forward(model, data)
    head0 = data.xpos[model.body("head").id].copy()
    for _ in range(120):
        mujoco.mj_step(model, data)
    head = data.xpos[model.body("head").id]
    assert head[2] > head0[2] - 0.05          # still upright
    assert np.linalg.norm(head[:2] - head0[:2]) < 0.2
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
