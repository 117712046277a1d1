"""`lucid bench hlc`: HLC learner throughput.

Imagined side (per size = profile name): imagined macro transitions per second of
 (a) imagination alone: actor sampling + world-model prediction + reward, Q steps from
     batch_size x seq_len start states, and
 (b) a whole actor-critic update (imagination, lambda returns, critic and actor steps).
Real side (with `real=True`): macro transitions per second of the humanoid macro env: the LlcEnv
driven for K control steps per HLC action by a frozen LLC of the profile's actor size (a
TorchScript MLP with random weights: inference costs the same whatever the weights), for
`real_envs` envs, beside the same LlcEnv stepped with the same actions but no LLC inference
and no macro bookkeeping, so the ratio is the macro layer's overhead.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import torch
from torch import nn

from lucid_cli.bench import rate
from lucid_cli.config import load_config
from lucid_cli.hlc.dreamer import ACConfig, ActorCritic, imagine
from lucid_cli.macro.env import humanoid_layout
from lucid_cli.macro.reward import MacroReward
from lucid_cli.nets import mlp
from lucid_cli.wm.model import WorldModel


def _imagined(size: str, iters: int, seed: int) -> dict:
    cfg = load_config(size)
    h, w = cfg["hlc"], cfg["wm"]
    layout = humanoid_layout(int(cfg["sim"]["max_boxes"]))
    n_skills, off = int(cfg["llc"]["latent"]["n_skills"]), float(cfg["sim"]["guidance_offset_max"])
    torch.manual_seed(seed)
    wm = WorldModel(layout.d_c, layout.d_f, n_skills, off, list(w["hidden"]))
    ag = ActorCritic(layout.d_c, layout.d_f, n_skills, off, ACConfig.from_config(h))
    reward = MacroReward(layout, "dense")
    n, Q = int(h["batch_size"]) * int(h["seq_len"]), int(h["imagine_horizon"])
    s_c, s_f = torch.randn(n, layout.d_c), (torch.rand(n, layout.d_f) < 0.2).float()
    oracle = torch.randint(0, n_skills, (n,))
    imag = rate(lambda: imagine(wm, ag.actor, s_c, s_f, Q, reward), iters)
    upd = rate(lambda: ag.update_imagined(imagine(wm, ag.actor, s_c, s_f, Q, reward), oracle, 0.5), iters)
    return {"size": size, "start_states": n, "horizon": Q, "hidden": "x".join(map(str, h["hidden"])),
            "imagine_transitions_per_s": imag * n * Q, "update_transitions_per_s": upd * n * Q, "updates_per_s": upd}


class _RandomLLC(nn.Module):
    def __init__(self, obs: int, latent: int, hidden, actions: int = 28):
        super().__init__()
        self.mlp = mlp(obs + latent, hidden, actions)
        self.register_buffer("mean", torch.zeros(obs))
        self.register_buffer("std", torch.ones(obs))

    def forward(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.mlp(torch.cat([(obs - self.mean) / self.std, latent], -1)))


def _real(size: str, envs: int, macro_steps: int, seed: int) -> dict:
    from lucid_cli.bench.sim import BENCH_TASK
    from lucid_cli.llc.export import FrozenLLC
    from lucid_cli.macro.env import HumanoidMacroEnv
    from lucid_cli.sim.env import POLICY_DIM, EnvConfig, LlcEnv

    cfg = load_config(size)
    lat = cfg["llc"]["latent"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        actor = torch.jit.script(_RandomLLC(POLICY_DIM, int(lat["dim"]), list(cfg["llc"]["policy"]["actor_hidden"])).eval())
    llc = FrozenLLC({"latent": {"kind": "structured", "dim": int(lat["dim"]), "n_skills": int(lat["n_skills"]), "sigma_z": float(lat["sigma_z"])},
                     "oracle": dict(lat["oracle"]), "skills": []}, actor)
    sim = {**cfg["sim"], "backend": "cpu"}
    k = int(cfg["macro"]["k_steps"])
    env_cfg = EnvConfig.from_config(sim, num_envs=envs, latent_dim=int(lat["dim"]), seed=seed, task_mode="fixed", episode_steps=10**6)
    menv = HumanoidMacroEnv(LlcEnv(env_cfg, [BENCH_TASK]), llc, k, seed=seed)
    g = torch.Generator().manual_seed(seed)

    def macro_step():
        menv.step(torch.randint(0, 5, (envs,), generator=g), torch.zeros(envs, 2), torch.ones(envs))

    macro_step()
    t0 = time.perf_counter()
    for _ in range(macro_steps):
        macro_step()
    macro_wall = time.perf_counter() - t0
    raw = menv.env
    zeros = torch.zeros(envs, 28)
    t0 = time.perf_counter()
    for _ in range(macro_steps * k):
        raw.step(zeros)
    raw_wall = time.perf_counter() - t0
    macro_ps = macro_steps * envs / macro_wall
    return {"size": size, "envs": envs, "k_steps": k, "llc_hidden": "x".join(map(str, cfg["llc"]["policy"]["actor_hidden"])),
            "macro_transitions_per_s": macro_ps, "control_steps_per_s": macro_ps * k,
            "env_only_control_steps_per_s": macro_steps * k * envs / raw_wall, "ratio": (macro_ps * k) / (macro_steps * k * envs / raw_wall)}


def bench_hlc(sizes=("cpu", "paper"), iters: int = 5, real: bool = True, real_envs: int = 16, macro_steps: int = 3, seed: int = 0, threads: int = 1) -> dict:
    """threads: torch intra-op threads (1 by default: on a shared 2-core machine more threads only
    add contention; the figures say which count produced them)."""
    torch.set_num_threads(max(1, int(threads)))
    out = {"threads": torch.get_num_threads(), "imagined": [_imagined(s, iters, seed) for s in sizes]}
    if real:
        out["real"] = [_real(s, real_envs, macro_steps, seed) for s in sizes]
    out["results"] = out["imagined"] + out.get("real", [])
    return out
