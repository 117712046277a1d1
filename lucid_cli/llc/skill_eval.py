"""The skills as the paper uses them: the oracle psi driving a trained LLC on the ID split.

Training rollouts are stochastic and start half the time from reference states; these numbers
come from evaluation episodes instead: one env per ID task (task i in env i), the task's own
start pose (no reference-state init), the policy's mean action, the oracle choosing each env's
skill from geometry, over one training episode (sim.episode_steps, 20 s in the cpu profile).
An env that falls restarts its task and goes on until the horizon, so every env covers the
same time.

    skill_success   per skill: segments whose goal was met (lucid_cli/llc/metrics.py)
    falls_per_episode  falls per env over the horizon
    first_fell      share of envs whose first episode ended in a fall
    sr              SR_k: share of envs whose first episode placed its first k objects
    approach_m      first episode, first object: mean start and closest root-object xy distance
                    (progress toward the box shows here before any segment succeeds)
    per_attempt     issue 11's targets, per attempt rather than per oracle segment (segments split
                    an attempt wherever psi flickers between locomotion and fetch at the box):
                    locomotion: each episode or next object that starts 2-6 m (APPROACH_M) from the
                    resting object is one attempt, succeeded once the root comes within the
                    locomotion radius; fetch: each (episode, object) whose root came within that
                    radius of the resting object, succeeded once the object rises past the lift
                    threshold; carry: each (episode, object) from that lift on (a drop and a
                    pick-up again included), succeeded once it is placed. The three follow one
                    another, so at most one is open. An attempt fails when its episode ends or
                    moves on to the next object first (one still open at the horizon counts as
                    failed); `fell` counts the failed ones whose episode ended in a fall: each fall
                    charged to the skill under way (a placed object opens no attempt).

`evaluate_seeds` pools several seeds: seed 0 from the tasks' own starts, the others with the
start and the objects moved by evaluate.start_jitter (as the evaluate stage's seeds). One seed's
62 episodes move by several successes under a negligible change of the policy
(docs/BENCHMARKS.md, seventeenth stint), so comparisons between checkpoints want several.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from lucid_cli.llc.export import export_llc, load_llc, obs_layout
from lucid_cli.llc.skill_env import SkillEnv, skill_inputs
from lucid_cli.llc.train import STAGE_KEYS, _control_rate, policy_meta
from lucid_cli.motion.amp_features import AMP_FEATURE_DIM


APPROACH_M = (2.0, 6.0)  # m; issue 11's locomotion target: a box 2-6 m away


def frozen_actor(policy_path: Path, cfg: dict, stage_name: str, env, seed: int = 0):
    """The exported, frozen actor of a stage checkpoint (policy.pt or a resume point, whose meta
    then follows from the config), checked against the env's observation layout."""
    layout = obs_layout(env)
    checkpoint = torch.load(policy_path, weights_only=False, map_location="cpu")
    with tempfile.TemporaryDirectory() as tmp:
        if "meta" not in checkpoint:
            checkpoint["meta"] = policy_meta(stage_name, cfg, layout, env.cfg.amp_history * AMP_FEATURE_DIM,
                                             int(env.num_actions), int(checkpoint["iter"]) + 1)
            policy_path = Path(tmp) / "policy.pt"
            torch.save(checkpoint, policy_path)
        export_llc(policy_path, Path(tmp) / "export", cfg["llc"]["latent"], seed=seed, env_layout=layout)
        return load_llc(Path(tmp) / "export", env_layout=layout)


def evaluate_skills(policy_path: Path, cfg: dict, stage_name: str, tasks: list[dict], seed: int = 0,
                    start_jitter: dict | None = None) -> dict:
    """Evaluation-episode skill metrics of a stage checkpoint (policy.pt or a resume point);
    start_jitter (evaluate.start_jitter) moves each start by seed, None = the tasks' own."""
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    llc = cfg["llc"]
    stage_cfg = llc[STAGE_KEYS[stage_name]]
    objects = max(len(t["move"]) for t in tasks)
    control_hz = _control_rate(cfg)
    horizon = int(cfg["sim"]["episode_steps"])
    env_cfg = EnvConfig.from_config(
        cfg["sim"], num_envs=len(tasks), threads=int(cfg["run"]["threads"]),
        latent_dim=int(llc["latent"]["dim"]), reward_weights=dict(stage_cfg["reward_weights"]),
        seed=seed, task_mode="fixed", rsi_fraction=0.0, episode_steps=horizon, start_jitter=start_jitter)
    env = LlcEnv(env_cfg, tasks)
    actor = frozen_actor(policy_path, cfg, stage_name, env, seed=seed)

    tracked = SkillEnv(env, llc["latent"], seed=seed)
    n = env.num_envs
    first_done = torch.zeros(n, dtype=torch.bool)
    first_fell = torch.zeros(n, dtype=torch.bool)
    placed = torch.zeros(n, dtype=torch.long)
    start_dist = _root_object_distance(env)
    closest = start_dist.copy()
    obs = tracked.get_observations()
    radii, walks, fetches, carries = tracked.tracker.radii, Attempts(n), Attempts(n), Attempts(n)
    fresh = np.ones(n, dtype=bool)  # an episode's or an object's first step
    for _ in range(horizon):
        st = skill_inputs(env)
        dist = _np((st["root_pos"][:, :2] - st["object_pos"][:, :2]).norm(dim=-1))
        near, up = dist < radii.reach, _np(st["object_pos"][:, 2] - st["object_rest_z"]) > radii.lift
        placed_now = _np(st["placed"])
        resting = ~up & ~placed_now
        walks.observe(start=fresh & resting & (APPROACH_M[0] <= dist) & (dist <= APPROACH_M[1]), success=near)
        fetches.observe(start=near & resting & ~carries.open, success=up)  # a re-pick after a drop is the carry's
        carries.observe(start=up & ~placed_now, success=np.zeros(n, dtype=bool))  # its success: `met` below
        active, placed_before = _np(env.task.active).copy(), _np(env.task.placed).sum(axis=1)
        obs, _, dones, extras = tracked.step(actor.act(obs["policy"], obs["latent"]))
        done = dones.bool().cpu()
        fell = _np(done & extras["terminated"].bool().cpu())
        fresh = _np(done) | (_np(env.task.active) != active)
        set_down = ~_np(done) & (_np(env.task.placed).sum(axis=1) > placed_before)
        walks.end(fresh, fell)
        fetches.end(fresh, fell)
        carries.end(fresh, fell, met=set_down)
        # envs still in their first episode: the placed count before any reset this step
        still = ~first_done & ~done
        placed = torch.where(still, torch.as_tensor(_np(env.task.placed).sum(axis=1)), placed)
        new = done & ~first_done
        first_fell |= new & extras["terminated"].bool().cpu()
        first_done |= new
        first_object = ~first_done.numpy() & (_np(env.task.active) == 0)
        closest[first_object] = np.minimum(closest, _root_object_distance(env))[first_object]
    summary = tracked.tracker.summary()
    return {
        "episodes": n,
        "horizon_s": round(horizon / control_hz, 3),
        "objects": objects,
        "falls_per_episode": round(tracked.tracker.falls / n, 4),
        "first_fell": round(float(first_fell.float().mean()), 4),
        "skill_success": {k: (None if v is None else round(v, 4)) for k, v in summary["skill_success"].items()},
        "skill_segments": summary["skill_segments"],
        "sr": {str(k): round(float((placed >= k).float().mean()), 4) for k in range(1, objects + 1)},
        "approach_m": {"start": round(float(start_dist.mean()), 3), "closest": round(float(closest.mean()), 3)},
        "per_attempt": {"locomotion": walks.summary(), "fetch": fetches.summary(), "carry": carries.summary()},
    }


def seed_jitter(cfg: dict, k: int) -> dict | None:
    """The start perturbation of the k-th pooled seed: none for the first (the tasks' own starts),
    evaluate.start_jitter for the others."""
    return cfg["evaluate"]["start_jitter"] if k else None


def evaluate_seeds(policy_path: Path, cfg: dict, stage_name: str, tasks: list[dict], seeds: int, seed: int = 0) -> dict:
    """evaluate_skills over seeds seed, seed + 1, ... (starts as `seed_jitter`), pooled (one seed:
    evaluate_skills' result)."""
    return pool([evaluate_skills(policy_path, cfg, stage_name, tasks, seed=seed + k, start_jitter=seed_jitter(cfg, k))
                 for k in range(seeds)])


def pool(runs: list[dict]) -> dict:
    """evaluate_skills results of several seeds as one over all their episodes: counts add up,
    rates are weighted by episodes (falls, first_fell, sr, approach) or by segments (skill_success),
    per-attempt shares are recomputed from the summed attempts; `seeds` says how many."""
    if len(runs) == 1:
        return runs[0]
    eps = [r["episodes"] for r in runs]
    n = sum(eps)

    def by_episode(get) -> float:
        return sum(get(r) * e for r, e in zip(runs, eps)) / n

    segments = {k: sum(r["skill_segments"][k] for r in runs) for k in runs[0]["skill_segments"]}
    success = {}
    for k, total in segments.items():
        met = [(r["skill_success"][k] or 0.0) * r["skill_segments"][k] for r in runs if r["skill_success"][k] is not None]
        success[k] = round(sum(met) / total, 4) if met and total else None
    attempts = {}
    for k in runs[0]["per_attempt"]:
        tried, met, fell = (sum(r["per_attempt"][k][f] for r in runs) for f in ("attempts", "succeeded", "fell"))
        attempts[k] = {"attempts": tried, "succeeded": met, "fell": fell, "share": round(met / tried, 4) if tried else None}
    return {
        "episodes": n, "seeds": len(runs), "horizon_s": runs[0]["horizon_s"], "objects": runs[0]["objects"],
        "falls_per_episode": round(by_episode(lambda r: r["falls_per_episode"]), 4),
        "first_fell": round(by_episode(lambda r: r["first_fell"]), 4),
        "skill_success": success, "skill_segments": segments,
        "sr": {k: round(by_episode(lambda r: r["sr"][k]), 4) for k in runs[0]["sr"]},
        "approach_m": {k: round(by_episode(lambda r: r["approach_m"][k]), 3) for k in runs[0]["approach_m"]},
        "per_attempt": attempts,
    }


class Attempts:
    """Per-attempt success of one skill (the module docstring's per_attempt), one row per env."""

    def __init__(self, n: int) -> None:
        self.open = np.zeros(n, dtype=bool)  # begun, not yet succeeded
        self.attempts = self.succeeded = self.fell = 0

    def observe(self, start: np.ndarray, success: np.ndarray) -> None:
        """One step's state: where an attempt begins (if none is open and it has not already
        succeeded) and where its goal is met."""
        self.succeeded += int((self.open & success).sum())
        begun = ~self.open & start & ~success
        self.attempts += int(begun.sum())
        self.open = (self.open | begun) & ~success

    def end(self, rows: np.ndarray, fell: np.ndarray | None = None, met: np.ndarray | None = None) -> None:
        """A step's outcome: an open attempt where `met` succeeded (a goal only the step itself
        shows, as a placement that moves on to the next object); then one still open where the
        episode ended or moved on (`rows`) failed, and counts as fallen where `fell`."""
        if met is not None:
            self.succeeded += int((self.open & met).sum())
            self.open &= ~met
        if fell is not None:
            self.fell += int((self.open & rows & fell).sum())
        self.open &= ~rows

    def summary(self) -> dict:
        share = round(self.succeeded / self.attempts, 4) if self.attempts else None
        return {"attempts": self.attempts, "succeeded": self.succeeded, "fell": self.fell, "share": share}


def _root_object_distance(env) -> np.ndarray:
    """(n,) xy distance from each env's root to its active object."""
    st = skill_inputs(env)
    return _np((st["root_pos"][:, :2] - st["object_pos"][:, :2]).norm(dim=-1))


def _np(x) -> np.ndarray:
    """A host NumPy view or copy of an env array or tensor (the warp env's live on its device)."""
    return x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)
