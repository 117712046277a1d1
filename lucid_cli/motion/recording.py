"""A rerun recording that plays every clip of the library, one after another.

Drawn with lucid_cli.recording.rerun_log (the project's rollout recorder): the humanoid's
geoms per body, each clip's box (hidden below the floor while another clip plays), the support
surface a release clip places onto, and the clip's skill as the label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lucid_cli.motion.library import MotionLibrary
from lucid_cli.motion.skeleton import humanoid_model
from lucid_cli.sim import kinematics as K

GAP_FRAMES = 15  # frames of the last pose held between clips
HIDDEN = np.array([0.0, 0.0, -50.0, 1.0, 0.0, 0.0, 0.0])


def record_library(lib: MotionLibrary, path: Path, max_clips: int | None = None) -> Path:
    """Write `path` (.rrd): every clip (or the first max_clips) on one timeline at the clip rate."""
    from lucid_cli.recording.rerun_log import record_rollout

    clips = lib.clips[:max_clips] if max_clips else lib.clips
    rows, boxes, skills, sizes, names = [], [], [], [], []
    slots = [i for i, c in enumerate(clips) if c.has_box]
    surfaces = [i for i, c in enumerate(clips) if c.surface]
    for i, c in enumerate(clips):
        n = c.num_frames + GAP_FRAMES
        q = np.concatenate([c.qpos, np.repeat(c.qpos[-1:], GAP_FRAMES, axis=0)])
        rows.append(q)
        frame_boxes = np.repeat(HIDDEN[None, None], n, axis=0).repeat(len(slots) + len(surfaces), axis=1)
        if c.has_box:
            k = slots.index(i)
            pose = np.concatenate([c.box_pos, c.box_quat], axis=1)
            frame_boxes[:, k] = np.concatenate([pose, np.repeat(pose[-1:], GAP_FRAMES, axis=0)])
        if c.surface:
            k = len(slots) + surfaces.index(i)
            s = c.surface
            frame_boxes[:, k] = np.array([s["center"][0], s["center"][1], 0.5 * s["height"], 1, 0, 0, 0])
        boxes.append(frame_boxes)
        skills.extend([f"{c.skill}: {c.name}"] + [None] * (n - 1))
    for i in slots:
        sizes.append(clips[i].box_size)
        names.append(f"box_{clips[i].name}")
    for i in surfaces:
        s = clips[i].surface
        sizes.append([s["size"][0], s["size"][1], s["height"]])
        names.append(f"surface_{clips[i].name}")
    qpos = np.concatenate(rows)
    xpos, xquat = K.forward_kinematics(qpos)
    model = humanoid_model()
    box_poses = np.concatenate(boxes) if (slots or surfaces) else None
    return record_rollout(path, model, xpos, xquat, dt=1.0 / lib.fps, body_ids=list(range(1, model.nbody)),
                          box_poses=box_poses, box_sizes=np.array(sizes) if sizes else None, box_names=names or None,
                          skills=skills, app_id="lucid_motion")
