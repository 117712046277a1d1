"""The pickup prior (sim.pickup): when a pickup starts, what reference it plays, where a reset joins it."""

import os

import numpy as np
import pytest
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

from lucid_cli.config import base_config  # noqa: E402
from lucid_cli.errors import LucidError  # noqa: E402
from lucid_cli.sim import gait as G  # noqa: E402
from lucid_cli.sim import humanoid as H  # noqa: E402
from lucid_cli.sim import pickup as PK  # noqa: E402
from lucid_cli.sim.env import LlcEnv  # noqa: E402
from tests.test_env import make_task, small_cfg  # noqa: E402

DT = 4 / 120.0
P = PK.PickupParams(enabled=True, margin=0.15, lateral=0.15, observe=False, residual=1.0, setdown_residual=1.0, carry_residual=1.0, reverse_ungripped=False, let_go=False, release_raised=False, stop_at_landing=False, balance=0.0)
LEGS = G.LEG_SLICE


def toy_table(frames=5):
    """Two references whose hinges encode (reference, frame) so a lookup can be read back."""
    hinges = np.zeros((2, frames, H.NUM_HINGES))
    hinges += np.arange(2)[:, None, None] * 100.0 + np.arange(frames)[None, :, None]
    ahead = np.array([np.linspace(0.4, 0.6, frames), np.linspace(0.5, 0.7, frames)])
    return PK.PickupTable(hinges, ahead, np.array([0.45, 0.55]), np.array([2, 2]), np.array([3, 3]), np.array([[0.2, 0.2], [0.5, 0.5]]))


def test_a_pickup_starts_in_front_of_the_box_once_still_and_runs_to_its_last_frame():
    t = toy_table()
    ahead = np.array([[0.5, 0.0], [0.56, 0.0], [0.5, 0.2], [-0.3, 0.0], [0.5, 0.0], [0.5, 0.0]])
    ref = np.zeros(6, dtype=int)
    arrived = PK.in_front(ahead, t.stance[ref], P)
    assert arrived.tolist() == [True, False, False, False, True, True]   # beyond stance + margin, aside, behind
    idle, up = np.full(6, PK.IDLE), np.ones(6, int)
    still = np.array([True, True, True, True, False, True])
    held = np.array([False, False, False, False, False, True])
    frame, direction = PK.advance(idle, up, t, arrived, np.zeros(6, bool), still, held)
    assert frame.tolist() == [0, -1, -1, -1, -1, -1] and direction.tolist() == [1] * 6  # moving or holding: wait
    # under way: one frame per step whatever the geometry; the last frame holds while the box is held
    busy, no = np.array([0, 3, 4, 4]), np.zeros(4, bool)
    frame, _ = PK.advance(busy, np.ones(4, int), t, no, no, no, np.array([False, False, True, False]))
    assert frame.tolist() == [1, 4, 4, PK.IDLE]


def test_a_carried_box_is_set_down_at_its_goal_by_the_pickup_played_backward():
    t = toy_table()
    last = t.frames - 1
    carrying, yes = np.array([last, last, last]), np.ones(3, bool)
    at_goal, still = np.array([True, False, True]), np.array([True, True, False])
    frame, direction = PK.advance(carrying, np.ones(3, int), t, ~yes, at_goal, still, yes)
    assert frame.tolist() == [last - 1, last, last] and direction.tolist() == [-1, 1, 1]  # only at the goal, still
    frame, direction = PK.advance(carrying, np.ones(3, int), t, ~yes, at_goal, still, yes, still_down=yes)
    assert frame.tolist() == [last - 1, last, last - 1]        # stop_at_landing: on the landing, still or not
    # backward to frame 0 whatever the grip does (the placement lets go), then idle
    frame, direction = np.array([2, 0]), np.array([-1, -1])
    for want in ([1, PK.IDLE], [0, PK.IDLE], [PK.IDLE, PK.IDLE]):
        frame, direction = PK.advance(frame, direction, t, ~yes[:2], ~yes[:2], yes[:2], ~yes[:2])
        assert frame.tolist() == want


def test_an_ungripped_pick_up_turns_back_at_its_lift_and_a_gripped_one_lifts():
    """sim.pickup.reverse_ungripped: at the lift frame the box must be held, else the crouch plays
    back to the stand (idle past frame 0, free to start again); without lift_at it lifts regardless."""
    t = toy_table()
    frame, up, no = np.array([2, 2, 1]), np.ones(3, int), np.zeros(3, bool)
    held = np.array([False, True, False])
    lift_at = np.full(3, 3)
    frame, direction = PK.advance(frame, up, t, no, no, no, held, lift_at)
    assert frame.tolist() == [1, 3, 2] and direction.tolist() == [-1, 1, 1]  # turned back; lifting; not yet at the lift
    assert PK.advance(np.array([2]), np.ones(1, int), t, no[:1], no[:1], no[:1], held[:1])[0].tolist() == [3]  # off: lifts empty-handed
    for want in ([0, 4, 1], [PK.IDLE, 4, 0]):                              # row 2 reaches the lift ungripped: back
        frame, direction = PK.advance(frame, direction, t, no, no, no, held, lift_at)
        assert frame.tolist() == want
    real = PK.pickup_table(DT)                                              # the box leaves the floor after the grasp
    assert ((real.contact < real.lift) & (real.lift < real.frames - 1)).all()


def test_the_reference_is_the_pickup_frame_then_the_carry_moved_by_the_gait_stride():
    t = toy_table()
    stand = np.full(H.NUM_HINGES, -7.0)
    gait_ref = np.tile(stand, (4, 1))
    gait_ref[3, LEGS] += 1.0                                        # mid-stride: legs 1 rad off the stand
    out = PK.reference(gait_ref, np.array([PK.IDLE, 2, 4, 4]), np.array([1, 1, 1, 1]), t, stand)
    assert np.all(out[0] == -7.0)                                   # idle: the gait's reference
    assert np.all(out[1] == 102.0)                                  # picking: every hinge from the frame
    assert np.all(out[2] == 104.0)                                  # carrying, standing: the carry posture
    assert np.all(out[3, :LEGS.start] == 104.0) and np.all(out[3, LEGS] == 105.0)  # walking: the stride on it


def test_a_reset_pose_joins_the_nearest_frame_only_where_that_frame_has_the_box():
    t = toy_table()
    pose = np.full((3, H.NUM_HINGES), 3.05)                         # frame 3 of reference 0, 0.05 rad off
    ahead = np.array([[0.55, 0.0], [0.9, 0.0], [0.55, 0.3]])       # frame 3 has the box 0.55 ahead
    assert PK.frame_of(pose, ahead, np.zeros(3, int), t, P).tolist() == [3, PK.IDLE, PK.IDLE]
    assert PK.frame_of(pose + 10.0, ahead, np.zeros(3, int), t, P)[0] == PK.IDLE  # no frame near the pose


def test_the_grasp_width_is_the_boxs_extent_across_the_humanoid():
    half = np.array([[0.1, 0.25, 0.2]] * 2)
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    mats = np.stack([np.eye(3), quarter])
    assert PK.grasp_width(np.zeros(2), mats, half) == pytest.approx([0.5, 0.2])
    from lucid_cli.sim import kinematics as K

    ahead = K.to_heading_frame(np.array([[0.0, 1.0, 0.0]]), np.array([np.pi / 2]))[:, :2]  # BoxView.ahead
    assert ahead[0] == pytest.approx([1.0, 0.0])                    # facing +y, the box 1 m on +y is ahead


def test_the_pickup_needs_the_gait_prior():
    with pytest.raises(LucidError, match="sim.pickup.enabled needs the gait prior"):
        small_cfg(pickup={"enabled": True})


def _at_the_box(box, seed=0, observe=False, residual=1.0, let_go=False, release_raised=False, stop_at_landing=False,
                setdown_residual=1.0, **kw):
    table = PK.pickup_table(DT)
    k = int(table.index(np.array([box]), np.array([box]))[0])
    grip = {**base_config()["sim"]["grip"], "enabled": True}
    cfg = small_cfg(num_envs=1, gait={"speed": 0.8}, grip=grip,
                    pickup={"enabled": True, "observe": observe, "residual": residual, "setdown_residual": setdown_residual, "let_go": let_go,
                            "release_raised": release_raised, "stop_at_landing": stop_at_landing},
                    rsi_fraction=0.0, episode_steps=300, seed=seed, **kw)
    return LlcEnv(cfg, [make_task(box=box, robot=(1.5 - table.stance[k], 0.5))]), table, k


def test_a_pickup_played_backward_scales_the_residual_by_sim_pickup_setdown_residual():
    env, table, k = _at_the_box(0.5, residual=0.25, setdown_residual=0.5)
    action = torch.full((1, H.NUM_HINGES), 0.5)
    for direction, scale in ((1, 0.25), (-1, 0.5)):  # the crouch on the way down, then played back up
        env.pickup.frame[0], env.pickup.direction[0] = 30, direction
        env.step(action)
        ctrl = env.backend.bind("ctrl")[0, :H.NUM_HINGES]
        assert np.allclose(ctrl, np.clip(table.hinges[k, 30] + env._scale_pd * scale * 0.5, *env._limits))


def test_zero_action_in_front_of_a_box_plays_the_pickup_standing_still():
    env, table, k = _at_the_box(0.5)
    assert env.pickup.ref[0] == k and env.pickup.frame[0] != PK.IDLE        # a start at the stance joins the pickup
    for _ in range(20):
        frame = env.pickup.frame.copy()
        env.step(torch.zeros(1, H.NUM_HINGES))
        ctrl = env.backend.bind("ctrl")[0, :H.NUM_HINGES]
        assert np.allclose(ctrl, np.clip(table.hinges[k, frame[0]], *env._limits))
        assert env._gait_w[0] == 0.0


@pytest.mark.parametrize("residual", [1.0, 0.25])
def test_while_a_pickup_plays_the_residual_is_scaled_by_sim_pickup_residual(residual):
    env, table, k = _at_the_box(0.5, residual=residual)
    action = torch.full((1, H.NUM_HINGES), 0.5)
    frame = env.pickup.frame.copy()
    env.step(action)
    ctrl = env.backend.bind("ctrl")[0, :H.NUM_HINGES]
    want = table.hinges[k, frame[0]] + env._scale_pd * residual * 0.5
    assert np.allclose(ctrl, np.clip(want, *env._limits))


def test_the_pickup_reference_alone_lifts_a_large_box_with_the_grip():
    """The reference is a real pick-up: played open loop (zero residual) from the stance in front
    of a 0.5 m box it closes the grip and raises the box well over the lift threshold."""
    env, table, _ = _at_the_box(0.5)
    lift, held = 0.0, 0
    for _ in range(table.frames):
        env.step(torch.zeros(1, H.NUM_HINGES))
        held += int(env._held[0])
        lift = max(lift, env.state()["box_pos"][0, 0, 2] - 0.25)
    assert held > 30 and lift > 0.3


def test_at_a_floor_goal_zero_action_sets_the_carried_box_down_and_the_grip_lets_go():
    env, table, k = _at_the_box(0.5)
    for _ in range(table.frames):                                   # the pick-up, as above
        env.step(torch.zeros(1, H.NUM_HINGES))
    assert env._held[0] and env.pickup.frame[0] == table.frames - 1
    yaw = env._read()["yaw"][0]
    root = env._read()["root_pos"][0, :2]
    env._goal_pos[0, 0, :2] = root + table.land[k] * np.array([np.cos(yaw), np.sin(yaw)])  # where it lands
    for _ in range(table.frames):
        env.step(torch.zeros(1, H.NUM_HINGES))
        if env.task.placed[0, 0]:
            break
    assert env.task.placed[0, 0] and env.pickup.direction[0] == -1         # placed on the way down
    assert env.pickup.frame[0] > table.frames // 2                       # ... while lowering, before the crouch's end
    env.step(torch.zeros(1, H.NUM_HINGES))
    assert not env._held[0]                                         # the grip let go of the placed box


@pytest.mark.parametrize("let_go", [False, True])
def test_with_let_go_a_set_down_lets_go_at_the_contact_frame(let_go):
    """sim.pickup.let_go: a set-down that plays back past the contact frame (where the reference's
    hands open) lets go of its box and does not grip it again in that set-down; without it the
    grip holds while the hands stay within `release` of the faces (the thirteenth stint's set-downs
    that held on and lifted the box again as the humanoid stood). Placement is made unreachable.
    (A 0.4 m box: open loop, the 0.5 m box's hands close on it 11 frames after the contact frame
    since its crouch keeps 4 cm ahead of the ankles.)"""
    env, table, k = _at_the_box(0.4, let_go=let_go, place_xy=1e-4)
    contact = int(table.contact[k])
    while not env._held[0] and env.pickup.frame[0] < table.frames - 1:   # the pick-up's hands close on the box
        env.step(torch.zeros(1, H.NUM_HINGES))
    assert env._held[0] and contact - 3 <= env.pickup.frame[0] < contact + 5
    while env.pickup.frame[0] < contact:                             # (the grip may close a frame or two early)
        env.step(torch.zeros(1, H.NUM_HINGES))
    env.pickup.direction[0] = -1                                     # ... and it turns into a set-down there
    while env.pickup.frame[0] > contact:
        env.step(torch.zeros(1, H.NUM_HINGES))
        assert env._held[0]                                          # still lowering: held
    for _ in range(3):
        env.step(torch.zeros(1, H.NUM_HINGES))
        assert bool(env._held[0]) is not let_go                        # the hands open: let go (with the knob)
    assert not env.task.placed[0, 0]


def test_with_release_raised_a_box_carried_still_over_its_raised_goal_is_let_go():
    """sim.pickup.release_raised: the set-down lowers a box to the floor only, so a carried box
    over a goal on a furniture top was never put down (13 of the 62 ID tasks' first goals are
    raised). Carrying it within `margin` of such a goal and above it, standing still, the grip
    lets go (PickupState.letting_go, which the grip assist reads: the let_go test above)."""
    from dataclasses import replace

    rows = 6
    view = PK.BoxView(width=np.full(rows, 0.4), height=np.full(rows, 0.4), ahead=np.tile([0.45, 0.0], (rows, 1)),
                      lifted=np.ones(rows, bool), root_xy=np.zeros((rows, 2)), heading=np.tile([1.0, 0.0], (rows, 1)),
                      goal_xy=np.tile([0.5, 0.0], (rows, 1)), floor_goal=np.array([False, False, True, False, False, False]),
                      placed=np.zeros(rows, bool), pos=np.tile([0.45, 0.0, 0.9], (rows, 1)), goal_z=np.full(rows, 0.6))
    view = replace(view, pos=np.array([[0.45, 0, 0.9], [0.45, 0, 0.9], [0.45, 0, 0.9], [0.45, 0, 0.5], [0.8, 0, 0.9], [0.45, 0, 0.9]]))
    still = np.array([True, False, True, True, True, True])
    for release in (True, False):
        state = PK.PickupState.idle(rows, replace(P, release_raised=release), DT)
        state.frame[:] = state.table.frames - 1                      # every row carrying its box
        state.step(view, np.ones(rows, bool), still)
        want = [True, False, False, False, False, True] if release else [False] * rows
        # rows: over it and still; not still yet; a floor goal (the set-down's); box below the top; 0.3 m off it; again
        assert state.letting_go.tolist() == want
        assert state.standing[0] == release                          # over it, the gait blends out
    # the released box lies between the hands: no grip on it again until a new pick-up or a reset
    state = PK.PickupState.idle(rows, replace(P, release_raised=True), DT)
    state.frame[:] = state.table.frames - 1
    state.step(view, np.ones(rows, bool), still)
    dropped = replace(view, lifted=np.zeros(rows, bool), ahead=np.tile([5.0, 0.0], (rows, 1)))   # fell onto the top
    state.step(dropped, np.zeros(rows, bool), still)
    assert state.letting_go[0] and not state.dropping[0] and state.frame[0] == PK.IDLE
    state.step(dropped, np.zeros(rows, bool), still)
    assert state.letting_go[0]
    ahead = replace(view, lifted=np.zeros(rows, bool), ahead=np.tile([state.table.stance[0], 0.0], (rows, 1)))
    state.step(ahead, np.zeros(rows, bool), still)                   # in front of it again: a new pick-up
    assert state.frame[0] == 0 and not state.letting_go[0]
    state.released[1] = True
    one = replace(view, **{k: getattr(view, k)[1:2] for k in ("width", "height", "ahead", "lifted", "root_xy", "heading",
                                                               "goal_xy", "floor_goal", "pos", "goal_z", "placed")})
    state.reset(np.array([1]), one, state.table.hinges[0, :1])
    assert not state.letting_go[1]                                   # a reset starts with nothing let go


def test_with_stop_at_landing_the_landing_is_predicted_from_the_held_box():
    """Carrying, the set-down's landing is where the held box goes (its position plus the
    reference's forward move from the carry to the landing), not a fixed distance ahead of the
    root: a looser grip holds the box off the reference's hands (a trace started its set-down
    with the root-based landing 0.10 m from the goal and the box 0.36 m from it)."""
    from dataclasses import replace

    t = PK.pickup_table(DT)
    k = int(t.index(np.array([0.4]), np.array([0.4]))[0])
    forward = t.land[k] - t.ahead[k, t.frames - 1]
    root_land = np.array([t.land[k], 0.0])                              # the root at 0, facing +x
    box_on = np.array([root_land[0] - forward, 0.0, 0.9])                # a box whose own landing is the root's
    box_off = box_on + [0.0, 0.3, 0.0]                                   # held 0.3 m to the side
    view = PK.BoxView(width=np.full(2, 0.4), height=np.full(2, 0.4), ahead=np.tile([0.45, 0.0], (2, 1)),
                      lifted=np.ones(2, bool), root_xy=np.zeros((2, 2)), heading=np.tile([1.0, 0.0], (2, 1)),
                      goal_xy=np.tile(root_land, (2, 1)), floor_goal=np.ones(2, bool), placed=np.zeros(2, bool),
                      pos=np.stack([box_on, box_off]), goal_z=np.full(2, 0.2))
    for on, want in ((False, [True, True]), (True, [True, False])):
        state = PK.PickupState.idle(2, replace(P, stop_at_landing=on), DT)
        state.frame[:] = t.frames - 1
        state.ref[:] = k
        state.step(view, np.ones(2, bool), np.zeros(2, bool))
        assert state.at_goal.tolist() == want                           # off: the root decides; on: the box


@pytest.mark.parametrize("stop_at_landing", [False, True])
def test_with_stop_at_landing_a_carrier_walks_on_past_the_stop_radius_until_the_landing_is_on_its_goal(stop_at_landing):
    """sim.pickup.stop_at_landing: carrying to a floor goal on the last waypoint, the stride's stop
    is the set-down's landing on the goal, not the root's distance to the waypoint (a trace stood
    0.43 m from its waypoint, the landing 0.26 m off the goal, for the last 5 s of its episode)."""
    env, table, k = _at_the_box(0.5, stop_at_landing=stop_at_landing)
    i = np.arange(1)
    env.task.wp_index[:] = env._nlast[i, env.task.active]                # on the goal's waypoint ...
    root = env._read()["root_pos"][0, :2]
    env._paths[0, 0, env.task.wp_index[0]] = root + [0.3, 0.0]            # ... 0.3 m away: inside the stop radius
    env.pickup.frame[:] = table.frames - 1                                # carrying, held, toward a floor goal
    env.pickup.to_floor[:], env.pickup.at_goal[:], env.pickup.arrived[:] = True, False, False
    env._gait_w[:] = 0.0
    env._advance_gait(env._read())
    assert bool(env._gait_w[0] > 0.0) is stop_at_landing                    # walks on (the landing is not there yet)
    env.pickup.at_goal[:] = True                                         # the landing is on the goal: stop
    env._gait_w[:] = 0.5
    env._advance_gait(env._read())
    assert env._gait_w[0] < 0.5


def test_with_observe_the_policy_sees_the_pickups_progress_direction_and_carry():
    plain, _, _ = _at_the_box(0.5)
    env, table, _ = _at_the_box(0.5, observe=True)
    width = plain.get_observations()["policy"].shape[1]
    assert env.obs_layout[-1] == ("pickup", PK.OBS_DIM) and env.obs_layout[:-1] == plain.obs_layout
    last = table.frames - 1
    for _ in range(table.frames):
        obs, _, _, _ = env.step(torch.zeros(1, H.NUM_HINGES))
        frame = env.pickup.frame[0]
        seen = obs["policy"][0, width:]
        assert obs["policy"].shape[1] == width + PK.OBS_DIM and torch.equal(obs["critic"][0, width:width + PK.OBS_DIM], seen)
        if frame < last:                                            # picking up: progress and direction +1
            assert torch.allclose(seen, torch.tensor([float(frame) / last, 1.0, 0.0]))
    assert env._held[0] and torch.allclose(seen, torch.tensor([1.0, 0.0, 1.0]))   # carrying


def test_an_exact_resume_carries_the_pickup_state():
    env, table, _ = _at_the_box(0.5)
    for _ in range(30):
        env.step(torch.zeros(1, H.NUM_HINGES))
    saved = env.state_dict()
    other, _, _ = _at_the_box(0.5, seed=5)
    other.load_state_dict(saved)
    assert other.pickup.frame[0] == env.pickup.frame[0] > 0
    for _ in range(20):
        o1, _, _, _ = env.step(torch.zeros(1, H.NUM_HINGES))
        o2, _, _, _ = other.step(torch.zeros(1, H.NUM_HINGES))
        assert torch.equal(o1["critic"], o2["critic"]) and other.pickup.frame[0] == env.pickup.frame[0]


def test_with_balance_the_rise_leans_back_about_the_ankles_where_its_centre_of_mass_runs_ahead():
    """sim.pickup.balance: the heaviest grid box's rise carries the centre of mass, box included,
    0.145 m ahead of the ankles (the soles end at 0.134); leaning back about both ankles keeps it
    within 0.12 m and over the heels. A light box that stays over the feet gets no lean, nothing
    leans before the hands hold the box, and no other hinge moves."""
    from lucid_cli.motion.procedural import BOX_DENSITY, pickup_clip

    off, on = PK.pickup_table(DT), PK.pickup_table(DT, 0.07)
    tilt = on.hinges - off.hinges
    ankles = PK.ANKLES_Y
    others = np.setdiff1d(np.arange(H.NUM_HINGES), ankles)
    assert np.all(tilt[..., others] == 0.0) and np.allclose(tilt[..., ankles[0]], tilt[..., ankles[1]])
    heavy = int(np.nonzero((off.sizes == [0.5, 0.5]).all(axis=1))[0][0])
    light = int(np.nonzero((off.sizes == [0.2, 0.4]).all(axis=1))[0][0])  # 1.6 kg, its rise within 0.07 m
    assert np.all(tilt[light] == 0.0)
    assert np.all(tilt[:, :int(off.contact[heavy]), ankles] < 1e-3)
    clip, mass = pickup_clip(1.0 / DT, (0.5, 0.5, 0.5)), BOX_DENSITY * 0.5 ** 3
    before = PK.com_ahead(clip, mass)[0]
    after = PK.com_ahead(clip, mass, tilt[heavy, :, ankles[0]])[0]
    assert before.max() > 0.12 and after.max() < min(0.12, before.max() - 0.025) and after.min() > -0.04


def test_a_tall_boxs_crouch_keeps_its_centre_of_mass_ahead_of_the_ankles():
    """Bent knees cannot step back: the crouch that reaches a tall box (0.4 x 0.5 m) holds its
    centre of mass, without the box and with it, at least 4 cm ahead of the ankles
    (procedural.CROUCH_X). Crouches 2 cm inside the heel let 38 of 87 tall boxes' lifts fall;
    at 3 cm (0.027 m here) the shipped controller placed a fifth fewer boxes than at 4."""
    from lucid_cli.motion.procedural import BOX_DENSITY, pickup_clip

    clip = pickup_clip(1.0 / DT, (0.4, 0.4, 0.5))
    held = int(np.argmax(clip.held))
    bare, loaded = PK.com_ahead(clip, 0.0)[0], PK.com_ahead(clip, BOX_DENSITY * 0.4 * 0.4 * 0.5)[0]
    assert bare[held - 1] > 0.033 and loaded[held] > 0.033  # (the ankles lie a few mm off the stance origin)
