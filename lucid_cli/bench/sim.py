"""`lucid bench sim`: the full LLC env against raw mujoco.batch physics, in one run.

Both sides run the same compiled scene model (same slots, the same per-env box and furniture
shapes written in), the same thread count and 4 physics substeps per 30 Hz control step, with
uniformly random actions, and both are counted in control steps per second (envs x steps /
wall time). The env side is everything a trainer pays for: physics, observations, AMP
features, rewards, progress, falls and auto-resets. The raw side is `Batch.step(nstep=4)`
plus one memcpy that puts a simulation whose pelvis fell below 0.5 m back to its start
(so both sides carry a comparable contact load instead of raw piling up lying humanoids).
Raw and env blocks are interleaved so that load from other processes hits both alike.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from lucid_cli.sim import humanoid as H
from lucid_cli.sim.env import EnvConfig, LlcEnv
from lucid_cli.sim.scene import write_geometry

BENCH_TASK = {
    "id": "bench", "room": "warehouse", "split": "id",
    "robot": {"init_pos": [0.0, 0.0, 0.0], "init_rot": [1.0, 0.0, 0.0, 0.0]},
    "objects": {
        "box_a": {"shape": "box", "size": [0.4, 0.4, 0.4], "init_pos": [1.5, 0.5, 0.2],
                  "goal_pos": [3.0, 2.0, 0.2]},
        "box_b": {"shape": "box", "size": [0.3, 0.5, 0.3], "init_pos": [-1.0, 1.5, 0.15],
                  "goal_pos": [0.0, 3.0, 0.65]},
        "table": {"shape": "box", "size": [1.2, 0.8, 0.5], "fixed": True,
                  "init_pos": [0.0, 3.0, 0.25]},
        "shelf": {"shape": "box", "size": [2.0, 0.4, 1.8], "fixed": True,
                  "init_pos": [3.0, -2.0, 0.9]},
    },
    "move": ["box_a", "box_b"],
    "plan": {"box_a": {"pre": [[0.8, 0.3]], "post": [[2.2, 1.2], [3.0, 2.0]]},
             "box_b": {"pre": [[-0.5, 1.2]], "post": [[0.0, 2.4]]}},
}


def _raw_batch(env: LlcEnv, nthread: int):
    from mujoco import batch as mjbatch

    b = mjbatch.Batch(env.model, env.num_envs, nthread=nthread)
    ids = np.arange(env.num_envs)
    write_geometry(b.expand, env.layout, ids, [env.slots[t] for t in env.task_index])
    b.set_const(ids)
    b.bind("qpos")[:] = env._qpos
    b.bind("mocap_pos")[:] = env._mocap_pos
    b.bind("mocap_quat")[:] = env._mocap_quat
    b.bind("ctrl")[:] = env._ctrl
    b.forward()
    return b, b.state.copy()


class _RawWarp:
    """The raw side on the warp backend: a second set of worlds of the same scene, stepped with
    nothing around them (state pushed and pulled as the env's backend does)."""

    def __init__(self, env: LlcEnv):
        from lucid_cli.sim.backends import make_backend

        n = env.num_envs
        self.b = make_backend("warp", env.model, n)
        ids = np.arange(n)
        write_geometry(self.b.model_field, env.layout, ids, [env.slots[t] for t in env.task_index])
        self.b.set_const(ids)
        for name, src in (("qpos", env._qpos), ("mocap_pos", env._mocap_pos), ("mocap_quat", env._mocap_quat), ("ctrl", env._ctrl)):
            self.b.bind(name)[:] = env._host(src)  # the env's arrays are device tensors on warp
        self.b.forward()
        self.nthread = 0
        self.start = {k: self.b.bind(k).copy() for k in ("qpos", "qvel")}

    def bind(self, name):
        return self.b.bind(name)

    def step(self, nstep: int) -> None:
        self.b.step(nstep)

    def restart(self, rows: np.ndarray) -> None:
        for k, v in self.start.items():
            self.b.bind(k)[rows] = v[rows]


def bench_sim(envs_list=(16, 64, 256), steps: int = 150, threads: int = 0, rounds: int = 10,
              cfg: dict | None = None, seed: int = 0, backend: str = "cpu") -> dict:
    """Control steps/s of the full env and of raw physics (mujoco.batch, or MuJoCo Warp with
    backend="warp") for each env count.

    Returns {"results": [{"envs", "env_steps_per_s", "raw_steps_per_s", "ratio", "env_only_ms"}, ...]}:
    env_only_ms is the env's own work per control step (all envs), timed with the physics step
    replaced by a no-op in a third block of each round: steadier than the ratio on a shared machine,
    where load moves both rates.
    `cfg` is a loaded config (default: configs/base.yaml's); its `sim:` section shapes the env.
    """
    from lucid_cli.config import base_config

    cfg = cfg or base_config()
    results = []
    for n in envs_list:
        env_cfg = EnvConfig.from_config(cfg["sim"], num_envs=int(n), latent_dim=int(cfg["llc"]["latent"]["dim"]),
                                        threads=int(threads), seed=seed, episode_steps=300, rsi_fraction=0.0,
                                        backend=backend)
        env = LlcEnv(env_cfg, [BENCH_TASK])
        if backend == "warp":
            raw = _RawWarp(env)
        else:
            raw, start = _raw_batch(env, int(threads))
        rng = np.random.default_rng(seed)
        actions = [rng.uniform(-1, 1, (n, H.NUM_HINGES)).astype(np.float32) for _ in range(32)]
        targets = [H.action_to_target(a) for a in actions]
        ctrl, qpos = raw.bind("ctrl"), raw.bind("qpos")
        per_round = max(1, steps // rounds)
        env_time = raw_time = own_time = 0.0
        physics = env.backend.step
        no_physics = lambda nstep: np.zeros(n, dtype=bool)  # noqa: E731 (the state stays put; nothing diverges)
        for r in range(rounds + 1):  # round 0 warms both up and is not counted
            t0 = time.perf_counter()
            for k in range(per_round):
                ctrl[:, :H.NUM_HINGES] = targets[k % 32]
                raw.step(nstep=env_cfg.substeps)
                fallen = qpos[:, 2] < 0.5
                if fallen.any():
                    if backend == "warp":
                        raw.restart(fallen)
                    else:
                        raw.state[fallen] = start[fallen]
            t1 = time.perf_counter()
            for k in range(per_round):
                env.step(torch.from_numpy(actions[k % 32]))
            t2 = time.perf_counter()
            env.backend.step = no_physics
            for k in range(per_round):
                env.step(torch.from_numpy(actions[k % 32]))
            env.backend.step = physics
            t3 = time.perf_counter()
            if r:
                raw_time += t1 - t0
                env_time += t2 - t1
                own_time += t3 - t2
        counted = n * per_round * rounds
        env_rate, raw_rate = counted / env_time, counted / raw_time
        results.append({"envs": int(n), "env_steps_per_s": env_rate, "raw_steps_per_s": raw_rate,
                        "ratio": env_rate / raw_rate, "env_only_ms": 1e3 * own_time / (per_round * rounds),
                        "backend": backend, "threads": raw.nthread,
                        "diverged": env.diverged_total})
    return {"results": results}


if __name__ == "__main__":  # python -m lucid_cli.bench.sim
    import json
    import sys

    sizes = tuple(int(x) for x in sys.argv[1:]) or (16, 64, 256)
    print(json.dumps(bench_sim(sizes), indent=1))
