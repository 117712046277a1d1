"""The ID (62), OOD (20) and extension task splits, each task a JSON scene spec."""

from lucid_cli.pipeline import not_built

NAME = "tasks"
VERSION = 1
DEPENDS: list[str] = []
CONFIG = ["tasks", "sim.box_density", "sim.max_boxes", "sim.max_furniture"]
SEEDED = False  # layouts come from the split's own layout seeds, shared by every run seed

run = not_built(NAME, "issue 3: simulation")
