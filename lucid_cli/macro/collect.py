"""The macro-env contract and the collector that turns real macro steps into buffer rows.

Any batched macro env (the humanoid one in `lucid_cli.macro.env`, the synthetic chain in
`lucid_cli.macro.synthetic`) implements `MacroEnv`. Envs auto-reset: `MacroStep` carries both
the true next state (before the reset, for the buffer) and the state to act from next.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import torch

from lucid_cli.hlc.distribution import HLAction, offset_to_u
from lucid_cli.macro.reward import MacroLayout
from lucid_cli.state_copy import copy_state, load_state


@dataclass
class MacroStep:
    s_c_next: torch.Tensor  # (B, d_c) s^c_{t+1} before any auto-reset
    s_f_next: torch.Tensor  # (B, d_f)
    cont: torch.Tensor      # (B,) float, 0 where the transition ended in a failure (fall)
    done: torch.Tensor      # (B,) bool, the episode ended (failure, task success or time limit)
    success: torch.Tensor   # (B,) bool, the whole task was completed on this transition
    s_c: torch.Tensor       # (B, d_c) the state to act from next (reset where done)
    s_f: torch.Tensor       # (B, d_f)
    info: dict = field(default_factory=dict)  # per-env extras, e.g. "subtasks" done, "llc_steps"


class MacroEnv(Protocol):
    num_envs: int
    layout: MacroLayout
    n_skills: int
    offset_max: float
    macro_dt: float  # seconds of simulated time per macro step (K control steps)

    def reset(self) -> tuple[torch.Tensor, torch.Tensor, dict]: ...

    def step(self, skill: torch.Tensor, offset: torch.Tensor, gate: torch.Tensor) -> MacroStep: ...

    def oracle(self) -> torch.Tensor: ...  # (B,) psi's skill for the current states


def random_policy(n_skills: int, offset_max: float, oracle_mix: float, generator: torch.Generator) -> Callable:
    """pi_rand: uniform skill (the oracle's with probability `oracle_mix`), uniform offset, fair-coin gate."""

    def act(s_c: torch.Tensor, s_f: torch.Tensor, oracle: torch.Tensor) -> HLAction:
        b = s_c.shape[0]
        skill = torch.randint(0, n_skills, (b,), generator=generator)
        use_oracle = torch.rand(b, generator=generator) < oracle_mix
        skill = torch.where(use_oracle, oracle.long(), skill)
        offset = (torch.rand(b, 2, generator=generator) * 2 - 1) * offset_max
        gate = (torch.rand(b, generator=generator) < 0.5).float()
        return HLAction(skill, offset_to_u(offset, offset_max), offset, gate)

    return act


class Collector:
    """Steps a MacroEnv with a policy, tracks episode ids and returns, and emits buffer rows."""

    def __init__(self, env: MacroEnv, reward_fn, first_episode: int = 0, window: int = 100):
        self.env, self.reward_fn, self.window = env, reward_fn, window
        s_c, s_f, _ = env.reset()
        self.s_c, self.s_f = s_c, s_f
        n = env.num_envs
        self.next_episode = int(first_episode) + n
        self.episode = torch.arange(first_episode, first_episode + n, dtype=torch.long)
        self.t = torch.zeros(n, dtype=torch.long)
        self.ep_return = torch.zeros(n)
        self.finished: list[dict] = []  # the last `window` finished episodes

    def state_dict(self) -> dict:
        """Where each env is in its episode, and the finished-episode window (exact resume)."""
        return {**copy_state(self), "finished": [dict(f) for f in self.finished]}

    def load_state_dict(self, state: dict) -> None:
        load_state(self, {k: v for k, v in state.items() if k != "finished"})
        self.finished = [dict(f) for f in state["finished"]]

    def step(self, action: HLAction, oracle: torch.Tensor | None = None) -> tuple[dict, torch.Tensor, MacroStep]:
        """One macro step for every env: (buffer rows, reward (B,), the raw MacroStep).
        `oracle`: psi's labels of the current states, if the caller already has them."""
        oracle = self.env.oracle() if oracle is None else oracle
        action = HLAction(*(getattr(action, f).detach().cpu() for f in ("skill", "u", "offset", "gate")))
        s_c, s_f = self.s_c, self.s_f
        out = self.env.step(action.skill, action.offset, action.gate)
        r = self.reward_fn(s_c, s_f, action, out.s_c_next, out.s_f_next)
        rows = {
            "s_c": s_c, "s_f": s_f, "skill": action.skill, "offset": action.offset, "gate": action.gate,
            "s_c_next": out.s_c_next, "s_f_next": out.s_f_next, "cont": out.cont, "done": out.done.float(),
            "oracle": oracle, "episode": self.episode.clone(), "step": self.t.clone(),
        }
        self.ep_return += r
        self.t += 1
        done = out.done.bool()
        subtasks = out.info.get("subtasks")
        for i in torch.nonzero(done).flatten().tolist():
            self.finished.append({
                "return": float(self.ep_return[i]), "success": bool(out.success[i]), "failed": bool(out.cont[i] < 0.5),
                "length": int(self.t[i]), "subtasks": int(subtasks[i]) if subtasks is not None else None,
            })
            self.episode[i] = self.next_episode
            self.next_episode += 1
            self.t[i] = 0
            self.ep_return[i] = 0.0
        self.finished = self.finished[-self.window:]
        self.s_c, self.s_f = out.s_c, out.s_f
        return rows, r, out

    def collect(self, policy: Callable, steps: int) -> tuple[dict, dict]:
        """`steps` macro steps per env with `policy(s_c, s_f, oracle) -> HLAction`; rows concatenated."""
        chunks, rewards = [], []
        for _ in range(steps):
            oracle = self.env.oracle()
            action = policy(self.s_c, self.s_f, oracle)
            rows, r, _ = self.step(action, oracle)
            chunks.append(rows)
            rewards.append(r)
        rows = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
        return rows, {"reward_per_step": float(torch.stack(rewards).mean())}

    def episode_stats(self) -> dict:
        """Mean return, success and failure rate over the last `window` finished episodes."""
        if not self.finished:
            return {"episodes": 0}
        f = self.finished
        out = {
            "episodes": len(f),
            "return": sum(e["return"] for e in f) / len(f),
            "success": sum(e["success"] for e in f) / len(f),
            "fall_rate": sum(e["failed"] for e in f) / len(f),
            "length": sum(e["length"] for e in f) / len(f),
        }
        if f[0]["subtasks"] is not None:
            out["subtasks"] = sum(e["subtasks"] for e in f) / len(f)
        return out
