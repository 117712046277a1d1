"""The knobs whose value is one of a fixed set, and the sets.

One home for each set: the config check refuses any other value at load, before a stage runs,
and the code that branches on the value imports the same tuple. Light on purpose (no numpy,
no torch): `lucid status` loads the config too.
"""

from __future__ import annotations

SKILLS = ("locomotion", "fetch", "transport", "release", "transit")  # the structured latent's anchor order
BACKENDS = ("cpu", "warp")                  # sim/backends.make_backend
INTEGRATORS = ("implicitfast", "implicit", "rk4", "euler")  # MuJoCo's mjINT_* (sim/scene.py)
TASK_MODES = ("random", "fixed")            # sim/env.py: a task drawn per reset, or env i keeps task i
LATENT_KINDS = ("structured", "unstructured")  # llc/latent.py: paper Eq. 3, or ASE's hypersphere
INIT_ACTIONS = ("default_pose", "zero")     # llc/train.py: a fresh actor's mean action
LR_SCHEDULES = ("fixed", "adaptive")        # llc/amp_ppo.py: constant (ASE) or rsl-rl's KL rule
MACRO_REWARDS = ("sparse", "dense")         # macro/reward.py
HLC_ALGOS = ("wm", "mf")                    # hlc/train.py: LUCID, or the model-free baseline
BC_HEADS = ("skill", "all")                 # hlc/actor_critic.py bc_loss: the heads the oracle warm start clones
MF_BUDGETS = ("own", "lucid")               # macro/stages.py: the mf baseline's iteration budget
METHODS = ("lucid", "fsm", "oracle")        # evaluation/runner.py
SPLITS = ("id", "ood", "ext")               # sim/tasks.py
ROOMS = ("warehouse", "kitchen", "bedroom", "living_room")  # sim/layouts.py

# dotted knob -> allowed values; a list knob's every element must be allowed
CHOICES: dict[str, tuple[str, ...]] = {
    "sim.backend": BACKENDS,
    "sim.integrator": INTEGRATORS,
    "sim.task_mode": TASK_MODES,
    "tasks.rooms": ROOMS,
    "llc.latent.kind": LATENT_KINDS,
    "llc.policy.init_action": INIT_ACTIONS,
    "llc.ppo.schedule": LR_SCHEDULES,
    "llc.carry.rsi_skills": SKILLS,
    "llc.rearrange.rsi_skills": SKILLS,
    "llc.chain.rsi_skills": SKILLS,
    "macro.reward": MACRO_REWARDS,
    "hlc.algo": HLC_ALGOS,
    "hlc.bc_heads": BC_HEADS,
    "hlc.mf_budget": MF_BUDGETS,
    "evaluate.methods": METHODS,
    "evaluate.splits": SPLITS,
}
