"""Curriculum stage 1: approach, contact and lift."""

from lucid_cli.pipeline import not_built

NAME = "llc_carry"
VERSION = 1
DEPENDS = ["tasks", "motion"]
CONFIG = ["sim", "llc.latent", "llc.policy", "llc.ppo", "llc.amp", "llc.carry"]

run = not_built(NAME, "issue 5: low-level controller")
