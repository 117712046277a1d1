"""Per-method, per-split, per-seed episodes and SR_k / APE / Time."""

from lucid_cli.pipeline import not_built

NAME = "evaluate"
VERSION = 1
DEPENDS = ["tasks", "llc_export", "hlc_train"]
CONFIG = ["sim", "macro", "evaluate"]

run = not_built(NAME, "issue 7: evaluation and report")
