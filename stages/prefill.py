"""The replay buffer of real macro transitions from the exploratory policy, oracle-labelled."""

NAME = "prefill"
VERSION = 1
DEPENDS = ["tasks", "llc_export"]
CONFIG = ["sim", "macro.k_steps", "prefill"]  # rewards are recomputed from states, so macro.reward is not an input


def run(ctx):
    from lucid_cli.macro.stages import run_prefill

    return run_prefill(ctx)
