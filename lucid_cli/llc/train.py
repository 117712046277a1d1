"""One curriculum stage of LLC training on rsl-rl's OnPolicyRunner with AMP-PPO.

`train_stage` builds the runner from the `llc` config, resumes from the newest good checkpoint
in `work_dir` (same iteration count continues) or warm-starts from the previous stage's policy,
trains, and writes into `out_dir`:

    policy.pt           the final checkpoint (actor, critic, discriminator, optimisers) + `meta`
    history.json        per-iteration task/style reward, discriminator accuracy, skill success
    learning_curve.png  task and style reward per iteration
    tb/                 the TensorBoard event files

A NaN/inf in a loss or observation stops training with a LucidError naming the term and the
iteration; the last good checkpoint stays in `work_dir` and a rerun resumes from it.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger

from lucid_cli.errors import LucidError
from lucid_cli.llc import distributed, resume
from lucid_cli.llc.amp_ppo import NonFiniteError
from lucid_cli.llc.export import obs_layout
from lucid_cli.llc.latent import SKILLS
from lucid_cli.llc.skill_env import SkillEnv

STAGE_KEYS = {"llc_carry": "carry", "llc_rearrange": "rearrange", "llc_chain": "chain"}
DemoSource = Callable[[int], torch.Tensor] | torch.Tensor
Progress = Callable[[int, str], contextlib.AbstractContextManager]
CHECKPOINT_RE = re.compile(r"model_(\d+)\.pt$")
KEEP_CHECKPOINTS = 3


def latent_embed_hidden(llc: dict) -> list[int] | None:
    """ASE's style-MLP sizes for the unstructured latent (none for the structured one)."""
    if llc["latent"]["kind"] != "unstructured":
        return None
    return list(llc["policy"]["latent_embed_hidden"])


# --- config -> rsl-rl train_cfg -------------------------------------------------------------
# the llc.ppo and llc.amp knobs that reach AMPPPO under their own names (loaded, so typed already)
PPO_KNOBS = ("num_learning_epochs", "num_mini_batches", "clip_param", "gamma", "lam", "value_loss_coef", "entropy_coef",
             "learning_rate", "max_grad_norm", "schedule", "desired_kl", "bound_loss_coef",
             "critic_warmup")
AMP_KNOBS = ("style_weight", "task_weight", "reward_scale", "grad_penalty", "logit_reg", "weight_decay", "replay_size",
             "demo_batch", "encoder_reward_weight", "encoder_loss_weight", "diversity_weight")


def runner_config(llc: dict, amp_obs_dim: int, seed: int, critic_group: str = "critic") -> dict:
    """The rsl-rl runner config for the validated `llc` config section (every key of base.yaml's:
    no default is repeated here; the names are rsl-rl's or AMPPPO's, which are ours)."""
    ppo, amp, pol, lat = llc["ppo"], llc["amp"], llc["policy"], llc["latent"]
    model = {"class_name": "lucid_cli.llc.models:LatentMLPModel", "activation": "relu", "obs_normalization": True}
    return {
        "num_steps_per_env": ppo["num_steps_per_env"],
        "save_interval": ppo["save_interval"],
        "check_for_nan": False,  # AMPPPO checks NaN *and* inf and names the term
        "obs_groups": {"actor": ["policy", "latent"], "critic": [critic_group, "latent"]},
        "logger": "tensorboard",
        "multi_gpu": None,
        "algorithm": {
            "class_name": "lucid_cli.llc.amp_ppo:AMPPPO",
            **{k: ppo[k] for k in PPO_KNOBS}, **{k: amp[k] for k in AMP_KNOBS},
            "use_clipped_value_loss": False,  # ASE: no value clipping
            "amp_obs_dim": int(amp_obs_dim),
            "disc_hidden": list(pol["disc_hidden"]),
            "latent_kind": lat["kind"],
            "seed": int(seed),
        },
        "actor": {
            **model,
            "hidden_dims": list(pol["actor_hidden"]),
            "latent_embed_hidden": latent_embed_hidden(llc),
            "distribution_cfg": {
                "class_name": "rsl_rl.modules:GaussianDistribution",
                "init_std": pol["action_std"],
                "learn_std": False,  # ASE: fixed std exp(-2.9)
            },
        },
        "critic": {**model, "hidden_dims": list(pol["critic_hidden"])},
    }


# --- logger and runner --------------------------------------------------------------------
def tb_tag(key: str) -> str:
    """Our TensorBoard namespace: env terms ("/sim/falls", "/reward/walk") under sim/, the
    learner's ("Reward/task", "Disc/acc_demo") and rsl-rl's own (Train/, Loss/, Perf/, Policy/)
    under llc/, lower case."""
    if key.startswith("/"):
        key = key[1:]
        return key.lower() if key.startswith("sim/") else f"sim/{key.lower()}"
    return f"llc/{key.lower()}"


class _OnSamples:
    """The writer as rsl-rl's logger sees it: its tags renamed by tb_tag and plotted against
    samples, like ours (its wall-time series, tags ending in /time, keep their seconds)."""

    def __init__(self, writer, samples: int):
        self.writer, self.samples = writer, samples

    def add_scalar(self, tag, value, step=None, *args, **kwargs):
        on_time = tag.endswith("/time")
        self.writer.add_scalar(tb_tag(tag), value, step if on_time else self.samples, *args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.writer, name)


class StageLogger(Logger):
    """rsl-rl's logger without the console dump; keys with a '/' go to TensorBoard as named,
    each iteration is recorded in `history` and advances the progress bar."""

    def __init__(self, *args, tracked: SkillEnv, on_iteration: Callable[[dict], None], **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.tracked, self.on_iteration = tracked, on_iteration
        self.history: list[dict] = []

    def log(self, it, start_it, total_it, collect_time, learn_time, loss_dict, *args, **kwargs) -> None:
        named = {k: v for k, v in loss_dict.items() if "/" in k}
        plain = {k: v for k, v in loss_dict.items() if "/" not in k}
        skills = self.tracked.tracker.summary()
        self.tracked.tracker.clear_counts()
        record = {
            "iteration": int(it),
            "samples": int((it + 1) * self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size),
            "collect_s": float(collect_time),
            "learn_s": float(learn_time),
            "task_reward": named.get("Reward/task"),
            "style_reward": named.get("Reward/style"),
            "disc_acc_demo": named.get("Disc/acc_demo"),
            "disc_acc_policy": named.get("Disc/acc_policy"),
            "episode_return": (sum(self.rewbuffer) / len(self.rewbuffer)) if self.rewbuffer else None,
            # mean length (control steps) of the last 100 finished episodes: while every episode
            # still ends in a fall, this is the signal that the controller stays up longer
            "episode_length": (sum(self.lenbuffer) / len(self.lenbuffer)) if self.lenbuffer else None,
            "fall_rate": skills["fall_rate"],
            "skill_success": skills["skill_success"],
            "skill_segments": skills["skill_segments"],
            "losses": plain,
        }
        self.history.append(record)
        if self.writer is not None:  # our curves: llc/ and sim/ tags against samples
            step = record["samples"]
            for key, value in named.items():
                self.writer.add_scalar(tb_tag(key), value, step)
            for name, value in skills["skill_success"].items():
                if value is not None:
                    self.writer.add_scalar(f"llc/skill/success_{name}", value, step)
            if skills["fall_rate"] is not None:
                self.writer.add_scalar("llc/skill/fall_rate", skills["fall_rate"], step)
            if record["episode_length"] is not None:
                self.writer.add_scalar("llc/episode_length", record["episode_length"], step)
        writer = self.writer
        if writer is not None:
            self.writer = _OnSamples(writer, record["samples"])
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                super().log(it, start_it, total_it, collect_time, learn_time, plain, *args, **kwargs)
        finally:
            self.writer = writer
        self.on_iteration(record)


class StageRunner(OnPolicyRunner):
    """OnPolicyRunner with atomic checkpoints that carry the iteration history, and
    data-parallel ranks on CPU (gloo) beside upstream's CUDA ones."""

    def _configure_multi_gpu(self) -> None:
        multi = distributed.multi_gpu_config()
        if multi is None or str(self.device).startswith("cuda"):
            return super()._configure_multi_gpu()
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = multi["world_size"], multi["global_rank"], multi["local_rank"]
        self.is_distributed = True
        self.cfg["multi_gpu"] = multi
        distributed.init_process_group(self.device)

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {"history": list(self.logger.history), **(infos or {})}
        saved["resume"] = resume.capture(self.env, self.alg, self.logger)  # env, replay, random streams
        tmp = f"{path}.tmp"
        torch.save(saved, tmp)
        os.replace(tmp, path)  # a kill mid-write never leaves a half checkpoint under the real name
        self._prune(Path(path).parent)

    @staticmethod
    def _prune(folder: Path) -> None:
        ckpts = sorted(checkpoints(folder), key=lambda p: -p[0])
        for _, path in ckpts[KEEP_CHECKPOINTS:]:
            path.unlink(missing_ok=True)


def checkpoints(folder: Path) -> list[tuple[int, Path]]:
    out = []
    for path in Path(folder).glob("model_*.pt"):
        m = CHECKPOINT_RE.search(path.name)
        if m:
            out.append((int(m.group(1)), path))
    return sorted(out)


@contextlib.contextmanager
def _no_progress(total: int, description: str) -> Iterator[Callable]:
    yield lambda n=1, info="": None


def _demo_sampler(demo_source: DemoSource, seed: int) -> Callable[[int], torch.Tensor]:
    if callable(demo_source):
        return demo_source
    windows = torch.as_tensor(demo_source, dtype=torch.float32)
    g = torch.Generator().manual_seed(seed)

    def sample(n: int) -> torch.Tensor:
        return windows[torch.randint(0, windows.shape[0], (n,), generator=g)]

    sample.generator = g  # the stream an exact resume restores
    return sample


# --- the stage -----------------------------------------------------------------------------
def train_stage(
    stage_name: str,
    cfg: dict,
    env_factory: Callable[[int], VecEnv],
    demo_source: DemoSource,
    warm_start: Path | None,
    work_dir: Path,
    out_dir: Path,
    progress: Progress | None = None,
    default_action: torch.Tensor | None = None,
) -> dict:
    """Train one curriculum stage; returns the metrics for the manifest.

    `default_action` (num_actions,): the action that holds the env's default pose; with
    `llc.policy.init_action: default_pose` a fresh actor starts with it as its mean output."""
    return _train_stage(stage_name, cfg, env_factory, demo_source, warm_start, work_dir, out_dir, progress,
                        default_action)


@dataclass
class _Stage:
    """What one curriculum stage trains with, once built."""

    name: str
    cfg: dict
    env: object          # the raw env (training wheels are set on it)
    tracked: SkillEnv    # the env as the runner sees it (the oracle drives z)
    runner: "StageRunner"
    layout: dict
    amp_obs_dim: int
    samples_per_iteration: int
    bar: dict            # the progress callback, set while learning

    def fade_training_wheels(self, samples: int) -> None:
        # on the run's sample count, not the env's own steps, so a resumed run fades on schedule
        if hasattr(self.env, "set_assist_fade"):
            self.env.set_assist_fade(samples)


def _build(stage_name, cfg, env_factory, demo_source, work_dir, device) -> _Stage:
    """The env, the oracle wrapper, the runner with our logger and the demo sampler."""
    llc = cfg["llc"]
    rank, world = distributed.world()
    seed = int(cfg["seed"]) + distributed.RANK_SEED_STRIDE * rank  # each rank its own envs and noise
    torch.manual_seed(seed)
    sampler = _demo_sampler(demo_source, seed)
    amp_obs_dim = int(sampler(1).shape[-1])
    env = env_factory(int(llc["ppo"]["num_envs"]), **({"rank": rank, "world": world} if world > 1 else {}))
    env_amp_dim = getattr(env, "amp_obs_dim", amp_obs_dim)
    if int(env_amp_dim) != amp_obs_dim:
        raise LucidError(
            f"{stage_name}: demo windows have {amp_obs_dim} AMP values but the env produces {env_amp_dim}; "
            "rebuild the motion library with the env's sim.amp_history and feature function"
        )
    layout = obs_layout(env)
    tracked = SkillEnv(env, llc["latent"], seed=seed, guidance_cfg=llc.get("guidance"))
    critic_group = "critic" if "critic" in layout["groups"] else "policy"
    train_cfg = runner_config(llc, amp_obs_dim, seed, critic_group)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = StageRunner(tracked, train_cfg, log_dir=str(work_dir), device=device)
    stage = _Stage(stage_name, cfg, env, tracked, runner, layout, amp_obs_dim,
                   int(llc["ppo"]["num_steps_per_env"]) * tracked.num_envs * world, {})

    def on_iteration(record: dict) -> None:
        stage.fade_training_wheels(record["samples"])
        stage.bar["advance"](1, f"task {record['task_reward']:.3f} style {record['style_reward']:.3f}")

    runner.logger = StageLogger(
        log_dir=str(work_dir), cfg=runner.cfg, env_cfg=tracked.cfg, num_envs=tracked.num_envs,
        is_distributed=runner.is_distributed, gpu_world_size=runner.gpu_world_size,  # ranks > 0 write no logs
        gpu_global_rank=runner.gpu_global_rank, device=device, tracked=tracked, on_iteration=on_iteration,
    )
    runner.alg.attach_demo(sampler)
    return stage


def _restore(stage: _Stage, work_dir: Path, warm_start, default_action, device) -> tuple[int | None, str | None, list[str]]:
    """Resume from the newest checkpoint in work_dir, else warm-start from a stage checkpoint,
    else start a fresh actor at the default action. Returns (resumed_from, warm_started, the
    observation fields a warm start widened the checkpoint by)."""
    runner, llc = stage.runner, stage.cfg["llc"]
    resumed_from = _resume(runner, work_dir)
    warm_started, added = None, []
    if resumed_from is None and warm_start is not None:
        loaded, added = _widened(torch.load(warm_start, weights_only=False, map_location=device), runner.alg, stage.layout)
        try:
            runner.alg.load(loaded, {"actor": True, "critic": True, "discriminator": True}, strict=True)
        except (RuntimeError, KeyError) as err:  # another net size, obs layout or AMP window
            first = str(err).strip().splitlines()[0][:160]
            raise LucidError(f"{stage.name}: checkpoint {warm_start} does not fit this config's networks "
                             f"({first}); match llc.policy and sim.amp_history to it, or set llc.init_from=none") from None
        warm_started = str(warm_start)
        # the std is fixed, not learned: the config's value holds, not the checkpoint's
        with torch.no_grad():
            runner.alg.actor.distribution.std_param.fill_(float(llc["policy"]["action_std"]))
    elif resumed_from is None and llc["policy"]["init_action"] == "default_pose":
        if default_action is None:
            raise LucidError(f"{stage.name}: llc.policy.init_action is default_pose but the env gave no default action")
        init_action_mean(runner.alg.actor, default_action)
    runner.alg.iteration = runner.current_learning_iteration
    stage.fade_training_wheels(runner.current_learning_iteration * stage.samples_per_iteration)
    return resumed_from, warm_started, added


def _widened(loaded: dict, alg, layout: dict) -> tuple[dict, list[str]]:
    """A checkpoint whose policy inputs are a leading run of this env's policy fields (one made
    before an observation field was switched on, e.g. sim.pickup.observe), widened to them with
    models.widen_state_inputs in actor and critic; any other checkpoint as it is. Returns it and
    the added fields' names."""
    from lucid_cli.llc.models import widen_state_inputs

    actor, critic = alg.actor, alg.critic
    width = actor.mlp[0].in_features - loaded["actor_state_dict"]["mlp.0.weight"].shape[1]
    at = actor.state_dim - width  # the checkpoint's policy width
    ends = {f["offset"] + f["size"]: i for i, f in enumerate(layout["policy_fields"])}
    fits = (width > 0 and at in ends and
            critic.mlp[0].in_features - loaded["critic_state_dict"]["mlp.0.weight"].shape[1] == width)
    if not fits:
        return loaded, []
    # the critic group begins with the policy group, so both take the new fields at `at`
    widened = {**loaded, "actor_state_dict": widen_state_inputs(loaded["actor_state_dict"], at, width),
               "critic_state_dict": widen_state_inputs(loaded["critic_state_dict"], at, width)}
    return widened, [f["name"] for f in layout["policy_fields"][ends[at] + 1:]]


def _learn(stage: _Stage, total_iterations: int, work_dir: Path, progress, resumed: bool) -> None:
    """Run the remaining iterations under the progress bar; a NaN stops with the last good point."""
    runner = stage.runner
    remaining = total_iterations - runner.current_learning_iteration
    with progress(total_iterations, "AMP-PPO") as advance:
        stage.bar["advance"] = advance
        advance(runner.current_learning_iteration, "resumed" if resumed else "")
        if remaining <= 0:
            return
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                runner.learn(remaining)
        except NonFiniteError as err:
            kept = checkpoints(work_dir)
            where = f"{kept[-1][1].name} (iteration {kept[-1][0]})" if kept else "no checkpoint yet"
            raise LucidError(
                f"{stage.name}: training stopped: {err}; last good checkpoint {where} kept in {work_dir}; "
                "lower llc.ppo.learning_rate or fix the env, then rerun to resume from it"
            ) from None


def _write(stage: _Stage, work_dir: Path, out_dir: Path) -> list[dict]:
    """policy.pt (with the meta later stages rebuild it from), history.json, the learning curve
    and the TensorBoard events into the artifact; returns the history."""
    final = checkpoints(work_dir)
    if not final:
        raise LucidError(f"{stage.name}: no checkpoint was written to {work_dir}; set {STAGE_KEYS[stage.name]}.iterations >= 1")
    policy = torch.load(final[-1][1], weights_only=False, map_location="cpu")
    history = policy["infos"]["history"]
    policy["meta"] = policy_meta(stage.name, stage.cfg, stage.layout, stage.amp_obs_dim, int(stage.tracked.num_actions),
                                 int(policy["iter"]) + 1)
    torch.save(policy, out_dir / "policy.pt")
    (out_dir / "history.json").write_text(json.dumps(history, indent=1))
    plot_learning_curve(history, out_dir / "learning_curve.png", title=stage.name)
    tb = out_dir / "tb"
    tb.mkdir(exist_ok=True)
    for event in work_dir.glob("events.out.tfevents.*"):
        shutil.copy2(event, tb / event.name)
    return history


def _train_stage(stage_name, cfg, env_factory, demo_source, warm_start, work_dir, out_dir, progress,
                 default_action) -> dict:
    if stage_name not in STAGE_KEYS:
        raise LucidError(f"unknown LLC stage {stage_name!r}; expected one of {sorted(STAGE_KEYS)}")
    n = int(cfg["llc"]["ppo"]["num_processes"])
    rank, world = distributed.world()
    if n > 1 and world == 1:  # the launcher: n ranks train, rank 0's metrics come back
        common = (stage_name, cfg, env_factory, demo_source, warm_start, work_dir, out_dir)
        return distributed.launch(n, _train_stage, (*common, None, default_action), what=stage_name,
                                  rank0_args=(*common, progress, default_action))
    device = distributed.rank_device(cfg["run"]["device"])  # ranks > 0 got no progress
    work_dir, out_dir = Path(work_dir), Path(out_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.time()

    stage = _build(stage_name, cfg, env_factory, demo_source, work_dir, device)
    resumed_from, warm_started, widened = _restore(stage, work_dir, warm_start, default_action, device)
    _learn(stage, int(cfg["llc"][STAGE_KEYS[stage_name]]["iterations"]), work_dir, progress or _no_progress,
           resumed_from is not None)
    if rank > 0:  # rank 0 holds the same parameters and writes the artifact
        return {}
    history = _write(stage, work_dir, out_dir)

    metrics = summarize(history, stage.samples_per_iteration)
    metrics.update({"resumed_from_iteration": resumed_from, "warm_start": warm_started, "widened_inputs": widened,
                    "wall_s": round(time.time() - started, 2)})
    return metrics


def policy_meta(stage_name: str, cfg: dict, layout: dict, amp_obs_dim: int, num_actions: int,
                iterations: int) -> dict:
    """The `meta` block of a stage's policy.pt: what export and later stages need to rebuild it."""
    llc = cfg["llc"]
    return {
        "stage": stage_name,
        "obs_layout": layout,
        "amp_obs_dim": amp_obs_dim,
        "latent": llc["latent"],
        "policy": llc["policy"],
        "latent_embed_hidden": latent_embed_hidden(llc),
        "num_actions": num_actions,
        "control_rate_hz": _control_rate(cfg),
        "iterations": iterations,
    }


def init_action_mean(actor, action: torch.Tensor) -> None:
    """Start a fresh actor near a given mean action: the output layer's bias is set to it and its
    weights shrunk, so the first policy holds that action (e.g. the standing pose) instead of
    the PD offsets (knees at mid-range, which folds the humanoid)."""
    last = [m for m in actor.mlp if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.mul_(0.01)
        last.bias.copy_(torch.as_tensor(action, dtype=last.bias.dtype).reshape(-1))


def _control_rate(cfg: dict) -> float | None:
    sim = cfg.get("sim") or {}
    if "timestep" in sim and "substeps" in sim:
        return round(1.0 / (float(sim["timestep"]) * int(sim["substeps"])), 6)
    return None


def _resume(runner: StageRunner, work_dir: Path) -> int | None:
    """Load the newest checkpoint that reads back; returns its iteration (None = fresh start)."""
    for it, path in reversed(checkpoints(work_dir)):
        try:
            loaded = torch.load(path, weights_only=False, map_location=runner.device)
        except Exception:  # a corrupt file from a crash: fall back to the one before
            continue
        runner.alg.load(loaded, None, strict=True)
        runner.current_learning_iteration = int(loaded["iter"]) + 1
        runner.logger.history = [r for r in loaded["infos"]["history"] if r["iteration"] <= it]
        if loaded.get("resume") is not None:  # else (older files, shipped ones): fresh resets
            resume.restore(runner.env, runner.alg, runner.logger, loaded["resume"])
        return it
    return None


def summarize(history: list[dict], samples_per_iteration: int) -> dict:
    """Stage metrics: means over the last quarter of iterations (at least one)."""
    if not history:
        return {"iterations": 0}
    tail = history[-max(1, len(history) // 4) :]

    def mean(key: str):
        vals = [r[key] for r in tail if r.get(key) is not None]
        return round(sum(vals) / len(vals), 5) if vals else None

    skill_success = {}
    for name in SKILLS:
        segs = sum(r["skill_segments"][name] for r in tail)
        wins = sum((r["skill_success"][name] or 0.0) * r["skill_segments"][name] for r in tail)
        skill_success[name] = round(wins / segs, 4) if segs else None
    return {
        "iterations": history[-1]["iteration"] + 1,
        "samples": history[-1]["samples"],
        "task_reward": mean("task_reward"),
        "style_reward": mean("style_reward"),
        "disc_acc_demo": mean("disc_acc_demo"),
        "disc_acc_policy": mean("disc_acc_policy"),
        "fall_rate": mean("fall_rate"),
        "skill_success": skill_success,
        "first_task_reward": history[0]["task_reward"],
        "first_style_reward": history[0]["style_reward"],
    }


def plot_learning_curve(history: list[dict], path: Path, title: str = "") -> None:
    """Rewards per step (left), per-skill success with the fall rate (middle) and the mean
    episode length (right) against samples."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its = [r["samples"] for r in history]
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(15, 3.8), dpi=100)
    for key, label in (("task_reward", "task reward / step"), ("style_reward", "style reward / step")):
        ys = [r[key] if r[key] is not None else math.nan for r in history]
        ax.plot(its, ys, label=label)
    ax.set_xlabel("samples")
    ax.set_ylabel("mean reward per step")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    for name in SKILLS:
        ys = [(r.get("skill_success") or {}).get(name) for r in history]
        if any(y is not None for y in ys):
            bx.plot(its, _smooth([math.nan if y is None else y for y in ys]), label=f"{name} success")
    bx.plot(its, _smooth([math.nan if r.get("fall_rate") is None else r["fall_rate"] for r in history]),
            "k--", label="falls / episode end")
    bx.set_xlabel("samples")
    bx.set_ylim(-0.02, 1.02)
    bx.set_title("training rollouts (moving mean of 20 iterations)")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    lengths = [math.nan if r.get("episode_length") is None else r["episode_length"] for r in history]
    if all(math.isnan(v) for v in lengths):  # histories from before the field, or no episode ended yet
        cx.text(0.5, 0.5, "not recorded", ha="center", va="center", transform=cx.transAxes)
    else:
        cx.plot(its, lengths)
    cx.set_xlabel("samples")
    cx.set_ylabel("control steps")
    cx.set_title("mean length of the last 100 episodes")
    cx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _smooth(ys: list[float], window: int = 20) -> list[float]:
    """Trailing mean over the finite values of the last `window` points (noisy per-iteration rates)."""
    out = []
    for i in range(len(ys)):
        vals = [y for y in ys[max(0, i - window + 1):i + 1] if not math.isnan(y)]
        out.append(sum(vals) / len(vals) if vals else math.nan)
    return out
