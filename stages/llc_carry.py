"""Curriculum stage 1: approach, contact and lift."""

NAME = "llc_carry"
VERSION = 1
DEPENDS = ["tasks", "motion"]
CONFIG = ["sim", "llc.latent", "llc.policy", "llc.ppo", "llc.amp", "llc.carry"]


def run(ctx):
    from lucid_cli.llc.stages import run_curriculum_stage

    return run_curriculum_stage(ctx, NAME)
