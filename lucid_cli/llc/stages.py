"""Stage bodies of the LLC curriculum and export (stages/llc_*.py call these).

Each curriculum stage trains on the `tasks` ID split in the LlcEnv with its own task-reward
weights, RSI clip set and objects per episode (config `llc.<stage>`), warm-starting from the
previous stage's policy.pt; everything else is shared.
"""

from __future__ import annotations

import json
from pathlib import Path

from lucid_cli.errors import LucidError, NotBuiltError
from lucid_cli.llc.train import STAGE_KEYS, train_stage

PREVIOUS = {"llc_carry": None, "llc_rearrange": "llc_carry", "llc_chain": "llc_rearrange"}


def load_training_tasks(tasks_dir: Path, objects_per_episode: int) -> list[dict]:
    """The ID split's task dicts, each cut to its first `objects_per_episode` moves."""
    folder = Path(tasks_dir) / "id"
    paths = sorted(folder.glob("*.json"))
    if not paths:
        raise LucidError(f"no ID tasks under {folder}; rerun `lucid run --stage tasks`")
    tasks = []
    for p in paths:
        task = json.loads(p.read_text())
        if objects_per_episode < 1:
            raise LucidError("llc.<stage>.objects_per_episode must be >= 1")
        task["move"] = list(task["move"])[:objects_per_episode]
        tasks.append(task)
    return tasks


def motion_sources(motion_dir: Path, rsi_skills: list[str], seed: int):
    """(demo sampler over every clip's AMP windows, RSI sampler over the stage's skills)."""
    try:
        from lucid_cli.motion.library import MotionLibrary  # issue 4
    except ImportError:
        raise NotBuiltError("the motion library (lucid_cli.motion.library) is not built yet (issue 4)") from None
    lib = MotionLibrary.load(motion_dir)
    return lib.demo_sampler(seed=seed), lib.rsi_sampler(rsi_skills)


def run_curriculum_stage(ctx, stage_name: str) -> dict:
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    cfg = ctx.cfg
    llc = cfg["llc"]
    stage_cfg = llc[STAGE_KEYS[stage_name]]
    tasks = load_training_tasks(ctx.inputs["tasks"].path, int(stage_cfg["objects_per_episode"]))
    demo, rsi = motion_sources(ctx.inputs["motion"].path, list(stage_cfg["rsi_skills"]), ctx.seed)
    threads = int(cfg.get("run", {}).get("threads", 0))

    def env_factory(num_envs: int) -> LlcEnv:
        env_cfg = EnvConfig.from_config(
            cfg["sim"], num_envs=num_envs, threads=threads, latent_dim=int(llc["latent"]["dim"]),
            reward_weights=dict(stage_cfg["reward_weights"]), seed=ctx.seed,
        )
        return LlcEnv(env_cfg, tasks, rsi_sampler=rsi, device="cpu")

    previous = PREVIOUS[stage_name]
    warm = ctx.inputs[previous].file("policy.pt") if previous else None
    cfg = {**cfg, "seed": ctx.seed}
    return train_stage(stage_name, cfg, env_factory, demo, warm, ctx.work, ctx.out, ctx.progress)


def run_export(ctx) -> dict:
    from lucid_cli.llc.export import export_llc

    policy = ctx.inputs["llc_chain"].file("policy.pt")
    return export_llc(policy, ctx.out, ctx.cfg["llc"]["latent"], seed=ctx.seed)
