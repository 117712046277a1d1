"""Stage bodies of the LLC curriculum and export (stages/llc_*.py call these).

Each curriculum stage trains on the `tasks` ID split in the LlcEnv with its own task-reward
weights, RSI clip set and objects per episode (config `llc.<stage>`), warm-starting from the
previous stage's policy.pt; everything else is shared.
"""

from __future__ import annotations

import json
from pathlib import Path

from lucid_cli.errors import LucidError
from lucid_cli.llc.distributed import RANK_SEED_STRIDE, rank_threads
from lucid_cli.llc.train import STAGE_KEYS, train_stage
from lucid_cli.pipeline.keys import require_file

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


SET_DOWN_SKILLS = ("release",)  # clips whose reference-state starts are anchored at the task's goal


def motion_sources(motion_dir: Path, rsi_skills: list[str], seed: int, history: int = 10, fetch_tail: float = 0.0):
    """(demo sampler over every clip's AMP windows, RSI sampler over the stage's skills), in
    the forms AMPPPO.attach_demo and LlcEnv's `rsi_sampler` take.

    Two conventions differ between the library and the env and are bridged here:
    - AMP windows: the library's are oldest step first, LlcEnv's `amp_obs` newest first; demo
      windows are flipped to the env's order so the discriminator compares like with like.
    - RSI: the env wants a dict (qpos, qvel, box_pos, box_quat, box_linvel, box_angvel in the
      world frame, amp_history of the *previous* steps newest first). Each reset row draws one
      of the stage's skills uniformly, then a frame of that skill's clips; box clips are drawn
      nearest the task box's size (`box_size`), and rows of box-free clips (locomotion) carry
      NaN box keys, so the env keeps the task's own object there. With `fetch_tail` > 0, fetch
      frames come from the last `fetch_tail` seconds of their clips only (the pick-up). Rows of
      a set-down skill (SET_DOWN_SKILLS) also carry `box_end`, the clip's last box position, so
      the env places them where the clip's box ends on the task's goal (elsewhere NaN: placed on
      the task's box); anchored on the box, a set-down started 3.5 m from its goal and never
      practised setting down there (docs/BENCHMARKS.md).
    """
    import numpy as np
    import torch

    from lucid_cli.motion.amp_features import AMP_FEATURE_DIM
    from lucid_cli.motion.library import MotionLibrary
    from lucid_cli.sim import kinematics as K

    lib = MotionLibrary.load(motion_dir)
    base = lib.demo_sampler(history=history, seed=seed)

    def demo(n: int) -> torch.Tensor:
        w = base(n).reshape(n, history, -1)
        return w.flip(1).reshape(n, -1).contiguous()

    demo.rng = base.rng  # the stream an exact resume restores

    skills = list(rsi_skills)
    lib.clip_ids(skills)  # refuses a skill the library lacks, naming it
    boxed = {s: any(c.has_box for c in lib.clips if c.skill == s) for s in skills}

    def rsi(n: int, rng: np.random.Generator, box_size=None) -> dict:
        pick = rng.integers(0, len(skills), size=n)
        out = {"qpos": np.zeros((n, 35)), "qvel": np.zeros((n, 34)),
               "amp_history": np.zeros((n, history - 1, AMP_FEATURE_DIM), np.float32),
               "box_pos": np.full((n, 3), np.nan), "box_quat": np.full((n, 4), np.nan),
               "box_linvel": np.full((n, 3), np.nan), "box_angvel": np.full((n, 3), np.nan),
               "box_end": np.full((n, 3), np.nan)}
        for k, skill in enumerate(skills):
            rows = np.flatnonzero(pick == k)
            if not len(rows):
                continue
            size = None if box_size is None or not boxed[skill] else np.asarray(box_size)[rows]
            st = lib.sample_states(len(rows), rng, [skill], history, box_size=size,
                                   tail=fetch_tail if skill == "fetch" else 0.0)
            out["qpos"][rows], out["qvel"][rows] = st.qpos, st.qvel
            out["amp_history"][rows] = st.amp_history[:, :-1][:, ::-1]
            if boxed[skill]:
                rot = K.quat_to_mat(st.box_quat)  # (w, x, y, z)
                out["box_pos"][rows], out["box_quat"][rows] = st.box_pos, st.box_quat
                out["box_linvel"][rows] = st.box_vel[:, :3]
                out["box_angvel"][rows] = np.einsum("nij,nj->ni", rot, st.box_vel[:, 3:])
                if skill in SET_DOWN_SKILLS:
                    out["box_end"][rows] = np.stack([lib.clips[c].box_pos[-1] for c in st.clip])
        return out

    return demo, rsi


def default_pose_action(sim: dict):
    """The action whose PD targets are the humanoid's default standing pose (zero with the gait
    prior, whose reference already is that pose while standing)."""
    import torch

    from lucid_cli.sim import humanoid as H

    if sim["gait"]["speed"] > 0:
        return torch.zeros(H.NUM_HINGES)

    hinges = H.default_qpos()[7:]
    return torch.as_tensor((hinges - H.pd_offset()) / H.pd_scale(), dtype=torch.float32)


def run_curriculum_stage(ctx, stage_name: str) -> dict:
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    cfg = ctx.cfg
    llc = cfg["llc"]
    stage_cfg = llc[STAGE_KEYS[stage_name]]
    tasks = load_training_tasks(ctx.inputs["tasks"].path, int(stage_cfg["objects_per_episode"]))
    demo, rsi = motion_sources(ctx.inputs["motion"].path, list(stage_cfg["rsi_skills"]), ctx.seed,
                               history=int(cfg["sim"]["amp_history"]), fetch_tail=float(stage_cfg["rsi_fetch_tail"]))
    threads, seed = int(cfg["run"]["threads"]), ctx.seed

    def env_factory(num_envs: int, rank: int = 0, world: int = 1) -> LlcEnv:
        # data-parallel ranks (llc.ppo.num_processes) get their own seeds and share the cores;
        # they receive this factory pickled, so it holds plain values, not ctx
        env_cfg = EnvConfig.from_config(
            cfg["sim"], num_envs=num_envs, threads=rank_threads(threads, world),
            latent_dim=int(llc["latent"]["dim"]), reward_weights=dict(stage_cfg["reward_weights"]),
            seed=seed + RANK_SEED_STRIDE * rank,
            assist=stage_cfg.get("assist"),  # training wheels: the carry and rearrange stages
            stall_seconds=float(stage_cfg["stall_seconds"]),
        )
        return LlcEnv(env_cfg, tasks, rsi_sampler=rsi, device="cpu")

    previous = PREVIOUS[stage_name]
    warm = ctx.inputs[previous].file("policy.pt") if previous else require_file("llc.init_from", llc["init_from"])
    cfg = {**cfg, "seed": ctx.seed}
    metrics = train_stage(stage_name, cfg, env_factory, demo, warm, ctx.work, ctx.out, ctx.progress,
                          default_action=default_pose_action(cfg["sim"]))
    if previous:
        metrics["warm_start"] = f"{previous}/{ctx.inputs[previous].key[:12]}"
    elif warm is not None:
        metrics["warm_start"] = str(llc["init_from"])
    # the oracle driving the trained policy on the ID split, in evaluation episodes
    from lucid_cli.llc.skill_eval import evaluate_skills

    metrics["eval"] = evaluate_skills(ctx.out / "policy.pt", cfg, stage_name, tasks, seed=ctx.seed)
    (ctx.out / "eval.json").write_text(json.dumps(metrics["eval"], indent=1))
    return metrics


def run_export(ctx) -> dict:
    from lucid_cli.llc.export import export_llc

    policy = ctx.inputs["llc_chain"].file("policy.pt")
    return export_llc(policy, ctx.out, ctx.cfg["llc"]["latent"], seed=ctx.seed)
