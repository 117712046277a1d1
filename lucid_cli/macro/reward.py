"""The high-level reward r^H(s_t, a_t, s_{t+1}), computed from compact states only.

The same function scores real transitions (prefill, HLC collection, the MF baseline) and
imagined ones (world-model rollouts), as the paper requires ("the same task-progress definition
for real and imagined transitions").

- sparse: `subtask_bonus` per progress flag that rises (an object placed) + `task_bonus` when
  the task flag rises (every object placed);
- dense: sparse + `progress_weight` * (decrease of the humanoid-to-object distance + decrease of
  the object-to-goal distance), both in metres, counted only on transitions where no subtask
  flag changed (at a hand-off the distances switch to the next object and would jump).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from lucid_cli.config.choices import MACRO_REWARDS as REWARD_MODES


@dataclass(frozen=True)
class MacroLayout:
    """Names of the s^H dimensions and the ones the reward reads.

    `root_obj` / `obj_goal`: indices into s^c whose Euclidean norm is the distance (one index:
    its absolute value). `subtask_flags`: indices into s^f of the per-object placed flags;
    `task_flag`: index of the all-placed flag, or None to use "all subtask flags set".
    """

    cont_names: tuple[str, ...]
    flag_names: tuple[str, ...]
    subtask_flags: tuple[int, ...]
    task_flag: int | None = None
    root_obj: tuple[int, ...] = ()
    obj_goal: tuple[int, ...] = ()

    @property
    def d_c(self) -> int:
        return len(self.cont_names)

    @property
    def d_f(self) -> int:
        return len(self.flag_names)

    @property
    def sticky_flags(self) -> tuple[int, ...]:
        """Flags that stay set for the rest of an episode once set: placed, and all placed."""
        return tuple(self.subtask_flags) + (() if self.task_flag is None else (self.task_flag,))

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> "MacroLayout":
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class MacroReward:
    layout: MacroLayout
    mode: str = "sparse"  # the paper's main setting; dense adds shaped progress
    subtask_bonus: float = 1.0
    task_bonus: float = 1.0
    progress_weight: float = 0.1

    def __post_init__(self):
        if self.mode not in REWARD_MODES:
            from lucid_cli.errors import ConfigError

            raise ConfigError(f"macro.reward is {self.mode!r}; use one of {', '.join(REWARD_MODES)}")

    def _dist(self, s_c: torch.Tensor, idx: tuple[int, ...]) -> torch.Tensor:
        return s_c[..., list(idx)].norm(dim=-1)

    def _task(self, s_f: torch.Tensor) -> torch.Tensor:
        if self.layout.task_flag is not None:
            return s_f[..., self.layout.task_flag]
        return s_f[..., list(self.layout.subtask_flags)].prod(-1)

    def task_done(self, s_f: torch.Tensor) -> torch.Tensor:
        """(B,) bool: every subtask is complete; an episode ends there, so imagination stops too."""
        return self._task(s_f) > 0.5

    def terms(self, s_c, s_f, action, s_c_next, s_f_next) -> dict[str, torch.Tensor]:
        sub = list(self.layout.subtask_flags)
        rises = (s_f_next[..., sub] - s_f[..., sub]).clamp(min=0).sum(-1)
        out = {
            "subtask": self.subtask_bonus * rises,
            "task": self.task_bonus * (self._task(s_f_next) - self._task(s_f)).clamp(min=0),
        }
        if self.mode == "dense":
            same_phase = ((s_f_next[..., sub] - s_f[..., sub]).abs().sum(-1) < 0.5).to(s_c.dtype)
            prog = torch.zeros_like(rises)
            for idx in (self.layout.root_obj, self.layout.obj_goal):
                if idx:
                    prog = prog + self._dist(s_c, idx) - self._dist(s_c_next, idx)
            out["progress"] = self.progress_weight * same_phase * prog
        return out

    def __call__(self, s_c, s_f, action, s_c_next, s_f_next) -> torch.Tensor:
        return sum(self.terms(s_c, s_f, action, s_c_next, s_f_next).values())

    @classmethod
    def from_config(cls, layout: MacroLayout, macro: dict) -> "MacroReward":
        return cls(layout, macro["reward"], float(macro["subtask_bonus"]),
                   float(macro["task_bonus"]), float(macro["progress_weight"]))
