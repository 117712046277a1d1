"""A* guidance: routes around obstacles, reports what it cannot reach."""

import numpy as np
import pytest

from helpers import planner_config
from lucid_cli.sim.planner import Footprint, MoveSpec, OccupancyGrid, PlanningError, plan_moves, plan_path

CFG = planner_config()
WALL = Footprint(0.0, 0.0, 0.1, 3.0)  # a 0.2 m x 6 m wall across the direct line


def _clear_of(path, start, obstacles, cfg=CFG):
    grid = OccupancyGrid(obstacles, cfg)
    legs = [start, *path]
    return all(grid.segment_free(a, b) for a, b in zip(legs[:-1], legs[1:]))


def test_routes_around_a_wall():
    path = plan_path((-2.0, 0.0), (2.0, 0.0), [WALL], CFG)
    assert path[-1] == [2.0, 0.0]
    assert max(abs(p[1]) for p in path) > 3.0 + CFG.body_radius - 1e-6  # went round an end of the wall
    assert _clear_of(path, (-2.0, 0.0), [WALL])
    gaps = np.linalg.norm(np.diff(np.array([[-2.0, 0.0], *path]), axis=0), axis=1)
    assert gaps.max() <= CFG.waypoint_spacing + 1e-6
    assert len(path) < 20  # string-pulled, not one waypoint per cell


def test_open_room_is_a_straight_line():
    path = plan_path((-4.0, -4.0), (4.0, 4.0), [], CFG)
    pts = np.array(path)
    assert np.allclose(pts[:, 0], pts[:, 1], atol=1e-6)
    assert path[-1] == [4.0, 4.0]


def test_goal_cut_off_by_a_wall_is_reported():
    full_wall = Footprint(0.0, 0.0, 0.1, 6.5)  # spans the whole room
    with pytest.raises(PlanningError, match=r"goal \(2\.00, 0\.00\) is unreachable .*not connected"):
        plan_path((-2.0, 0.0), (2.0, 0.0), [full_wall], CFG)


def test_goal_inside_an_obstacle_needs_reach():
    table = Footprint(2.0, 0.0, 0.6, 0.4)
    with pytest.raises(PlanningError, match="within 0.35 m of an obstacle"):
        plan_path((-3.0, 0.0), (2.0, 0.0), [table], CFG)
    path = plan_path((-3.0, 0.0), (2.0, 0.0), [table], CFG, reach=1.0)
    assert path[-1] == [2.0, 0.0]  # the object still has to reach its goal on the table
    stand = np.array(path[-2])
    assert table.distance(stand[None])[0] >= CFG.body_radius  # approached from a free spot
    assert np.linalg.norm(stand - (2.0, 0.0)) <= 1.0


def test_obstacles_are_dilated_by_the_body_radius():
    # a 0.6 m gap between two blocks is narrower than the 0.7 m body: no way through
    left, right = Footprint(0.0, 2.3, 0.5, 2.0), Footprint(0.0, -2.3, 0.5, 2.0)
    path = plan_path((-2.0, 0.0), (2.0, 0.0), [left, right], CFG)
    assert max(abs(p[1]) for p in path) > 4.3  # around the outside, not through the gap
    wide = planner_config(body_radius=0.2)
    path = plan_path((-2.0, 0.0), (2.0, 0.0), [left, right], wide)
    assert max(abs(p[1]) for p in path) < 0.5


def test_chain_plans_treat_waiting_and_placed_boxes_as_obstacles():
    a = MoveSpec("box_a", Footprint(-2.0, 0.0, 0.2, 0.2), Footprint(2.0, 0.0, 0.2, 0.2))
    b = MoveSpec("box_b", Footprint(0.0, 0.0, 0.2, 0.2), Footprint(0.0, 3.0, 0.2, 0.2))
    plans = plan_moves((-4.0, 0.0), [], [a, b], CFG)
    assert plans["box_a"]["pre"][-1] == [-2.0, 0.0]
    # box_a is carried past box_b, which still stands on the straight line
    post_a = plans["box_a"]["post"]
    assert max(abs(p[1]) for p in post_a) > 0.2 + CFG.body_radius - 0.05
    assert plans["box_b"]["post"][-1] == [0.0, 3.0]
    # box_b's approach starts beside the placed box_a
    assert np.linalg.norm(np.array(plans["box_b"]["pre"][0]) - (2.0, 0.0)) <= CFG.snap + 0.2


def test_approach_behind_lifts_the_box_facing_its_carry():
    """The walk comes round to the box's far side from its goal, so the carry sets off straight ahead."""
    box = MoveSpec("box_a", Footprint(0.0, 0.0, 0.2, 0.2), Footprint(3.0, 0.0, 0.2, 0.2))
    start = (2.0, 0.5)  # on the goal's side: the direct walk arrives facing away from the goal
    direct = plan_moves(start, [], [box], CFG)["box_a"]
    behind = plan_moves(start, [], [box], planner_config(approach_behind=1.0))["box_a"]
    assert behind["post"] == direct["post"]
    assert behind["pre"][-1] == [0.0, 0.0]
    assert np.allclose(behind["pre"][-2], (-1.0, 0.0), atol=1e-6)  # 1 m behind, away from the carry
    assert _clear_of(behind["pre"][:-1], start, [box.init])  # around the box, not through it
    arrive = np.subtract(behind["pre"][-1], behind["pre"][-2])
    carry = np.subtract(behind["post"][0], [0.0, 0.0])
    assert np.dot(arrive, carry) > 0.9 * np.linalg.norm(arrive) * np.linalg.norm(carry)
    direct_in = np.subtract(direct["pre"][-1], [start, *direct["pre"]][-2])
    assert np.dot(direct_in, carry) < 0  # without it, the humanoid turns round with the box


def test_approach_behind_a_wall_keeps_the_direct_walk():
    box = MoveSpec("box_a", Footprint(0.0, 0.0, 0.2, 0.2), Footprint(3.0, 0.0, 0.2, 0.2))
    wall = Footprint(-0.8, 0.0, 0.1, 3.0)  # covers the point 1 m behind the box
    plans = plan_moves((2.0, 0.5), [wall], [box], planner_config(approach_behind=1.0))
    assert plans == plan_moves((2.0, 0.5), [wall], [box], CFG)


def test_footprint_gap_and_overlap():
    a = Footprint(0.0, 0.0, 0.5, 0.5)
    assert a.overlap(Footprint(0.9, 0.0, 0.5, 0.5)) == pytest.approx(0.1)
    assert a.gap(Footprint(1.5, 0.0, 0.5, 0.5)) == pytest.approx(0.5)
    diamond = Footprint(1.5, 0.0, 0.5, 0.5, np.pi / 4)  # a corner points at a
    assert a.gap(diamond) == pytest.approx(1.0 - 0.5 * np.sqrt(2))
