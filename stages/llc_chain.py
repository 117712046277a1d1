"""Curriculum stage 3: transit, completion bonus and retreat, warm-started from llc_rearrange."""

from lucid_cli.pipeline import not_built

NAME = "llc_chain"
VERSION = 1
DEPENDS = ["tasks", "motion", "llc_rearrange"]
CONFIG = ["sim", "llc.latent", "llc.policy", "llc.ppo", "llc.amp", "llc.chain"]

run = not_built(NAME, "issue 5: low-level controller")
