"""The report/ folder: the paper's tables and figures from this run's artifacts."""

from lucid_cli.pipeline import not_built

NAME = "report"
VERSION = 1
DEPENDS = ["evaluate", "wm_pretrain"]
CONFIG = ["report"]
SEEDED = False

run = not_built(NAME, "issue 7: evaluation and report")
