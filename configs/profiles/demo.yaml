# The README's main job: visible learning and a full report in about 20 minutes on 2 cores.
# The LLC starts from the shipped controller (pretrained/rearrange/llc_rearrange-cpu.pt, the cpu
# profile's long run through its first two stages) and fine-tunes briefly; `--set llc.init_from=none`
# trains from scratch instead. Its networks, AMP window, noise, priors, grip assist, reward terms and
# fetch starts therefore match the cpu profile's.
sim:
  episode_steps: 300
  amp_history: 2
  gait: {speed: 0.8, steer: 1.0}   # the shipped controller is a residual on this stride (docs/DEVIATIONS.md)
  grip: {enabled: true, reach: 0.15, release: 0.25}   # as in the cpu profile that trains it
  pickup: {enabled: true, observe: true, residual: 0.25, setdown_residual: 0.25, lateral: 0.07, reverse_ungripped: true, carry_residual: 0.6,
           balance: 0.07}
  # the fourteenth stint's set-down and guidance rules (sim.pickup let_go, release_raised, stop_at_landing;
  # follow_dropped) stay off here and in the cpu profile: the shipped controller K is run under the rules it
  # was measured with (with follow_dropped and let_go it fell 0.55 times per episode against 0.45); the
  # demo's oracle placed 0-1 boxes in 186 episodes under them, 3 without (docs/BENCHMARKS.md)
  follow_dropped: false
tasks:
  n_id: 62
  n_ood: 20
  n_ext: 10
motion:
  clips_per_skill: 2
llc:
  init_from: pretrained/rearrange/llc_rearrange-cpu.pt
  policy: {actor_hidden: [256, 256], critic_hidden: [256, 256], disc_hidden: [256, 128], latent_embed_hidden: [128, 128],
           action_std: 0.025}
  # a gentle fine-tune: at 5e-5 the fine-tune of the shipped controller placed 18 of 620 first boxes in the
  # 30 s trace against its start's 44, at 1e-5 33 (docs/BENCHMARKS.md, nineteenth stint)
  ppo: {num_envs: 32, num_steps_per_env: 32, num_mini_batches: 2, num_learning_epochs: 3, learning_rate: 1.0e-5, save_interval: 5}
  amp: {replay_size: 20000, demo_batch: 256}
  carry: {iterations: 20, reward_weights: {walk: 0.55, hands: 0.1, grasp: 0.15, lift: 0.2}, rsi_fetch_tail: 3.7}
  rearrange: {iterations: 40, rsi_fetch_tail: 3.7,
              reward_weights: {walk: 0.15, hands: 0.15, lift: 0.15, transport: 0.3, carry_facing: 0.2, place: 0.25}}
  chain: {iterations: 40}
prefill: {transitions: 4000, num_envs: 32}
wm: {hidden: [128, 128], pretrain_updates: 1000, batch_size: 256, learning_rate: 3.0e-4}
hlc: {iterations: 60, num_envs: 32, bc_heads: all, batch_size: 64, seq_len: 16, hidden: [128, 128], bc_decay_iters: 30, collect_steps: 2, actor_lr: 3.0e-4, critic_lr: 3.0e-4, mf_rollout: 8}
evaluate: {seeds: [0, 1, 2], recordings_per_split: 2}
