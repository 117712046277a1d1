# A workstation run: hours on 2 cores, small nets ([256, 256]-class), batches sized for the CPU.
llc:
  policy: {actor_hidden: [256, 256], critic_hidden: [256, 256], disc_hidden: [256, 128], latent_embed_hidden: [128, 128]}
  # the learner dominates on 2 cores (a 1250-wide discriminator input with its gradient penalty):
  # 2 minibatches x 3 epochs and 256-window discriminator batches keep update time near collection time
  ppo: {num_envs: 64, num_steps_per_env: 32, num_mini_batches: 2, num_learning_epochs: 3, learning_rate: 1.0e-4, save_interval: 5}
  amp: {replay_size: 100000, demo_batch: 256}
  carry: {iterations: 3000}
  rearrange: {iterations: 2000}
  chain: {iterations: 2000}
prefill: {transitions: 20000, num_envs: 64}
wm: {hidden: [256, 256, 256], pretrain_updates: 3000, batch_size: 512}
hlc: {iterations: 400, num_envs: 64, hidden: [256, 256]}
