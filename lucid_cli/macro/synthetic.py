"""A small synthetic macro MDP with known dynamics and a known optimal policy.

Used to test that world-model + imagination training (and the MF baseline) really learn,
independently of the humanoid, and to benchmark the HLC learner without a simulator.

Two objects are moved in order, each starting 1 or 2 m from the humanoid and from its goal. s^c = (root-object distance, object-goal distance, lift height),
metres; s^f = (held, placed_0, placed_1). Skills act like their humanoid counterparts:

    locomotion  not held: root-object distance -1 m (floored at 0); held: drops the object
    fetch       within 0.3 m of the object, not held: held, lifted 0.3 m
    transport   held: object-goal distance -1 m with the gate open, -0.5 m with it closed
    release     held within 0.3 m of the goal: placed; the next object becomes active (new
                distances). Held elsewhere: the object drops where it is
    transit     nothing

Nothing here fails (continuation is always 1; the world-model tests cover that head). The
guidance offset has no effect. The optimal policy is the oracle below with the gate open:
8 to 12 macro steps for both objects, within the 16-step limit; a uniformly random policy
almost never completes both.
"""

from __future__ import annotations

import torch

from lucid_cli.macro.collect import MacroStep
from lucid_cli.macro.reward import MacroLayout
from lucid_cli.state_copy import copy_state, load_state

CHAIN_LAYOUT = MacroLayout(
    cont_names=("root_obj_dist", "obj_goal_dist", "lift"),
    flag_names=("held", "placed_0", "placed_1"),
    subtask_flags=(1, 2),
    task_flag=None,
    root_obj=(0,),
    obj_goal=(1,),
)
NEAR = 0.3


class ChainMacroEnv:
    layout = CHAIN_LAYOUT
    n_skills = 5
    offset_max = 0.5
    macro_dt = 20 / 30  # K = 20 control steps at 30 Hz, for timelines only

    def __init__(self, num_envs: int, max_steps: int = 16, seed: int = 0):
        self.num_envs, self.max_steps = int(num_envs), int(max_steps)
        self.g = torch.Generator().manual_seed(int(seed))
        self.s_c = torch.zeros(self.num_envs, 3)
        self.s_f = torch.zeros(self.num_envs, 3)
        self.t = torch.zeros(self.num_envs, dtype=torch.long)

    def state_dict(self) -> dict:
        return copy_state(self)

    def load_state_dict(self, state: dict) -> None:
        load_state(self, state)

    def _new_object(self, n: int) -> torch.Tensor:
        d = torch.empty(n, 2)
        # distances of 1 or 2 m: every reachable value sits on a 0.5 m grid, clear of the 0.3 m thresholds
        d[:, 0] = 1.0 + torch.randint(0, 2, (n,), generator=self.g)
        d[:, 1] = 1.0 + torch.randint(0, 2, (n,), generator=self.g)
        return d

    def _reset_ids(self, ids: torch.Tensor) -> None:
        n = len(ids)
        if n == 0:
            return
        self.s_c[ids, :2] = self._new_object(n)
        self.s_c[ids, 2] = 0.0
        self.s_f[ids] = 0.0
        self.t[ids] = 0

    def reset(self):
        self._reset_ids(torch.arange(self.num_envs))
        return self.s_c.clone(), self.s_f.clone(), {}

    def oracle(self) -> torch.Tensor:
        held = self.s_f[:, 0] > 0.5
        skill = torch.zeros(self.num_envs, dtype=torch.long)  # locomotion
        skill[~held & (self.s_c[:, 0] < NEAR)] = 1  # fetch
        skill[held] = 2  # transport
        skill[held & (self.s_c[:, 1] < NEAR)] = 3  # release
        return skill

    def step(self, skill: torch.Tensor, offset: torch.Tensor, gate: torch.Tensor) -> MacroStep:
        c, f = self.s_c.clone(), self.s_f.clone()
        held = f[:, 0] > 0.5
        near = c[:, 0] < NEAR
        at_goal = c[:, 1] < NEAR
        fall = torch.zeros(self.num_envs, dtype=torch.bool)

        loco = skill == 0
        c[loco & ~held, 0] = (c[loco & ~held, 0] - 1.0).clamp(min=0)
        drop = loco & held
        f[drop, 0] = 0.0
        c[drop, 2] = 0.0

        grab = (skill == 1) & ~held & near
        f[grab, 0] = 1.0
        c[grab, 2] = 0.3

        carry = (skill == 2) & held
        step_len = torch.where(gate > 0.5, 1.0, 0.5)
        c[carry, 1] = (c[carry, 1] - step_len[carry]).clamp(min=0)

        rel = skill == 3
        place = rel & held & at_goal
        drop = rel & held & ~at_goal
        first = place & (f[:, 1] < 0.5)
        second = place & (f[:, 1] > 0.5)
        f[first, 1] = 1.0
        f[second, 2] = 1.0
        f[place, 0] = 0.0
        c[place, 2] = 0.0
        if first.any():
            c[first, :2] = self._new_object(int(first.sum()))
        c[drop, 2] = 0.0
        f[drop, 0] = 0.0

        self.t += 1
        success = f[:, 2] > 0.5
        done = fall | success | (self.t >= self.max_steps)
        s_c_next, s_f_next = c.clone(), f.clone()
        self.s_c, self.s_f = c, f
        self._reset_ids(torch.nonzero(done).flatten())
        subtasks = (s_f_next[:, 1] + s_f_next[:, 2]).long()
        return MacroStep(s_c_next, s_f_next, (~fall).float(), done, success, self.s_c.clone(), self.s_f.clone(), {"subtasks": subtasks})
