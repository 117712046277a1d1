"""The task rule (sim/task_state.advance) as a pure function: placement, waypoints, the next object."""

import numpy as np

from lucid_cli.sim import task_state as TS
from lucid_cli.sim.task_state import TaskState, Thresholds, advance

TH = Thresholds(lift_threshold=0.1, place_xy=0.2, place_z=0.05, place_speed=0.5, waypoint_radius=0.5, follow_dropped=False)
# one env, two objects; object 0's path: pre (0, 0) -> (1, 0) [beside it], post (2, 0) -> (3, 0)
PATHS = np.zeros((1, 2, 4, 2))
PATHS[0, 0] = [[0, 0], [1, 0], [2, 0], [3, 0]]
PATHS[0, 1] = [[5, 5]] * 4
TABLES = dict(paths=PATHS, npre=np.array([[2, 1]]), nlast=np.array([[3, 3]]),
              goal_pos=np.array([[[3.0, 0.0, 0.2], [6.0, 6.0, 0.2]]]), n_move=np.array([2]))


def step(task, obj=(1.2, 0.0, 0.2), speed=0.0, feet=(0.0, 0.0), gate=True, box_z=(0.2, 0.3)):
    return advance(task, **TABLES, obj_pos=np.array([obj], float), obj_speed=np.array([speed]),
                   feet_xy=np.array([feet], float), box_z=np.array([box_z]), offset=np.zeros((1, 2)),
                   gate=np.array([gate]), th=TH)


def fresh():
    task = TaskState.zeros(1, 2)
    task.reset(np.array([0]), np.array([0.2]))
    return task


def test_the_waypoint_follows_the_feet_and_waits_beside_the_object_until_it_is_lifted():
    task = fresh()
    nxt, ev = step(task, feet=(0.1, 0.0))
    assert nxt.wp_index[0] == 1 and task.wp_index[0] == 0          # a new state; the input is unchanged
    assert not ev.in_post[0] and not ev.lifted[0]
    held, _ = step(nxt, feet=(1.0, 0.0))                            # at the last `pre` waypoint, on the ground
    assert held.wp_index[0] == 1
    up, ev = step(nxt, obj=(1.2, 0.0, 0.35), feet=(5.0, 5.0))       # lifted: passes it wherever the feet are
    assert up.wp_index[0] == 2 and ev.lifted[0] and ev.in_post[0]
    closed, _ = step(task, feet=(0.1, 0.0), gate=False)             # a closed gate holds the waypoint
    assert closed.wp_index[0] == 0


def test_a_resting_object_at_its_goal_is_placed_once_and_the_next_one_becomes_active():
    task = fresh()
    task.wp_index[:] = 3
    moving, ev = step(task, obj=(3.05, 0.0, 0.22), speed=0.8)       # at the goal but still moving
    assert not ev.just_placed[0] and moving.active[0] == 0
    high, ev = step(task, obj=(3.05, 0.0, 0.3))                     # 0.1 m above the goal height
    assert not ev.just_placed[0]
    nxt, ev = step(task, obj=(3.05, 0.0, 0.22))
    assert ev.just_placed[0] and ev.switched[0] and nxt.placed[0].tolist() == [True, False]
    assert nxt.active[0] == 1 and nxt.wp_index[0] == 0 and nxt.obj_start_z[0] == 0.3  # box_z of object 1
    assert nxt.has_prev[0] and nxt.prev_pos[0].tolist() == [3.05, 0.0, 0.22]
    assert not ev.lifted[0] and not ev.placed_active[0] and not task.placed.any()


def test_the_last_object_placed_stays_active_and_counts_once():
    task = fresh()
    task.active[:] = 1
    task.obj_start_z[:] = 0.3
    done, ev = step(task, obj=(6.0, 6.0, 0.2))
    assert ev.just_placed[0] and not ev.switched[0] and done.active[0] == 1 and ev.placed_active[0]
    again, ev = step(done, obj=(6.0, 6.0, 0.2))
    assert not ev.just_placed[0] and again.placed[0].sum() == 1


def test_a_reset_starts_on_the_waypoint_its_state_is_at():
    npre, nlast = np.array([2, 2, 2, 0]), np.array([3, 3, 3, 0])
    lifted, near = np.array([True, False, False, True]), np.array([True, True, False, False])
    # carrying: the post waypoint nearest the object; beside its box: the last pre one; else the first; never past the last
    assert TS.start_waypoint(npre, nlast, lifted, near, np.array([2, 3, 3, 1])).tolist() == [2, 1, 0, 0]
    assert TS.start_waypoint(npre, nlast, lifted, near, np.array([3, 3, 3, 0])).tolist() == [3, 1, 0, 0]  # a set-down start


def test_with_follow_dropped_a_box_dropped_on_its_way_sends_the_guidance_back_to_it():
    """sim.follow_dropped: on `post`, a box back at rest short of its goal puts the guidance on the
    last `pre` waypoint (the env moves that waypoint to the box); the next lift resumes `post` at
    the waypoint nearest the box, not the first (which lies behind where it was dropped)."""
    from dataclasses import replace

    follow = replace(TH, follow_dropped=True)
    paths = np.zeros((1, 2, 5, 2))
    paths[0, 0] = [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]]   # pre (0, 0) -> (1, 0), post (2, 0) -> (4, 0)
    paths[0, 1] = [[5, 5]] * 5
    tables = {**TABLES, "paths": paths, "nlast": np.array([[4, 4]]),
              "goal_pos": np.array([[[4.0, 0.0, 0.2], [6.0, 6.0, 0.2]]])}

    def go(task, obj, th):
        return advance(task, **tables, obj_pos=np.array([obj], float), obj_speed=np.zeros(1), feet_xy=np.array([[3.0, 0.0]]),
                       box_z=np.array([[0.2, 0.3]]), offset=np.zeros((1, 2)), gate=np.array([True]), th=th)

    task = fresh()
    task.wp_index[:] = 2                                          # carrying on `post`
    carried, ev = go(task, (2.9, 0.0, 0.6), follow)               # still up: no drop
    assert not ev.dropped[0] and carried.wp_index[0] >= 2
    down, ev = go(task, (2.9, 0.0, 0.2), follow)                  # back at rest 1.1 m short of its goal
    assert ev.dropped[0] and down.wp_index[0] == 1 and not ev.in_post[0]
    up, ev = go(down, (2.9, 0.0, 0.4), follow)                    # lifted again where it lay
    assert up.wp_index[0] == 3 and ev.in_post[0] and not ev.dropped[0]   # the post waypoint nearest it
    stays, ev = go(task, (2.9, 0.0, 0.2), TH)                     # off: the guidance stays on post
    assert not ev.dropped[0] and stays.wp_index[0] == 2
    placed, ev = go(task, (4.05, 0.0, 0.2), follow)               # set down on its goal: placed, not dropped
    assert ev.just_placed[0] and not ev.dropped[0]
    one = {**tables, "n_move": np.array([1])}                    # the last object stays active once placed
    last, ev = advance(task, **one, obj_pos=np.array([[4.05, 0.0, 0.2]]), obj_speed=np.zeros(1), feet_xy=np.array([[3.5, 0.0]]),
                       box_z=np.array([[0.2, 0.3]]), offset=np.zeros((1, 2)), gate=np.array([True]), th=follow)
    after, ev = advance(last, **one, obj_pos=np.array([[4.05, 0.0, 0.2]]), obj_speed=np.zeros(1), feet_xy=np.array([[3.5, 0.0]]),
                        box_z=np.array([[0.2, 0.3]]), offset=np.zeros((1, 2)), gate=np.array([True]), th=follow)
    assert last.placed[0, 0] and not ev.dropped[0] and after.wp_index[0] == last.wp_index[0]
    lowering, ev = advance(task, **tables, obj_pos=np.array([[3.9, 0.0, 0.27]]), obj_speed=np.array([0.3]),
                           feet_xy=np.array([[3.5, 0.0]]), box_z=np.array([[0.2, 0.3]]), offset=np.zeros((1, 2)),
                           gate=np.array([True]), th=follow)       # a set-down lowering it: not at rest yet
    assert not ev.dropped[0] and ev.in_post[0]
