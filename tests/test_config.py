"""configs/base.yaml is the documented schema: every knob carries a comment."""

import re

import pytest

from lucid_cli.config import default_config_dir, load_config, read_yaml
from lucid_cli.errors import ConfigError, LucidError


def test_every_knob_in_base_yaml_has_a_comment():
    path = default_config_dir() / "base.yaml"
    read_yaml(path)  # parses
    undocumented = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = re.match(r"^\s*[A-Za-z_0-9]+:\s*(\S.*)?$", line)
        if m and m.group(1) and not m.group(1).startswith("#") and "#" not in m.group(1):
            undocumented.append(f"base.yaml:{n}: {line.strip()}")
    assert not undocumented, "knobs without a comment (units, source):\n" + "\n".join(undocumented)


def test_setting_one_reward_term_keeps_the_others():
    whole = load_config("cpu")["llc"]["carry"]["reward_weights"]
    cfg = load_config("cpu", overrides=["llc.carry.reward_weights.front=0.15"])
    assert cfg["llc"]["carry"]["reward_weights"] == {**whole, "front": 0.15}
    cfg = load_config("cpu", overrides=["llc.carry.reward_weights.walk=0.3"])
    assert cfg["llc"]["carry"]["reward_weights"] == {**whole, "walk": 0.3}
    with pytest.raises(ConfigError, match=r"unknown reward term 'frnt'"):
        load_config("cpu", overrides=["llc.carry.reward_weights.frnt=0.1"])
    with pytest.raises(ConfigError, match=r"unknown config key llc.cary"):
        load_config("cpu", overrides=["llc.cary.reward_weights.walk=0.1"])


def test_a_reward_weights_map_is_replaced_whole_and_its_term_names_checked():
    cfg = load_config("smoke", overrides=["llc.carry.reward_weights={walk: 0.5, approach: 1}"])
    assert cfg["llc"]["carry"]["reward_weights"] == {"walk": 0.5, "approach": 1.0}
    with pytest.raises(ConfigError, match=r"llc.carry.reward_weights: unknown reward term 'aproach'; did you mean approach\?"):
        load_config("smoke", overrides=["llc.carry.reward_weights={aproach: 1.0}"])
    with pytest.raises(ConfigError, match="maps reward-term names to numbers"):
        load_config("smoke", overrides=["llc.carry.reward_weights={walk: fast}"])


@pytest.mark.parametrize("override, message", [
    ("llc.ppo.learning_rate=.nan", "llc.ppo.learning_rate = nan: must be a finite number"),
    ("sim.episode_steps=0", "sim.episode_steps = 0: must be >= 1"),
    ("llc.ppo.num_envs=0", "llc.ppo.num_envs = 0: must be >= 1"),
    ("llc.ppo.num_envs=null", "llc.ppo.num_envs cannot be null"),
    ("wm.hidden=[32, a]", r"wm.hidden\[1\] expects int, got str"),
    ("sim.rsi_fraction=1.5", r"sim.rsi_fraction = 1.5: must lie in \[0, 1\]"),
    ("llc.policy.action_std=0", "llc.policy.action_std = 0.0: must be > 0"),
])
def test_values_no_stage_can_use_are_refused_at_load_naming_the_knob(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config("smoke", overrides=[override])


def test_a_repeated_yaml_key_is_refused_with_file_and_line(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("llc:\n  ppo: {num_envs: 8}\nwm: {hidden: [8]}\nllc:\n  policy: {action_std: 0.1}\n")
    with pytest.raises(ConfigError, match=r"p.yaml:4:1: duplicate key 'llc' \(first at line 1\)"):
        read_yaml(path)


@pytest.mark.parametrize("override, message", [
    ("sim.backend=gpu", r"sim.backend = 'gpu': 'gpu' is not one of cpu, warp"),
    ("hlc.algo=dreamer", r"hlc.algo = 'dreamer': 'dreamer' is not one of wm, mf"),
    ("evaluate.methods=[lucid, orcale]", r"'orcale' is not one of lucid, fsm, oracle \(did you mean oracle\?\)"),
    ("llc.chain.rsi_skills=[walk]", r"llc.chain.rsi_skills = \['walk'\]: 'walk' is not one of locomotion, fetch"),
])
def test_a_value_outside_its_knobs_set_is_refused_at_load_naming_the_knob_and_the_set(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config("smoke", overrides=[override])


def test_every_fixed_set_names_a_knob_of_base_yaml_whose_values_lie_in_it():
    from lucid_cli.config.choices import CHOICES
    from lucid_cli.config.loader import get_path

    base = read_yaml(default_config_dir() / "base.yaml")
    for path, allowed in CHOICES.items():
        value = get_path(base, path)
        assert set(value if isinstance(value, list) else [value]) <= set(allowed), path


def test_the_env_config_reads_every_sim_knob_and_holds_no_default_of_its_own():
    """One source per quantity: EnvConfig's sim fields are exactly base.yaml's sim keys, with no
    default to drift from base.yaml's value; a sim section missing a key is one clear line."""
    import dataclasses

    from lucid_cli.sim.env import EnvConfig

    sim = read_yaml(default_config_dir() / "base.yaml")["sim"]
    by_name = {f.name: f for f in dataclasses.fields(EnvConfig)}
    assert set(sim) <= set(by_name)
    assert all(by_name[k].default is dataclasses.MISSING and by_name[k].default_factory is dataclasses.MISSING
               for k in sim)
    cfg = EnvConfig.from_config(sim, num_envs=2, latent_dim=8)
    assert cfg.gait.stop_radius == sim["gait"]["stop_radius"] and cfg.rewards.walk_speed == sim["rewards"]["walk_speed"]
    with pytest.raises(LucidError, match="EnvConfig: no value for fall_height"):
        EnvConfig.from_config({k: v for k, v in sim.items() if k != "fall_height"}, num_envs=2, latent_dim=8)
    with pytest.raises(LucidError, match=r"sim.gait: .*stride"):
        EnvConfig.from_config({**sim, "gait": {**sim["gait"], "stride": 1.0}}, num_envs=2, latent_dim=8)


def test_the_config_dataclasses_hold_no_values_of_their_own():
    """Each takes every value from its base.yaml section, so a default here could only drift."""
    import dataclasses

    from lucid_cli.hlc.dreamer import ACConfig
    from lucid_cli.hlc.mf import PPOConfig
    from lucid_cli.llc.metrics import SuccessRadii
    from lucid_cli.llc.oracle import OracleThresholds
    from lucid_cli.sim.env import AssistParams, StartJitter
    from lucid_cli.sim.gait import GaitParams
    from lucid_cli.sim.grip import GripParams
    from lucid_cli.sim.layouts import LayoutConfig
    from lucid_cli.sim.planner import PlannerConfig
    from lucid_cli.sim.rewards import RewardParams
    from lucid_cli.sim.task_state import Thresholds

    for cls in (ACConfig, PPOConfig, SuccessRadii, OracleThresholds, AssistParams, StartJitter, GaitParams, GripParams,
                RewardParams, Thresholds, PlannerConfig, LayoutConfig):
        with_default = [f.name for f in dataclasses.fields(cls)
                        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING]
        assert not with_default, f"{cls.__name__}: {with_default}"


def test_the_demo_fine_tunes_the_shipped_controller_under_the_settings_that_trained_it():
    """The demo profile starts from the cpu profile's shipped file: the knobs that shape that
    controller (networks, noise, priors, reward terms, fetch starts) must be the cpu profile's,
    or the demo evaluates a different controller than the README reports."""
    demo, cpu = load_config("demo"), load_config("cpu")
    for section, key in (("sim", "amp_history"), ("sim", "gait"), ("sim", "grip"), ("sim", "pickup"),
                         ("sim", "follow_dropped"), ("llc", "policy")):
        assert demo[section][key] == cpu[section][key], f"{section}.{key}"
    for stage in ("carry", "rearrange"):
        for key in ("reward_weights", "rsi_fetch_tail"):
            assert demo["llc"][stage][key] == cpu["llc"][stage][key], f"llc.{stage}.{key}"
