"""rerun recordings of a small hand-written model: the file is written and rerun can read it back."""

import shutil
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest

from helpers import planner_config
from lucid_cli.errors import LucidError
from lucid_cli.recording import open_recording, record_rollout, task_overlays, wxyz_to_xyzw
from lucid_cli.recording import rerun_log
from lucid_cli.sim.tasks import load_task

MJCF = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <body name="torso" pos="0 0 1">
      <freejoint/>
      <geom name="chest" type="sphere" size="0.1"/>
      <geom name="leg" type="capsule" size="0.05" fromto="0 0 0 0 0 -0.5"/>
      <body name="arm" pos="0.1 0 0">
        <joint type="hinge" axis="0 1 0"/>
        <geom name="forearm" type="box" size="0.2 0.03 0.03" pos="0.2 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _rollout(n=20):
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    xpos, xquat = [], []
    for _ in range(n):
        mujoco.mj_step(model, data)
        xpos.append(data.xpos.copy())
        xquat.append(data.xquat.copy())
    return model, np.array(xpos), np.array(xquat)


def _rerun_cli():
    exe = rerun_log._viewer()
    return exe if exe and shutil.which(exe) else None


def test_quaternions_go_to_rerun_as_xyzw():
    assert np.allclose(wxyz_to_xyzw([1.0, 0.0, 0.0, 0.0]), [0, 0, 0, 1])
    assert np.allclose(wxyz_to_xyzw([[0.5, 0.1, 0.2, 0.3]]), [[0.1, 0.2, 0.3, 0.5]])


def test_a_short_rollout_writes_a_readable_rrd(tmp_path):
    model, xpos, xquat = _rollout()
    T = len(xpos)
    boxes = np.zeros((T, 1, 7))
    boxes[:, 0, :3] = (1.0, 0.0, 0.2)
    boxes[:, 0, 3] = 1.0
    skills = ["locomotion"] * 10 + ["fetch"] * 10
    out = record_rollout(tmp_path / "r.rrd", model, xpos, xquat, box_poses=boxes, box_sizes=[[0.4, 0.4, 0.4]],
                         furniture=[((1.0, 0.6, 0.75), (2.0, 2.0, 0.375), (1.0, 0.0, 0.0, 0.0))],
                         goals={"box_0": ((0.4, 0.4, 0.4), (2.0, 2.0, 0.95), (1.0, 0.0, 0.0, 0.0))},
                         plans={"box_0": {"pre": [[0.5, 0.0], [1.0, 0.0]], "post": [[2.0, 2.0]]}},
                         waypoints=np.tile([1.0, 0.0], (T, 1)), skills=skills,
                         scalars={"root_to_object_m": np.linspace(1.0, 0.0, T)})
    assert out.exists() and out.stat().st_size > 1000
    exe = _rerun_cli()
    if exe is None:
        pytest.skip("the rerun CLI is not installed; the file was written but not verified")
    verify = subprocess.run([exe, "rrd", "verify", str(out)], capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr
    dump = subprocess.run([exe, "rrd", "print", str(out)], capture_output=True, text=True, timeout=60)
    assert dump.returncode == 0
    for entity in ("/world/bodies/torso/leg", "/world/bodies/arm/forearm", "/world/boxes/box_0", "/world/goals/box_0", "/skill",
                   "/plots/root_to_object_m"):
        assert entity in dump.stdout, entity
    # the default blueprint travels in the file: a viewport of four views (scene, skill, skill log, plots)
    assert "/viewport" in dump.stdout and dump.stdout.count("ViewBlueprint:class_identifier") == 4


def test_bad_shapes_are_refused(tmp_path):
    model, xpos, xquat = _rollout(3)
    with pytest.raises(LucidError, match="xpos must be"):
        record_rollout(tmp_path / "x.rrd", model, xpos[:, :2], xquat)
    with pytest.raises(LucidError, match="skills needs one entry per frame"):
        record_rollout(tmp_path / "x.rrd", model, xpos, xquat, skills=["fetch"])


def test_task_overlays_read_a_task_spec():
    box = lambda x, y, **kw: {"shape": "box", "size": [0.4, 0.4, 0.4], "density": 100.0, "fixed": False,
                              "init_pos": [x, y, 0.2], "init_rot": [1, 0, 0, 0], **kw}
    spec = {"id": "t", "room": "bedroom", "split": "id", "robot": {"init_pos": [-3, 0, 0.88], "init_rot": [1, 0, 0, 0]},
            "objects": {"table": {**box(2, 2), "size": [1.0, 1.0, 0.4], "fixed": True},
                        "box_a": box(-1, 0, goal_pos=[0, -2, 0.2], goal_rot=[1, 0, 0, 0])},
            "move": ["box_a"], "plan": {"box_a": {"pre": [[-1, 0]], "post": [[0, -2]]}}}
    kw = task_overlays(load_task(spec, 5, 10, planner_config()))
    assert kw["furniture_names"] == ["table"] and set(kw["goals"]) == {"box_a"} and kw["plans"]["box_a"]["post"] == [[0.0, -2.0]]


def test_open_recording_names_missing_files_and_prints_without_a_viewer(tmp_path, monkeypatch, capsys):
    with pytest.raises(LucidError, match="does not exist"):
        open_recording(tmp_path / "none.rrd")
    with pytest.raises(LucidError, match="no .rrd recordings"):
        open_recording(tmp_path)
    (tmp_path / "a.rrd").write_bytes(b"x")
    monkeypatch.setattr(rerun_log, "_viewer", lambda: None)
    cmd = open_recording(tmp_path)
    assert cmd == ["rerun", str(tmp_path / "a.rrd")]
    assert "pip install rerun-sdk" in capsys.readouterr().out
