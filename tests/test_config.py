"""configs/base.yaml is the documented schema: every knob carries a comment."""

import re

from lucid_cli.config import default_config_dir, read_yaml


def test_every_knob_in_base_yaml_has_a_comment():
    path = default_config_dir() / "base.yaml"
    read_yaml(path)  # parses
    undocumented = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = re.match(r"^\s*[A-Za-z_0-9]+:\s*(\S.*)?$", line)
        if m and m.group(1) and not m.group(1).startswith("#") and "#" not in m.group(1):
            undocumented.append(f"base.yaml:{n}: {line.strip()}")
    assert not undocumented, "knobs without a comment (units, source):\n" + "\n".join(undocumented)
