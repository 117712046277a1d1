"""The shipped LLC acts as recorded: observation layout, action mapping and env semantics are
unchanged by refactors (tools/shipped_actions.py records; re-record only when shipping anew)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("shipped_actions", ROOT / "tools" / "shipped_actions.py")
shipped = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(shipped)


def test_the_shipped_controller_sees_acts_and_drives_as_recorded():
    rec = json.loads(shipped.RECORD.read_text())
    now = shipped.rollout()
    if now["sha256"] != rec["sha256"]:
        pytest.fail(f"{now['checkpoint']} is not the controller recorded in {shipped.RECORD.name}; after shipping "
                    "a new one on purpose run python tools/shipped_actions.py --write")
    for k, (a, b) in enumerate(zip(rec["steps"], now["steps"])):
        for field in ("obs", "action", "pd_target"):
            np.testing.assert_allclose(np.array(b[field]), np.array(a[field]), rtol=1e-5, atol=1e-5,
                                       err_msg=f"step {k}: {field} changed")
