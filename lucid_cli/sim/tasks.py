"""Task specs (HumanVLA's JSON with `move` as an ordered list), their validation, and the splits.

A task file looks like reference/tasks.md:

    {"id": "id_000_warehouse", "room": "warehouse", "split": "id", "layout_seed": 1000,
     "robot": {"init_pos": [x, y, z], "init_rot": [w, x, y, z]},
     "objects": {"box_0": {"shape": "box", "size": [sx, sy, sz], "density": 100.0, "fixed": false,
                           "init_pos": [...], "init_rot": [w, x, y, z],
                           "goal_pos": [...], "goal_rot": [w, x, y, z]}, ...},
     "move": ["box_0", "box_1"],
     "plan": {"box_0": {"pre": [[x, y], ...], "post": [[x, y], ...]}, ...}}

Units are metres; `size` holds full side lengths (not MuJoCo half sizes); positions are box
centres; quaternions are (w, x, y, z) and must be rotations about z. Fixed objects are
furniture (their goal equals their start). `layout_seed` is optional for hand-written tasks.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lucid_cli.config.choices import SPLITS
from lucid_cli.errors import LucidError
from lucid_cli.sim import kinematics as K
from lucid_cli.sim.layouts import ROBOT_HEIGHT, ROOMS, Layout, LayoutConfig, generate_layout
from lucid_cli.sim.planner import Footprint, MoveSpec, PlannerConfig, PlanningError, plan_moves

ROBOT_HALF_WIDTH = 0.2   # m, the humanoid's start may not lie this close to an object (pelvis + arms)
SUPPORT_TOL = 0.02       # m, how far an object's bottom may sit from the floor or a furniture top
OVERLAP_TOL = 1e-3       # m, penetration below this counts as touching


class TaskError(LucidError):
    """A task spec that cannot be used; the message names the task and the problem."""


@dataclass(frozen=True)
class ObjectSpec:
    shape: str                          # "box"
    size: tuple[float, float, float]    # full side lengths (m)
    density: float                      # kg/m^3
    fixed: bool                         # furniture
    init_pos: tuple[float, float, float]
    init_rot: tuple[float, float, float, float]  # (w, x, y, z)
    goal_pos: tuple[float, float, float]
    goal_rot: tuple[float, float, float, float]  # (w, x, y, z)

    def footprint(self, at: str = "init") -> Footprint:
        pos, rot = (self.init_pos, self.init_rot) if at == "init" else (self.goal_pos, self.goal_rot)
        return Footprint(pos[0], pos[1], self.size[0] / 2, self.size[1] / 2, yaw_of(rot))

    def z_range(self, at: str = "init") -> tuple[float, float]:
        z = (self.init_pos if at == "init" else self.goal_pos)[2]
        return z - self.size[2] / 2, z + self.size[2] / 2


@dataclass(frozen=True)
class TaskSpec:
    id: str
    room: str
    split: str                                   # id | ood | ext
    robot_init_pos: tuple[float, float, float]
    robot_init_rot: tuple[float, float, float, float]  # (w, x, y, z)
    objects: dict[str, ObjectSpec]
    move: tuple[str, ...]                        # moved in this order
    plan: dict[str, dict[str, list[list[float]]]]  # name -> {"pre": [[x, y], ...], "post": [...]}
    layout_seed: int | None = None

    @property
    def furniture(self) -> dict[str, ObjectSpec]:
        return {k: o for k, o in self.objects.items() if o.fixed}

    @property
    def boxes(self) -> dict[str, ObjectSpec]:
        """Movable objects (moved ones first, in move order)."""
        rest = [k for k, o in self.objects.items() if not o.fixed and k not in self.move]
        return {k: self.objects[k] for k in [*self.move, *rest]}

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"id": self.id, "room": self.room, "split": self.split}
        if self.layout_seed is not None:
            d["layout_seed"] = self.layout_seed
        d["robot"] = {"init_pos": list(self.robot_init_pos), "init_rot": list(self.robot_init_rot)}
        d["objects"] = {k: {"shape": o.shape, "size": list(o.size), "density": o.density, "fixed": o.fixed,
                            "init_pos": list(o.init_pos), "init_rot": list(o.init_rot),
                            "goal_pos": list(o.goal_pos), "goal_rot": list(o.goal_rot)} for k, o in self.objects.items()}
        d["move"] = list(self.move)
        d["plan"] = {k: {"pre": [list(p) for p in v["pre"]], "post": [list(p) for p in v["post"]]} for k, v in self.plan.items()}
        return d

    def to_json(self) -> str:
        return dumps(self.to_dict())


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation by `yaw` radians about +z, rounded for the task JSON."""
    return tuple(round(float(v), 6) for v in K.yaw_quat(yaw))


def yaw_of(quat_wxyz) -> float:
    """Yaw of a (w, x, y, z) rotation about +z."""
    w, _, _, z = quat_wxyz
    return 2.0 * math.atan2(z, w)


def dumps(obj: Any, indent: int = 0) -> str:
    """JSON with dicts one key a line and number lists inline: readable and byte-stable."""
    pad = "  " * (indent + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{pad}{json.dumps(k)}: {dumps(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(obj, (list, tuple)) and any(isinstance(v, dict) for v in obj):
        return "[\n" + ",\n".join(pad + dumps(v, indent + 1) for v in obj) + "\n" + "  " * indent + "]"
    return json.dumps(obj, separators=(", ", ": "))


# ----------------------------------------------------------------------------------- parsing

class _Reader:
    """Field access that fails with `task <id>: <problem>`."""

    def __init__(self, tid: str):
        self.tid = tid

    def fail(self, msg: str):
        raise TaskError(f"task {self.tid}: {msg}")

    def get(self, d: dict, key: str, where: str):
        if not isinstance(d, dict) or key not in d:
            self.fail(f"missing field {where}{key}")
        return d[key]

    def vec(self, d: dict, key: str, where: str, n: int) -> tuple[float, ...]:
        v = self.get(d, key, where)
        if not isinstance(v, (list, tuple)) or len(v) != n or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v):
            self.fail(f"{where}{key} must be a list of {n} finite numbers, got {v!r}")
        return tuple(float(x) for x in v)

    def quat(self, d: dict, key: str, where: str) -> tuple[float, float, float, float]:
        q = self.vec(d, key, where, 4)
        if abs(math.sqrt(sum(x * x for x in q)) - 1.0) > 1e-3:
            self.fail(f"{where}{key} is not a unit quaternion (w, x, y, z): {list(q)}")
        if abs(q[1]) > 1e-3 or abs(q[2]) > 1e-3:
            self.fail(f"{where}{key} must be a rotation about z (w, 0, 0, z), got {list(q)}")
        return q


def parse_task(d: dict, name: str = "?") -> TaskSpec:
    """Structure and types only (no geometry); see validate_task."""
    if not isinstance(d, dict):
        raise TaskError(f"task {name}: expected a JSON object, got {type(d).__name__}")
    tid = d.get("id") if isinstance(d.get("id"), str) else name
    r = _Reader(tid)
    if not isinstance(d.get("id"), str):
        r.fail("missing field id" if "id" not in d else "id must be a string")
    room = r.get(d, "room", "")
    if room not in ROOMS:
        r.fail(f"room {room!r} is not one of {', '.join(ROOMS)}")
    split = r.get(d, "split", "")
    if split not in SPLITS:
        r.fail(f"split {split!r} is not one of {', '.join(SPLITS)}")
    robot = r.get(d, "robot", "")
    robot_pos = r.vec(robot, "init_pos", "robot.", 3)
    robot_rot = r.quat(robot, "init_rot", "robot.")
    raw = r.get(d, "objects", "")
    if not isinstance(raw, dict) or not raw:
        r.fail("objects must be a non-empty mapping of name -> object")
    objects: dict[str, ObjectSpec] = {}
    for k, o in raw.items():
        w = f"objects.{k}."
        if not isinstance(o, dict):
            r.fail(f"objects.{k} must be a mapping")
        shape = r.get(o, "shape", w)
        if shape != "box":
            r.fail(f"{w}shape {shape!r} is not supported (only \"box\")")
        size = r.vec(o, "size", w, 3)
        if min(size) <= 0:
            r.fail(f"{w}size must be positive, got {list(size)}")
        density = r.get(o, "density", w)
        if not isinstance(density, (int, float)) or isinstance(density, bool) or not density > 0:
            r.fail(f"{w}density must be a positive number, got {density!r}")
        fixed = r.get(o, "fixed", w)
        if not isinstance(fixed, bool):
            r.fail(f"{w}fixed must be true or false, got {fixed!r}")
        init_pos, init_rot = r.vec(o, "init_pos", w, 3), r.quat(o, "init_rot", w)
        if fixed:  # furniture stays put; a goal, if given, is ignored
            goal_pos, goal_rot = init_pos, init_rot
        else:
            goal_pos, goal_rot = r.vec(o, "goal_pos", w, 3), r.quat(o, "goal_rot", w)
        objects[k] = ObjectSpec("box", size, float(density), fixed, init_pos, init_rot, goal_pos, goal_rot)
    move = r.get(d, "move", "")
    if not isinstance(move, list) or not move:
        r.fail("move must be a non-empty list of object names")
    for i, m in enumerate(move):
        if m not in objects:
            r.fail(f"move[{i}] names {m!r}, which is not in objects")
        if objects[m].fixed:
            r.fail(f"move[{i}] names {m!r}, which is fixed furniture")
    if len(set(move)) != len(move):
        r.fail("move lists an object twice")
    plan_raw = r.get(d, "plan", "")
    plan: dict[str, dict[str, list[list[float]]]] = {}
    for m in move:
        p = r.get(plan_raw, m, "plan.")
        legs = {}
        for leg in ("pre", "post"):
            pts = r.get(p, leg, f"plan.{m}.")
            if not isinstance(pts, list) or not pts:
                r.fail(f"plan.{m}.{leg} must be a non-empty list of [x, y] waypoints")
            for j, q in enumerate(pts):
                if not isinstance(q, (list, tuple)) or len(q) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in q):
                    r.fail(f"plan.{m}.{leg}[{j}] must be [x, y], got {q!r}")
            legs[leg] = [[float(q[0]), float(q[1])] for q in pts]
        plan[m] = legs
    seed = d.get("layout_seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        r.fail(f"layout_seed must be an integer, got {seed!r}")
    return TaskSpec(tid, room, split, robot_pos, robot_rot, objects, tuple(move), plan, seed)


# -------------------------------------------------------------------------------- validation

def _overlap(a: ObjectSpec, at_a: str, b: ObjectSpec, at_b: str) -> bool:
    za, zb = a.z_range(at_a), b.z_range(at_b)
    if min(za[1], zb[1]) - max(za[0], zb[0]) <= OVERLAP_TOL:
        return False
    return a.footprint(at_a).overlap(b.footprint(at_b)) > OVERLAP_TOL


def _supported(o: ObjectSpec, at: str, furniture: dict[str, ObjectSpec]) -> bool:
    bottom = o.z_range(at)[0]
    if abs(bottom) <= SUPPORT_TOL:
        return True
    x, y = (o.init_pos if at == "init" else o.goal_pos)[:2]
    return any(abs(bottom - f.z_range()[1]) <= SUPPORT_TOL and f.footprint().distance(np.array([x, y])) == 0.0 for f in furniture.values())


def validate_task(spec: dict | TaskSpec, max_boxes: int, max_furniture: int, planner: PlannerConfig,
                  check_reachable: bool = True) -> TaskSpec:
    """The parsed spec if it is usable, else TaskError `task <id>: <problem>` (one line).

    Checks: fields and types; slot capacity; everything inside the room grid; no two objects
    overlapping at the start; each goal clear of furniture and of the objects standing at the
    time it is placed, and resting on the floor or a furniture top; the humanoid starting
    clear of every object; and (check_reachable) the planner finding every leg in move order.
    """
    t = spec if isinstance(spec, TaskSpec) else parse_task(spec)
    r = _Reader(t.id)
    boxes, furniture = t.boxes, t.furniture
    if len(boxes) > max_boxes:
        r.fail(f"{len(boxes)} movable boxes exceed the {max_boxes} box slots (raise sim.max_boxes or drop boxes)")
    if len(furniture) > max_furniture:
        r.fail(f"{len(furniture)} furniture pieces exceed the {max_furniture} furniture slots (raise sim.max_furniture or drop furniture)")
    half = planner.room_size / 2
    for k, o in t.objects.items():
        for at in ("init",) if o.fixed else ("init", "goal"):
            if np.abs(o.footprint(at).corners()).max() > half:
                r.fail(f"{k} {at} pose lies outside the {planner.room_size} m room")
            if not _supported(o, at, furniture):
                r.fail(f"{k} {at} pose floats at z={(o.init_pos if at == 'init' else o.goal_pos)[2]:.3f} (rest it on the floor or a furniture top)")
    names = list(t.objects)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if _overlap(t.objects[a], "init", t.objects[b], "init"):
                r.fail(f"objects {a} and {b} overlap at their initial poses")
    for i, m in enumerate(t.move):
        o = t.objects[m]
        standing = [(k, "init") for k in boxes if k != m and k not in t.move[:i]] + [(k, "goal") for k in t.move[:i]]
        for k, f in furniture.items():
            if _overlap(o, "goal", f, "init"):
                r.fail(f"goal of {m} overlaps {k}")
        for k, at in standing:
            if _overlap(o, "goal", t.objects[k], at):
                r.fail(f"goal of {m} overlaps {k} ({'still at its start' if at == 'init' else 'already placed'})")
    robot_xy = np.array(t.robot_init_pos[:2])
    if np.abs(robot_xy).max() > half:
        r.fail(f"robot init_pos lies outside the {planner.room_size} m room")
    for k, o in t.objects.items():
        if o.footprint().distance(robot_xy) < ROBOT_HALF_WIDTH:
            r.fail(f"robot starts inside or against {k}")
    for m in t.move:
        for leg in ("pre", "post"):
            if np.abs(np.asarray(t.plan[m][leg])).max() > half:
                r.fail(f"plan.{m}.{leg} leaves the {planner.room_size} m room")
    if check_reachable:
        try:
            plan_for(t, planner)
        except PlanningError as e:
            r.fail(str(e))
    return t


def plan_for(t: TaskSpec, planner: PlannerConfig) -> dict[str, dict[str, list[list[float]]]]:
    """Fresh A* `pre`/`post` waypoints for a task's move order (raises PlanningError)."""
    moves = [MoveSpec(m, t.objects[m].footprint("init"), t.objects[m].footprint("goal")) for m in t.move]
    still = [o.footprint() for k, o in t.boxes.items() if k not in t.move]
    return plan_moves(t.robot_init_pos[:2], [f.footprint() for f in t.furniture.values()], moves, planner, still=still)


def load_task(src: str | Path | dict, max_boxes: int, max_furniture: int, planner: PlannerConfig,
              check_reachable: bool = True) -> TaskSpec:
    """Read (a path to a JSON file, or a dict) and validate one task."""
    if isinstance(src, dict):
        return validate_task(src, max_boxes, max_furniture, planner, check_reachable)
    path = Path(src)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise TaskError(f"task file {path} does not exist") from None
    except json.JSONDecodeError as e:
        raise TaskError(f"task file {path} is not valid JSON (line {e.lineno}: {e.msg})") from None
    if isinstance(d, dict) and "id" not in d:
        raise TaskError(f"task {path.stem}: missing field id")
    return validate_task(d, max_boxes, max_furniture, planner, check_reachable)


def load_split(tasks_dir: str | Path, split: str, **kw) -> list[TaskSpec]:
    """Every task of one split of a `tasks` artifact folder, in file-name order."""
    folder = Path(tasks_dir) / split
    if split not in SPLITS or not folder.is_dir():
        raise TaskError(f"no split {split!r} under {tasks_dir} (expected one of {', '.join(SPLITS)})")
    return [load_task(p, **kw) for p in sorted(folder.glob("*.json"))]


# ------------------------------------------------------------------------------------ splits

def task_from_layout(layout: Layout, task_id: str, split: str, box_density: float) -> TaskSpec:
    objects: dict[str, ObjectSpec] = {}
    for f in layout.furniture:
        q = yaw_quat(f.yaw)
        objects[f.name] = ObjectSpec("box", f.size, 500.0, True, f.pos, q, f.pos, q)  # furniture density is moot: it is fixed
    for b in layout.boxes:
        objects[b.name] = ObjectSpec("box", b.size, float(box_density), False, b.init_pos, yaw_quat(b.init_yaw), b.goal_pos, yaw_quat(b.goal_yaw))
    x, y = layout.robot_xy
    return TaskSpec(task_id, layout.room, split, (x, y, ROBOT_HEIGHT), yaw_quat(layout.robot_yaw), objects,
                    tuple(b.name for b in layout.boxes), layout.plans, layout.seed)


def _ranges(cfg: dict) -> dict[str, tuple[list[float], str]]:
    """Box side range and open end per split; ID and OOD ranges may touch but never share a size."""
    (il, ih), (ol, oh) = [float(v) for v in cfg["box_size_id"]], [float(v) for v in cfg["box_size_ood"]]
    if not (il < ih and ol < oh):
        raise LucidError(f"tasks.box_size_id {cfg['box_size_id']} and tasks.box_size_ood {cfg['box_size_ood']} must each be [low, high] with low < high")
    if ol >= ih:    # OOD above: ID [il, ih), OOD (ol, oh]
        return {"id": ([il, ih], "high"), "ood": ([ol, oh], "low"), "ext": ([il, ih], "high")}
    if oh <= il:    # OOD below: ID (il, ih], OOD [ol, oh)
        return {"id": ([il, ih], "low"), "ood": ([ol, oh], "high"), "ext": ([il, ih], "low")}
    raise LucidError(f"tasks.box_size_ood {cfg['box_size_ood']} overlaps tasks.box_size_id {cfg['box_size_id']}; "
                     "OOD boxes must use sizes never used for training")


def build_splits(cfg_tasks: dict, out_dir: str | Path, max_boxes: int, max_furniture: int, box_density: float,
                 progress: Callable[..., None] | None = None) -> dict:
    """Write out_dir/{id,ood,ext}/<task_id>.json and out_dir/summary.json; return the summary.

    ID: tasks.n_id tasks of tasks.objects_per_task boxes, layout seeds id_layout_seed + i.
    OOD: tasks.n_ood tasks, seeds ood_layout_seed + i, box sides from tasks.box_size_ood.
    Extension: tasks.n_ext chains of tasks.ext_objects boxes, seeds ext_layout_seed + i.
    Room types cycle through tasks.rooms. Every task is validated before it is written.
    """
    cfg = cfg_tasks
    planner = PlannerConfig.from_config(cfg)
    rooms = list(cfg["rooms"])
    for room in rooms:
        if room not in ROOMS:
            raise LucidError(f"tasks.rooms lists {room!r}; choose from {', '.join(ROOMS)}")
    sizes = _ranges(cfg)
    plan = {"id": (int(cfg["n_id"]), int(cfg["id_layout_seed"]), int(cfg["objects_per_task"])),
            "ood": (int(cfg["n_ood"]), int(cfg["ood_layout_seed"]), int(cfg["objects_per_task"])),
            "ext": (int(cfg["n_ext"]), int(cfg["ext_layout_seed"]), int(cfg["ext_objects"]))}
    for split, (n, seed0, k) in plan.items():
        if k > max_boxes:
            key = "ext_objects" if split == "ext" else "objects_per_task"
            raise LucidError(f"tasks.{key} = {k} exceeds sim.max_boxes = {max_boxes}; raise sim.max_boxes or lower tasks.{key}")
    seeds = {s: set(range(seed0, seed0 + n)) for s, (n, seed0, _) in plan.items()}
    for a, b in (("id", "ood"), ("id", "ext"), ("ood", "ext")):
        if seeds[a] & seeds[b]:
            raise LucidError(f"layout seeds of the {a} and {b} splits overlap; move tasks.{b}_layout_seed clear of tasks.{a}_layout_seed")

    out = Path(out_dir)
    summary: dict[str, Any] = {"splits": {}, "room_size": planner.room_size, "grid_cell": planner.grid_cell, "body_radius": planner.body_radius}
    for split, (n, seed0, k) in plan.items():
        (lo, hi), open_end = sizes[split]
        lcfg = LayoutConfig(box_size=(lo, hi), box_size_open=open_end, max_furniture=max_furniture,
                            goal_on_furniture=float(cfg["goal_on_furniture"]), max_furniture_top=float(cfg["max_furniture_top"]),
                            clearance=float(cfg["clearance"]), min_goal_distance=float(cfg["min_goal_distance"]), planner=planner)
        folder = out / split
        folder.mkdir(parents=True, exist_ok=True)
        stats = {"count": 0, "objects_per_task": k, "rooms": {r: 0 for r in rooms}, "layout_seeds": [seed0, seed0 + n - 1] if n else [],
                 "box_side_range": [math.inf, -math.inf], "box_side_limits": [lo, hi], "box_side_open_end": open_end,
                 "furniture_per_task": [math.inf, -math.inf], "goals_on_furniture": 0, "goals": 0,
                 "waypoints_per_object": [math.inf, -math.inf], "tasks": []}
        for i in range(n):
            room = rooms[i % len(rooms)]
            layout = generate_layout(room, seed0 + i, k, lcfg)
            spec = task_from_layout(layout, f"{split}_{i:03d}_{room}", split, box_density)
            text = spec.to_json()
            validate_task(json.loads(text), max_boxes, max_furniture, planner)  # what is written is what was checked
            (folder / f"{spec.id}.json").write_text(text + "\n")
            stats["count"] += 1
            stats["rooms"][room] += 1
            sides = [s for b in layout.boxes for s in b.size]
            stats["box_side_range"] = [min(stats["box_side_range"][0], *sides), max(stats["box_side_range"][1], *sides)]
            nf = len(layout.furniture)
            stats["furniture_per_task"] = [min(stats["furniture_per_task"][0], nf), max(stats["furniture_per_task"][1], nf)]
            stats["goals_on_furniture"] += sum(b.goal_on is not None for b in layout.boxes)
            stats["goals"] += len(layout.boxes)
            nw = [len(p["pre"]) + len(p["post"]) for p in layout.plans.values()]
            stats["waypoints_per_object"] = [min(stats["waypoints_per_object"][0], *nw), max(stats["waypoints_per_object"][1], *nw)]
            stats["tasks"].append(spec.id)
            if progress is not None:
                progress(1, spec.id)
        for key in ("box_side_range", "furniture_per_task", "waypoints_per_object"):
            if not math.isfinite(stats[key][0]):
                stats[key] = []
        summary["splits"][split] = stats
    (out / "summary.json").write_text(dumps(summary) + "\n")
    return summary
