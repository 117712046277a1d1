"""The motion library: procedural clips, AMP features, RSI states, demo windows, the stage."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import yaml

from lucid_cli.motion.amp_features import amp_features_from_state
from lucid_cli.motion.build import build_library
from lucid_cli.motion.clip import SKILLS
from lucid_cli.motion.library import MotionLibrary, relocate
from lucid_cli.motion.quality import BOUNDS, within_bounds
from lucid_cli.motion.skeleton import euler_xyz, humanoid_model, rot_xyz, skeleton
from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K

ROOT = Path(__file__).resolve().parents[1]


def smoke_motion_cfg() -> dict:
    cfg = yaml.safe_load((ROOT / "configs/base.yaml").read_text())["motion"]
    cfg.update(yaml.safe_load((ROOT / "configs/profiles/smoke.yaml").read_text())["motion"])
    return cfg


@pytest.fixture(scope="module")
def lib() -> MotionLibrary:
    library, skipped = build_library(smoke_motion_cfg(), control_dt=1 / 30)
    assert skipped == []
    return library


def test_every_skill_has_a_clip(lib):
    assert lib.skills == list(SKILLS)
    for c in lib.clips:
        assert c.fps == 30 and c.qpos.shape[1] == 35 and c.qvel.shape == (c.num_frames, 34)
        assert np.allclose(np.linalg.norm(c.qpos[:, 3:7], axis=1), 1.0)


def test_clip_features_equal_features_of_the_simulated_state(lib):
    """Set each frame's qpos/qvel in MjData, run mj_kinematics, take the env's feature function
    on that state: the library's stored features must agree."""
    m = humanoid_model()
    d = mujoco.MjData(m)
    key_ids = [m.body(b).id for b in H.KEY_BODIES]
    for c, feats in zip(lib.clips, lib.features):
        assert feats.shape == (c.num_frames, 125)
        sim = np.empty_like(feats)
        for t in range(c.num_frames):
            d.qpos[:], d.qvel[:] = c.qpos[t], c.qvel[t]
            mujoco.mj_kinematics(m, d)
            sim[t] = amp_features_from_state(d.qpos.copy(), d.qvel.copy(), d.xpos[key_ids].copy())
        np.testing.assert_allclose(sim, feats, atol=1e-5, err_msg=c.name)


def test_procedural_clips_are_physically_plausible(lib):
    for c, q in zip(lib.clips, lib.quality):
        assert within_bounds(q) == [], (c.name, within_bounds(q))
        assert q["foot_skate_max"] < 0.05  # m/s of a planted foot
        assert q["penetration_max"] < 0.01  # m below the floor
        assert q["limit_violations"] == 0
        assert q["foot_contact_frac"] > 0.5  # feet are on the floor most of the time
        if c.skill in ("fetch", "transport", "release"):
            assert q["held_frac"] > 0.1 and q["hand_gap_max"] < BOUNDS["hand_gap_max"]
    # the quality function can fail: a clip pushed into the floor with a locked knee breaks it
    bad = lib.clips[0]
    broken = type(bad)(name="broken", skill="locomotion", fps=30.0, qpos=bad.qpos.copy())
    broken.qpos[:, 2] -= 0.05
    broken.qpos[:, 0] += 0.01 * np.arange(broken.num_frames)  # the whole body drifts: feet slide 0.3 m/s
    broken.qpos[:, 7 + H.HINGE_NAMES.index("right_knee")] = -0.3
    from lucid_cli.motion.quality import clip_quality

    q = clip_quality(broken.finalize())
    assert q["penetration_max"] > 0.04 and q["limit_violations"] > 0 and q["foot_skate_max"] > 0.25
    carry = next(c for c in lib.clips if c.skill == "transport")
    into_chest = type(carry)(name="into_chest", skill="transport", fps=30.0, qpos=carry.qpos.copy(),
                             box_pos=carry.box_pos.copy(), box_quat=carry.box_quat, box_size=carry.box_size, held=carry.held)
    into_chest.box_pos[:, :2] = carry.qpos[:, :2]
    q = clip_quality(into_chest.finalize())
    assert q["body_box_penetration_max"] > 0.1 and q["hand_gap_max"] > BOUNDS["hand_gap_max"]


def test_box_moves_only_while_held_and_lands_where_placed(lib):
    for c in lib.clips:
        if not c.has_box:
            continue
        step = np.linalg.norm(np.diff(c.box_pos, axis=0), axis=1)
        free = ~(c.held[:-1] | c.held[1:])
        assert np.all(step[free] < 1e-9), c.name
    fetch = next(c for c in lib.clips if c.skill == "fetch")
    assert not fetch.held[0] and fetch.held[-1]
    assert fetch.box_pos[-1, 2] - fetch.box_pos[0, 2] > 0.4  # lifted to the chest
    release = next(c for c in lib.clips if c.skill == "release")
    assert release.held[0] and not release.held[-1]
    h = (release.surface or {}).get("height", 0.0)
    assert release.box_pos[-1, 2] == pytest.approx(h + 0.5 * release.box_size[2], abs=1e-6)


def test_locomotion_walks_forward_at_the_configured_speed(lib):
    c = next(c for c in lib.clips if c.skill == "locomotion")
    speed = np.linalg.norm(c.qvel[:, :2], axis=1)
    assert speed.max() == pytest.approx(1.0, abs=0.15)  # smoke walk_speeds: [1.0]
    assert 0.75 < c.qpos[:, 2].min() and c.qpos[:, 2].max() < 0.9


def test_euler_decomposition_inverts_the_hinge_composition():
    sk = skeleton()
    rng = np.random.default_rng(0)
    for _ in range(200):
        sl = [sk.abdomen, sk.legs["right"].root_hinges, sk.arms["left"].root_hinges][rng.integers(3)]
        lo, hi = sk.ranges[sl, 0], sk.ranges[sl, 1]
        ang = rng.uniform(lo, hi)
        R = rot_xyz(ang)
        back = euler_xyz(R, lo, hi)
        np.testing.assert_allclose(rot_xyz(back), R, atol=1e-9)
        assert np.all(back >= lo - 1e-9) and np.all(back <= hi + 1e-9)
    # and rot_xyz is the sim's composition (kinematics.joint_rotations, wxyz)
    h = rng.uniform(sk.ranges[:, 0], sk.ranges[:, 1])
    q = K.joint_rotations(h)[H.JOINT_NAMES.index("right_hip")]
    np.testing.assert_allclose(K.quat_to_mat(q), rot_xyz(h[sk.legs["right"].root_hinges]), atol=1e-12)


def test_rsi_states_and_demo_windows(lib, tmp_path):
    lib.save(tmp_path, skipped=[{"source": "x", "error": "y"}])
    loaded = MotionLibrary.load(tmp_path)
    assert json.loads((tmp_path / "motion_index.json").read_text())["skipped"][0]["source"] == "x"
    rng = np.random.default_rng(1)
    s = loaded.sample_states(64, rng, skills="transport", history=10)
    assert np.all(s.skill == SKILLS.index("transport")) and np.all(s.has_box) and np.all(s.held)
    # the hands are on the box in a sampled carry state
    xpos, _ = K.forward_kinematics(s.qpos)
    hands = xpos[:, list(H.HAND_IDX)]
    assert np.all(np.linalg.norm(hands - s.box_pos[:, None], axis=-1) < 0.5 * np.sqrt(3) * s.box_size.max() + 0.05)
    # the stored history ends with the sampled frame's own features
    for i in range(len(s.qpos)):
        np.testing.assert_array_equal(s.amp_history[i, -1], loaded.features[s.clip[i]][s.frame[i]])
    w = loaded.demo_windows(32, rng, history=10)
    assert w.shape == (32, 1250) and w.dtype == np.float32
    # a window is 10 consecutive frames of one clip, oldest first
    feats = np.concatenate(loaded.features)
    first = w[0].reshape(10, 125)
    row = np.nonzero(np.all(np.abs(feats - first[0]) < 1e-7, axis=1))[0]
    assert any(np.allclose(feats[r:r + 10], first) for r in row)
    # near a clip's start the window repeats its first frame, never the previous clip's last ones
    early = loaded.windows(np.array([1, 1]), np.array([0, 2]), history=4)
    np.testing.assert_array_equal(early[0], loaded.features[1][[0, 0, 0, 0]])
    np.testing.assert_array_equal(early[1], loaded.features[1][[0, 0, 1, 2]])
    near = loaded.sample_states(8, rng, skills=["fetch", "release"], box_size=0.45)
    assert np.allclose(near.box_size, 0.4)  # the smoke library's only box size
    sampler = loaded.demo_sampler(history=10, skills=["fetch"], seed=0)
    assert tuple(sampler(8).shape) == (8, 1250)


def test_a_tail_draws_only_the_clips_last_seconds(lib):
    rng = np.random.default_rng(3)
    clip, frame = lib.sample_frames(400, rng, skills="fetch", tail=1.0)
    left = lib.lengths[clip] - frame                               # frames to the clip's end, 1 = the last
    assert left.min() >= 1 and left.max() <= round(lib.fps)
    clip, frame = lib.sample_frames(400, rng, skills="fetch")      # without: the whole clip
    assert (lib.lengths[clip] - frame).max() > round(lib.fps)


def test_relocated_states_keep_their_features(lib):
    rng = np.random.default_rng(2)
    s = lib.sample_states(16, rng, skills=["fetch", "release"])
    moved = relocate(s, xy=rng.uniform(-3, 3, (16, 2)), yaw=rng.uniform(-np.pi, np.pi, 16))
    from lucid_cli.motion.amp_features import amp_features_from_qpos

    np.testing.assert_allclose(amp_features_from_qpos(moved.qpos, moved.qvel), amp_features_from_qpos(s.qpos, s.qvel), atol=1e-5)
    # the box keeps its pose relative to the root
    rel0 = K.quat_rotate_inv(s.qpos[:, 3:7], s.box_pos - s.qpos[:, :3])
    rel1 = K.quat_rotate_inv(moved.qpos[:, 3:7], moved.box_pos - moved.qpos[:, :3])
    np.testing.assert_allclose(rel0, rel1, atol=1e-9)


def test_motion_stage_writes_the_library(lib, tmp_path, monkeypatch):
    """The stage body on the smoke config (the library build itself is the fixture's, reused)."""
    import stages.motion as stage
    from contextlib import contextmanager

    import lucid_cli.motion.build as build

    @contextmanager
    def progress(total, desc):
        yield lambda n=1, info="": None

    real = build.build_library

    def reuse(cfg, control_dt, progress=None):
        if abs(control_dt * cfg["fps"] - 1.0) > 1e-9:
            return real(cfg, control_dt)  # refuses: the rates differ
        return lib, []

    monkeypatch.setattr(build, "build_library", reuse)
    cfg = {"motion": smoke_motion_cfg(), "sim": {"timestep": 1 / 120, "substeps": 4, "amp_history": 10}}
    ctx = SimpleNamespace(cfg=cfg, out=tmp_path, progress=progress)
    metrics = stage.run(ctx)
    assert metrics["clips"] == 5 and metrics["procedural_within_bounds"] is True
    assert set(metrics["skills"]) == set(SKILLS)
    assert set(BOUNDS) <= set(metrics["procedural_worst"])
    for f in ("motion_library.npz", "motion_index.json", "motion.rrd"):
        assert (tmp_path / f).stat().st_size > 0
    lib = MotionLibrary.load(tmp_path)
    assert len(lib.clips) == 5
    # the control rate must match the clip rate
    cfg["sim"]["substeps"] = 2
    from lucid_cli.errors import ConfigError

    with pytest.raises(ConfigError, match="motion.fps"):
        stage.run(SimpleNamespace(cfg=cfg, out=tmp_path / "x", progress=progress))


def test_procedural_clips_move_in_every_channel_the_discriminator_sees():
    # Channels a script leaves flat (pelvis roll, abdomen and neck x/z) get natural sway, so a
    # policy moving there physically is not told apart from the clips by that alone.
    from lucid_cli.motion import procedural
    from lucid_cli.sim import humanoid as H

    clip = procedural.locomotion_clip(30.0, 1.0, 0, "walk")
    hinge_std = clip.qpos[:, 7:].std(axis=0)
    for name in ("abdomen_x", "abdomen_z", "neck_x", "neck_z"):
        assert hinge_std[H.HINGE_NAMES.index(name)] > 0.01, name
    roll = np.arctan2(2 * (clip.qpos[:, 3] * clip.qpos[:, 4] + clip.qpos[:, 5] * clip.qpos[:, 6]),
                      1 - 2 * (clip.qpos[:, 4] ** 2 + clip.qpos[:, 5] ** 2))
    assert roll.std() > 0.01
    again = procedural.locomotion_clip(30.0, 1.0, 0, "walk")
    np.testing.assert_array_equal(clip.qpos, again.qpos)  # deterministic per clip name


def test_a_walk_is_footsteps_that_alternate_and_end_with_both_feet_beside_the_path_end():
    """Script.walk's pure steps: the path arrives where the arcs say, the steps alternate feet,
    each foot is planted (not swinging) at the end, and the pelvis stays within the legs' reach."""
    from lucid_cli.motion import procedural as P

    sc = P.Script(30.0)
    path = P._arc_path(np.zeros(2), 0.0, [(1.0, 0.0), (1.0, np.pi / 2)], 1.0, False, 30.0)
    assert path.speed[0] == 0 and path.speed[-1] == pytest.approx(0, abs=1e-9) and path.speed.max() == pytest.approx(1.0)
    # 1 m east, then a quarter circle of 1 m arc length (radius 2/pi) turning north
    r = 2 / np.pi
    assert path.xy[-1] == pytest.approx([1.0 + r, r], abs=0.01) and path.psi[-1] == pytest.approx(np.pi / 2)
    steps = P._footsteps(path, 1, 30.0, sc._footprint)
    sides = [st[0] for st in steps]
    assert sides[0] == 1 and all(a != b for a, b in zip(sides, sides[1:]))
    path = P._padded(path, steps, 30.0)
    feet, swinging = P._foot_tracks(sc.feet, steps, len(path.xy), 0.8 * path.step_time, 0.07, sc.sk.sole_offset, 30.0)
    assert not swinging[-1].any() and swinging.sum(axis=1).max() == 1      # never both feet in the air
    for side in (0, 1):
        assert feet[-1, side] == pytest.approx(sc._footprint(path.xy[-1], path.psi[-1], side), abs=0.02)
    root_xy, z = P._pelvis_track(sc.sk, path, feet, swinging, 30.0)
    assert z.max() <= P.STAND_Z + 0.015 and z.min() > 0.7 and np.abs(root_xy - path.xy).max() < 0.1
    turn = P._turn_path(np.zeros(2), 0.0, np.pi, 30.0)
    assert (turn.xy == 0).all() and turn.psi[-1] == pytest.approx(np.pi) and len(turn.xy) == 4 * 30 + 1


def test_training_resets_anchor_release_clips_at_the_goal_and_carry_clips_on_the_box(lib, tmp_path):
    """llc.stages.motion_sources: rows of a set-down skill carry `box_end`, their clip's last
    box position (the env places it on the task's goal); other rows carry NaN there."""
    from lucid_cli.llc.stages import motion_sources

    lib.save(tmp_path)
    _, rsi = motion_sources(tmp_path, ["release", "transport"], seed=0, history=2)
    out = rsi(64, np.random.default_rng(0), box_size=np.full(64, 0.3))
    has_end = np.isfinite(out["box_end"]).all(axis=1)
    assert has_end.any() and (~has_end).any()
    # a release row's box ends set down, below where the clip holds it; its last frame is the clip's
    assert (out["box_end"][has_end, 2] < out["box_pos"][has_end, 2] - 0.1).mean() > 0.5
    ends = {tuple(np.round(c.box_pos[-1], 6)) for c in lib.clips if c.skill == "release"}
    assert all(tuple(np.round(e, 6)) in ends for e in out["box_end"][has_end])
