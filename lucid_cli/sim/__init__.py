"""Simulation: the 28-DoF MuJoCo humanoid, slot scenes, batched backends and the LLC env.

Public surface (everything else is internal):

  from lucid_cli.sim.env import LlcEnv, EnvConfig
      env = LlcEnv(EnvConfig.from_config(cfg["sim"], num_envs=N, threads=cfg["run"]["threads"],
                                         latent_dim=..., reward_weights=...),
                   tasks,                       # list of task dicts (reference/tasks.md JSON)
                   rsi_sampler=None)            # rsi_sampler(n, rng, box_size) -> {"qpos": (n,35),
                                                #   "qvel": (n,34), optional "box_pos" (n,3),
                                                #   "box_quat", "box_linvel", "box_angvel",
                                                #   "amp_history" (n, H-1, 125) newest first}
      env.get_observations() / env.step(actions) / env.reset()     rsl-rl 5.5.1 VecEnv
      env.set_latent(z); env.set_guidance(offset=(n,2), gate=(n,))  HLC inputs
      env.macro_state() -> (s^c, s^f);  env.state() -> world-frame snapshot (recording/metrics)
      Layout constants: env.OBS_LAYOUT, POLICY_DIM, CRITIC_DIM (see env.py's docstring).
  lucid_cli.sim.humanoid      HINGE_NAMES, BODY_NAMES, KEY_BODIES, JOINTS, action_to_target,
                              default_qpos, humanoid_spec
  lucid_cli.sim.kinematics    wxyz quaternion utilities, heading, tan_norm, joint_tan_norm,
                              forward_kinematics
  lucid_cli.motion.amp_features.amp_features(...)   the single AMP feature function (125/step)
  lucid_cli.sim.scene         build_scene, task_slots (slot capacity and overflow errors)
  lucid_cli.sim.backends      Backend, CpuBackend, make_backend("cpu" | "warp")
  lucid_cli.sim.rewards       named reward terms (TERMS) and RewardParams
  lucid_cli.sim.macro_state   the s^H table (CONT_NAMES, flag_names)
  lucid_cli.bench.sim.bench_sim(envs_list, steps) -> {"results": [...]}

Conventions: quaternions (w, x, y, z); metres, seconds, radians; observation vectors in the
root's heading frame; one control step = 4 physics steps of 1/120 s (30 Hz).
"""
