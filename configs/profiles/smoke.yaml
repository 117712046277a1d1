# Tests and CI: every stage runs for real on tiny sizes; the whole DAG in minutes on 2 cores.
sim:
  episode_steps: 60
tasks:
  n_id: 6
  n_ood: 3
  n_ext: 2
motion:
  clips_per_skill: 1
  walk_speeds: [1.0]
  box_sizes: [0.4]
  surface_heights: [0.0]
llc:
  policy: {actor_hidden: [32, 32], critic_hidden: [32, 32], disc_hidden: [32], latent_embed_hidden: [16]}
  ppo: {num_envs: 8, num_steps_per_env: 8, num_mini_batches: 1, num_learning_epochs: 1, learning_rate: 1.0e-4}
  amp: {replay_size: 2000, demo_batch: 64}
  carry: {iterations: 2}
  rearrange: {iterations: 2}
  chain: {iterations: 2}
macro: {k_steps: 10, seconds_per_object: 4.0}   # 8 s two-object episodes in training and evaluation
prefill: {transitions: 32, num_envs: 4}
wm: {hidden: [32, 32], pretrain_updates: 20, batch_size: 32}
hlc: {iterations: 2, num_envs: 4, batch_size: 8, seq_len: 4, hidden: [32, 32], bc_decay_iters: 2, mf_rollout: 2, checkpoint_every: 1}
evaluate: {seeds: [0], recordings_per_split: 1, frames_per_episode: 3, probe_envs: 10, probe_steps: 2,
           probe_approach: 4, probe_trees: 20, probe_tsne_iters: 250}  # a short horizon: smoke checks the plumbing, not the numbers
