"""MuJoCo Warp backend: nsim worlds of one scene model on a GPU (or, slowly, on the CPU).

Same contract as `CpuBackend` (see backends.py), except for precision (float32 here, float64
there), speed, and the arrays the env computes on:

- `view(name)`, what the env binds, is `torch_view(name)`: a zero-copy torch tensor of the warp
  array (`wp.to_torch`) in mujoco.batch's layout, on the device that holds the data, so the env's
  per-step work runs there as torch (sim/env.py) and nothing is mirrored to the host.
- `bind(name)` gives (nsim, ...) numpy arrays in mujoco.batch's layout (xmat (n, nbody, 9),
  geom_aabb (n, ngeom, 6)). On the CPU device they are the warp buffers themselves (zero
  copy); on a GPU they are host mirrors, pushed before and pulled after every call (tests and
  tools; the env does not bind them, and on a GPU a bound mirror's push would overwrite what the
  env wrote through view(): writers go through the env, e.g. LlcEnv.place_humanoid). Model fields (`model_field`) are host mirrors on a GPU,
  pushed by `set_const`, which follows every write of them.
- Per step, the divergence and overflow flags come to the host in one (2, nsim) bool copy
  (`_health`): the overflow must raise, and the env's resets are drawn on the host.
- `step(nstep)` runs nstep full `mjw.step`s, then `mjw.step1` so that positions, velocities
  and position/velocity sensors describe the new state, as CpuBackend's step(stage=VEL)
  does. Acceleration-stage sensors read zero afterwards (step1 clears sensordata).
- Per-world model fields: mujoco_warp batches a Model field by giving it a leading nworld
  dimension (kernels read row `worldid % shape[0]`). The fields scene.py writes and the
  constants mj_setConst derives from them are batched at construction (a field batched
  later recompiles the kernels that read it).
- `set_const(ids)` runs MuJoCo's own mj_setConst on the host for each world in ids (on a
  scratch MjModel holding that world's values) and writes back the derived constants, so
  both backends derive the same constants; mujoco_warp's device `set_const` would redo every
  world with ~400 kernel launches per call.
- Collision filters (geom_contype / geom_conaffinity) are shared by all worlds in
  mujoco_warp (its candidate pairs are fixed by put_model). Per-world writes that only
  *disable* collisions are accepted and have no effect: scene.py parks disabled slots far
  apart, so their contacts never form either way. Enabling a collision the model disables
  is refused. bvh_aabb is accepted and unused (mujoco_warp's collision does not read it).
- Divergence: a world whose qpos/qvel/qacc is non-finite or beyond mjMAXVAL (the thresholds
  of MuJoCo's mjWARN_BADQPOS/QVEL/QACC) is reported and reset to the model defaults, as
  MuJoCo does on the CPU. Contact or constraint buffer overflow raises a LucidError (the
  physics of that step is wrong: dropped contacts), naming the size to raise.
- The step is captured once per nstep in a graph (wp.ScopedCapture; a CUDA graph on a GPU,
  warp's recorded launches on the CPU) and replayed; host syncs sit outside the capture.
  graph=False launches eagerly (same results).

The solver must be Newton (mujoco_warp refuses PGS); the scene model already uses Newton,
and both backends read the same MjModel, so their solver settings match.
"""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import torch

from lucid_cli.errors import LucidError
from lucid_cli.sim.backends import Backend

# per-world fields scene.py writes, and the constants mj_setConst derives from them
PER_WORLD_FIELDS = ("geom_size", "geom_rbound", "geom_aabb", "body_mass", "body_inertia",
                    "body_gravcomp")
SET_CONST_OUTPUTS = ("body_subtreemass", "body_invweight0", "dof_invweight0",
                     "tendon_invweight0", "actuator_acc0", "geom_rbound", "geom_aabb")
# per-world writes accepted although mujoco_warp shares them (see the module docstring)
_SHARED_FILTERS = ("geom_contype", "geom_conaffinity")
_UNUSED_FIELDS = ("bvh_aabb",)
# MjData fields the caller may write (the rest are outputs, bound read-only)
_STATE_FIELDS = ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "xfrc_applied", "mocap_pos",
                 "mocap_quat", "qacc_warmstart", "userdata")
_MAXVAL = 1e10  # mjMAXVAL: MuJoCo's bad-state threshold for qpos, qvel, qacc


def _import_warp():
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as exc:
        raise LucidError("sim.backend=warp needs MuJoCo Warp: install the extra with "
                         "pip install 'lucid-mujoco[warp]', or set sim.backend=cpu") from exc
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no line per kernel module
    return wp, mjw


def default_sizes(model: mujoco.MjModel) -> tuple[int, int]:
    """(nconmax, njmax) per world for a scene model: room for every free body resting on
    something with a few contacts each (box-box and box-plane make up to 4-8), pyramidal
    friction (2*(condim-1) rows per contact) and the joint limits."""
    n_free = int((model.jnt_type == mujoco.mjtJoint.mjJNT_FREE).sum())
    nconmax = 32 + 16 * n_free
    njmax = 4 * nconmax + int(model.jnt_limited.sum())
    return nconmax, -(-njmax // 32) * 32


class WarpBackend(Backend):
    """nsim worlds on mujoco_warp; device None = warp's default (a GPU if there is one).

    nconmax / njmax: contacts / constraint rows per world (default_sizes when None);
    graph: replay each step(nstep) from a captured graph (None = yes).
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, *, device: str | None = None,
                 nconmax: int | None = None, njmax: int | None = None,
                 graph: bool | None = None):
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        if model.opt.solver != mujoco.mjtSolver.mjSOL_NEWTON:
            raise LucidError("sim.backend=warp needs the Newton solver (MuJoCo Warp refuses "
                             "PGS); set <option solver=\"Newton\"/> in the scene model")
        self.model = model
        self.nsim = n = int(nsim)
        self.device = wp.get_device(device)
        self._cuda = self.device.is_cuda
        default_ncon, default_nj = default_sizes(model)
        self.nconmax = int(nconmax or default_ncon)
        self.njmax = int(njmax or default_nj)

        from mujoco_warp._src import types as mjw_types

        self._batchable = {f.name for f in dataclasses.fields(mjw_types.Model)
                           if getattr(f.type, "shape", ("",))[0] == "*"}
        batched = {f: n for f in PER_WORLD_FIELDS + SET_CONST_OUTPUTS if f in self._batchable}
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model, batch_sizes=batched)
            # overflow is checked (and explained) here instead of printed from the kernels
            self.m.opt.warn_overflow = 0
            self.d = mjw.make_data(model, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
        self._overflow_bits = int(mjw_types.OverflowType.NEFC | mjw_types.OverflowType.BROADPHASE
                                  | mjw_types.OverflowType.NARROWPHASE
                                  | mjw_types.OverflowType.NJMAX_NNZ)

        self._data_template = mujoco.MjData(model)
        self._views: dict[str, tuple[np.ndarray, object, object, bool]] = {}
        self._model_views: dict[str, tuple[np.ndarray, object, object]] = {}
        self._host_only: dict[str, np.ndarray] = {}
        self._scratch = copy.copy(model)          # mj_setConst per world runs on this
        self._scratch_data = mujoco.MjData(self._scratch)
        # warp replays graphs on the CPU too: measured bit-identical to eager launches and
        # about 13x faster there (the solver's Python loop of launches is what it saves)
        self._graph_enabled = True if graph is None else bool(graph)
        self._graphs: dict[int, object] = {}

    # ---------------------------------------------------------------- views
    def _native_view(self, arr):
        """(host numpy array in warp's layout, its host-side warp array on CUDA, else None)."""
        wp = self._wp
        if not self._cuda:
            return arr.numpy(), None     # shares the buffer on the CPU device
        host_wp = wp.empty(arr.shape, dtype=arr.dtype, device="cpu", pinned=True)
        wp.copy(host_wp, arr)
        wp.synchronize_device(self.device)
        return host_wp.numpy(), host_wp

    def _shaped(self, name: str, host: np.ndarray, template: np.ndarray,
                writable: bool) -> np.ndarray:
        """host in mujoco.batch's (nsim, ...) layout, as a view."""
        try:
            out = host.reshape((self.nsim,) + np.shape(template))
        except ValueError:
            out = None
        if out is None or not np.shares_memory(out, host):
            raise LucidError(f"warp backend: MuJoCo Warp's {name!r} has no per-world layout "
                             "matching MuJoCo's; bind another field")
        out.flags.writeable = writable
        return out

    def bind(self, name: str) -> np.ndarray:
        if name in self._views:
            return self._views[name][0]
        arr = getattr(self.d, name, None)
        template = getattr(self._data_template, name, None)
        if arr is None or not isinstance(template, np.ndarray) or arr.shape[0] != self.nsim:
            raise LucidError(f"warp backend: MjData field {name!r} is not available per "
                             "world in MuJoCo Warp; bind another field")
        writable = name in _STATE_FIELDS
        host, host_wp = self._native_view(arr)
        out = self._shaped(name, host, template, writable)
        self._views[name] = (out, arr, host_wp, writable)
        return out

    def model_field(self, name: str) -> np.ndarray:
        if name in self._model_views:
            return self._model_views[name][0]
        if name in self._host_only:
            return self._host_only[name]
        template = getattr(self.model, name, None)
        if not isinstance(template, np.ndarray):
            raise LucidError(f"warp backend: {name!r} is not an MjModel array field")
        if name in _SHARED_FILTERS or name in _UNUSED_FIELDS:
            out = np.broadcast_to(template, (self.nsim,) + template.shape).copy()
            self._host_only[name] = out
            return out
        if name not in self._batchable:
            raise LucidError(f"warp backend: MuJoCo Warp cannot give {name!r} per-world "
                             "values; keep it shared or use sim.backend=cpu")
        arr = getattr(self.m, name)
        if arr.shape[0] != self.nsim:
            arr = self._batch_field(name, arr)
        host, host_wp = self._native_view(arr)
        out = self._shaped(name, host, template, True)
        self._model_views[name] = (out, arr, host_wp)
        return out

    def _batch_field(self, name: str, arr):
        """Give a shared Model field one row per world (kernels reading it recompile)."""
        wp = self._wp
        rows = np.broadcast_to(arr.numpy(), (self.nsim,) + arr.numpy().shape[1:]).copy()
        new = wp.array(rows, dtype=arr.dtype, device=self.device)
        new._is_batched = True
        setattr(self.m, name, new)
        self._graphs.clear()
        return new

    def torch_view(self, name: str) -> torch.Tensor:
        """A torch tensor sharing memory with the warp array (on its device)."""
        wp = self._wp
        arr = getattr(self.d, name, None)
        template = getattr(self._data_template, name, None)
        if arr is None or not isinstance(template, np.ndarray):
            raise LucidError(f"warp backend: MjData field {name!r} is not available")
        return wp.to_torch(arr).view((self.nsim,) + np.shape(template))

    def view(self, name: str) -> torch.Tensor:
        """torch_view: the env reads and writes the device arrays themselves, no host mirror."""
        return self.torch_view(name)

    # ---------------------------------------------------------------- host <-> device (CUDA)
    def _push(self, model: bool = False) -> None:
        """Host mirrors to the device: the bound state fields, and with `model` the model fields
        (written only before set_const). An env on view()'s tensors binds no mirror: nothing to copy."""
        if not self._cuda:
            return
        wp = self._wp
        for _, arr, host_wp, writable in self._views.values():
            if writable:
                wp.copy(arr, host_wp)
        if model:
            for _, arr, host_wp in self._model_views.values():
                wp.copy(arr, host_wp)

    def _pull(self) -> None:
        if not self._cuda:
            return
        wp = self._wp
        for _, arr, host_wp, _w in self._views.values():
            wp.copy(host_wp, arr)
        wp.synchronize_device(self.device)

    # ---------------------------------------------------------------- Backend
    def set_const(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        self._check_filters(ids)
        # the per-world inputs mj_setConst reads, and the constants it writes back (the
        # geom bounds follow geom_size, as on the CPU backend)
        views = {f: v[0] for f, v in self._model_views.items()} | self._host_only
        inputs = [f for f in views if f in mujoco.MjModel._setconst_inputs]
        outputs = {f: self.model_field(f) for f in SET_CONST_OUTPUTS + _UNUSED_FIELDS
                   if (f in self._batchable or f in _UNUSED_FIELDS)
                   and np.size(getattr(self.model, f))}
        sm, sd = self._scratch, self._scratch_data
        for i in ids:
            for f in inputs:
                getattr(sm, f)[...] = views[f][i]
            mujoco.mj_setConst(sm, sd)
            for f, out in outputs.items():
                out[i] = getattr(sm, f)
        self._push(model=True)

    def _check_filters(self, ids: np.ndarray) -> None:
        for name in _SHARED_FILTERS:
            if name in self._host_only:
                extra = self._host_only[name][ids] & ~getattr(self.model, name)
                if extra.any():
                    raise LucidError(
                        f"warp backend: {name} enables a collision the scene model disables; "
                        "MuJoCo Warp shares collision filters across worlds: compile the "
                        "model with it enabled, or use sim.backend=cpu")

    def step(self, nstep: int) -> np.ndarray:
        nstep = int(nstep)
        self._push()
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self.device):
            if self._graph_enabled:
                graph = self._graphs.get(nstep)
                if graph is None:
                    self._advance(nstep)  # the first run loads every module eagerly
                    with wp.ScopedCapture(device=self.device) as cap:
                        self._advance(nstep)
                    graph = self._graphs[nstep] = cap.graph
                    # the capture replayed nothing: this call has advanced nstep so far
                else:
                    wp.capture_launch(graph)
            else:
                self._advance(nstep)
            bad, overflow = self._health()
            if overflow.any():
                raise LucidError(
                    f"warp backend: {int(overflow.sum())} worlds overflowed the contact or "
                    f"constraint buffers (nconmax={self.nconmax}, njmax={self.njmax} per "
                    "world); pass larger nconmax/njmax to WarpBackend")
            if bad.any():
                mjw.reset_data(self.m, self.d, reset=wp.array(bad, dtype=bool))
                mjw.step1(self.m, self.d)
        self._pull()
        return bad

    def _advance(self, nstep: int) -> None:
        for _ in range(nstep):
            self._mjw.step(self.m, self.d)
        self._mjw.step1(self.m, self.d)

    def _health(self) -> tuple[np.ndarray, np.ndarray]:
        """(diverged, overflowed) per world, in one device-to-host transfer."""
        wp = self._wp
        d = self.d
        if self._cuda:  # torch reads on its own stream: let warp's launches finish first
            wp.synchronize_device(self.device)

        def bad_rows(arr):
            t = wp.to_torch(arr)
            return ~(torch.isfinite(t) & (t.abs() < _MAXVAL)).all(dim=1)

        bad = bad_rows(d.qpos) | bad_rows(d.qvel) | bad_rows(d.qacc)
        over = (wp.to_torch(d.overflow) & self._overflow_bits) != 0
        both = torch.stack([bad, over]).cpu().numpy()
        return both[0].copy(), both[1].copy()

    def reset(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        mask = np.zeros(self.nsim, dtype=bool)
        mask[ids] = True
        self._push()
        wp = self._wp
        with wp.ScopedDevice(self.device):
            self._mjw.reset_data(self.m, self.d, reset=wp.array(mask, dtype=bool))
        self._pull()

    def forward(self, ids: np.ndarray | None = None) -> None:
        # mujoco_warp runs every world; the others recompute the values they already hold
        if ids is not None and len(ids) == 0:
            return
        self._push()
        with self._wp.ScopedDevice(self.device):
            self._mjw.step1(self.m, self.d)
        self._pull()
