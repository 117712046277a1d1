"""`lucid bench train`: LLC training throughput (AMP-PPO on the humanoid env).

Runs a few real training iterations at the profile's sizes (envs, horizon, nets, batches) and
reports samples/s for collection and for the update separately, the ratio of training
samples/s to the raw physics rate of the same scene (measured in the same run), plus where time
goes: physics (the backend's substeps), the rest of the env (observations, rewards, resets),
the policy (actor + critic forward) and the style reward / bookkeeping of AMP-PPO.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from pathlib import Path

import torch

from lucid_cli.errors import LucidError
from lucid_cli.threads import torch_threads


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

        return timed


@contextlib.contextmanager
def _patched(obj, name: str, new):
    old = getattr(obj, name)
    setattr(obj, name, new)
    try:
        yield
    finally:
        setattr(obj, name, old)


def _demo_source(cfg: dict, folder: Path, seed: int):
    """Demo windows from the motion library built from the config's `motion` section."""
    from lucid_cli.llc.stages import motion_sources
    from lucid_cli.motion.build import build_library

    lib, _ = build_library(cfg["motion"], float(cfg["sim"]["timestep"]) * int(cfg["sim"]["substeps"]))
    lib.save(folder)
    demo, _ = motion_sources(folder, ["locomotion"], seed, history=int(cfg["sim"]["amp_history"]))
    return demo


def _training_tasks(cfg: dict, folder: Path, stage_cfg: dict) -> list:
    """A few seeded task specs of the config's rooms, as the LLC stage loads them."""
    from lucid_cli.llc.stages import load_training_tasks
    from lucid_cli.sim.tasks import build_splits

    build_splits({**cfg["tasks"], "n_id": 4, "n_ood": 1, "n_ext": 1}, folder, max_boxes=int(cfg["sim"]["max_boxes"]),
                 max_furniture=int(cfg["sim"]["max_furniture"]), box_density=float(cfg["sim"]["box_density"]))
    return load_training_tasks(folder, int(stage_cfg["objects_per_episode"]))


def bench_train(cfg: dict, iterations: int = 3, stage: str = "llc_carry") -> dict:
    """Time `iterations` AMP-PPO iterations at the sizes of `cfg` (a resolved config)."""
    from lucid_cli.llc import amp_ppo
    from lucid_cli.llc.stages import default_pose_action
    from lucid_cli.llc.train import STAGE_KEYS, train_stage
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    llc = cfg["llc"]
    stage_cfg = llc[STAGE_KEYS[stage]]
    tmp = Path(tempfile.mkdtemp(prefix="lucid-bench-train-"))
    tasks = _training_tasks(cfg, tmp / "tasks", stage_cfg)
    timer = _Timer()
    envs: list = []

    def env_factory(n: int):
        env_cfg = EnvConfig.from_config(cfg["sim"], num_envs=n, threads=int(cfg["run"]["threads"]),
                                        latent_dim=int(llc["latent"]["dim"]),
                                        reward_weights=dict(stage_cfg["reward_weights"]), seed=int(cfg["seed"]))
        env = LlcEnv(env_cfg, tasks, device="cpu")
        env.backend.step = timer.wrap("physics", env.backend.step)
        env.step = timer.wrap("env", env.step)
        envs.append(env)
        return env

    demo = _demo_source(cfg, tmp / "motion", int(cfg["seed"]))
    run_cfg = {**cfg, "llc": {**llc, STAGE_KEYS[stage]: {**stage_cfg, "iterations": int(iterations)}},
               "run": {**cfg["run"], "progress": False}}
    cls = amp_ppo.AMPPPO
    with _patched(cls, "act", timer.wrap("policy", cls.act)), \
            _patched(cls, "process_env_step", timer.wrap("amp_step", cls.process_env_step)), \
            _patched(cls, "update", timer.wrap("update", cls.update)), \
            _patched(cls, "compute_returns", timer.wrap("returns", cls.compute_returns)):
        t0 = time.perf_counter()
        with torch_threads(cfg["run"]["torch_threads"]):  # as the engine runs stage bodies
            metrics = train_stage(stage, run_cfg, env_factory, demo, None, tmp / "work", tmp / "out",
                                  default_action=default_pose_action(cfg["sim"]))
        wall = time.perf_counter() - t0
    if not envs:
        raise LucidError("bench train: the env was never built")
    import json

    history = json.loads((tmp / "out" / "history.json").read_text())
    collect = sum(r["collect_s"] for r in history)
    learn = sum(r["learn_s"] for r in history)
    samples = metrics["samples"]
    s = timer.seconds
    physics = s.get("physics", 0.0)
    env_other = s.get("env", 0.0) - physics
    policy = s.get("policy", 0.0)
    amp_step = s.get("amp_step", 0.0)
    update = s.get("update", 0.0) + s.get("returns", 0.0)
    glue = max(0.0, collect - s.get("env", 0.0) - policy - amp_step)  # SkillEnv (oracle, latent), logger
    total = collect + learn
    # the physical limit in the same run: raw mujoco.batch control steps/s of the same scene
    from lucid_cli.bench.sim import bench_sim

    raw = bench_sim(envs_list=(int(llc["ppo"]["num_envs"]),), steps=100, rounds=3,
                    threads=int(cfg["run"]["threads"]), cfg=cfg)["results"][0]["raw_steps_per_s"]
    row = {
        "envs": int(llc["ppo"]["num_envs"]),
        "horizon": int(llc["ppo"]["num_steps_per_env"]),
        "iterations": int(iterations),
        "samples": int(samples),
        "collect_samples_per_s": samples / collect,
        "update_samples_per_s": samples / learn,
        "total_samples_per_s": samples / total,
        "raw_physics_steps_per_s": raw,
        "ratio_to_raw_physics": samples / total / raw,
        "share_physics": physics / total,
        "share_env_other": env_other / total,
        "share_policy": policy / total,
        "share_amp_reward": amp_step / total,
        "share_skill_glue": glue / total,
        "share_update": update / total,
    }
    return {"results": [row], "wall_s": wall, "torch_threads": int(cfg["run"]["torch_threads"]),
            "actor_hidden": llc["policy"]["actor_hidden"], "disc_hidden": llc["policy"]["disc_hidden"]}


def bench_processes(cfg: dict, iterations: int = 3, counts: tuple[int, ...] = (1, 2), stage: str = "llc_carry") -> dict:
    """Training samples/s with `llc.ppo.num_processes` = each of `counts`, in one run: every rank
    steps the profile's `num_envs`, so a count of N collects N x the samples per iteration. The
    time is rank 0's collection + update (ranks meet at every update), without env start-up."""
    import json

    from lucid_cli.llc.distributed import RANK_SEED_STRIDE, rank_threads
    from lucid_cli.llc.stages import default_pose_action
    from lucid_cli.llc.train import STAGE_KEYS, train_stage
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    llc = cfg["llc"]
    stage_cfg = llc[STAGE_KEYS[stage]]
    tmp = Path(tempfile.mkdtemp(prefix="lucid-bench-processes-"))
    tasks = _training_tasks(cfg, tmp / "tasks", stage_cfg)
    demo = _demo_source(cfg, tmp / "motion", int(cfg["seed"]))
    threads = int(cfg["run"]["threads"])

    def env_factory(n: int, rank: int = 0, world: int = 1):
        env_cfg = EnvConfig.from_config(cfg["sim"], num_envs=n, threads=rank_threads(threads, world),
                                        latent_dim=int(llc["latent"]["dim"]), reward_weights=dict(stage_cfg["reward_weights"]),
                                        seed=int(cfg["seed"]) + RANK_SEED_STRIDE * rank)
        return LlcEnv(env_cfg, tasks, device="cpu")

    rows = []
    for n in counts:
        run_cfg = {**cfg, "llc": {**llc, "ppo": {**llc["ppo"], "num_processes": int(n)},
                                  STAGE_KEYS[stage]: {**stage_cfg, "iterations": int(iterations)}},
                   "run": {**cfg["run"], "progress": False}}
        with torch_threads(cfg["run"]["torch_threads"]):
            metrics = train_stage(stage, run_cfg, env_factory, demo, None, tmp / f"work{n}", tmp / f"out{n}",
                                  default_action=default_pose_action(cfg["sim"]))
        history = json.loads((tmp / f"out{n}" / "history.json").read_text())
        collect, learn = (sum(r[k] for r in history) for k in ("collect_s", "learn_s"))
        rows.append({"processes": int(n), "envs_per_process": int(llc["ppo"]["num_envs"]), "samples": int(metrics["samples"]),
                     "samples_per_s": metrics["samples"] / (collect + learn),
                     "collect_s_per_iteration": collect / len(history), "update_s_per_iteration": learn / len(history)})
    from lucid_cli.bench.sim import bench_sim  # the physical limit in the same run, as bench_train's

    raw = bench_sim(envs_list=(int(llc["ppo"]["num_envs"]),), steps=100, rounds=3, threads=threads, cfg=cfg)["results"][0]["raw_steps_per_s"]
    for r in rows:
        r["ratio_to_first"] = r["samples_per_s"] / rows[0]["samples_per_s"]
        r["ratio_to_raw_physics"] = r["samples_per_s"] / raw
    return {"results": rows, "raw_physics_steps_per_s": raw, "cpus": os.cpu_count(), "torch_threads": int(cfg["run"]["torch_threads"])}
