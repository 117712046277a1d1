"""The env's per-step math gives the same values on NumPy arrays (the cpu backend) and on torch
tensors (the warp backend's device tensors), and keeps a tensor's device.

The cpu backend's path is NumPy float64; the warp backend's is torch. Both run the same functions
(array_api_compat picks the namespace), so each function here is called on both and compared.
"""

import numpy as np
import pytest
import torch

from lucid_cli.motion.amp_features import amp_features
from lucid_cli.sim import kinematics as K


def both(fn, *arrays, **kw):
    """fn on the NumPy arrays and on float64 tensors of them; the results as NumPy, checked to be tensors."""
    a = fn(*arrays, **kw)
    t = fn(*(torch.from_numpy(np.ascontiguousarray(x)) for x in arrays), **kw)
    flat_a = a if isinstance(a, tuple) else (a,)
    flat_t = t if isinstance(t, tuple) else (t,)
    for x in flat_t:
        assert isinstance(x, torch.Tensor)
    return flat_a, tuple(x.numpy() for x in flat_t)


def unit_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", ["quat_mul", "quat_rotate", "quat_to_mat", "heading", "yaw_quat",
                                  "tan_norm", "joint_tan_norm", "to_heading_frame", "remove_heading"])
def test_kinematics_agree_on_numpy_and_torch(name):
    rng = np.random.default_rng(0)
    n = 7
    args = {"quat_mul": (unit_quats(rng, n), unit_quats(rng, n)),
            "quat_rotate": (unit_quats(rng, n), rng.normal(size=(n, 3))),
            "quat_to_mat": (rng.normal(size=(n, 4)),),
            "heading": (unit_quats(rng, n),), "yaw_quat": (rng.uniform(-3, 3, n),),
            "tan_norm": (unit_quats(rng, n),), "joint_tan_norm": (rng.uniform(-2, 2, (n, 28)),),
            "to_heading_frame": (rng.normal(size=(n, 5, 3)), rng.uniform(-3, 3, (n, 1))),
            "remove_heading": (unit_quats(rng, n),)}[name]
    (a,), (t,) = both(getattr(K, name), *args)
    np.testing.assert_allclose(a, t, rtol=1e-12, atol=1e-12)


def test_amp_features_agree_on_numpy_and_torch():
    rng = np.random.default_rng(1)
    n = 5
    args = (rng.normal(size=(n, 3)), unit_quats(rng, n), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
            rng.uniform(-2, 2, (n, 28)), rng.normal(size=(n, 28)), rng.normal(size=(n, 4, 3)))
    (a,), (t,) = both(amp_features, *args)
    assert a.dtype == t.dtype == np.float32 and a.shape == (n, 125)
    np.testing.assert_allclose(a, t, rtol=1e-6, atol=1e-6)


def random_reward_state(rng, n, as_tensor=False):
    from lucid_cli.sim import rewards as R

    head = rng.normal(size=(n, 2))
    obj_pos = rng.normal(size=(n, 3))
    fields = dict(
        root_pos=rng.normal(size=(n, 3)), root_vel=rng.normal(size=(n, 3)), root_prev=rng.normal(size=(n, 3)),
        heading=head / np.linalg.norm(head, axis=1, keepdims=True), hands_pos=obj_pos[:, None] + 0.3 * rng.normal(size=(n, 2, 3)),
        obj_pos=obj_pos, obj_mat=K.quat_to_mat(unit_quats(rng, n)), obj_half=rng.uniform(0.1, 0.3, (n, 3)),
        obj_vel=rng.normal(size=(n, 3)), obj_init_pos=obj_pos - 0.1 * rng.random((n, 3)),
        goal_pos=obj_pos + rng.normal(size=(n, 3)), waypoint=rng.normal(size=(n, 2)),
        in_post=rng.random(n) < 0.5, lifted=rng.random(n) < 0.5, placed=rng.random(n) < 0.2,
        just_placed=rng.random(n) < 0.2, prev_pos=rng.normal(size=(n, 3)), has_prev=rng.random(n) < 0.5,
        power=rng.random(n))
    if as_tensor:
        fields = {k: torch.from_numpy(v) for k, v in fields.items()}
    return R.RewardState(dt=1 / 30, **fields)


def test_every_reward_term_agrees_on_numpy_and_torch():
    from lucid_cli.config import base_config
    from lucid_cli.sim import rewards as R

    params = R.RewardParams(**base_config()["sim"]["rewards"])
    weights = {name: 1.0 for name in R.TERMS}
    s_np = random_reward_state(np.random.default_rng(2), 64)
    s_t = random_reward_state(np.random.default_rng(2), 64, as_tensor=True)
    total_np, terms_np = R.compute(s_np, weights, params)
    total_t, terms_t = R.compute(s_t, weights, params)
    assert isinstance(total_t, torch.Tensor)
    for name in R.TERMS:
        np.testing.assert_allclose(terms_np[name], terms_t[name].numpy(), rtol=1e-12, atol=1e-12, err_msg=name)
        assert terms_np[name].std() > 0 or name == "place", name  # the random states exercise each term
    np.testing.assert_allclose(total_np, total_t.numpy(), rtol=1e-12)


def test_the_task_rule_agrees_on_numpy_and_torch():
    from dataclasses import fields

    from lucid_cli.sim import task_state as TS

    rng = np.random.default_rng(3)
    n, m, p = 32, 2, 4
    goal = rng.uniform(0, 2, (n, m, 3))
    tables = dict(paths=rng.uniform(0, 2, (n, m, p, 2)), npre=rng.integers(1, 3, (n, m)), nlast=np.full((n, m), p - 1),
                  goal_pos=goal, n_move=np.full(n, m))
    th = TS.Thresholds(lift_threshold=0.1, place_xy=0.5, place_z=0.3, place_speed=0.5, waypoint_radius=0.8, follow_dropped=True)
    task_np = TS.TaskState.zeros(n, m)
    task_t = TS.TaskState.zeros(n, m, like=torch.zeros(1, dtype=torch.float64))
    placements = 0
    for _ in range(30):
        act = task_np.active
        physics = dict(obj_pos=goal[np.arange(n), act] + 0.4 * rng.normal(size=(n, 3)), obj_speed=rng.random(n),
                       feet_xy=rng.uniform(0, 2, (n, 2)), box_z=rng.uniform(0, 0.5, (n, m)),
                       offset=0.1 * rng.normal(size=(n, 2)), gate=rng.random(n) < 0.8)
        task_np, ev_np = TS.advance(task_np, **tables, **physics, th=th)
        task_t, ev_t = TS.advance(task_t, **{k: torch.from_numpy(v) for k, v in {**tables, **physics}.items()}, th=th)
        for f in fields(TS.TaskState):
            np.testing.assert_array_equal(getattr(task_np, f.name), getattr(task_t, f.name).numpy(), err_msg=f.name)
        for f in fields(TS.Events):
            np.testing.assert_array_equal(getattr(ev_np, f.name), getattr(ev_t, f.name).numpy(), err_msg=f.name)
        placements += int(ev_np.just_placed.sum())
    assert placements > 5 and (task_np.active == 1).any() and (task_np.wp_index > 0).any()


def test_gait_prior_agrees_on_numpy_and_torch():
    from lucid_cli.sim import gait as G

    cycle = G.gait_cycle(0.8, 1 / 30, 1.0)
    on_torch = cycle.on(torch.zeros(1, dtype=torch.float64))
    rng = np.random.default_rng(4)
    n = 16
    phase, weight, steer = rng.random(n), rng.random(n), rng.uniform(-1, 1, n)
    ref = cycle.reference(phase, weight, steer)
    ref_t = on_torch.reference(*(torch.from_numpy(x) for x in (phase, weight, steer)))
    np.testing.assert_allclose(ref, ref_t.numpy(), rtol=1e-12, atol=1e-12)
    hinges = ref + 0.01 * rng.normal(size=ref.shape)
    np.testing.assert_array_equal(cycle.phase_of(hinges), on_torch.phase_of(torch.from_numpy(hinges)).numpy())
    (a,), (t,) = both(G.steering, rng.normal(size=(n, 2)), rng.uniform(-3, 3, n), rng.normal(size=(n, 2)))
    np.testing.assert_allclose(a, t, rtol=1e-12, atol=1e-12)


def test_grip_assist_agrees_on_numpy_and_torch():
    from lucid_cli.config import base_config
    from lucid_cli.sim import grip as GR

    p = GR.GripParams(**base_config()["sim"]["grip"])
    rng = np.random.default_rng(5)
    n = 32
    half = rng.uniform(0.1, 0.25, (n, 3))
    box_pos, box_mat = rng.normal(size=(n, 3)), K.quat_to_mat(unit_quats(rng, n))
    # hands on the +-y faces, some off them
    faces = np.stack([half * [0, 1, 0], -half * [0, 1, 0]], axis=1) + 0.05 * rng.normal(size=(n, 2, 3))
    faces[n // 2:, 0] += 0.3  # one hand off its face
    hands = box_pos[:, None] + np.einsum("nij,nkj->nki", box_mat, faces)
    (local, dist), (local_t, dist_t) = both(GR.surface_distance, hands, box_pos, box_mat, half)
    np.testing.assert_allclose(local, local_t, atol=1e-12)
    np.testing.assert_allclose(dist, dist_t, atol=1e-12)
    held = rng.random(n) < 0.5
    (h, s), (h_t, s_t) = both(GR.update, held, local, dist, half, p=p)
    np.testing.assert_array_equal(h, h_t)
    np.testing.assert_array_equal(s, s_t)
    assert s.any() and (~h).any()
    args = (h, rng.normal(size=(n, 3)), rng.uniform(-3, 3, n), hands, rng.normal(size=(n, 2, 3)), box_pos,
            rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.uniform(1, 10, n), rng.random(n))
    (w, f), (w_t, f_t) = both(GR.forces, *args, p=p)
    np.testing.assert_allclose(w, w_t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f, f_t, rtol=1e-12, atol=1e-12)


def test_pickup_prior_agrees_on_numpy_and_torch():
    from lucid_cli.config import base_config
    from lucid_cli.sim import pickup as PK

    params = PK.PickupParams(**{**base_config()["sim"]["pickup"], "enabled": True, "reverse_ungripped": True, "let_go": True,
                                "release_raised": True, "stop_at_landing": True})
    n, dt = 32, 1 / 30
    state = PK.PickupState.idle(n, params, dt)
    state_t = PK.PickupState.idle(n, params, dt, like=torch.zeros(1, dtype=torch.float64))
    stand = np.zeros(28)
    rng = np.random.default_rng(6)
    started = carried = 0
    for _ in range(200):
        view = dict(width=rng.uniform(0.2, 0.5, n), height=rng.uniform(0.2, 0.5, n),
                    ahead=np.stack([rng.uniform(0.2, 0.8, n), rng.uniform(-0.2, 0.2, n)], axis=1),
                    lifted=rng.random(n) < 0.1, root_xy=rng.normal(size=(n, 2)), heading=np.tile([1.0, 0.0], (n, 1)),
                    goal_xy=rng.normal(size=(n, 2)), floor_goal=rng.random(n) < 0.8, placed=np.zeros(n, bool),
                    pos=np.concatenate([rng.normal(size=(n, 2)), rng.uniform(0, 1, (n, 1))], axis=1), goal_z=rng.uniform(0, 1, n))
        held = (state.frame >= state.table.contact[0]) & (rng.random(n) < 0.99)  # gripped from the contact frame, mostly
        still = rng.random(n) < 0.7
        state.step(PK.BoxView(**view), held, still)
        state_t.step(PK.BoxView(**{k: torch.from_numpy(v) for k, v in view.items()}), torch.from_numpy(held),
                     torch.from_numpy(still))
        for name in ("frame", "direction", "ref", "arrived", "at_goal", "over_raised", "to_floor", "dropping", "released",
                     "letting_go"):
            np.testing.assert_array_equal(getattr(state, name), getattr(state_t, name).numpy(), err_msg=name)
        np.testing.assert_array_equal(state.observation(), state_t.observation().numpy())
        gait_ref = rng.normal(size=(n, 28))
        np.testing.assert_allclose(state.reference(gait_ref, stand),
                                   state_t.reference(torch.from_numpy(gait_ref), torch.from_numpy(stand)).numpy(), atol=1e-12)
        started, carried = started + int((state.frame == 0).sum()), carried + int(state.carrying.sum())
    assert started > 10 and carried > 0


def test_numpy_arrays_compute_with_numpy_itself():
    """The cpu backend's path pays no wrapper: NumPy arrays get numpy (array_api_compat's NumPy
    wrapper measured 7x slower in clip), torch tensors array_api_compat's torch namespace."""
    from lucid_cli.arrays import namespace

    assert namespace(np.zeros(3)) is np
    xp = namespace(torch.zeros(3))
    assert xp is not np and xp.concat([torch.zeros(1), torch.ones(1)], axis=0).tolist() == [0.0, 1.0]
