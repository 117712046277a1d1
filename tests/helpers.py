"""Shared test builders (import as `from helpers import ...`; pytest puts tests/ on the path)."""

from __future__ import annotations

from lucid_cli.config import base_config
from lucid_cli.sim.env import EnvConfig


def env_config(num_envs: int = 16, **kw) -> EnvConfig:
    """An EnvConfig from configs/base.yaml's sections (the one source of every value):
    its `sim:`, llc.latent.dim and the carry stage's reward weights, then `kw`. A partial
    `gait`, `pickup`, `grip` or `assist` mapping is merged onto base's (`gait={"speed": 0.8}`)."""
    cfg = base_config()
    sim = dict(cfg["sim"])
    bases = {"gait": sim["gait"], "pickup": sim["pickup"], "grip": sim["grip"], "assist": cfg["llc"]["carry"]["assist"]}
    for name, section in bases.items():
        if isinstance(kw.get(name), dict):
            kw[name] = {**section, **kw[name]}
    wiring = {"latent_dim": int(cfg["llc"]["latent"]["dim"]),
              "reward_weights": dict(cfg["llc"]["carry"]["reward_weights"])}
    return EnvConfig.from_config(sim, num_envs=num_envs, **{**wiring, **kw})


def oracle_thresholds(**kw):
    """psi's thresholds from configs/base.yaml (llc.latent.oracle and sim.lift_threshold), then kw."""
    from dataclasses import replace

    from lucid_cli.llc.oracle import OracleThresholds

    cfg = base_config()
    return replace(OracleThresholds.from_config(cfg["llc"]["latent"]["oracle"], cfg["sim"]["lift_threshold"]), **kw)


def skill_tracker(num_envs: int):
    """The skill metrics with configs/base.yaml's radii, as an LLC stage builds them."""
    from lucid_cli.llc.metrics import SkillTracker, SuccessRadii

    th = oracle_thresholds()
    return SkillTracker(num_envs, SuccessRadii.of(env_config(), th), th)


def ac_config(**kw):
    """The HLC actor-critic's config from configs/base.yaml's `hlc:` section, then kw."""
    from lucid_cli.hlc.dreamer import ACConfig

    return ACConfig.from_config({**base_config()["hlc"], **kw})


def ppo_config(**kw):
    """The model-free baseline's config from configs/base.yaml's `hlc:` section, then kw."""
    from lucid_cli.hlc.mf import PPOConfig

    return PPOConfig.from_config({**base_config()["hlc"], **kw})


def planner_config(**kw):
    """The A* planner's config from configs/base.yaml's `tasks:` section, then kw."""
    from lucid_cli.sim.planner import PlannerConfig

    return PlannerConfig.from_config({**base_config()["tasks"], **kw})
