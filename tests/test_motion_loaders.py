"""Mocap loaders (DeepMimic, AMASS, BVH) on small files the tests write, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lucid_cli.motion.build import build_library
from lucid_cli.motion.clip import ClipError
from lucid_cli.motion.loaders import Y_UP_TO_Z_UP, deepmimic_path, load_clip
from lucid_cli.motion.procedural import locomotion_clip
from lucid_cli.motion.skeleton import rot_xyz, skeleton
from lucid_cli.sim.kinematics import mat_to_quat, quat_to_mat
from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K

DM_ORDER = ("abdomen", "neck", "right_hip", "right_knee", "right_ankle", "right_shoulder", "right_elbow",
            "left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow")


def _foot_heights(qpos):
    xpos, _ = K.forward_kinematics(qpos)
    return xpos[:, list(H.FOOT_IDX), 2]


def _write_deepmimic(path, qpos, dt=1 / 30):
    """Our qpos as a DeepMimic humanoid3d file (the inverse of the loader's mapping)."""
    C = Y_UP_TO_Z_UP
    frames = []
    for q in qpos:
        fr = [dt, *(C.T @ q[:3]), *mat_to_quat(C.T @ quat_to_mat(q[3:7]) @ C)]
        for joint in DM_ORDER:
            start, count = H.JOINT_SLICES[H.JOINT_NAMES.index(joint)]
            h = q[7 + start:7 + start + count]
            fr += [-h[0]] if count == 1 else list(mat_to_quat(C.T @ rot_xyz(h) @ C))
        frames.append(fr)
    path.write_text(json.dumps({"Loop": "wrap", "Frames": frames}))
    return path


def test_deepmimic_mapping_roundtrips_our_skeleton(tmp_path):
    clip = locomotion_clip(30.0, 1.0, 0, "src")
    q = clip.qpos[::4]
    loaded = load_clip(_write_deepmimic(tmp_path / "humanoid3d_test.txt", q, dt=4 / 30), fps=7.5)
    assert loaded.num_frames == len(q)
    a, _ = K.forward_kinematics(q)
    b, _ = K.forward_kinematics(loaded.qpos)
    # same body poses up to the loader's vertical grounding shift
    np.testing.assert_allclose(a - a[:, :1], b - b[:, :1], atol=1e-9)
    np.testing.assert_allclose(b[:, 0, :2], a[:, 0, :2], atol=1e-9)


def test_deepmimic_walk_from_pybullet_is_a_forward_walk():
    pytest.importorskip("pybullet_data")
    c = load_clip(deepmimic_path("walk"), "locomotion", 30.0)
    assert c.fps == 30 and c.num_frames >= 30
    speed = np.linalg.norm(c.qpos[-1, :2] - c.qpos[0, :2]) / c.duration
    assert speed == pytest.approx(1.0, abs=0.25)
    assert np.mean(c.qpos[:, 2]) == pytest.approx(0.85, abs=0.05)
    feet = _foot_heights(c.qpos) - skeleton().sole_offset
    down = feet < 0.03
    only_right = down[:, 0] & ~down[:, 1]
    only_left = down[:, 1] & ~down[:, 0]
    assert only_right.sum() >= 5 and only_left.sum() >= 5  # alternating single support


def _smpl_file(path, poses, trans, fps=60.0, **extra):
    np.savez(path, poses=poses, trans=trans, mocap_framerate=np.array(fps), betas=np.zeros(16), **extra)
    return path


def test_amass_rotations_map_onto_our_joints(tmp_path):
    T = 40
    poses = np.zeros((T, 156))
    poses[:, 0] = np.pi / 2  # root_orient: SMPL's y-up body stood up in AMASS's z-up world
    poses[:, 3 * 4 + 0] = np.linspace(0.0, 1.0, T)  # left knee flexes about SMPL's x axis
    trans = np.stack([np.zeros(T), np.linspace(0, 0.65, T), np.full(T, 0.9)], axis=1)
    c = load_clip(_smpl_file(tmp_path / "walk_poses.npz", poses, trans), "locomotion", 30.0)
    assert c.num_frames == 20  # 60 fps -> 30 fps
    knee = c.qpos[:, 7 + H.HINGE_NAMES.index("left_knee")]
    np.testing.assert_allclose(knee, np.linspace(0.0, 1.0, T)[::2][:20], atol=1e-6)
    # upright root; SMPL's T-pose arms stay horizontal on our skeleton
    up = K.quat_rotate(c.qpos[:, 3:7], np.array([0.0, 0, 1]))
    assert np.all(up[:, 2] > 0.999)
    xpos, _ = K.forward_kinematics(c.qpos[:1])
    hand, shoulder = xpos[0, H.BODY_NAMES.index("left_hand")], xpos[0, H.BODY_NAMES.index("left_upper_arm")]
    assert abs(hand[2] - shoulder[2]) < 0.01 and np.linalg.norm(hand - shoulder) > 0.5
    assert np.min(_foot_heights(c.qpos)) == pytest.approx(skeleton().sole_offset, abs=0.02)  # grounded


BVH_HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Spine1
    {
      OFFSET 0 12 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Neck
      {
        OFFSET 0 25 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT Head
        {
          OFFSET 0 10 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 0 15 0
          }
        }
      }
{ARMS}
    }
  }
{LEGS}
}
"""


def _bvh_limb(side, sign, kind):
    if kind == "leg":
        names, offs = (f"{side}UpLeg", f"{side}Leg", f"{side}Foot", f"{side}ToeBase"), \
            [(sign * 9, 0, 0), (0, -42, 0), (0, -41, 0), (0, -5, 12)]
    else:
        names, offs = (f"{side}Shoulder", f"{side}Arm", f"{side}ForeArm", f"{side}Hand"), \
            [(sign * 4, 22, 0), (sign * 12, 0, 0), (sign * 27, 0, 0), (sign * 26, 0, 0)]
    out, close = "", ""
    for i, (n, o) in enumerate(zip(names, offs)):
        pad = "  " * (i + 2)
        out += f"{pad}JOINT {n}\n{pad}{{\n{pad}  OFFSET {o[0]} {o[1]} {o[2]}\n{pad}  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        close = f"{pad}}}\n" + close
    pad = "  " * (len(names) + 2)
    return out + f"{pad}End Site\n{pad}{{\n{pad}  OFFSET 0 -3 0\n{pad}}}\n" + close


def _write_bvh(path, frames=30, frame_time=1 / 60, knee_deg=40.0, names_ok=True):
    arms = _bvh_limb("Left", 1, "arm") + _bvh_limb("Right", -1, "arm")
    legs = _bvh_limb("Left", 1, "leg") + _bvh_limb("Right", -1, "leg")
    if not names_ok:
        legs = legs.replace("UpLeg", "Wing").replace("Leg", "Fin")
    text = BVH_HIERARCHY.replace("{ARMS}", arms).replace("{LEGS}", legs)
    joints = text.count("CHANNELS 3")
    rows = []
    for t in range(frames):
        row = [0.0, 90.0, 1.0 * t, 0, 0, 0] + [0.0] * (3 * joints)
        # the left knee ("LeftLeg") bends: joint order Hips, Spine, Spine1, Neck, Head, arms (8), legs (8)
        left_leg = 5 + 8 + 1
        row[6 + 3 * (left_leg - 1) + 1] = knee_deg * t / (frames - 1)
        rows.append(" ".join(f"{v:.4f}" for v in row))
    text += f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n" + "\n".join(rows) + "\n"
    path.write_text(text)
    return path


def test_bvh_is_retargeted_by_positions(tmp_path):
    c = load_clip(_write_bvh(tmp_path / "walk.bvh"), "locomotion", 30.0)
    assert c.num_frames == 15  # 60 fps -> 30 fps
    # 1 cm of hip travel per 60 fps frame in the file, scaled by our leg over its leg (83 cm)
    travel = np.linalg.norm(c.qpos[-1, :2] - c.qpos[0, :2])
    src = 0.01 * 60 * c.duration
    assert travel == pytest.approx(src * skeleton().legs["right"].reach / 0.83, abs=0.005)
    knee = c.qpos[:, 7 + H.HINGE_NAMES.index("left_knee")]
    assert knee[0] < 0.05 and knee[-1] > np.radians(25)
    assert np.all(np.isfinite(c.qvel))
    assert np.min(_foot_heights(c.qpos)) > skeleton().sole_offset - 0.02  # grounded, nothing under the floor


@pytest.mark.parametrize("case", ["missing", "format", "nan", "zero_rate", "bvh_zero_rate", "bvh_unmappable",
                                  "amass_keys", "amass_rate", "dm_skeleton"])
def test_bad_files_fail_with_one_clear_line(tmp_path, case):
    q = locomotion_clip(30.0, 1.0, 3, "src").qpos[:5]
    if case == "missing":
        path = tmp_path / "nope.bvh"
    elif case == "format":
        path = tmp_path / "clip.fbx"
        path.write_text("x")
    elif case in ("nan", "zero_rate", "dm_skeleton"):
        path = _write_deepmimic(tmp_path / "humanoid3d_bad.txt", q, dt=0.0 if case == "zero_rate" else 1 / 30)
        doc = json.loads(path.read_text())
        if case == "nan":
            doc["Frames"][2][5] = float("nan")
            path.write_text(json.dumps(doc).replace("NaN", "NaN"))
        if case == "dm_skeleton":
            doc["Frames"] = [f[:40] for f in doc["Frames"]]
            path.write_text(json.dumps(doc))
    elif case == "bvh_zero_rate":
        path = _write_bvh(tmp_path / "a.bvh", frame_time=0.0)
    elif case == "bvh_unmappable":
        path = _write_bvh(tmp_path / "b.bvh", names_ok=False)
    elif case == "amass_keys":
        path = tmp_path / "c.npz"
        np.savez(path, poses=np.zeros((4, 66)))
    else:
        path = _smpl_file(tmp_path / "d.npz", np.zeros((4, 66)), np.zeros((4, 3)), fps=0.0)
    with pytest.raises(ClipError) as e:
        load_clip(path, "locomotion", 30.0)
    msg = str(e.value)
    assert "\n" not in msg and path.name in msg
    want = {"missing": "not found", "format": "unknown motion format", "nan": "NaN", "zero_rate": "frame rate",
            "bvh_zero_rate": "Frame Time", "bvh_unmappable": "cannot map", "amass_keys": "lacks trans",
            "amass_rate": "not positive", "dm_skeleton": "another character"}[case]
    assert want in msg


@pytest.mark.parametrize("case", ["bvh_braces", "bvh_offset", "npz_objects"])
def test_malformed_files_the_parsers_trip_on_are_named_clip_errors(tmp_path, case):
    if case == "npz_objects":
        path = tmp_path / "obj.npz"
        np.savez(path, poses=np.array([np.zeros(3), "x"], dtype=object), trans=np.zeros((2, 3)), mocap_framerate=30.0)
    else:
        path = _write_bvh(tmp_path / f"{case}.bvh")
        text = path.read_text()
        text = text.replace("}", "}}", 1) if case == "bvh_braces" else text.replace("OFFSET 0", "OFFSET zero", 1)
        path.write_text(text)
    with pytest.raises(ClipError) as e:
        load_clip(path, "locomotion", 30.0)
    assert path.name in str(e.value) and "\n" not in str(e.value)
    lib, skipped = build_library({"fps": 30, "sources": [str(_write_bvh(tmp_path / "good.bvh")), str(path)], "skip_bad": True,
                                  "clips_per_skill": 1, "walk_speeds": [1.0], "box_sizes": [0.4], "surface_heights": [0.0]},
                                 control_dt=1 / 30)
    assert len(lib.clips) == 1 and path.name in skipped[0]["error"]  # skip_bad covers it too


def test_skip_bad_keeps_going_and_lists_the_skipped(tmp_path):
    good = _write_bvh(tmp_path / "good.bvh")
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip")
    cfg = {"fps": 30, "sources": [str(good), f"fetch:{broken}"], "skip_bad": True,
           "clips_per_skill": 1, "walk_speeds": [1.0], "box_sizes": [0.4], "surface_heights": [0.0]}
    lib, skipped = build_library(cfg, control_dt=1 / 30)
    assert [c.source for c in lib.clips] == [str(good)]
    assert len(skipped) == 1 and "broken.npz" in skipped[0]["error"] and skipped[0]["source"].startswith("fetch:")
    cfg["skip_bad"] = False
    with pytest.raises(ClipError, match="not a readable"):
        build_library(cfg, control_dt=1 / 30)


def test_a_missing_source_file_is_an_error_even_with_skip_bad(tmp_path):
    from lucid_cli.errors import ConfigError

    cfg = {"fps": 30, "sources": [str(_write_bvh(tmp_path / "good.bvh")), f"fetch:{tmp_path / 'gone.npz'}"], "skip_bad": True,
           "clips_per_skill": 1, "walk_speeds": [1.0], "box_sizes": [0.4], "surface_heights": [0.0]}
    with pytest.raises(ConfigError, match="motion.sources: file .*gone.npz not found"):
        build_library(cfg, control_dt=1 / 30)


def test_a_mocap_source_joins_the_motion_key_by_content_not_by_path(tmp_path):
    from lucid_cli.pipeline.keys import file_digest
    from lucid_cli.pipeline.store import sha256_file

    clip = _write_bvh(tmp_path / "walk.bvh")
    d = file_digest("motion.sources", ["procedural", f"fetch:{clip}"])
    assert d == {f"fetch:{clip}": sha256_file(clip)}
    clip.write_text(clip.read_text().replace("Frames: 30", "Frames: 30 "))  # edited in place, same path
    assert file_digest("motion.sources", ["procedural", f"fetch:{clip}"]) != d
    clip.unlink()
    assert file_digest("motion.sources", [f"fetch:{clip}"])[f"fetch:{clip}"].startswith("missing:")


def test_amass_joint_positions_are_retargeted_by_ik(tmp_path):
    """SMPL joint positions taken from one of our own clips come back as the same hands and
    feet: the position retargeter (shared with BVH) is exact on a skeleton like ours."""
    src = locomotion_clip(30.0, 1.0, 0, "src")
    q = src.qpos[::3]
    xpos, xquat = K.forward_kinematics(q)
    B = {n: xpos[:, i] for i, n in enumerate(H.BODY_NAMES)}
    foot_x = {s: K.quat_rotate(xquat[:, H.BODY_NAMES.index(f"{s}_foot")], np.array([0.13, 0, 0])) for s in ("right", "left")}
    J = np.zeros((len(q), 22, 3))
    spots = {"pelvis": B["pelvis"], "spine3": B["torso"], "neck": B["head"], "head": B["head"] + [0, 0, 0.1]}
    for s in ("right", "left"):
        spots.update({f"{s}_hip": B[f"{s}_thigh"], f"{s}_knee": B[f"{s}_shin"], f"{s}_ankle": B[f"{s}_foot"],
                      f"{s}_foot": B[f"{s}_foot"] + foot_x[s], f"{s}_shoulder": B[f"{s}_upper_arm"],
                      f"{s}_elbow": B[f"{s}_lower_arm"], f"{s}_wrist": B[f"{s}_hand"]})
    from lucid_cli.motion.loaders import SMPL_JOINTS

    for n, p in spots.items():
        J[:, SMPL_JOINTS.index(n)] = p
    path = _smpl_file(tmp_path / "joints.npz", np.zeros((len(q), 66)), B["pelvis"], fps=10.0, joints=J)
    c = load_clip(path, "locomotion", 10.0)
    back, _ = K.forward_kinematics(c.qpos)
    keys = list(H.KEY_BODY_IDX) + [0]
    np.testing.assert_allclose(back[:, keys], xpos[:, keys], atol=2e-3)
