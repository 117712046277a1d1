"""The replay buffer of real macro transitions from the exploratory policy, oracle-labelled."""

from lucid_cli.pipeline import not_built

NAME = "prefill"
VERSION = 1
DEPENDS = ["tasks", "llc_export"]
CONFIG = ["sim", "macro.k_steps", "prefill"]  # rewards are recomputed from states, so macro.reward is not an input

run = not_built(NAME, "issue 6: macro level")
