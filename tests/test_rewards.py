"""Task-reward terms the LLC curriculum is shaped by (lucid_cli/sim/rewards.py)."""

import numpy as np
import pytest

from lucid_cli.config import base_config
from lucid_cli.sim import rewards as R

DT = 1.0 / 30.0


def state(speed=0.0, dist=3.0, heading=(1.0, 0.0), lifted=False):
    """One env walking along +x toward an object `dist` m ahead at `speed` m/s."""
    root = np.array([[0.0, 0.0, 0.86]])
    z = np.zeros((1, 3))
    return R.RewardState(
        root_pos=root, root_vel=z, root_prev=root - [[speed * DT, 0.0, 0.0]],
        heading=np.array([heading]), dt=DT, hands_pos=np.zeros((1, 2, 3)),
        obj_pos=np.array([[dist, 0.0, 0.2]]), obj_mat=np.eye(3)[None], obj_half=np.full((1, 3), 0.2), obj_vel=z, obj_init_pos=np.array([[dist, 0.0, 0.2]]),
        goal_pos=np.array([[dist + 2, 0.0, 0.2]]), waypoint=np.zeros((1, 2)), in_post=np.zeros(1, bool),
        lifted=np.array([lifted]), placed=np.zeros(1, bool), just_placed=np.zeros(1, bool),
        prev_pos=z, has_prev=np.zeros(1, bool), power=np.zeros(1))


P = R.RewardParams(**base_config()["sim"]["rewards"])


def walk(**kw):
    return float(R.walk(state(**kw), P)[0])


def test_walk_rewards_speed_toward_the_object_up_to_the_target_and_no_further():
    assert P.walk_speed == 1.0
    standing, slow, target, fast = walk(speed=0.0), walk(speed=0.5), walk(speed=1.0), walk(speed=1.6)
    assert standing < slow < target
    assert fast == pytest.approx(target)                 # one-sided: faster is not punished
    assert target - standing == pytest.approx(0.4 * (1 - np.exp(-4.0)), rel=1e-6)
    assert walk(speed=-1.0) < standing                   # walking away earns (almost) no speed term


def test_walk_speed_is_the_displacement_over_the_step_not_the_velocity_reading():
    s = state(speed=0.0)
    s.root_vel = np.array([[1.0, 0.0, 0.0]])             # an instantaneous spike with no displacement
    assert float(R.walk(s, P)[0]) == pytest.approx(walk(speed=0.0))


def test_walk_pulls_from_any_distance_and_counts_facing():
    assert walk(dist=2.0) > walk(dist=4.0) > 0.1 * 1.0   # the position term has a gradient far away
    assert walk(heading=(1.0, 0.0)) - walk(heading=(-1.0, 0.0)) == pytest.approx(0.1)


def test_walk_is_full_near_the_object_and_once_lifted():
    near = walk(dist=0.3)
    assert near == pytest.approx(0.5 * np.exp(-0.5 * 0.09) + 0.5)
    assert walk(lifted=True) == 1.0


def test_transport_pulls_the_lifted_object_to_its_goal_from_any_distance_at_a_walking_pace():
    def transport(gap=3.0, speed=0.0, lifted=True, placed=False):
        st = state(dist=0.5, lifted=lifted)
        st.goal_pos = st.obj_pos + [[gap, 0.0, 0.0]]
        st.obj_vel = np.array([[speed, 0.0, 0.0]])
        st.placed = np.array([placed])
        return float(R.transport(st, P)[0])

    standing, gait, target, fast = (transport(speed=v) for v in (0.0, 0.8, 1.0, 1.6))
    assert standing < gait < target and fast == pytest.approx(target)   # one-sided at walk_speed
    assert target - standing == pytest.approx(0.4 * (1 - np.exp(-4.0)), rel=1e-6)
    assert gait - standing > 0.3                       # carrying at the gait's pace pays; `carry` gives 0.04
    assert transport(gap=2.0) > transport(gap=4.0) > 0.0   # position pulls from any distance
    assert transport(gap=3.0, lifted=False) == 0.0     # a box on the floor earns nothing (no kicking) ...
    assert transport(gap=0.3, lifted=False) > 0.5      # ... except lowered near its goal
    assert transport(gap=0.0) == pytest.approx(1.0)    # on the goal: every part met
    assert transport(placed=True, lifted=False) == 1.0


def test_lift_pays_for_height_and_lowering_the_box_onto_its_goal_costs_nothing():
    def lift(rise, gap=2.0, placed=False):
        st = state(dist=0.5)
        st.obj_pos = st.obj_init_pos + [[0.0, 0.0, rise]]
        st.goal_pos = st.obj_pos + [[gap, 0.0, -rise]]
        st.placed = np.array([placed])
        return float(R.lift(st, P)[0])

    assert lift(0.0) == 0.0 and lift(0.15) == pytest.approx(0.5) and lift(0.6) == 1.0   # gain over lift_height, clipped
    assert lift(0.0, gap=0.05) == 1.0         # set down over the goal (within place_xy): the phase is done
    # short of it, height still pays: exempting all of near_object (0.5 m) lost the demo's
    # fine-tuned placements (docs/BENCHMARKS.md, twenty-second stint)
    assert lift(0.0, gap=0.3) == 0.0
    assert lift(0.0, placed=True) == 1.0


def test_carry_facing_turns_a_lifted_box_toward_its_path_even_when_the_path_is_behind():
    def facing(angle, lifted=True, gap=3.0, post=True, placed=False):
        st = state(dist=0.5, heading=(np.cos(angle), np.sin(angle)), lifted=lifted)
        st.obj_pos = np.array([[0.4, 0.0, 0.8]])
        st.goal_pos = np.array([[gap, 0.0, 0.2]])
        st.waypoint = np.array([[2.0, 0.0]]) if post else np.array([[0.0, -5.0]])  # off the path: the goal
        st.in_post, st.placed = np.array([post]), np.array([placed])
        return float(R.carry_facing(st, P)[0])

    toward, side, away = facing(0.0), facing(np.pi / 2), facing(np.pi)
    assert toward == pytest.approx(1.0) and side == pytest.approx(0.5) and away == pytest.approx(0.0)
    assert facing(0.75 * np.pi) > facing(0.9 * np.pi)  # a gradient beyond 90 deg (ASE's max(cos, 0) is flat there)
    assert facing(0.0, post=False) == pytest.approx(1.0)  # off the carry path the goal is the target
    assert facing(0.0, lifted=False) == 0.0 and facing(np.pi, gap=0.6) == 1.0 and facing(np.pi, placed=True) == 1.0


def test_front_wants_the_object_straight_ahead_once_near_it():
    def front(dist=0.35, side=0.0, heading=(1.0, 0.0), lifted=False):
        st = state(dist=dist, heading=heading, lifted=lifted)
        st.obj_pos[0, 1] = side
        return float(R.front(st, P)[0])

    assert front() == 1.0
    assert front(side=P.front_width) == pytest.approx(np.exp(-1.0))
    assert front(side=-P.front_width) == pytest.approx(np.exp(-1.0))     # either side alike
    assert front(side=0.25) < front(side=0.1) < front(side=0.05) < 1.0
    assert front(heading=(-1.0, 0.0)) == 0.0                              # behind: not in front
    h = np.sqrt(0.5)                                                      # turned 45 degrees left of it
    assert front(heading=(h, h)) == pytest.approx(np.exp(-(0.35 * h / P.front_width) ** 2))
    assert front(dist=2.0) == 0.0                                         # only once near
    assert front(dist=2.0, lifted=True) == 1.0


def test_approach_is_linear_in_the_speed_toward_the_object_from_standing_still():
    a = lambda **kw: float(R.approach(state(**kw), P)[0])  # noqa: E731
    assert a(speed=0.0) == 0.0 and a(speed=-0.5) == 0.0
    assert a(speed=0.25) == pytest.approx(0.25) and a(speed=0.5) == pytest.approx(0.5)
    assert a(speed=1.6) == 1.0                             # saturates at walk_speed
    assert a(dist=0.3) == 1.0 and a(lifted=True) == 1.0    # arrived, or the phase is done


def grasp(right, left, heading=(1.0, 0.0), yaw=0.0, dist=0.5, lifted=False):
    """grasp of hands (world) on a 0.4 m cube `dist` m ahead whose frame is turned by yaw."""
    s = state(dist=dist, heading=heading, lifted=lifted)
    c, n = np.cos(yaw), np.sin(yaw)
    s.obj_mat = np.array([[[c, -n, 0.0], [n, c, 0.0], [0.0, 0.0, 1.0]]])
    s.hands_pos = s.obj_pos[:, None] + np.array([[right, left]], float)
    return float(R.grasp(s, P)[0])


def test_grasp_is_full_with_each_hand_on_its_own_side_face_and_falls_off_away_from_them():
    assert grasp([0.0, -0.2, 0.0], [0.0, 0.2, 0.0]) == pytest.approx(1.0)    # right hand on the right
    assert grasp([0.0, -0.3, 0.0], [0.0, 0.2, 0.0]) == pytest.approx(np.exp(-10 * 0.01))
    assert grasp([0.0, 0.2, 0.0], [0.0, -0.2, 0.0]) == pytest.approx(np.exp(-10 * 0.32))  # crossed
    assert grasp([-0.2, 0.0, 0.0], [0.2, 0.0, 0.0]) == pytest.approx(np.exp(-10 * 0.16))  # front, back


def test_grasp_picks_the_box_axis_across_the_root_whatever_the_box_yaw():
    # the cube turned by 90 deg has its x axis across the root: the same side faces serve
    assert grasp([0.0, -0.2, 0.0], [0.0, 0.2, 0.0], yaw=np.pi / 2) == pytest.approx(1.0)
    # a root facing +y has its left at -x: the faces at -x (left) and +x (right)
    assert grasp([0.2, 0.0, 0.0], [-0.2, 0.0, 0.0], heading=(0.0, 1.0)) == pytest.approx(1.0)


def test_grasp_needs_the_root_near_and_is_full_once_lifted():
    assert grasp([0.0, -0.2, 0.0], [0.0, 0.2, 0.0], dist=1.0) == 0.0       # beyond hands_radius
    assert grasp([0.0, -0.9, 0.0], [0.0, 0.9, 0.0], lifted=True) == 1.0
