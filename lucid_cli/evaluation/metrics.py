"""SR_k, APE and completion Time (the paper's metrics; reference/tasks.md) from episode records.

Per seed: SR_k = percent of episodes (with at least k objects) whose first k objects all end
within the threshold of their goals; APE = final object-to-goal distance averaged over the
episode's task objects, then over episodes; Time = mean simulated completion time (seconds) over
successful episodes (every object placed), NaN when a seed has none. Across seeds: mean and
sample standard deviation (ddof = 1; NaN with one seed), over the seeds where the value exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import numpy as np

from lucid_cli.errors import LucidError

THRESHOLD = 0.2  # m, placement success radius (paper)


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluated episode; per-object entries follow the task's move order."""

    task_id: str
    seed: int
    final_error: tuple[float, ...]          # m, object-to-goal distance at the episode's end
    place_time: tuple[float | None, ...]    # s, simulated time the object was placed, None if never
    length: float                           # s, simulated episode length
    success: tuple[bool, ...]               # object ended within the threshold of its goal

    def __post_init__(self):
        n = len(self.final_error)
        if n == 0 or len(self.place_time) != n or len(self.success) != n:
            raise LucidError(f"episode of task {self.task_id} (seed {self.seed}): final_error, place_time and "
                             f"success need one entry per object, got {n}, {len(self.place_time)}, {len(self.success)}")

    @classmethod
    def from_errors(cls, task_id: str, seed: int, final_error: Sequence[float], place_time: Sequence[float | None],
                    length: float, threshold: float = THRESHOLD) -> "EpisodeRecord":
        """Success flags from the final errors and the threshold."""
        errs = tuple(float(e) for e in final_error)
        return cls(task_id, int(seed), errs, tuple(None if t is None else float(t) for t in place_time), float(length),
                   tuple(e <= threshold for e in errs))

    @property
    def n_objects(self) -> int:
        return len(self.final_error)

    @property
    def completed(self) -> bool:
        return all(self.success)

    @property
    def completion_time(self) -> float:
        """When the last object was placed (the episode length if no placement time was kept)."""
        times = [t for t in self.place_time if t is not None]
        return max(times) if times else self.length


def success_rate(records: Iterable[EpisodeRecord], k: int) -> float:
    """SR_k in percent over the episodes that hold at least k objects (NaN if none do)."""
    eligible = [r for r in records if r.n_objects >= k]
    if not eligible:
        return math.nan
    return 100.0 * sum(all(r.success[:k]) for r in eligible) / len(eligible)


def ape(records: Iterable[EpisodeRecord]) -> float:
    """Mean over episodes of the episode's mean final object-to-goal distance (m)."""
    per = [float(np.mean(r.final_error)) for r in records]
    return float(np.mean(per)) if per else math.nan


def completion_time(records: Iterable[EpisodeRecord]) -> float:
    """Mean completion time (s) over the episodes in which every object was placed."""
    done = [r.completion_time for r in records if r.completed]
    return float(np.mean(done)) if done else math.nan


@dataclass(frozen=True)
class MeanStd:
    mean: float
    std: float      # sample std over seeds (ddof 1); NaN with fewer than two
    n: int          # seeds that had a value

    def as_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std, "n": self.n}

    def __str__(self) -> str:
        return f"{self.mean:.2f} +- {self.std:.2f}" if self.n > 1 else f"{self.mean:.2f}"


def mean_std(values: Iterable[float]) -> MeanStd:
    v = [float(x) for x in values if not math.isnan(float(x))]
    if not v:
        return MeanStd(math.nan, math.nan, 0)
    return MeanStd(float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else math.nan, len(v))


def per_seed(records: Iterable[EpisodeRecord], metric: Callable[[list[EpisodeRecord]], float]) -> dict[int, float]:
    by: dict[int, list[EpisodeRecord]] = {}
    for r in records:
        by.setdefault(r.seed, []).append(r)
    return {s: metric(rs) for s, rs in sorted(by.items())}


def summarize(records: Sequence[EpisodeRecord], max_k: int | None = None) -> dict[str, MeanStd]:
    """{"SR_1", ..., "SR_<max_k>", "APE", "Time"} as mean +- sample std over seeds.
    max_k defaults to the longest chain among the records."""
    records = list(records)
    if not records:
        raise LucidError("no episode records to summarize")
    max_k = max_k or max(r.n_objects for r in records)
    out = {f"SR_{k}": mean_std(per_seed(records, lambda rs, k=k: success_rate(rs, k)).values()) for k in range(1, max_k + 1)}
    out["APE"] = mean_std(per_seed(records, ape).values())
    out["Time"] = mean_std(per_seed(records, completion_time).values())
    return out
