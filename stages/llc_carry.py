"""Curriculum stage 1: approach, contact and lift."""

NAME = "llc_carry"
VERSION = 14  # 2: hands on the floor fall, ASE location reward, clip-stance default, per-row RSI; 3: episode length in the history and curve, llc/ and sim/ TensorBoard tags against samples; 4: RSI box clips matched on the box's side between the hands; 5: psi's fetch also while the hands are on the box; the grip lets go of a placed box; 6: a reference-state start beside or carrying its box starts on the guidance waypoint there; 7: a set-down start (release clip) is placed where its box ends on the task's goal; a lifted start is guided from the post waypoint nearest its box; 8: eval.json's per_attempt (issue 11's targets: locomotion from 2-6 m, fetch after arriving); 9: the set-down and guidance rules (sim.follow_dropped on in base; a dropped box is one at rest and unplaced); a reset clears the pickup prior's flags; 10: the pickup prior's crouches of motion 5; 11: the pickup prior's crouches of motion 6; 13: the lift reward is full over the goal (within rewards.place_xy; 12, a wider exemption, was reverted); 14: eval.json's per_attempt adds carry (lifted to placed) and each skill's falls; a placed object opens no attempt
DEPENDS = ["tasks", "motion"]
CONFIG = ["sim", "llc.latent", "llc.guidance", "llc.policy", "llc.ppo", "llc.amp", "llc.carry"]
FILES = ["llc.init_from"]  # a shipped checkpoint to start from (pretrained/); its content is hashed


def run(ctx):
    from lucid_cli.llc.stages import run_curriculum_stage

    return run_curriculum_stage(ctx, NAME)
