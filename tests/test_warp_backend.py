"""The MuJoCo Warp backend against the cpu backend (mujoco.batch) on one scene model.

Runs on warp's CPU device. The first warp step compiles kernels (about 1-2 minutes on 2 cores,
then cached in ~/.cache/warp), so everything shares one module-scoped run.

Tolerances: warp integrates in float32, the cpu backend in float64. Over the 30 control steps
x 4 substeps here (1 s of a humanoid standing under small random PD targets beside a box
dropped onto the floor) the measured gap grows from ~3e-7 to ~2e-4 m in qpos and ~3e-3 in
qvel: float32 rounding fed through contacts and a Newton solve stopped at a tolerance. The
asserts allow 10x that (QPOS_TOL, QVEL_TOL), far below the 0.1 m that separates two box sizes.
"""

import os

import numpy as np
import pytest
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is not installed (pip install "
                    "'lucid-mujoco[warp]'); the warp backend tests need it")

from lucid_cli.errors import LucidError  # noqa: E402
from lucid_cli.sim import humanoid as H  # noqa: E402
from lucid_cli.sim.backends import CpuBackend, make_backend  # noqa: E402
from lucid_cli.sim.scene import build_scene, task_slots, write_geometry  # noqa: E402
from lucid_cli.sim.warp_backend import WarpBackend  # noqa: E402

QPOS_TOL = 2e-3   # m / rad, measured 1.7e-4 after 120 physics steps
QVEL_TOL = 3e-2   # m/s / rad/s, measured 3.4e-3
N_WORLDS, CONTROL_STEPS, SUBSTEPS = 4, 30, 4
SIZES = [0.3, 0.5, 0.3, 0.5]  # box side per world: worlds 0/2 and 1/3 share a size
N_BOXES, N_FURNITURE = 2, 2   # the env tests' small scene, so the env test reuses the kernels


def box_task(side: float, tid: str = "t", ahead: float = 0.8) -> dict:
    """One box dropped 5 cm onto the floor `ahead` m in front of the humanoid, a table beside it."""
    return {"id": tid, "robot": {"init_pos": [0.0, 0.0, 0.0]},
            "objects": {"a": {"shape": "box", "size": [side] * 3,
                              "init_pos": [ahead, 0.0, side / 2 + 0.05],
                              "goal_pos": [2.0, 0.0, side / 2]},
                        "table": {"shape": "box", "size": [0.8, 0.8, 0.5], "fixed": True,
                                  "init_pos": [-1.0, 1.0, 0.25]}},
            "move": ["a"], "plan": {"a": {"pre": [[0.5, 0.0]], "post": [[2.0, 0.0]]}}}


def standing_qpos() -> np.ndarray:
    """A statically stable stance (straighter legs than the clips' rest stance, which sags under
    the PD hold within seconds), so the compared humanoids stay up through the rollout."""
    q = H.default_qpos()
    for side in ("right", "left"):
        for joint, angle in (("hip_y", -0.1), ("knee", 0.2), ("ankle_y", -0.1)):
            q[7 + H.HINGE_NAMES.index(f"{side}_{joint}")] = angle
    q[2] += 0.017  # the straighter legs hold the pelvis this much higher (feet on the floor)
    return q


def setup_worlds(backend, layout, sizes) -> None:
    """Shape every world for its box size and put it in the standing start state."""
    ids = np.arange(backend.nsim)
    slots = [task_slots(box_task(s), layout.n_boxes, layout.n_furniture) for s in sizes]
    write_geometry(backend.model_field, layout, ids, slots)
    backend.set_const(ids)
    backend.reset(ids)
    qpos, qvel = backend.bind("qpos"), backend.bind("qvel")
    qpos[:, :H.NQ] = standing_qpos()
    qvel[:] = 0.0
    for k, s in enumerate(slots):
        for i, adr in enumerate(layout.box_qpos_adr):
            qpos[k, adr:adr + 3] = s.box_init_pos[i]
            qpos[k, adr + 3:adr + 7] = s.box_init_quat[i]
        backend.bind("mocap_pos")[k, layout.furn_mocap_ids] = s.furn_pos
        backend.bind("mocap_quat")[k, layout.furn_mocap_ids] = s.furn_quat
    backend.bind("ctrl")[:, :H.NUM_HINGES] = standing_qpos()[7:]
    backend.forward(ids)


def controls(n_steps: int, n: int, seed: int = 0) -> list[np.ndarray]:
    """PD targets: the standing pose plus small uniform noise (the humanoid stays up)."""
    rng = np.random.default_rng(seed)
    base = H.target_to_action(standing_qpos()[7:])
    return [H.action_to_target(np.clip(base + 0.1 * rng.uniform(-1, 1, (n, 28)), -1, 1))
            for _ in range(n_steps)]


def rollout(backend, ctrls) -> dict:
    ctrl = backend.bind("ctrl")
    qpos, qvel, diverged = [], [], []
    for c in ctrls:
        ctrl[:, :H.NUM_HINGES] = c
        diverged.append(backend.step(SUBSTEPS).copy())
        qpos.append(backend.bind("qpos").astype(np.float64))
        qvel.append(backend.bind("qvel").astype(np.float64))
    return {"qpos": np.stack(qpos), "qvel": np.stack(qvel), "diverged": np.stack(diverged),
            "xpos": backend.bind("xpos").astype(np.float64),
            "sensordata": backend.bind("sensordata").astype(np.float64)}


@pytest.fixture(scope="module")
def runs():
    model, layout = build_scene(N_BOXES, N_FURNITURE)
    ctrls = controls(CONTROL_STEPS, N_WORLDS)
    cpu = CpuBackend(model, N_WORLDS, nthread=1)
    warp = WarpBackend(model, N_WORLDS, device="cpu")
    for b in (cpu, warp):
        setup_worlds(b, layout, SIZES)
    start = {"cpu_xpos": cpu.bind("xpos").copy(), "warp_xpos": warp.bind("xpos").astype(float)}
    return {"model": model, "layout": layout, "cpu": cpu, "warp": warp, "ctrls": ctrls,
            "start": start, "cpu_run": rollout(cpu, ctrls), "warp_run": rollout(warp, ctrls)}


def test_same_start_state_after_setup(runs):
    # positions computed by both forward passes from the same written state agree to float32
    assert np.abs(runs["start"]["cpu_xpos"] - runs["start"]["warp_xpos"]).max() < 1e-5


def test_trajectories_match_cpu_backend(runs):
    c, w = runs["cpu_run"], runs["warp_run"]
    assert not c["diverged"].any() and not w["diverged"].any()
    dq = np.abs(c["qpos"] - w["qpos"]).max()
    dv = np.abs(c["qvel"] - w["qvel"]).max()
    print(f"warp vs cpu after {CONTROL_STEPS}x{SUBSTEPS} steps: |qpos| {dq:.2e}, |qvel| {dv:.2e}")
    assert dq < QPOS_TOL and dv < QVEL_TOL
    # the step leaves derived fields at the new state on both (positions, contact sensors)
    assert np.abs(c["xpos"] - w["xpos"]).max() < QPOS_TOL
    assert np.array_equal(c["sensordata"], w["sensordata"])
    # the humanoid really moved and stayed up, so the comparison is not of a frozen state
    root_z = w["qpos"][-1, :, 2]
    assert (root_z > 0.6).all()
    assert np.abs(w["qpos"][-1, :, 7:35] - w["qpos"][0, :, 7:35]).max() > 0.01


def test_per_world_box_sizes_take_effect(runs):
    layout = runs["layout"]
    z = layout.box_qpos_adr[0] + 2
    for run in (runs["cpu_run"], runs["warp_run"]):
        rest = run["qpos"][-1, :, z]
        # each dropped box came to rest on its own half size: 0.15 m or 0.25 m
        assert np.abs(rest - np.array(SIZES) / 2).max() < 2e-3
    # and world k on warp follows world k on cpu, not a world with the other size
    w, c = runs["warp_run"]["qpos"][-1], runs["cpu_run"]["qpos"][-1]
    for k in range(N_WORLDS):
        other = (k + 1) % N_WORLDS
        assert np.abs(w[k] - c[k]).max() < QPOS_TOL < np.abs(w[k, z] - c[other, z])


def test_set_const_matches_cpu_backend(runs):
    cpu, warp = runs["cpu"], runs["warp"]
    for name in ("body_subtreemass", "dof_invweight0", "body_invweight0", "geom_rbound"):
        ref = cpu.model_field(name)
        assert np.allclose(warp.model_field(name), ref, rtol=1e-5, atol=1e-6), name
    # the heavier box (side 0.5) weighs 12.5 kg in world 1, 2.7 kg in world 0 (100 kg/m^3)
    box = runs["layout"].box_body_ids[0]
    assert np.allclose(warp.model_field("body_subtreemass")[:2, box], [2.7, 12.5], rtol=1e-5)


def test_graph_replay_matches_eager_launches(runs):
    model, layout = runs["model"], runs["layout"]
    out = []
    for graph in (True, False):
        b = WarpBackend(model, N_WORLDS, device="cpu", graph=graph)
        setup_worlds(b, layout, SIZES)
        out.append(rollout(b, runs["ctrls"][:2]))
    assert np.array_equal(out[0]["qpos"], out[1]["qpos"])
    assert np.array_equal(out[0]["qvel"], out[1]["qvel"])


def test_views_share_memory(runs):
    warp = runs["warp"]
    qpos = warp.bind("qpos")
    t = warp.torch_view("qpos")
    assert t.dtype == torch.float32 and t.shape == qpos.shape
    old = float(qpos[0, 0])
    qpos[0, 0] = 12.5
    assert float(t[0, 0]) == 12.5 and float(warp.d.qpos.numpy()[0, 0]) == 12.5
    qpos[0, 0] = old
    # mujoco.batch's layouts; outputs are read-only
    assert warp.bind("xmat").shape == (N_WORLDS, runs["model"].nbody, 9)
    assert warp.model_field("geom_aabb").shape == (N_WORLDS, runs["model"].ngeom, 6)
    with pytest.raises(ValueError):
        warp.bind("xpos")[0, 0, 0] = 1.0


def test_reset_with_mask_resets_only_those_worlds(runs):
    warp, model = runs["warp"], runs["model"]
    before = warp.bind("qpos").copy()
    warp.reset(np.array([1, 3]))
    qpos, qvel, ctrl = warp.bind("qpos"), warp.bind("qvel"), warp.bind("ctrl")
    assert np.allclose(qpos[[1, 3]], model.qpos0.astype(np.float32))
    assert not qvel[[1, 3]].any() and not ctrl[[1, 3]].any()
    assert np.array_equal(qpos[[0, 2]], before[[0, 2]])
    assert np.abs(before[[1, 3]] - model.qpos0).max() > 0.1  # they had moved away


def test_divergence_is_flagged_and_that_world_reset(runs):
    warp, model = runs["warp"], runs["model"]
    warp.bind("qvel")[2, 0] = np.nan
    warp.forward()
    diverged = warp.step(1)
    assert diverged.tolist() == [False, False, True, False]
    assert np.allclose(warp.bind("qpos")[2], model.qpos0.astype(np.float32))
    assert np.isfinite(warp.bind("qpos")).all() and np.isfinite(warp.bind("qvel")).all()
    assert not warp.step(1).any()


def test_unsupported_per_world_values_are_refused(runs):
    warp, layout = runs["warp"], runs["layout"]
    with pytest.raises(LucidError, match="per-world"):
        warp.model_field("geom_type")
    contype = warp.model_field("geom_contype")
    contype[0, layout.floor_geom_id] |= 4  # a collision bit the compiled model lacks
    with pytest.raises(LucidError, match="geom_contype"):
        warp.set_const(np.array([0]))
    contype[0, layout.floor_geom_id] = runs["model"].geom_contype[layout.floor_geom_id]


def test_make_backend_builds_warp(runs):
    b = make_backend("warp", runs["model"], N_WORLDS)
    assert isinstance(b, WarpBackend) and b.bind("qpos").shape == (N_WORLDS, runs["model"].nq)


ENV_STEPS, ENV_EPISODE = 240, 30   # control steps compared; 1 s episodes, each ended by a time-out (or a fall) and a reset
# within an episode the gap grows as in the physics test; at the end of one the humanoid starts to
# fall (the env's default pose sags under the PD hold) and its bodies' velocities carry most of it
ENV_VEL_TOL = 0.1  # observation and AMP entries (velocities in the heading frame), measured 3.0e-2 and 1.7e-2
ENV_REWARD_TOL = 1e-3  # measured 1.0e-4
LOCKSTEP_TOL = 5e-3    # one control step from the same state: observations and AMP, measured 5.5e-4 (rewards 2.8e-6)


def env_pair(ahead: float = 0.8, **kw):
    """The same LLC env on the cpu backend and the warp backend (warp's CPU device)."""
    from lucid_cli.sim.env import LlcEnv
    from helpers import env_config

    tasks = [box_task(0.3, "a", ahead), box_task(0.5, "b", ahead + 0.1)]
    return [LlcEnv(env_config(num_envs=N_WORLDS, backend=kind, threads=1, max_boxes=N_BOXES,
                              max_furniture=N_FURNITURE, task_mode="fixed", latent_dim=8,
                              episode_steps=ENV_EPISODE, **kw), tasks) for kind in ("cpu", "warp")]


PRIORS = {"gait": {"speed": 0.8, "steer": 1.0}, "grip": {"enabled": True},
          "pickup": {"enabled": True, "observe": True, "residual": 0.25}}  # the cpu profile's


def sync_physics(src, dst) -> None:
    """dst's physics set to src's state, then its derived fields and observations recomputed: the
    next step of both starts from the same state (to float32), so float32's gap cannot compound."""
    for name in ("qpos", "qvel", "act", "qacc_warmstart"):
        dst.backend.view(name)[:] = torch.from_numpy(src.backend.bind(name))
    dst.backend.forward()
    dst._S = dst._read()
    dst._obs = dst._observations(dst._S)


@pytest.mark.parametrize("priors, lockstep", [({}, False), (PRIORS, True)], ids=["plain", "priors-lockstep"])
def test_whole_env_matches_cpu_backend_through_resets(runs, priors, lockstep):
    """Observations, rewards, dones (falls and time-outs) and AMP windows of the whole env agree
    within float32 tolerances over ENV_STEPS control steps of several episodes, each ended by a
    fall or a time-out and reset. Free running (plain env), the physics gap restarts at every
    reset; with the gait, pickup and grip priors the crouch's contacts make it chaotic within a
    second (measured: 0.05 m, 1 rad/s after 30 steps), so there the warp env's physics is set to
    the cpu env's after every step (lockstep) and each step's outputs are compared."""
    # with the priors, the boxes within a short walk of the pickup prior's reach, so pick-ups play
    envs = env_pair(0.6, **priors) if priors else env_pair()
    assert isinstance(envs[1].backend, WarpBackend)
    # the warp env computes on torch tensors (the warp arrays themselves), the cpu env on NumPy
    assert isinstance(envs[1]._qpos, torch.Tensor) and isinstance(envs[0]._qpos, np.ndarray)
    obs = [e.get_observations()["critic"] for e in envs]
    assert torch.allclose(obs[0], obs[1], atol=1e-4)
    rng = np.random.default_rng(1)
    worst = {"obs": 0.0, "reward": 0.0, "amp": 0.0}
    resets, time_outs, picked = 0, 0, 0
    for _ in range(ENV_STEPS):
        a = torch.from_numpy(rng.uniform(-0.05, 0.05, (N_WORLDS, 28)).astype(np.float32))
        (o0, r0, d0, x0), (o1, r1, d1, x1) = [e.step(a) for e in envs]
        assert torch.equal(d0, d1) and torch.equal(x0["time_outs"], x1["time_outs"])
        assert torch.equal(x0["terminated"], x1["terminated"])
        for group in ("policy", "critic"):
            assert o0[group].shape == o1[group].shape and o0[group].dtype == o1[group].dtype == torch.float32
        worst["obs"] = max(worst["obs"], float((o0["critic"] - o1["critic"]).abs().max()))
        worst["reward"] = max(worst["reward"], float((r0 - r1).abs().max()))
        worst["amp"] = max(worst["amp"], float((x0["amp_obs"] - x1["amp_obs"]).abs().max()))
        resets, time_outs = resets + int(d0.sum()), time_outs + int(x0["time_outs"].sum())
        if priors:
            assert np.array_equal(envs[0].pickup.frame, envs[1].pickup.frame.numpy())
            picked += int((envs[0].pickup.frame >= 0).sum())
        if lockstep:
            sync_physics(*envs)
    print(f"whole env ({'lockstep' if lockstep else 'free'}), warp vs cpu over {ENV_STEPS} steps: "
          + ", ".join(f"|{k}| {v:.1e}" for k, v in worst.items()))
    assert time_outs >= N_WORLDS and resets >= 2 * N_WORLDS  # every world reset, more than once
    assert picked > 0 or not priors  # the pick-up played
    tol, reward_tol = (LOCKSTEP_TOL, LOCKSTEP_TOL / 10) if lockstep else (ENV_VEL_TOL, ENV_REWARD_TOL)
    assert worst["obs"] < tol and worst["amp"] < tol and worst["reward"] < reward_tol


def test_llc_training_runs_on_the_warp_envs_tensors(runs, tmp_path):
    """AMP-PPO through the skill env on the warp backend's torch env (warp's CPU device here, a
    GPU's tensors the same way): rollouts, oracle, AMP replay and updates run, and the history
    holds finite rewards."""
    import json

    from lucid_cli.config import load_config
    from lucid_cli.llc.train import train_stage
    from lucid_cli.motion.amp_features import AMP_FEATURE_DIM
    from lucid_cli.sim.env import LlcEnv
    from helpers import env_config

    cfg = load_config("smoke")
    cfg["run"]["progress"] = False
    cfg["llc"]["carry"]["iterations"] = 2
    cfg["llc"]["ppo"].update({"num_envs": N_WORLDS, "num_steps_per_env": 8, "save_interval": 1})
    cfg["llc"]["policy"]["init_action"] = "zero"
    history = int(cfg["sim"]["amp_history"])
    latent = int(cfg["llc"]["latent"]["dim"])

    def make(n):
        env = LlcEnv(env_config(num_envs=n, backend="warp", threads=1, max_boxes=N_BOXES, max_furniture=N_FURNITURE,
                                latent_dim=latent, amp_history=history, episode_steps=ENV_EPISODE,
                                reward_weights=dict(cfg["llc"]["carry"]["reward_weights"])),
                     [box_task(0.3, "a"), box_task(0.5, "b")])
        assert isinstance(env._qpos, torch.Tensor)
        return env

    demo = torch.randn(300, history * AMP_FEATURE_DIM, generator=torch.Generator().manual_seed(0))
    metrics = train_stage("llc_carry", cfg, make, demo, None, tmp_path / "w", tmp_path / "o")
    assert metrics["iterations"] == 2
    rows = json.loads((tmp_path / "o" / "history.json").read_text())
    assert len(rows) == 2 and all(np.isfinite(r["task_reward"]) and np.isfinite(r["style_reward"]) for r in rows)
