"""Record what the shipped LLC does on fixed observations, so a refactor that changes the
observation layout, the action mapping or the env's semantics fails a test (issue 14).

`rollout()` drives the demo profile's shipped controller (`llc.init_from`) for a few control
steps from fixed start states, the way `lucid checkpoint eval` builds its env, and returns the
observations, the actions and the PD targets. `tests/test_shipped_actions.py` compares it with
tests/fixtures/shipped_actions.json. After shipping a new controller on purpose, re-record:

    python tools/shipped_actions.py --write
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "tests" / "fixtures" / "shipped_actions.json"
STEPS = 5
os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")


def _tasks() -> list[dict]:
    """Two fixed single-object tasks (the box ahead, and behind to the left)."""
    out = []
    for i, (box, yaw) in enumerate((((2.0, 0.3), 0.0), ((-1.5, 1.5), 0.8))):
        out.append({
            "id": f"fixed_{i}", "room": "warehouse", "split": "id",
            "robot": {"init_pos": [0.0, 0.0, 0.0], "init_rot": [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]},
            "objects": {"a": {"shape": "box", "size": [0.3, 0.3, 0.3], "density": 100,
                              "init_pos": [box[0], box[1], 0.15], "goal_pos": [3.0, 2.0, 0.15]}},
            "move": ["a"],
            "plan": {"a": {"pre": [[box[0] * 0.8, box[1] * 0.8]], "post": [[3.0, 2.0]]}},
        })
    return out


def rollout(profile: str = "demo") -> dict:
    import torch

    from lucid_cli.config import load_config
    from lucid_cli.llc.skill_eval import frozen_actor
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    torch.set_num_threads(1)
    cfg = load_config(profile)
    llc = cfg["llc"]
    path = ROOT / llc["init_from"]
    env = LlcEnv(EnvConfig.from_config(cfg["sim"], num_envs=2, threads=1, latent_dim=int(llc["latent"]["dim"]),
                                       reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed",
                                       rsi_fraction=0.0), _tasks())
    actor = frozen_actor(path, cfg, "llc_carry", env)
    latent = torch.zeros(2, int(llc["latent"]["dim"]))
    latent[:, 0] = 1.0  # a fixed unit latent
    env.set_latent(latent)
    obs = env.get_observations()
    steps = []
    for _ in range(STEPS):
        action = actor.act(obs["policy"], obs["latent"])
        steps.append({"obs": obs["policy"].tolist(), "action": action.tolist()})
        obs, _, _, _ = env.step(action)
        steps[-1]["pd_target"] = env.backend.bind("ctrl")[:, :28].tolist()
    return {"checkpoint": str(llc["init_from"]), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(), "steps": steps}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"re-record {RECORD.relative_to(ROOT)}")
    args = ap.parse_args()
    out = rollout()
    if args.write:
        RECORD.write_text(json.dumps(out) + "\n")
        print(f"recorded {STEPS} steps of {out['checkpoint']} in {RECORD.relative_to(ROOT)}")
    else:
        print(json.dumps({k: v for k, v in out.items() if k != "steps"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
