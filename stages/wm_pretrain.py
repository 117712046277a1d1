"""The macro-dynamics world model after N_WM single-step regression updates."""

NAME = "wm_pretrain"
VERSION = 1
DEPENDS = ["prefill"]
CONFIG = ["wm"]


def run(ctx):
    from lucid_cli.macro.stages import run_wm_pretrain

    return run_wm_pretrain(ctx)
