"""Offscreen frames of evaluation episodes, for the report's Fig. 2-style filmstrips.

MuJoCo renders env i of a batched LLC env (lucid_cli.sim.env.LlcEnv): a copy of the scene
model takes env i's per-env geometry (box and furniture sizes), its qpos and furniture mocap
poses, and a free camera follows the humanoid's root. Rendering needs an EGL context (headless
GPU or Mesa); where there is none, `FrameRenderer.open` returns None and no frames are made.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path

import numpy as np

WIDTH, HEIGHT = 256, 192
PER_ENV_FIELDS = ("geom_size", "geom_rbound", "geom_aabb")  # what write_geometry changes that drawing needs


class FrameRenderer:
    def __init__(self, llc_env, gl):
        import mujoco

        self.mj = mujoco
        self.env, self.gl = llc_env, gl
        self.model = copy.copy(llc_env.model)
        # unused slots are parked ~1 km away, which inflates the model extent and with it the
        # clip planes (znear = 0.01 extent): scale them to the room instead
        self.model.stat.extent = 10.0
        self.data = mujoco.MjData(self.model)
        self.scene = mujoco.MjvScene(self.model, maxgeom=2000)
        self.cam = mujoco.MjvCamera()
        self.cam.distance, self.cam.elevation, self.cam.azimuth = 4.0, -25.0, 135.0
        self.opt = mujoco.MjvOption()
        self.ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.ctx)
        self.rect = mujoco.MjrRect(0, 0, WIDTH, HEIGHT)

    @classmethod
    def open(cls, llc_env) -> "FrameRenderer | None":
        """A renderer for this env, or None when no offscreen GL context can be made."""
        try:
            os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
            from mujoco.egl import GLContext

            gl = GLContext(WIDTH, HEIGHT)
            gl.make_current()
            return cls(llc_env, gl)
        except Exception:  # no EGL / no display: frames are optional
            return None

    def render(self, i: int) -> np.ndarray:
        """(HEIGHT, WIDTH, 3) uint8 image of env i's current state."""
        mj, m, d = self.mj, self.model, self.data
        for name in PER_ENV_FIELDS:
            getattr(m, name)[:] = self.env.backend.model_field(name)[i]
        st = self.env.state()
        d.qpos[:] = st["qpos"][i]
        d.mocap_pos[self.env.layout.furn_mocap_ids] = st["furniture_pos"][i]
        mj.mj_forward(m, d)
        self.cam.lookat[:] = d.xpos[1]  # the humanoid's root body
        mj.mjv_updateScene(m, d, self.opt, None, self.cam, mj.mjtCatBit.mjCAT_ALL, self.scene)
        mj.mjr_render(self.rect, self.scene, self.ctx)
        rgb = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
        mj.mjr_readPixels(rgb, None, self.rect, self.ctx)
        return np.flipud(rgb).copy()

    def close(self) -> None:
        try:
            self.ctx.free()
            self.gl.free()
        except Exception:
            pass


def save_png(path: Path, rgb: np.ndarray) -> Path:
    import matplotlib.image as mpimg

    path.parent.mkdir(parents=True, exist_ok=True)
    mpimg.imsave(path, rgb, metadata={"Software": None})
    return path


class FilmstripRecorder:
    """Frames of the first episode of each room type in a run (one per macro step, the skill
    commanded from it), thinned to `per_episode` evenly spaced frames and saved as PNGs.

    `on_step(t, action, live)` is the runner's hook; `write()` returns the frames.json entries
    {room: [[png path relative to out_dir, skill, t_s], ...]}."""

    def __init__(self, env, tasks, per_episode: int, out_dir: Path, horizon_steps: int = 0):
        from lucid_cli.evaluation.runner import _llc_env

        inner = _llc_env(env) if per_episode > 0 else None
        self.renderer = FrameRenderer.open(inner) if inner is not None else None
        self.per_episode, self.out_dir, self.tasks = int(per_episode), Path(out_dir), tasks
        rooms: dict[str, int] = {}
        for i, t in enumerate(tasks):
            rooms.setdefault(getattr(t, "room", "scene"), i)
        self.envs = rooms if self.renderer is not None else {}
        self.frames: dict[str, list] = {room: [] for room in self.envs}
        self.pending: dict[str, tuple] = {}
        # rendering is the costly part (software EGL): about two candidates per kept frame over the horizon
        self.stride = max(1, int(horizon_steps) // max(1, 2 * self.per_episode))
        self.step = 0
        if self.renderer is not None:
            self._grab(None, np.ones(env.num_envs, bool), 0.0)

    @property
    def available(self) -> bool:
        return self.renderer is not None

    def _grab(self, action, live, t) -> None:
        for room, i in self.envs.items():
            if not live[i]:
                continue
            if action is not None and room in self.pending:  # the skill decided from the previous frame
                img, t_img = self.pending.pop(room)
                self.frames[room].append((img, int(action.skill[i]), round(t_img, 4)))
            if self.step % self.stride == 0:
                self.pending[room] = (self.renderer.render(i), t)
        self.step += 1

    def __call__(self, t, action, live) -> None:
        if self.renderer is not None:
            self._grab(action, live, t)

    def write(self) -> dict[str, list]:
        out = {}
        for room, frames in self.frames.items():
            if not frames:
                continue
            pick = np.unique(np.linspace(0, len(frames) - 1, min(self.per_episode, len(frames))).round().astype(int))
            task = self.tasks[self.envs[room]]
            out[room] = []
            for k in pick:
                img, skill, t = frames[k]
                rel = Path("frames") / getattr(task, "id", room) / f"{k:03d}.png"
                save_png(self.out_dir / rel, img)
                out[room].append([rel.as_posix(), skill, t])
        if self.renderer is not None:
            self.renderer.close()
        return out
