"""Load and validate configuration.

`configs/base.yaml` defines every knob and its type; every overlay (a profile, an ablation, a
`--set a.b=v`) may only change keys that base.yaml has, to a value of the same type. Errors name
the file or override, the full key path and the fix.
"""

from __future__ import annotations

import copy
import math
import difflib
import os
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from lucid_cli.config.choices import CHOICES
from lucid_cli.errors import ConfigError

CHECKOUT_CONFIGS = Path(__file__).resolve().parents[2] / "configs"
# Running from a checkout (editable install, tests): its configs/, where people edit them.
# Installed from a wheel: the copy shipped as lucid_cli.configs (setup.py maps configs/ there).
CONFIG_DIR = (CHECKOUT_CONFIGS if (CHECKOUT_CONFIGS / "base.yaml").is_file()
              else Path(str(resources.files("lucid_cli") / "configs")))


def default_config_dir() -> Path:
    """The configs/ found above, unless LUCID_CONFIGS points elsewhere (tests do)."""
    return Path(os.environ.get("LUCID_CONFIGS", CONFIG_DIR))


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key repeated in one mapping (PyYAML keeps the last silently,
    which can drop a whole profile section)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def read_yaml(path: Path) -> dict:
    """Parse one YAML file; a syntax error or a repeated key names the file and the line."""
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        raise ConfigError(f"malformed YAML at {where}: {e.problem}; fix the syntax there") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"malformed YAML in {path}: {e}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must hold a mapping of config sections, not {type(data).__name__}")
    return data


def _type_name(v: Any) -> str:
    return {bool: "bool", int: "int", float: "float", str: "str", list: "list", dict: "mapping"}.get(
        type(v), type(v).__name__
    )


def _check_type(path: str, base: Any, new: Any, origin: str) -> Any:
    """Return `new` if it may replace `base`; ints widen to floats, null in base accepts anything."""
    if base is None:
        return new
    if new is None:
        raise ConfigError(f"{origin}: {path} cannot be null; give a {_type_name(base)} like the default {base!r}")
    if isinstance(base, bool) or isinstance(new, bool):
        if isinstance(base, bool) and isinstance(new, bool):
            return new
    elif isinstance(base, float) and isinstance(new, (int, float)):
        return float(new)
    elif isinstance(base, list) and isinstance(new, list):
        kinds = {_type_name(x) for x in base}
        if len(kinds) == 1 and base:  # a homogeneous list keeps its element type
            want = base[0]
            return [_check_type(f"{path}[{i}]", want, x, origin) for i, x in enumerate(new)]
        return new
    elif type(base) is type(new):
        return new
    raise ConfigError(
        f"{origin}: {path} expects {_type_name(base)}, got {_type_name(new)} {new!r}"
    )


# Maps whose keys are names from elsewhere (task-reward terms of lucid_cli/sim/rewards.py, which
# the env checks by name): an overlay replaces the whole map instead of merging into base's keys;
# `--set ...reward_weights.TERM=W` sets one term and keeps the rest.
OPEN_MAPS = ("reward_weights",)


def _weights(path: str, value: dict, origin: str) -> dict:
    from lucid_cli.sim.rewards import TERMS

    bad = {k: v for k, v in value.items() if isinstance(v, bool) or not isinstance(v, (int, float))}
    if bad:
        raise ConfigError(f"{origin}: {path} maps reward-term names to numbers, got {bad!r}")
    for name in value:
        if name not in TERMS:
            close = difflib.get_close_matches(str(name), list(TERMS), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"{origin}: {path}: unknown reward term {name!r}{hint} (terms: {', '.join(TERMS)})")
    return {k: float(v) for k, v in value.items()}


def merge(base: dict, overlay: dict, origin: str, prefix: str = "") -> dict:
    """Overlay `overlay` onto a copy of `base`, refusing keys base does not define."""
    out = copy.deepcopy(base)
    for key, value in overlay.items():
        path = f"{prefix}{key}"
        if key not in base:
            close = difflib.get_close_matches(str(key), [str(k) for k in base], n=1)
            hint = f"; did you mean {prefix}{close[0]}?" if close else ""
            valid = ", ".join(sorted(map(str, base)))[:200]
            raise ConfigError(f"{origin}: unknown config key {path}{hint} (valid here: {valid})")
        if key in OPEN_MAPS and isinstance(value, dict):
            out[key] = _weights(path, value, origin)
        elif isinstance(base[key], dict) and isinstance(value, dict) and base[key]:
            out[key] = merge(base[key], value, origin, f"{path}.")
        else:
            out[key] = _check_type(path, base[key], value, origin)
    return out


# Value ranges by knob name (the last part of its path; list knobs apply to every element).
AT_LEAST_ONE = {"num_envs", "iterations", "episode_steps", "num_steps_per_env", "num_mini_batches", "num_learning_epochs",
                "batch_size", "substeps", "k_steps", "pretrain_updates", "transitions", "imagine_horizon", "seq_len",
                "updates_per_iter", "demo_batch", "replay_size", "amp_history", "dim", "n_skills", "max_boxes",
                "hidden", "actor_hidden", "critic_hidden", "disc_hidden", "latent_embed_hidden", "save_interval",
                "objects_per_episode", "hold_min", "hold_max", "resample_min", "resample_max", "mf_rollout", "mf_epochs",
                "mf_minibatches", "eval_horizon", "critic_bins"}
UNIT_INTERVAL = {"rsi_fraction", "fraction", "offset_prob", "gate_closed_prob", "holdout", "gamma", "lam", "lambda_ret",
                 "slow_critic_rate", "style_weight", "task_weight", "residual"}
POSITIVE = {"timestep", "learning_rate", "actor_lr", "critic_lr", "seconds_per_object", "threshold", "action_std",
            "walk_speed", "sigma_z"}


def check_values(cfg: dict, prefix: str = "") -> None:
    """Refuse values no stage can use (NaN or infinite floats, sizes below 1, shares outside
    [0, 1], non-positive rates), naming the knob; run on the merged config."""
    for key, value in cfg.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            check_values(value, f"{path}.")
            continue
        items = value if isinstance(value, list) else [value]
        for v in items:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"config value {path} = {v}: must be a finite number")
            if key in AT_LEAST_ONE and v < 1:
                raise ConfigError(f"config value {path} = {value}: must be >= 1")
            if key in UNIT_INTERVAL and not 0.0 <= v <= 1.0:
                raise ConfigError(f"config value {path} = {value}: must lie in [0, 1]")
            if key in POSITIVE and v <= 0:
                raise ConfigError(f"config value {path} = {value}: must be > 0")


def check_choices(cfg: dict) -> None:
    """Refuse a value outside its knob's set (config/choices.py), naming the knob and the set.
    Sections a config lacks (the test fixtures' own DAG) are skipped."""
    for path, allowed in CHOICES.items():
        node: Any = cfg
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            continue
        for v in node if isinstance(node, list) else [node]:
            if v not in allowed:
                close = difflib.get_close_matches(str(v), allowed, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ConfigError(f"config value {path} = {node!r}: {v!r} is not one of {', '.join(allowed)}{hint}")


def parse_override(text: str) -> tuple[str, Any]:
    """`a.b.c=VALUE` -> ("a.b.c", typed VALUE); the value is parsed as YAML (3e-5, true, [1, 2])."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. --set llc.ppo.learning_rate=3e-5")
    key, raw = text.split("=", 1)
    key = key.strip()
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    # YAML 1.1 reads "3e-5" as a string; accept plain float syntax as a number.
    if isinstance(value, str):
        try:
            value = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            pass
    return key, value


def _nest(path: str, value: Any) -> dict:
    out: dict = {}
    node = out
    parts = path.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def list_profiles(config_dir: Path | None = None) -> list[str]:
    d = Path(config_dir or default_config_dir()) / "profiles"
    return sorted(p.stem for p in d.glob("*.yaml"))


def load_config(
    profile: str = "demo",
    overrides: list[str] | None = None,
    ablations: list[str] | None = None,
    seed: int | None = None,
    config_dir: Path | None = None,
) -> dict:
    """Resolve base <- profile <- ablations <- --set overrides <- --seed, validating each layer."""
    config_dir = Path(config_dir or default_config_dir())
    cfg = read_yaml(config_dir / "base.yaml")
    ppath = config_dir / "profiles" / f"{profile}.yaml"
    if not ppath.is_file():
        raise ConfigError(
            f"unknown profile {profile!r}; choose one of: {', '.join(list_profiles(config_dir))}"
        )
    cfg = merge(cfg, read_yaml(ppath), str(ppath))
    for name in ablations or []:
        apath = config_dir / "ablations" / f"{name}.yaml"
        if not apath.is_file():
            known = ", ".join(sorted(p.stem for p in (config_dir / "ablations").glob("*.yaml")))
            raise ConfigError(f"unknown ablation overlay {name!r}; choose one of: {known}")
        cfg = merge(cfg, read_yaml(apath), str(apath))
    for text in overrides or []:
        key, value = parse_override(text)
        parts = key.split(".")
        head = ".".join(parts[:-1])
        if len(parts) > 1 and parts[-2] in OPEN_MAPS and _has_path(cfg, head):  # one term: the others kept
            key, value = head, {**get_path(cfg, head), parts[-1]: value}
        cfg = merge(cfg, _nest(key, value), f"--set {text}")
    if seed is not None:
        cfg = merge(cfg, {"seed": seed}, "--seed")
    cfg.setdefault("profile", profile)
    cfg["profile"] = profile
    check_values(cfg)
    check_choices(cfg)
    return cfg


def base_config(config_dir: Path | None = None) -> dict:
    """configs/base.yaml alone, validated: every knob at its base value, no profile applied (what
    library code and tests build from when no profile is chosen)."""
    cfg = read_yaml(Path(config_dir or default_config_dir()) / "base.yaml")
    check_values(cfg)
    check_choices(cfg)
    return cfg


def _has_path(cfg: dict, path: str) -> bool:
    try:
        return isinstance(get_path(cfg, path), dict)
    except ConfigError:
        return False


def get_path(cfg: dict, path: str) -> Any:
    """The value at dotted `path`; a missing path is a programming error in a stage's CONFIG."""
    node: Any = cfg
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"config has no section {path!r} (declared by a stage's CONFIG)")
        node = node[part]
    return node


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """{"a": {"b": 1}} -> {"a.b": 1}; lists are leaves."""
    if not isinstance(d, dict) or not d:
        return {prefix.rstrip("."): d} if prefix else {}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(flatten(v, f"{prefix}{k}."))
    return out
