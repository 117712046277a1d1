"""Curriculum stage 2: transport and placement, warm-started from llc_carry."""

NAME = "llc_rearrange"
VERSION = 14  # 2: the env of llc_carry 2 (falls, rewards, resets); 3: the history and TensorBoard tags of llc_carry 3; 4: RSI box clips matched on the box's side between the hands; 5: as llc_carry 5; 6: as llc_carry 6; 7: as llc_carry 7; 8: as llc_carry 8; 9: as llc_carry 9; 10: as llc_carry 10; 11: as llc_carry 11; 13: as llc_carry 13; 14: as llc_carry 14
DEPENDS = ["tasks", "motion", "llc_carry"]
CONFIG = ["sim", "llc.latent", "llc.guidance", "llc.policy", "llc.ppo", "llc.amp", "llc.rearrange"]


def run(ctx):
    from lucid_cli.llc.stages import run_curriculum_stage

    return run_curriculum_stage(ctx, NAME)
