"""The macro-dynamics world model after N_WM single-step regression updates."""

from lucid_cli.pipeline import not_built

NAME = "wm_pretrain"
VERSION = 1
DEPENDS = ["prefill"]
CONFIG = ["wm"]

run = not_built(NAME, "issue 6: macro level")
