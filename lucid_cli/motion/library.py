"""The motion library: labelled clips, reference-state sampling and AMP demo windows.

Files (in the `motion` artifact):
  motion_library.npz  per-frame arrays of all clips, concatenated: qpos (N, 35), qvel (N, 34),
                      amp (N, 125) float32, box_pos (N, 3), box_quat (N, 4) wxyz, box_vel (N, 6),
                      held (N,) bool; clip_start (C,), clip_len (C,)
  motion_index.json   one entry per clip (name, skill, fps, frames, source, box size, surface,
                      quality metrics, first row), the AMP layout and the skipped inputs

AMP features are computed by lucid_cli.motion.amp_features, the function the env uses, on each
frame's (qpos, qvel): a simulated state equal to a clip frame has the clip's features.
Demo windows are `history` consecutive frames of one clip, oldest first, flattened.
Clips without a box store NaN box rows; `has_box` tells them apart.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lucid_cli.errors import ArtifactError
from lucid_cli.motion.amp_features import AMP_FEATURE_DIM, AMP_LAYOUT, amp_features_from_qpos
from lucid_cli.motion.clip import SKILLS, Clip
from lucid_cli.sim import kinematics as K

NPZ, INDEX = "motion_library.npz", "motion_index.json"


@dataclass
class RSIStates:
    """n reference states for reset (world frame, wxyz quaternions); see MotionLibrary.sample_states."""

    qpos: np.ndarray  # (n, 35)
    qvel: np.ndarray  # (n, 34)
    box_pos: np.ndarray  # (n, 3), NaN where has_box is False
    box_quat: np.ndarray  # (n, 4)
    box_vel: np.ndarray  # (n, 6): linear world, angular body frame
    box_size: np.ndarray  # (n, 3), NaN without a box
    has_box: np.ndarray  # (n,) bool
    held: np.ndarray  # (n,) bool: both hands on the box in this frame
    surface_height: np.ndarray  # (n,) m; 0 = the box rests on the floor (or no box)
    skill: np.ndarray  # (n,) int, index into SKILLS
    clip: np.ndarray  # (n,) int
    frame: np.ndarray  # (n,) int
    amp_history: np.ndarray  # (n, history, 125) float32: the clip's features up to this frame, oldest first


class MotionLibrary:
    def __init__(self, clips: list[Clip], features: list[np.ndarray] | None = None, quality: list[dict] | None = None):
        if not clips:
            raise ArtifactError("the motion library is empty: no clip loaded; check motion.sources")
        self.clips = clips
        self.features = features if features is not None else [clip_features(c) for c in clips]
        self.quality = quality if quality is not None else [{} for _ in clips]
        self.skill_ids = np.array([SKILLS.index(c.skill) for c in clips])
        self.lengths = np.array([c.num_frames for c in clips])
        self.fps = float(clips[0].fps)
        self._flat = self._starts = None  # built on the first `windows` call

    # -- queries ---------------------------------------------------------------------------
    @property
    def skills(self) -> list[str]:
        return [s for s in SKILLS if s in {c.skill for c in self.clips}]

    def clip_ids(self, skills=None) -> np.ndarray:
        if skills is None:
            return np.arange(len(self.clips))
        wanted = [SKILLS.index(s) if isinstance(s, str) else int(s) for s in ([skills] if isinstance(skills, (str, int)) else skills)]
        ids = np.nonzero(np.isin(self.skill_ids, wanted))[0]
        if len(ids) == 0:
            raise ArtifactError(f"the motion library has no clip of skill(s) {skills}; it holds {', '.join(self.skills)}")
        return ids

    def sample_frames(self, n: int, rng: np.random.Generator, skills=None, min_frame: int = 0, box_size=None,
                      tail: float = 0.0):
        """(clip, frame) pairs: a clip uniformly among those of `skills`, then a frame uniformly
        in [min_frame, length) (clamped for short clips), or with `tail` > 0 in the clip's last
        `tail` seconds. With `box_size` (scalar or (n,), m), each draw is among the box clips
        whose largest side is nearest that size."""
        ids = self.clip_ids(skills)
        if box_size is None:
            clip = ids[rng.integers(0, len(ids), size=n)]
        else:
            boxed = np.array([i for i in ids if self.clips[i].has_box])
            if len(boxed) == 0:
                raise ArtifactError(f"no clip of skill(s) {skills} holds a box; drop box_size or add box clips")
            sides = np.array([float(np.max(self.clips[i].box_size)) for i in boxed])
            want = np.broadcast_to(np.asarray(box_size, dtype=np.float64), (n,))
            clip = np.empty(n, dtype=int)
            for k in range(n):
                gap = np.abs(sides - want[k])
                near = boxed[gap <= gap.min() + 1e-9]
                clip[k] = near[rng.integers(0, len(near))]
        lo = np.minimum(min_frame, self.lengths[clip] - 1)
        if tail > 0:
            lo = np.maximum(lo, self.lengths[clip] - max(1, int(round(tail * self.fps))))
        frame = lo + (rng.random(n) * (self.lengths[clip] - lo)).astype(int)
        return clip, np.minimum(frame, self.lengths[clip] - 1)

    def window(self, clip: int, end: int, history: int) -> np.ndarray:
        """(history, 125) features of frames end-history+1 .. end, oldest first; frames before
        the clip's start repeat its first frame."""
        return self.windows(np.array([clip]), np.array([end]), history)[0]

    def windows(self, clip: np.ndarray, end: np.ndarray, history: int) -> np.ndarray:
        """(n, history, 125): `window` for each (clip, end) pair, in one gather (the discriminator
        draws thousands per update)."""
        if self._flat is None:  # every clip's features end to end, and where each clip starts
            self._flat = np.concatenate(self.features)
            self._starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        frames = np.clip(np.asarray(end)[:, None] + np.arange(1 - history, 1), 0, None)
        return self._flat[self._starts[np.asarray(clip)][:, None] + frames]

    def demo_windows(self, n: int, rng: np.random.Generator, history: int = 10, skills=None) -> np.ndarray:
        """(n, history * 125) float32 reference windows for the discriminator, oldest step first."""
        clip, end = self.sample_frames(n, rng, skills, min_frame=history - 1)
        return self.windows(clip, end, history).reshape(n, -1)

    def demo_sampler(self, history: int = 10, skills=None, seed: int = 0):
        """`sampler(n) -> torch.Tensor (n, history * 125)`, what llc.amp_ppo.attach_demo takes."""
        import torch

        rng = np.random.default_rng(seed)

        def sampler(n: int):
            return torch.from_numpy(self.demo_windows(n, rng, history, skills))

        sampler.rng = rng  # its random stream, saved for an exact resume (lucid_cli/llc/resume.py)
        return sampler

    def sample_states(self, n: int, rng: np.random.Generator, skills=None, history: int = 10,
                      box_size=None, tail: float = 0.0) -> RSIStates:
        """Reference-state init: n random frames of random clips of `skills` (nearest in box size
        when `box_size` is given; in their last `tail` seconds when > 0), with the box's state
        and the AMP history that led there (for refilling the env's window)."""
        clip, frame = self.sample_frames(n, rng, skills, box_size=box_size, tail=tail)
        return self.states_at(clip, frame, history)

    def states_at(self, clip: np.ndarray, frame: np.ndarray, history: int = 10) -> RSIStates:
        n = len(clip)
        out = RSIStates(
            qpos=np.zeros((n, 35)), qvel=np.zeros((n, 34)), box_pos=np.full((n, 3), np.nan),
            box_quat=np.full((n, 4), np.nan), box_vel=np.full((n, 6), np.nan), box_size=np.full((n, 3), np.nan),
            has_box=np.zeros(n, bool), held=np.zeros(n, bool), surface_height=np.zeros(n),
            skill=self.skill_ids[clip].copy(), clip=np.asarray(clip).copy(), frame=np.asarray(frame).copy(),
            amp_history=np.zeros((n, history, AMP_FEATURE_DIM), np.float32))
        for i, (c, f) in enumerate(zip(clip, frame)):
            cl = self.clips[c]
            out.qpos[i], out.qvel[i] = cl.qpos[f], cl.qvel[f]
            out.amp_history[i] = self.window(c, f, history)
            if cl.has_box:
                out.has_box[i] = True
                out.box_pos[i], out.box_quat[i], out.box_vel[i] = cl.box_pos[f], cl.box_quat[f], cl.box_vel[f]
                out.box_size[i] = cl.box_size
                out.held[i] = cl.held[f]
                out.surface_height[i] = (cl.surface or {}).get("height", 0.0)
        return out

    def rsi_sampler(self, skills=None, history: int = 10):
        """`sampler(n, rng) -> RSIStates`, the env's reference-state-init hook."""

        def sampler(n: int, rng: np.random.Generator) -> RSIStates:
            return self.sample_states(n, rng, skills, history)

        return sampler

    # -- files -----------------------------------------------------------------------------
    def save(self, folder: Path, skipped: list[dict] | None = None) -> dict:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        N = int(self.lengths.sum())
        cat = lambda f: np.concatenate([f(c) for c in self.clips])  # noqa: E731
        nan = lambda c, k: np.full((c.num_frames, k), np.nan)  # noqa: E731
        arrays = {
            "qpos": cat(lambda c: c.qpos), "qvel": cat(lambda c: c.qvel),
            "amp": np.concatenate(self.features).astype(np.float32),
            "box_pos": cat(lambda c: c.box_pos if c.has_box else nan(c, 3)),
            "box_quat": cat(lambda c: c.box_quat if c.has_box else nan(c, 4)),
            "box_vel": cat(lambda c: c.box_vel if c.has_box else nan(c, 6)),
            "held": cat(lambda c: c.held if c.has_box else np.zeros(c.num_frames, bool)),
            "clip_start": np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64),
            "clip_len": self.lengths.astype(np.int64),
        }
        assert arrays["qpos"].shape[0] == N
        np.savez_compressed(folder / NPZ, **arrays)
        index = {
            "format": 1,
            "fps": self.fps,
            "skills": list(SKILLS),
            "amp_feature_dim": AMP_FEATURE_DIM,
            "amp_layout": AMP_LAYOUT,
            "frames": N,
            "clips": [{
                "name": c.name, "skill": c.skill, "fps": c.fps, "frames": c.num_frames, "source": c.source,
                "start": int(arrays["clip_start"][i]),
                "box_size": None if not c.has_box else [float(v) for v in c.box_size],
                "surface": c.surface, "quality": self.quality[i],
            } for i, c in enumerate(self.clips)],
            "skipped": skipped or [],
        }
        (folder / INDEX).write_text(json.dumps(index, indent=1))
        return index

    @classmethod
    def load(cls, folder: Path) -> "MotionLibrary":
        folder = Path(folder)
        if not (folder / NPZ).exists() or not (folder / INDEX).exists():
            raise ArtifactError(f"{folder} holds no motion library ({NPZ} + {INDEX}); run `lucid run --stage motion`")
        index = json.loads((folder / INDEX).read_text())
        with np.load(folder / NPZ) as z:
            a = {k: z[k] for k in z.files}
        clips, feats, quality = [], [], []
        for i, e in enumerate(index["clips"]):
            s, n = int(a["clip_start"][i]), int(a["clip_len"][i])
            sl = slice(s, s + n)
            c = Clip(name=e["name"], skill=e["skill"], fps=e["fps"], qpos=a["qpos"][sl], source=e["source"])
            c.qvel = a["qvel"][sl]
            if e["box_size"] is not None:
                c.box_pos, c.box_quat, c.box_vel = a["box_pos"][sl], a["box_quat"][sl], a["box_vel"][sl]
                c.box_size, c.held, c.surface = np.array(e["box_size"]), a["held"][sl], e["surface"]
            clips.append(c)
            feats.append(a["amp"][sl])
            quality.append(e.get("quality", {}))
        lib = cls(clips, feats, quality)
        lib.skipped = index.get("skipped", [])
        return lib


def clip_features(clip: Clip) -> np.ndarray:
    """(T, 125) AMP features of a clip's frames, by the env's feature function."""
    return amp_features_from_qpos(clip.qpos, clip.qvel)


def relocate(states: RSIStates, xy: np.ndarray, yaw: np.ndarray) -> RSIStates:
    """Move sampled states so each root stands at xy (n, 2) facing yaw (n,), box included
    (a rigid motion about z; body-frame angular velocities are unchanged)."""
    n = len(states.qpos)
    xy = np.broadcast_to(np.asarray(xy, dtype=np.float64), (n, 2))
    yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), (n,))
    d = yaw - K.heading(states.qpos[:, 3:7])
    c, s = np.cos(d), np.sin(d)
    rz = K.yaw_quat(d)
    root = states.qpos[:, :3].copy()

    def move(p):
        rel = p - np.concatenate([root[:, :2], np.zeros((n, 1))], axis=1)
        out = K.rotate_z(rel, c, s)
        out[:, :2] += xy
        return out

    q = states.qpos.copy()
    q[:, :3] = move(states.qpos[:, :3])
    q[:, 3:7] = K.quat_mul(rz, states.qpos[:, 3:7])
    v = states.qvel.copy()
    v[:, :3] = K.rotate_z(states.qvel[:, :3], c, s)
    out = RSIStates(**{**states.__dict__, "qpos": q, "qvel": v})
    if np.any(states.has_box):
        m = states.has_box
        bp, bq, bv = states.box_pos.copy(), states.box_quat.copy(), states.box_vel.copy()
        bp[m] = move(states.box_pos)[m]
        bq[m] = K.quat_mul(rz, states.box_quat)[m]
        bv[m, :3] = K.rotate_z(states.box_vel[:, :3], c, s)[m]
        out.box_pos, out.box_quat, out.box_vel = bp, bq, bv
    return out
