"""Joint world-model and high-level-controller training (paper Algorithm 1)."""

from lucid_cli.pipeline import not_built

NAME = "hlc_train"
VERSION = 1
DEPENDS = ["tasks", "llc_export", "wm_pretrain"]
CONFIG = ["sim", "macro", "wm", "hlc"]

run = not_built(NAME, "issue 6: macro level")
