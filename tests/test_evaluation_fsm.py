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
    """What ends each stage, from the compact state's distances and flags."""
    def d(skill, root_obj=1.0, obj_goal=0.2, lift=0.0, hand_obj=0.1, held=False, placed=0, handed_off=0):
        return stage_distance(np.array([skill]), np.array([root_obj]), np.array([obj_goal]), np.array([lift]),
                              np.array([hand_obj]), np.array([held]), np.array([placed]), np.array([handed_off]),
                              lift_threshold=0.1)[0]

    assert np.isclose(d(LOCOMOTION, root_obj=0.9), 0.5) and d(LOCOMOTION, root_obj=0.3) == 0.0  # arm's reach 0.4
    assert np.isinf(d(FETCH, lift=0.1))                                 # not lifted yet (0.1 is not above 0.1)
    assert np.isclose(d(FETCH, lift=0.15, hand_obj=0.12), 0.12)
    assert np.isinf(d(TRANSPORT)) and np.isclose(d(TRANSPORT, held=True, obj_goal=0.25), 0.25)
    assert np.isinf(d(RELEASE, placed=1, handed_off=1)) and d(RELEASE, placed=2, handed_off=1) == 0.0
    assert d(TRANSIT) == 0.0
