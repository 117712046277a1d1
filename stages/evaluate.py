"""Per-method, per-split, per-seed episodes and SR_k / APE / Time."""

NAME = "evaluate"
VERSION = 8  # 2: episodes last macro.seconds_per_object per object (the evaluation budget); 3: the HLC curve against real transitions in results.json; 4: the decision schema complete, recordings with a blueprint and progress plots; 5: psi's fetch also while the hands are on the box (the oracle method); the grip lets go of a placed box; 6: the env of llc_carry 9; 7: the env of llc_carry 10; 8: the env of llc_carry 11
DEPENDS = ["tasks", "llc_export", "hlc_train"]
CONFIG = ["sim", "macro", "evaluate", "tasks"]  # tasks: the planner that re-validates the loaded splits


def run(ctx):
    from lucid_cli.evaluation.stage import run_evaluate

    return run_evaluate(ctx)
