"""Curriculum stage 2: transport and placement, warm-started from llc_carry."""

from lucid_cli.pipeline import not_built

NAME = "llc_rearrange"
VERSION = 1
DEPENDS = ["tasks", "motion", "llc_carry"]
CONFIG = ["sim", "llc.latent", "llc.policy", "llc.ppo", "llc.amp", "llc.rearrange"]

run = not_built(NAME, "issue 5: low-level controller")
