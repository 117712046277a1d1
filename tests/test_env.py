"""The LLC env: VecEnv contract, stability, heading invariance, resets, progress, slots."""

import copy
import os

import numpy as np
import pytest
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

from lucid_cli.errors import LucidError  # noqa: E402
from lucid_cli.motion.amp_features import AMP_FEATURE_DIM  # noqa: E402
from lucid_cli.sim import humanoid as H  # noqa: E402
from lucid_cli.sim import kinematics as K  # noqa: E402
from lucid_cli.sim.env import CRITIC_DIM, OBS_LAYOUT, POLICY_DIM, LlcEnv  # noqa: E402
from helpers import env_config


def make_task(tid="t0", box=0.3, robot=(0.0, 0.0), yaw=0.0):
    return {
        "id": tid, "room": "warehouse", "split": "id",
        "robot": {"init_pos": [robot[0], robot[1], 0.0],
                  "init_rot": list(K.yaw_quat(np.array(yaw)))},
        "objects": {
            "a": {"shape": "box", "size": [box, box, box], "density": 100,
                  "init_pos": [1.5, 0.5, box / 2], "goal_pos": [3.0, 2.0, box / 2]},
            "b": {"shape": "box", "size": [0.4, 0.3, 0.2],
                  "init_pos": [-1.0, 1.0, 0.1], "goal_pos": [0.0, 3.0, 0.6]},
            "table": {"shape": "box", "size": [1.0, 1.0, 0.5], "fixed": True,
                      "init_pos": [0.0, 3.0, 0.25]},
        },
        "move": ["a", "b"],
        "plan": {"a": {"pre": [[0.7, 0.2], [1.2, 0.4]], "post": [[2.0, 1.0], [3.0, 2.0]]},
                 "b": {"pre": [[-0.5, 0.8]], "post": [[0.0, 2.2]]}},
    }


def rotate_task(task, angle, shift=(0.0, 0.0)):
    """The same task with the whole scene turned about z by angle and moved by shift."""
    t = copy.deepcopy(task)
    c, s = np.cos(angle), np.sin(angle)

    def xy(p):
        p = list(p)
        return [c * p[0] - s * p[1] + shift[0], s * p[0] + c * p[1] + shift[1]] + p[2:]

    spin = K.yaw_quat(np.array(angle))
    t["robot"]["init_pos"] = xy(t["robot"]["init_pos"])
    t["robot"]["init_rot"] = list(K.quat_mul(spin, np.array(t["robot"]["init_rot"])))
    for obj in t["objects"].values():
        for key in ("init_pos", "goal_pos"):
            if key in obj:
                obj[key] = xy(obj[key])
        for key in ("init_rot", "goal_rot"):
            obj[key] = list(K.quat_mul(spin, np.array(obj.get(key, [1, 0, 0, 0]), float)))
    for plan in t["plan"].values():
        for key in plan:
            plan[key] = [xy(p) for p in plan[key]]
    return t


def small_cfg(**kw):
    base = dict(num_envs=4, max_boxes=2, max_furniture=2, episode_steps=50, threads=1,
                task_mode="fixed", latent_dim=8)
    base.update(kw)
    return env_config(**base)


def random_actions(rng, n):
    return torch.from_numpy(rng.uniform(-1, 1, (n, 28)).astype(np.float32))


def test_no_divergence_under_random_actions():
    # 16 envs x 625 control steps = 10,000 control steps of uniformly random actions
    env = LlcEnv(small_cfg(num_envs=16, episode_steps=200, threads=0, task_mode="random"),
                 [make_task("t0"), make_task("t1", box=0.5)])
    rng = np.random.default_rng(0)
    for _ in range(625):
        obs, rew, done, extras = env.step(random_actions(rng, 16))
        assert torch.isfinite(obs["critic"]).all() and torch.isfinite(rew).all()
    assert env.diverged_total == 0


def test_vecenv_contract_and_time_outs():
    env = LlcEnv(small_cfg(episode_steps=5), [make_task()])
    obs = env.get_observations()
    assert obs["policy"].shape == (4, POLICY_DIM) == (4, 273)
    assert obs["critic"].shape == (4, CRITIC_DIM) and obs["latent"].shape == (4, 8)
    assert all(v.dtype == torch.float32 for v in obs.values())
    assert env.num_actions == 28 and env.max_episode_length == 5
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (4, 1)).astype(np.float32))
    start = env.state()["qpos"][:, :2].copy()
    for k in range(1, 6):
        obs, rew, done, extras = env.step(hold)
        assert rew.shape == (4,) and rew.dtype == torch.float32
        assert done.shape == (4,) and extras["time_outs"].dtype == torch.bool
        assert extras["amp_obs"].shape == (4, 10 * AMP_FEATURE_DIM)
        assert obs["policy"] is not obs["critic"] and obs["policy"].data_ptr() == obs["critic"].data_ptr()
        if k < 5:
            assert not done.any() and (env.episode_length_buf == k).all()
    # the 5th step times out every env (standing still is no fall) and auto-resets it
    assert done.all() and extras["time_outs"].all() and not extras["terminated"].any()
    assert (env.episode_length_buf == 0).all()
    np.testing.assert_allclose(env.state()["qpos"][:, :2], start, atol=1e-9)
    # observations are fresh tensors each step (rsl-rl keeps the previous ones)
    obs2 = env.step(hold)[0]
    assert obs2["policy"].data_ptr() != obs["policy"].data_ptr()


def test_rsl_rl_runner_runs_one_iteration(tmp_path):
    from rsl_rl.runners import OnPolicyRunner

    env = LlcEnv(small_cfg(), [make_task()])
    train_cfg = {
        "num_steps_per_env": 4, "save_interval": 100, "obs_groups":
            {"actor": ["policy", "latent"], "critic": ["critic", "latent"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 1,
                      "learning_rate": 1e-4, "schedule": "fixed"},
        "actor": {"class_name": "MLPModel", "hidden_dims": [16], "activation": "elu",
                  "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.1}},
        "critic": {"class_name": "MLPModel", "hidden_dims": [16], "activation": "elu"},
    }
    runner = OnPolicyRunner(env, train_cfg, log_dir=None, device="cpu")
    runner.learn(num_learning_iterations=1)
    assert runner.current_learning_iteration == 0


def test_observations_invariant_to_rotating_the_scene():
    task = make_task(yaw=0.3)
    env = LlcEnv(small_cfg(num_envs=2), [task, rotate_task(task, 2.0, shift=(1.5, -0.7))])
    obs = env.get_observations()
    np.testing.assert_allclose(obs["critic"][0], obs["critic"][1], atol=1e-5)
    a = random_actions(np.random.default_rng(3), 2) * 0.3
    for _ in range(3):
        env.step(a)
    # copy env 0's moving state into env 1, turned by 2.0 rad and shifted like its scene
    # (MuJoCo's pyramidal friction is not exactly rotation-invariant, so rolling both out
    # would drift; this isolates the observation and macro-state computation)
    spin = K.yaw_quat(np.array(2.0))
    q, v = env._qpos[0].copy(), env._qvel[0].copy()
    for qa, va in [(0, 0)] + [(int(x), int(y)) for x, y in
                              zip(env.layout.box_qpos_adr, env.layout.box_qvel_adr)]:
        q[qa:qa + 3] = K.quat_rotate(spin, q[qa:qa + 3]) + [1.5, -0.7, 0.0]
        q[qa + 3:qa + 7] = K.quat_mul(spin, q[qa + 3:qa + 7])
        v[va:va + 3] = K.quat_rotate(spin, v[va:va + 3])  # angular qvel is body-frame
    env._qpos[1], env._qvel[1] = q, v
    env.task.wp_index[1] = env.task.wp_index[0]
    env.backend.forward()
    env._S = env._read()
    obs = env._observations(env._S)
    assert obs["critic"][0, 133:223].abs().max() > 0.05      # it is moving
    np.testing.assert_allclose(obs["critic"][0], obs["critic"][1], atol=1e-5)
    c0, f0 = env.macro_state()
    np.testing.assert_allclose(c0[0], c0[1], atol=1e-5)
    np.testing.assert_array_equal(f0[0], f0[1])


def test_amp_history_is_refilled_on_reset():
    env = LlcEnv(small_cfg(num_envs=2, episode_steps=3), [make_task()])
    rng = np.random.default_rng(1)
    for _ in range(2):
        _, _, done, extras = env.step(random_actions(rng, 2) * 0.2)
    hist = extras["amp_obs"].reshape(2, 10, AMP_FEATURE_DIM)
    assert not torch.allclose(hist[:, 0], hist[:, 2])  # moving: newest differs from the initial
    _, _, done, extras = env.step(random_actions(rng, 2) * 0.2)  # time-out: auto-reset
    assert done.all()
    before = extras["amp_obs"].reshape(2, 10, AMP_FEATURE_DIM)
    assert torch.allclose(before[:, 1], hist[:, 0])  # computed before the reset
    refilled = torch.from_numpy(env.amp_hist.copy())
    assert torch.allclose(refilled, refilled[:, :1].expand_as(refilled))
    assert not torch.allclose(refilled[:, 0], before[:, 0])
    after = env.step(random_actions(rng, 2) * 0.2)[3]["amp_obs"].reshape(2, 10, AMP_FEATURE_DIM)
    assert torch.allclose(after[:, 1:], refilled[:, :1].expand(2, 9, AMP_FEATURE_DIM))


def test_divergence_is_detected_reset_and_counted():
    env = LlcEnv(small_cfg(num_envs=3), [make_task()])
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (3, 1)).astype(np.float32))
    env.step(hold)
    env._qvel[1, 10] = 1e12  # blow env 1 up
    obs, rew, done, extras = env.step(hold)
    assert extras["diverged"].tolist() == [False, True, False]
    assert extras["log"]["/sim/diverged"] == 1.0 and env.diverged_total == 1
    assert done[1] and extras["time_outs"][1] and rew[1] == 0
    assert torch.isfinite(obs["critic"]).all()
    assert env.episode_length_buf[1] == 0 and np.abs(env._qvel[1]).max() < 1e-9


def test_fall_terminates_but_not_in_first_step():
    env = LlcEnv(small_cfg(num_envs=2), [make_task()])
    q = H.default_qpos()
    q[2] = 0.12                                              # pelvis on the floor
    q[3:7] = K.quat_from_axis_angle(np.array([0, 1.0, 0]), np.array(np.pi / 2))  # lying down
    env._qpos[0, :35] = q
    env.backend.forward(np.array([0]))
    hold = torch.zeros(2, 28)
    _, _, done, extras = env.step(hold)
    assert not done.any()                                    # first control step: never a fall
    env._qpos[0, :35] = q
    env._qvel[0, :] = 0
    env.backend.forward(np.array([0]))
    _, _, done, extras = env.step(hold)
    assert extras["terminated"].tolist() == [True, False] and not extras["time_outs"][0]


def test_progress_placing_advances_the_active_object_and_pays_the_bonus():
    cfg = small_cfg(num_envs=2, reward_weights={"bonus": 1.0, "place": 0.0})
    env = LlcEnv(cfg, [make_task()])
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (2, 1)).astype(np.float32))
    adr = env.layout.box_qpos_adr[0]
    env._qpos[0, adr:adr + 3] = [3.0, 2.0, 0.15]             # box a at its goal, at rest
    env.backend.forward(np.array([0]))
    _, rew, _, _ = env.step(hold)
    assert env.task.placed[0, 0] and not env.task.placed[1, 0]
    assert env.task.active.tolist() == [1, 0] and rew.tolist() == [1.0, 0.0]
    # observations now describe object b for env 0
    o, n = OBS_LAYOUT["goal_pos"]
    goal_b = env.get_observations()["policy"][0, o:o + n].numpy()
    root = env.state()["qpos"][0, :3]
    yaw = K.heading(env.state()["qpos"][0, 3:7])
    np.testing.assert_allclose(goal_b, K.to_heading_frame(np.array([0.0, 3.0, 0.6]) - root, yaw),
                               atol=1e-4)
    _, f = env.macro_state()
    assert f[0, 5] == 1 and f[0, 6] == 0 and f[0, 4] == 0   # placed_0, not placed_1, not done


@pytest.mark.parametrize("follow", [True, False])
def test_a_box_dropped_on_its_way_moves_the_guidance_back_to_where_it_lies(follow):
    """sim.follow_dropped: carrying box a on its `post` path, the box comes to rest 1 m short of its
    goal: the waypoint becomes the box (the humanoid goes back for it), in this episode only."""
    env = LlcEnv(small_cfg(num_envs=2, follow_dropped=follow), [make_task()])
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (2, 1)).astype(np.float32))
    env.task.wp_index[:] = 2                                  # both on box a's first post waypoint
    adr = env.layout.box_qpos_adr[0]
    env._qpos[0, adr:adr + 3] = [2.6, 1.5, 0.15]               # env 0's box at rest on the floor, off its goal
    env._qpos[1, adr:adr + 3] = [2.6, 1.5, 0.8]                # env 1's up in the air (carried)
    env.backend.forward(np.arange(2))
    env.step(hold)
    box = env.state()["box_pos"][0, 0, :2]
    if follow:
        assert env.task.wp_index[0] == 1                       # back on the last `pre` waypoint ...
        np.testing.assert_allclose(env.state()["waypoint"][0], box, atol=0.02)   # ... now where the box lies
    else:
        assert env.task.wp_index[0] == 2                       # the guidance walks on without it
        np.testing.assert_allclose(env.state()["waypoint"][0], [2.0, 1.0])
    assert env.task.wp_index[1] >= 2                           # a box still up stays on post
    env._reset_envs(np.arange(2))
    np.testing.assert_allclose(env._paths[0, 0], env._paths[1, 0])   # a reset restores the task's path


def test_guidance_waypoints_advance_gate_and_offset():
    env = LlcEnv(small_cfg(num_envs=2), [make_task()])
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (2, 1)).astype(np.float32))
    np.testing.assert_allclose(env.state()["waypoint"], [[0.7, 0.2], [0.7, 0.2]])
    env.set_guidance(gate=torch.tensor([True, False]))
    for i in range(2):                                       # stand both humanoids on waypoint 0
        env._qpos[i, :2] = [0.7, 0.2]
    env.backend.forward(np.arange(2))
    env.step(hold)
    assert env.task.wp_index.tolist() == [1, 0]                   # the closed gate holds env 1
    env.set_guidance(offset=torch.tensor([[3.0, 4.0], [0.1, 0.0]]))
    np.testing.assert_allclose(np.linalg.norm(env.offset, axis=1), [0.5, 0.1])  # bounded
    np.testing.assert_allclose(env.state()["waypoint"][0], [1.2 + 0.3, 0.4 + 0.4])


def test_reference_state_init_uses_the_sampler():
    calls = []

    def sampler(n, rng, box_size=None):
        calls.append(n)
        q = np.tile(H.default_qpos(), (n, 1))
        q[:, 2] += 0.05
        return {"qpos": q, "qvel": np.zeros((n, 34))}

    env = LlcEnv(small_cfg(num_envs=8, rsi_fraction=1.0), [make_task(robot=(2.0, -1.0), yaw=1.0)],
                 rsi_sampler=sampler)
    assert sum(calls) == 8
    q = env.state()["qpos"]
    np.testing.assert_allclose(q[:, :2], np.tile([2.0, -1.0], (8, 1)), atol=1e-9)  # moved to the start
    np.testing.assert_allclose(K.heading(q[:, 3:7]), 1.0, atol=1e-9)
    assert np.allclose(q[:, 2], H.default_qpos()[2] + 0.05)


def test_reference_state_init_asks_for_clips_of_the_side_the_hands_hold_across():
    sizes = []

    def sampler(n, rng, box_size=None):
        sizes.extend(np.asarray(box_size).tolist())
        return {"qpos": np.tile(H.default_qpos(), (n, 1)), "qvel": np.zeros((n, 34))}

    task = make_task()
    task["objects"]["a"]["size"] = [0.5, 0.3, 0.4]           # x 0.5, y (lateral in a clip's frame) 0.3
    LlcEnv(small_cfg(num_envs=4, rsi_fraction=1.0), [task], rsi_sampler=sampler)
    assert sizes == [0.3] * 4                                # not the largest side (0.5)


def test_per_env_box_sizes_and_slot_overflow():
    env = LlcEnv(small_cfg(num_envs=2), [make_task("small", box=0.2), make_task("big", box=0.6)])
    hold = torch.from_numpy(np.tile(H.target_to_action(H.default_hinges()), (2, 1)).astype(np.float32))
    adr = env.layout.box_qpos_adr[0]
    env._qpos[:, adr + 2] += 0.3                             # drop both boxes from 0.3 m
    env.backend.forward()
    for _ in range(30):
        env.step(hold)
    np.testing.assert_allclose(env._qpos[:, adr + 2], [0.1, 0.3], atol=5e-3)  # each rests on its size
    crowded = make_task("crowded")
    crowded["objects"]["c"] = dict(crowded["objects"]["a"], init_pos=[2.0, -2.0, 0.15])
    with pytest.raises(LucidError, match="crowded.*3 movable objects exceed the 2 box slots"):
        LlcEnv(small_cfg(), [crowded])
    with pytest.raises(LucidError, match="t0: missing field 'move'"):
        LlcEnv(small_cfg(), [{k: v for k, v in make_task().items() if k != "move"}])


def test_reference_state_init_with_an_object_moves_the_clip_onto_the_task_box():
    def sampler(n, rng, box_size=None):
        q = np.tile(H.default_qpos(), (n, 1))
        q[:, :2] = [5.0, 5.0]
        box = np.tile([5.4, 5.0, 0.9], (n, 1))                 # held in front of the chest
        hist = np.zeros((n, 9, AMP_FEATURE_DIM), np.float32) + 0.5
        return {"qpos": q, "qvel": np.zeros((n, 34)), "box_pos": box,
                "box_quat": np.tile([1.0, 0, 0, 0], (n, 1)), "amp_history": hist}

    env = LlcEnv(small_cfg(num_envs=2, rsi_fraction=1.0), [make_task()], rsi_sampler=sampler)
    adr = env.layout.box_qpos_adr[0]
    np.testing.assert_allclose(env._qpos[:, adr:adr + 3], [[1.5, 0.5, 0.9]] * 2)  # on the task's box xy
    np.testing.assert_allclose(env._qpos[:, :2], [[1.1, 0.5]] * 2)              # same offset as the clip
    assert np.allclose(env.amp_hist[:, 1:], 0.5) and not np.allclose(env.amp_hist[:, 0], 0.5)
    assert env.task.obj_start_z[0] == pytest.approx(0.15)                             # lift from the rest height


def test_bench_sim_reports_env_and_raw_rates():
    from lucid_cli.bench.sim import bench_sim

    out = bench_sim(envs_list=(4,), steps=4, rounds=2, threads=1)
    (row,) = out["results"]
    assert row["envs"] == 4 and row["env_steps_per_s"] > 0 and row["raw_steps_per_s"] > 0
    assert row["ratio"] == pytest.approx(row["env_steps_per_s"] / row["raw_steps_per_s"])
    assert row["env_only_ms"] > 0  # the env's own work per step, the physics step a no-op


def test_nan_actions_are_neutralised():
    env = LlcEnv(small_cfg(num_envs=2), [make_task()])
    a = torch.zeros(2, 28)
    a[0, 3] = float("nan")
    obs, rew, done, extras = env.step(a)
    assert torch.isfinite(obs["critic"]).all() and not extras["diverged"].any()
    assert np.isfinite(env._ctrl).all()



def test_slot_shapes_reach_the_bvh_nodes_of_the_slot_bodies():
    """Mid-phase collision reads bvh_aabb by BVH node: a big box must get its own bound, and
    the humanoid's nodes must keep theirs (a body-id index once overwrote the legs' nodes)."""
    from lucid_cli.sim.backends import CpuBackend
    from lucid_cli.sim.scene import TaskSlots, build_scene, write_geometry

    model, layout = build_scene(2, 2)
    be = CpuBackend(model, 1, nthread=1)
    before = be.model_field("bvh_aabb").copy()
    big = np.array([[0.6, 0.5, 0.4], [0.3, 0.3, 0.3]])
    slots = TaskSlots(
        task_id="t", n_move=2, box_active=np.ones(2, bool), box_size=big, box_mass=np.ones(2),
        box_init_pos=np.zeros((2, 3)), box_init_quat=np.tile([1.0, 0, 0, 0], (2, 1)),
        box_goal_pos=np.zeros((2, 3)), box_goal_quat=np.tile([1.0, 0, 0, 0], (2, 1)),
        furn_active=np.ones(2, bool), furn_size=np.full((2, 3), 1.0), furn_pos=np.zeros((2, 3)),
        furn_quat=np.tile([1.0, 0, 0, 0], (2, 1)), robot_pos=np.zeros(3), robot_quat=np.array([1.0, 0, 0, 0]),
        plan_pre=[], plan_post=[],
    )
    write_geometry(be.model_field, layout, np.array([0]), [slots])
    after = be.model_field("bvh_aabb")
    np.testing.assert_allclose(after[0, layout.box_bvh_adr, 3:], big / 2)
    np.testing.assert_allclose(after[0, layout.furn_bvh_adr, 3:], 0.5)
    humanoid_nodes = np.concatenate([np.arange(model.body_bvhadr[b], model.body_bvhadr[b] + model.body_bvhnum[b])
                                     for b in layout.body_ids if model.body_bvhnum[b]])
    np.testing.assert_array_equal(after[0, humanoid_nodes], before[0, humanoid_nodes])


def test_hand_contact_counts_as_a_fall_only_against_the_floor():
    # Crawling was a loophole while hands were exempt; hands may still touch boxes (carrying).
    import mujoco

    from lucid_cli.sim.scene import FALL_BODIES, build_scene

    assert "right_hand" in FALL_BODIES and not any(b.endswith("_foot") for b in FALL_BODIES)
    model, layout = build_scene(1, 0)
    data = mujoco.MjData(model)
    hand = FALL_BODIES.index("right_hand")
    torso = FALL_BODIES.index("torso")

    def contacts(root_z, box_at_hand):
        mujoco.mj_resetData(model, data)
        data.qpos[:H.NQ] = H.default_qpos()
        data.qpos[2] += root_z
        mujoco.mj_kinematics(model, data)
        hand_pos = data.xpos[layout.body_ids[H.HAND_IDX[0]]].copy()
        adr = layout.box_qpos_adr[0]
        data.qpos[adr:adr + 3] = hand_pos if box_at_hand else [50.0, 50.0, 0.2]
        data.qpos[adr + 3:adr + 7] = [1, 0, 0, 0]
        mujoco.mj_forward(model, data)
        return data.sensordata[layout.fall_sensor_adr]

    airborne_on_box = contacts(root_z=2.0, box_at_hand=True)      # hand inside a box, far off the floor
    assert airborne_on_box[hand] == 0
    sunk = contacts(root_z=-0.85, box_at_hand=False)              # the hand reaches into the floor
    assert sunk[hand] > 0 and sunk[torso] == 0


def test_default_pose_is_the_clips_rest_stance(monkeypatch):
    from lucid_cli.motion import procedural

    monkeypatch.setattr(procedural, "WOBBLE_STD", np.zeros(5))  # the stance under the clip's sway
    clip = procedural.locomotion_clip(30.0, 1.0, 0, "walk")
    np.testing.assert_allclose(H.default_qpos()[7:], clip.qpos[0, 7:], atol=2e-3)
    assert H.default_qpos()[2] == pytest.approx(clip.qpos[0, 2], abs=0.01)


def test_reference_state_init_mixes_clips_with_and_without_an_object_per_row():
    seen = {}

    def sampler(n, rng, box_size=None):
        seen["box_size"] = box_size
        q = np.tile(H.default_qpos(), (n, 1))
        q[:, :2] = [5.0, 5.0]
        box = np.full((n, 3), np.nan)
        box[0] = [5.4, 5.0, 0.9]                                    # row 0 holds a box, row 1 walks
        return {"qpos": q, "qvel": np.zeros((n, 34)), "box_pos": box,
                "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}

    env = LlcEnv(small_cfg(num_envs=2, rsi_fraction=1.0), [make_task(box=0.3, robot=(2.0, -1.0))],
                 rsi_sampler=sampler)
    np.testing.assert_allclose(seen["box_size"], [0.3, 0.3])     # clips are asked for the task's box
    adr = env.layout.box_qpos_adr[0]
    np.testing.assert_allclose(env._qpos[0, adr:adr + 3], [1.5, 0.5, 0.9])   # clip box onto the task box
    np.testing.assert_allclose(env._qpos[0, :2], [1.1, 0.5])
    np.testing.assert_allclose(env._qpos[1, adr:adr + 3], [1.5, 0.5, 0.15])  # the task's box, untouched
    np.testing.assert_allclose(env._qpos[1, :2], [2.0, -1.0])                 # root on the task start


def test_a_reference_state_start_picks_up_the_guidance_where_it_stands():
    """Carrying its box: the first `post` waypoint; beside it on the floor: the last `pre` one
    (beside the box); walking from the task's start: the first."""
    def sampler(n, rng, box_size=None):
        q = np.tile(H.default_qpos(), (n, 1))
        q[:, :2] = [5.0, 5.0]
        box = np.array([[5.4, 5.0, 0.9], [5.4, 5.0, 0.15], [np.nan] * 3])  # held, on the floor ahead, none
        return {"qpos": q, "qvel": np.zeros((n, 34)), "box_pos": box, "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}

    env = LlcEnv(small_cfg(num_envs=3, rsi_fraction=1.0), [make_task(box=0.3, robot=(-2.0, -1.0))], rsi_sampler=sampler)
    assert env.task.wp_index.tolist() == [2, 1, 0]
    np.testing.assert_allclose(env._waypoint(), [[2.0, 1.0], [1.2, 0.4], [0.7, 0.2]])


def test_a_set_down_start_is_placed_where_its_clip_box_ends_on_the_task_goal_and_guided_there():
    """A sampler row with `box_end` (a release clip's last box position) is translated so that
    point lands on the task's first goal; lifted, each row's guidance starts on the `post` waypoint
    nearest its box (here the goal); a row without `box_end` stays anchored on the task's box."""
    def sampler(n, rng, box_size=None):
        q = np.tile(H.default_qpos(), (n, 1))
        q[:, :2] = [5.0, 5.0]
        box = np.array([[5.4, 5.0, 0.9], [5.4, 5.0, 0.9]])       # both held
        end = np.array([[6.2, 5.0, 0.15], [np.nan] * 3])          # row 0 is a set-down ending 0.8 m further on
        return {"qpos": q, "qvel": np.zeros((n, 34)), "box_pos": box, "box_end": end,
                "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}

    env = LlcEnv(small_cfg(num_envs=2, rsi_fraction=1.0), [make_task(box=0.3, robot=(-2.0, -1.0))], rsi_sampler=sampler)
    adr = env.layout.box_qpos_adr[0]
    np.testing.assert_allclose(env._qpos[0, adr:adr + 3], [2.2, 2.0, 0.9])   # its end on the goal (3.0, 2.0)
    np.testing.assert_allclose(env._qpos[0, :2], [1.8, 2.0])
    np.testing.assert_allclose(env._qpos[1, adr:adr + 3], [1.5, 0.5, 0.9])   # a carry start: on the task box
    assert env.task.wp_index.tolist() == [3, 2]  # the post waypoint nearest each box: the goal; the first


def test_assist_pushes_the_first_envs_toward_their_object_and_leaves_the_rest_alone():
    """llc.<stage>.assist: a capped pelvis push toward the object and an upright torque, only in
    the assisted share of envs, and no push once the object is reached."""
    from lucid_cli.sim import humanoid as H

    env = LlcEnv(small_cfg(num_envs=4, assist={"fraction": 0.5, "gain": 2.0, "max_accel": 3.0}), [make_task()])
    env.step(torch.zeros(4, 28))
    xfrc = env.backend.bind("xfrc_applied")[:, H.ROOT_BODY_ID]
    mass = float(env.model.body_subtreemass[H.ROOT_BODY_ID])
    push = xfrc[:2, :2]
    toward = np.array([1.5, 0.5]) / np.linalg.norm([1.5, 0.5])        # the box from the start pose
    assert (push @ toward > 0.9 * np.linalg.norm(push, axis=1)).all()
    assert (np.linalg.norm(push, axis=1) <= 3.0 * mass + 1e-6).all()
    assert not xfrc[2:].any() and not xfrc[:2, 2].any() and not xfrc[:2, 5].any()  # no lift, no yaw, no other envs
    near = LlcEnv(small_cfg(num_envs=2, assist={"fraction": 1.0}), [make_task(robot=(1.4, 0.5))])
    near.step(torch.zeros(2, 28))
    assert not near.backend.bind("xfrc_applied")[:, H.ROOT_BODY_ID, :2].any()  # arrived: no push


def test_assist_goal_push_walks_a_lifted_box_toward_its_waypoint_until_it_is_at_its_goal():
    """assist.goal_push: with the object up, the push leads toward the guidance waypoint (off: none),
    and stops once the object is within sim.at_target of its goal."""
    from lucid_cli.sim import humanoid as H

    def push(goal_push, goal=None):
        env = LlcEnv(small_cfg(num_envs=1, assist={"fraction": 1.0, "goal_push": goal_push}), [make_task()])
        env.task.obj_start_z[:] = -1.0          # the box reads as lifted
        if goal is not None:
            env._goal_pos[0, 0, :2] = goal
        env._assist_push(env._S)
        return env, env.backend.bind("xfrc_applied")[0, H.ROOT_BODY_ID, :2].copy()

    env, f = push(True)
    to = env._waypoint()[0] - env._S["root_pos"][0, :2]
    assert f @ to > 0.9 * np.linalg.norm(f) * np.linalg.norm(to) > 0
    assert not push(False)[1].any()                                    # off: a lifted object stops the push
    box = LlcEnv(small_cfg(num_envs=1), [make_task()])._S["obj_pos"][0, :2]
    assert not push(True, goal=box + 0.2)[1].any()                     # at its goal: no push


def test_state_dict_restores_an_env_mid_episode_so_it_steps_exactly_as_the_original():
    """An exact resume's env part: physics rows, task arrays, random stream (resets included)."""
    from lucid_cli.config import load_config

    grip = {**load_config("paper")["sim"]["grip"], "enabled": True}
    kw = dict(num_envs=6, rsi_fraction=0.0, episode_steps=15, grip=grip, gait={"speed": 0.8})
    g = torch.Generator().manual_seed(0)
    actions = [torch.rand(6, H.NUM_HINGES, generator=g) * 2 - 1 for _ in range(40)]
    tasks = [make_task(), make_task("t1", box=0.5)]
    original = LlcEnv(env_config(seed=1, **kw), tasks)
    for a in actions[:20]:
        original.step(a)
    saved = original.state_dict()
    other = LlcEnv(env_config(seed=7, **kw), tasks)          # another seed, another history
    for a in actions[:3]:
        other.step(a)
    other.load_state_dict(saved)
    assert torch.equal(other.get_observations()["policy"], original.get_observations()["policy"])
    for a in actions[20:]:                                   # 20 steps: every env resets at least once
        o1, r1, d1, _ = original.step(a)
        o2, r2, d2, _ = other.step(a)
        assert torch.equal(o1["critic"], o2["critic"]) and torch.equal(r1, r2) and torch.equal(d1, d2)
    assert np.array_equal(original.task_index, other.task_index)


def test_the_oracle_reads_the_last_placed_object_from_the_public_state():
    from lucid_cli.llc.skill_env import skill_inputs

    env = LlcEnv(small_cfg(num_envs=2), [make_task()])
    env.task.prev_pos[:] = [[1.0, 2.0, 0.1], [0.0, 0.0, 0.0]]
    env.task.has_prev[:] = [True, False]
    got = skill_inputs(env)
    assert got["prev_object_pos"][0].tolist() == pytest.approx([1.0, 2.0, 0.1]) and got["has_prev"].tolist() == [True, False]


def test_an_env_on_a_backend_without_exportable_physics_gives_no_resume_state(monkeypatch):
    env = LlcEnv(small_cfg(num_envs=2), [make_task()])
    monkeypatch.setattr(env.backend, "get_state", lambda: None)   # as the warp backend
    assert env.state_dict() is None


def test_stall_ends_an_episode_standing_at_its_box_unlifted_and_nothing_else():
    """llc.<stage>.stall_seconds: stall_seconds after coming near its object without lifting it, an
    env is terminated (no bootstrap), not counted as a fall; far from the box, with the box lifted,
    or with the knob off, the episode goes on."""
    tasks = [make_task("near", robot=(1.0, 0.5)), make_task("far")]
    env = LlcEnv(small_cfg(num_envs=2, episode_steps=200, stall_seconds=0.5), tasks)
    limit = round(0.5 / (env.cfg.timestep * env.cfg.substeps))
    for step in range(1, limit + 1):
        _, _, done, extras = env.step(torch.zeros(2, 28))
        assert not done.any(), step
    _, _, done, extras = env.step(torch.zeros(2, 28))
    assert done.tolist() == [1, 0] and extras["terminated"].tolist() == [True, False]
    assert not extras["time_outs"].any() and extras["log"]["/sim/falls"] == 0.0
    assert extras["log"]["/sim/stalled"] == 0.5

    lifted = LlcEnv(small_cfg(num_envs=1, episode_steps=200, stall_seconds=0.5), tasks[:1])
    off = LlcEnv(small_cfg(num_envs=1, episode_steps=200), tasks[:1])
    for _ in range(limit + 5):
        lifted.task.obj_start_z[:] = -1.0          # the box reads as lifted
        assert not lifted.step(torch.zeros(1, 28))[2].any()
        assert not off.step(torch.zeros(1, 28))[2].any()
