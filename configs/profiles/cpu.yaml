# A workstation run: hours on 2 cores, small nets ([256, 256]-class), batches sized for the CPU.
# Its LLC stages are the long runs carried between stints in pretrained/ (README, "The shipped
# controller"): the gait and pickup priors, the grip assist, task 0.6 / style 0.4.
sim:
  amp_history: 2              # 2-step AMP windows: a 10-step window is separated at once and costs 3x the update
  # the LLC acts as a residual on the 0.8 m/s stride (without it no variant stepped in 7M samples),
  # turning toward the waypoint (steer: carrying, the straight stride walked the box away from its goal)
  gait: {speed: 0.8, steer: 1.0}
  # the grip assist (sim/grip.py): no friction grasp was lifted in 12M samples; it clamps with the hands within
  # 0.15 m of the faces (at 0.08, 22 of the resume point's 27 lift falls came with the box not gripped) and lets
  # go past 0.25 m (at 0.15, release = reach, 26 of 35 lifts slid out of the hands: BENCHMARKS, fifteenth stint)
  grip: {enabled: true, reach: 0.15, release: 0.25}
  # the pickup prior (sim/pickup.py): in 19.8M samples the hands never went below 0.8 m at a box; the policy sees
  # its phase, and a quarter of its residual acts while it plays (with the whole, the residual held the crouch back: fetch 0%);
  # it starts with the box within 0.07 m of straight ahead, turns back when the lift comes ungripped, and 0.6 of the
  # residual acts while carrying (with these four, the resume point fetched 49% of attempts against 34%: BENCHMARKS, thirteenth stint);
  # its rise leans back over the ankles past 0.07 m (the heavy boxes' rise reached the soles' edge; trained with it, the shipped
  # controller placed 6 of 62 boxes in the 30 s trace against 1: BENCHMARKS, sixteenth stint)
  pickup: {enabled: true, observe: true, residual: 0.25, setdown_residual: 0.25, lateral: 0.07, reverse_ungripped: true, carry_residual: 0.6,
           balance: 0.07}
  follow_dropped: false  # as the demo: the fourteenth stint's set-down and guidance rules are off until a controller trained with them evaluates better (docs/BENCHMARKS.md)
llc:
  # small exploration noise and learning rate: at std 0.055 the jitter alone topples the humanoid
  # and reads as fake to the discriminator within this budget (issue 11 measurements)
  policy: {actor_hidden: [256, 256], critic_hidden: [256, 256], disc_hidden: [256, 128], latent_embed_hidden: [128, 128],
           action_std: 0.025}
  # the learner dominates on 2 cores: 2 minibatches x 3 epochs and 256-window discriminator
  # batches keep update time near collection time
  ppo: {num_envs: 64, num_steps_per_env: 32, num_mini_batches: 2, num_learning_epochs: 3, learning_rate: 5.0e-5, save_interval: 5}
  amp: {replay_size: 100000, demo_batch: 256, task_weight: 0.6, style_weight: 0.4}
  # grasp: hands on the side faces, where the grip clamps; fetch starts only in the pick-up (its last 3.7 s),
  # so a quarter of the resets practise it (whole clips: about a tenth)
  carry: {iterations: 20000, reward_weights: {walk: 0.55, hands: 0.1, grasp: 0.15, lift: 0.2}, rsi_fetch_tail: 3.7}
  # transport and carry_facing for carry: TokenHSI's carry term pays 0.04 for carrying at the gait's pace and nothing for turning
  # fetch starts in the pick-up here too: with whole clips the second stage unlearnt the lift
  rearrange: {iterations: 2000, reward_weights: {walk: 0.15, hands: 0.15, lift: 0.15, transport: 0.3, carry_facing: 0.2, place: 0.25},
              rsi_fetch_tail: 3.7}
  chain: {iterations: 2000}
prefill: {transitions: 20000, num_envs: 64}
wm: {hidden: [256, 256, 256], pretrain_updates: 3000, batch_size: 512}
hlc: {iterations: 400, num_envs: 64, bc_heads: all, hidden: [256, 256]}
