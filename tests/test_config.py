"""configs/base.yaml is the documented schema: every knob carries a comment."""

import re

import pytest

from lucid_cli.config import default_config_dir, load_config, read_yaml
from lucid_cli.errors import ConfigError


def test_every_knob_in_base_yaml_has_a_comment():
    path = default_config_dir() / "base.yaml"
    read_yaml(path)  # parses
    undocumented = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = re.match(r"^\s*[A-Za-z_0-9]+:\s*(\S.*)?$", line)
        if m and m.group(1) and not m.group(1).startswith("#") and "#" not in m.group(1):
            undocumented.append(f"base.yaml:{n}: {line.strip()}")
    assert not undocumented, "knobs without a comment (units, source):\n" + "\n".join(undocumented)


def test_a_reward_weights_map_is_replaced_whole_and_its_term_names_checked():
    cfg = load_config("smoke", overrides=["llc.carry.reward_weights={walk: 0.5, approach: 1}"])
    assert cfg["llc"]["carry"]["reward_weights"] == {"walk": 0.5, "approach": 1.0}
    with pytest.raises(ConfigError, match=r"llc.carry.reward_weights: unknown reward term 'aproach'; did you mean approach\?"):
        load_config("smoke", overrides=["llc.carry.reward_weights={aproach: 1.0}"])
    with pytest.raises(ConfigError, match="maps reward-term names to numbers"):
        load_config("smoke", overrides=["llc.carry.reward_weights={walk: fast}"])
