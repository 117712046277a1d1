"""The FSM baseline's handoff reset puts the humanoid at the next object's approach point."""

from types import SimpleNamespace

import numpy as np

from lucid_cli.evaluation.handoff import HandoffTeleport
from lucid_cli.sim.env import LlcEnv
from helpers import env_config

SCENE = {"id": "t0", "room": "warehouse", "split": "id",
         "robot": {"init_pos": [0.0, 0.0, 0.0], "init_rot": [1.0, 0.0, 0.0, 0.0]},
         "objects": {"a": {"shape": "box", "size": [0.3, 0.3, 0.3], "init_pos": [1.5, 0.5, 0.15], "goal_pos": [3.0, 2.0, 0.15]},
                     "b": {"shape": "box", "size": [0.4, 0.3, 0.2], "init_pos": [-2.0, 1.0, 0.1], "goal_pos": [0.0, 3.0, 0.1]}},
         "move": ["a", "b"],
         "plan": {"a": {"pre": [[0.7, 0.2], [1.0, 0.4]], "post": [[2.0, 1.0], [3.0, 2.0]]},
                  "b": {"pre": [[-0.5, 0.8], [-1.2, 1.0]], "post": [[0.0, 2.2]]}}}


def test_teleport_to_the_active_objects_approach_point_facing_it():
    llc = LlcEnv(env_config(num_envs=2, task_mode="fixed", rsi_fraction=0.0), [SCENE])
    task = SimpleNamespace(move=SCENE["move"], plan=SCENE["plan"],
                           objects={k: SimpleNamespace(init_pos=v["init_pos"]) for k, v in SCENE["objects"].items()})
    tele = HandoffTeleport(SimpleNamespace(env=llc, num_envs=2), [task, task])
    assert HandoffTeleport.supported(tele.macro_env)
    llc.task.active[1] = 1  # env 1 has handed off to object b
    before = llc.state()["body_pos"][0, 0].copy()
    tele.reset_humanoid(np.array([1]))
    qpos = llc.backend.bind("qpos")
    assert np.allclose(qpos[1, :2], [-1.2, 1.0]) and llc.task.wp_index[1] == 1
    yaw = np.arctan2(2 * (qpos[1, 3] * qpos[1, 6]), 1 - 2 * qpos[1, 6] ** 2)  # (w, x, y, z) about z
    assert np.isclose(yaw, np.arctan2(1.0 - 1.0, -2.0 + 1.2))  # facing b at (-2, 1)
    assert np.allclose(llc.backend.bind("qvel")[1, :34], 0.0)
    assert np.allclose(llc.state()["body_pos"][0, 0], before)  # env 0 untouched
    import torch

    llc.step(torch.zeros(2, llc.num_actions))  # the humanoid stands there after a control step
    assert np.linalg.norm(llc.state()["body_pos"][1, 0, :2] - [-1.2, 1.0]) < 0.1
