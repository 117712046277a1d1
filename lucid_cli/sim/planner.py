"""A* guidance on a floor occupancy grid.

The room is a square of `room_size` metres centred on the origin, cut into `grid_cell`-metre cells
(HumanVLA: 12 m x 12 m, 0.2 m cells, 8-connected). Obstacles are floor-plane rectangles
(`Footprint`) dilated by the body radius: a cell is blocked when its centre lies closer than
`body_radius` to an obstacle or to the room's edge. The raw cell path is string-pulled (straight
segments wherever the exact dilated geometry allows) and resampled so consecutive waypoints are
at most `waypoint_spacing` apart.

Targets that sit inside an obstacle (a goal on a table top) are reached through an *approach
cell*: the free cell, connected to the start, nearest the target and within `reach` of it; the
target itself is then appended as the last waypoint (the carried object still has to get there).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy import ndimage

from lucid_cli.errors import LucidError

SQRT2 = math.sqrt(2.0)
# 8-connected moves (di, dj, cost in cells)
_MOVES = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0), (1, 1, SQRT2), (1, -1, SQRT2), (-1, 1, SQRT2), (-1, -1, SQRT2)]


class PlanningError(LucidError):
    """No path: the message names the start, the target and why (`why` alone, for callers that
    phrase their own message)."""

    def __init__(self, msg: str, why: str = ""):
        super().__init__(msg)
        self.why = why or msg


@dataclass(frozen=True)
class Footprint:
    """A rectangle on the floor: centre (x, y) in metres, half sizes (hx, hy), yaw in radians."""

    x: float
    y: float
    hx: float
    hy: float
    yaw: float = 0.0

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Euclidean distance from each (N, 2) point to the rectangle (0 inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = np.asarray(pts, dtype=float) - (self.x, self.y)
        lx = np.abs(c * d[..., 0] + s * d[..., 1]) - self.hx
        ly = np.abs(-s * d[..., 0] + c * d[..., 1]) - self.hy
        return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))

    def gap(self, other: "Footprint") -> float:
        """Edge-to-edge distance to another rectangle; 0 when they touch or overlap."""
        if self.overlap(other) > 0.0:
            return 0.0
        # between disjoint convex polygons the closest pair always involves a vertex
        return float(min(other.distance(self.corners()).min(), self.distance(other.corners()).min()))

    def overlap(self, other: "Footprint") -> float:
        """Penetration depth by the separating-axis test (> 0 only when the interiors overlap)."""
        axes = np.array([[math.cos(a), math.sin(a)] for a in (self.yaw, other.yaw)])
        axes = np.concatenate([axes, axes[:, ::-1] * (-1.0, 1.0)])  # each box's x and y axes
        pa, pb = self.corners() @ axes.T, other.corners() @ axes.T   # (4 corners, 4 axes)
        return float((np.minimum(pa.max(0), pb.max(0)) - np.maximum(pa.min(0), pb.min(0))).min())

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * (self.hx, self.hy)
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + (self.x, self.y)


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's knobs: keys of configs/base.yaml's `tasks:` section (values and sources there)."""

    room_size: float         # m, square side
    grid_cell: float         # m
    body_radius: float       # m, obstacle dilation
    waypoint_spacing: float  # m, largest gap between consecutive waypoints
    reach: float             # m, how far an approach cell may lie from a blocked target
    snap: float              # m, how far a blocked start may be moved to the nearest free cell
    approach_behind: float   # m, how far behind an object (away from its carry path) `pre` turns in to it; 0 = off

    @classmethod
    def from_config(cls, tasks: dict) -> "PlannerConfig":
        """From a loaded `tasks:` section."""
        return cls(**{f: float(tasks[f]) for f in cls.__dataclass_fields__})


def _fmt(xy) -> str:
    return f"({float(xy[0]):.2f}, {float(xy[1]):.2f})"


class OccupancyGrid:
    """Blocked cells of one obstacle set; plan many paths on it."""

    def __init__(self, obstacles: Iterable[Footprint], cfg: PlannerConfig):
        self.cfg = cfg
        self.obstacles = list(obstacles)
        self.n = int(round(cfg.room_size / cfg.grid_cell))
        self.half = cfg.room_size / 2.0
        ij = np.arange(self.n)
        cx = -self.half + (ij + 0.5) * cfg.grid_cell
        gx, gy = np.meshgrid(cx, cx, indexing="ij")
        self.centers = np.stack([gx, gy], axis=-1)  # (n, n, 2), index [i, j] = (x, y)
        ob = self.obstacles
        self._obs = None if not ob else (
            np.array([math.cos(o.yaw) for o in ob]), np.array([math.sin(o.yaw) for o in ob]),
            np.array([[o.x, o.y] for o in ob]), np.array([o.hx for o in ob]), np.array([o.hy for o in ob]))
        self.blocked = ~self.free_points(self.centers)

    def free_points(self, pts: np.ndarray) -> np.ndarray:
        """Exact test on the dilated geometry: True where a body centre may stand."""
        pts = np.asarray(pts, dtype=float)
        r = self.cfg.body_radius
        ok = (np.abs(pts[..., 0]) <= self.half - r) & (np.abs(pts[..., 1]) <= self.half - r)
        if self._obs is None:
            return ok
        c, s, ctr, hx, hy = self._obs
        d = pts[..., None, :] - ctr                      # (..., K, 2)
        lx = np.abs(c * d[..., 0] + s * d[..., 1]) - hx
        ly = np.abs(-s * d[..., 0] + c * d[..., 1]) - hy
        dist = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
        return ok & np.all(dist >= r, axis=-1)

    def cell_of(self, xy) -> tuple[int, int] | None:
        i = int(math.floor((float(xy[0]) + self.half) / self.cfg.grid_cell))
        j = int(math.floor((float(xy[1]) + self.half) / self.cfg.grid_cell))
        if 0 <= i < self.n and 0 <= j < self.n:
            return i, j
        return None

    def center(self, c: tuple[int, int]) -> np.ndarray:
        return self.centers[c[0], c[1]]

    def _neighbours(self, c: tuple[int, int]):
        i, j = c
        for di, dj, cost in _MOVES:
            a, b = i + di, j + dj
            if not (0 <= a < self.n and 0 <= b < self.n) or self.blocked[a, b]:
                continue
            if di and dj and (self.blocked[i + di, j] or self.blocked[i, j + dj]):
                continue  # no corner cutting past a blocked cell
            yield (a, b), cost

    def component(self, start: tuple[int, int]) -> np.ndarray:
        """Cells reachable from a free start cell. With the no-corner-cutting rule a diagonal
        step needs both orthogonal cells free, so 8-connected reachability equals 4-connected
        labelling."""
        labels, _ = ndimage.label(~self.blocked)
        return labels == labels[start]

    def start_cell(self, start_xy) -> tuple[int, int]:
        """The start's cell, or the nearest free cell within `snap` when the start is blocked."""
        c = self.cell_of(start_xy)
        if c is not None and not self.blocked[c]:
            return c
        d = np.linalg.norm(self.centers - np.asarray(start_xy, dtype=float)[:2], axis=-1)
        d[self.blocked] = np.inf
        k = np.unravel_index(int(np.argmin(d)), d.shape)
        if not np.isfinite(d[k]) or d[k] > self.cfg.snap:
            why = f"the start {_fmt(start_xy)} is blocked and no free cell lies within {self.cfg.snap} m"
            raise PlanningError(why, why)
        return int(k[0]), int(k[1])

    def approach_cell(self, target_xy, reachable: np.ndarray, reach: float) -> tuple[int, int] | None:
        """The reachable cell whose centre is nearest the target, if within `reach` of it."""
        d = np.linalg.norm(self.centers - np.asarray(target_xy, dtype=float)[:2], axis=-1)
        d[~reachable] = np.inf
        k = np.unravel_index(int(np.argmin(d)), d.shape)
        if not np.isfinite(d[k]) or d[k] > reach:
            return None
        return int(k[0]), int(k[1])

    def astar(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
        """Shortest 8-connected cell path (octile heuristic), or None."""
        def h(c):
            dx, dy = abs(c[0] - goal[0]), abs(c[1] - goal[1])
            return (dx + dy) + (SQRT2 - 2.0) * min(dx, dy)

        g = {start: 0.0}
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(h(start), 0.0, start)]
        closed = set()
        while heap:
            _, gc, c = heapq.heappop(heap)
            if c in closed:
                continue
            if c == goal:
                path = [c]
                while c in parent:
                    c = parent[c]
                    path.append(c)
                return path[::-1]
            closed.add(c)
            for nb, cost in self._neighbours(c):
                ng = gc + cost
                if ng < g.get(nb, math.inf):
                    g[nb] = ng
                    parent[nb] = c
                    heapq.heappush(heap, (ng + h(nb), ng, nb))
        return None

    def segment_free(self, a, b) -> bool:
        """Whether a body centre can slide straight from a to b (exact dilated geometry)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / (self.cfg.grid_cell * 0.25))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(np.all(self.free_points(a + t * (b - a))))

    def plan(self, start_xy, goal_xy, reach: float = 0.0) -> list[list[float]]:
        """Waypoints from start to goal, excluding the start, ending exactly at the goal.

        reach = 0: the goal itself must be free and connected. reach > 0: otherwise the goal is
        approached through the nearest connected free cell within `reach`, then appended.
        """
        start = np.asarray(start_xy, dtype=float)[:2]
        goal = np.asarray(goal_xy, dtype=float)[:2]
        s = self.start_cell(start)
        reachable = self.component(s)
        g = self.cell_of(goal)
        goal_free = g is not None and bool(reachable[g]) and bool(self.free_points(goal))
        if goal_free:
            target = g
        else:
            target = self.approach_cell(goal, reachable, reach) if reach > 0 else None
            if target is None:
                if reach > 0:
                    why = f"no free cell within {reach} m of it is connected to the start"
                elif not self.free_points(goal):
                    why = f"it lies within {self.cfg.body_radius} m of an obstacle or the room edge"
                else:
                    why = "it is not connected to the start"
                raise PlanningError(f"goal {_fmt(goal)} is unreachable from {_fmt(start)}: {why}", why)
        cells = self.astar(s, target)
        assert cells is not None  # the target lies in the start's component
        pts = [start] + [self.center(c) for c in cells[1:]]
        if goal_free:
            if len(pts) > 1:
                pts[-1] = goal  # end on the goal itself, not its cell centre
            else:
                pts.append(goal)
        out = _resample(self._string_pull(pts), self.cfg.waypoint_spacing)
        if not goal_free:
            out.append(goal)  # carried onto a blocked target (a table top) from its approach cell
        return [[round(float(p[0]), 4), round(float(p[1]), 4)] for p in out]

    def _string_pull(self, pts: list[np.ndarray]) -> list[np.ndarray]:
        """Keep only the corners needed for straight, collision-free segments.
        (A snapped start is blocked, so it only ever connects to its first cell.)"""
        if len(pts) <= 2:
            return pts
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:
            j = i + 1
            while j + 1 < len(pts) and self.segment_free(pts[i], pts[j + 1]):
                j += 1
            out.append(pts[j])
            i = j
        return out


def _resample(corners: Sequence[np.ndarray], spacing: float) -> list[np.ndarray]:
    """Points along the polyline, the start dropped, no gap above `spacing`."""
    out: list[np.ndarray] = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing - 1e-9)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * (k / n))
    return out if out else [np.asarray(corners[-1])]


def plan_path(start_xy, goal_xy, obstacles: Iterable[Footprint], cfg: PlannerConfig | dict, *, reach: float = 0.0) -> list[list[float]]:
    """A* waypoints [[x, y], ...] from start to goal around the obstacles (start excluded, goal last).

    `cfg` is a PlannerConfig or the `tasks` config section. Raises PlanningError when the goal
    cannot be reached (inside an obstacle with reach 0, or cut off from the start).
    """
    if isinstance(cfg, dict):
        cfg = PlannerConfig.from_config(cfg)
    return OccupancyGrid(obstacles, cfg).plan(start_xy, goal_xy, reach=reach)


@dataclass(frozen=True)
class MoveSpec:
    """One object to move: its footprint where it starts and where it must end."""

    name: str
    init: Footprint
    goal: Footprint


def _from_behind(pre: list[list[float]], here, obj: np.ndarray, post: list[list[float]], grid: "OccupancyGrid",
                 behind: float) -> list[list[float]]:
    """`pre` led instead to the point `behind` m from the object on the far side from its carry
    path's first waypoint, then to the object: the humanoid arrives facing the way it will carry
    it. Where that point is blocked or cut off (the object itself an obstacle), `pre` unchanged."""
    out = np.asarray(post[0], dtype=float) - obj
    if np.linalg.norm(out) < 1e-6:
        return pre
    point = obj - behind * out / np.linalg.norm(out)
    try:
        detour = grid.plan(here, point)
    except PlanningError:
        return pre
    return detour + [[round(float(obj[0]), 4), round(float(obj[1]), 4)]]


def plan_moves(robot_xy, fixed: Sequence[Footprint], moves: Sequence[MoveSpec], cfg: PlannerConfig,
               still: Sequence[Footprint] = ()) -> dict[str, dict[str, list[list[float]]]]:
    """`pre` and `post` waypoints for each object, moved one after another in the given order.

    While object k is handled the obstacles are the fixed furniture, the objects not yet moved
    (at their initial footprints), the objects already placed (at their goals) and `still`
    (objects that never move). `pre` starts where the humanoid stands (its initial position,
    then where it put the previous object down) and leads to the object; `post` carries it to
    its goal. With `cfg.approach_behind` > 0, `pre` comes round to the object's far side from its
    carry path first (`_from_behind`). Raises PlanningError naming the object when a leg has no path.
    """
    plans: dict[str, dict[str, list[list[float]]]] = {}
    here = np.asarray(robot_xy, dtype=float)[:2]
    for k, mv in enumerate(moves):
        others = [m.init for m in moves[k + 1:]] + [m.goal for m in moves[:k]]
        grid = OccupancyGrid([*fixed, *still, *others], cfg)
        obj = np.array([mv.init.x, mv.init.y])
        goal = np.array([mv.goal.x, mv.goal.y])
        try:
            post = grid.plan(obj, goal, reach=cfg.reach)
        except PlanningError as e:
            raise PlanningError(f"goal of {mv.name} at {_fmt(goal)} is unreachable from its start {_fmt(obj)}: {e.why}", e.why) from None
        try:
            pre = grid.plan(here, obj, reach=cfg.reach)
        except PlanningError as e:
            raise PlanningError(f"{mv.name} at {_fmt(obj)} cannot be reached from {_fmt(here)}: {e.why}", e.why) from None
        if cfg.approach_behind > 0:
            pre = _from_behind(pre, here, obj, post, OccupancyGrid([*fixed, *still, *others, mv.init], cfg), cfg.approach_behind)
        plans[mv.name] = {"pre": pre, "post": post}
        here = goal  # the humanoid ends beside the placed object (snapped free next time)
    return plans
