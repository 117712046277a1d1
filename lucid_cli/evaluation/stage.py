"""The `evaluate` stage body: episodes of every method, the latent probe, results.json.

`run_evaluate(ctx, make_env)` is all of it; `make_env(tasks, seed) -> MacroEnv` is the only
thing it needs from the simulator side (one env per task, the frozen LLC inside, see the
runner's module docstring for the extras it reads). `default_env_factory(ctx)` builds the
humanoid macro env from the stage's upstream artifacts once lucid_cli.macro.env provides it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from lucid_cli.errors import LucidError, NotBuiltError
from lucid_cli.evaluation.handoff import HandoffTeleport
from lucid_cli.evaluation.probe import drive_commands, probe_record
from lucid_cli.evaluation.runner import EvalProtocol, FSMPolicy, HLCPolicy, OraclePolicy, WMErrors, evaluate_methods
from lucid_cli.sim.macro_state import CONT_NAMES

ACTOR_FILES = ("actor.pt", "hlc_actor.pt")  # where hlc_train may keep the actor (Actor.save format)


def default_env_factory(ctx) -> Callable:
    """The humanoid macro env over this run's frozen LLC (lucid_cli.macro.env.make_macro_env)."""
    try:
        from lucid_cli.macro.env import make_macro_env
    except ImportError:
        raise NotBuiltError("stage evaluate needs the humanoid macro env (lucid_cli.macro.env.make_macro_env), "
                            "which is not built yet (issue 6: macro level)") from None
    # plain values only: the factory travels to Ray workers with the evaluation shards
    llc_dir = ctx.inputs["llc_export"].path
    sim, macro, jitter = ctx.cfg["sim"], ctx.cfg["macro"], ctx.cfg["evaluate"]["start_jitter"]
    threads = int(ctx.cfg["run"]["threads"])

    def make(tasks, seed):
        return make_macro_env(tasks=tasks, llc_dir=llc_dir, sim=sim, macro=macro, seed=int(seed), threads=threads,
                              start_jitter=jitter)

    return make


def load_actor(hlc_art):
    from lucid_cli.hlc.actor_critic import Actor

    for name in ACTOR_FILES:
        if name in hlc_art.manifest.get("files", {}):
            return Actor.load(hlc_art.file(name))
    raise LucidError(f"hlc_train artifact {hlc_art.key[:12]} holds no actor ({' or '.join(ACTOR_FILES)}); "
                     f"rebuild it with `lucid run --stage hlc_train --force`")


def _final_wm(hlc_art):
    """The final world model of hlc_train (None without one), which scores the ID rollouts."""
    if "wm.pt" not in hlc_art.manifest.get("files", {}):
        return None
    from lucid_cli.wm.model import WorldModel

    return WorldModel.load(hlc_art.file("wm.pt"))


def _upstream_config(art, section: str, key: str, default):
    """A knob an upstream stage was built with (its manifest's hashed inputs)."""
    return ((art.manifest.get("inputs", {}).get("config", {}).get(section)) or {}).get(key, default)


def hlc_curve(history: Path) -> dict:
    """The HLC's training curve against real data: per iteration, the real macro transitions it
    had learned from and the success rate of its real training episodes (the report's budget
    figure: a model-based claim is about real samples)."""
    if not Path(history).is_file():
        return {"real_transitions": [], "success": []}
    rows = [json.loads(line) for line in Path(history).read_text().splitlines() if line.strip()]
    rows = [r for r in rows if "real/transitions" in r]
    return {"real_transitions": [int(r["real/transitions"]) for r in rows],
            "success": [r.get("real/success") for r in rows]}


def run_evaluate(ctx, make_env: Callable | None = None, actor=None, splits: dict | None = None) -> dict:
    """The stage body; make_env / actor / splits are injectable for tests (default: from ctx).
    Torch's thread count is the engine's (run.torch_threads)."""
    ev, macro, sim = ctx.cfg["evaluate"], ctx.cfg["macro"], ctx.cfg["sim"]
    proto = EvalProtocol.from_config(ev, macro)
    make_env = make_env or default_env_factory(ctx)
    if splits is None:
        from lucid_cli.sim.planner import PlannerConfig
        from lucid_cli.sim.tasks import load_split

        splits = {s: load_split(ctx.inputs["tasks"].path, s, max_boxes=int(sim["max_boxes"]), max_furniture=int(sim["max_furniture"]),
                                planner=PlannerConfig.from_config(ctx.cfg["tasks"]))
                  for s in ev["splits"]}
    hlc_art = ctx.inputs["hlc_train"]
    hlc_algo = _upstream_config(hlc_art, "hlc", "algo", "wm")
    kind = _upstream_config(ctx.inputs["llc_export"], "llc.latent", "kind", "structured")
    actor = actor if actor is not None else (load_actor(hlc_art) if {"lucid", "mf"} & set(proto.methods) else None)

    factories: dict[str, Callable] = {}
    skipped = []
    wm = _final_wm(hlc_art) if "lucid" in proto.methods and hlc_algo == "wm" else None
    for m in proto.methods:
        if m == "lucid":  # each shard scores its own one-step WM errors; the merge keeps the ID split's
            factories[m] = lambda env, tasks: HLCPolicy(actor, wm_errors=WMErrors(wm, list(CONT_NAMES)) if wm is not None else None)
        elif m == "mf" and hlc_algo == "mf":
            factories[m] = lambda env, tasks: HLCPolicy(actor)
        elif m == "mf":
            skipped.append("mf (this config's HLC is the world-model one; `lucid ablate wm` trains the MF-HLC)")
        elif m == "fsm":
            def fsm(env, tasks):
                reset = bool(ev["fsm_reset"]) and HandoffTeleport.supported(env)
                return FSMPolicy(HandoffTeleport(env, tasks) if reset else env, tasks, dwell=proto.fsm_dwell,
                                 k_steps=proto.k_steps, lift_threshold=float(sim["lift_threshold"]), reset_at_handoff=reset)

            factories[m] = fsm
        elif m == "oracle":
            factories[m] = OraclePolicy
        else:
            raise LucidError(f"evaluate.methods has unknown method {m!r}; use lucid, mf, fsm or oracle")
    runs = len(factories) * sum(1 for t in splits.values() if t) * len(proto.seeds) + 1
    meta = {"hlc_algo": hlc_algo, "macro_reward": macro.get("reward"), "latent_kind": kind, "skipped": skipped,
            "real_transitions": hlc_art.manifest.get("metrics", {}).get("real_transitions"),
            "hlc_curve": hlc_curve(Path(hlc_art.path) / "history.jsonl")}
    with ctx.progress(runs, "episodes") as advance:
        results = evaluate_methods(make_env, factories, splits, proto, ctx.out, meta=meta, progress=advance,
                                   parallel_map=getattr(ctx, "parallel_map", map))
        probe = run_probe(make_env, splits.get("id") or next(iter(splits.values())), ev, kind, seed=ctx.seed)
        (ctx.out / "probe.json").write_text(json.dumps(probe, sort_keys=True) + "\n")
        advance(1, "probe")
    metrics = {}
    for m, block in results["methods"].items():
        for split in ("id", "ood"):
            for k in ("SR1", "SR2", "APE"):
                v = (block.get(split) or {}).get(k)
                if v:
                    metrics[f"{m}/{split}/{k}"] = v["mean"]
    if probe.get("balanced_accuracy") is not None:
        metrics["probe/balanced_accuracy"] = probe["balanced_accuracy"]
    return metrics


def run_probe(make_env: Callable, tasks: list, ev: dict, kind: str, seed: int) -> dict:
    """Fig. 6 data: the first task's two-object scene in every env, each command held from a
    reachable start; decodability and lift fractions (probe.py)."""
    n_env = int(ev["probe_envs"])
    env = make_env([tasks[0]] * n_env, seed)
    torch.manual_seed(seed)
    data = drive_commands(env, env.n_skills, int(ev["probe_steps"]), int(ev["probe_approach"]))
    reachable = True
    if len(data["commands"]) == 0 or np.bincount(data["commands"], minlength=env.n_skills).min() < 2:
        # the LLC rarely reaches the object (an early or small run): probe from the reset states instead, and say so
        env = make_env([tasks[0]] * n_env, seed)
        data = drive_commands(env, env.n_skills, int(ev["probe_steps"]), 0, require_reachable=False)
        reachable = False
    names = [f"command_{c}" for c in range(env.n_skills)]
    if kind == "structured":
        from lucid_cli.llc.latent import SKILLS

        names = list(SKILLS[: env.n_skills])
    counts = np.bincount(data["commands"], minlength=env.n_skills) if len(data["commands"]) else np.zeros(env.n_skills, int)
    if counts.min() < 2:  # cannot cross-validate: say so in the artifact instead of failing the stage
        return {"interface": kind, "commands": names, "balanced_accuracy": None, "n_states": int(len(data["commands"])),
                "error": f"too few reachable states per command ({counts.tolist()}); raise evaluate.probe_envs or evaluate.probe_approach"}
    rec = probe_record(kind, names, data["features"], data["commands"], data["lifting"], seed,
                       n_trees=int(ev["probe_trees"]), tsne_iters=int(ev["probe_tsne_iters"]))
    rec["reachable_starts"] = reachable
    rec["ended_in_window"] = int(data["ended"].sum())
    return rec
