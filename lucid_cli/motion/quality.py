"""Physical plausibility of a clip, measured on the MJCF by forward kinematics.

- foot skating: horizontal speed of the foot-box corners that touch the floor (height under
  CONTACT_HEIGHT in two consecutive frames); a planted foot scores 0, a foot rolling about an
  edge scores 0 too, a sliding foot does not.
- floor penetration: how far the lowest point of any humanoid geom (or the box) goes below z = 0.
- joint limits: hinge samples outside the MJCF ranges, and the worst excess.
- hand-to-box gap: while the clip says the box is held, |distance from each hand sphere's
  surface to the box surface|.
- balance: in quasi-static frames (both feet flat, root under 0.2 m/s) how far the centre of
  mass, a held box included, projects outside the feet's support polygon.
- body-box penetration: the deepest overlap of any other humanoid geom with the box or the
  support surface (MuJoCo's collision detection on the MJCF plus the two boxes).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from lucid_cli.motion.clip import Clip
from lucid_cli.motion.skeleton import humanoid_model
from lucid_cli.sim.kinematics import quat_to_mat
from lucid_cli.sim import humanoid as H

CONTACT_HEIGHT = 0.01  # m; a foot corner this close to the floor is in contact
BOX_DENSITY = 100.0  # kg/m^3, the movable boxes' density (sim.box_density, TokenHSI)
# Bounds the procedural clips are held to (issue 4): tests assert them, the stage reports them.
BOUNDS = {"foot_skate_max": 0.05, "penetration_max": 0.01, "limit_violations": 0, "hand_gap_max": 0.01,
          "body_box_penetration_max": 0.01, "com_outside_support_max": 0.005}

_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


def lowest_points(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    """(ngeom,) height of each sphere, capsule and box geom's lowest point (others: +inf)."""
    t, size = m.geom_type, m.geom_size
    z = d.geom_xpos[:, 2]
    Rz = d.geom_xmat.reshape(-1, 3, 3)[:, 2, :]  # world z row: each local axis's z component
    out = np.full(m.ngeom, np.inf)
    sph = t == mujoco.mjtGeom.mjGEOM_SPHERE
    cap = t == mujoco.mjtGeom.mjGEOM_CAPSULE
    box = t == mujoco.mjtGeom.mjGEOM_BOX
    out[sph] = z[sph] - size[sph, 0]
    out[cap] = z[cap] - np.abs(Rz[cap, 2]) * size[cap, 1] - size[cap, 0]
    out[box] = z[box] - np.sum(np.abs(Rz[box]) * size[box], axis=1)
    return out


@functools.cache
def _contact_model():
    """The humanoid plus a mocap box and a mocap support surface, for body-box penetration."""
    spec = H.humanoid_spec()
    for name in ("ref_box", "ref_surface"):
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[0, 0, -50])
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], contype=1, conaffinity=1)
    m = spec.compile()
    return m, mujoco.MjData(m)


def _body_box_penetration(clip: Clip) -> float:
    """Deepest overlap (m) of any non-hand humanoid geom with the box or the support surface."""
    m, d = _contact_model()
    box, surf = m.geom("ref_box").id, m.geom("ref_surface").id
    hands = {m.geom("right_hand").id, m.geom("left_hand").id}
    m.geom_size[box] = 0.5 * clip.box_size
    m.geom_rbound[box] = float(np.linalg.norm(0.5 * clip.box_size))
    if clip.surface:
        s = clip.surface
        half = np.array([0.5 * s["size"][0], 0.5 * s["size"][1], 0.5 * s["height"]])
        m.geom_size[surf], m.geom_rbound[surf] = half, float(np.linalg.norm(half))
    worst = 0.0
    for t in range(clip.num_frames):
        d.qpos[:35] = clip.qpos[t]
        d.mocap_pos[0], d.mocap_quat[0] = clip.box_pos[t], clip.box_quat[t]
        if clip.surface:
            d.mocap_pos[1] = [clip.surface["center"][0], clip.surface["center"][1], 0.5 * clip.surface["height"]]
        else:
            d.mocap_pos[1] = [0, 0, -50]
        mujoco.mj_fwdPosition(m, d)
        for c in d.contact[:d.ncon]:
            pair = {int(c.geom1), int(c.geom2)}
            if pair & {box, surf} and not pair & hands and len(pair - {box, surf}) == 1:
                worst = max(worst, float(-c.dist))
    return worst


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, Andrew's monotone chain."""
    pts = sorted(map(tuple, np.round(points, 9)))
    if len(pts) < 3:
        return np.array(pts)

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def _outside(poly: np.ndarray, p: np.ndarray) -> float:
    """How far (m) point p lies outside the convex counter-clockwise polygon (0 inside)."""
    if len(poly) < 3:
        return float(np.min(np.linalg.norm(poly - p, axis=1))) if len(poly) else np.inf
    edges = list(zip(poly, np.roll(poly, -1, axis=0)))
    if all((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0 for a, b in edges):
        return 0.0
    dist = []
    for a, b in edges:
        e = b - a
        u = np.clip(np.dot(p - a, e) / max(np.dot(e, e), 1e-12), 0.0, 1.0)
        dist.append(np.linalg.norm(p - (a + u * e)))
    return float(min(dist))


def clip_quality(clip: Clip) -> dict:
    """Quality metrics of one clip (floats, SI units; counts as ints)."""
    m = humanoid_model()
    d = mujoco.MjData(m)
    feet = [m.geom("right_foot").id, m.geom("left_foot").id]
    hands = [m.geom("right_hand").id, m.geom("left_hand").id]
    T = clip.num_frames
    corners = np.zeros((T, 2, 8, 3))
    hand_pos = np.zeros((T, 2, 3))
    lowest = np.inf
    com = np.zeros((T, 3))
    for t in range(T):
        d.qpos[:] = clip.qpos[t]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        com[t] = d.subtree_com[1]
        lowest = min(lowest, float(np.min(lowest_points(m, d))))
        for i, g in enumerate(feet):
            R = d.geom_xmat[g].reshape(3, 3)
            corners[t, i] = d.geom_xpos[g] + (_CORNERS * m.geom_size[g]) @ R.T
        for i, g in enumerate(hands):
            hand_pos[t, i] = d.geom_xpos[g]
    # foot skating over corners in contact at both ends of a frame interval
    contact = (corners[:-1, ..., 2] < CONTACT_HEIGHT) & (corners[1:, ..., 2] < CONTACT_HEIGHT)
    speed = np.linalg.norm(corners[1:, ..., :2] - corners[:-1, ..., :2], axis=-1) * clip.fps
    skate = speed[contact]
    # quasi-static balance: with both feet down and the root slow, the centre of mass (with a
    # held box, 100 kg/m^3) projects inside the feet's support polygon
    total = float(np.sum(m.body_mass))
    box_mass = BOX_DENSITY * float(np.prod(clip.box_size)) if clip.has_box else 0.0
    outside = []
    for t in range(T - 1):
        down = contact[min(t, T - 2)]
        if down[0].sum() < 3 or down[1].sum() < 3 or np.linalg.norm(clip.qvel[t, :2]) > 0.2:
            continue
        c = com[t, :2]
        if clip.has_box and clip.held[t]:
            c = (total * c + box_mass * clip.box_pos[t, :2]) / (total + box_mass)
        outside.append(_outside(_hull(corners[t][down].reshape(-1, 3)[:, :2]), c))
    ranges = m.jnt_range[1:]
    hinges = clip.qpos[:, 7:]
    excess = np.maximum(ranges[:, 0] - hinges, 0) + np.maximum(hinges - ranges[:, 1], 0)
    out = {
        "frames": T,
        "seconds": round(clip.duration, 3),
        "foot_skate_mean": float(skate.mean()) if skate.size else 0.0,
        "foot_skate_max": float(skate.max()) if skate.size else 0.0,
        "foot_contact_frac": float(contact.any(axis=-1).mean()),
        "penetration_max": float(max(0.0, -lowest)),
        "com_outside_support_max": float(max(outside)) if outside else 0.0,
        "limit_violations": int(np.sum(excess > 1e-6)),
        "limit_excess_max_deg": float(np.degrees(excess.max())),
        "root_height_mean": float(clip.qpos[:, 2].mean()),
        "root_speed_mean": float(np.linalg.norm(clip.qvel[:, :2], axis=1).mean()),
    }
    if clip.has_box:
        half = 0.5 * clip.box_size
        r_hand = float(m.geom_size[hands[0], 0])
        box_low = np.inf
        gaps = []
        for t in range(T):
            R = quat_to_mat(clip.box_quat[t])
            box_low = min(box_low, float(np.min(clip.box_pos[t, 2] + (_CORNERS * half) @ R.T[:, 2])))
            if clip.held[t]:
                for i in range(2):
                    local = R.T @ (hand_pos[t, i] - clip.box_pos[t])
                    q = np.abs(local) - half
                    sdf = np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0.0)
                    gaps.append(abs(sdf - r_hand))
        out["penetration_max"] = max(out["penetration_max"], max(0.0, -box_low))
        out["held_frac"] = float(np.mean(clip.held))
        out["hand_gap_mean"] = float(np.mean(gaps)) if gaps else 0.0
        out["hand_gap_max"] = float(np.max(gaps)) if gaps else 0.0
        out["box_travel"] = float(np.linalg.norm(clip.box_pos[-1] - clip.box_pos[0]))
        out["body_box_penetration_max"] = _body_box_penetration(clip)
    return out


def within_bounds(q: dict) -> list[str]:
    """The names of the BOUNDS a clip's metrics break (empty when it is plausible)."""
    bad = []
    for k, bound in BOUNDS.items():
        if k in q and q[k] > bound:
            bad.append(f"{k}={q[k]:.4g} > {bound}")
    return bad


def library_metrics(lib, skipped: list[dict], history: int) -> dict:
    """The `motion` stage's manifest metrics: totals, worst-case quality over the procedural
    clips (the ones held to BOUNDS), and every clip's own metrics."""
    per_clip = {c.name: q for c, q in zip(lib.clips, lib.quality)}
    proc = [q for c, q in zip(lib.clips, lib.quality) if c.source == "procedural"]
    out = {
        "clips": len(lib.clips),
        "frames": int(lib.lengths.sum()),
        "seconds": round(float(lib.lengths.sum() / lib.fps), 2),
        "skills": {s: int(sum(c.skill == s for c in lib.clips)) for s in lib.skills},
        "amp_window": [history, 125],
        "skipped": skipped,
    }
    if proc:
        worst = {k: max(q.get(k, 0.0) for q in proc) for k in BOUNDS}
        out["procedural_worst"] = worst
        out["procedural_within_bounds"] = not any(within_bounds(q) for q in proc)
    out["per_clip"] = per_clip
    return _rounded(out)


def _rounded(x, digits: int = 6):
    """Floats rounded for a readable manifest (tiny IK residuals print as 0)."""
    if isinstance(x, float):
        return round(x, digits)
    if isinstance(x, dict):
        return {k: _rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v, digits) for v in x]
    return x
