"""Procedural reference clips for the five skills, the library's embedded default.

No free mocap holds a box pick-up or carry (reference/humanoid.md), so these are synthesized:
a footstep planner drives the feet (stance feet stay planted, swing feet arc over the floor),
the pelvis follows the path with sway and bob kept inside the legs' reach, and analytic limb IK
on the MJCF (motion.skeleton) puts feet on their footprints and both hands on opposite faces
of the box. Crouch and placement postures come from a small search over pelvis height, pelvis
pitch and trunk bend that keeps every joint in range, the centre of mass over the feet and the
trunk clear of the box. The box moves only while both hands hold it.

Frames: the stance frame of a posture has x forward along the heading, z up, origin between
the ankles on the floor. Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lucid_cli.errors import ConfigError
from lucid_cli.motion.clip import Clip, slerp
from lucid_cli.motion.skeleton import Skeleton, rot_x, rot_xyz, rot_y, rot_z, skeleton
from lucid_cli.sim.kinematics import mat_to_quat, quat_to_mat

STAND_Z = 0.86  # m; standing pelvis height with softly bent knees
BOX_DENSITY = 100.0  # kg/m^3 of the movable boxes (sim.box_density, TokenHSI)
# Footprints sit right under the hips: with the legs in the pelvis's sagittal plane a deep
# crouch passes hip flexion 90 deg (the x-y-z gimbal point) without the x and z hinges spinning.
FOOT_HALF_WIDTH = 0.0849  # m; = the hip joints' lateral offset in the MJCF
KNEE_MIN = 0.25  # rad; the least knee bend the gait allows (keeps the leg off full extension)
CONTACT_IN = 0.06  # m; how far outside a box face the hands wait before they press on


def minjerk(u):
    u = np.clip(u, 0.0, 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u ** 2)


def _gauss_smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return x
    r = int(np.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.pad(x, [(r, r)] + [(0, 0)] * (x.ndim - 1), mode="edge")
    return np.apply_along_axis(lambda v: np.convolve(v, k, mode="valid"), 0, pad)


# Natural variance (rad, std) of the channels the script leaves flat: pelvis roll, abdomen x
# and z, neck x and z. Without it any physical motion there reads as fake to the discriminator
# (measured: these had exactly zero variance and the policy's windows were told apart at once).
WOBBLE_STD = np.array([0.025, 0.03, 0.04, 0.03, 0.05])
WOBBLE_SECONDS = 0.25  # smoothing time scale: slow postural sway, not tremor


def natural_wobble(frames: int, fps: float, seed: int) -> np.ndarray:
    """(frames, 5) smooth random angles, WOBBLE_STD each: a clip's own idle and gait sway."""
    rng = np.random.default_rng(seed)
    x = _gauss_smooth(rng.standard_normal((frames + 60, 5)), WOBBLE_SECONDS * fps)[30:30 + frames]
    return (x - x.mean(axis=0)) / np.maximum(x.std(axis=0), 1e-9) * WOBBLE_STD


def _min_filter(x: np.ndarray, r: int) -> np.ndarray:
    pad = np.pad(x, (r, r), mode="edge")
    return np.min(np.stack([pad[i:i + len(x)] for i in range(2 * r + 1)]), axis=0)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------------------------------
# Per-frame channels, filled phase by phase
# ---------------------------------------------------------------------------------------
@dataclass
class Channels:
    """Everything a frame needs before IK. Lists grow by one entry per frame."""

    root_xy: list = field(default_factory=list)
    heading: list = field(default_factory=list)
    root_z: list = field(default_factory=list)
    pelvis_pitch: list = field(default_factory=list)
    abdomen: list = field(default_factory=list)  # (3,)
    feet: list = field(default_factory=list)  # (2, 4): x, y, z of the foot origin, yaw; right, left
    arm_swing: list = field(default_factory=list)  # (2,) shoulder_y swing angles, right, left
    hands: list = field(default_factory=list)  # (2, 3) IK targets (world) or NaN
    hand_weight: list = field(default_factory=list)  # 0 = free arms, 1 = hands on the targets
    box: list = field(default_factory=list)  # (7,) pos + wxyz or None
    held: list = field(default_factory=list)

    def __len__(self):
        return len(self.root_xy)


@dataclass
class _Path:
    """A walk's pelvis path sampled per frame, before the sway: positions, headings, speeds."""

    xy: np.ndarray        # (F, 2)
    psi: np.ndarray       # (F,)
    speed: np.ndarray     # (F,) m/s along the path
    step_time: float      # s per step at this speed


def _turn_path(xy0, psi0, turn: float, fps: float) -> _Path:
    """Turning on the spot by `turn` rad at up to 45 deg/s, min-jerk."""
    T = max(1.0, abs(turn) / np.radians(45))
    n = int(round(T * fps))
    u = minjerk(np.arange(n + 1) / n)
    return _Path(np.repeat(xy0[None], n + 1, axis=0), psi0 + turn * u, np.zeros(n + 1), 0.6)


def _arc_path(xy0, psi0, legs, speed: float, backward: bool, fps: float) -> _Path:
    """Arcs [(distance, turn), ...] from rest to rest: min-jerk ramps to `speed` and back, the
    heading turning linearly in arc length within each leg."""
    dt = 1.0 / fps
    total = sum(d for d, _ in legs)
    ramp = min(1.0, total / max(speed, 1e-6))  # s to reach full speed
    cruise = max(0.0, (total - speed * ramp) / speed)
    T = 2 * ramp + cruise
    n = int(np.ceil(T * fps))
    t = np.arange(n + 1) * dt
    v = speed * np.minimum(1.0, np.minimum(minjerk(t / ramp) if ramp > 0 else 1.0,
                                            minjerk((T - t) / ramp) if ramp > 0 else 1.0))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    s *= total / max(s[-1], 1e-9)
    bounds = np.cumsum([0.0] + [d for d, _ in legs])
    turns = np.cumsum([0.0] + [a for _, a in legs])

    def psi_of(sv):
        k = np.clip(np.searchsorted(bounds, sv, side="right") - 1, 0, len(legs) - 1)
        frac = (sv - bounds[k]) / np.maximum(bounds[k + 1] - bounds[k], 1e-9)
        return psi0 + turns[k] + frac * (turns[k + 1] - turns[k])

    fine = np.linspace(0, total, 2000)
    dirs = psi_of(fine) + (np.pi if backward else 0.0)
    ds = np.diff(fine, prepend=0.0)
    fx = xy0[0] + np.cumsum(np.cos(dirs) * ds)
    fy = xy0[1] + np.cumsum(np.sin(dirs) * ds)
    xy = np.stack([np.interp(s, fine, fx), np.interp(s, fine, fy)], axis=1)
    return _Path(xy, psi_of(s), v, float(np.clip(0.5 - 0.15 * (speed - 1.0), 0.42, 0.62)))


def _footsteps(path: _Path, first: int, fps: float, footprint) -> list[tuple]:
    """Alternating steps (side, t_liftoff, t_touchdown, target (4,)) at a fixed cadence, `first`
    foot first, until both feet rest at the path's end; each lands beside the pelvis's position
    at its mid-stance. `footprint(xy, psi, side)` places a foot."""
    swing = 0.8 * path.step_time  # single support; each foot stands for 2 steps - swing
    t_end = (len(path.xy) - 1) * (1.0 / fps)
    steps, done, i = [], [False, False], 0
    while not all(done) and i < 200:
        side = first if i % 2 == 0 else 1 - first
        t_td = 0.1 + swing + i * path.step_time
        t_ref = min(t_td + path.step_time - 0.5 * swing, t_end)  # the pelvis passes over at mid-stance
        k = int(round(t_ref * fps))
        steps.append((side, t_td - swing, t_td, footprint(path.xy[k], path.psi[k], side)))
        done[side] = t_ref >= t_end
        i += 1
    return steps


def _padded(path: _Path, steps: list[tuple], fps: float) -> _Path:
    """The path held at its end until the last foot has landed (plus 0.15 s)."""
    n_path = len(path.xy) - 1
    t_last = max(st[2] for st in steps) + 0.15
    pad = max(n_path, int(np.ceil(t_last * fps))) - n_path
    return _Path(np.concatenate([path.xy, np.repeat(path.xy[-1:], pad, axis=0)]),
                 np.concatenate([path.psi, np.repeat(path.psi[-1:], pad)]),
                 np.concatenate([path.speed, np.zeros(pad)]), path.step_time)


def _foot_tracks(feet0: np.ndarray, steps: list[tuple], F: int, swing: float, lift: float,
                 sole: float, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame feet (F, 2, 4) from their rest poses `feet0` through the steps, and which foot
    swings (F, 2): each swing lifts first, travels min-jerk, sets down; apex `lift` m."""
    times = np.arange(F) * (1.0 / fps)
    feet = np.repeat(feet0[None], F, axis=0).copy()
    swinging = np.zeros((F, 2))
    for side, t_lo, t_td, target in steps:
        start = feet[int(np.clip(np.floor(t_lo * fps), 0, F - 1)), side].copy()
        for f in range(F):
            tau = (times[f] - t_lo) / swing
            if tau <= 0:
                continue
            if tau >= 1:
                feet[f, side] = target
                continue
            h = minjerk((tau - 0.12) / 0.76)  # lift first, then travel, then set down
            feet[f, side, :2] = start[:2] + h * (target[:2] - start[:2])
            feet[f, side, 3] = start[3] + h * _wrap(target[3] - start[3])
            feet[f, side, 2] = sole + lift * 16 * tau ** 2 * (1 - tau) ** 2
            swinging[f, side] = 1.0
    return feet, swinging


def _pelvis_track(sk: Skeleton, path: _Path, feet: np.ndarray, swinging: np.ndarray,
                  fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis xy (F, 2) and height (F,): sway toward the support foot, bob down while stepping,
    the height capped so each hip stays within its leg's reach of its foot, then smoothed."""
    support = _gauss_smooth(swinging[:, 1] - swinging[:, 0], 0.08 * fps)  # +1: right foot carries
    mid = 0.5 * (feet[:, 0, :2] + feet[:, 1, :2])
    sup_pt = mid + 0.5 * support[:, None] * (feet[:, 0, :2] - feet[:, 1, :2])
    lat = np.stack([-np.sin(path.psi), np.cos(path.psi)], axis=1)
    sway = 0.35 * np.sum((sup_pt - path.xy) * lat, axis=1)
    root_xy = path.xy + sway[:, None] * lat
    activity = _gauss_smooth(np.any(swinging > 0, axis=1).astype(float), 0.1 * fps)
    z_nom = STAND_Z + 0.012 * np.abs(support) - 0.02 * activity
    leg = sk.legs["right"]
    d_max = np.sqrt(leg.upper ** 2 + leg.lower ** 2 + 2 * leg.upper * leg.lower * np.cos(KNEE_MIN))
    cap = np.full(len(feet), np.inf)
    for side, name in ((0, "right"), (1, "left")):
        hip = root_xy + sk.legs[name].offset[1] * lat
        h2 = np.sum((hip - feet[:, side, :2]) ** 2, axis=1)
        cap = np.minimum(cap, feet[:, side, 2] + np.sqrt(np.maximum(d_max ** 2 - h2, 0.0)))
    z = np.minimum(z_nom, cap)
    r = int(np.ceil(3 * 0.07 * fps))
    return root_xy, _gauss_smooth(_min_filter(z, r), 0.07 * fps)


def _arm_swing(feet: np.ndarray, root_xy: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Shoulder swing (F, 2): a foot ahead of the pelvis brings the same-side arm back."""
    fwd = np.stack([np.cos(psi), np.sin(psi)], axis=1)
    arm = np.stack([0.9 * np.sum((feet[:, s, :2] - root_xy) * fwd, axis=1) for s in (0, 1)], axis=1)
    return np.clip(arm, -0.45, 0.45)


class Script:
    """Builds one clip phase by phase; every phase starts where the previous one ended."""

    def __init__(self, fps: float, xy=(0.0, 0.0), heading=0.0, box=None, box_size=None, held=False,
                 sk: Skeleton | None = None):
        self.sk = sk or skeleton()
        self.fps = float(fps)
        self.ch = Channels()
        self.xy = np.array(xy, dtype=np.float64)
        self.psi = float(heading)
        self.feet = np.stack([self._footprint(self.xy, self.psi, s) for s in (0, 1)])
        self.box = None if box is None else np.asarray(box, dtype=np.float64)
        self.box_size = None if box_size is None else np.asarray(box_size, dtype=np.float64)
        self.held = held
        # posture in the stance frame: pelvis x, z, pelvis pitch, trunk pitch
        self.posture = np.array([0.0, STAND_Z, 0.0, 0.0])
        self.hand_w = 1.0 if held else 0.0
        self.hand_targets = np.full((2, 3), np.nan)
        self.carry_rel = None  # box pose in the torso frame while carried: (pos (3,), R (3,3))
        self.surface = None

    # -- helpers ---------------------------------------------------------------------------
    def _footprint(self, xy, psi, side):
        sign = -1.0 if side == 0 else 1.0  # right foot on the -y side
        p = xy + sign * FOOT_HALF_WIDTH * np.array([-np.sin(psi), np.cos(psi)])
        return np.array([p[0], p[1], self.sk.sole_offset, psi])

    def _stance_R(self):
        return rot_z(self.psi)

    def _stance_origin(self):
        mid = 0.5 * (self.feet[0, :2] + self.feet[1, :2])
        return np.array([mid[0], mid[1], 0.0])

    def torso_pose(self, posture, origin=None, psi=None):
        """World torso position and rotation for a posture (x, z, pelvis pitch, trunk pitch)."""
        origin = self._stance_origin() if origin is None else origin
        Rz = rot_z(self.psi if psi is None else psi)
        root = origin + Rz @ np.array([posture[0], 0.0, posture[1]])
        R_root = Rz @ rot_y(posture[2])
        return self.sk.torso_frame(root, R_root, np.array([0.0, posture[3], 0.0]))

    def contacts_world(self, box7, inset=0.0):
        """Hand targets (right, left) on the box's side faces: near the face centres, a quarter of
        the depth toward the body, slightly above the middle. `inset` < 0 waits outside."""
        size = self.box_size
        R = quat_to_mat(box7[3:])
        out = []
        for sign in (-1.0, 1.0):
            local = np.array([-0.25 * size[0], sign * (0.5 * size[1] + self.sk.hand_radius - inset), 0.15 * size[2]])
            out.append(box7[:3] + R @ local)
        return np.stack(out)

    def _push(self, root_xy, psi, z, pitch, abdomen, feet, swing, hands, hand_w, box, held):
        c = self.ch
        c.root_xy.append(np.array(root_xy, dtype=np.float64))
        c.heading.append(float(psi))
        c.root_z.append(float(z))
        c.pelvis_pitch.append(float(pitch))
        c.abdomen.append(np.array(abdomen, dtype=np.float64))
        c.feet.append(np.array(feet, dtype=np.float64))
        c.arm_swing.append(np.array(swing, dtype=np.float64))
        c.hands.append(np.array(hands, dtype=np.float64))
        c.hand_weight.append(float(hand_w))
        c.box.append(None if box is None else np.array(box, dtype=np.float64))
        c.held.append(bool(held))

    def _carried_box(self, torso_pos, torso_R):
        p, R = self.carry_rel
        return np.concatenate([torso_pos + torso_R @ p, mat_to_quat(torso_R @ R)])

    # -- phases ----------------------------------------------------------------------------
    def hold(self, seconds: float, sway: float = 0.0):
        """Stand still (feet planted); optional slow weight shift of the pelvis (m)."""
        n = max(1, int(round(seconds * self.fps)))
        origin, Rz = self._stance_origin(), self._stance_R()
        for i in range(n):
            shift = sway * np.sin(2 * np.pi * i / max(n, 1))
            x, z, pp, pa = self.posture
            root = origin + Rz @ np.array([x, shift, z])
            self._push_posture(root[:2], root[2], pp, pa)

    def _push_posture(self, root_xy, z, pp, pa):
        tp, tR = self.torso_pose(self.posture)
        if self.held:
            self.box = self._carried_box(tp, tR)
        box = self.box
        hands = self.contacts_world(box) if self.held else self.hand_targets
        self._push(root_xy, self.psi, z, pp, [0.0, pa, 0.0], self.feet, [0.0, 0.0], hands, self.hand_w, box, self.held)

    def walk(self, legs, speed: float, backward: bool = False, turn_in_place: float = 0.0):
        """Walk a path of arcs [(distance m, turn rad), ...] at `speed` m/s from rest to rest,
        or turn on the spot by `turn_in_place` rad. Feet follow planned footsteps."""
        fps = self.fps
        if turn_in_place:
            path = _turn_path(self.xy, self.psi, turn_in_place, fps)
            first, lift = (1 if turn_in_place > 0 else 0), 0.05
        else:
            path = _arc_path(self.xy, self.psi, legs, speed, backward, fps)
            first, lift = (1 if sum(a for _, a in legs) > 0 else 0), 0.07
        steps = _footsteps(path, first, fps, self._footprint)
        path = _padded(path, steps, fps)
        feet, swinging = _foot_tracks(self.feet, steps, len(path.xy), 0.8 * path.step_time, lift,
                                      self.sk.sole_offset, fps)
        root_xy, z = _pelvis_track(self.sk, path, feet, swinging, fps)
        pitch = 0.06 * np.clip(path.speed, 0, 1.5) * (-1 if backward else 1)
        arm = _arm_swing(feet, root_xy, path.psi)
        for f in range(1, len(feet)):  # frame 0 equals the previous phase's last frame
            self.psi = path.psi[f]
            self.feet = feet[f]
            if self.held:
                R_root = rot_z(path.psi[f]) @ rot_y(pitch[f])
                root = np.array([root_xy[f, 0], root_xy[f, 1], z[f]])
                tp, tR = self.sk.torso_frame(root, R_root, np.array([0.0, self.posture[3], 0.0]))
                box = self._carried_box(tp, tR)
                hands = self.contacts_world(box)
                self.box = box
            else:
                box, hands = self.box, self.hand_targets
            self._push(root_xy[f], path.psi[f], z[f], pitch[f], [0.0, self.posture[3], 0.0], feet[f], arm[f],
                       hands, self.hand_w, box, self.held)
        self.xy = path.xy[-1].copy()
        self.feet = feet[-1].copy()
        # the gait's height is back at STAND_Z once the feet rest (activity -> 0)
        self.posture = np.array([0.0, STAND_Z, 0.0, self.posture[3]])

    def move_posture(self, seconds: float, target, hands=None, hand_w=None, box_to=None, box_mode="static"):
        """Feet planted; blend the posture to `target` (x, z, pelvis pitch, trunk pitch), the
        hand targets to `hands` (world, (2, 3)) and the hand weight to `hand_w`.

        box_mode: "static" (the box stays), "carried" (fixed in the torso frame),
        "transfer" (moves from its pose to `box_to` (7,) along the torso frame, hands on it).
        """
        n = max(1, int(round(seconds * self.fps)))
        p0 = self.posture.copy()
        p1 = np.asarray(target, dtype=np.float64)
        h0 = self.hand_targets.copy()
        w0 = self.hand_w
        w1 = w0 if hand_w is None else hand_w
        origin, Rz = self._stance_origin(), self._stance_R()
        if box_mode == "transfer":
            tp0, tR0 = self.torso_pose(p0)
            tp1, tR1 = self.torso_pose(p1)
            rel0 = tR0.T @ (self.box[:3] - tp0)
            rel1 = tR1.T @ (box_to[:3] - tp1)
            q_from, q_to = self.box[3:].copy(), box_to[3:]
        for i in range(1, n + 1):
            u = float(minjerk(i / n))
            post = p0 + u * (p1 - p0)
            self.posture = post
            self.hand_w = w0 + u * (w1 - w0)
            tp, tR = self.torso_pose(post)
            if box_mode == "transfer":
                rel = rel0 + u * (rel1 - rel0)
                pos = self._clear_of_shins(tp + tR @ rel, post)
                self.box = np.concatenate([pos, slerp(q_from[None], q_to[None], np.array([u]))[0]])
            elif box_mode == "carried":
                self.box = self._carried_box(tp, tR)
            if self.held:
                self.hand_targets = self.contacts_world(self.box)
            elif hands is not None:
                if np.all(np.isnan(h0)):
                    h0 = hands
                self.hand_targets = h0 + u * (np.asarray(hands) - h0)
            root = origin + Rz @ np.array([post[0], 0.0, post[1]])
            self._push(root[:2], self.psi, root[2], post[2], [0.0, post[3], 0.0], self.feet, [0.0, 0.0],
                       self.hand_targets, self.hand_w, self.box, self.held)

    def _knee(self, posture) -> np.ndarray:
        """Knee (x, z) in the stance frame of a posture with the feet flat (planar two-link)."""
        L1, L2 = self.sk.legs["right"].upper, self.sk.legs["right"].lower
        P = np.array([posture[0], posture[1]])
        u = np.array([0.0, self.sk.sole_offset]) - P
        d = np.linalg.norm(u)
        alpha = np.arccos(np.clip((L1 ** 2 + d ** 2 - L2 ** 2) / (2 * L1 * d), -1, 1))
        e = u / d
        t = np.array([np.cos(alpha) * e[0] - np.sin(alpha) * e[1], np.sin(alpha) * e[0] + np.cos(alpha) * e[1]])
        return P + L1 * t

    def _clear_of_shins(self, pos, posture):
        """Push a box that moves low in front of the legs forward until its near face clears
        the shins (capsule radius + 2 cm) at the height of its top: rising from a crouch, the
        knees travel forward under a box the torso-frame path would draw in."""
        origin, Rz = self._stance_origin(), self._stance_R()
        local = Rz.T @ (pos - origin)
        kx, kz = self._knee(posture)
        half = 0.5 * self.box_size
        top = min(local[2] + half[2], kz)
        if local[2] - half[2] < kz + 0.06:  # the box reaches down to the knees
            ankle_z = self.sk.sole_offset
            shin_x = kx * (top - ankle_z) / max(kz - ankle_z, 1e-6)
            local[0] = max(local[0], shin_x + 0.07 + half[0])
        return origin + Rz @ local

    def grasp(self, seconds: float):
        """Press both hands from just outside the side faces onto them; the box is held after."""
        self.move_posture(seconds, self.posture, hands=self.contacts_world(self.box))
        self.held = True
        self.ch.held[-1] = True

    def let_go(self, seconds: float):
        """Hands leave the faces sideways; the box stays where it is."""
        self.held = False
        self.hand_targets = self.contacts_world(self.box)
        self.move_posture(seconds, self.posture, hands=self.contacts_world(self.box, inset=-CONTACT_IN))

    def start_carrying(self):
        """Fix the box in the torso frame at the current posture (after a lift)."""
        tp, tR = self.torso_pose(self.posture)
        self.carry_rel = (tR.T @ (self.box[:3] - tp), tR.T @ quat_to_mat(self.box[3:]))

    # -- frames -> clip --------------------------------------------------------------------
    def to_clip(self, name: str, skill: str) -> Clip:
        wobble = natural_wobble(len(self.ch), self.fps, seed=zlib.crc32(name.encode()))
        qpos = solve_frames(self.ch, self.sk, wobble)
        box = self.ch.box
        has_box = any(b is not None for b in box)
        clip = Clip(name=name, skill=skill, fps=self.fps, qpos=qpos, source="procedural")
        if has_box:
            arr = np.stack(box)
            clip.box_pos, clip.box_quat = arr[:, :3], arr[:, 3:]
            clip.box_size = self.box_size.copy()
            clip.held = np.array(self.ch.held)
            clip.surface = self.surface
        return clip.finalize()


# ---------------------------------------------------------------------------------------
# IK over all frames
# ---------------------------------------------------------------------------------------
_REST_SHOULDER_X = 0.12  # rad of abduction that keeps the hanging arms clear of the thighs


def solve_frames(ch: Channels, sk: Skeleton, wobble: np.ndarray | None = None) -> np.ndarray:
    """qpos (T, 35) from the channels: legs to the footprints, arms free or on their targets.
    `wobble` (T, 5): pelvis roll, abdomen x, z and neck x, z added on top (natural_wobble)."""
    wobble = np.zeros((len(ch), 5)) if wobble is None else wobble
    T = len(ch)
    out = np.zeros((T, 35))
    prev = None
    for f in range(T):
        psi = ch.heading[f]
        root = np.array([ch.root_xy[f][0], ch.root_xy[f][1], ch.root_z[f]])
        roll, ab_x, ab_z, neck_x, neck_z = wobble[f]
        R_root = rot_z(psi) @ rot_y(ch.pelvis_pitch[f]) @ rot_x(roll)
        h = np.zeros(28)
        h[sk.abdomen] = np.asarray(ch.abdomen[f]) + [ab_x, 0.0, ab_z]
        # head: keep the gaze near level through trunk bends
        bend = ch.pelvis_pitch[f] + ch.abdomen[f][1]
        h[sk.neck] = [neck_x, float(np.clip(-0.6 * bend, np.radians(-40), np.radians(55))), neck_z]
        for side_i, side in enumerate(("right", "left")):
            x, y, z, yaw = ch.feet[f][side_i]
            sk.solve_leg(side, root, R_root, np.array([x, y, z]), rot_z(yaw), h, prev)
            ay = sk.legs[side].end_hinges.start + 1
            lo, hi = sk.ranges[ay] + np.radians([5.0, -5.0])
            if z > sk.sole_offset + 0.02 and not lo <= h[ay] <= hi:
                # a swinging foot may point its toes to keep the ankle in range (never a planted one)
                pitch = float(np.clip(h[ay], lo, hi) - h[ay])
                sk.solve_leg(side, root, R_root, np.array([x, y, z]), rot_z(yaw) @ rot_y(pitch), h, prev)
        tp, tR = sk.torso_frame(root, R_root, h[sk.abdomen])
        w = ch.hand_weight[f]
        for side_i, side in enumerate(("right", "left")):
            arm = sk.arms[side]
            sgn = -1.0 if side == "right" else 1.0
            free = np.array([sgn * _REST_SHOULDER_X, ch.arm_swing[f][side_i], 0.0])
            elbow = -0.35 - 0.4 * abs(ch.arm_swing[f][side_i])
            if w <= 1e-6:
                h[arm.root_hinges] = free
                h[arm.mid_hinge] = elbow
                continue
            # blend from the free arm's hand position and swivel to the target and a grasp swivel
            R_sh = tR @ rot_xyz(free)
            sh = sk.shoulder(side, tp, tR)
            free_hand = sh + R_sh @ np.array([0, 0, -arm.upper]) + R_sh @ rot_y(elbow) @ np.array([0, 0, -arm.lower])
            u = float(minjerk(w))
            target = ch.hands[f][side_i]
            target = free_hand + u * (target - free_hand)
            grasp_pole = tR @ np.array([1.0, -0.6 * sgn, 0.0])
            pole = (1 - u) * R_sh[:, 0] + u * grasp_pole / np.linalg.norm(grasp_pole)
            sk.solve_arm(side, tp, tR, target, pole, h, prev)
        out[f] = Skeleton.qpos(root, R_root, h)
        prev = h
    return out


# ---------------------------------------------------------------------------------------
# Posture search: pelvis x, z, pelvis pitch, trunk pitch for hands on a low box
# ---------------------------------------------------------------------------------------
def reach_posture(sk: Skeleton, hand_x: float, hand_y: float, hand_z: float, box_x: tuple, box_top: float,
                  surface_x: float | None = None, surface_top: float = 0.0, load: float = 0.0):
    """Best planar posture (x, z, pelvis pitch, trunk pitch) in the stance frame that puts both
    hands at (hand_x, +-hand_y, hand_z) with every joint in range, the trunk, head and knees
    clear of the box (x range `box_x`, top `box_top`) and of a support surface in front of
    `surface_x`, and the centre of mass (with `load` kg at the box centre) roughly over the
    feet; candidates come best first, for _pick_posture to check on the MJCF. None if nothing fits."""
    L1, L2 = sk.legs["right"].upper, sk.legs["right"].lower
    A1, A2 = sk.arms["right"].upper, sk.arms["right"].lower
    sole = sk.sole_offset
    X, Z, PP, PA = np.meshgrid(np.arange(-0.35, 0.101, 0.03), np.arange(0.36, STAND_Z + 1e-9, 0.025),
                               np.radians(np.arange(-5, 51, 5)), np.radians(np.arange(0, 86, 5)), indexing="ij")
    X, Z, PP, PA = (a.ravel() for a in (X, Z, PP, PA))
    ux, uz = -X, sole - Z
    d = np.hypot(ux, uz)
    ok = (d < L1 + L2 - 0.005) & (d > 0.3)
    d = np.clip(d, 0.3, L1 + L2 - 0.005)
    alpha = np.arccos(np.clip((L1 ** 2 + d ** 2 - L2 ** 2) / (2 * L1 * d), -1, 1))
    ex, ez = ux / d, uz / d
    tx, tz = np.cos(alpha) * ex - np.sin(alpha) * ez, np.sin(alpha) * ex + np.cos(alpha) * ez  # CCW: knee forward
    Kx, Kz = X + L1 * tx, Z + L1 * tz
    sx, sz = (0 - Kx) / L2, (sole - Kz) / L2
    th_t, th_s = np.arctan2(-tx, -tz), np.arctan2(-sx, -sz)
    knee = th_s - th_t
    hip_y = th_t - PP
    ankle_y = -th_s
    rg = {n: np.radians(v) for n, v in (("hip", (-130, 55)), ("knee", (2, 150)), ("ankle", (-50, 50)))}
    ok &= (hip_y > rg["hip"][0]) & (hip_y < rg["hip"][1]) & (knee > rg["knee"][0]) & (knee < rg["knee"][1])
    ok &= (ankle_y > rg["ankle"][0]) & (ankle_y < rg["ankle"][1])
    # trunk
    to = sk.torso_offset[2]
    Tx, Tz = X + to * np.sin(PP), Z + to * np.cos(PP)
    PT = PP + PA

    def along(px, pz, ox, oz, ang):  # point at offset (ox, oz) in a frame pitched by ang
        return px + np.cos(ang) * ox + np.sin(ang) * oz, pz - np.sin(ang) * ox + np.cos(ang) * oz

    sh = sk.arms["right"].offset
    Sx, Sz = along(Tx, Tz, sh[0], sh[2], PT)
    r = np.sqrt((hand_x - Sx) ** 2 + (hand_y - abs(sh[1])) ** 2 + (hand_z - Sz) ** 2)
    ok &= (r < 0.95 * (A1 + A2)) & (r > 0.25)

    def clear(cx, cz, rad, x0, x1, top):  # a sphere (planar) clear of a block [x0, x1] x [0, top]
        dx = np.maximum(np.maximum(x0 - cx, 0), cx - x1)
        dz = np.maximum(cz - top, 0)
        return np.hypot(dx, dz) > rad + 0.02

    for (ox, oz, rad, frame) in ((0, 0.12, 0.11, "t"), (0, sk.head_offset[2] + 0.175, 0.095, "t"),
                                 (0, 0.205, 0.07, "p")):
        if frame == "t":
            cx, cz = along(Tx, Tz, ox, oz, PT)
        else:
            cx, cz = along(X, Z, ox, oz, PP)
        ok &= clear(cx, cz, rad, box_x[0], box_x[1], box_top)
    ok &= clear(Kx, Kz, 0.06, box_x[0], box_x[1], box_top)
    ok &= clear(0.5 * (Kx + X), 0.5 * (Kz + Z), 0.06, box_x[0], box_x[1], box_top)
    if surface_x is not None and surface_top > 0:
        for cx, cz in ((Kx, Kz), (0.5 * (Kx + 0), 0.5 * (Kz + sole)), (0.5 * (Kx + X), 0.5 * (Kz + Z))):
            ok &= clear(cx, cz, 0.06, surface_x, 10.0, surface_top)
    # balance: a rough mass model of the planar pose
    m_p, m_t, m_a, m_th, m_sh, m_f = 10.0, 15.9, 6.0, 9.0, 6.0, 2.0
    Px, _ = along(X, Z, 0, 0.1, PP)
    Cx, _ = along(Tx, Tz, 0, 0.2, PT)
    box_cx = 0.5 * (box_x[0] + box_x[1])
    com = (m_p * Px + m_t * Cx + m_a * 0.5 * (Sx + hand_x) + m_th * 0.5 * (X + Kx) + m_sh * 0.5 * Kx + m_f * 0.045
           + load * box_cx)
    com /= (m_p + m_t + m_a + m_th + m_sh + m_f + load)
    ok &= (com > -0.06) & (com < 0.14)  # loose: the MJCF check in _pick_posture decides
    if not np.any(ok):
        return None
    cost = PA ** 2 + 1.5 * PP ** 2 + 0.4 * knee ** 2 + 30 * (com - 0.045) ** 2
    cost = np.where(ok, cost, np.inf)
    order = np.argsort(cost)[:300]
    return [np.array([X[i], Z[i], PP[i], PA[i]]) for i in order if np.isfinite(cost[i])]


# ---------------------------------------------------------------------------------------
# The five skills
# ---------------------------------------------------------------------------------------
STAND_POSTURE = np.array([0.0, STAND_Z, 0.0, 0.0])


def carry_offset(sk: Skeleton, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box pose in the torso frame while carried: its back face 2 cm in front of the chest
    sphere, centred at the torso joint's height, level."""
    chest = 0.11 + 0.02
    return np.array([chest + 0.5 * size[0], 0.0, 0.0]), np.eye(3)


@functools.lru_cache(maxsize=64)
def _placement_cached(size: tuple, surface: float):
    return _placement_search(skeleton(), np.array(size), surface)


@functools.lru_cache(maxsize=64)
def _carry_posture_cached(size: tuple) -> np.ndarray:
    return carry_posture(skeleton(), np.array(size), Script(30.0, box_size=np.array(size)))


def _carry_posture(size: np.ndarray) -> np.ndarray:
    return _carry_posture_cached(tuple(float(v) for v in size)).copy()


def _placement(sk: Skeleton, size: np.ndarray, surface: float):
    post, x_near = _placement_cached(tuple(float(v) for v in size), float(surface))
    return post.copy(), x_near


def _placement_search(sk: Skeleton, size: np.ndarray, surface: float):
    """Where to stand and how to crouch to hold a box resting at `surface` height in front:
    (posture, x_near) with x_near the box's near face ahead of the ankles. Of the stances
    whose posture is balanced with the box in the hands (checked on the MJCF), the one with
    the most upright posture wins."""
    mass = BOX_DENSITY * float(np.prod(size))
    probe = Script(30.0, box_size=size)  # a stance at the origin facing +x
    best = None
    for x_near in (0.22, 0.28, 0.34, 0.40):
        hand = np.array([x_near + 0.25 * size[0], 0.5 * size[1] + sk.hand_radius, surface + 0.65 * size[2]])
        cands = reach_posture(sk, hand[0], hand[1], hand[2], (x_near, x_near + size[0]), surface + size[2],
                              surface_x=(x_near - 0.04) if surface > 0 else None, surface_top=surface, load=mass)
        if not cands:
            continue
        box7 = _box7(np.array([x_near + 0.5 * size[0], 0.0, surface + 0.5 * size[2]]), 0.0)
        post = _pick_posture(sk, cands, probe, box7, mass)
        out = max(max(CROUCH_X[0] - cx, 0.0, cx - CROUCH_X[1])
                  for cx in (stance_com_x(sk, probe, post, box7, m_) for m_ in (0.0, mass)))
        cost = (round(out, 3), abs(post[3]) + 1.5 * abs(post[2]) + 0.5 * (STAND_Z - post[1]))
        if best is None or cost < best[0]:
            best = (cost, post, x_near)
    if best is None:
        raise ConfigError(f"motion: no balanced crouch reaches a {size[0]:.2f} m box resting at {surface:.2f} m; "
                          f"keep motion.box_sizes and motion.surface_heights within reach (0.2-0.6 m, 0-0.8 m)")
    return best[1], best[2]


# support polygon of the planted feet in the stance frame (x forward from the ankles): heel to
# toe of the foot box, less a margin, is where the centre of mass may lie when standing still
SUPPORT_X = (-0.0435 + 0.02, 0.1335 - 0.02)
# where a crouch's centre of mass may lie: bent knees cannot step back, so it keeps 4 cm ahead of
# the ankles; with SUPPORT_X's heel bound the tall boxes' crouches sat 2 cm inside the heel and 38
# of 87 of their lifts fell backward; at 3 cm the shipped controller placed 128 of 1860 first boxes,
# at 4 cm 159 (docs/BENCHMARKS.md, nineteenth and twentieth stints)
CROUCH_X = (0.04, SUPPORT_X[1])


def stance_com_x(sk: Skeleton, script: Script, posture, box7=None, box_mass: float = 0.0) -> float:
    """Forward offset (m, stance frame) of the centre of mass of the MJCF in `posture` with both
    hands on box7 (when given, its mass included), feet on the script's footprints."""
    m = sk.model
    d = _com_data(m)
    origin, Rz = script._stance_origin(), script._stance_R()
    root = origin + Rz @ np.array([posture[0], 0.0, posture[1]])
    R_root = Rz @ rot_y(posture[2])
    h = np.zeros(28)
    h[sk.abdomen] = [0.0, posture[3], 0.0]
    for i, side in enumerate(("right", "left")):
        x, y, z, yaw = script.feet[i]
        sk.solve_leg(side, root, R_root, np.array([x, y, z]), rot_z(yaw), h)
    tp, tR = sk.torso_frame(root, R_root, h[sk.abdomen])
    if box7 is not None:
        for i, side in enumerate(("right", "left")):
            sgn = -1.0 if side == "right" else 1.0
            pole = tR @ np.array([1.0, -0.6 * sgn, 0.0])
            sk.solve_arm(side, tp, tR, script.contacts_world(box7)[i], pole / np.linalg.norm(pole), h)
    d.qpos[:] = Skeleton.qpos(root, R_root, h)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    total = float(np.sum(m.body_mass))
    com = d.subtree_com[1].copy()
    if box7 is not None and box_mass > 0:
        com = (total * com + box_mass * box7[:3]) / (total + box_mass)
    return float((Rz.T @ (com - origin))[0])


@functools.cache
def _com_data(m):
    return mujoco.MjData(m)


def _pick_posture(sk, cands, script: Script, box7, box_mass: float = 0.0):
    """The first candidate whose full 3-D IK reaches both contacts within limits and whose
    centre of mass, box included, lies over the feet (else the least unbalanced one)."""
    best, best_out = cands[0], np.inf
    for post in cands:
        tp, tR = script.torso_pose(post)
        h = np.zeros(28)
        err = 0.0
        for side_i, side in enumerate(("right", "left")):
            sgn = -1.0 if side == "right" else 1.0
            pole = tR @ np.array([1.0, -0.6 * sgn, 0.0])
            err += sk.solve_arm(side, tp, tR, script.contacts_world(box7)[side_i], pole / np.linalg.norm(pole), h)
            err += sk.solve_arm(side, tp, tR, script.contacts_world(box7, inset=-CONTACT_IN)[side_i],
                                pole / np.linalg.norm(pole), h.copy())
        arms = np.r_[sk.arms["right"].root_hinges.start:sk.arms["left"].mid_hinge + 1]
        lo, hi = sk.ranges[arms, 0], sk.ranges[arms, 1]
        if err < 1e-6 and np.all(h[arms] >= lo) and np.all(h[arms] <= hi):
            # balanced both before the box leaves its support and once it is in the hands
            out = 0.0
            for mass in {0.0, box_mass}:
                cx = stance_com_x(sk, script, post, box7, mass)
                out = max(out, CROUCH_X[0] - cx, cx - CROUCH_X[1])
            if out == 0.0:
                return post
            if out < best_out:
                best, best_out = post, out
    return best


def carry_posture(sk: Skeleton, size: np.ndarray, script: Script) -> np.ndarray:
    """Standing with the box at the chest: the trunk leans back just enough to keep the centre
    of mass, box included, over the feet (people lean back under a heavy box)."""
    mass = BOX_DENSITY * float(np.prod(size))
    off_p, off_R = carry_offset(sk, size)
    for lean in np.radians(np.arange(0.0, -21.0, -2.0)):
        post = np.array([0.0, STAND_Z, 0.0, lean])
        tp, tR = script.torso_pose(post)
        box = np.concatenate([tp + tR @ off_p, mat_to_quat(tR @ off_R)])
        if stance_com_x(sk, script, post, box, mass) <= SUPPORT_X[1]:
            return post
    return post


def _box7(center, psi):
    return np.concatenate([center, mat_to_quat(rot_z(psi))])


def fetch_clip(fps: float, size: float, speed: float, approach: float, turn: float, name: str) -> Clip:
    """Walk to a box on the floor, crouch, press both hands on its side faces, lift to carry."""
    sk = skeleton()
    size3 = np.full(3, size)
    post, x_near = _placement(sk, size3, 0.0)
    box = _box7(np.array([x_near + 0.5 * size, 0.0, 0.5 * size]), 0.0)
    start_psi = -turn
    k = turn / approach if turn else 0.0
    delta = np.array([np.sin(turn) / k, (1 - np.cos(turn)) / k]) if turn else np.array([approach, 0.0])
    start_xy = -(rot_z(start_psi)[:2, :2] @ delta)
    sc = Script(fps, xy=start_xy, heading=start_psi, box=box, box_size=size3)
    sc.hold(0.4)
    sc.walk([(approach, turn)], speed)
    _pick_up(sc, sk, size3, post, box)
    return sc.to_clip(name, "fetch")


def _pick_up(sc: Script, sk: Skeleton, size3: np.ndarray, post, box) -> None:
    """Standing at the box: crouch, press both hands on its side faces, lift it to the carry."""
    sc.hold(0.2)
    sc.move_posture(1.3, post, hands=sc.contacts_world(box, inset=-CONTACT_IN), hand_w=1.0)
    sc.grasp(0.35)
    off_p, off_R = carry_offset(sk, size3)
    carry = _carry_posture(size3)
    tp, tR = sc.torso_pose(carry)
    carry_box = np.concatenate([tp + tR @ off_p, mat_to_quat(tR @ off_R)])
    sc.move_posture(1.4, carry, box_to=carry_box, box_mode="transfer")
    sc.start_carrying()
    sc.hold(0.4)


def pickup_clip(fps: float, size) -> Clip:
    """The pick-up of fetch_clip alone: standing at a floor box (`size`: a side, or depth, width,
    height in m), facing +x with the stance at the origin, crouch, grasp and lift to the carry.
    The reference of the pickup prior (sim/pickup.py)."""
    sk = skeleton()
    size3 = np.broadcast_to(np.asarray(size, dtype=np.float64), (3,)).copy()
    post, x_near = _placement(sk, size3, 0.0)
    box = _box7(np.array([x_near + 0.5 * size3[0], 0.0, 0.5 * size3[2]]), 0.0)
    sc = Script(fps, box=box, box_size=size3)
    _pick_up(sc, sk, size3, post, box)
    return sc.to_clip("pickup_" + "x".join(f"{v:.2f}" for v in size3), "fetch")


def _carrying_script(fps, size, xy=(0.0, 0.0), psi=0.0) -> Script:
    sk = skeleton()
    size3 = np.full(3, size)
    sc = Script(fps, xy=xy, heading=psi, box_size=size3, held=True)
    sc.carry_rel = carry_offset(sk, size3)
    sc.posture = _carry_posture(size3)
    tp, tR = sc.torso_pose(sc.posture)
    sc.box = sc._carried_box(tp, tR)
    sc.hand_w = 1.0
    return sc


def transport_clip(fps: float, size: float, speed: float, legs, name: str) -> Clip:
    """Walk with the box held in front of the chest, both hands on its side faces."""
    sc = _carrying_script(fps, size)
    sc.hold(0.3)
    sc.walk(legs, speed)
    sc.hold(0.4)
    return sc.to_clip(name, "transport")


def release_clip(fps: float, size: float, surface: float, speed: float, name: str) -> Clip:
    """Carry the box a few steps, lower it onto the floor or a surface, let go, stand up."""
    sk = skeleton()
    size3 = np.full(3, size)
    post, x_near = _placement(sk, size3, surface)
    sc = _carrying_script(fps, size)
    sc.hold(0.3)
    sc.walk([(1.0, 0.0)], speed)
    sc.hold(0.2)
    origin = sc._stance_origin()
    fwd = np.array([np.cos(sc.psi), np.sin(sc.psi), 0.0])
    place = _box7(origin + (x_near + 0.5 * size) * fwd + np.array([0, 0, surface + 0.5 * size]), sc.psi)
    if surface > 0:
        centre = origin + (x_near - 0.04 + 0.5 * (size + 0.5)) * fwd
        sc.surface = {"height": float(surface), "center": centre[:2].tolist(), "size": [size + 0.5, size + 0.5]}
    sc.move_posture(1.4, post, box_to=place, box_mode="transfer")
    sc.box = place
    sc.let_go(0.35)
    sc.move_posture(1.2, STAND_POSTURE, hand_w=0.0)
    sc.hold(0.3)
    return sc.to_clip(name, "release")


def transit_clip(fps: float, size: float, surface: float, speed: float, turn: float, name: str) -> Clip:
    """Step back from a placed box, turn, and walk off."""
    sk = skeleton()
    size3 = np.full(3, size)
    _, x_near = _placement(sk, size3, surface)
    box = _box7(np.array([x_near + 0.5 * size, 0.0, surface + 0.5 * size]), 0.0)
    sc = Script(fps, box=box, box_size=size3)
    if surface > 0:
        sc.surface = {"height": float(surface), "center": [x_near - 0.04 + 0.5 * (size + 0.5), 0.0],
                      "size": [size + 0.5, size + 0.5]}
    sc.hold(0.3)
    sc.walk([(0.6, 0.0)], 0.5, backward=True)
    sc.walk(None, speed, turn_in_place=turn)
    sc.walk([(2.0, 0.0)], speed)
    sc.hold(0.3)
    return sc.to_clip(name, "transit")


def locomotion_clip(fps: float, speed: float, kind: int, name: str) -> Clip:
    """Walks at several speeds with turns, turning on the spot, and standing."""
    sc = Script(fps)
    kind = kind % 4
    if kind == 0:  # straight, then a left turn
        sc.hold(0.4)
        sc.walk([(1.5, 0.0), (2.0, np.pi / 2), (1.0, 0.0)], speed)
        sc.hold(0.4)
    elif kind == 1:  # turn on the spot to the right, then walk off
        sc.hold(0.4)
        sc.walk(None, speed, turn_in_place=-np.pi / 2)
        sc.walk([(2.5, 0.0)], speed)
        sc.hold(0.3)
    elif kind == 2:  # a right curve, then stand
        sc.hold(0.3)
        sc.walk([(1.0, 0.0), (2.5, -np.pi / 3)], speed)
        sc.hold(1.5, sway=0.02)
    else:  # stand, shifting weight, then a short walk
        sc.hold(2.5, sway=0.025)
        sc.walk([(1.5, 0.0)], speed)
        sc.hold(0.3)
    return sc.to_clip(name, "locomotion")


def skill_clips(skill: str, count: int, fps: float, walk_speeds, box_sizes, surface_heights) -> list[Clip]:
    """`count` variants of a skill, cycling through the configured speeds, sizes and heights."""
    speeds, sizes, heights = list(walk_speeds), list(box_sizes), list(surface_heights)
    # (size, option) pairs in an order whose every prefix spreads over both lists without repeats
    n_opt = {"fetch": 4, "transport": 3, "release": len(heights), "transit": 4}.get(skill, 1)
    pairs = [(k, (k + shift) % n_opt) for shift in range(n_opt) for k in range(len(sizes))]
    out = []
    for i in range(count):
        v = speeds[i % len(speeds)]
        k, opt = pairs[i % len(pairs)]
        s = sizes[k]
        h = heights[opt % len(heights)] if skill == "release" else heights[(i + k) % len(heights)]
        carry_v = min(v, 1.0)
        if skill == "locomotion":
            out.append(locomotion_clip(fps, v, i, f"locomotion_{i:02d}_v{v:.1f}"))
        elif skill == "fetch":
            turn = (0.0, np.pi / 6, -np.pi / 4, np.pi / 3)[opt]
            out.append(fetch_clip(fps, s, carry_v, 1.6 + 0.3 * (i % 3), turn, f"fetch_{i:02d}_s{s:.2f}"))
        elif skill == "transport":
            legs = ([(1.5, 0.0), (1.5, np.pi / 3)], [(3.0, 0.0)], [(1.0, 0.0), (2.0, -np.pi / 2)])[opt]
            out.append(transport_clip(fps, s, carry_v, legs, f"transport_{i:02d}_s{s:.2f}"))
        elif skill == "release":
            out.append(release_clip(fps, s, h, carry_v, f"release_{i:02d}_s{s:.2f}_h{h:.2f}"))
        elif skill == "transit":
            turn = (np.pi / 2, -np.pi / 2, np.pi, -3 * np.pi / 4)[opt]
            out.append(transit_clip(fps, s, h, v, turn, f"transit_{i:02d}_s{s:.2f}"))
        else:
            raise ValueError(f"unknown skill {skill}")
    return out
