"""Joint world-model and high-level-controller training (paper Algorithm 1)."""

NAME = "hlc_train"
VERSION = 7  # 2: episodes last macro.seconds_per_object per object (the evaluation budget); 3: real/transitions in the history, hlc/ TensorBoard tags against real transitions; 4: psi's fetch also while the hands are on the box (the warm start's labels); 5: the env of llc_carry 9; 6: the env of llc_carry 10; 7: the env of llc_carry 11
DEPENDS = ["tasks", "llc_export", "wm_pretrain"]
CONFIG = ["sim", "macro", "wm", "hlc"]


def run(ctx):
    from lucid_cli.macro.stages import run_hlc_train

    return run_hlc_train(ctx)
