"""Low-level controller: AMP-PPO on rsl-rl, the skill latent, the oracle, the curriculum and the export."""
