"""Rollouts as rerun `.rrd` recordings, and `lucid view` to open them.

rerun has no MJCF loader, so the model's geoms are logged once, as static shapes under their
body's entity (`world/bodies/<body>/<geom>`), and each body gets one Transform3D per frame.
Boxes, furniture, goals, waypoints and the active skill are logged beside them. Quaternions
come in as MuJoCo's (w, x, y, z) and go to rerun as (x, y, z, w).

Entity tree:
  world/bodies/<body>            per-frame Transform3D; geoms below it are static
  world/bodies/<root>/skill      a labelled point above the root, coloured by skill
  world/boxes/<name>             per-frame Transform3D + static Boxes3D
  world/furniture/<name>         static Boxes3D
  world/goals/<name>             static wireframe Boxes3D
  world/plan/<name>/{pre,post}   static waypoint polylines
  world/waypoint                 the active guidance waypoint (when given)
  skill                          TextDocument with the active skill (when given)
  skill_log                      TextLog: one coloured line per skill change
  plots/<name>                   Scalars per frame (task progress: distances, heights)

Each file carries a default blueprint (`blueprint()`): the 3-D scene beside the active skill,
the skill log and the plots, so `lucid view` opens on that layout, not rerun's guess.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Mapping, Sequence

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from lucid_cli.errors import LucidError

TIMELINE = "sim_time"
# the paper's Fig. 2 colours: locomotion blue, fetch yellow, transport green, release red, transit purple
SKILL_COLORS = {"locomotion": (60, 110, 230), "fetch": (235, 200, 40), "transport": (50, 170, 80),
                "release": (220, 60, 50), "transit": (140, 70, 190)}
BOX_COLOR, FURNITURE_COLOR, GOAL_COLOR = (200, 140, 60), (150, 130, 110), (40, 200, 90)


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) -> rerun (x, y, z, w), along the last axis."""
    q = np.asarray(q, dtype=np.float32)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def _rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q_wxyz, dtype=float))
    return m.reshape(3, 3) @ v


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int, prefix: str) -> str:
    n = mujoco.mj_id2name(model, obj, i)
    return n if n else f"{prefix}{i}"


def _geom_archetype(model: mujoco.MjModel, g: int, room_half: float):
    """The rerun shape of geom g in its body's frame, or None for types we do not draw."""
    t = model.geom_type[g]
    size, pos, quat = model.geom_size[g], model.geom_pos[g].copy(), model.geom_quat[g]
    rgba = np.clip(model.geom_rgba[g], 0, 1)
    color = [tuple(int(round(255 * c)) for c in rgba)]
    q = [wxyz_to_xyzw(quat)]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_PLANE:
        hx, hy = (size[0] or room_half), (size[1] or room_half)  # 0 = infinite: draw the room
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.001]], centers=[pos - (0, 0, 0.001)], quaternions=q,
                          colors=[(90, 90, 95, 255)], fill_mode="Solid")
    if t == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], quaternions=q, colors=color, fill_mode="Solid")
    if t == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size[:3]], centers=[pos], quaternions=q, colors=color, fill_mode="Solid")
    if t == G.mjGEOM_CAPSULE:
        # MuJoCo: centred, half-length size[1] along local z; rerun: from its origin along +z
        base = pos + _rotate(quat, np.array([0.0, 0.0, -size[1]]))
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[base], quaternions=q, colors=color)
    if t == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=q, colors=color, fill_mode="Solid")
    if t == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size[:3]], centers=[pos], quaternions=q, colors=color, fill_mode="Solid")
    return None  # meshes, height fields, SDFs: not drawn


def blueprint(plots: bool) -> rrb.Blueprint:
    """The recordings' default layout: the scene, and beside it the active skill, the skill log
    and (when the recording has them) the plots on the sim-time axis."""
    side = [rrb.TextDocumentView(origin="skill", name="active skill"),
            rrb.TextLogView(origin="skill_log", name="skills over time")]
    if plots:
        side.append(rrb.TimeSeriesView(origin="plots", name="task progress"))
    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial3DView(origin="world", name="scene"), rrb.Vertical(*side),
                                        column_shares=[3, 2]), collapse_panels=True)


def record_rollout(
    path: str | Path,
    model: mujoco.MjModel,
    xpos: np.ndarray,
    xquat: np.ndarray,
    *,
    dt: float = 1.0 / 30.0,
    body_ids: Sequence[int] | None = None,
    box_poses: np.ndarray | None = None,
    box_sizes: np.ndarray | None = None,
    box_names: Sequence[str] | None = None,
    furniture: Sequence[tuple[Sequence[float], Sequence[float], Sequence[float]]] = (),
    furniture_names: Sequence[str] | None = None,
    goals: Mapping[str, tuple[Sequence[float], Sequence[float], Sequence[float]]] | None = None,
    plans: Mapping[str, Mapping[str, Sequence[Sequence[float]]]] | None = None,
    waypoints: np.ndarray | None = None,
    skills: Sequence[str | None] | None = None,
    scalars: Mapping[str, Sequence[float]] | None = None,
    app_id: str = "lucid",
    room_half: float = 6.0,
) -> Path:
    """Write a rerun recording of a rollout to `path` (.rrd) and return the path.

    xpos (T, B, 3) and xquat (T, B, 4, (w, x, y, z)) are the world poses of `body_ids`
    (default: every body of `model`, B = model.nbody) per frame, as in MjData.xpos/xquat; frame
    t is logged at t * dt seconds. The geoms of those bodies are drawn (world-body geoms such as
    the floor are drawn static). Optional:
      box_poses (T, M, 7): position + (w, x, y, z) of M boxes not drawn from the model, with
        box_sizes (M, 3) full side lengths;
      furniture: static (size (3) full sides, pos (3), quat (w, x, y, z)) triples;
      goals: name -> (size, pos, quat (w, x, y, z)) of each box's target, drawn as wireframes;
      plans: name -> {"pre": [[x, y], ...], "post": [...]} waypoint polylines;
      waypoints (T, 2 or 3): the active guidance waypoint per frame;
      skills (T,): the active skill's name per frame (None = unchanged);
      scalars: name -> (T,) values plotted under plots/<name>.
    """
    xpos, xquat = np.asarray(xpos, dtype=np.float32), np.asarray(xquat, dtype=np.float32)
    body_ids = list(range(model.nbody)) if body_ids is None else [int(b) for b in body_ids]
    if xpos.ndim != 3 or xpos.shape[1:] != (len(body_ids), 3) or xquat.shape != xpos.shape[:2] + (4,):
        raise LucidError(f"record_rollout: xpos must be (T, {len(body_ids)}, 3) and xquat (T, {len(body_ids)}, 4), "
                         f"got {xpos.shape} and {xquat.shape}")
    T = xpos.shape[0]
    times = np.arange(T, dtype=np.float64) * dt
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    rec = rr.RecordingStream(app_id)
    for name, values in (scalars or {}).items():
        if len(values) != T:
            raise LucidError(f"record_rollout: scalars[{name!r}] needs one value per frame ({T}), got {len(values)}")
    rec.save(path, default_blueprint=blueprint(bool(scalars)))  # file sink first: nothing logged is lost, no viewer needed
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    time_col = [rr.TimeColumn(TIMELINE, duration=times)]

    drawn = set(body_ids) | {0}
    names = {b: _name(model, mujoco.mjtObj.mjOBJ_BODY, b, "body") for b in drawn}
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b not in drawn:
            continue
        shape = _geom_archetype(model, g, room_half)
        if shape is not None:
            rec.log(f"world/bodies/{names[b]}/{_name(model, mujoco.mjtObj.mjOBJ_GEOM, g, 'geom')}", shape, static=True)
    for k, b in enumerate(body_ids):
        if b == 0:
            continue  # the world body does not move
        rec.send_columns(f"world/bodies/{names[b]}", indexes=time_col,
                         columns=rr.Transform3D.columns(translation=xpos[:, k], quaternion=wxyz_to_xyzw(xquat[:, k])))

    if box_poses is not None:
        box_poses = np.asarray(box_poses, dtype=np.float32)
        sizes = np.asarray(box_sizes, dtype=np.float32)
        if box_poses.ndim != 3 or box_poses.shape[0] != T or box_poses.shape[2] != 7 or sizes.shape != (box_poses.shape[1], 3):
            raise LucidError(f"record_rollout: box_poses must be (T={T}, M, 7) with box_sizes (M, 3), got {box_poses.shape} and {sizes.shape}")
        bnames = list(box_names) if box_names is not None else [f"box_{i}" for i in range(box_poses.shape[1])]
        for i, n in enumerate(bnames):
            rec.log(f"world/boxes/{n}", rr.Boxes3D(half_sizes=[sizes[i] / 2], colors=[BOX_COLOR], fill_mode="Solid", labels=[n]), static=True)
            rec.send_columns(f"world/boxes/{n}", indexes=time_col,
                             columns=rr.Transform3D.columns(translation=box_poses[:, i, :3], quaternion=wxyz_to_xyzw(box_poses[:, i, 3:])))

    fnames = list(furniture_names) if furniture_names is not None else [f"furniture_{j}" for j in range(len(furniture))]
    for n, (size, pos, quat) in zip(fnames, furniture):
        rec.log(f"world/furniture/{n}", rr.Boxes3D(half_sizes=[np.asarray(size) / 2], centers=[pos], quaternions=[wxyz_to_xyzw(quat)],
                                                   colors=[FURNITURE_COLOR], fill_mode="Solid", labels=[n]), static=True)
    for n, (size, pos, quat) in (goals or {}).items():
        rec.log(f"world/goals/{n}", rr.Boxes3D(half_sizes=[np.asarray(size) / 2], centers=[pos], quaternions=[wxyz_to_xyzw(quat)],
                                               colors=[GOAL_COLOR], fill_mode="MajorWireframe"), static=True)
    for n, legs in (plans or {}).items():
        for leg, color in (("pre", (120, 160, 255)), ("post", (255, 170, 60))):
            pts = np.asarray(legs.get(leg, []), dtype=np.float32).reshape(-1, 2)
            if len(pts):
                strip = np.concatenate([pts, np.full((len(pts), 1), 0.02, np.float32)], axis=1)
                rec.log(f"world/plan/{n}/{leg}", rr.LineStrips3D([strip], colors=[color], radii=[0.015]), static=True)
                rec.log(f"world/plan/{n}/{leg}/points", rr.Points3D(strip, colors=[color], radii=[0.04]), static=True)

    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=np.float32)
        if wp.shape[0] != T or wp.shape[1] not in (2, 3):
            raise LucidError(f"record_rollout: waypoints must be (T={T}, 2 or 3), got {wp.shape}")
        if wp.shape[1] == 2:
            wp = np.concatenate([wp, np.full((T, 1), 0.05, np.float32)], axis=1)
        rec.send_columns("world/waypoint", indexes=time_col,
                         columns=rr.Points3D.columns(positions=wp, radii=np.full(T, 0.08, np.float32)))

    if skills is not None:
        if len(skills) != T:
            raise LucidError(f"record_rollout: skills needs one entry per frame ({T}), got {len(skills)}")
        root = next((names[b] for b in body_ids if b != 0), None)
        last = None
        for t, s in enumerate(skills):
            if s is None or s == last:
                continue  # latest-at semantics: a skill holds until the next change
            last = s
            rec.set_time(TIMELINE, duration=float(times[t]))
            color = SKILL_COLORS.get(s, (230, 230, 230))
            rec.log("skill", rr.TextDocument(f"active skill: **{s}**", media_type="text/markdown"))
            rec.log("skill_log", rr.TextLog(s, color=color))
            if root is not None:
                rec.log(f"world/bodies/{root}/skill", rr.Points3D([[0.0, 0.0, 0.9]], labels=[s], colors=[color], radii=[0.06]))

    for name, values in (scalars or {}).items():
        rec.send_columns(f"plots/{name}", indexes=time_col,
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)))

    rec.flush()
    rec.disconnect()
    return path


def task_overlays(task) -> dict:
    """record_rollout keyword arguments for a TaskSpec's furniture, goals and plans."""
    return {
        "furniture": [(o.size, o.init_pos, o.init_rot) for o in task.furniture.values()],
        "furniture_names": list(task.furniture),
        "goals": {m: (task.objects[m].size, task.objects[m].goal_pos, task.objects[m].goal_rot) for m in task.move},
        "plans": task.plan,
    }


def _viewer() -> str | None:
    exe = shutil.which("rerun")
    if exe:
        return exe
    local = Path(sys.executable).parent / "rerun"  # the venv's own CLI, when the venv is not on PATH
    return str(local) if local.exists() else None


def open_recording(path: str | Path, spawn: bool = True) -> list[str]:
    """Open a .rrd file (or every .rrd under a folder, e.g. an artifact) in the rerun viewer.

    Spawns the viewer detached when it is installed and a display is available; otherwise
    prints how to open the files. Returns the viewer command line.
    """
    p = Path(path)
    if not p.exists():
        raise LucidError(f"recording {p} does not exist; pass a .rrd file or an artifact folder holding one")
    files = sorted(p.rglob("*.rrd")) if p.is_dir() else [p]
    if not files:
        raise LucidError(f"no .rrd recordings under {p}; run a stage that records (e.g. evaluate) first")
    exe = _viewer()
    cmd = [exe or "rerun", *map(str, files)]
    headless = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if exe is None:
        print(f"the rerun viewer is not installed: `pip install rerun-sdk` (in a checkout: `pip install -c requirements.lock rerun-sdk`), then run: {' '.join(cmd)}")
    elif headless or not spawn:
        print(f"no display here; on a machine with one run: {' '.join(cmd)}  (or `{exe} --web-viewer {' '.join(map(str, files))}`)")
    else:
        subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        print(f"opened {len(files)} recording(s) in the rerun viewer")
    return cmd
