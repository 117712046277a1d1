"""The TokenHSI-style FSM adapter advances exactly on the distance-and-dwell rule."""

import numpy as np

from lucid_cli.evaluation.fsm import PLAN, SkillFSM, stage_distance
from lucid_cli.llc.latent import FETCH, LOCOMOTION, RELEASE, TRANSIT, TRANSPORT


def test_advances_exactly_after_dwell_steps_below_radius():
    fsm = SkillFSM([2, 2], dwell=5, radius=0.3)
    # env 0 stays below 0.3 m; env 1 dips out on its 4th step, which restarts its count
    seq = [[0.1, 0.1], [0.2, 0.2], [0.29, 0.29], [0.1, 0.5], [0.1, 0.1]]
    for d in seq[:-1]:
        s = fsm.step(np.array(d))
        assert not s.advanced.any() and (s.skill == LOCOMOTION).all()
    s = fsm.step(np.array(seq[-1]))
    assert s.advanced.tolist() == [True, False]
    assert s.skill.tolist() == [FETCH, LOCOMOTION]
    for _ in range(3):
        assert not fsm.step(np.array([1.0, 0.0])).advanced[1]
    assert fsm.step(np.array([1.0, 0.0])).advanced.tolist() == [False, True]


def test_exactly_at_radius_does_not_count():
    fsm = SkillFSM([1], dwell=1, radius=0.3)
    assert not fsm.step(np.array([0.3])).advanced[0]
    assert fsm.step(np.array([0.2999])).advanced[0]


def test_handoff_after_release_with_reset_and_after_transit_without():
    for reset, stages in ((True, [LOCOMOTION, FETCH, TRANSPORT, RELEASE]), (False, list(PLAN))):
        fsm = SkillFSM([2], dwell=1, reset_at_handoff=reset)
        seen = []
        for _ in range(len(stages)):
            seen.append(int(fsm.skill[0]))
            s = fsm.step(np.array([0.0]))
        assert seen == stages
        assert s.handoff[0] and fsm.obj[0] == 1 and fsm.skill[0] == LOCOMOTION and not s.done[0]
        for _ in range(len(stages)):
            s = fsm.step(np.array([0.0]))
        assert s.done[0]
        assert not fsm.step(np.array([0.0])).advanced[0]  # finished envs stay finished


def test_stage_distance_gates_on_lift_hold_and_release():
    z = np.zeros((1, 3))
    obj = np.array([[1.0, 0.0, 0.2]])
    goal = np.array([[1.2, 0.0, 0.2]])
    near_hands = obj + [0.0, 0.0, 0.1]
    far_hands = obj + [0.0, 0.0, 1.0]
    args = dict(root_xy=z[:, :2], obj_rest_z=np.array([0.2]), goal=goal, approach_xy=np.array([[0.5, 0.0]]))
    assert stage_distance(np.array([LOCOMOTION]), hands=near_hands, obj=obj, **args)[0] == 0.5
    assert np.isinf(stage_distance(np.array([FETCH]), hands=near_hands, obj=obj, **args)[0])  # not lifted yet
    up = obj + [0.0, 0.0, 0.2]
    assert np.isclose(stage_distance(np.array([FETCH]), hands=up + [0, 0, 0.1], obj=up, **args)[0], 0.1)
    assert np.isclose(stage_distance(np.array([TRANSPORT]), hands=near_hands, obj=obj, **args)[0], 0.2)
    assert np.isinf(stage_distance(np.array([RELEASE]), hands=near_hands, obj=obj, **args)[0])  # still held
    assert np.isclose(stage_distance(np.array([RELEASE]), hands=far_hands, obj=obj, **args)[0], 0.2)
    assert np.isclose(stage_distance(np.array([TRANSIT]), hands=far_hands, obj=obj, **args)[0], 0.0)
