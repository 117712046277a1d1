"""The baselines' handoff reset: teleport only the humanoid to a favourable pose for the next object.

The paper's baseline adapters "reset only the humanoid to a favorable pose at each handoff".
Here the favourable pose is the task's own approach point, the last `pre` waypoint of the now
active object (the A* planner keeps it clear of furniture), standing in the default pose,
facing the object, at rest; objects are left where they are. The guidance waypoint is set to
that approach point. Observations catch up at the next control step (the LLC acts once on the
pre-teleport observation), which is a 1/30 s lag at the moment of a scripted teleport.
"""

from __future__ import annotations

import numpy as np

from lucid_cli.sim import humanoid as H
from lucid_cli.sim import kinematics as K


class HandoffTeleport:
    """A macro env (lucid_cli/macro/env.py HumanoidMacroEnv) plus `reset_humanoid(env_ids)`."""

    def __init__(self, macro_env, tasks):
        self.macro_env = macro_env
        self.llc = macro_env.env  # the LlcEnv
        self.tasks = tasks

    def __getattr__(self, name):
        return getattr(self.macro_env, name)

    @staticmethod
    def supported(macro_env) -> bool:
        inner = getattr(macro_env, "env", None)
        return inner is not None and all(hasattr(inner, a) for a in ("place_humanoid", "state"))

    def pose_for(self, i: int) -> tuple[np.ndarray, int]:
        """(qpos (nq,), waypoint index) of the favourable pose for env i's active object."""
        task = self.tasks[i]
        st = self.llc.state()
        k = int(st["active"][i])
        name = task.move[min(k, len(task.move) - 1)]
        pre = task.plan.get(name, {}).get("pre") or []
        obj = np.asarray(task.objects[name].init_pos, float)  # objects not yet moved rest where they started
        obj = st["box_pos"][i, k] if k < st["box_pos"].shape[1] else obj
        stand = np.asarray(pre[-1], float) if pre else obj[:2] - 0.6 * _unit(obj[:2] - st["body_pos"][i, 0, :2])
        yaw = float(np.arctan2(obj[1] - stand[1], obj[0] - stand[0]))
        q = H.default_qpos()
        q[:2] = stand
        q[3:7] = K.yaw_quat(np.array(yaw))  # (w, x, y, z), facing the object
        return q, max(0, len(pre) - 1)

    def reset_humanoid(self, env_ids) -> None:
        ids = np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if len(ids) == 0:
            return
        poses = [self.pose_for(int(i)) for i in ids]
        self.llc.place_humanoid(ids, np.stack([q for q, _ in poses]), np.array([wp for _, wp in poses]))


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.array([1.0, 0.0])
