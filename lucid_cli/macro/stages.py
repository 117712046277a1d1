"""Stage bodies of the macro level (stages/prefill.py, wm_pretrain.py, hlc_train.py call these).

prefill      -> buffer.npz (MacroBuffer), transitions.mcap (one JSON message per transition, fields named), layout.json
wm_pretrain  -> wm.pt, eval.json (held-out one-step / persistence / open-loop errors, one example
                rollout), buffer.npz and layout.json passed on for hlc_train
hlc_train    -> actor.pt (Actor.load), wm.pt, agent.pt (actor, critic, slow critic, optimizers),
                history.jsonl (one line of scalars per iteration), layout.json
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from lucid_cli.config.choices import MF_BUDGETS
from lucid_cli.errors import LucidError
from lucid_cli.macro.collect import Collector, random_policy
from lucid_cli.macro.reward import MacroLayout, MacroReward


def _threads(cfg: dict) -> int:
    return int(cfg["run"]["threads"])


def _device(cfg: dict) -> str:
    dev = cfg["run"]["device"]
    return dev if dev == "cpu" or torch.cuda.is_available() else "cpu"


def _tasks(ctx) -> list[dict]:
    from lucid_cli.llc.stages import load_training_tasks

    return load_training_tasks(ctx.inputs["tasks"].path, 10**6)  # the ID split, whole move lists


def _env(ctx, num_envs: int):
    from lucid_cli.llc.export import load_llc
    from lucid_cli.macro.env import build_macro_env

    llc = load_llc(ctx.inputs["llc_export"].path)
    macro = ctx.cfg["macro"]
    return build_macro_env(ctx.cfg["sim"], int(macro["k_steps"]), _tasks(ctx), llc, num_envs, ctx.seed, _threads(ctx.cfg),
                           seconds_per_object=float(macro["seconds_per_object"]))


def _meta(env) -> dict:
    return {"layout": env.layout.to_dict(), "n_skills": env.n_skills, "offset_max": env.offset_max, "macro_dt": env.macro_dt,
            "skills": list(env.llc.interface.get("skills", []))}


def run_prefill(ctx) -> dict:
    from lucid_cli.wm.buffer import MacroBuffer
    from lucid_cli.wm.mcap_log import write_mcap

    pre = ctx.cfg["prefill"]
    n_envs = int(pre["num_envs"])
    steps = max(1, math.ceil(int(pre["transitions"]) / n_envs))
    env = _env(ctx, n_envs)
    g = torch.Generator().manual_seed(ctx.seed)
    policy = random_policy(env.n_skills, env.offset_max, float(pre["oracle_mix"]), g)
    col = Collector(env, MacroReward(env.layout, "sparse"), window=10**9)  # reward only for episode stats
    buf = MacroBuffer(env.layout.d_c, env.layout.d_f, capacity=steps * n_envs)
    t0 = time.perf_counter()
    with ctx.progress(steps, "pi_rand macro steps") as advance:
        for _ in range(steps):
            rows, _ = col.collect(policy, 1)
            buf.add(rows)
            st = col.episode_stats()
            advance(1, f"episodes {st['episodes']} falls {st.get('fall_rate', 0):.2f}")
    wall = time.perf_counter() - t0
    buf.save(ctx.out / "buffer.npz")
    meta = _meta(env)
    (ctx.out / "layout.json").write_text(json.dumps(meta, indent=1))
    if pre["mcap"]:
        names = {"s_c": list(env.layout.cont_names), "s_f": list(env.layout.flag_names)}
        write_mcap(buf, ctx.out / "transitions.mcap", env.macro_dt, names, meta["skills"])
    d = buf.data
    st = col.episode_stats()
    return {
        "transitions": len(buf),
        "episodes_finished": st["episodes"],
        "fall_rate": st.get("fall_rate"),
        "success": st.get("success"),
        "oracle_agreement": float((d["skill"] == d["oracle"]).mean()),
        "skill_counts": np.bincount(d["skill"], minlength=env.n_skills).tolist(),
        "oracle_counts": np.bincount(d["oracle"], minlength=env.n_skills).tolist(),
        "macro_steps_per_s": len(buf) / wall,
        "control_steps_per_s": env.control_steps * n_envs / wall,
    }


def _load_meta(art) -> dict:
    return json.loads(art.file("layout.json").read_text())


def run_wm_pretrain(ctx) -> dict:
    from lucid_cli.wm.buffer import MacroBuffer
    from lucid_cli.wm.eval import evaluate_wm, open_loop_example
    from lucid_cli.wm.losses import WMTrainer
    from lucid_cli.wm.model import WorldModel

    w = ctx.cfg["wm"]
    pre = ctx.inputs["prefill"]
    meta = _load_meta(pre)
    buf = MacroBuffer.load(pre.file("buffer.npz"))
    train, held = buf.split_by_episode(float(w["holdout"]), ctx.seed)
    if len(train) == 0:
        raise LucidError("wm_pretrain: the prefill buffer has no training transitions; raise prefill.transitions")
    torch.manual_seed(ctx.seed)
    device = _device(ctx.cfg)
    wm = WorldModel(buf.d_c, buf.d_f, meta["n_skills"], meta["offset_max"], list(w["hidden"])).to(device)
    trainer = WMTrainer(wm, float(w["learning_rate"]), float(w["grad_clip"]), float(w["lambda_flags"]), float(w["lambda_cont"]))
    rng = np.random.default_rng(ctx.seed)
    updates, bs = int(w["pretrain_updates"]), int(w["batch_size"])
    tb = ctx.tensorboard()
    terms: dict = {}
    from lucid_cli.wm.buffer import WM_FIELDS

    with ctx.progress(updates, "WM updates") as advance:
        for i in range(updates):
            terms = trainer.update(train.sample(bs, rng, device=device, fields=WM_FIELDS))
            if tb is not None and i % 10 == 0:
                for k, v in terms.items():  # x-axis: WM updates (pretraining has no env steps)
                    tb.add_scalar(k, v, i)
            advance(1, f"loss {terms['wm/loss']:.4f}")
    wm.cpu()  # evaluation and the artifact are on the CPU
    wm.save(ctx.out / "wm.pt")
    horizon = int(w["eval_horizon"])
    ev = evaluate_wm(wm, held if len(held) else train, horizon)
    ev["held_out"] = bool(len(held))
    ev["dims"] = ev["cont_names"] = meta["layout"]["cont_names"]
    ev["flag_names"] = meta["layout"]["flag_names"]
    ev["example"] = open_loop_example(wm, held if len(held) else train, horizon)
    ev["train_terms"] = terms
    (ctx.out / "eval.json").write_text(json.dumps(ev, indent=1))
    shutil.copyfile(pre.file("buffer.npz"), ctx.out / "buffer.npz")
    shutil.copyfile(pre.file("layout.json"), ctx.out / "layout.json")
    one, ol = ev["one_step"], ev["open_loop"]
    metrics = {
        "updates": updates,
        "train_transitions": len(train),
        "held_out_transitions": len(held),
        "final_loss": terms.get("wm/loss"),
        "one_step_rmse": one["rmse"],
        "persistence_rmse": one["persistence_rmse"],
        "beats_persistence": bool(one["rmse"] < one["persistence_rmse"]),
        "flag_accuracy": one.get("flag_accuracy"),
        "persistence_flag_accuracy": one.get("persistence_flag_accuracy"),
        "cont_auc": one["cont_auc"],
        "open_loop_rmse": dict(zip([str(h) for h in ol["horizon"]], ol["rmse"])),
        "open_loop_persistence_rmse": dict(zip([str(h) for h in ol["horizon"]], ol["persistence_rmse"])),
    }
    ctx.close_tensorboard(tb, metrics)
    return metrics


def real_transitions(hlc: dict, iterations: int, num_envs: int, prefilled: int) -> int:
    """Real macro transitions an HLC learned from: the prefill buffer plus `collect_steps` per env
    per iteration for LUCID; `mf_rollout` per env per iteration for the MF baseline (no prefill)."""
    if hlc["algo"] == "mf":
        return iterations * int(hlc["mf_rollout"]) * num_envs
    return prefilled + iterations * int(hlc["collect_steps"]) * num_envs


def mf_iterations_at_lucid_budget(hlc: dict, num_envs: int, prefilled: int) -> int:
    """MF iterations whose real transitions match what LUCID's hlc_train uses (paper: a
    model-based method is compared at equal real samples)."""
    lucid = real_transitions({**hlc, "algo": "wm"}, int(hlc["iterations"]), num_envs, prefilled)
    return max(1, math.ceil(lucid / (int(hlc["mf_rollout"]) * num_envs)))


def run_hlc_train(ctx) -> dict:
    from lucid_cli.hlc.train import save_history, train_hlc
    from lucid_cli.wm.buffer import MacroBuffer
    from lucid_cli.wm.model import WorldModel

    hlc, wm_cfg, macro = ctx.cfg["hlc"], ctx.cfg["wm"], ctx.cfg["macro"]
    src = ctx.inputs["wm_pretrain"]
    meta = _load_meta(src)
    wm = WorldModel.load(src.file("wm.pt"))
    buf = MacroBuffer.load(src.file("buffer.npz"))
    prefilled = len(buf)
    if hlc["algo"] == "mf" and hlc["mf_budget"] == "lucid":
        hlc = {**hlc, "iterations": mf_iterations_at_lucid_budget(hlc, int(hlc["num_envs"]), prefilled)}
    elif hlc["mf_budget"] not in MF_BUDGETS:
        raise LucidError(f"hlc.mf_budget is {hlc['mf_budget']!r}; use one of {', '.join(MF_BUDGETS)}")
    env = _env(ctx, int(hlc["num_envs"]))
    layout = MacroLayout.from_dict(meta["layout"])
    if layout != env.layout:
        raise LucidError("hlc_train: the env's macro state layout differs from the prefill buffer's; rerun prefill")
    reward = MacroReward.from_config(layout, macro)
    tb = ctx.tensorboard()

    def log(k, m):
        # hlc/ and wm/ tags against the real macro transitions learned from (a model-based
        # method's x-axis); wm/ terms are Algorithm 1's world-model updates
        if tb is not None:
            step = int(m.get("real/transitions", k))
            for key, v in m.items():
                if isinstance(v, (int, float)) and v is not None and key != "iteration":
                    tb.add_scalar(key if key.startswith("wm/") else f"hlc/{key}", v, step)

    t0 = time.perf_counter()
    with ctx.progress(int(hlc["iterations"]), f"Algorithm 1 ({hlc['algo']}, {macro['reward']})") as advance:
        res = train_hlc(env, wm, buf, reward, hlc, wm_cfg, seed=ctx.seed, work_dir=Path(ctx.work), log=log, advance=advance, device=_device(ctx.cfg))
    wall = time.perf_counter() - t0
    res.agent.actor.cpu().save(ctx.out / "actor.pt")
    res.wm.cpu().save(ctx.out / "wm.pt")
    torch.save(res.agent.state_dict(), ctx.out / "agent.pt")
    save_history(res.history, ctx.out / "history.jsonl")
    (ctx.out / "layout.json").write_text(json.dumps(meta, indent=1))
    last = res.history[-1] if res.history else {}
    pick = lambda key: last.get(key)
    metrics = {
        "algo": hlc["algo"],
        "reward": macro["reward"],
        "iterations": len(res.history),
        "resumed_from": res.resumed_from,
        "real_success": pick("real/success"),
        "real_return": pick("real/return"),
        "real_fall_rate": pick("real/fall_rate"),
        "real_subtasks": pick("real/subtasks"),
        "imagined_return": pick("imagined/return"),
        "wm_loss": pick("wm/loss"),
        "entropy": pick("actor/entropy"),
        "beta_bc_final": pick("beta_bc"),
        "buffer_size": len(res.buffer),
        "real_transitions": real_transitions(hlc, len(res.history), int(hlc["num_envs"]), prefilled),
        "wall_s": wall,
        "control_steps": env.control_steps * env.num_envs,
    }
    ctx.close_tensorboard(tb, metrics)
    return metrics
