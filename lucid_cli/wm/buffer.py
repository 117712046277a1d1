"""The replay buffer B of real macro transitions, shared by the world model and the HLC.

One row per macro transition (s_t, a_t, s_{t+1}):

| field      | shape   | dtype   | meaning                                                         |
|------------|---------|---------|-----------------------------------------------------------------|
| s_c        | (d_c,)  | float32 | continuous task variables at t                                  |
| s_f        | (d_f,)  | float32 | binary progress flags at t (0/1)                                |
| skill      | ()      | int64   | the chosen skill c_t                                            |
| offset     | (2,)    | float32 | guidance offset p^g (m, within +-guidance_offset_max)           |
| gate       | ()      | float32 | waypoint-advance gate (0/1)                                     |
| s_c_next   | (d_c,)  | float32 | s^c at t+1 (before any auto-reset)                              |
| s_f_next   | (d_f,)  | float32 | s^f at t+1                                                      |
| cont       | ()      | float32 | zeta_t: 0 when the transition ended in a failure (a fall)       |
| done       | ()      | float32 | the episode ended after this transition (failure, success, time)|
| oracle     | ()      | int64   | psi's skill label for s_t (behaviour-cloning target)            |
| episode    | ()      | int64   | episode id, unique within the buffer's source                   |
| step       | ()      | int64   | macro step index within the episode                             |

Refreshing appends the newest transitions and drops the oldest beyond `capacity` (FIFO).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from lucid_cli.errors import ArtifactError

FIELDS: dict[str, str] = {
    "s_c": "float32", "s_f": "float32", "skill": "int64", "offset": "float32", "gate": "float32",
    "s_c_next": "float32", "s_f_next": "float32", "cont": "float32", "done": "float32",
    "oracle": "int64", "episode": "int64", "step": "int64",
}
WM_FIELDS = ("s_c", "s_f", "skill", "offset", "gate", "s_c_next", "s_f_next", "cont")


class MacroBuffer:
    def __init__(self, d_c: int, d_f: int, capacity: int = 1_000_000):
        self.d_c, self.d_f, self.capacity = int(d_c), int(d_f), int(capacity)
        shapes = self._shapes()
        self.data: dict[str, np.ndarray] = {k: np.zeros((0, *shapes[k]), dtype=FIELDS[k]) for k in FIELDS}

    def _shapes(self) -> dict[str, tuple]:
        vec = {"s_c": (self.d_c,), "s_c_next": (self.d_c,), "s_f": (self.d_f,), "s_f_next": (self.d_f,), "offset": (2,)}
        return {k: vec.get(k, ()) for k in FIELDS}

    def __len__(self) -> int:
        return int(self.data["skill"].shape[0])

    def add(self, rows: dict) -> None:
        """Append a batch of transitions (numpy or torch, leading dim n), keeping the newest `capacity`."""
        shapes = self._shapes()
        n = None
        new = {}
        for k in FIELDS:
            if k not in rows:
                raise KeyError(f"MacroBuffer.add: missing field {k!r}")
            v = rows[k].detach().cpu().numpy() if isinstance(rows[k], torch.Tensor) else np.asarray(rows[k])
            v = v.astype(FIELDS[k]).reshape(-1, *shapes[k])
            if n is None:
                n = v.shape[0]
            elif v.shape[0] != n:
                raise ValueError(f"MacroBuffer.add: field {k!r} has {v.shape[0]} rows, expected {n}")
            new[k] = v
        for k in FIELDS:
            self.data[k] = np.concatenate([self.data[k], new[k]])[-self.capacity:]

    def subset(self, idx: np.ndarray) -> "MacroBuffer":
        out = MacroBuffer(self.d_c, self.d_f, self.capacity)
        out.data = {k: v[idx] for k, v in self.data.items()}
        return out

    def split_by_episode(self, holdout: float, seed: int) -> tuple["MacroBuffer", "MacroBuffer"]:
        """(train, held-out): whole episodes go to one side so open-loop sequences stay intact."""
        eps = np.unique(self.data["episode"])
        rng = np.random.default_rng(seed)
        n_hold = 0 if len(eps) < 2 or holdout <= 0 else int(np.clip(round(holdout * len(eps)), 1, len(eps) - 1))
        held = set(rng.choice(eps, size=n_hold, replace=False).tolist()) if n_hold else set()
        mask = np.isin(self.data["episode"], list(held))
        return self.subset(np.flatnonzero(~mask)), self.subset(np.flatnonzero(mask))

    def sample(self, n: int, generator: np.random.Generator, device="cpu", fields=None) -> dict[str, torch.Tensor]:
        if len(self) == 0:
            raise ValueError("MacroBuffer.sample: the buffer is empty")
        idx = generator.integers(0, len(self), size=n)
        return self.tensors(idx, device, fields)

    def tensors(self, idx=None, device="cpu", fields=None) -> dict[str, torch.Tensor]:
        keys = fields or FIELDS
        return {k: torch.as_tensor(self.data[k] if idx is None else self.data[k][idx], device=device) for k in keys}

    def save(self, path) -> None:
        np.savez_compressed(path, d_c=self.d_c, d_f=self.d_f, capacity=self.capacity, **self.data)

    @classmethod
    def load(cls, path, capacity: int | None = None) -> "MacroBuffer":
        path = Path(path)
        if not path.exists():
            raise ArtifactError(f"replay buffer {path} is missing; rerun `lucid run --stage prefill`")
        with np.load(path) as z:
            missing = [k for k in FIELDS if k not in z]
            if missing:
                raise ArtifactError(f"replay buffer {path} lacks fields {missing}; rerun `lucid run --stage prefill`")
            buf = cls(int(z["d_c"]), int(z["d_f"]), int(capacity or z["capacity"]))
            buf.data = {k: z[k].astype(FIELDS[k]) for k in FIELDS}
        for k in FIELDS:
            buf.data[k] = buf.data[k][-buf.capacity:]
        return buf

    def sequences(self, horizon: int) -> np.ndarray:
        """Row indices (n, horizon) of runs of `horizon` consecutive steps within one episode."""
        ep, st = self.data["episode"], self.data["step"]
        order = np.lexsort((st, ep))
        ep_o, st_o = ep[order], st[order]
        n = len(order) - horizon + 1
        if n <= 0:
            return np.zeros((0, horizon), dtype=np.int64)
        last = np.arange(n) + horizon - 1
        s = np.flatnonzero((ep_o[:n] == ep_o[last]) & (st_o[last] - st_o[:n] == horizon - 1))
        return order[s[:, None] + np.arange(horizon)[None, :]]

