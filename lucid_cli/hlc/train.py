"""Joint world-model and HLC training: the paper's Algorithm 1 (lines 11-20), and its MF ablation.

Per iteration (hlc.algo = wm):
  1. collect `collect_steps` real macro steps per env with the current HLC (oracle-labelled);
  2. refresh the replay buffer with them (FIFO at `buffer_capacity`);
  3. `wm_updates` world-model updates on buffer mini-batches;
  4. `updates_per_iter` times: sample batch_size * seq_len real start states, imagine Q steps,
     update the critic, then the actor with beta_BC * BC on the start states' oracle labels,
     then the slow critic (EMA);
  5. beta_BC <- bc_start * max(0, 1 - (k + 1) / bc_decay_iters).
hlc.algo = mf replaces 3-4 by PPO on the collected real transitions (lucid_cli.hlc.mf).

Both models, the optimizers, the buffer, the RNG states, the log history and (where the env can
give it) the envs' state with the collector's episode bookkeeping are checkpointed into
`work_dir` every `checkpoint_every` iterations; a rerun with the same work dir resumes, and
commits the same models as an uninterrupted run.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from lucid_cli.config.choices import HLC_ALGOS as ALGOS
from lucid_cli.errors import LucidError
from lucid_cli.hlc.dreamer import ACConfig, ActorCritic, imagine
from lucid_cli.macro.collect import Collector
from lucid_cli.wm.buffer import WM_FIELDS, MacroBuffer
from lucid_cli.wm.losses import WMTrainer
from lucid_cli.wm.model import WorldModel


def beta_bc(k: int, start: float, decay_iters: int) -> float:
    """Linear anneal of the oracle BC coefficient from `start` to 0 over `decay_iters` iterations."""
    if decay_iters <= 0:
        return 0.0
    return float(start) * max(0.0, 1.0 - k / decay_iters)


@dataclass
class TrainResult:
    agent: ActorCritic
    wm: WorldModel
    buffer: MacroBuffer
    history: list[dict] = field(default_factory=list)
    resumed_from: int = 0


def _ckpt_path(work_dir: Path) -> Path:
    return work_dir / "hlc_train.pt"


def train_hlc(
    env,
    wm: WorldModel,
    buffer: MacroBuffer,
    reward_fn,
    hlc: dict,
    wm_cfg: dict,
    seed: int = 0,
    work_dir: Path | None = None,
    log: Callable[[int, dict], None] | None = None,
    advance: Callable | None = None,
    device: str = "cpu",
) -> TrainResult:
    """Algorithm 1 (or the MF baseline) from `buffer`; `hlc` and `wm_cfg` are whole validated
    config sections (every key base.yaml gives them), so no default is repeated here."""
    algo = hlc["algo"]
    if algo not in ALGOS:
        raise LucidError(f"hlc.algo is {algo!r}; use one of {', '.join(ALGOS)}")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    cfg = ACConfig.from_config(hlc)
    agent = ActorCritic(env.layout.d_c, env.layout.d_f, env.n_skills, env.offset_max, cfg)
    for net in (agent.actor, agent.critic, agent.slow, wm):
        net.to(device)  # in place: the optimizers keep their parameters
    trainer = WMTrainer(wm, lr=wm_cfg["learning_rate"], grad_clip=wm_cfg["grad_clip"],
                        lambda_flags=wm_cfg["lambda_flags"], lambda_cont=wm_cfg["lambda_cont"])
    buffer.capacity = int(hlc["buffer_capacity"])
    mf = None
    if algo == "mf":
        from lucid_cli.hlc.mf import PPOConfig, PPOTrainer

        mf = PPOTrainer(agent, PPOConfig.from_config(hlc), device)

    history: list[dict] = []
    start = 0
    ckpt = _ckpt_path(work_dir) if work_dir is not None else None
    if ckpt is not None and ckpt.exists():
        sd = torch.load(ckpt, map_location=device, weights_only=False)
        agent.load_state_dict(sd["agent"])
        trainer.load_state_dict(sd["wm_trainer"])
        buffer = MacroBuffer.load(work_dir / sd["buffer_file"], capacity=buffer.capacity)
        rng.bit_generator.state = sd["rng"]
        torch.set_rng_state(sd["torch_rng"].cpu())
        history, start = sd["history"], int(sd["iteration"])
        if advance is not None and start:
            advance(start, "resumed")

    if start == 0 and len(buffer):
        agent.observe(torch.as_tensor(buffer.data["s_c"], device=device))  # input statistics from the prefilled buffer
    first_episode = int(buffer.data["episode"].max()) + 1 if len(buffer) else 0
    collector = Collector(env, reward_fn, first_episode=first_episode)
    if start and sd["env_state"] is not None:  # exact resume: the envs go on mid-episode
        env.load_state_dict(sd["env_state"])
        collector.load_state_dict(sd["collector"])
        torch.set_rng_state(sd["torch_rng"].cpu())  # again: the collector's reset may have drawn from it
    # real macro transitions the HLC has learned from so far: LUCID's start with the prefill
    # buffer (its WM and imagination start states come from it); the MF baseline's do not
    seen = history[-1]["real/transitions"] if history else (len(buffer) if algo == "wm" else 0)
    iterations = int(hlc["iterations"])
    collect_steps = int(hlc["collect_steps"])
    n_start = int(hlc["batch_size"]) * int(hlc["seq_len"])
    horizon = int(hlc["imagine_horizon"])
    every = int(hlc["checkpoint_every"])

    def policy(s_c, s_f, oracle):
        return agent.actor.act(s_c.to(device), s_f.to(device))

    for k in range(start, iterations):
        beta = beta_bc(k, hlc["bc_start"], int(hlc["bc_decay_iters"]))
        m: dict = {"iteration": k, "beta_bc": beta}
        if algo == "wm":
            rows, cstats = collector.collect(policy, collect_steps)
            buffer.add(rows)
            agent.observe(rows["s_c"].to(device))
            for _ in range(int(hlc["wm_updates"])):
                m.update(trainer.update(buffer.sample(int(wm_cfg["batch_size"]), rng, device=device, fields=WM_FIELDS)))
            for _ in range(int(hlc["updates_per_iter"])):
                d = buffer.sample(n_start, rng, device=device, fields=("s_c", "s_f", "oracle"))
                traj = imagine(wm, agent.actor, d["s_c"], d["s_f"], horizon, reward_fn)
                m.update(agent.update_imagined(traj, d["oracle"], beta))
        else:
            rows, mstats = mf.iterate(collector, beta)
            buffer.add(rows)
            m.update(mstats)
            cstats = {}
        m["real/reward_per_step"] = cstats.get("reward_per_step", m.get("real/reward_per_step"))
        m.update({f"real/{key}": v for key, v in collector.episode_stats().items()})
        m["buffer/size"] = len(buffer)
        seen += len(rows["s_c"])
        m["real/transitions"] = seen
        history.append(m)
        if log is not None:
            log(k, m)
        if advance is not None:
            advance(1, f"SR {m.get('real/success', 0):.2f} R {m.get('real/return', 0):.2f} beta {beta:.2f}")
        if ckpt is not None and ((k + 1) % every == 0 or k + 1 == iterations):
            _checkpoint(work_dir, ckpt, k + 1, buffer, {
                "agent": agent.state_dict(), "wm_trainer": trainer.state_dict(), "rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "history": history, "iteration": k + 1,
                "env_state": env.state_dict() if callable(getattr(env, "state_dict", None)) else None,
                "collector": collector.state_dict(),
            })
    return TrainResult(agent, wm, buffer, history, start)


def _checkpoint(work_dir: Path, ckpt: Path, iteration: int, buffer: MacroBuffer, state: dict) -> None:
    """One resume point as a unit: the buffer goes to a file of its own iteration, then the
    checkpoint that names it replaces the old one (atomic rename), then older buffers go. A crash
    at any point leaves a checkpoint whose buffer file exists and matches it."""
    name = f"buffer-{iteration}.npz"
    buffer.save(work_dir / "buffer.tmp.npz")
    (work_dir / "buffer.tmp.npz").replace(work_dir / name)
    torch.save({**state, "buffer_file": name}, work_dir / "hlc_train.tmp.pt")
    (work_dir / "hlc_train.tmp.pt").replace(ckpt)
    for old in work_dir.glob("buffer*.npz"):
        if old.name not in (name, "buffer.tmp.npz"):
            old.unlink(missing_ok=True)


def save_history(history: list[dict], path: Path) -> None:
    with open(path, "w") as fh:
        for m in history:
            fh.write(json.dumps(m) + "\n")
