"""A pickup prior for the LLC: at its box, the reference becomes the fetch clip's crouch, grasp and lift.

With `sim.pickup.enabled` (on top of the gait prior, whose action is already a residual on a
reference), an env whose humanoid stands in front of its active box, not holding it, starts a
pickup: for the next `frames` control steps the PD reference of every hinge is the procedural
pick-up (motion/procedural.py `pickup_clip`: crouch 1.3 s, press the hands on the side faces,
lift to the carry posture) for the grid box nearest the real one, played at the control rate;
the policy's action stays a residual on it, scaled by `sim.pickup.residual` while a pick-up plays
(the whole residual held the crouch back: docs/BENCHMARKS.md), by `sim.pickup.setdown_residual`
while one plays backward (a set-down, or a lift turned back; the crouch played backward topples
the humanoid without the policy's help) and by `sim.pickup.carry_residual` while the box is
carried. A pickup that ends with the box in the grip
assist's hold keeps the carry posture as the reference, its legs moved by the gait prior's stride,
until the grip lets go; one that ends without a hold returns to the stand and may start again
(with `sim.pickup.reverse_ungripped`, one whose lift comes ungripped turns back there). With
`sim.pickup.observe` the policy also sees where the reference is (`PickupState.observation`:
OBS_DIM fields after the gait's); off, only its pose shows it.
Carrying, once stopped where the box would land on its goal (a floor goal), the pick-up plays
backward: the set-down, which lowers the box onto the floor, lets go and stands up. With
`sim.pickup.let_go` the grip assist lets go where the reference's hands leave the box (without it
a hand still within the grip's `release` of a face lifted the box again as the humanoid stood up).
With `sim.pickup.balance` the reference's ankles lean the body back wherever its centre of mass,
box included, would run too far ahead of them (the rise of a heavy box reached the soles' edge).

Why: measured on this machine (docs/BENCHMARKS.md, "Pickup prior"): 19.8M samples of the gait-prior
LLC never brought its hands below 0.8 m at a box whose centre was at 0.17 m, and from the clips'
own contact states it lifted 0% (44% fell), while the clip's hinge targets played open loop from
the same states lifted 82%. The same kinematic-reference-plus-residual design as the gait prior
(DReCon, Bergamin et al. 2019), extended from the legs' stride to the fetch skill. A deviation
from the paper: docs/DEVIATIONS.md.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from lucid_cli.arrays import device, namespace

from lucid_cli.sim import gait as G
from lucid_cli.sim import humanoid as H
from lucid_cli.sim import rewards as R

# the reference grid: box width (across the hands) x height, m; a real box takes the nearest
GRID = np.array([0.2, 0.3, 0.4, 0.5])
IDLE = -1  # frame of an env with no pickup under way
MATCH_TOL = 0.3  # rad, mean |hinge error| within which a start pose continues a pickup frame
OBS_DIM = 3  # progress through the clip, its direction (+1 picking up, -1 setting down), carrying


@dataclass(frozen=True)
class PickupParams:
    """`sim.pickup` (configs/base.yaml holds the values and their meaning)."""

    enabled: bool
    margin: float    # m
    lateral: float   # m
    observe: bool
    residual: float  # scale of the policy's residual while a pick-up plays (1 = whole)
    setdown_residual: float  # the same while a pick-up plays backward: a set-down, or a lift turned back
    carry_residual: float  # the same while the box is carried (the pick-up ended in the grip)
    reverse_ungripped: bool  # a pick-up whose lift comes with the box not gripped plays back to the stand
    let_go: bool  # a set-down's grip lets go once its reference's hands leave the box (the contact frame)
    release_raised: bool  # a box carried over its raised goal (on furniture) is let go there
    stop_at_landing: bool  # carrying to a floor goal, the stride stops where the set-down lands the box
    balance: float  # m: the reference leans back about the ankles where its centre of mass would lie farther ahead (0 = off)


@dataclass(frozen=True)
class PickupTable:
    """References for every grid box: hinge targets per frame and the stance they start from."""

    hinges: np.ndarray   # (K, F, 28) radians, frame f at f control steps into the pickup
    ahead: np.ndarray    # (K, F) m, how far the box centre lies ahead of the root at each frame
    land: np.ndarray     # (K,) m, how far ahead of the root in the carry posture a set-down lands the box
    contact: np.ndarray  # (K,) the frame whose hands reach the side faces (the clip's first held frame)
    lift: np.ndarray     # (K,) the first frame whose box has left the floor
    sizes: np.ndarray    # (K, 2) width, height of each grid box

    @property
    def frames(self) -> int:
        return self.hinges.shape[1]

    def on(self, like, index_like) -> "PickupTable":
        """This table in the env's arrays: floats as `like`, frame and box indices as `index_like`."""
        xp = namespace(like)
        put = functools.partial(xp.asarray, device=device(like))
        return replace(self, hinges=put(self.hinges, dtype=like.dtype), ahead=put(self.ahead, dtype=like.dtype),
                       land=put(self.land, dtype=like.dtype), contact=put(self.contact, dtype=index_like.dtype),
                       lift=put(self.lift, dtype=index_like.dtype), sizes=put(self.sizes, dtype=like.dtype))

    @property
    def stance(self) -> np.ndarray:
        """(K,) m, the box ahead of the root where a pickup starts."""
        return self.ahead[:, 0]

    def index(self, width: np.ndarray, height: np.ndarray) -> np.ndarray:
        """(n,) the grid box nearest each (width, height)."""
        d = (self.sizes[None, :, 0] - width[:, None]) ** 2 + (self.sizes[None, :, 1] - height[:, None]) ** 2
        return namespace(d).argmin(d, axis=1)


ANKLES_Y = [H.HINGE_NAMES.index(f"{side}_ankle_y") for side in ("right", "left")]
SMOOTH = 15  # control steps (0.5 s at 30 Hz) over which the lean of `balance` comes and goes


def com_ahead(clip, mass: float, ankle_tilt: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(F,) each, for a pick-up clip: the kinematic centre of mass, the box's `mass` included from
    the frame its hands hold it, ahead of the ankles along the soles, and its height above them (m).
    With `ankle_tilt` ((F,) rad added to both ankle_y hinges) the soles turn with it, as a body
    leaning back about its planted feet would."""
    import mujoco

    from lucid_cli.motion.procedural import skeleton

    model = skeleton().model
    data, body_mass = mujoco.MjData(model), float(model.body_mass.sum())
    feet = [model.body(f"{side}_foot").id for side in ("right", "left")]
    first_held = int(np.argmax(clip.held))
    ahead, height = np.zeros(len(clip.qpos)), np.zeros(len(clip.qpos))
    for f, q in enumerate(clip.qpos):
        data.qpos[:] = q
        if ankle_tilt is not None:
            data.qpos[7 + np.array(ANKLES_Y)] += ankle_tilt[f]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        box = mass if f >= first_held else 0.0
        com = (body_mass * data.subtree_com[1] + box * clip.box_pos[f, :3]) / (body_mass + box)
        axes = data.xmat[feet].reshape(-1, 3, 3).mean(axis=0)   # columns: the soles' forward, left, up
        rel = com - data.xpos[feet].mean(axis=0)
        ahead[f], height[f] = rel @ axes[:, 0], rel @ axes[:, 2]
    return ahead, height


def lean_back(ahead: np.ndarray, height: np.ndarray, limit: float) -> np.ndarray:
    """(F,) rad of ankle tilt that brings a centre of mass `ahead` of the ankles (at `height` above
    them) back toward `limit`: the tilt needed, held for SMOOTH steps after it is last needed and
    eased in over SMOOTH steps, never ahead of the need (leaning back before the hands take the
    box's weight would tip the crouch over its heels; the weight arrives within a frame, which
    would be a step in the ankles' targets)."""
    need = np.maximum(ahead - limit, 0.0) / np.maximum(height, 0.3)
    past = np.lib.stride_tricks.sliding_window_view(np.pad(need, (SMOOTH, 0)), SMOOTH + 1)
    held = past.max(axis=1)                              # the tilt of the last SMOOTH steps
    return np.convolve(np.pad(held, (SMOOTH - 1, 0)), np.ones(SMOOTH) / SMOOTH, mode="valid")


@functools.cache
def pickup_table(control_dt: float, balance: float = 0.0) -> PickupTable:
    """The pick-up reference of each grid box, sampled every control_dt s (built once per process).
    With `balance` > 0 (m) its ankles lean the body back wherever the clip's centre of mass, box
    included, would lie farther than that ahead of the ankles (`lean_back`)."""
    from lucid_cli.motion.procedural import BOX_DENSITY, pickup_clip  # the IK builder is heavy: only when used

    hinges, ahead, land, contact, lift, sizes = [], [], [], [], [], []
    for w in GRID:
        for h in GRID:
            clip = pickup_clip(1.0 / control_dt, (float(w), float(w), float(h)))
            q = clip.qpos[:, 7:].copy()
            if balance > 0:
                q[:, ANKLES_Y] += lean_back(*com_ahead(clip, BOX_DENSITY * w * w * h), balance)[:, None]
            hinges.append(q)
            ahead.append(clip.box_pos[:, 0] - clip.qpos[:, 0])
            land.append(float(clip.box_pos[0, 0] - clip.qpos[-1, 0]))
            contact.append(int(np.argmax(clip.held)))
            lift.append(int(np.argmax(clip.box_pos[:, 2] > clip.box_pos[0, 2] + 1e-3)))
            sizes.append((w, h))
    return PickupTable(np.stack(hinges), np.stack(ahead), np.array(land), np.array(contact), np.array(lift), np.array(sizes))


def grasp_width(yaw: np.ndarray, box_mat: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(n,) the box's extent across the root's left-right: the side its hands close on (the
    faces the grasp reward picks, rewards.across_axis)."""
    xp = namespace(yaw)
    k, _ = R.across_axis(xp.stack([xp.cos(yaw), xp.sin(yaw)], axis=-1), box_mat)
    return 2.0 * half[xp.arange(yaw.shape[0], device=device(yaw)), k]


def in_front(ahead: np.ndarray, stance: np.ndarray, p: PickupParams) -> np.ndarray:
    """(n,) bool: the box is ahead (BoxView.ahead) closer than `stance` + margin and at
    most `lateral` to the side: where a pickup may start once the humanoid has stopped."""
    return (ahead[:, 0] > 0.0) & (ahead[:, 0] < stance + p.margin) & (namespace(ahead).abs(ahead[:, 1]) < p.lateral)


def advance(frame: np.ndarray, direction: np.ndarray, table: PickupTable, arrived: np.ndarray, at_goal: np.ndarray,
            still: np.ndarray, held: np.ndarray, lift_at: np.ndarray | None = None,
            still_down: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each env's next (frame, direction). Under way, one frame along the direction: a pick-up
    (+1) that has ended stays on its last frame (the carry) while the box is held and goes idle
    when it is not; a set-down (-1) plays the pick-up backward and goes idle past frame 0. An idle
    env picks up once it has `arrived` (in_front, the box neither held nor lifted) and stands
    `still` (the gait prior blended out); a carrying one sets down once `at_goal` and still
    (`still_down`, where given: the stride need not have blended out).
    With `lift_at` ((n,) each env's lift frame), a pick-up that reaches it with the box not held
    turns back the same way: rising into the carry posture, which leans back to balance the box,
    with empty hands topples the humanoid backward (the falls measured in docs/BENCHMARKS.md)."""
    xp = namespace(frame)
    last = table.frames - 1
    busy = frame != IDLE
    carrying = busy & (frame >= last) & (direction > 0)
    if lift_at is not None:
        direction = xp.where(busy & (direction > 0) & ~carrying & (frame + 1 >= lift_at) & ~held, -1, direction)
    nxt = xp.where(busy, xp.clip(frame + direction, IDLE, last), IDLE)
    nxt = xp.where(carrying & ~held, IDLE, nxt)
    pick = ~busy & arrived & still & ~held
    down = carrying & held & at_goal & (still if still_down is None else still_down)
    nxt = xp.where(pick, 0, xp.where(down, last - 1, nxt))
    return nxt, xp.where(pick, 1, xp.where(down, -1, direction))


def reference(gait_ref: np.ndarray, frame: np.ndarray, ref: np.ndarray, table: PickupTable, stand: np.ndarray) -> np.ndarray:
    """(n, 28) PD reference: the pickup frame for every hinge while one is under way; once it has
    ended, the carry posture, whose legs the gait's stride moves as it moves the stand pose's
    (`stand`, the gait's; the carry leans back over its legs to balance the box); else the gait's."""
    xp = namespace(gait_ref)
    out = xp.asarray(gait_ref, copy=True)
    last = table.frames - 1
    picking = (frame != IDLE) & (frame < last)
    carrying = frame >= last
    if bool(xp.any(picking)):
        out[picking] = table.hinges[ref[picking], frame[picking]]
    if bool(xp.any(carrying)):
        carry = table.hinges[ref[carrying], last]
        legs = G.LEG_SLICE
        carry[:, legs] += gait_ref[carrying][:, legs] - stand[legs]
        out[carrying] = carry
    return out


def frame_of(hinges: np.ndarray, ahead: np.ndarray, ref: np.ndarray, table: PickupTable, p: PickupParams) -> np.ndarray:
    """(k,) the pickup frame nearest each pose (mean |hinge error| within MATCH_TOL rad) whose
    box lies where that frame has it (ahead within margin, laterally within `lateral`), else
    IDLE: a reference-state start in the middle of a clip's pick-up goes on from there."""
    xp = namespace(hinges)
    err = xp.mean(xp.abs(table.hinges[ref] - hinges[:, None]), axis=-1)   # (k, F)
    placed = (xp.abs(table.ahead[ref] - ahead[:, :1]) < p.margin) & (xp.abs(ahead[:, 1:]) < p.lateral)
    err = xp.where(placed, err, float("inf"))
    best = xp.argmin(err, axis=1)
    return xp.where(err[xp.arange(best.shape[0], device=device(best)), best] < MATCH_TOL, best, IDLE)


@dataclass
class PickupState:
    """Each env's place in the pickup prior, moved on by `step` once per control step. The env
    gives it the box as the humanoid sees it (`BoxView`); the rules are the functions above."""

    table: PickupTable
    params: PickupParams
    frame: np.ndarray      # (n,) frame under way, IDLE = none
    direction: np.ndarray  # (n,) +1 picking up (or carrying), -1 setting down
    ref: np.ndarray        # (n,) reference (grid box) index
    arrived: np.ndarray    # (n,) in front of its box, which is neither held nor lifted
    at_goal: np.ndarray    # (n,) carrying, standing where a set-down lands the box on its floor goal
    over_raised: np.ndarray  # (n,) carrying, the box over its raised goal (release_raised)
    to_floor: np.ndarray     # (n,) carrying with the box held toward a floor goal (where a set-down can land it)
    dropping: np.ndarray     # (n,) ... and standing still there: the grip lets go this step
    released: np.ndarray     # (n,) let go over its raised goal: not gripped again before the next pick-up

    @classmethod
    def idle(cls, n: int, params: PickupParams, control_dt: float, like=None) -> "PickupState":
        """Every env idle; NumPy arrays, or arrays of `like`'s namespace and device (float dtype: like's)."""
        table = pickup_table(control_dt, params.balance)
        if like is None:
            xp, dev = np, None
        else:
            xp, dev = namespace(like), device(like)
            table = table.on(like, xp.zeros(1, dtype=xp.int64, device=dev))
        i64, flag = dict(dtype=xp.int64, device=dev), dict(dtype=xp.bool, device=dev)
        return cls(table, params, xp.full(n, IDLE, **i64), xp.ones(n, **i64), xp.zeros(n, **i64),
                   *(xp.zeros(n, **flag) for _ in range(6)))

    @property
    def under_way(self) -> np.ndarray:
        """(n,) bool: a pick-up or set-down is playing."""
        return (self.frame != IDLE) & (self.frame < self.table.frames - 1)

    @property
    def backward(self) -> np.ndarray:
        """(n,) bool: a pick-up is playing backward (a set-down, or a lift turned back ungripped)."""
        return self.under_way & (self.direction < 0)

    @property
    def carrying(self) -> np.ndarray:
        """(n,) bool: a pick-up has ended with the box held (its last frame, the carry)."""
        return self.frame >= self.table.frames - 1

    @property
    def letting_go(self) -> np.ndarray:
        """(n,) bool: where the grip assist lets go and does not grip again: with `let_go`, a
        set-down played back past the contact frame, where the reference's hands open; with
        `release_raised`, a box carried over its raised goal once the humanoid stands still, and
        from then until the next pick-up starts."""
        set_down = self.backward & (self.frame <= self.table.contact[self.ref]) & self.params.let_go
        return set_down | self.dropping | self.released

    @property
    def standing(self) -> np.ndarray:
        """(n,) bool: where the gait prior should blend out: arrived at the box or, carrying, at its
        goal or over its raised goal, or a pick-up or set-down under way."""
        return self.arrived | (self.carrying & self.at_goal) | self.over_raised | self.under_way

    def reference(self, gait_ref: np.ndarray, stand: np.ndarray) -> np.ndarray:
        return reference(gait_ref, self.frame, self.ref, self.table, stand)

    def observation(self) -> np.ndarray:
        """(n, OBS_DIM) float32: the frame as a share of the clip (0 idle, 1 carrying), the
        direction while a pick-up or set-down plays (+1 / -1, else 0), and 1 while carrying. The
        residual sees when the reference will crouch, rise or lower, not only its own pose."""
        xp = namespace(self.frame)
        busy = self.under_way
        progress = xp.where(self.frame == IDLE, 0.0, self.frame / (self.table.frames - 1))
        fields = (progress, xp.where(busy, self.direction, 0), self.carrying)
        return xp.stack([xp.astype(f, xp.float32) for f in fields], axis=1)

    def step(self, box: "BoxView", held: np.ndarray, still: np.ndarray) -> None:
        """One control step: an idle env's reference follows its box; then `advance`."""
        idle = self.frame == IDLE
        self.ref[idle] = self.table.index(box.width, box.height)[idle]
        land = box.root_xy + self.table.land[self.ref][:, None] * box.heading
        if self.params.stop_at_landing:  # from the held box: a looser grip holds it off the reference's hands
            ahead = self.table.land[self.ref] - self.table.ahead[self.ref, self.table.frames - 1]
            land = namespace(land).where(self.carrying[:, None], box.pos[:, :2] + ahead[:, None] * box.heading, land)
        self.arrived = in_front(box.ahead, self.table.stance[self.ref], self.params) & ~box.lifted & ~held
        xp = namespace(land)
        self.at_goal = box.floor_goal & ~box.placed & (xp.linalg.vector_norm(land - box.goal_xy, axis=-1) < self.params.margin)
        # a raised goal has no set-down reference (the pick-up lowers a box to the floor): over it, let go
        self.over_raised = self.carrying & held & ~box.floor_goal & ~box.placed & (box.pos[:, 2] > box.goal_z) & \
            (xp.linalg.vector_norm(box.pos[:, :2] - box.goal_xy, axis=-1) < self.params.margin) & self.params.release_raised
        self.dropping = self.over_raised & still
        self.to_floor = self.carrying & held & box.floor_goal & ~box.placed
        lift_at = self.table.lift[self.ref] if self.params.reverse_ungripped else None
        # stopping at the landing, the set-down starts on it: a stride blending out drifts off it
        still_down = still | self.params.stop_at_landing
        was_idle = self.frame == IDLE
        self.frame, self.direction = advance(self.frame, self.direction, self.table, self.arrived, self.at_goal, still, held,
                                             lift_at, still_down)
        # the box dropped onto its raised goal lies between the hands: held off until a new pick-up
        self.released = (self.released | self.dropping) & ~(was_idle & (self.frame == 0))

    def reset(self, ids: np.ndarray, box: "BoxView", hinges: np.ndarray) -> None:
        """Reset envs start idle, except a reference-state start inside a pick-up, which goes on
        from the nearest frame, and one with its box already up, which starts carrying."""
        ref = self.table.index(box.width, box.height)
        self.ref[ids] = ref
        frame = frame_of(hinges, box.ahead, ref, self.table, self.params)
        self.frame[ids] = namespace(frame).where(box.lifted, self.table.frames - 1, frame)
        self.direction[ids] = 1
        for flag in (self.arrived, self.at_goal, self.over_raised, self.to_floor, self.dropping, self.released):
            flag[ids] = False  # read before the next step recomputes them (the grip reads letting_go first)


@dataclass(frozen=True)
class BoxView:
    """The active box as the pickup prior reads it, one row per env (world frame, metres)."""

    width: np.ndarray       # (n,) its extent across the humanoid (grasp_width)
    height: np.ndarray      # (n,)
    ahead: np.ndarray       # (n, 2) its centre ahead of (x) and left of (y) the root, heading frame
    lifted: np.ndarray      # (n,) bool: above its resting height by the lift threshold
    root_xy: np.ndarray     # (n, 2)
    heading: np.ndarray     # (n, 2) unit vector the root faces
    goal_xy: np.ndarray     # (n, 2)
    floor_goal: np.ndarray  # (n,) bool: its goal rests on the floor
    pos: np.ndarray         # (n, 3) its centre
    goal_z: np.ndarray      # (n,) its goal's centre height
    placed: np.ndarray      # (n,) bool
