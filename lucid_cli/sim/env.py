"""The batched low-level (LLC) env: rsl-rl 5.5.1's VecEnv over a physics backend.

One control step = `substeps` physics steps of 1/120 s at 30 Hz. Actions (n, 28) in [-1, 1]
map to PD targets (humanoid.action_to_target). Tasks are dicts in reference/tasks.md's JSON
form (`plan` waypoints given); each env holds one task, drawn at every reset (`task_mode`
"random") or fixed per env ("fixed": env i runs tasks[i % len(tasks)]).

Observation groups (TensorDict, float32), all vectors in the root's heading frame:

  policy (POLICY_DIM = 273):
    [0, 223)   proprioception (humanoid.md): root height 1 | 14 body positions - root 42 |
               15 body orientations (heading removed) tan-norm 90 | 15 body linear vel 45 |
               15 body angular vel 45 (BODY_NAMES order)
    [223, 226) active object centre - root
    [226, 232) active object orientation tan-norm (x and z axes)
    [232, 235) active object linear velocity      [235, 238) angular velocity
    [238, 262) active object's 8 corners - root (corner k has sign -1 or +1 where bit 2, 1, 0 of
               k is 0 or 1, along the box x, y, z)
    [262, 265) goal centre - root                 [265, 271) goal orientation tan-norm
    [271, 273) guidance waypoint (offset applied) - root, xy
    [273, 276) with the gait prior on (sim.gait.speed > 0) only: sin and cos of the stride's
               phase, its blend weight (the action is then a residual on the stride: sim/gait.py)
    next 3     with sim.pickup.observe only: the pick-up's progress, direction, carrying
               (sim/pickup.py PickupState.observation)
  latent (latent_dim): the skill latent z, set with set_latent (zeros by default)
  critic (CRITIC_DIM = 279, + the priors' fields): policy | object size 3 | object lift 1 | placed fraction 1 |
               episode time fraction 1

extras of step(): "time_outs" (n,) bool; "amp_obs" (n, amp_history * 125) float32, newest
step first, of the state reached by this step (computed before any auto-reset); "terminated"
(n,) bool falls; "diverged" (n,) bool; "log" scalars ("/sim/diverged" counts divergences
this step, "/sim/falls", "/reward/<term>"). Reset envs restart their AMP history from their
initial state. Quaternions are (w, x, y, z).

Arrays: the env computes on its backend's arrays (Backend.view): NumPy float64 on the cpu
backend, torch tensors on the warp backend's device (float32), through one code path
(lucid_cli/arrays.py picks the namespace: kinematics, AMP features, rewards, the task rule, the
priors and the grip all take either). What rsl-rl receives is torch on that device either way.
Resets draw on the host (the task tables, the random stream, the motion clips, mj_setConst of a
reshaped slot) and write their rows into the env's arrays: the one host round trip of a step
that resets envs.
"""

from __future__ import annotations

import logging
from dataclasses import MISSING, dataclass, field, fields
from typing import Callable

import mujoco

import numpy as np
import torch
from lucid_cli.arrays import namespace
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from lucid_cli.config.choices import TASK_MODES
from lucid_cli.errors import LucidError
from lucid_cli.motion.amp_features import AMP_FEATURE_DIM, amp_features
from lucid_cli.sim import gait as G
from lucid_cli.sim import grip as GR
from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K
from lucid_cli.sim import macro_state as MS
from lucid_cli.sim import pickup as PK
from lucid_cli.sim import rewards as R
from lucid_cli.sim import task_state as TS
from lucid_cli.sim.backends import Backend, make_backend
from lucid_cli.sim.scene import box_inertia, build_scene, task_slots, write_geometry
from lucid_cli.sim.tasks import SUPPORT_TOL
from lucid_cli.state_copy import copy_state, load_state

PROPRIO_DIM = 223
OBJECT_DIM = 39   # pos 3, rot 6, lin 3, ang 3, corners 24
GOAL_DIM = 9
GUIDE_DIM = 2
POLICY_DIM = PROPRIO_DIM + OBJECT_DIM + GOAL_DIM + GUIDE_DIM  # 273
CRITIC_EXTRA = 6
CRITIC_DIM = POLICY_DIM + CRITIC_EXTRA  # 279
OBS_LAYOUT = {
    "root_height": (0, 1), "body_pos": (1, 42), "body_rot": (43, 90), "body_lin_vel": (133, 45),
    "body_ang_vel": (178, 45), "obj_pos": (223, 3), "obj_rot": (226, 6), "obj_lin_vel": (232, 3),
    "obj_ang_vel": (235, 3), "obj_corners": (238, 24), "goal_pos": (262, 3),
    "goal_rot": (265, 6), "waypoint": (271, 2),
}
_CORNERS = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], float) * 2 - 1  # (8, 3)
_MAX_QVEL = 1e3       # rad/s or m/s; beyond this a state counts as diverged
_MAX_ROOT_XY = 200.0  # m; a humanoid this far out has left any room: diverged
_log = logging.getLogger("lucid_cli.sim")


def _route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to logging instead of stdout and ./MUJOCO_LOG.TXT.

    Divergences are expected under exploration, detected per env and counted in extras; a
    handler someone else installed is left alone.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda msg: _log.debug("MuJoCo: %s", msg))


@dataclass(frozen=True)
class AssistParams:
    """Training wheels of an LLC curriculum stage (`llc.<stage>.assist`; base.yaml holds the values)."""

    fraction: float        # share of envs assisted
    gain: float            # 1/s
    max_accel: float       # m/s^2
    balance_kp: float      # N m/rad
    balance_kd: float      # N m s/rad
    decay_samples: int     # training samples over which it fades out (0 = never)
    goal_push: bool        # also push while the object is lifted: toward the guidance waypoint, until it is at its goal


@dataclass(frozen=True)
class StartJitter:
    """Evaluation start perturbation (`evaluate.start_jitter`): uniform +- these per reset."""

    root_xy: float    # m
    root_yaw: float   # rad
    box_xy: float     # m
    box_yaw: float    # rad


def _typed(kind, value, where: str):
    """A config mapping as its dataclass (None stays None: off); a wrong key is one line naming
    the section."""
    if value is None or isinstance(value, kind):
        return value
    try:
        return kind(**dict(value))
    except TypeError as err:
        raise LucidError(f"{where}: {err}; give the keys of configs/base.yaml's {where}") from None


@dataclass
class EnvConfig:
    """Knobs of the LLC env. Every field of the first block is a key of configs/base.yaml's `sim:`
    section, which holds the values and their meaning (one source: no defaults here); the second
    block is what the caller wires in from other sections; the third is off unless given."""

    backend: str
    timestep: float
    substeps: int
    integrator: str
    max_boxes: int
    max_furniture: int
    box_density: float
    waypoint_radius: float
    guidance_offset_max: float
    episode_steps: int
    fall_height: float
    fall_height_head: float
    amp_history: int
    rsi_fraction: float
    gait: G.GaitParams
    pickup: PK.PickupParams
    grip: GR.GripParams
    self_collision: bool
    task_mode: str
    lift_threshold: float
    near_radius: float
    hold_radius: float
    at_target: float
    place_xy: float
    place_z: float
    place_speed: float
    follow_dropped: bool
    rewards: R.RewardParams

    num_envs: int                 # llc.ppo.num_envs, or the caller's count
    latent_dim: int               # llc.latent.dim

    reward_weights: dict = field(default_factory=dict)  # llc.<stage>.reward_weights; empty = no task reward (envs not trained on)
    threads: int = 0              # run.threads
    assist: AssistParams | None = None        # llc.<stage>.assist, LLC training only; None = off
    stall_seconds: float = 0.0    # llc.<stage>.stall_seconds, LLC training only; 0 = off
    start_jitter: StartJitter | None = None   # evaluate.start_jitter; None = the tasks' own start poses
    seconds_per_object: float = 0.0  # > 0: an episode lasts this long per object of its task (macro envs); 0: episode_steps
    seed: int = 0

    def __post_init__(self):
        self.gait = _typed(G.GaitParams, self.gait, "sim.gait")
        self.pickup = _typed(PK.PickupParams, self.pickup, "sim.pickup")
        if self.pickup.enabled and self.gait.speed <= 0:
            raise LucidError("sim.pickup.enabled needs the gait prior, whose action is a residual on a reference: "
                             "set sim.gait.speed > 0 or sim.pickup.enabled false")
        self.grip = _typed(GR.GripParams, self.grip, "sim.grip")
        if self.grip.enabled and self.grip.release < self.grip.reach:
            raise LucidError(f"sim.grip.release ({self.grip.release}) is below sim.grip.reach ({self.grip.reach}): a grip "
                             "would let go the step it starts; set release above reach (the cpu profile: 0.25 and 0.15)")
        self.rewards = _typed(R.RewardParams, self.rewards, "sim.rewards")
        self.assist = _typed(AssistParams, self.assist, "llc.<stage>.assist")
        self.start_jitter = _typed(StartJitter, self.start_jitter, "evaluate.start_jitter")

    @classmethod
    def from_config(cls, sim: dict, **wiring) -> "EnvConfig":
        """From a loaded `sim:` section (load_config's, so every key is there) plus the wired-in
        fields and any overrides of sim keys by keyword."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(sim) - names)
        if unknown:
            raise LucidError(f"sim.{unknown[0]}: no EnvConfig field reads it; add it to EnvConfig or remove it from base.yaml")
        optional = {f.name for f in fields(cls) if f.default is not MISSING or f.default_factory is not MISSING}
        missing = sorted(names - set(sim) - set(wiring) - optional)
        if missing:
            raise LucidError(f"EnvConfig: no value for {', '.join(missing)}; pass a sim section from load_config "
                             "(configs/base.yaml has every key) and num_envs, latent_dim")
        return cls(**{**sim, **wiring})


class LlcEnv(VecEnv):
    """rsl-rl VecEnv of num_envs humanoid scenes; see the module docstring for the layout."""

    def __init__(self, cfg: EnvConfig, tasks: list[dict],
                 rsi_sampler: Callable[[int, np.random.Generator], dict] | None = None,
                 device: str = "cpu"):
        if not tasks:
            raise LucidError("env: no tasks given; pass at least one task spec")
        if cfg.task_mode not in TASK_MODES:
            raise LucidError(f"env task_mode {cfg.task_mode!r}: use one of {', '.join(TASK_MODES)}")
        self.cfg = cfg
        self.device = device  # where rsl-rl finds the env's tensors; the warp backend's device overrides it
        self.num_envs = n = int(cfg.num_envs)
        self.num_actions = H.NUM_HINGES
        self.max_episode_length = int(cfg.episode_steps)
        self.rsi_sampler = rsi_sampler
        self.rng = np.random.default_rng(cfg.seed)
        self.reward_weights = R.check_weights(cfg.reward_weights)

        _route_mujoco_warnings()
        self.model, self.layout = build_scene(cfg.max_boxes, cfg.max_furniture,
                                              timestep=cfg.timestep, integrator=cfg.integrator,
                                              self_collision=cfg.self_collision)
        self.backend: Backend = make_backend(cfg.backend, self.model, n, cfg.threads)
        self._bind()
        if not self._numpy:
            self.device = str(self._device)
        xp, zeros = self.xp, self._zeros
        self.horizon = self._put(np.full(n, self.max_episode_length, dtype=np.int64))  # per-env time limit, control steps
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self._device or "cpu")
        self._ep = self.episode_length_buf.numpy() if self._numpy else self.episode_length_buf  # the same counts, env arrays
        self._load_tasks(tasks)
        self._allocate_task_arrays()

        M = cfg.max_boxes
        self.task_index = np.arange(n) % len(self.tasks)  # host: resets draw and gather tasks there
        # each env's progress; moved on by TS.advance in step
        self.task = TS.TaskState.zeros(n, M, like=None if self._numpy else self._qpos)
        self._task_th = TS.Thresholds(cfg.lift_threshold, cfg.place_xy, cfg.place_z, cfg.place_speed, cfg.waypoint_radius,
                                      cfg.follow_dropped)
        self.offset = zeros((n, 2))
        self.gate = xp.ones(n, dtype=xp.bool, device=self._device)
        self.latent = torch.zeros(n, cfg.latent_dim, device=self._device or "cpu")
        self.amp_hist = xp.zeros((n, cfg.amp_history, AMP_FEATURE_DIM), dtype=xp.float32, device=self._device)
        self.diverged_total = 0
        self._geom_task = np.full(n, -1)
        self._offset_pd, self._scale_pd = self._put(H.pd_offset()), self._put(H.pd_scale())
        dt = cfg.timestep * cfg.substeps
        speed = cfg.gait.speed
        self._gait = G.gait_cycle(speed, dt, cfg.gait.steer) if speed > 0 else None
        if self._gait is not None and not self._numpy:
            self._gait = self._gait.on(self._qpos)
        self._gait_speed = speed
        self._gait_stop = cfg.gait.stop_radius
        self._gait_rate = dt / max(cfg.gait.blend_seconds, dt)
        self._phase, self._gait_w = zeros(n), zeros(n)
        self.pickup = PK.PickupState.idle(n, cfg.pickup, dt, like=None if self._numpy else self._qpos) \
            if cfg.pickup.enabled and cfg.max_boxes else None
        self._observe_pickup = self.pickup is not None and cfg.pickup.observe
        limits = H.hinge_ranges()
        self._limits = (self._put(limits[:, 0]), self._put(limits[:, 1]))
        self._assisted = self._put(np.arange(n) < (round(n * cfg.assist.fraction) if cfg.assist else 0))
        self._assist_on = bool(xp.any(self._assisted))  # decided once, not per step
        self._grip = cfg.grip if cfg.grip.enabled else None  # off: friction alone
        self._held = zeros(n, dtype=xp.bool)      # grip assist: box clamped between the hands
        self._grip_offset = zeros((n, 3))          # its centre - hands' midpoint at grip, heading frame
        self._held_obj = zeros(n, dtype=xp.int64)  # the active index it was gripped under
        if self._assist_on or self._grip is not None:
            self._xfrc = self.backend.view("xfrc_applied")
        if self._assist_on:
            self._mass = float(self.model.body_subtreemass[H.ROOT_BODY_ID])
            self._assist_fade = 1.0
        # steps since the humanoid came near its active object without lifting it (0: not yet near)
        self._stall = zeros(n, dtype=xp.int64)
        self._stall_limit = round(cfg.stall_seconds / dt) if cfg.stall_seconds > 0 and cfg.max_boxes else 0
        self._reset_envs(np.arange(n))
        if cfg.seconds_per_object > 0:
            self.max_episode_length = int(MS.episode_horizon(cfg.seconds_per_object, self._T_nmove.max(), cfg.timestep * cfg.substeps))
        self._S = self._read()
        self._obs = self._observations(self._S)

    # ---------------------------------------------------------------- public API
    def get_observations(self) -> TensorDict:
        return self._obs

    def reset(self) -> TensorDict:
        """Reset every env; return the observations."""
        self._reset_envs(np.arange(self.num_envs))
        self._S = self._read()
        self._obs = self._observations(self._S)
        return self._obs

    def set_latent(self, z) -> None:
        """Set the skill latent z (n, latent_dim) shown in the `latent` group."""
        z = torch.as_tensor(z, dtype=torch.float32).reshape(self.num_envs, -1).to(self.latent.device)
        if z.shape[1] != self.cfg.latent_dim:
            raise LucidError(f"set_latent: z has {z.shape[1]} dims, the env expects "
                             f"{self.cfg.latent_dim} (llc.latent.dim)")
        self.latent = z.clone()
        self._obs["latent"] = self.latent.clone()

    def set_guidance(self, offset=None, gate=None) -> None:
        """HLC guidance p^g: 2-D waypoint offset (n, 2) in metres (clipped to norm
        guidance_offset_max) and the waypoint-advance gate (n,) bool (True = may advance)."""
        xp = self.xp
        if offset is not None:
            off = xp.reshape(self._put(np.asarray(torch.as_tensor(offset).cpu(), float)), (self.num_envs, 2))
            norm = xp.linalg.vector_norm(off, axis=-1, keepdims=True)
            cap = self.cfg.guidance_offset_max
            self.offset = off * xp.clip(cap / xp.clip(norm, min=1e-9), max=1.0)
        if gate is not None:
            self.gate = xp.reshape(self._put(np.asarray(torch.as_tensor(gate).cpu()).astype(bool)), (self.num_envs,))

    def step(self, actions: torch.Tensor):
        xp = self.xp
        if self._numpy:
            a = np.asarray(actions.detach().cpu(), dtype=np.float64)
        else:
            a = actions.detach().to(device=self._device, dtype=self._qpos.dtype)
        a = xp.clip(xp.nan_to_num(a, nan=0.0), -1.0, 1.0)  # a NaN action must not reach the PD targets
        if self._gait is None:
            self._hinge_ctrl[:] = self._offset_pd + self._scale_pd * a
        else:  # a residual on the gait reference, kept inside the joint ranges
            ref = self._gait.reference(self._phase, self._gait_w, self._steer(self._S))
            if self.pickup is not None:
                ref = self.pickup.reference(ref, self._gait.stand)
                if self.cfg.pickup.residual != 1.0:
                    a[self.pickup.under_way & ~self.pickup.backward] *= self.cfg.pickup.residual
                if self.cfg.pickup.setdown_residual != 1.0:
                    a[self.pickup.backward] *= self.cfg.pickup.setdown_residual
                if self.cfg.pickup.carry_residual != 1.0:
                    a[self.pickup.carrying] *= self.cfg.pickup.carry_residual
            self._hinge_ctrl[:] = xp.clip(ref + self._scale_pd * a, *self._limits)
        root_prev = xp.asarray(self._S["root_pos"], copy=True)  # the read may view the sim's buffers
        if self._grip is not None:
            self._grip_update(self._S)
        if self._assist_on or bool(xp.any(self._held)):  # forces follow the state every substep
            fade = self._assist_push(self._S) if self._assist_on else 0.0
            failed = np.zeros(self.num_envs, dtype=bool)
            for _ in range(self.cfg.substeps):
                if self._assist_on:
                    self._assist_balance(fade)
                self._grip_apply()
                failed |= self.backend.step(1)
            self._grip_apply(release_all=True)
        else:
            failed = self.backend.step(self.cfg.substeps)
        S = self._read()
        bad = self._put(failed) | self._invalid(S)

        ep = self._ep
        ep += 1
        prog = self._progress(S)
        rew, terms = R.compute(self._reward_state(S, prog, root_prev), self.reward_weights,
                               self.cfg.rewards)
        fell = self._fallen(S) & (ep > 1)
        stalled = self._stalled(S, prog)
        time_out = (ep >= self.horizon) | bad
        done = fell | stalled | time_out
        rew = xp.where(bad, 0.0, rew)

        feats = self._amp_features(S)
        feats[bad] = 0.0
        self.amp_hist[:, 1:] = xp.asarray(self.amp_hist[:, :-1], copy=True)  # torch refuses overlapping copies
        self.amp_hist[:, 0] = feats
        amp_obs = self._torch(xp.reshape(self.amp_hist, (self.num_envs, -1)), copy=True)

        if self.pickup is not None:
            self.pickup.step(self._box_view(S, self._rows), self._held, self._gait_w <= 0.0)
        if self._gait is not None:
            self._advance_gait(S)
        ids = self._host(done).nonzero()[0]
        if len(ids):
            S = self._patch(S, self._put(ids), self._reset_envs(ids))
        self._S = S
        self._obs = self._observations(S)
        means = {"/sim/diverged": bad, "/sim/falls": fell, "/sim/placed": xp.sum(self.task.placed, axis=1)}
        if self._stall_limit:
            means["/sim/stalled"] = stalled
        if self._grip is not None:
            means["/sim/gripping"] = self._held
        if self.pickup is not None:  # envs under a pick-up or set-down, and carrying
            means["/sim/picking"] = self.pickup.under_way
            means["/sim/carrying"] = self.pickup.carrying
        means.update({f"/reward/{name}": value for name, value in terms.items()})
        # one host transfer for every logged mean
        values = self._host(xp.stack([xp.mean(xp.astype(v, self._qpos.dtype)) for v in means.values()])).tolist()
        log = dict(zip(means, values))
        n_bad = round(log["/sim/diverged"] * self.num_envs)
        log["/sim/diverged"] = float(n_bad)
        self.diverged_total += n_bad
        extras = {
            "time_outs": self._torch(time_out, copy=True),
            "terminated": self._torch(fell | stalled),
            "diverged": self._torch(bad, copy=True),
            "amp_obs": amp_obs,
            "log": log,
        }
        rewards = self._torch(xp.astype(rew, xp.float32))
        return self._obs, rewards, self._torch(xp.astype(done, xp.int64)), extras

    def macro_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(s^c (n, 19), s^f (n, 5 + max_boxes)) of the current state, NumPy (the macro level
        runs on the host); see macro_state.py."""
        S = {k: self._host(v) for k, v in self._S.items()}
        h = self._host
        i = np.arange(self.num_envs)
        active, placed, n_move = h(self.task.active), h(self.task.placed), h(self._n_move)
        nxt = np.minimum(active + 1, self.cfg.max_boxes - 1)
        return MS.compute(
            root_pos=S["root_pos"], root_vel=S["root_vel"], root_up=S["bmat"][:, 0, 2, 2],
            yaw=S["yaw"], obj_pos=S["obj_pos"], obj_vel=S["obj_lin"],
            obj_start_z=h(self.task.obj_start_z), goal_pos=h(self._goal_pos)[i, active],
            waypoint=h(self._waypoint()), hands_mid=S["bpos"][:, list(H.HAND_IDX)].mean(axis=1),
            next_pos=S["box_pos"][i, nxt], has_next=active + 1 < n_move,
            placed=placed, all_done=placed.sum(axis=1) >= n_move,
            time_frac=h(self._ep) / h(self.horizon),
            near_radius=self.cfg.near_radius, lift_threshold=self.cfg.lift_threshold,
            hold_radius=self.cfg.hold_radius, at_target=self.cfg.at_target)

    def place_humanoid(self, ids: np.ndarray, qpos: np.ndarray, wp_index: np.ndarray) -> None:
        """Put the humanoids of envs ids (host indices) at rest in the poses qpos (k, humanoid nq),
        their guidance at waypoints wp_index (k,) of the active object; objects stay where they
        are. The favourable-pose handoff of the baselines (evaluation/handoff.py)."""
        rows = self._put(np.asarray(ids, dtype=np.int64))
        self._qpos[rows, :H.NQ] = self._put(qpos)
        self._qvel[rows, :H.NV] = 0.0
        self.task.wp_index[rows] = self._put(np.asarray(wp_index, dtype=np.int64))
        self.backend.forward(np.asarray(ids, dtype=np.int64))

    def skill_state(self) -> dict[str, torch.Tensor]:
        """The oracle's arguments (llc/oracle.py oracle_skill) for every env: float32 torch on the
        env's device, read from the current state without the copies of state()."""
        xp, S, i, act = self.xp, self._S, self._rows, self.task.active
        f32 = lambda a: self._torch(xp.astype(a, xp.float32))  # noqa: E731
        return {"root_pos": f32(S["bpos"][:, 0]), "hands_pos": f32(S["bpos"][:, list(H.HAND_IDX)]),
                "object_pos": f32(S["obj_pos"]), "object_rest_z": f32(self.task.obj_start_z),
                "goal_pos": f32(self._goal_pos[i, act]), "placed": self._torch(self.task.placed[i, act]),
                "prev_object_pos": f32(self.task.prev_pos), "has_prev": self._torch(xp.asarray(self.task.has_prev, copy=True))}

    def state(self) -> dict:
        """World-frame snapshot for recording, metrics and planners (NumPy copies)."""
        S = self._S
        state = {"qpos": self._qpos, "body_pos": S["bpos"],
                 "body_quat": self._xquat[:, 1:16], "box_pos": S["box_pos"],
                 "box_quat": self._qpos[:, self._box_qadr[:, 3:7]],
                 "box_size": self._box_size, "box_active": self._box_active,
                 "goal_pos": self._goal_pos, "active": self.task.active,
                 "placed": self.task.placed, "n_move": self._n_move,
                 "waypoint": self._waypoint(), "task_index": self.task_index,
                 "furniture_pos": self._mocap_pos[:, self._furn_mocap_ids],
                 "furniture_size": self._furn_size,
                 "prev_object_pos": self.task.prev_pos, "has_prev": self.task.has_prev}
        return {k: np.array(self._host(v), copy=True) for k, v in state.items()}

    def state_dict(self) -> dict:
        """Everything the next step depends on, for an exact resume (llc/resume.py): the physics
        rows (they cover the live views made in _bind) and every other array, tensor, random
        generator and number of this env. The task tables and config come from the constructor.
        None where the physics backend cannot export its state (warp)."""
        physics = self.backend.get_state()
        if physics is None:
            return None
        return {"physics": physics, "attrs": copy_state(self, skip=self._views), "task": copy_state(self.task),
                "pickup": None if self.pickup is None else copy_state(self.pickup)}

    def load_state_dict(self, state: dict) -> None:
        """Back to state_dict's point: per-env arrays, each env's task geometry, the physics."""
        load_state(self, state["attrs"])
        load_state(self.task, state["task"])
        if self.pickup is not None:
            load_state(self.pickup, state["pickup"])
        ids = np.arange(self.num_envs)
        write_geometry(self.backend.model_field, self.layout, ids, [self.slots[t] for t in self._geom_task])
        self.backend.set_const(ids)
        self.backend.set_state(state["physics"])
        self.backend.forward()
        self._S = self._read()
        self._obs = self._observations(self._S)

    # ---------------------------------------------------------------- tasks
    def _load_tasks(self, tasks: list[dict]) -> None:
        cfg = self.cfg
        self.tasks = list(tasks)
        self.slots = [task_slots(t, cfg.max_boxes, cfg.max_furniture, cfg.box_density)
                      for t in self.tasks]
        T, M = len(self.slots), cfg.max_boxes
        P = max(max((len(a) + len(b) for a, b in zip(s.plan_pre, s.plan_post)), default=1)
                for s in self.slots)
        self._T_paths = np.zeros((T, M, P, 2))
        self._T_npre = np.ones((T, M), dtype=np.int64)
        self._T_nlast = np.zeros((T, M), dtype=np.int64)
        for t, s in enumerate(self.slots):
            for k, (pre, post) in enumerate(zip(s.plan_pre, s.plan_post)):
                path = np.concatenate([pre, post])
                self._T_paths[t, k, :len(path)] = path
                self._T_paths[t, k, len(path):] = path[-1]
                self._T_npre[t, k] = len(pre)
                self._T_nlast[t, k] = len(path) - 1
        self._T_goal = np.stack([s.box_goal_pos for s in self.slots])
        self._T_goal_mat = K.quat_to_mat(np.stack([s.box_goal_quat for s in self.slots]))
        self._T_nmove = np.array([s.n_move for s in self.slots])
        self._T_box_size = np.stack([s.box_size for s in self.slots])
        self._T_box_active = np.stack([s.box_active for s in self.slots])
        self._T_box_mass = np.stack([s.box_mass for s in self.slots])
        self._T_box_q = np.concatenate([np.stack([s.box_init_pos for s in self.slots]),
                                        np.stack([s.box_init_quat for s in self.slots])], axis=-1)
        self._T_furn_size = np.stack([s.furn_size for s in self.slots])
        self._T_furn_pos = np.stack([s.furn_pos for s in self.slots])
        self._T_furn_quat = np.stack([s.furn_quat for s in self.slots])
        self._T_robot = np.stack([s.robot_pos for s in self.slots])
        self._T_yaw = K.heading(np.stack([s.robot_quat for s in self.slots]))
        self._default_qpos = H.default_qpos()

    # ---------------------------------------------------------------- arrays
    def _put(self, a) -> np.ndarray:
        """Host values as the env's arrays: themselves on NumPy; on torch, a tensor on the env's
        device (floats in the physics dtype)."""
        a = np.asarray(a)
        if self._numpy:
            return a
        t = torch.from_numpy(np.ascontiguousarray(a))
        return t.to(device=self._device, dtype=self._qpos.dtype if t.is_floating_point() else None)

    def _host(self, a) -> np.ndarray:
        """An env array as NumPy (itself on NumPy; a host copy of a tensor)."""
        return a if self._numpy else a.detach().cpu().numpy()

    def _torch(self, a, copy: bool = False) -> torch.Tensor:
        """An env array as the torch tensor rsl-rl receives (on the env's device)."""
        if self._numpy:
            return torch.from_numpy(a.copy() if copy else a)
        return a.clone() if copy else a

    def _zeros(self, shape, dtype=None):
        """Zeros in the env's arrays (floats in the physics dtype)."""
        return self.xp.zeros(shape, dtype=self._qpos.dtype if dtype is None else dtype, device=self._device)

    # ---------------------------------------------------------------- physics views
    def _bind(self) -> None:
        before = set(vars(self))
        b = self.backend
        self._qpos, self._qvel, self._ctrl = b.view("qpos"), b.view("qvel"), b.view("ctrl")
        self.xp = namespace(self._qpos)
        self._numpy = isinstance(self._qpos, np.ndarray)
        self._device = None if self._numpy else self._qpos.device
        self._hinge_ctrl = self._ctrl[:, :H.NUM_HINGES]
        self._mocap_pos, self._mocap_quat = b.view("mocap_pos"), b.view("mocap_quat")
        self._xpos, self._xmat, self._xquat = b.view("xpos"), b.view("xmat"), b.view("xquat")
        self._cvel, self._com = b.view("cvel"), b.view("subtree_com")
        self._sensor, self._force = b.view("sensordata"), b.view("actuator_force")
        L = self.layout
        # layout index tables as the env's arrays (an index on a device lives there)
        put = self._put
        self._rows = put(np.arange(self.num_envs))
        self._box_qadr = put(L.box_qpos_adr[:, None] + np.arange(7))
        self._box_vadr = put(L.box_qvel_adr[:, None] + np.arange(6))
        self._box_qpos_adr = put(L.box_qpos_adr)
        self._box_body_ids, self._furn_mocap_ids = put(L.box_body_ids), put(L.furn_mocap_ids)
        self._hand_ids = put(L.body_ids[list(H.HAND_IDX)])
        self._fall_body_idx, self._fall_sensor_adr = put(L.fall_body_idx), put(L.fall_sensor_adr)
        self._corners = put(_CORNERS)
        self._body_sl = slice(1, 1 + H.NUM_BODIES)
        self._fall_thresh = put(np.where(
            np.array(L.fall_body_idx) == H.HEAD_IDX, self.cfg.fall_height_head,
            self.cfg.fall_height))
        self._views = frozenset(set(vars(self)) - before)  # live physics views and layout constants

    def _read(self, ids: np.ndarray | None = None) -> dict:
        """Derived quantities of the current physics state (rows ids, or all)."""
        xp = self.xp
        sel = slice(None) if ids is None else ids
        qpos, qvel = self._qpos[sel], self._qvel[sel]
        n = qpos.shape[0]
        root_pos = qpos[:, :3]
        root_quat = qpos[:, 3:7]
        yaw = K.heading(root_quat)
        bpos = self._xpos[sel, self._body_sl]
        bmat = xp.reshape(self._xmat[sel, self._body_sl], (n, H.NUM_BODIES, 3, 3))
        cv = self._cvel[sel, self._body_sl]
        bang = cv[..., :3]
        r = bpos - self._com[sel, 1][:, None]  # velocity at the body origin: v_com + w x r
        blin = cv[..., 3:] + xp.stack([bang[..., 1] * r[..., 2] - bang[..., 2] * r[..., 1],
                                       bang[..., 2] * r[..., 0] - bang[..., 0] * r[..., 2],
                                       bang[..., 0] * r[..., 1] - bang[..., 1] * r[..., 0]], axis=-1)
        L = self.layout
        M = L.n_boxes
        act = self.task.active[sel]
        rows = self._rows if ids is None else ids
        if M:
            bq = xp.take_along_axis(qpos, self._box_qadr[act], axis=1)
            bv = xp.take_along_axis(qvel, self._box_vadr[act], axis=1)
            omat = xp.reshape(self._xmat[rows, self._box_body_ids[act]], (n, 3, 3))
            box_pos = qpos[:, self._box_qadr[:, :3]]
        else:
            bq, bv = self._zeros((n, 7)), self._zeros((n, 6))
            omat, box_pos = xp.tile(xp.eye(3, dtype=qpos.dtype, device=self._device)[None], (n, 1, 1)), self._zeros((n, 0, 3))
        return {
            "root_pos": root_pos, "root_quat": root_quat, "yaw": yaw,
            "cos": xp.cos(yaw), "sin": xp.sin(yaw),
            "root_vel": qvel[:, :3], "bpos": bpos, "bmat": bmat, "blin": blin, "bang": bang,
            "hinge_pos": qpos[:, 7:35], "hinge_vel": qvel[:, 6:34],
            "obj_pos": bq[:, :3], "obj_mat": omat, "obj_lin": bv[:, :3],
            "obj_ang": xp.einsum("nij,nj->ni", omat, bv[:, 3:]),
            "box_pos": box_pos,
            "contact": self._sensor[sel][:, self._fall_sensor_adr],
            "power": xp.sum(xp.abs(self._force[sel] * qvel[:, 6:34]), axis=1),
            # NaN propagates through the sum, so one isfinite covers both arrays
            "finite": xp.isfinite(xp.sum(qpos, axis=1) + xp.sum(qvel, axis=1)),
            "qvel_max": xp.max(xp.abs(qvel), axis=1),
        }

    def _patch(self, S: dict, ids: np.ndarray, fresh: dict) -> dict:
        """S with rows ids replaced by their fresh read (after those envs were reset)."""
        out = {}
        for k, v in S.items():
            v = self.xp.asarray(v, copy=True)
            v[ids] = fresh[k]
            out[k] = v
        return out

    def _invalid(self, S: dict) -> np.ndarray:
        xp = self.xp
        return (~S["finite"]) | (S["qvel_max"] > _MAX_QVEL) | \
            (xp.max(xp.abs(S["root_pos"][:, :2]), axis=1) > _MAX_ROOT_XY)

    def _fallen(self, S: dict) -> np.ndarray:
        low = S["bpos"][:, self._fall_body_idx, 2] < self._fall_thresh
        return self.xp.any(low & (S["contact"] > 0), axis=1)

    # ---------------------------------------------------------------- task progress
    def _stalled(self, S: dict, prog: TS.Events) -> np.ndarray:
        """Envs whose humanoid came within near_radius of its active object stall_seconds ago and
        has not lifted it since: ended without a bootstrap, so standing at a box stops paying (every
        run from the resume point drifted from lifting to standing: docs/BENCHMARKS.md). The clock
        keeps running once started, whether or not the humanoid stays near; a lift or a new active
        object stops it."""
        xp = self.xp
        if not self._stall_limit:
            return self._zeros(self.num_envs, dtype=xp.bool)
        near = xp.linalg.vector_norm(S["obj_pos"][:, :2] - S["root_pos"][:, :2], axis=-1) < self.cfg.near_radius
        counting = (near | (self._stall > 0)) & ~prog.placed_active
        self._stall = xp.where(prog.lifted | prog.switched | ~counting, 0, self._stall + 1)
        return self._stall > self._stall_limit

    def _waypoint(self) -> np.ndarray:
        return self._paths[self._rows, self.task.active, self.task.wp_index] + self.offset

    def _progress(self, S: dict) -> TS.Events:
        """Move each env's task on (sim/task_state.advance); envs whose active object changed
        have it re-read into S, so observations, rewards and the macro state follow it."""
        xp, L = self.xp, self.layout
        box_z = self._qpos[:, self._box_qpos_adr + 2] if L.n_boxes else self._zeros((self.num_envs, 0))
        self.task, events = TS.advance(
            self.task, paths=self._paths, npre=self._npre, nlast=self._nlast, goal_pos=self._goal_pos,
            n_move=self._n_move, obj_pos=S["obj_pos"], obj_speed=xp.linalg.vector_norm(S["obj_lin"], axis=-1),
            feet_xy=xp.mean(S["bpos"][:, list(H.FOOT_IDX), :2], axis=1), box_z=box_z,
            offset=self.offset, gate=self.gate, th=self._task_th)
        if self._task_th.follow_dropped and bool(xp.any(events.dropped)):  # the guidance goes back to where the dropped box lies
            j = xp.nonzero(events.dropped)[0]
            act = self.task.active[j]
            self._paths[j, act, self._npre[j, act] - 1] = S["obj_pos"][j, :2]
        if bool(xp.any(events.switched)):
            self._refresh_active(S, xp.nonzero(events.switched)[0])
        return events

    def _refresh_active(self, S: dict, j: np.ndarray) -> None:
        """Re-read the active object's state for envs j after their active index changed."""
        fresh = self._read(j)
        for k in ("obj_pos", "obj_mat", "obj_lin", "obj_ang"):
            S[k] = self.xp.asarray(S[k], copy=True)
            S[k][j] = fresh[k]

    def _reward_state(self, S: dict, prog: TS.Events, root_prev: np.ndarray) -> R.RewardState:
        xp, i = self.xp, self._rows
        return R.RewardState(
            root_pos=S["root_pos"], root_vel=S["root_vel"], root_prev=root_prev,
            heading=xp.stack([S["cos"], S["sin"]], axis=-1), dt=self.cfg.timestep * self.cfg.substeps,
            hands_pos=S["bpos"][:, list(H.HAND_IDX)], obj_pos=S["obj_pos"], obj_mat=S["obj_mat"],
            obj_half=0.5 * self._box_size[i, self.task.active] if self.layout.n_boxes else self._zeros((self.num_envs, 3)),
            obj_vel=S["obj_lin"],
            obj_init_pos=xp.concat([S["obj_pos"][:, :2], self.task.obj_start_z[:, None]], axis=1),
            goal_pos=self._goal_pos[i, self.task.active], waypoint=self._waypoint(),
            in_post=prog.in_post, lifted=prog.lifted, placed=prog.placed_active,
            just_placed=prog.just_placed, prev_pos=self.task.prev_pos, has_prev=self.task.has_prev,
            power=S["power"])

    # ---------------------------------------------------------------- observations
    def _amp_features(self, S: dict) -> np.ndarray:
        """(n, 125) float32 of the state rows S (motion/amp_features.py)."""
        return amp_features(S["root_pos"], S["root_quat"], S["root_vel"], S["bang"][:, 0],
                            S["hinge_pos"], S["hinge_vel"], S["bpos"][:, list(H.KEY_BODY_IDX)])

    def _observations(self, S: dict) -> TensorDict:
        xp = self.xp
        n = S["root_pos"].shape[0]
        c, s = S["cos"][:, None], S["sin"][:, None]
        root = S["root_pos"]
        i = self._rows
        act = self.task.active
        omat, gmat = S["obj_mat"], self._goal_mat[i, act]
        half = self._box_size[i, act] * 0.5
        corners = S["obj_pos"][:, None] + xp.einsum("nij,nkj->nki", omat, self._corners[None] * half[:, None])
        # every world vector of obs[1:271], in layout order, turned into the heading frame at once
        vecs = xp.concat([
            S["bpos"][:, 1:] - root[:, None],                          # 14 body positions
            xp.reshape(xp.swapaxes(S["bmat"][..., ::2], -1, -2), (n, 30, 3)),  # 15 x 2 axes (x, z)
            S["blin"], S["bang"],                                       # 15 + 15 velocities
            (S["obj_pos"] - root)[:, None], xp.swapaxes(omat[..., ::2], -1, -2),
            S["obj_lin"][:, None], S["obj_ang"][:, None], corners - root[:, None],
            (self._goal_pos[i, act] - root)[:, None], xp.swapaxes(gmat[..., ::2], -1, -2),
        ], axis=1)  # (n, 90, 3)
        obs = xp.empty((n, CRITIC_DIM), dtype=xp.float32, device=self._device)
        body = obs[:, 1:271].reshape(n, 90, 3)  # a view on NumPy and torch alike (unit last stride)
        body[..., 0] = c * vecs[..., 0] + s * vecs[..., 1]
        body[..., 1] = c * vecs[..., 1] - s * vecs[..., 0]
        body[..., 2] = vecs[..., 2]
        obs[:, 0] = root[:, 2]
        wp = self._waypoint() - root[:, :2]
        c, s = c[:, 0], s[:, 0]
        obs[:, 271] = c * wp[:, 0] + s * wp[:, 1]
        obs[:, 272] = -s * wp[:, 0] + c * wp[:, 1]
        obs[:, 273:276] = self._box_size[i, act]
        obs[:, 276] = S["obj_pos"][:, 2] - self.task.obj_start_z
        obs[:, 277] = xp.sum(self.task.placed, axis=1) / xp.clip(self._n_move, min=1)
        obs[:, 278] = self._ep / self.horizon
        obs = xp.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        priors = []  # the priors' fields close the policy group: the gait's, then the pick-up's
        if self._gait is not None:
            angle = 2 * np.pi * self._phase[:, None]
            priors.append(xp.astype(xp.concat([xp.sin(angle), xp.cos(angle), self._gait_w[:, None]], axis=1), xp.float32))
        if self._observe_pickup:
            priors.append(self.pickup.observation())
        if priors:
            obs = xp.concat([obs[:, :POLICY_DIM], *priors, obs[:, POLICY_DIM:]], axis=1)
        critic = self._torch(obs)
        policy_dim = POLICY_DIM + sum(p.shape[1] for p in priors)
        return TensorDict({"policy": critic[:, :policy_dim], "latent": self.latent.clone(),
                           "critic": critic}, batch_size=[n])

    # ---------------------------------------------------------------- resets
    def _reset_envs(self, ids: np.ndarray) -> dict:
        """Reset envs ids (host NumPy indices): drawn and composed on the host, written into the
        env's arrays; returns their fresh read (rows of _read)."""
        cfg, L, put = self.cfg, self.layout, self._put
        k = len(ids)
        dev_ids = put(ids)
        if cfg.task_mode == "random":
            self.task_index[ids] = self.rng.integers(len(self.tasks), size=k)
        tix = self.task_index[ids]
        self._gather_task(ids, tix)
        # reshape slots only where the task changed (mj_setConst costs ~0.2 ms per env)
        changed = self._geom_task[ids] != tix
        if changed.any():
            cids = ids[changed]
            write_geometry(self.backend.model_field, L, cids, [self.slots[t] for t in tix[changed]])
            self.backend.set_const(cids)
            self._geom_task[cids] = tix[changed]
        self.backend.reset(ids)

        # humanoid: default pose at the task's start, facing its heading
        qpos = np.tile(self._default_qpos, (k, 1))
        qvel = np.zeros((k, H.NV))
        robot, yaw = self._T_robot[tix], self._T_yaw[tix]
        box_q = self._T_box_q[tix]                               # (k, M, 7) pos + wxyz
        if cfg.start_jitter:
            robot, yaw, box_q = self._jitter(robot, yaw, box_q)
        qpos[:, :2] = robot[:, :2]
        qpos[:, 3:7] = K.yaw_quat(yaw)
        box_v = np.zeros((k, L.n_boxes, 6))                      # world lin, world ang
        history = None
        if self.rsi_sampler is not None and cfg.rsi_fraction > 0:
            use = np.flatnonzero(self.rng.random(k) < cfg.rsi_fraction)
            if len(use):
                # the side the clip's hands close on: its box's y (lateral) extent, where the
                # largest side put a third of the fetch starts' hands 0.16 m off the faces
                sides = self._T_box_size[tix, 0, 1] if L.n_boxes else None
                goal = self._T_goal[tix, 0] if L.n_boxes else None
                history = self._apply_rsi(use, qpos, qvel, robot, yaw, box_q, box_v, sides, goal)
        xp = self.xp
        self._qpos[dev_ids, :H.NQ] = put(qpos)
        self._qvel[dev_ids, :H.NV] = put(qvel)
        if L.n_boxes:
            if history is not None or box_v.any():  # free-joint angular qvel is body-frame
                rot_inv = np.swapaxes(K.quat_to_mat(box_q[..., 3:]), -1, -2)
                box_v[..., 3:] = np.einsum("nkij,nkj->nki", rot_inv, box_v[..., 3:])
            self._qpos[dev_ids[:, None, None], self._box_qadr[None]] = put(box_q)
            self._qvel[dev_ids[:, None, None], self._box_vadr[None]] = put(box_v)
        if L.n_furniture:
            furn = self._furn_mocap_ids
            self._mocap_pos[dev_ids[:, None], furn] = put(self._T_furn_pos[tix])
            self._mocap_quat[dev_ids[:, None], furn] = put(self._T_furn_quat[tix])
        self._hinge_ctrl[dev_ids] = put(qpos[:, 7:])  # PD targets hold the initial pose
        if self._gait is not None:  # the stride frame nearest the start pose; walking if it moves
            self._phase[dev_ids] = self._gait.phase_of(put(qpos[:, 7:]))
            self._gait_w[dev_ids] = put(np.clip(np.linalg.norm(qvel[:, :2], axis=-1) / self._gait_speed, 0.0, 1.0))
        self.backend.forward(ids)

        self._ep[dev_ids] = 0
        self._stall[dev_ids] = 0
        self.offset[dev_ids] = 0.0
        self.gate[dev_ids] = True
        self._held[dev_ids] = False
        # lift is measured from the task's resting height (an RSI box may start in the hands)
        self.task.reset(dev_ids, put(self._T_box_q[tix, 0, 2] if L.n_boxes else np.zeros(k)))
        # AMP history restarts from the initial state (or the sampler's reference history)
        fresh = self._read(dev_ids)
        if L.n_boxes:  # a reference-state start beside or carrying its box picks up the guidance there
            obj = fresh["obj_pos"]
            npre, nlast = self._npre[dev_ids, 0], self._nlast[dev_ids, 0]
            self.task.wp_index[dev_ids] = TS.start_waypoint(
                npre, nlast, obj[:, 2] - self.task.obj_start_z[dev_ids] > cfg.lift_threshold,
                xp.linalg.vector_norm(obj[:, :2] - fresh["root_pos"][:, :2], axis=-1) < cfg.near_radius,
                TS.nearest_post(self._paths[dev_ids, 0], npre, nlast, obj))
        if self.pickup is not None:
            self.pickup.reset(dev_ids, self._box_view(fresh, dev_ids), fresh["hinge_pos"])
        self.amp_hist[dev_ids] = self._amp_features(fresh)[:, None]
        if history is not None:
            use_ids, hist = history
            self.amp_hist[put(ids[use_ids]), 1:] = put(hist[:, :cfg.amp_history - 1])
        return fresh

    def _assist_push(self, S: dict) -> float:
        """Training wheels for the first envs (cfg.assist.fraction of them), set once per control
        step: a horizontal force on the pelvis toward the active object at the walk speed,
        m * gain * (v* u - v_xy), capped at m * max_accel, while the object is neither reached nor
        lifted; with `goal_push`, once lifted, toward the guidance waypoint until the object is
        at its goal (the transport). Returns the fade factor that also scales the upright torque
        (_assist_balance).
        The virtual assistant of Yu, Turk & Liu (2018, "Learning symmetric and low-energy
        locomotion"); ours to use in the LLC's locomotion stage, never in evaluation.
        """
        xp, a, ids = self.xp, self.cfg.assist, self._assisted
        fade = self._assist_fade
        lifted = S["obj_pos"][ids, 2] - self.task.obj_start_z[ids] > self.cfg.lift_threshold
        d = S["obj_pos"][ids, :2] - S["root_pos"][ids, :2]
        stop = (xp.linalg.vector_norm(d, axis=-1) < self.cfg.rewards.near_object) | lifted
        if a.goal_push:
            d = xp.where(lifted[:, None], self._waypoint()[ids] - S["root_pos"][ids, :2], d)
            goal = self._goal_pos[self._rows[ids], self.task.active[ids], :2]
            at_goal = xp.linalg.vector_norm(S["obj_pos"][ids, :2] - goal, axis=-1) < self.cfg.at_target
            stop = xp.where(lifted, at_goal, stop)
        dist = xp.linalg.vector_norm(d, axis=-1)
        want = self.cfg.rewards.walk_speed * d / xp.clip(dist, min=1e-6)[:, None]
        force = self._mass * a.gain * (want - S["root_vel"][ids, :2])
        cap = self._mass * a.max_accel
        force *= xp.clip(cap / xp.clip(xp.linalg.vector_norm(force, axis=-1), min=1e-9), max=1.0)[:, None]
        force[stop] = 0.0
        self._xfrc[ids, H.ROOT_BODY_ID, :2] = fade * force
        return fade

    def set_assist_fade(self, samples: int) -> None:
        """Training wheels at full strength scaled by max(0, 1 - samples / assist.decay_samples)
        (Yu et al.'s curriculum on a fixed schedule of the run's samples; decay_samples 0 = never
        fade). The trainer calls this every iteration with the samples collected so far."""
        decay = self.cfg.assist.decay_samples if self.cfg.assist else 0
        self._assist_fade = max(0.0, 1.0 - samples / decay) if decay > 0 else 1.0

    def _assist_balance(self, fade: float) -> None:
        """The upright torque balance_kp * (up x z) - balance_kd * w_xy on the assisted pelvises,
        from the current physics state: set before every physics substep, because a stiff
        damper held over a whole 33 ms control step overshoots and diverges (measured)."""
        xp, a, ids = self.xp, self.cfg.assist, self._assisted
        up = xp.reshape(self._xmat[ids, H.ROOT_BODY_ID], (-1, 3, 3))[:, :, 2]   # the pelvis z axis, world frame
        w = self._cvel[ids, H.ROOT_BODY_ID, :2]
        torque = a.balance_kp * xp.stack([up[:, 1], -up[:, 0]], axis=-1) \
            - a.balance_kd * w
        self._xfrc[ids, H.ROOT_BODY_ID, 3:5] = fade * torque

    def _grip_update(self, S: dict) -> None:
        """Grip or release the active box once per control step (sim/grip.py); a placement lets
        go (of the last object too: a placed box is not gripped again)."""
        if not self.layout.n_boxes:
            return
        xp, i = self.xp, self._rows
        half = 0.5 * self._box_size[i, self.task.active]
        hands = S["bpos"][:, list(H.HAND_IDX)]
        local, dist = GR.surface_distance(hands, S["obj_pos"], S["obj_mat"], half)
        held, start = GR.update(self._held & (self.task.active == self._held_obj), local, dist, half, self._grip)
        let_go = self.task.placed[i, self.task.active]  # set down: let go, and do not grip it again
        if self.pickup is not None:
            let_go = let_go | self.pickup.letting_go
        held, start = held & ~let_go, start & ~let_go
        if bool(xp.any(start)):
            back = GR.heading_frame(-S["yaw"][start])
            rel = S["obj_pos"][start] - xp.mean(hands[start], axis=1)
            self._grip_offset[start] = xp.einsum("nij,nj->ni", back, rel)
        self._held, self._held_obj = held, xp.asarray(self.task.active, copy=True)

    def _grip_apply(self, release_all: bool = False) -> None:
        """Write the grip's force pair (sim/grip.py) from the current physics state: on the held
        boxes and the hands; zero elsewhere (and everywhere with release_all, after a step)."""
        if self._grip is None:
            return
        xp, hand_ids = self.xp, self._hand_ids
        self._xfrc[:, self._box_body_ids] = 0.0
        self._xfrc[:, hand_ids, :3] = 0.0
        if release_all:
            return
        rows = xp.nonzero(self._held)[0]
        if not rows.shape[0]:
            return
        act = self.task.active[rows]
        box_body = self._box_body_ids[act]
        qpos, qvel = self._qpos[rows], self._qvel[rows]
        bv = xp.take_along_axis(qvel, self._box_vadr[act], axis=1)   # free joint: world linear, body angular
        bmat = xp.reshape(self._xmat[rows, box_body], (-1, 3, 3))
        cv = self._cvel[rows][:, hand_ids]
        r = self._xpos[rows][:, hand_ids] - self._com[rows, 1][:, None]
        hands_vel = cv[..., 3:] + xp.linalg.cross(cv[..., :3], r)
        size = self._box_size[rows, act]
        mass = self._box_mass[rows, act]
        wrench, hand_force = GR.forces(
            xp.ones(rows.shape[0], dtype=xp.bool, device=self._device), self._grip_offset[rows], K.heading(qpos[:, 3:7]),
            self._xpos[rows][:, hand_ids], hands_vel, self._xpos[rows, box_body], bv[:, :3],
            xp.einsum("nij,nj->ni", bmat, bv[:, 3:]), self._cvel[rows, H.ROOT_BODY_ID, :3],
            mass, xp.mean(box_inertia(mass, size), axis=-1), self._grip)
        self._xfrc[rows, box_body] = wrench
        self._xfrc[rows[:, None], hand_ids[None], :3] = hand_force[:, None]

    def _steer(self, S: dict) -> np.ndarray | None:
        """The gait's turn toward the guidance waypoint (sim/gait.py steering); None without turning strides."""
        if self._gait.left is None:
            return None
        return G.steering(S["root_pos"][:, :2], S["yaw"], self._waypoint())

    def _advance_gait(self, S: dict) -> None:
        """One control step of the gait: the phase moves on a frame; the blend weight ramps toward
        walking (1) while the guidance waypoint is farther than stop_radius, else toward 0."""
        xp = self.xp
        self._phase = (self._phase + 1.0 / self._gait.frames) % 1.0
        far = xp.linalg.vector_norm(self._waypoint() - S["root_pos"][:, :2], axis=-1) > self._gait_stop
        if not self.cfg.gait.stop_on_route:  # a waypoint on the way moves on from the tracker, never stops the stride
            act = self.task.active
            on_post = self.task.wp_index >= self._npre[self._rows, act]
            leg_end = xp.where(on_post, self._nlast[self._rows, act], self._npre[self._rows, act] - 1)
            far |= self.task.wp_index != leg_end
        if self.pickup is not None:  # arrived at the box or its goal, or picking up or setting down: stand still
            if self.cfg.pickup.stop_at_landing:  # on the last waypoint, walk on until the set-down would land on the goal
                last = self.task.wp_index == self._nlast[self._rows, self.task.active]
                far |= self.pickup.to_floor & last
            far &= ~self.pickup.standing
        self._gait_w = xp.clip(self._gait_w + xp.where(far, self._gait_rate, -self._gait_rate), 0.0, 1.0)

    def _box_view(self, S: dict, env_rows: np.ndarray) -> PK.BoxView:
        """The active box as the pickup prior reads it, for the envs env_rows whose state rows S holds."""
        act = self.task.active[env_rows]
        half = 0.5 * self._box_size[env_rows, act]
        goal = self._goal_pos[env_rows, act]
        return PK.BoxView(
            width=PK.grasp_width(S["yaw"], S["obj_mat"], half), height=2.0 * half[:, 2],
            ahead=K.to_heading_frame(S["obj_pos"] - S["root_pos"], S["yaw"])[:, :2],
            lifted=S["obj_pos"][:, 2] - self.task.obj_start_z[env_rows] > self.cfg.lift_threshold,
            root_xy=S["root_pos"][:, :2], heading=self.xp.stack([S["cos"], S["sin"]], axis=1), goal_xy=goal[:, :2],
            floor_goal=goal[:, 2] - half[:, 2] <= SUPPORT_TOL,  # resting on the floor, as tasks check it
            pos=S["obj_pos"], goal_z=goal[:, 2],
            placed=self.task.placed[env_rows, act])

    @property
    def obs_layout(self) -> list[tuple[str, int]]:
        """The policy group's fields in order, as [(name, size), ...] (llc.export reads it)."""
        fields_ = [(name, size) for name, (_, size) in OBS_LAYOUT.items()]
        fields_ += [("gait", G.OBS_DIM)] if self._gait is not None else []
        return fields_ + ([("pickup", PK.OBS_DIM)] if self._observe_pickup else [])

    def _jitter(self, robot, yaw, box_q):
        """The task's start pose and object poses, each moved by a seeded uniform perturbation
        (cfg.start_jitter), so evaluation seeds play different episodes of the same task. Objects
        turn about their own centre and keep their height."""
        j = self.cfg.start_jitter
        k, m = len(yaw), box_q.shape[1]
        u = lambda size, half: self.rng.uniform(-half, half, size)  # noqa: E731
        robot = robot.copy()
        robot[:, :2] += u((k, 2), j.root_xy)
        yaw = yaw + u(k, j.root_yaw)
        box_q = box_q.copy()
        box_q[..., :2] += u((k, m, 2), j.box_xy)
        box_q[..., 3:7] = K.quat_mul(K.yaw_quat(u((k, m), j.box_yaw)), box_q[..., 3:7])
        return robot, yaw, box_q

    def _allocate_task_arrays(self) -> None:
        """Per-env copies of the task tables (filled by _gather_task at each reset)."""
        n, M, put = self.num_envs, self.cfg.max_boxes, self._put
        self._paths = put(np.zeros((n,) + self._T_paths.shape[1:]))
        self._npre = put(np.ones((n, M), dtype=np.int64))
        self._nlast = put(np.zeros((n, M), dtype=np.int64))
        self._goal_pos = put(np.zeros((n, M, 3)))
        self._goal_mat = put(np.tile(np.eye(3), (n, M, 1, 1)))
        self._n_move = put(np.zeros(n, dtype=np.int64))
        self._box_size = put(np.zeros((n, M, 3)))
        self._box_active = put(np.zeros((n, M), dtype=bool))
        self._box_mass = put(np.ones((n, M)))
        self._furn_size = put(np.zeros((n, self.cfg.max_furniture, 3)))

    def _gather_task(self, ids: np.ndarray, tix: np.ndarray) -> None:
        """Per-env copies of the task arrays the step reads (vectorised lookups on the host tables)."""
        put, rows = self._put, self._put(ids)
        self._paths[rows] = put(self._T_paths[tix])
        self._npre[rows] = put(self._T_npre[tix])
        self._nlast[rows] = put(self._T_nlast[tix])
        self._goal_pos[rows] = put(self._T_goal[tix])
        self._goal_mat[rows] = put(self._T_goal_mat[tix])
        self._n_move[rows] = put(self._T_nmove[tix])
        self._box_size[rows] = put(self._T_box_size[tix])
        self._box_active[rows] = put(self._T_box_active[tix])
        self._box_mass[rows] = put(self._T_box_mass[tix])
        self._furn_size[rows] = put(self._T_furn_size[tix])
        if self.cfg.seconds_per_object > 0:  # the evaluation protocol's budget, in training too
            self.horizon[rows] = put(MS.episode_horizon(self.cfg.seconds_per_object, self._T_nmove[tix],
                                                        self.cfg.timestep * self.cfg.substeps))

    def _apply_rsi(self, use, qpos, qvel, robot, yaw, box_q, box_v, sides, goal=None):
        """Reference-state init for rows `use` of a reset batch (arrays edited in place).

        The sampler is called as sampler(n, rng, box_size=sides[use]), `sides` (k,) being the
        lateral (box y) side of each task's first object, the one a clip's hands hold across
        (None without boxes), and returns states in
        its clip frame. A row whose state holds an object (finite box_pos) is translated so that
        its object lands on the task's first object (xy), or, where the sampler gives the clip's
        final box position (`box_end`, finite: a set-down), so that the clip's box would end on
        the task's first goal (`goal` (k, 3), xy); a row without one is moved and turned so that
        its root lands on the task's start pose.
        """
        sample = self.rsi_sampler(len(use), self.rng, box_size=None if sides is None else sides[use])
        q = np.asarray(sample["qpos"], float).reshape(len(use), H.NQ).copy()
        v = np.asarray(sample["qvel"], float).reshape(len(use), H.NV).copy()
        boxed = np.zeros(len(use), bool)
        if "box_pos" in sample and self.layout.n_boxes > 0:
            bp = np.asarray(sample["box_pos"], float).reshape(-1, 3)
            boxed = np.isfinite(bp).all(axis=1)
        turn = np.where(boxed, 0.0, yaw[use] - K.heading(q[:, 3:7]))
        c, s = np.cos(turn), np.sin(turn)
        shift = robot[use, :2] - np.stack([c * q[:, 0] - s * q[:, 1], s * q[:, 0] + c * q[:, 1]], -1)
        if boxed.any():
            shift[boxed] = box_q[use[boxed], 0, :2] - bp[boxed, :2]
            if "box_end" in sample and goal is not None:  # a set-down ends on the task's goal
                end = np.asarray(sample["box_end"], float).reshape(-1, 3)
                at_goal = boxed & np.isfinite(end).all(axis=1)
                shift[at_goal] = goal[use[at_goal], :2] - end[at_goal, :2]
        spin = K.yaw_quat(turn)
        q[:, :3] = K.quat_rotate(spin, q[:, :3])
        q[:, :2] += shift
        q[:, 3:7] = K.quat_mul(spin, q[:, 3:7])
        v[:, :3] = K.quat_rotate(spin, v[:, :3])  # angular qvel is body-frame: unchanged
        qpos[use], qvel[use] = q, v
        if boxed.any():
            rows = use[boxed]
            box_q[rows, 0, :3] = bp[boxed]
            box_q[rows, 0, :2] += shift[boxed]
            for key, sl, width in (("box_quat", slice(3, 7), 4), ("box_linvel", slice(0, 3), 3),
                                   ("box_angvel", slice(3, 6), 3)):
                if key in sample:
                    target = box_q if key == "box_quat" else box_v
                    target[rows, 0, sl] = np.asarray(sample[key], float).reshape(-1, width)[boxed]
        if "amp_history" in sample and self.cfg.amp_history > 1:
            hist = np.asarray(sample["amp_history"], np.float32)
            return use, hist.reshape(len(use), -1, AMP_FEATURE_DIM)
        return None
