"""The reference motion library: per-skill clips on the 28-DoF humanoid and AMP windows."""

from lucid_cli.pipeline import not_built

NAME = "motion"
VERSION = 1
DEPENDS: list[str] = []
CONFIG = ["motion", "sim.timestep", "sim.substeps", "sim.amp_history"]
SEEDED = False

run = not_built(NAME, "issue 4: motion library")
