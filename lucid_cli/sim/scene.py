"""Scene assembly: one MjModel with fixed-capacity object slots, shaped per environment.

Why slots. `mujoco.batch` runs every simulation on one MjModel, so the model's *structure*
(number of bodies, joints, geoms) is shared. Per-environment *values* are not: MuJoCo >= 4's
`Batch.expand(field)` gives a model field per-simulation values. We therefore compile one
model with
  - the humanoid (bodies 1..15, qpos[0:35], qvel[0:34]),
  - a floor plane,
  - M_max movable box slots: free bodies with one box geom each (qpos[35+7i : 42+7i]),
  - F_max furniture slots: mocap bodies with one box geom each (static, posed by mocap_pos),
and write each environment's task into it: geom sizes (with their bounding sphere, AABB and
body BVH, which broad/mid-phase collision read), box masses and inertias (then mj_setConst,
so constraint scaling follows the new masses), box poses (qpos) and furniture poses
(mocap_pos/quat). Shapes are boxes only (the task spec's only shape).

Unused slots are parked: collisions off (contype = conaffinity = 0 for that env), gravity
compensated (boxes float still, so they never move, contact or cost solver time), and placed
far outside the room at distinct spots. Furniture is static (mocap), so it never collides with
the floor or other furniture. Limits: shape is `box` only; a task with more movable objects
than M_max or more furniture than F_max is refused with a LucidError naming the task (never
truncated). The slot counts come from `sim.max_boxes` / `sim.max_furniture`.

Slot order: movable box slot i holds the task's i-th object of `move`, then any movable
objects not in `move` (obstacles that can be pushed); furniture in spec order.
Quaternions are (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from lucid_cli.arrays import is_torch_array, namespace

from lucid_cli.config.choices import INTEGRATORS
from lucid_cli.errors import LucidError
from lucid_cli.sim import humanoid as H

# collision bits: the world (floor, boxes, furniture) collides with everything; the humanoid
# (contype 2, conaffinity 1, set in humanoid.xml) with the world and, if asked, with itself.
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3
PARK_XY = 1000.0      # m; parked slots live out here, 10 m apart
PARK_Z = 10.0
DEFAULT_SLOT_SIZE = 0.2  # m; compile-time half-size of a slot box before a task shapes it

# bodies whose contact (while low) means a fall: every body but the feet (ASE exempts only the
# feet; MimicKit fails on any non-foot ground contact). Hands may touch boxes and furniture
# (carrying), so theirs counts only against the floor: hands on the floor is crawling.
FALL_BODIES = tuple(b for b in H.BODY_NAMES if not b.endswith("_foot"))
FLOOR_ONLY_BODIES = tuple(b for b in FALL_BODIES if b.endswith("_hand"))


@dataclass(frozen=True)
class SceneLayout:
    """Where things are in the compiled scene model (ids and addresses)."""

    n_boxes: int
    n_furniture: int
    body_ids: np.ndarray          # (15,) humanoid body ids, BODY_NAMES order
    box_body_ids: np.ndarray      # (M,)
    box_geom_ids: np.ndarray      # (M,)
    box_qpos_adr: np.ndarray      # (M,) start of each box's 7 free-joint qpos
    box_qvel_adr: np.ndarray      # (M,) start of each box's 6 free-joint qvel
    furn_body_ids: np.ndarray     # (F,)
    furn_geom_ids: np.ndarray     # (F,)
    furn_mocap_ids: np.ndarray    # (F,)
    box_bvh_adr: np.ndarray       # (M,) BVH root node of each box slot body (bvh_aabb rows are nodes, not bodies)
    furn_bvh_adr: np.ndarray      # (F,)
    fall_sensor_adr: np.ndarray   # (len(FALL_BODIES),) sensordata index of each contact sensor
    fall_body_idx: np.ndarray     # (len(FALL_BODIES),) index into BODY_NAMES
    floor_geom_id: int


def build_scene(n_boxes: int, n_furniture: int, *, timestep: float = 1.0 / 120.0,
                integrator: str = "implicitfast", self_collision: bool = False
                ) -> tuple[mujoco.MjModel, SceneLayout]:
    """Compile the slot scene: humanoid + floor + n_boxes box slots + n_furniture slots."""
    spec = H.humanoid_spec()
    spec.option.timestep = float(timestep)
    try:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    except AttributeError as exc:
        raise LucidError(f"sim.integrator: unknown MuJoCo integrator {integrator!r}; "
                         f"use one of {', '.join(INTEGRATORS)}") from exc
    if self_collision:
        for g in spec.geoms:
            g.conaffinity = 3
    world = spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                   contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, condim=3,
                   friction=[1.0, 0.005, 0.0001], rgba=[0.5, 0.5, 0.5, 1])
    world.add_light(name="sun", pos=[0, 0, 10], dir=[0, 0, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    half = [DEFAULT_SLOT_SIZE] * 3
    for i in range(n_boxes):
        body = world.add_body(name=f"box{i}", pos=[PARK_XY + 10 * i, PARK_XY, PARK_Z],
                              gravcomp=1.0)  # parked until a task activates the slot
        body.add_freejoint(name=f"box{i}")
        body.add_geom(name=f"box{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                      mass=1.0, contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, condim=3,
                      friction=[1.0, 0.005, 0.0001], solref=[0.015, 1],
                      solimp=[0.9, 0.99, 0.003, 0.5, 2], rgba=[0.8, 0.5, 0.2, 1])
    for j in range(n_furniture):
        body = world.add_body(name=f"furniture{j}", mocap=True,
                              pos=[PARK_XY + 10 * j, -PARK_XY, PARK_Z])
        body.add_geom(name=f"furniture{j}", type=mujoco.mjtGeom.mjGEOM_BOX, size=half,
                      contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, condim=3,
                      friction=[1.0, 0.005, 0.0001], rgba=[0.45, 0.35, 0.3, 1])
    for name in FALL_BODIES:
        # number of contacts of this body's geoms with anything, or with the floor for the
        # hands (position stage, cheap)
        ref = {"reftype": mujoco.mjtObj.mjOBJ_GEOM, "refname": "floor"} if name in FLOOR_ONLY_BODIES else {}
        spec.add_sensor(name=f"contact_{name}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                        objtype=mujoco.mjtObj.mjOBJ_BODY, objname=name, intprm=[1, 0, 1], **ref)
    model = spec.compile()

    box_joints = [model.joint(f"box{i}") for i in range(n_boxes)]
    layout = SceneLayout(
        n_boxes=n_boxes,
        n_furniture=n_furniture,
        body_ids=np.array([model.body(b).id for b in H.BODY_NAMES]),
        box_body_ids=np.array([model.body(f"box{i}").id for i in range(n_boxes)], dtype=int),
        box_geom_ids=np.array([model.geom(f"box{i}").id for i in range(n_boxes)], dtype=int),
        box_qpos_adr=np.array([j.qposadr[0] for j in box_joints], dtype=int),
        box_qvel_adr=np.array([j.dofadr[0] for j in box_joints], dtype=int),
        furn_body_ids=np.array([model.body(f"furniture{j}").id for j in range(n_furniture)],
                               dtype=int),
        furn_geom_ids=np.array([model.geom(f"furniture{j}").id for j in range(n_furniture)],
                               dtype=int),
        furn_mocap_ids=np.array([model.body_mocapid[model.body(f"furniture{j}").id]
                                 for j in range(n_furniture)], dtype=int),
        box_bvh_adr=np.array([model.body_bvhadr[model.body(f"box{i}").id] for i in range(n_boxes)], dtype=int),
        furn_bvh_adr=np.array([model.body_bvhadr[model.body(f"furniture{j}").id]
                               for j in range(n_furniture)], dtype=int),
        fall_sensor_adr=np.array([model.sensor(f"contact_{b}").adr[0] for b in FALL_BODIES]),
        fall_body_idx=np.array([H.BODY_NAMES.index(b) for b in FALL_BODIES]),
        floor_geom_id=model.geom("floor").id,
    )
    assert (layout.body_ids == np.arange(1, 16)).all()
    return model, layout


@dataclass
class TaskSlots:
    """One task written into slot arrays (what the env and reward functions read)."""

    task_id: str
    n_move: int                 # objects to place, in order (slots 0..n_move-1)
    box_active: np.ndarray      # (M,) bool
    box_size: np.ndarray        # (M, 3) full side lengths, m
    box_mass: np.ndarray        # (M,) kg
    box_init_pos: np.ndarray    # (M, 3) centre
    box_init_quat: np.ndarray   # (M, 4) wxyz
    box_goal_pos: np.ndarray    # (M, 3) centre at the goal
    box_goal_quat: np.ndarray   # (M, 4) wxyz
    furn_active: np.ndarray     # (F,) bool
    furn_size: np.ndarray       # (F, 3) full side lengths
    furn_pos: np.ndarray        # (F, 3) centre
    furn_quat: np.ndarray       # (F, 4) wxyz
    robot_pos: np.ndarray       # (3,) root position at start (z is ignored: default height)
    robot_quat: np.ndarray      # (4,) wxyz; only its heading is used
    plan_pre: list              # per moved object: (k, 2) waypoints to the object
    plan_post: list             # per moved object: (k, 2) waypoints object -> goal


def _need(task: dict, key: str, where: str):
    if key not in task:
        raise LucidError(f"task {task.get('id', '?')}: missing field {where}{key!r}; "
                         "see reference/tasks.md for the spec")
    return task[key]


def task_slots(task: dict, n_boxes: int, n_furniture: int,
               box_density: float = 100.0) -> TaskSlots:
    """Read a task spec (reference/tasks.md JSON form, or an object with to_dict() such as
    lucid_cli.sim.tasks.TaskSpec) into slot arrays; refuse overflow."""
    if not isinstance(task, dict) and hasattr(task, "to_dict"):
        task = task.to_dict()
    tid = str(task.get("id", "?"))
    objects = _need(task, "objects", "")
    move = list(_need(task, "move", ""))
    robot = _need(task, "robot", "")
    for name in move:
        if name not in objects:
            raise LucidError(f"task {tid}: move names {name!r}, which is not in objects")
        if objects[name].get("fixed", False):
            raise LucidError(f"task {tid}: move names fixed object {name!r}")
    movable = move + [n for n, o in objects.items() if not o.get("fixed", False) and n not in move]
    furniture = [n for n, o in objects.items() if o.get("fixed", False)]
    if len(movable) > n_boxes:
        raise LucidError(f"task {tid}: {len(movable)} movable objects exceed the "
                         f"{n_boxes} box slots; raise sim.max_boxes")
    if len(furniture) > n_furniture:
        raise LucidError(f"task {tid}: {len(furniture)} furniture pieces exceed the "
                         f"{n_furniture} furniture slots; raise sim.max_furniture")
    for name, obj in objects.items():
        if obj.get("shape", "box") != "box":
            raise LucidError(f"task {tid}: object {name!r} has shape {obj.get('shape')!r}; "
                             "only 'box' is supported")

    M, F = n_boxes, n_furniture
    unit = np.array([1.0, 0, 0, 0])
    s = TaskSlots(
        task_id=tid, n_move=len(move),
        box_active=np.zeros(M, bool), box_size=np.full((M, 3), 2 * DEFAULT_SLOT_SIZE),
        box_mass=np.ones(M), box_init_pos=_park(M, PARK_XY), box_init_quat=np.tile(unit, (M, 1)),
        box_goal_pos=_park(M, PARK_XY), box_goal_quat=np.tile(unit, (M, 1)),
        furn_active=np.zeros(F, bool), furn_size=np.full((F, 3), 2 * DEFAULT_SLOT_SIZE),
        furn_pos=_park(F, -PARK_XY), furn_quat=np.tile(unit, (F, 1)),
        robot_pos=np.asarray(_need(robot, "init_pos", "robot."), float),
        robot_quat=_unit_quat(robot.get("init_rot", unit)),
        plan_pre=[], plan_post=[],
    )
    for i, name in enumerate(movable):
        obj = objects[name]
        where = f"objects.{name}."
        size = np.asarray(_need(obj, "size", where), float)
        s.box_active[i] = True
        s.box_size[i] = size
        s.box_mass[i] = float(obj.get("density", box_density)) * float(np.prod(size))
        s.box_init_pos[i] = _need(obj, "init_pos", where)
        s.box_init_quat[i] = _unit_quat(obj.get("init_rot", unit))
        s.box_goal_pos[i] = obj.get("goal_pos", obj["init_pos"])
        s.box_goal_quat[i] = _unit_quat(obj.get("goal_rot", obj.get("init_rot", unit)))
    for j, name in enumerate(furniture):
        obj = objects[name]
        where = f"objects.{name}."
        s.furn_active[j] = True
        s.furn_size[j] = np.asarray(_need(obj, "size", where), float)
        s.furn_pos[j] = _need(obj, "init_pos", where)
        s.furn_quat[j] = _unit_quat(obj.get("init_rot", unit))
    plan = task.get("plan", {})
    for name in move:
        p = plan.get(name, {})
        pre = np.asarray(p.get("pre", []), float).reshape(-1, 2)
        post = np.asarray(p.get("post", []), float).reshape(-1, 2)
        # no plan: walk straight to the object, carry straight to the goal
        init_xy = np.asarray(objects[name]["init_pos"], float)[:2]
        goal_xy = np.asarray(objects[name].get("goal_pos", objects[name]["init_pos"]), float)[:2]
        s.plan_pre.append(pre if len(pre) else init_xy[None])
        s.plan_post.append(post if len(post) else goal_xy[None])
    return s


def _park(n: int, y: float) -> np.ndarray:
    out = np.zeros((n, 3))
    out[:, 0] = PARK_XY + 10.0 * np.arange(n)
    out[:, 1] = y
    out[:, 2] = PARK_Z
    return out


def _unit_quat(q) -> np.ndarray:
    q = np.asarray(q, float)
    return q / np.linalg.norm(q)


def box_inertia(mass: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Principal inertia (..., 3) of solid boxes with full side lengths size (..., 3) (NumPy, or
    torch tensors as the env's arrays)."""
    if not is_torch_array(size):
        mass, size = np.asarray(mass), np.asarray(size)
    s2 = size ** 2
    return mass[..., None] / 12.0 * namespace(s2).stack(
        [s2[..., 1] + s2[..., 2], s2[..., 0] + s2[..., 2], s2[..., 0] + s2[..., 1]], axis=-1)


def write_geometry(model_fields, layout: SceneLayout, ids: np.ndarray,
                   slots: list[TaskSlots]) -> None:
    """Write each env's slot shapes into per-env model fields.

    model_fields(name) must return the live (nsim, ...) per-env array of an MjModel field
    (Backend.model_field). The caller runs set_const(ids) afterwards.
    """
    if len(ids) == 0:
        return
    size = model_fields("geom_size")
    rbound = model_fields("geom_rbound")
    aabb = model_fields("geom_aabb")
    bvh = model_fields("bvh_aabb")
    contype = model_fields("geom_contype")
    conaff = model_fields("geom_conaffinity")
    mass = model_fields("body_mass")
    inertia = model_fields("body_inertia")
    gravcomp = model_fields("body_gravcomp")
    bsize = np.stack([s.box_size for s in slots]) * 0.5     # (n, M, 3) half sizes
    fsize = np.stack([s.furn_size for s in slots]) * 0.5
    bact = np.stack([s.box_active for s in slots])
    fact = np.stack([s.furn_active for s in slots])
    bmass = np.stack([s.box_mass for s in slots])
    rows = ids[:, None]
    for gids, nodes, half, active in ((layout.box_geom_ids, layout.box_bvh_adr, bsize, bact),
                                      (layout.furn_geom_ids, layout.furn_bvh_adr, fsize, fact)):
        if len(gids) == 0:
            continue
        size[rows, gids] = half
        rbound[rows, gids] = np.linalg.norm(half, axis=-1)
        aabb[rows, gids, :3] = 0.0
        aabb[rows, gids, 3:] = half
        # one geom per slot body: its BVH root is that geom's box
        bvh[rows, nodes, :3] = 0.0
        bvh[rows, nodes, 3:] = half
        contype[rows, gids] = np.where(active, WORLD_CONTYPE, 0)
        conaff[rows, gids] = np.where(active, WORLD_CONAFFINITY, 0)
    if layout.n_boxes:
        m = np.where(bact, bmass, 1.0)
        mass[rows, layout.box_body_ids] = m
        inertia[rows, layout.box_body_ids] = box_inertia(m, 2 * bsize)
        gravcomp[rows, layout.box_body_ids] = np.where(bact, 0.0, 1.0)
