"""Seeded room layouts: furniture, movable boxes and their goals, checked feasible.

A layout is drawn from one integer seed and a room type, so it is the same on every machine.
The room is a rectangle centred in the planner's 12 m x 12 m grid; furniture stands against its
(virtual) walls or free in the room, as static boxes with real-furniture dimensions. Movable
boxes start on the floor; each goal lies on the floor or on a low furniture top. A draw is kept
only when nothing overlaps (with clearance), the humanoid's start is free, and the planner finds
every leg of the chain in order (approach each box, carry it to its goal); otherwise the seed's
random stream draws again, so the result is still a function of the seed alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lucid_cli.config.choices import ROOMS
from lucid_cli.errors import LucidError
from lucid_cli.sim.planner import Footprint, MoveSpec, PlannerConfig, PlanningError, plan_moves

ROBOT_HEIGHT = 0.88  # m, pelvis height of the standing humanoid (humanoid.md)


@dataclass(frozen=True)
class FurnitureKind:
    """A furniture type: width along its wall, depth out from it, height (metres)."""

    name: str
    size: tuple[float, float, float]
    against_wall: bool
    goal_surface: bool  # its top may hold a goal (when low enough)
    max_count: int = 1  # most pieces of this kind in one room


# Typical dimensions of real furniture (retail catalogues and standards: EUR pallet 1.2 x 0.8 x
# 0.144 m per EN 13698-1; kitchen counters 0.9 m high, 0.6 m deep; beds about 0.5 m to the
# mattress top; dining and desk tops about 0.75 m).
CATALOGUE: dict[str, tuple[FurnitureKind, ...]] = {
    "warehouse": (
        FurnitureKind("pallet_rack", (2.7, 1.1, 2.0), True, False, 3),
        FurnitureKind("shelving_unit", (1.2, 0.5, 1.8), True, False, 3),
        FurnitureKind("workbench", (1.8, 0.75, 0.9), True, False),
        FurnitureKind("euro_pallet", (1.2, 0.8, 0.144), False, True, 3),
        FurnitureKind("low_platform", (2.0, 1.0, 0.4), False, True, 2),
        FurnitureKind("packing_table", (1.6, 0.8, 0.75), False, True, 2),
    ),
    "kitchen": (
        FurnitureKind("counter", (2.4, 0.6, 0.9), True, False, 2),
        FurnitureKind("fridge", (0.7, 0.7, 1.8), True, False),
        FurnitureKind("sideboard", (1.6, 0.45, 0.8), True, True),
        FurnitureKind("island", (1.8, 0.9, 0.9), False, False),
        FurnitureKind("dining_table", (1.6, 0.9, 0.75), False, True),
        FurnitureKind("bench", (1.2, 0.4, 0.45), False, True, 2),
    ),
    "bedroom": (
        FurnitureKind("double_bed", (1.6, 2.0, 0.5), True, True),
        FurnitureKind("single_bed", (0.9, 2.0, 0.5), True, True),
        FurnitureKind("nightstand", (0.45, 0.4, 0.55), True, True, 2),
        FurnitureKind("wardrobe", (1.5, 0.6, 2.0), True, False),
        FurnitureKind("dresser", (1.2, 0.5, 0.8), True, True),
        FurnitureKind("desk", (1.2, 0.6, 0.75), True, True),
    ),
    "living_room": (
        FurnitureKind("sofa", (2.1, 0.9, 0.85), True, False),
        FurnitureKind("tv_stand", (1.6, 0.4, 0.5), True, True),
        FurnitureKind("bookshelf", (0.8, 0.3, 1.8), True, False, 2),
        FurnitureKind("armchair", (0.85, 0.85, 0.85), False, False, 2),
        FurnitureKind("coffee_table", (1.2, 0.6, 0.45), False, True),
        FurnitureKind("side_table", (0.5, 0.5, 0.55), False, True, 2),
    ),
}
REQUIRED = {"warehouse": ("pallet_rack", "euro_pallet"), "kitchen": ("counter", "dining_table"),
            "bedroom": ("double_bed", "wardrobe"), "living_room": ("sofa", "coffee_table")}
# room rectangle (width range, depth range) in metres, and furniture count range
EXTENT = {"warehouse": ((8.0, 10.5), (8.0, 10.5)), "kitchen": ((5.5, 7.5), (5.0, 7.0)),
          "bedroom": ((5.0, 7.0), (5.0, 6.5)), "living_room": ((6.0, 8.0), (5.5, 7.5))}
FURNITURE_COUNT = {"warehouse": (4, 8), "kitchen": (4, 7), "bedroom": (3, 6), "living_room": (4, 7)}

FURNITURE_GAP = 0.1   # m, least gap between two furniture pieces
TOP_MARGIN = 0.05     # m, a goal box stays this far inside a furniture top's edge
ATTEMPTS = 200        # whole-layout redraws before a seed is declared infeasible


@dataclass
class Furniture:
    name: str
    kind: str
    size: tuple[float, float, float]  # full extents along its local x, y and z (m)
    pos: tuple[float, float, float]   # centre (m)
    yaw: float                        # rad
    goal_surface: bool

    @property
    def footprint(self) -> Footprint:
        return Footprint(self.pos[0], self.pos[1], self.size[0] / 2, self.size[1] / 2, self.yaw)

    @property
    def top(self) -> float:
        return self.size[2]


@dataclass
class Box:
    name: str
    size: tuple[float, float, float]  # full side lengths (m)
    init_pos: tuple[float, float, float]
    init_yaw: float
    goal_pos: tuple[float, float, float]
    goal_yaw: float
    goal_on: str | None = None        # furniture name when the goal is on its top

    @property
    def init_fp(self) -> Footprint:
        return Footprint(self.init_pos[0], self.init_pos[1], self.size[0] / 2, self.size[1] / 2, self.init_yaw)

    @property
    def goal_fp(self) -> Footprint:
        return Footprint(self.goal_pos[0], self.goal_pos[1], self.size[0] / 2, self.size[1] / 2, self.goal_yaw)


@dataclass
class Layout:
    room: str
    seed: int
    extent: tuple[float, float]       # room rectangle width (x) and depth (y), m
    robot_xy: tuple[float, float]
    robot_yaw: float
    furniture: list[Furniture]
    boxes: list[Box]                  # in the order they are moved
    plans: dict[str, dict[str, list[list[float]]]] = field(default_factory=dict)


@dataclass(frozen=True)
class LayoutConfig:
    """One split's layout knobs (tasks.build_splits fills them from the `tasks:` and `sim:` sections)."""

    box_size: tuple[float, float]     # m, side range of the movable boxes
    box_size_open: str                # which end of box_size is excluded: "high" [lo, hi) or "low" (lo, hi]
    max_furniture: int
    goal_on_furniture: float          # probability a goal lies on a furniture top
    max_furniture_top: float          # m
    clearance: float                  # m, least gap between a box (start or goal) and anything else
    min_goal_distance: float          # m, a box's goal lies at least this far from its start
    planner: PlannerConfig


def _r(x: float, q: float = 1e-3) -> float:
    """Round to the millimetre, so the JSON carries exactly the geometry that was checked."""
    return round(round(x / q) * q, 6)


def _yaw_r(x: float) -> float:
    return round(x, 6)


def _side(rng: np.random.Generator, lo: float, hi: float, open_end: str) -> float:
    """A box side on a 1 mm grid; the open end keeps ID and OOD ranges that touch disjoint."""
    a, b = int(round(lo * 1000)), int(round(hi * 1000))
    if open_end == "high":
        return rng.integers(a, b) / 1000.0      # [lo, hi)
    return rng.integers(a + 1, b + 1) / 1000.0  # (lo, hi]


class _Draw:
    """One attempt at a layout, drawing from the seed's stream."""

    def __init__(self, rng: np.random.Generator, room: str, n_boxes: int, cfg: LayoutConfig):
        self.rng, self.room, self.n_boxes, self.cfg = rng, room, n_boxes, cfg
        (wl, wh), (dl, dh) = EXTENT[room]
        limit = cfg.planner.room_size - 2 * (cfg.planner.body_radius + 0.3)  # keep a walkway inside the grid
        self.W = _r(min(rng.uniform(wl, wh), limit), 0.1)
        self.D = _r(min(rng.uniform(dl, dh), limit), 0.1)

    def furniture(self) -> list[Furniture] | None:
        rng, cfg = self.rng, self.cfg
        kinds = {k.name: k for k in CATALOGUE[self.room]}
        lo, hi = FURNITURE_COUNT[self.room]
        n = min(int(rng.integers(lo, hi + 1)), cfg.max_furniture)
        names = list(REQUIRED[self.room])[:n]
        while len(names) < n:
            pool = [k.name for k in CATALOGUE[self.room] if names.count(k.name) < k.max_count]
            names.append(pool[int(rng.integers(len(pool)))])
        out: list[Furniture] = []
        for kname in names:
            piece = self._place_furniture(kinds[kname], len(out), out)
            if piece is None:
                if kname in REQUIRED[self.room]:
                    return None
                continue
            out.append(piece)
        return out

    def _place_furniture(self, kind: FurnitureKind, idx: int, placed: list[Furniture]) -> Furniture | None:
        rng, W, D = self.rng, self.W, self.D
        for _ in range(40):
            w = _r(kind.size[0] * rng.uniform(0.85, 1.15), 0.01)
            d = _r(kind.size[1] * rng.uniform(0.9, 1.1), 0.01)
            h = _r(kind.size[2] * rng.uniform(0.95, 1.05), 0.01)
            if kind.against_wall:
                wall = int(rng.integers(4))  # 0 south, 1 north, 2 west, 3 east; front faces the room
                along = W if wall < 2 else D
                if w > along - 0.2:
                    continue
                t = rng.uniform(-(along - w) / 2, (along - w) / 2)
                if wall == 0:
                    x, y, yaw = t, -D / 2 + d / 2, 0.0
                elif wall == 1:
                    x, y, yaw = t, D / 2 - d / 2, math.pi
                elif wall == 2:
                    x, y, yaw = -W / 2 + d / 2, t, -math.pi / 2
                else:
                    x, y, yaw = W / 2 - d / 2, t, math.pi / 2
            else:
                yaw = float(rng.choice([0.0, math.pi / 2]))
                ex, ey = (w, d) if yaw == 0.0 else (d, w)
                m = 1.0  # free-standing pieces keep a walkway to the walls
                if ex > W - 2 * m or ey > D - 2 * m:
                    continue
                x = rng.uniform(-(W - ex) / 2 + m, (W - ex) / 2 - m)
                y = rng.uniform(-(D - ey) / 2 + m, (D - ey) / 2 - m)
            piece = Furniture(f"{kind.name}_{idx}", kind.name, (w, d, h), (_r(x), _r(y), _r(h / 2)), _yaw_r(yaw), kind.goal_surface)
            if all(piece.footprint.gap(p.footprint) >= FURNITURE_GAP for p in placed):
                return piece
        return None

    def _free_spot(self, half: tuple[float, float], blockers: list[Footprint], gap: float, away: list[tuple[np.ndarray, float]] = ()) -> tuple[float, float, float] | None:
        """A floor position and yaw for a rectangle inside the room, `gap` clear of the blockers."""
        rng, W, D = self.rng, self.W, self.D
        r = math.hypot(*half)
        for _ in range(60):
            x = rng.uniform(-W / 2 + r + 0.3, W / 2 - r - 0.3)
            y = rng.uniform(-D / 2 + r + 0.3, D / 2 - r - 0.3)
            yaw = rng.uniform(-math.pi, math.pi)
            fp = Footprint(_r(x), _r(y), half[0], half[1], _yaw_r(yaw))
            if any(np.hypot(fp.x - p[0], fp.y - p[1]) < dmin for p, dmin in away):
                continue
            if all(fp.gap(b) >= gap for b in blockers):
                return fp.x, fp.y, fp.yaw
        return None

    def _top_goal(self, size: tuple[float, float, float], piece: Furniture, blockers: list[Footprint]) -> tuple[float, float, float, float] | None:
        """A goal on the piece's top near an edge the humanoid can stand at: (x, y, z, yaw)."""
        rng, cfg = self.rng, self.cfg
        if not piece.goal_surface or piece.top > cfg.max_furniture_top:
            return None
        w, d = piece.size[0], piece.size[1]
        sx, sy = size[0], size[1]
        if sx > w - 2 * TOP_MARGIN or sy > d - 2 * TOP_MARGIN:
            return None
        c, s = math.cos(piece.yaw), math.sin(piece.yaw)
        kinds = {k.name: k for k in CATALOGUE[self.room]}
        # against a wall only the front edge (+y local) is open; free pieces may use either long side
        sign = 1.0 if kinds[piece.kind].against_wall else float(rng.choice([-1.0, 1.0]))
        ly = sign * (d / 2 - TOP_MARGIN - sy / 2)
        lx = rng.uniform(-(w / 2 - TOP_MARGIN - sx / 2), w / 2 - TOP_MARGIN - sx / 2)
        x, y = piece.pos[0] + c * lx - s * ly, piece.pos[1] + s * lx + c * ly
        fp = Footprint(_r(x), _r(y), sx / 2, sy / 2, piece.yaw)
        if any(fp.gap(b) < cfg.clearance for b in blockers):
            return None
        return fp.x, fp.y, _r(piece.top + size[2] / 2), piece.yaw

    def boxes(self, furniture: list[Furniture]) -> list[Box] | None:
        rng, cfg = self.rng, self.cfg
        fixed = [f.footprint for f in furniture]
        taken: list[Footprint] = []  # box starts and goals placed so far
        boxes: list[Box] = []
        lo, hi = cfg.box_size
        for k in range(self.n_boxes):
            size = tuple(_side(rng, lo, hi, cfg.box_size_open) for _ in range(3))
            half = (size[0] / 2, size[1] / 2)
            spot = self._free_spot(half, fixed + taken, cfg.clearance)
            if spot is None:
                return None
            init = (spot[0], spot[1], _r(size[2] / 2))
            init_fp = Footprint(spot[0], spot[1], half[0], half[1], spot[2])
            goal = None
            on = None
            if rng.uniform() < cfg.goal_on_furniture:
                tops = [f for f in furniture if f.goal_surface and f.top <= cfg.max_furniture_top]
                if tops:
                    piece = tops[int(rng.integers(len(tops)))]
                    g = self._top_goal(size, piece, taken + [init_fp])
                    if g is not None and math.hypot(g[0] - init[0], g[1] - init[1]) >= cfg.min_goal_distance:
                        goal, on = g, piece.name
            if goal is None:
                away = [(np.array(init[:2]), cfg.min_goal_distance)]
                g = self._free_spot(half, fixed + taken + [init_fp], cfg.clearance, away)
                if g is None:
                    return None
                goal = (g[0], g[1], _r(size[2] / 2), g[2])
            boxes.append(Box(f"box_{k}", size, init, spot[2], goal[:3], goal[3], on))
            taken += [init_fp, boxes[-1].goal_fp]
        return boxes

    def robot(self, furniture: list[Furniture], boxes: list[Box]) -> tuple[float, float, float] | None:
        blockers = [f.footprint for f in furniture] + [b.init_fp for b in boxes]
        # the start must be a free planner cell with room to turn, and not on top of the first box
        spot = self._free_spot((0.0, 0.0), blockers, self.cfg.planner.body_radius + 0.15,
                               away=[(np.array(boxes[0].init_pos[:2]), 1.0)] if boxes else [])
        return spot


def generate_layout(room: str, seed: int, n_boxes: int, cfg: LayoutConfig) -> Layout:
    """The feasible layout of `room` drawn from `seed`, with `n_boxes` boxes to move in order."""
    if room not in CATALOGUE:
        raise LucidError(f"unknown room type {room!r}; choose from {', '.join(ROOMS)}")
    rng = np.random.default_rng(seed)
    last = "no draw"
    for _ in range(ATTEMPTS):
        draw = _Draw(rng, room, n_boxes, cfg)
        furniture = draw.furniture()
        if furniture is None:
            last = "required furniture did not fit"
            continue
        boxes = draw.boxes(furniture)
        if boxes is None:
            last = "boxes or goals did not fit"
            continue
        robot = draw.robot(furniture, boxes)
        if robot is None:
            last = "no free start for the humanoid"
            continue
        moves = [MoveSpec(b.name, b.init_fp, b.goal_fp) for b in boxes]
        try:
            plans = plan_moves(robot[:2], [f.footprint for f in furniture], moves, cfg.planner)
        except PlanningError as e:
            last = str(e)
            continue
        return Layout(room, seed, (draw.W, draw.D), robot[:2], robot[2], furniture, boxes, plans)
    raise LucidError(f"layout seed {seed} ({room}, {n_boxes} boxes) found no feasible draw in {ATTEMPTS} attempts "
                     f"(last: {last}); lower tasks.clearance or the box count")
