"""The replay buffer of real macro transitions from the exploratory policy, oracle-labelled."""

NAME = "prefill"
VERSION = 6  # 2: episodes last macro.seconds_per_object per object (the evaluation budget); 3: transitions.mcap as one named message per transition; 4: the env of llc_carry 9; 5: the env of llc_carry 10; 6: the env of llc_carry 11
DEPENDS = ["tasks", "llc_export"]
CONFIG = ["sim", "macro.k_steps", "macro.seconds_per_object", "prefill"]  # rewards are recomputed from states, so macro.reward is not an input


def run(ctx):
    from lucid_cli.macro.stages import run_prefill

    return run_prefill(ctx)
