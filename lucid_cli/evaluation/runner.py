"""The episode runner: every method on every split and seed, under one protocol.

Methods (evaluate.methods) act on a batched macro env (lucid_cli/macro/collect.py MacroEnv):

- ``lucid`` / ``mf``: a trained HLC actor (deterministic mode), whichever algorithm trained it;
- ``oracle``: psi's skill from geometry, zero guidance offset, gate open, no reset;
- ``fsm``: the TokenHSI-style adapter (fsm.py) advanced by distance and dwell, with the
  humanoid reset to a favourable pose at each handoff when the env offers `reset_humanoid`.

The protocol is the paper's (reference/tasks.md): the same task lists, a horizon of
evaluate.seconds_per_object x objects, success within evaluate.threshold (0.2 m), every
evaluation seed. What the runner needs from the env beyond MacroEnv:

- ``MacroStep.info["obj_goal_dist"]``: (B, M) object-to-goal distance (m) of each task object
  in move order after the step (before any auto-reset); NaN for slots the task does not use;
- ``layout.subtask_flags``: the s^f indices of the per-object "placed" flags (placement times);
- optionally ``reset_humanoid(env_ids)``: teleport the humanoid to a favourable pose in front of
  the now-active object (the paper's baseline handoff). Without it the FSM runs without reset
  and results.json records ``handoff_reset: false``.

Outputs (written by `evaluate_methods`): episodes.jsonl, results.json (format in
lucid_cli/report/build.py), decisions.mcap (one JSON message per macro decision),
recordings/*.rrd and, where offscreen rendering works, frames/ + frames.json (filmstrips).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

import numpy as np
import torch

from lucid_cli.errors import LucidError
from lucid_cli.evaluation.fsm import SkillFSM, stage_distance
from lucid_cli.evaluation.frames import FilmstripRecorder
from lucid_cli.evaluation.metrics import EpisodeRecord, ape, completion_time, mean_std, per_seed, success_rate, summarize
from lucid_cli.hlc.distribution import HLAction
from lucid_cli.sim.macro_state import episode_horizon



@dataclass(frozen=True)
class EvalProtocol:
    seeds: tuple[int, ...]
    threshold: float
    seconds_per_object: float
    fsm_dwell: int
    k_steps: int
    methods: tuple[str, ...]
    recordings_per_split: int = 0
    frames_per_episode: int = 0

    @classmethod
    def from_config(cls, evaluate: dict, macro: dict) -> "EvalProtocol":
        return cls(tuple(int(s) for s in evaluate["seeds"]), float(evaluate["threshold"]), float(macro["seconds_per_object"]),
                   int(evaluate["fsm_dwell"]), int(macro["k_steps"]), tuple(evaluate["methods"]), int(evaluate["recordings_per_split"]),
                   int(evaluate["frames_per_episode"]))


class Policy(Protocol):
    def act(self, s_c: torch.Tensor, s_f: torch.Tensor, oracle: torch.Tensor) -> HLAction: ...


class OraclePolicy:
    """psi drives the LLC: the geometric skill, no guidance offset, waypoint gate open."""

    def __init__(self, env=None, tasks=None):  # the policy factories' signature: psi needs neither
        pass

    def act(self, s_c, s_f, oracle):
        return HLAction.of_skill(oracle)


class HLCPolicy:
    """A trained HLC actor, deterministic (mode of each action head). With `wm_errors`, every
    macro step of each env's first episode also scores that step's one-step world-model
    prediction (WMErrors: the paper's Fig. 4 statistic)."""

    def __init__(self, actor, env=None, tasks=None, wm_errors: "WMErrors | None" = None):
        self.actor = actor.eval()
        self.wm_errors = wm_errors
        self._last = None
        if wm_errors is not None:
            wm_errors.close_batch()  # a new policy plays a new batch of episodes

    def act(self, s_c, s_f, oracle):
        a = self.actor.act(s_c, s_f, deterministic=True)
        self._last = (s_c, s_f, a)
        return a

    def observe(self, out) -> None:
        if self.wm_errors is not None and self._last is not None:
            self.wm_errors.add(*self._last, out)


class WMErrors:
    """Per-env one-step RMSE of a world model over evaluation rollouts, per s^c dimension.

    add(s_c, s_f, action, step) scores wm.predict(s_t, a_t) against the step's s_{t+1} for the
    envs still in their first episode; an env stops counting once its episode ends. summary()
    gives the mean over envs of each env's RMSE and the standard error across envs (the paper's
    Fig. 4: "bars average per-environment RMSE, whiskers the standard error across environments").
    """

    def __init__(self, wm, dims: list[str]):
        self.wm, self.dims = wm.eval(), list(dims)
        self.sq: list[torch.Tensor] = []     # per finished batch: (B, d_c) summed squared errors
        self.count: list[torch.Tensor] = []  # (B,) steps scored
        self._sq = self._n = self._live = None

    @torch.no_grad()
    def add(self, s_c, s_f, action, out) -> None:
        if self._sq is None:
            self._sq, self._n = torch.zeros_like(s_c), torch.zeros(len(s_c))
            self._live = torch.ones(len(s_c), dtype=torch.bool)
        pred = self.wm.predict(s_c, s_f, action.skill, action.offset, action.gate)["s_c"]
        live = self._live.clone()
        self._sq[live] += (pred[live] - out.s_c_next[live]) ** 2
        self._n[live] += 1
        self._live &= ~out.done.bool()

    def close_batch(self) -> None:
        if self._sq is not None:
            self.sq.append(self._sq)
            self.count.append(self._n)
        self._sq = self._n = self._live = None

    def summary(self) -> dict:
        self.close_batch()
        return wm_summary(self.sq, self.count, self.dims)


def wm_summary(sq: list[torch.Tensor], count: list[torch.Tensor], dims: list[str]) -> dict:
    """Mean over envs of each env's one-step RMSE per s^c dimension, and its standard error
    across envs, from per-batch summed squared errors and step counts."""
    if not sq:
        return {}
    sq, n = torch.cat(sq), torch.cat(count)
    keep = n > 0
    rmse = (sq[keep] / n[keep, None]).sqrt()  # (envs, d_c)
    e = int(keep.sum())
    se = rmse.std(0, unbiased=True) / math.sqrt(e) if e > 1 else torch.zeros(rmse.shape[1])
    return {"dims": list(dims), "rmse": [round(float(v), 6) for v in rmse.mean(0)],
            "se": [round(float(v), 6) for v in se], "n_envs": e, "steps": int(n.sum())}


class FSMPolicy:
    """The scripted adapter at the macro level: stage distances are read from the compact state,
    and each macro step counts as k_steps control steps of dwell (tasks.md: 20 control steps)."""

    def __init__(self, env, tasks, dwell: int, k_steps: int, lift_threshold: float, reset_at_handoff: bool = True):
        self.env = env
        self.lift_threshold = float(lift_threshold)  # sim.lift_threshold
        n_objects = [len(t.move) for t in tasks]
        self.layout = env.layout
        self.k_steps = int(k_steps)
        self.can_reset = reset_at_handoff and hasattr(env, "reset_humanoid")
        self.fsm = SkillFSM(n_objects, dwell=dwell, reset_at_handoff=self.can_reset)
        if len(n_objects) != env.num_envs:
            raise LucidError(f"FSM adapter: {len(n_objects)} tasks for {env.num_envs} envs")
        names = list(self.layout.cont_names)
        flags = list(self.layout.flag_names)
        self.lift_idx = next((names.index(n) for n in ("obj_lift", "lift") if n in names), None)
        self.hand_idx = names.index("hands_obj_dist") if "hands_obj_dist" in names else None
        self.held_idx = next((flags.index(n) for n in ("holding", "held") if n in flags), None)
        self.distance = np.zeros(len(self.fsm.n_objects))

    def stage_distance(self, s_c: torch.Tensor, s_f: torch.Tensor) -> np.ndarray:
        """fsm.stage_distance of each env's current stage, read from s^H (release ends when the
        env marks the active object placed)."""
        c, f = s_c.numpy().astype(float), s_f.numpy().astype(float)
        lay, n = self.layout, len(c)
        lift = c[:, self.lift_idx] if self.lift_idx is not None else np.full(n, np.inf)
        held = f[:, self.held_idx] > 0.5 if self.held_idx is not None else lift > self.lift_threshold
        return stage_distance(self.fsm.skill, np.linalg.norm(c[:, list(lay.root_obj)], axis=1),
                              np.linalg.norm(c[:, list(lay.obj_goal)], axis=1), lift,
                              c[:, self.hand_idx] if self.hand_idx is not None else np.zeros(n), held,
                              f[:, list(lay.subtask_flags)].sum(axis=1), self.fsm.obj, self.lift_threshold)

    def act(self, s_c, s_f, oracle):
        return HLAction.of_skill(torch.as_tensor(self.fsm.skill))

    def observe(self, out) -> None:
        step = self.fsm.step(self.stage_distance(out.s_c_next, out.s_f_next), n_steps=self.k_steps)
        if self.can_reset and step.handoff.any():
            self.env.reset_humanoid(torch.as_tensor(np.nonzero(step.handoff)[0]))


class EpisodeTracker:
    """The bookkeeping of one batch of evaluation episodes (env i plays task i), one macro step
    at a time: skill changes, placement times, final errors, and when and how each episode ended."""

    def __init__(self, task_ids: list[str], n_objects: list[int], subtask_flags: list[int], task_flag: int | None,
                 horizon: np.ndarray, dt: float):
        b = len(task_ids)
        self.task_ids, self.n_objects = list(task_ids), np.asarray(n_objects, dtype=int)
        self.flags, self.task_flag, self.horizon, self.dt = list(subtask_flags), task_flag, horizon, float(dt)
        self.live = np.ones(b, bool)
        self.t = 0
        self.skills: list[list[list[float]]] = [[] for _ in range(b)]
        self.error: np.ndarray | None = None  # (B, M) object-goal distances at each env's last live step
        self.placed_at = np.full((b, len(self.flags)), np.nan)          # s when each placed flag first rose
        self.duration, self.fell = np.zeros(b), np.zeros(b, bool)

    def record(self, skill: np.ndarray, dist: np.ndarray, s_f: np.ndarray, done: np.ndarray, cont: np.ndarray) -> np.ndarray:
        """One macro step's outcome for every env: the commanded skill (B,), object-goal
        distances after the step (B, M), s^f after it, the env's end and continuation flags.
        Returns the envs that were live during the step (their decisions count)."""
        live, self.t = self.live.copy(), self.t + 1
        t0, t1 = round((self.t - 1) * self.dt, 4), round(self.t * self.dt, 4)
        for i in np.flatnonzero(live):
            if not self.skills[i] or self.skills[i][-1][1] != int(skill[i]):
                self.skills[i].append([t0, int(skill[i])])
        if self.error is None:  # as many columns as the env reports (it may track fewer than a task moves)
            self.error = np.full(dist.shape, np.nan)
        self.error[live] = dist[live]
        placed = s_f[:, self.flags] > 0.5
        objects = np.arange(len(self.flags))[None] < self.n_objects[:, None]
        new = live[:, None] & placed & objects & np.isnan(self.placed_at)
        self.placed_at[new] = t1
        if self.task_flag is not None:  # every object placed: complete (its Time is the completion time)
            task_done = s_f[:, self.task_flag] > 0.5
        else:
            task_done = (placed | ~objects).all(axis=1)
        ended = live & (done | (self.t >= self.horizon) | task_done)
        self.duration[ended] = self.t * self.dt
        self.fell[ended] = cont[ended] < 0.5
        self.live = live & ~ended
        return live

    def episodes(self, seed: int) -> list[dict]:
        return [{"task": self.task_ids[i], "seed": int(seed), "n_objects": int(n),
                 "final_error": [round(float(e), 5) for e in self.error[i, :n]],
                 "placement_time": [None if np.isnan(p) else float(p) for p in self.placed_at[i, :n]]
                 + [None] * max(0, n - len(self.flags)),
                 "skills": self.skills[i], "duration_s": round(float(self.duration[i]), 4), "fell": bool(self.fell[i])}
                for i, n in enumerate(self.n_objects)]


def run_episodes(env, policy, task_ids: list[str], n_objects: list[int], seed: int, threshold: float,
                 seconds_per_object: float, on_decision: Callable | None = None,
                 on_step: Callable | None = None) -> list[dict]:
    """One episode per env (env i plays task i) until it ends (fall, env time limit, every object
    placed) or its horizon (seconds_per_object x objects) runs out.

    Returns per-episode dicts: task, seed, n_objects, final_error [m], placement_time [s | None],
    skills [[t_s, skill] at each change], duration_s, fell. on_step(t_s, action, live) runs after
    every macro step (live: the envs whose episode was still running before this step's end)."""
    if len(task_ids) != env.num_envs:
        raise LucidError(f"env has {env.num_envs} slots but {len(task_ids)} tasks were given")
    dt = float(env.macro_dt)
    # macro steps; the env's own limit is the same budget
    track = EpisodeTracker(task_ids, n_objects, list(env.layout.subtask_flags), env.layout.task_flag,
                           episode_horizon(seconds_per_object, n_objects, dt), dt)
    s_c, s_f, _ = env.reset()
    while track.live.any():
        action = policy.act(s_c, s_f, env.oracle())
        out = env.step(action.skill, action.offset, action.gate)
        if hasattr(policy, "observe"):
            policy.observe(out)
        dist = out.info.get("obj_goal_dist")
        if dist is None:
            raise LucidError("the macro env must report info['obj_goal_dist'] (B, M) per step for evaluation; "
                             "add it to the env's MacroStep.info")
        t0 = track.t * dt
        live = track.record(action.skill.numpy(), torch.as_tensor(dist).numpy(), out.s_f_next.numpy(),
                            out.done.numpy().astype(bool), out.cont.numpy())
        if on_decision is not None:
            for i in np.flatnonzero(live):
                on_decision(int(i), t0, action.index(int(i)))
        if on_step is not None:
            on_step(track.t * dt, action, track.live)
        s_c, s_f = out.s_c, out.s_f
    return track.episodes(seed)


def records_of(episodes: list[dict], threshold: float) -> list[EpisodeRecord]:
    return [EpisodeRecord.from_errors(e["task"], e["seed"], e["final_error"], e["placement_time"], e["duration_s"], threshold)
            for e in episodes]


def _finite(x: float) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else round(float(x), 6)


def split_summary(episodes: list[dict], threshold: float) -> dict:
    """SR1..SR5, APE, Time as {"mean", "std", "per_seed"} (percent, m, s) for one method and split."""
    recs = records_of(episodes, threshold)
    n_obj = max(r.n_objects for r in recs)
    summ = summarize(recs, max_k=n_obj)
    out = {"n_tasks": len({r.task_id for r in recs}), "n_objects": n_obj, "episodes": len(recs)}
    for k in range(1, 6):
        if k > n_obj:
            out[f"SR{k}"] = None
            continue
        seeds = per_seed(recs, lambda rs, k=k: success_rate(rs, k))
        ms = summ[f"SR_{k}"]
        out[f"SR{k}"] = {"mean": _finite(ms.mean), "std": _finite(ms.std), "per_seed": [_finite(v) for v in seeds.values()]}
    for name, fn in (("APE", ape), ("Time", completion_time)):
        seeds = per_seed(recs, fn)
        ms = mean_std(seeds.values())
        out[name] = {"mean": _finite(ms.mean), "std": _finite(ms.std), "per_seed": [_finite(v) for v in seeds.values()]}
    return out


class DecisionBuffer:
    """The macro decisions of one shard, in call order, for DecisionLog to write after the merge."""

    def __init__(self) -> None:
        self.topics: list[str] = []                      # in first-use order (the channel order)
        self.messages: list[tuple[str, int, bytes]] = []  # (topic, log time ns, JSON)

    def logger(self, method: str, split: str, seed: int, task_ids: list[str], episode_offset: int) -> Callable:
        topic = f"/macro/{method}/{split}"
        if topic not in self.topics:
            self.topics.append(topic)

        def log(i: int, t: float, a: HLAction) -> None:
            msg = {"method": method, "split": split, "task": task_ids[i], "seed": seed, "episode": episode_offset + i,
                   "t": round(t, 4), "skill": int(a.skill), "offset": [round(float(x), 5) for x in a.offset],
                   "gate": float(a.gate)}
            self.messages.append((topic, int(round(t * 1e9)), json.dumps(msg, sort_keys=True).encode()))

        return log


class DecisionLog:
    """The macro decisions of every evaluated episode as an MCAP file of JSON messages, one
    channel per method/split, log time = simulated time (deterministic)."""

    PROPERTIES = {
        "method": {"type": "string"}, "split": {"type": "string"}, "task": {"type": "string"},
        "seed": {"type": "integer"}, "episode": {"type": "integer"}, "t": {"type": "number"},
        "skill": {"type": "integer", "minimum": 0},
        "offset": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
        "gate": {"type": "number"}}
    SCHEMA = {"title": "lucid.MacroDecision", "type": "object", "properties": PROPERTIES,
              "required": list(PROPERTIES), "additionalProperties": False}

    def __init__(self, path: Path):
        from mcap.writer import Writer

        self._f = open(path, "wb")
        self.w = Writer(self._f)
        self.w.start(profile="", library="lucid")
        self.schema = self.w.register_schema("lucid.MacroDecision", "jsonschema", json.dumps(self.SCHEMA, sort_keys=True).encode())
        self.channels: dict[str, int] = {}
        self.seq = 0

    def write(self, buffer: DecisionBuffer) -> None:
        for topic in buffer.topics:
            if topic not in self.channels:
                self.channels[topic] = self.w.register_channel(topic, "json", self.schema)
        for topic, ns, data in buffer.messages:
            self.seq += 1
            self.w.add_message(self.channels[topic], ns, data, ns, sequence=self.seq)

    def close(self) -> None:
        self.w.finish()
        self._f.close()


def _llc_env(env):
    """The LLC env inside a macro env, when it exposes one with a world-frame state()."""
    for name in ("llc_env", "env"):
        inner = getattr(env, name, None)
        if inner is not None and hasattr(inner, "state") and hasattr(inner, "model"):
            return inner
    return None


class EpisodeRecorder:
    """Rerun recordings of the first `n` envs of a run, one frame per macro step, colored by the
    commanded skill (lucid_cli/recording/rerun_log.py). Silent when the env has no LLC state."""

    def __init__(self, env, tasks, n: int, prefix: str, out_dir: Path):
        self.inner = _llc_env(env)
        self.n = min(int(n), env.num_envs) if self.inner is not None else 0
        self.tasks, self.prefix, self.out_dir, self.dt = tasks, prefix, Path(out_dir), float(env.macro_dt)
        self.frames: list[list[dict]] = [[] for _ in range(self.n)]
        if self.n:
            self._grab(None, np.ones(env.num_envs, bool))

    def _grab(self, action, live) -> None:
        st = self.inner.state()
        for i in range(self.n):
            if live[i]:
                skill = None if action is None else int(action.skill[i])
                k = min(int(st["active"][i]), len(st["box_pos"][i]) - 1)
                obj, root = st["box_pos"][i][k], st["body_pos"][i][0]
                self.frames[i].append({"xpos": st["body_pos"][i], "xquat": st["body_quat"][i],
                                       "box": np.concatenate([st["box_pos"][i], st["box_quat"][i]], -1),
                                       "size": st["box_size"][i], "skill": skill, "progress": {
                                           "root_to_object_m": float(np.linalg.norm(obj[:2] - root[:2])),
                                           "object_to_goal_m": float(np.linalg.norm(obj - st["goal_pos"][i][k])),
                                           "object_height_m": float(obj[2]),
                                           "placed": float(st["placed"][i].sum())}})

    def __call__(self, t, action, live) -> None:
        if self.n:
            self._grab(action, live)

    def write(self) -> list[Path]:
        if not self.n:
            return []
        from lucid_cli.llc.latent import SKILLS
        from lucid_cli.recording import record_rollout, task_overlays

        paths = []
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for i, fr in enumerate(self.frames):
            skills = [SKILLS[f["skill"]] if f["skill"] is not None and f["skill"] < len(SKILLS) else None for f in fr]
            skills = skills[1:] + [None]  # frame k shows the state the k-th decision acted from
            task = self.tasks[i]
            extra = task_overlays(task) if hasattr(task, "furniture") else {}
            extra.pop("furniture", None), extra.pop("furniture_names", None)  # furniture is part of the model's geoms
            paths.append(record_rollout(
                self.out_dir / f"{self.prefix}_{task.id}.rrd", self.inner.model,
                np.stack([f["xpos"] for f in fr]), np.stack([f["xquat"] for f in fr]), dt=self.dt,
                body_ids=list(range(1, 1 + fr[0]["xpos"].shape[0])), box_poses=np.stack([f["box"] for f in fr]),
                box_sizes=fr[0]["size"], skills=skills,
                scalars={name: [f["progress"][name] for f in fr] for name in fr[0]["progress"]}, **extra))
        return paths


WM_ERROR_SPLIT = "id"  # Fig. 4 scores the final world model on the ID split's rollouts


@dataclass(frozen=True)
class Shard:
    """One (method, split, seed) of the protocol: one episode per task of the split."""

    method: str
    split: str
    seed: int
    episode_offset: int  # episodes of the shards before this one (the decision log's numbering)
    recordings: int      # envs whose rerun recording this shard writes
    frames: int          # filmstrip frames per episode (0: none)


def plan_shards(methods: list[str], splits: dict[str, list], protocol: EvalProtocol) -> list[Shard]:
    """The shards in one-process order: methods, then splits, then seeds. The first method's first
    seed records (every split) and films (the ID split)."""
    shards, episode = [], 0
    for method in methods:
        for split, tasks in splits.items():
            if not tasks:
                continue
            for seed in protocol.seeds:
                first = seed == protocol.seeds[0] and method == methods[0]
                shards.append(Shard(method, split, int(seed), episode, protocol.recordings_per_split if first else 0,
                                    protocol.frames_per_episode if first and split == "id" else 0))
                episode += len(tasks)
    return shards


def run_shard(shard: Shard, env_factory: Callable, make_policy: Callable, tasks: list, protocol: EvalProtocol,
              out_dir: Path) -> dict:
    """Play one shard; rerun recordings and filmstrip frames go to out_dir (names are per shard),
    everything else comes back for `merge_shards`."""
    out_dir = Path(out_dir)
    env = env_factory(tasks, shard.seed)
    policy = make_policy(env, tasks)
    if shard.split != WM_ERROR_SPLIT and getattr(policy, "wm_errors", None) is not None:
        policy.wm_errors = None  # Fig. 4 reads the ID split alone: no world-model passes elsewhere
    torch.manual_seed(shard.seed)
    task_ids, n_objects = [t.id for t in tasks], [len(t.move) for t in tasks]
    rec = EpisodeRecorder(env, tasks, shard.recordings, f"{shard.method}_{shard.split}", out_dir / "recordings")
    strip = FilmstripRecorder(env, tasks, shard.frames, out_dir,
                              horizon_steps=int(episode_horizon(protocol.seconds_per_object, max(n_objects), env.macro_dt)))
    decisions = DecisionBuffer()

    def on_step(t, action, live):
        rec(t, action, live)
        strip(t, action, live)

    episodes = run_episodes(env, policy, task_ids, n_objects, shard.seed, protocol.threshold, protocol.seconds_per_object,
                            on_decision=decisions.logger(shard.method, shard.split, shard.seed, task_ids, shard.episode_offset),
                            on_step=on_step)
    rec.write()
    wm = getattr(policy, "wm_errors", None)
    if wm is not None:
        wm.close_batch()
    return {"episodes": episodes, "decisions": decisions, "frames": strip.write() if strip.available else {},
            "handoff_reset": bool(getattr(policy, "can_reset", False)),
            "wm": {"sq": wm.sq, "count": wm.count, "dims": wm.dims} if wm is not None else None}


def merge_shards(shards: list[Shard], outs: list[dict], methods: list[str], protocol: EvalProtocol, out_dir: Path,
                 meta: dict | None = None) -> dict:
    """episodes.jsonl, decisions.mcap, results.json, frames.json and wm_rmse.json from the shards'
    results, in shard order: the same files one process playing them in that order writes."""
    out_dir = Path(out_dir)
    blocks: dict[str, dict] = {m: {"handoff_reset": False} for m in methods}
    episodes: dict[tuple[str, str], list] = {}
    frames: dict[str, list] = {}
    wm = None
    log = DecisionLog(out_dir / "decisions.mcap")
    try:
        with open(out_dir / "episodes.jsonl", "w") as ep_file:
            for shard, out in zip(shards, outs, strict=True):
                blocks[shard.method]["handoff_reset"] |= out["handoff_reset"]
                for e in out["episodes"]:
                    ep_file.write(json.dumps({"method": shard.method, "split": shard.split, **e}, sort_keys=True) + "\n")
                episodes.setdefault((shard.method, shard.split), []).extend(out["episodes"])
                log.write(out["decisions"])
                frames.update(out["frames"])
                if out["wm"] is not None:
                    wm = wm or {"sq": [], "count": [], "dims": out["wm"]["dims"], "method": shard.method}
                    wm["sq"] += out["wm"]["sq"]
                    wm["count"] += out["wm"]["count"]
    finally:
        log.close()
    for (method, split), eps in episodes.items():
        blocks[method][split] = split_summary(eps, protocol.threshold)
    results = {"format": 1, "threshold_m": protocol.threshold, "seeds": list(protocol.seeds),
               "seconds_per_object": protocol.seconds_per_object, **(meta or {}), "methods": blocks}
    (out_dir / "results.json").write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    if frames:
        (out_dir / "frames.json").write_text(json.dumps({"frames": frames}, indent=1, sort_keys=True) + "\n")
    rmse = wm_summary(wm["sq"], wm["count"], wm["dims"]) if wm else {}
    if rmse:  # Fig. 4 as the paper computes it: the final WM on evaluation rollouts
        (out_dir / "wm_rmse.json").write_text(json.dumps({"split": WM_ERROR_SPLIT, "method": wm["method"], **rmse},
                                                         sort_keys=True) + "\n")
    return results


def evaluate_methods(
    env_factory: Callable,
    policy_factories: dict[str, Callable],
    splits: dict[str, list],
    protocol: EvalProtocol,
    out_dir: Path,
    meta: dict | None = None,
    progress: Callable | None = None,
    parallel_map: Callable = map,
) -> dict:
    """Run every method on every split and seed; write episodes.jsonl, results.json, decisions.mcap.

    env_factory(tasks, seed) -> MacroEnv with one env per task (task objects need `.id` and
    `.move`); policy_factories[method](env, tasks) -> Policy; splits: split name -> task list.
    The (method, split, seed) shards go through `parallel_map(fn, shards)` (the engine's: in
    order here, as Ray tasks under `--executor ray`); the merge is the same either way.
    Returns results.json's content."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    methods = list(policy_factories)
    shards = plan_shards(methods, splits, protocol)

    def play(shard: Shard) -> dict:
        return run_shard(shard, env_factory, policy_factories[shard.method], splits[shard.split], protocol, out_dir)

    outs = []
    for shard, out in zip(shards, parallel_map(play, shards)):
        outs.append(out)
        if progress:
            progress(1, f"{shard.method}/{shard.split}/seed {shard.seed}")
    return merge_shards(shards, outs, methods, protocol, out_dir, meta)
