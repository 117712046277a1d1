"""Recordings of rollouts: rerun `.rrd` files and `lucid view`."""

from lucid_cli.recording.rerun_log import SKILL_COLORS, open_recording, record_rollout, task_overlays, wxyz_to_xyzw

__all__ = ["SKILL_COLORS", "open_recording", "record_rollout", "task_overlays", "wxyz_to_xyzw"]
