"""A gait prior for the LLC's legs: a looped stride of the procedural walk as feed-forward PD targets.

With `sim.gait.speed` > 0 the LLC's action is a residual: PD target = reference + scale * action,
where the reference of the leg hinges is the stand pose blended toward one stride of the
procedural straight walk at the current phase, and every other hinge references the stand pose.
The phase advances with time; the blend weight ramps toward 1 while the guidance waypoint is
farther than `stop_radius` and toward 0 within it. The policy sees (sin, cos) of the phase and the
weight. Why: measured on this machine (docs/BENCHMARKS.md, "Gait prior"), the looped stride played
open loop from its own state walks 1-2 steps before falling, and with a pelvis balance torque walks
the stride's speed for 10 s; AMP in the plain action space had not started walking after 5.4M samples
plus up to 2M of each walk-first variant. It is the kinematic-reference-plus-residual design of DReCon (Bergamin et al. 2019) with
a phase oscillator instead of motion matching. A deviation from the paper: docs/DEVIATIONS.md.

With `sim.gait.steer` > 0 the legs also blend toward a turning stride (the procedural walk along
an arc of that curvature, left or right) in proportion to the heading error to the waypoint,
fully at STEER_FULL: the reference turns toward the guidance. Why: from the hands, the trained
controllers walked the box straight on while the heading error to its goal grew (docs/BENCHMARKS.md,
"Carrying: walking the wrong way"); DReCon picks its reference clip by the desired direction too.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from lucid_cli.arrays import device, namespace

from lucid_cli.errors import LucidError
from lucid_cli.sim import humanoid as H

LEG_SLICE = slice(H.HINGE_NAMES.index("right_hip_x"), H.NUM_HINGES)  # hips, knees, ankles (14)
OBS_DIM = 3  # sin phase, cos phase, blend weight
STEER_FULL = np.pi / 4  # rad of heading error at which the turning stride is fully blended in (ours)
MAX_STEER = 3.0  # rad/m; the sharpest turning stride measured (docs/BENCHMARKS.md, twenty-first stint)


@dataclass(frozen=True)
class GaitParams:
    """`sim.gait` (configs/base.yaml holds the values and their meaning)."""

    speed: float          # m/s of the looped stride; 0 = off
    stop_radius: float    # m
    blend_seconds: float  # s
    steer: float          # rad/m, curvature of the turning strides; 0 = straight only
    stop_on_route: bool   # the stride also blends out near a waypoint that is not its leg's last


@dataclass(frozen=True)
class GaitCycle:
    """One stride of hinge angles sampled at the control rate, and the stand pose."""

    stride: np.ndarray   # (P, 28) radians, frame k at phase k / P
    stand: np.ndarray    # (28,)
    left: np.ndarray | None = None   # (P, 28) the turning strides, phase-aligned with `stride`
    right: np.ndarray | None = None

    @property
    def frames(self) -> int:
        return self.stride.shape[0]

    def on(self, like) -> "GaitCycle":
        """This cycle with its tables in `like`'s array namespace, dtype and device (the env's arrays)."""
        xp = namespace(like)
        put = functools.partial(xp.asarray, dtype=like.dtype, device=device(like))
        return replace(self, stride=put(self.stride), stand=put(self.stand),
                       left=None if self.left is None else put(self.left),
                       right=None if self.right is None else put(self.right))

    def reference(self, phase: np.ndarray, weight: np.ndarray, steer: np.ndarray | None = None) -> np.ndarray:
        """(n, 28) PD reference: legs blended from stand to the stride at `phase` by `weight`;
        with turning strides, toward the left one by steer in (0, 1], the right by [-1, 0)."""
        xp = namespace(phase)
        f = (phase % 1.0) * self.frames
        i = xp.astype(xp.floor(f), xp.int64) % self.frames
        u = (f - xp.floor(f))[:, None]

        def at(table):
            return (1 - u) * table[i, LEG_SLICE] + u * table[(i + 1) % self.frames, LEG_SLICE]

        legs = at(self.stride)
        if steer is not None and self.left is not None:
            k = steer[:, None]
            legs = legs + xp.abs(k) * (xp.where(k > 0, at(self.left), at(self.right)) - legs)
        ref = xp.tile(self.stand[None], (f.shape[0], 1))
        ref[:, LEG_SLICE] += weight[:, None] * (legs - self.stand[LEG_SLICE])
        return ref

    def phase_of(self, hinges: np.ndarray) -> np.ndarray:
        """(k,) phase of the stride frame whose legs are nearest each row of hinges (k, 28)."""
        xp = namespace(hinges)
        d = xp.sum(xp.abs(hinges[:, None, LEG_SLICE] - self.stride[None, :, LEG_SLICE]), axis=-1)
        return xp.argmin(d, axis=1) / self.frames


def heading_error(root_xy: np.ndarray, yaw: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """(n,) rad in [-pi, pi): the direction to the waypoint less the heading, left positive."""
    d = waypoint - root_xy
    return (namespace(d).atan2(d[:, 1], d[:, 0]) - yaw + np.pi) % (2 * np.pi) - np.pi


def steering(root_xy: np.ndarray, yaw: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """(n,) steer in [-1, 1]: the heading error to the waypoint over STEER_FULL."""
    err = heading_error(root_xy, yaw, waypoint)
    return namespace(err).clip(err / STEER_FULL, -1.0, 1.0)


def _walk_hinges(speed: float, control_dt: float, curvature: float) -> np.ndarray:
    """Hinge angles (F, 28) of a procedural 8 m walk at `speed` turning `curvature` rad/m."""
    from lucid_cli.motion.procedural import Script  # the IK builder is heavy: only when used

    sc = Script(1.0 / control_dt)
    sc.walk([(8.0, 8.0 * curvature)], speed)
    return sc.to_clip("gait", "locomotion").qpos[:, 7:]


def _aligned_stride(q: np.ndarray, stride: np.ndarray) -> np.ndarray:
    """One stride of walk hinges q, starting at the mid-walk frame whose legs are nearest stride's
    frame 0 and ending at the next such frame, resampled to stride's frame count."""
    P, mid, legs0 = len(stride), len(q) // 2, stride[0, LEG_SLICE]
    start = mid + int(np.argmin(np.abs(q[mid:mid + P, LEG_SLICE] - legs0).sum(-1)))
    after = start + P // 2
    end = after + int(np.argmin(np.abs(q[after:after + P, LEG_SLICE] - legs0).sum(-1)))
    x = np.linspace(start, end, P, endpoint=False)
    return np.stack([np.interp(x, np.arange(len(q)), q[:, j]) for j in range(q.shape[1])], axis=1)


@functools.cache
def gait_cycle(speed: float, control_dt: float, steer: float = 0.0) -> GaitCycle:
    """The stride of a procedural straight walk at `speed` m/s, sampled every control_dt s; with
    `steer` > 0 also those of walks turning left and right at that curvature (rad/m)."""
    if not 0.3 <= speed <= 1.4:
        raise LucidError(f"sim.gait.speed {speed}: use 0 (off) or a walk speed in [0.3, 1.4] m/s, the clips' range")
    if not 0.0 <= steer <= MAX_STEER:
        raise LucidError(f"sim.gait.steer {steer}: use 0 (straight only) or a curvature in (0, {MAX_STEER:g}] rad/m")
    q = _walk_hinges(speed, control_dt, 0.0)
    mid, span = len(q) // 2, int(round(0.5 / control_dt))
    lags = np.arange(int(0.6 / control_dt), int(1.6 / control_dt))  # a stride is two steps of 0.4-0.6 s
    err = [np.abs(q[mid:mid + span] - q[mid + lag:mid + lag + span]).mean() for lag in lags]
    period = int(lags[int(np.argmin(err))])
    stride = q[mid:mid + period].copy()
    turns = {}
    if steer > 0:
        turns = {side: _aligned_stride(_walk_hinges(speed, control_dt, sign * steer), stride)
                 for side, sign in (("left", 1.0), ("right", -1.0))}
    return GaitCycle(stride=stride, stand=H.default_hinges(), **turns)
