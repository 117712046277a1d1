"""Real mocap into the 28-DoF skeleton: DeepMimic .txt, AMASS/SMPL-X .npz and BVH.

- DeepMimic humanoid3d_*.txt (reference/humanoid.md): the same skeleton at 4x scale with
  spherical joints; rotations map exactly (Y-up to Z-up, knee/elbow signs flipped) and each
  spherical joint becomes our three x, y, z hinges by an exact Euler decomposition.
- AMASS .npz (SMPL / SMPL-H / SMPL-X parameters): keys `poses` (T, >= 66) axis-angle per
  joint in SMPL order, `trans` (T, 3), and `mocap_framerate` (or `mocap_frame_rate`). Without
  the body model the joint offsets are unknown, so local rotations are mapped joint by joint
  (spine chain -> abdomen, neck + head -> neck, collar + shoulder -> shoulder, with the T-pose
  arms turned down to our rest pose); a `joints` key (T, >= 22, 3) of SMPL joint positions, when
  present, is used instead through the position retargeter below.
- BVH: offsets and channels give every joint's world position; key joints are found by their
  usual names and retargeted by positions: pelvis and torso frames from the hips, spine and
  shoulders, then analytic IK puts our ankles and wrists where the source's are (scaled by
  limb-length ratios), knees and elbows bending toward the source's.
Every loader grounds the clip (feet on the floor), resamples to the library rate and refuses a
bad file with one line naming it and the problem (ClipError).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import mujoco
import numpy as np

from lucid_cli.motion.clip import Clip, ClipError, resample_qpos
from lucid_cli.motion.skeleton import Skeleton, euler_xyz, rot_x, rot_y, skeleton
from lucid_cli.sim.kinematics import mat_to_quat, quat_to_mat
from lucid_cli.sim import humanoid as H

Y_UP_TO_Z_UP = rot_x(np.pi / 2)  # (x, y, z) Y-up -> (x, -z, y) Z-up


def load_clip(path: str | Path, skill: str = "locomotion", fps: float = 30.0) -> Clip:
    """Load one mocap file by its extension (.txt DeepMimic, .npz AMASS, .bvh)."""
    p = Path(path)
    if not p.exists():
        raise ClipError(f"{p}: file not found; fix the path in motion.sources")
    ext = p.suffix.lower()
    loaders = {".txt": load_deepmimic, ".json": load_deepmimic, ".npz": load_amass, ".bvh": load_bvh}
    if ext not in loaders:
        raise ClipError(f"{p}: unknown motion format {ext!r}; use .txt (DeepMimic), .npz (AMASS) or .bvh")
    try:
        return loaders[ext](p, skill=skill, fps=fps)
    except (ValueError, IndexError, KeyError, TypeError, OSError) as e:  # a malformed file the parser tripped on
        raise ClipError(f"{p}: malformed {ext} file ({type(e).__name__}: {e}); repair or drop the clip") from None


def _finish(name, skill, src_fps, qpos, fps, path) -> Clip:
    if not np.all(np.isfinite(qpos)):
        bad = int(np.argwhere(~np.isfinite(qpos))[0, 0])
        raise ClipError(f"{path}: NaN or inf in frame {bad}; repair or drop the clip")
    sk = skeleton()
    qpos = clamp_to_limits(qpos, sk)
    if abs(src_fps / fps - 1.0) > 1e-3:  # DeepMimic's 0.033332 s frames count as 30 fps
        qpos = resample_qpos(qpos, src_fps, fps)
    qpos = ground(qpos)
    return Clip(name=name, skill=skill, fps=fps, qpos=qpos, source=str(path)).finalize()


def clamp_to_limits(qpos: np.ndarray, sk: Skeleton) -> np.ndarray:
    out = qpos.copy()
    out[:, 7:] = np.clip(out[:, 7:], sk.ranges[:, 0], sk.ranges[:, 1])
    return out


def ground(qpos: np.ndarray) -> np.ndarray:
    """Root-height fix: shift the clip vertically so its feet stand on the floor (the median
    over frames of the lowest foot-sole point goes to z = 0)."""
    m = skeleton().model
    d = mujoco.MjData(m)
    feet = [m.geom("right_foot").id, m.geom("left_foot").id]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    low = np.empty(len(qpos))
    for t, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        low[t] = min(float(np.min(d.geom_xpos[g, 2] + (corners * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3)[2]))
                     for g in feet)
    out = qpos.copy()
    out[:, 2] -= np.median(low)
    return out


# ---------------------------------------------------------------------------------------
# DeepMimic
# ---------------------------------------------------------------------------------------
# frame layout: duration, root pos (3), root rot (4, w x y z), then per joint a quaternion or
# a 1-DoF angle, in this order (reference/humanoid.md)
_DM_JOINTS = (("abdomen", 4), ("neck", 4), ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4),
              ("right_shoulder", 4), ("right_elbow", 1), ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4),
              ("left_shoulder", 4), ("left_elbow", 1))
_DM_FRAME = 1 + 3 + 4 + sum(n for _, n in _DM_JOINTS)  # 44


def deepmimic_path(name: str) -> Path:
    """A clip shipped in pybullet's data folder (the `mocap` extra), e.g. 'walk'."""
    try:
        import pybullet_data
    except ImportError as e:
        raise ClipError("deepmimic clips need the `mocap` extra: pip install 'lucid-mujoco[mocap]' (pybullet)") from e
    return Path(pybullet_data.getDataPath()) / "data" / "motions" / f"humanoid3d_{name}.txt"


def load_deepmimic(path: Path, skill: str = "locomotion", fps: float = 30.0) -> Clip:
    """A DeepMimic humanoid3d clip, mapped exactly onto our skeleton."""
    try:
        doc = json.loads(Path(path).read_text())
        frames = np.asarray(doc["Frames"], dtype=np.float64)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise ClipError(f"{path}: not a DeepMimic clip (JSON with a 'Frames' list of numbers): {e}") from None
    if frames.ndim != 2 or frames.shape[1] != _DM_FRAME:
        raise ClipError(f"{path}: DeepMimic frames have {frames.shape[-1] if frames.ndim == 2 else '?'} numbers, "
                        f"this skeleton needs {_DM_FRAME}; the clip is for another character")
    if len(frames) < 2:
        raise ClipError(f"{path}: only {len(frames)} frame(s); a clip needs at least 2")
    dt = float(frames[0, 0])
    if not np.isfinite(dt) or dt <= 0:
        raise ClipError(f"{path}: frame duration {dt} gives no frame rate; set each frame's first number to its duration")
    if not np.all(np.isfinite(frames)):
        raise ClipError(f"{path}: NaN or inf in frame {int(np.argwhere(~np.isfinite(frames))[0, 0])}; repair or drop the clip")
    sk = skeleton()
    C = Y_UP_TO_Z_UP
    qpos = np.zeros((len(frames), 35))
    prev = None
    for t, fr in enumerate(frames):
        qpos[t, :3] = C @ fr[1:4]
        qpos[t, 3:7] = mat_to_quat(C @ quat_to_mat(fr[4:8]) @ C.T)
        h = np.zeros(28)
        k = 8
        for joint, n in _DM_JOINTS:
            sl = _hinges(joint, sk)
            if n == 4:
                R = C @ quat_to_mat(fr[k:k + 4]) @ C.T
                h[sl] = euler_xyz(R, sk.ranges[sl, 0], sk.ranges[sl, 1], None if prev is None else prev[sl])
            else:
                h[sl] = -fr[k]  # DeepMimic's 1-DoF joints turn about its z, our -y after Y-up -> Z-up
            k += n
        qpos[t, 7:] = h
        prev = h
    return _finish(Path(path).stem, skill, 1.0 / dt, qpos, fps, path)


def _hinges(joint: str, sk: Skeleton) -> slice:
    i = H.JOINT_NAMES.index(joint)
    start, count = H.JOINT_SLICES[i]
    return slice(start, start + count)


# ---------------------------------------------------------------------------------------
# Position retargeting (BVH, AMASS with joint positions)
# ---------------------------------------------------------------------------------------
KEY_JOINTS = ("pelvis", "spine", "neck", "head", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
              "left_ankle", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist")


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _frame_zy(z, y):
    """Rotation with columns (x, y, z): z kept, y made orthogonal to it."""
    z = _unit(z)
    y = _unit(y - np.sum(y * z, axis=-1, keepdims=True) * z)
    return np.stack([np.cross(y, z), y, z], axis=-1)


def retarget_positions(P: dict[str, np.ndarray], toes: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """qpos (T, 35) from world key-joint positions P[name] (T, 3), Z-up, metres.

    Scale: our leg length over the source's; the root goes where the source pelvis goes
    (scaled), each ankle and wrist where the source's is relative to its hip or shoulder
    (scaled by that limb's length ratio)."""
    sk = skeleton()
    T = len(P["pelvis"])
    src_leg = np.median(np.linalg.norm(P["right_hip"] - P["right_knee"], axis=1)
                        + np.linalg.norm(P["right_knee"] - P["right_ankle"], axis=1))
    src_arm = np.median(np.linalg.norm(P["right_shoulder"] - P["right_elbow"], axis=1)
                        + np.linalg.norm(P["right_elbow"] - P["right_wrist"], axis=1))
    if not np.isfinite(src_leg) or src_leg < 1e-3 or not np.isfinite(src_arm) or src_arm < 1e-3:
        raise ClipError("the skeleton's legs or arms have zero length; the joint mapping failed")
    s_leg = sk.legs["right"].reach / src_leg
    s_arm = sk.arms["right"].reach / src_arm
    hip_mid = 0.5 * (P["right_hip"] + P["left_hip"])
    R_root = _frame_zy(P["spine"] - hip_mid, P["left_hip"] - P["right_hip"])
    R_torso = _frame_zy(P["neck"] - P["spine"], P["left_shoulder"] - P["right_shoulder"])
    R_head = _frame_zy(P["head"] - P["neck"], P["left_shoulder"] - P["right_shoulder"])
    qpos = np.zeros((T, 35))
    prev = None
    for t in range(T):
        root = hip_mid[t] * s_leg
        Rr = R_root[t]
        h = np.zeros(28)
        h[sk.abdomen] = euler_xyz(Rr.T @ R_torso[t], sk.ranges[sk.abdomen, 0], sk.ranges[sk.abdomen, 1],
                                  None if prev is None else prev[sk.abdomen])
        h[sk.abdomen] = np.clip(h[sk.abdomen], sk.ranges[sk.abdomen, 0], sk.ranges[sk.abdomen, 1])
        tp, tR = sk.torso_frame(root, Rr, h[sk.abdomen])
        h[sk.neck] = np.clip(euler_xyz(tR.T @ R_head[t], sk.ranges[sk.neck, 0], sk.ranges[sk.neck, 1],
                                       None if prev is None else prev[sk.neck]), sk.ranges[sk.neck, 0], sk.ranges[sk.neck, 1])
        for side in ("right", "left"):
            hip = sk.hip(side, root, Rr)
            ankle = hip + s_leg * (P[f"{side}_ankle"][t] - P[f"{side}_hip"][t])
            knee_dir = P[f"{side}_knee"][t] - 0.5 * (P[f"{side}_hip"][t] + P[f"{side}_ankle"][t])
            fwd = (toes[side][t] - P[f"{side}_ankle"][t]) if toes else Rr[:, 0]
            foot_R = _flat_foot(fwd)
            sk.solve_leg(side, root, Rr, ankle, foot_R, h, prev, pole=knee_dir)
            sh = sk.shoulder(side, tp, tR)
            wrist = sh + s_arm * (P[f"{side}_wrist"][t] - P[f"{side}_shoulder"][t])
            elbow_dir = P[f"{side}_elbow"][t] - 0.5 * (P[f"{side}_shoulder"][t] + P[f"{side}_wrist"][t])
            sk.solve_arm(side, tp, tR, wrist, -elbow_dir, h, prev)
        qpos[t] = Skeleton.qpos(root, Rr, h)
        prev = h
    return qpos


def _flat_foot(fwd):
    """A foot frame pointing along fwd's floor projection, sole level."""
    yaw = np.arctan2(fwd[1], fwd[0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


# ---------------------------------------------------------------------------------------
# AMASS / SMPL
# ---------------------------------------------------------------------------------------
# SMPL body joint order (first 22 of SMPL, SMPL-H and SMPL-X)
SMPL_JOINTS = ("pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle",
               "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head",
               "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")
# SMPL's canonical body frame is x left, y up, z forward; ours is x forward, y left, z up
_SMPL_TO_OURS = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])


def _axis_angle_mats(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices (Rodrigues)."""
    theta = np.linalg.norm(aa, axis=-1, keepdims=True)
    k = aa / np.maximum(theta, 1e-12)
    K = np.zeros(aa.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    th = theta[..., None]
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def load_amass(path: Path, skill: str = "locomotion", fps: float = 30.0) -> Clip:
    """An AMASS-style SMPL parameter file (see the module docstring for the keys)."""
    try:
        z = np.load(path, allow_pickle=False)
        keys = set(z.files)
    except Exception as e:  # noqa: BLE001 - any unreadable file is the same user error
        raise ClipError(f"{path}: not a readable .npz ({type(e).__name__}: {e})") from None
    missing = {"poses", "trans"} - keys
    if missing:
        raise ClipError(f"{path}: AMASS file lacks {', '.join(sorted(missing))}; it needs poses, trans and mocap_framerate")
    rate_key = next((k for k in ("mocap_framerate", "mocap_frame_rate", "fps") if k in keys), None)
    if rate_key is None:
        raise ClipError(f"{path}: no frame rate (mocap_framerate); add it to the file")
    src_fps = float(z[rate_key])
    if not np.isfinite(src_fps) or src_fps <= 0:
        raise ClipError(f"{path}: frame rate {src_fps} is not positive")
    poses, trans = np.asarray(z["poses"], np.float64), np.asarray(z["trans"], np.float64)
    if poses.ndim != 2 or poses.shape[1] < 66 or trans.shape != (len(poses), 3):
        raise ClipError(f"{path}: poses {poses.shape} / trans {trans.shape} do not map onto the 22 SMPL body joints")
    if len(poses) < 2:
        raise ClipError(f"{path}: only {len(poses)} frame(s); a clip needs at least 2")
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(trans))):
        bad = int(np.argwhere(~np.isfinite(np.concatenate([poses[:, :66], trans], 1)))[0, 0])
        raise ClipError(f"{path}: NaN or inf in frame {bad}; repair or drop the clip")
    if "joints" in keys:
        J = np.asarray(z["joints"], np.float64)
        if J.ndim != 3 or J.shape[0] != len(poses) or J.shape[1] < 22:
            raise ClipError(f"{path}: joints {J.shape} is not (T, >=22, 3) SMPL joint positions")
        P = {n: J[:, i] for i, n in enumerate(SMPL_JOINTS)}
        P = {"pelvis": P["pelvis"], "spine": P["spine3"], "neck": P["neck"], "head": P["head"],
             **{f"{s}_{j}": P[f"{s}_{j}"] for s in ("right", "left") for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")}}
        toes = {s: J[:, SMPL_JOINTS.index(f"{s}_foot")] for s in ("right", "left")}
        qpos = retarget_positions(P, toes)
    else:
        qpos = _amass_rotations(poses[:, :66].reshape(-1, 22, 3), trans)
    return _finish(Path(path).stem, skill, src_fps, qpos, fps, path)


def _amass_rotations(aa: np.ndarray, trans: np.ndarray) -> np.ndarray:
    sk = skeleton()
    R = _axis_angle_mats(aa)  # (T, 22, 3, 3) local rotations in SMPL's aligned frames
    Pm = _SMPL_TO_OURS
    J = {n: i for i, n in enumerate(SMPL_JOINTS)}
    loc = lambda t, n: Pm @ R[t, J[n]] @ Pm.T  # noqa: E731 - a local rotation in our axes
    qpos = np.zeros((len(aa), 35))
    prev = None
    for t in range(len(aa)):
        h = np.zeros(28)

        def put(joint, M):
            sl = _hinges(joint, sk)
            ang = euler_xyz(M, sk.ranges[sl, 0], sk.ranges[sl, 1], None if prev is None else prev[sl])
            h[sl] = np.clip(ang, sk.ranges[sl, 0], sk.ranges[sl, 1])

        def hinge_y(joint, M, rest=np.eye(3)):
            v = rest.T @ M @ rest @ np.array([0, 0, -1.0])
            sl = _hinges(joint, sk)
            h[sl] = np.clip(np.arctan2(-v[0], -v[2]), sk.ranges[sl, 0], sk.ranges[sl, 1])

        put("abdomen", loc(t, "spine1") @ loc(t, "spine2") @ loc(t, "spine3"))
        put("neck", loc(t, "neck") @ loc(t, "head"))
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            rest = rot_x(sgn * np.pi / 2)  # our hanging arm -> SMPL's T-pose arm
            put(f"{side}_shoulder", loc(t, f"{side}_collar") @ loc(t, f"{side}_shoulder") @ rest)
            hinge_y(f"{side}_elbow", loc(t, f"{side}_elbow"), rest)
            put(f"{side}_hip", loc(t, f"{side}_hip"))
            hinge_y(f"{side}_knee", loc(t, f"{side}_knee"))
            put(f"{side}_ankle", loc(t, f"{side}_ankle"))
        root_R = R[t, 0] @ Pm.T  # AMASS's world is Z-up already
        qpos[t] = Skeleton.qpos(trans[t], root_R, h)
        prev = h
    return qpos


# ---------------------------------------------------------------------------------------
# BVH
# ---------------------------------------------------------------------------------------
# usual joint names of common BVH rigs (CMU, Mixamo, LAFAN, Truebones), lower-cased, no prefix
_BVH_NAMES = {
    "pelvis": ("hips", "hip", "pelvis", "root"),
    "spine": ("spine2", "spine1", "chest", "spine", "upperchest", "chest2"),
    "neck": ("neck", "neck1"),
    "head": ("head",),
    **{f"{s}_{j}": tuple(f"{p}{n}" for p in pre for n in names)
       for s, pre in (("right", ("right", "r", "r_")), ("left", ("left", "l", "l_")))
       for j, names in (("hip", ("upleg", "thigh", "hip", "upperleg")), ("knee", ("leg", "shin", "knee", "lowerleg", "calf")),
                        ("ankle", ("foot", "ankle")), ("toe", ("toebase", "toe", "toes", "toe_end")),
                        ("shoulder", ("arm", "upperarm", "shoulder", "humerus")), ("elbow", ("forearm", "lowerarm", "elbow")),
                        ("wrist", ("hand", "wrist")))},
}


def _parse_bvh(path: Path):
    text = Path(path).read_text(errors="replace")
    if "HIERARCHY" not in text or "MOTION" not in text:
        raise ClipError(f"{path}: not a BVH file (no HIERARCHY / MOTION sections)")
    head, motion = text.split("MOTION", 1)
    tokens = head.replace("{", " { ").replace("}", " } ").split()
    joints, stack, i = [], [], 0
    while i < len(tokens):
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            joints.append({"name": tokens[i + 1], "parent": stack[-1] if stack else -1, "offset": None, "channels": []})
            i += 2
            continue
        if tok == "End":  # End Site: a leaf without channels
            joints.append({"name": f"{joints[stack[-1]]['name']}_end", "parent": stack[-1], "offset": None, "channels": [], "end": True})
            i += 2
            continue
        if tok == "{":
            stack.append(len(joints) - 1)
        elif tok == "}":
            stack.pop()
        elif tok == "OFFSET":
            joints[stack[-1]]["offset"] = np.array([float(x) for x in tokens[i + 1:i + 4]])
            i += 4
            continue
        elif tok == "CHANNELS":
            n = int(tokens[i + 1])
            joints[stack[-1]]["channels"] = tokens[i + 2:i + 2 + n]
            i += 2 + n
            continue
        i += 1
    m_frames = re.search(r"Frames:\s*(\d+)", motion)
    m_time = re.search(r"Frame Time:\s*([-+0-9.eE]+)", motion)
    if not m_frames or not m_time:
        raise ClipError(f"{path}: BVH MOTION section lacks 'Frames:' or 'Frame Time:'")
    frame_time = float(m_time.group(1))
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise ClipError(f"{path}: Frame Time {frame_time} gives no frame rate; it must be positive")
    body = motion[m_time.end():].split()
    n_ch = sum(len(j["channels"]) for j in joints)
    try:
        data = np.array([float(x) for x in body], dtype=np.float64)
    except ValueError:
        raise ClipError(f"{path}: BVH motion data holds non-numbers") from None
    n = int(m_frames.group(1))
    if n_ch == 0 or data.size < n * n_ch or n < 2:
        raise ClipError(f"{path}: BVH has {data.size} values for {n} frames of {n_ch} channels; truncated or empty")
    return joints, data[:n * n_ch].reshape(n, n_ch), frame_time


def _bvh_world_positions(joints, data) -> np.ndarray:
    T = len(data)
    pos = np.zeros((T, len(joints), 3))
    rot = np.zeros((T, len(joints), 3, 3))
    col = 0
    axes = {"X": rot_x, "Y": rot_y, "Z": lambda a: np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])}
    for j, jt in enumerate(joints):
        ch = jt["channels"]
        vals = data[:, col:col + len(ch)]
        col += len(ch)
        local_t = np.repeat(jt["offset"][None], T, axis=0)
        local_R = np.repeat(np.eye(3)[None], T, axis=0)
        for k, c in enumerate(ch):
            if c.endswith("position"):
                local_t[:, "XYZ".index(c[0])] = vals[:, k]
        rot_ch = [(k, c[0]) for k, c in enumerate(ch) if c.endswith("rotation")]
        for t in range(T):
            R = np.eye(3)
            for k, ax in rot_ch:  # BVH applies rotations in channel order (intrinsic)
                R = R @ axes[ax](np.radians(vals[t, k]))
            local_R[t] = R
        if jt["parent"] < 0:
            if not any(c.endswith("position") for c in ch):
                local_t = np.repeat(jt["offset"][None], T, axis=0)
            pos[:, j], rot[:, j] = local_t, local_R
        else:
            p = jt["parent"]
            pos[:, j] = pos[:, p] + np.einsum("tij,tj->ti", rot[:, p], local_t)
            rot[:, j] = rot[:, p] @ local_R
    return pos


def _bvh_key_joints(joints, path) -> dict[str, int]:
    names = {}
    for j, jt in enumerate(joints):
        if jt.get("end"):
            continue
        n = jt["name"].lower().split(":")[-1].replace(" ", "")
        names.setdefault(n, j)
    found, missing = {}, []
    for key, options in _BVH_NAMES.items():
        hit = next((names[o] for o in options if o in names), None)
        if hit is None and key == "spine":
            hit = next((names[o] for o in names if o.startswith("spine")), None)
        if hit is None and key.endswith("_toe"):
            continue
        if hit is None:
            missing.append(key)
        else:
            found[key] = hit
    if missing:
        raise ClipError(f"{path}: cannot map the skeleton onto ours, no joint for {', '.join(missing)} "
                        f"(joints: {', '.join(jt['name'] for jt in joints if not jt.get('end'))[:200]})")
    return found


def load_bvh(path: Path, skill: str = "locomotion", fps: float = 30.0, units_per_metre: float | None = None,
             y_up: bool = True) -> Clip:
    """A BVH clip retargeted by joint positions. Units are guessed from the leg length
    (centimetres if legs are longer than 5 units) unless given; BVH is Y-up by convention."""
    joints, data, frame_time = _parse_bvh(path)
    if not np.all(np.isfinite(data)):
        raise ClipError(f"{path}: NaN or inf in frame {int(np.argwhere(~np.isfinite(data))[0, 0])}; repair or drop the clip")
    idx = _bvh_key_joints(joints, path)
    pos = _bvh_world_positions(joints, data)
    if y_up:
        pos = pos @ Y_UP_TO_Z_UP.T
    P = {k: pos[:, i] for k, i in idx.items() if not k.endswith("_toe")}
    leg = np.median(np.linalg.norm(P["right_hip"] - P["right_ankle"], axis=1))
    scale = 1.0 / units_per_metre if units_per_metre else (0.01 if leg > 5 else 1.0)
    P = {k: v * scale for k, v in P.items()}
    toes = {s: pos[:, idx[f"{s}_toe"]] * scale for s in ("right", "left")} if all(f"{s}_toe" in idx for s in ("right", "left")) else None
    qpos = retarget_positions(P, toes)
    return _finish(Path(path).stem, skill, 1.0 / frame_time, qpos, fps, path)
