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
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lucid_cli.errors import LucidError
from lucid_cli.sim import humanoid as H

LEG_SLICE = slice(H.HINGE_NAMES.index("right_hip_x"), H.NUM_HINGES)  # hips, knees, ankles (14)
OBS_DIM = 3  # sin phase, cos phase, blend weight


@dataclass(frozen=True)
class GaitParams:
    """`sim.gait` (configs/base.yaml holds the values and their meaning)."""

    speed: float          # m/s of the looped stride; 0 = off
    stop_radius: float    # m
    blend_seconds: float  # s


@dataclass(frozen=True)
class GaitCycle:
    """One stride of hinge angles sampled at the control rate, and the stand pose."""

    stride: np.ndarray   # (P, 28) radians, frame k at phase k / P
    stand: np.ndarray    # (28,)

    @property
    def frames(self) -> int:
        return len(self.stride)

    def reference(self, phase: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """(n, 28) PD reference: legs blended from stand to the stride at `phase` by `weight`."""
        f = (np.asarray(phase) % 1.0) * self.frames
        i = np.floor(f).astype(np.int64) % self.frames
        u = (f - np.floor(f))[:, None]
        legs = (1 - u) * self.stride[i, LEG_SLICE] + u * self.stride[(i + 1) % self.frames, LEG_SLICE]
        ref = np.tile(self.stand, (len(f), 1))
        ref[:, LEG_SLICE] += np.asarray(weight)[:, None] * (legs - self.stand[LEG_SLICE])
        return ref

    def phase_of(self, hinges: np.ndarray) -> np.ndarray:
        """(k,) phase of the stride frame whose legs are nearest each row of hinges (k, 28)."""
        d = np.abs(np.asarray(hinges)[:, None, LEG_SLICE] - self.stride[None, :, LEG_SLICE]).sum(-1)
        return np.argmin(d, axis=1) / self.frames


@functools.cache
def gait_cycle(speed: float, control_dt: float) -> GaitCycle:
    """The stride of a procedural straight walk at `speed` m/s, sampled every control_dt s."""
    from lucid_cli.motion.procedural import Script  # the IK builder is heavy: only when used

    if not 0.3 <= speed <= 1.4:
        raise LucidError(f"sim.gait.speed {speed}: use 0 (off) or a walk speed in [0.3, 1.4] m/s, the clips' range")
    sc = Script(1.0 / control_dt)
    sc.walk([(8.0, 0.0)], speed)
    q = sc.to_clip("gait", "locomotion").qpos[:, 7:]
    mid, span = len(q) // 2, int(round(0.5 / control_dt))
    lags = np.arange(int(0.6 / control_dt), int(1.6 / control_dt))  # a stride is two steps of 0.4-0.6 s
    err = [np.abs(q[mid:mid + span] - q[mid + lag:mid + lag + span]).mean() for lag in lags]
    period = int(lags[int(np.argmin(err))])
    return GaitCycle(stride=q[mid:mid + period].copy(), stand=H.default_hinges())
