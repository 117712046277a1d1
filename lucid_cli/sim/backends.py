"""Physics backends: many simulations of one scene model behind one small interface.

`CpuBackend` runs `mujoco.batch.Batch` (MuJoCo >= 4) on a thread pool, closed loop: the env
writes controls into live numpy views of the state rows, steps, and reads live views of the
derived fields (torch tensors can wrap them without copies via torch.from_numpy). The batch
is persistent (one MjData per simulation) so that `step(stage=VEL)` leaves positions,
velocities and position-stage sensors current at the new state at no extra cost.

`make_backend("warp", ...)` is the MuJoCo Warp backend for GPUs (warp_backend.py); it needs
the `warp` extra (`pip install 'lucid-mujoco[warp]'`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import mujoco
import numpy as np
import torch

from lucid_cli.config.choices import BACKENDS
from lucid_cli.errors import LucidError

# warnings that mean the integration blew up (MuJoCo resets such a simulation itself)
_DIVERGENCE_WARNINGS = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                            mujoco.mjtWarning.mjWARN_BADQACC)]


class Backend(ABC):
    """nsim simulations of one MjModel whose fields may differ per simulation."""

    model: mujoco.MjModel
    nsim: int

    @abstractmethod
    def bind(self, name: str) -> np.ndarray:
        """Live (nsim, ...) array of an MjData field: state fields writable, outputs read-only."""

    @abstractmethod
    def model_field(self, name: str) -> np.ndarray:
        """Live, writable (nsim, ...) per-simulation values of an MjModel field."""

    @abstractmethod
    def set_const(self, ids: np.ndarray) -> None:
        """Recompute mass-derived constants (mj_setConst) of simulations ids."""

    @abstractmethod
    def step(self, nstep: int) -> np.ndarray:
        """Advance every simulation nstep physics steps; return (nsim,) bool: diverged."""

    @abstractmethod
    def reset(self, ids: np.ndarray) -> None:
        """Reset simulations ids to the model defaults (no forward pass)."""

    @abstractmethod
    def forward(self, ids: np.ndarray | None = None) -> None:
        """Recompute derived fields (positions, velocities, sensors) of simulations ids."""

    def get_state(self) -> np.ndarray | None:
        """(nsim, nstate) copy of every simulation's integration state for an exact resume, or None
        where a backend does not offer one (warp): a resume then starts from fresh resets."""
        return None

    def set_state(self, rows: np.ndarray) -> None:
        """Write get_state's rows back (then call forward)."""
        raise LucidError(f"the {type(self).__name__} physics backend cannot load a saved physics state; "
                         "resume with the backend that wrote the checkpoint")

    def torch_view(self, name: str) -> torch.Tensor:
        """A torch tensor sharing memory with bind(name) (CPU backends)."""
        return torch.from_numpy(self.bind(name))

    def view(self, name: str):
        """The env's live (nsim, ...) array of an MjData field, in bind's layout: bind's NumPy
        array here; a backend whose data lives on a device gives a torch tensor there, and the
        env then computes on torch tensors on that device (sim/env.py)."""
        return self.bind(name)


class CpuBackend(Backend):
    """mujoco.batch on nthread threads (0 = one per core); bit-identical at any thread count."""

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int = 0):
        from mujoco import batch as mjbatch

        self._mjbatch = mjbatch
        self.model = model
        self.nsim = int(nsim)
        self.batch = mjbatch.Batch(model, self.nsim, nthread=int(nthread), persistent=True)
        self.batch.reset()
        self._default_row = self.batch.state[0].copy()  # the model's default state

    def bind(self, name: str) -> np.ndarray:
        return self.batch.bind(name)

    def model_field(self, name: str) -> np.ndarray:
        return self.batch.expand(name)

    def set_const(self, ids: np.ndarray) -> None:
        if len(ids):
            self.batch.set_const(np.asarray(ids, dtype=np.int64))

    def _warn_count(self) -> np.ndarray:
        return self.batch.warning[:, _DIVERGENCE_WARNINGS, 1].sum(axis=1)

    def step(self, nstep: int) -> np.ndarray:
        failed = np.zeros(self.nsim, dtype=bool)
        try:
            self.batch.step(nstep=nstep, stage=mujoco.mjtStage.mjSTAGE_VEL)
        except self._mjbatch.SimulationError as err:  # mju_error in some sims: they kept their state
            failed[err.ids] = True
        # MuJoCo auto-resets a diverged simulation and bumps its warning counter; zero the
        # counters after each look so every new divergence shows as a count above 0
        failed |= self._warn_count() > 0
        self.batch.warning[...] = 0
        return failed

    def reset(self, ids: np.ndarray) -> None:
        # a copy into the state rows (time, qpos, qvel, warmstart, ctrl, mocap, ...): the
        # same as Batch.reset to the defaults without a call into the thread pool
        if len(ids):
            self.batch.state[ids] = self._default_row

    def get_state(self) -> np.ndarray:
        return self.batch.state.copy()

    def set_state(self, rows: np.ndarray) -> None:
        self.batch.state[...] = rows

    def forward(self, ids: np.ndarray | None = None) -> None:
        ids = None if ids is None else np.asarray(ids, dtype=np.int64)
        if ids is not None and len(ids) == 0:
            return
        self.batch.forward(ids, stage=mujoco.mjtStage.mjSTAGE_VEL)


def make_backend(kind: str, model: mujoco.MjModel, nsim: int, nthread: int = 0) -> Backend:
    """The backend named by sim.backend: 'cpu' (mujoco.batch) or 'warp' (MuJoCo Warp)."""
    if kind == "cpu":
        return CpuBackend(model, nsim, nthread)
    if kind == "warp":
        from lucid_cli.sim.warp_backend import WarpBackend  # a LucidError names a missing extra

        return WarpBackend(model, nsim)  # nthread: warp picks its own parallelism
    raise LucidError(f"sim.backend: unknown backend {kind!r}; use one of {', '.join(BACKENDS)}")
