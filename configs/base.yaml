# Every knob of every stage. Profiles (profiles/*.yaml), ablations (ablations/*.yaml) and
# `--set a.b.c=VALUE` may only change keys defined here, to a value of the same type.
# A stage's artifact key covers exactly the sections its module lists in CONFIG; of `run` (how,
# not what) only torch_threads is hashed: it changes float reduction order.

seed: 0                       # master seed; the same config and seed give the same artifacts (cpu backend)
profile: demo                 # set by --profile; recorded, not hashed

run:                          # how, not what: not part of artifact keys, except torch_threads
  progress: true              # show rich progress bars (a plain line every progress_every_s when output is not a terminal)
  progress_every_s: 60        # s between plain progress lines when piped or logged to a file
  threads: 0                  # mujoco.batch worker threads (0 = one per core); results are bit-identical at any count
  device: cpu                 # torch device for learners: cpu | cuda
  torch_threads: 1            # torch intra-op threads in stage bodies (0 = torch's default); 1 is 5-20x faster for small nets on 2 shared cores; part of every key (it changes float reduction order)
  ray:                        # `--executor ray`: the resources of each stage's Ray task (ray.remote options)
    num_cpus: 1               # CPUs a stage's task holds (an LLC stage's physics threads still follow `threads`)
    num_gpus: 0               # GPUs a stage's task holds; set it for the learners when run.device is cuda
    memory: 0                 # bytes of memory to reserve (0 = no reservation)
    stages: {}                # per-stage overrides, e.g. {llc_carry: {num_cpus: 2, num_gpus: 1}}

sim:
  backend: cpu                # cpu = mujoco.batch threads; warp = MuJoCo Warp (GPU, or slowly on CPU)
  timestep: 0.008333333333333333  # s; 1/120 with implicitfast (humanoid.md: Euler at 1/120 diverged)
  substeps: 4                 # physics steps per 30 Hz control step (paper: 60 Hz sim, 30 Hz LLC)
  integrator: implicitfast    # MuJoCo integrator
  max_boxes: 5                # M_max movable-box slots per env; a task with more is refused
  max_furniture: 10           # F_max furniture slots per env; a task with more is refused
  box_density: 100.0          # kg/m^3 for movable boxes unless the task says otherwise (TokenHSI)
  waypoint_radius: 0.5        # m; the guidance waypoint advances within this distance (HumanVLA)
  guidance_offset_max: 0.5    # m; bound of the HLC's 2-D guidance offset p^g
  episode_steps: 600          # control steps per LLC training episode (20 s; TokenHSI carry)
  fall_height: 0.15           # m; a non-foot body below this while in contact is a fall (humanoid.md)
  fall_height_head: 0.3       # m; the head's fall threshold
  amp_history: 10             # control steps per discriminator window (ASE 10; the CPU profiles use 2: cheaper, and a 10-step window is separated at once)
  rsi_fraction: 0.5           # share of resets to a reference-motion frame (ASE RSI)
  gait:                       # leg gait prior (sim/gait.py): the LLC's action becomes a residual on a looped stride; a deviation (docs/DEVIATIONS.md)
    speed: 0.0                # m/s of the procedural walk whose stride is looped; 0 = off (the paper's action space)
    stop_radius: 0.45         # m; the stride blends out while the guidance waypoint is this close
    blend_seconds: 0.5        # s to blend between standing (0) and the stride (1)
    steer: 0.0                # rad/m, at most 3; > 0: the legs also blend toward a stride turning at this curvature, by the heading error to the waypoint (full at 45 deg); 0 = straight only (the shipped controller at the profiles' 1.0 against 2.0: 159 against 256 of 1860 first boxes placed in 30 s traces, 18% against 37% of 20 s episodes falling: docs/BENCHMARKS.md)
    stop_on_route: true       # the stride also blends out within stop_radius of a waypoint on the way (not its leg's last); off: it stops only at the box and at the goal (on, a carry whose box passed a waypoint wide stood still there: the waypoint moves on when the box, not the root, comes within waypoint_radius)
  pickup:                     # pickup prior (sim/pickup.py): at its box the reference becomes the fetch clip's crouch, grasp and lift; needs the gait prior; a deviation (docs/DEVIATIONS.md)
    enabled: false            # off: the paper's action space at the box
    margin: 0.15              # m; a pickup starts once the box is ahead closer than the reference's stance plus this
    lateral: 0.15             # m; ... and at most this far to the side of the heading
    observe: false            # the policy also sees the pick-up's progress, direction and carry (3 fields after the gait's); a checkpoint without them is widened at its warm start, its actions unchanged
    residual: 1.0             # scale of the policy's residual while a pick-up plays: below 1 the crouch follows the reference more closely (1 = the whole residual)
    setdown_residual: 1.0     # the same scale while a pick-up plays backward (a set-down, or a lift turned back with the box not gripped): the crouch played backward with no residual fell in 48 of 61 plays (docs/BENCHMARKS.md, twentieth stint)
    carry_residual: 1.0       # the same scale while the box is carried after a pick-up (1 = the whole residual)
    reverse_ungripped: false  # a pick-up that reaches its lift with the box not gripped plays back to the stand and may start again (off: it lifts empty-handed, and the carry posture's lean topples it backward)
    release_raised: false     # a box carried over its raised goal (a furniture top: the set-down lowers to the floor only) is let go once the humanoid stands still with it within `margin` of the goal, drops onto the surface and is not gripped again before the next pick-up (off: it is never put down there)
    stop_at_landing: false    # carrying to a floor goal on the last waypoint, the stride walks on until the set-down would land the box within `margin` of the goal (predicted from the held box, not the root), and the set-down starts there without waiting for the stride to blend out (off: it stops `gait.stop_radius` from the waypoint, where a heading off the goal left the landing 0.2-0.3 m away and the set-down never started)
    balance: 0.0              # m; > 0: the reference's ankles lean the body back wherever its kinematic centre of mass, box included, would lie farther than this ahead of the ankles (the rise into the carry passes 0.11-0.13 m for the 5-12.5 kg boxes, the soles' edge: docs/BENCHMARKS.md); 0 = off
    let_go: false             # a set-down's grip assist lets go where the reference's hands leave the box (its contact frame) and grips it no more in that set-down (off: it holds until a hand is `sim.grip.release` from a face, and may lift the box again as the humanoid stands)
  grip:                       # grip assist (sim/grip.py): a box clamped between both hands moves with them; a deviation (docs/DEVIATIONS.md)
    enabled: false            # off = friction alone (the paper)
    reach: 0.08               # m; hand centre to box surface that counts as touching (hand radius 0.04)
    release: 0.15             # m; either hand farther than this from the surface lets go
    stiffness: 200.0          # 1/s^2; box acceleration per metre off its held position
    damping: 25.0             # 1/s; per m/s of box velocity relative to the hands
    spin_damping: 10.0        # 1/s; per rad/s of box spin relative to the pelvis
    max_accel: 40.0           # m/s^2; cap on the spring-damper (the box's weight is carried on top)
  self_collision: false       # humanoid limbs collide with each other (off: cheaper; the AMP prior keeps poses plausible)
  task_mode: random           # random = each reset draws a task; fixed = env i keeps task i mod n (evaluation)
  lift_threshold: 0.1         # m; object centre above its start counts as lifted (TokenHSI/HumanVLA 0.1-0.2): the env's flag, psi, the skill metrics and the FSM baseline
  near_radius: 0.7            # m; root within this xy distance of the object is "near" (oracle/flag; TokenHSI 0.5-0.7)
  hold_radius: 0.45           # m; hands' midpoint within this of the lifted object counts as holding
  at_target: 0.3              # m; object xy within this of its goal is "at target" (TokenHSI/HumanVLA 0.3)
  place_xy: 0.2               # m; placed = xy within this of the goal (the paper's success radius) ...
  place_z: 0.05               # m; ... and height within this ...
  place_speed: 0.5            # m/s; ... and slower than this (at rest)
  follow_dropped: true        # a box back at rest short of its goal sends the guidance back to it (the last `pre` waypoint moves to where it lies; the next lift resumes `post` at the waypoint nearest it); off: the guidance stays on `post` and leads the humanoid on without its box
  rewards:                    # shaping constants of the reward terms (algorithms.md; TokenHSI, HumanVLA)
    walk_speed: 1.0           # m/s target approach speed (ASE location task 1.0; the clips walk 0.6-1.4)
    near_object: 0.5          # m; walk reward is 1 within this distance
    hands_radius: 0.7         # m; hands reward only this close (root-object xy)
    lift_height: 0.3          # m; centre gain for the full lift reward
    carry_speed: 1.5          # m/s target object speed toward the waypoint
    place_xy: 0.1             # m; put-down reward xy tolerance; over the goal within it, `lift` is full (lowering costs nothing)
    place_z: 0.01             # m; put-down reward height tolerance ("a few mm")
    retreat_distance: 1.0     # m; retreat reward saturates beyond this from the placed object
    object_speed_max: 2.5     # m/s; the object_speed penalty starts above this
    front_width: 0.1          # m; the front reward falls to e^-1 with the object this far to the root's side (ours)

tasks:
  n_id: 62                    # ID split size (paper)
  n_ood: 20                   # OOD split size (paper)
  n_ext: 20                   # extension tasks of 5-object chains (SR_1..SR_5 from prefixes)
  objects_per_task: 2         # standard benchmark chains (paper)
  ext_objects: 5              # objects per extension chain (paper Fig. 3)
  rooms: [warehouse, kitchen, bedroom, living_room]  # room types of the paper's HITR-derived layouts
  room_size: 12.0             # m; square room side (HumanVLA's 12 m x 12 m grid)
  grid_cell: 0.2              # m; A* occupancy grid resolution (HumanVLA)
  body_radius: 0.35           # m; obstacle dilation for planning
  box_size_id: [0.2, 0.5]     # m; side range of ID boxes (TokenHSI range 0.2-0.6, top slice held out)
  box_size_ood: [0.5, 0.6]    # m; OOD boxes use sizes never used for training
  id_layout_seed: 1000        # first layout seed of the ID split
  ood_layout_seed: 900000     # first layout seed of the OOD split (disjoint from ID)
  ext_layout_seed: 500000     # first layout seed of the extension set (disjoint from ID and OOD; ID box sizes)
  goal_on_furniture: 0.3      # probability a goal lies on a low furniture top instead of the floor
  max_furniture_top: 0.8      # m; highest furniture top a goal may sit on
  clearance: 0.5              # m; least edge-to-edge gap between a box start or goal and any other object
  min_goal_distance: 1.5      # m; a box's goal lies at least this far from its start
  waypoint_spacing: 0.8       # m; largest gap between consecutive A* waypoints after string-pulling
  reach: 1.0                  # m; a goal on a furniture top is served from a free cell within this distance
  snap: 1.0                   # m; a blocked start (beside a just-placed box) moves to the nearest free cell within this
  approach_behind: 0.0        # m; > 0: the walk to a box comes round to this far behind it, on the side away from its carry path, then turns in, so the box is lifted facing the way it is carried (where that point is blocked, the direct walk); 0 = off: arrive from wherever the path comes (71% of the cpu profile's ID tasks then turn over 90 deg with the box)

motion:
  fps: 30                     # clip frame rate (the LLC's control rate)
  sources: [procedural]       # procedural | deepmimic (needs the `mocap` extra) | mocap paths (.txt DeepMimic, .npz AMASS, .bvh), "skill:path" to label one (default locomotion)
  deepmimic_clips: [walk]     # pybullet_data humanoid3d_<name>.txt clips the `deepmimic` source loads (as locomotion)
  skip_bad: true              # skip clips that fail to load (listed in the manifest) instead of failing
  clips_per_skill: 4          # procedural variants per skill (box sizes, surface heights, speeds)
  walk_speeds: [0.6, 1.0, 1.4]  # m/s for procedural locomotion clips
  box_sizes: [0.25, 0.4, 0.55]  # m; box sides the fetch/transport/release clips are made for
  surface_heights: [0.0, 0.4] # m; placement heights for release clips

llc:
  init_from: none             # checkpoint the first curriculum stage starts from (path, relative to the checkout; its content is hashed into the key) | none = fresh
  latent:
    kind: structured          # structured (paper Eq. 3) | unstructured (ASE hypersphere, ablation)
    dim: 64                   # D_z (paper)
    n_skills: 5               # N anchors: locomotion, fetch, transport, release, transit
    sigma_z: 0.1              # within-skill variation scale of Eq. 3
    resample_min: 1           # eps resampled every U[min, max) control steps (ASE: U[1, 150))
    resample_max: 150         # upper bound of that interval, steps (ASE)
    oracle:                   # psi's thresholds (lucid_cli/llc/oracle.py; TokenHSI/HumanVLA ranges); "lifted" is sim.lift_threshold
      near: 0.5               # m; root-object xy distance that starts fetch (0.5-0.7; = the locomotion success radius)
      hold: 0.5               # m; mean-hand to object-centre distance counts as held
      target_xy: 0.3          # m; object-goal xy distance that starts release (HumanVLA)
      transit_clear: 1.6      # m; after placing, transit until the root is this far from the object (a 1 m retreat)
  guidance:                   # HLC-style guidance the LLC trains under (ours: the HLC's offsets and gate must not be out of distribution)
    offset_prob: 0.5          # share of guidance draws with a waypoint offset, uniform in the sim.guidance_offset_max disc
    gate_closed_prob: 0.1     # share of draws with the waypoint-advance gate closed
    hold_min: 10              # control steps a draw is held, U[hold_min, hold_max) (0.3-2 s; a macro step is 20)
    hold_max: 60              # upper bound of that interval
  policy:
    actor_hidden: [1024, 1024, 512]   # ASE LLC
    critic_hidden: [1024, 1024, 512]  # ASE LLC critic
    disc_hidden: [1024, 512]          # AMP
    action_std: 0.055                 # fixed Gaussian std, exp(-2.9) (ASE, for 1e9+ samples; the CPU profiles use less: docs/BENCHMARKS.md)
    init_action: default_pose         # fresh actor's mean action: default_pose (PD targets of the env's standing pose) | zero (ASE; knees at mid-range)
    latent_embed_hidden: [512, 256]   # ASE's style MLP on z, unstructured latent only (ASE)
  ppo:
    learning_rate: 2.0e-5     # Adam, constant (ASE); with schedule adaptive the starting value
    schedule: fixed           # fixed (ASE) | adaptive (rsl-rl: the lr follows the KL per minibatch toward desired_kl)
    desired_kl: 0.01          # adaptive only: target KL between the rollout policy and the updated one (rsl-rl default)
    num_steps_per_env: 32     # horizon per iteration (ASE)
    num_envs: 4096            # parallel LLC envs (ASE-scale; CPU profiles use far fewer); per process
    num_processes: 1          # data-parallel ranks on this machine (`lucid run --nproc N`): each steps num_envs envs, gradients averaged (gloo on CPU, nccl on cuda:rank)
    num_mini_batches: 4       # minibatch = envs * steps / this
    num_learning_epochs: 6    # PPO epochs per iteration (ASE)
    gamma: 0.99               # discount (ASE; HumanVLA used 0.98 / 0.97)
    lam: 0.95                 # GAE lambda (ASE)
    clip_param: 0.2           # PPO ratio clip (ASE)
    value_loss_coef: 5.0      # value loss weight, no value clipping (ASE)
    entropy_coef: 0.0         # fixed action std, so no entropy bonus (ASE)
    bound_loss_coef: 10.0     # penalty on action means outside [-1, 1] (ASE)
    # ours: a warm start's critic and discriminator were fitted to another stage's rewards and states; 150-iteration
    # fine-tunes of the shipped controller placed 167 of 1240 first boxes with 75 held, 110 without (docs/BENCHMARKS.md)
    critic_warmup: 0          # iterations at each stage's start that train only the critic and discriminator, the actor held
    max_grad_norm: 1.0e+6     # effectively no clipping (ASE); rsl-rl needs a float
    save_interval: 10         # iterations between checkpoints in the stage's work dir (resume points)
  amp:
    style_weight: 0.5         # reward mix: 0.5 task + 0.5 style (TokenHSI)
    task_weight: 0.5          # lambda_G of paper Eq. 1 as a mix weight (TokenHSI 0.5)
    reward_scale: 2.0         # r_D scale (paper Eq. 2 / AMP)
    grad_penalty: 5.0         # weight of mean ||dD/dx||^2 on demo samples (AMP)
    logit_reg: 0.01           # weight of ||W_logit||^2 (AMP)
    weight_decay: 1.0e-4      # discriminator weight decay (AMP)
    replay_size: 200000       # replay of older policy windows; keeps a new one w.p. 0.01 once full (AMP)
    demo_batch: 4096          # demo and policy windows per discriminator minibatch (AMP)
    encoder_reward_weight: 0.5  # ASE encoder reward max(<q, z>, 0) weight, unstructured latent only (ASE)
    encoder_loss_weight: 5.0    # ASE encoder loss weight (ASE)
    diversity_weight: 0.01      # ASE diversity loss weight (ASE)
  carry:                      # curriculum stage 1 (paper): approach, contact, lift
    iterations: 2000          # PPO iterations of this stage
    reward_weights: {walk: 0.4, hands: 0.3, lift: 0.3}   # names of lucid_cli/sim/rewards.py terms
    rsi_skills: [locomotion, fetch]                      # motion clips reference-state init draws from
    rsi_fetch_tail: 0.0       # s; > 0: fetch starts only from the last this many seconds of its clips (the pick-up is 3.65 s); 0 = whole clips
    objects_per_episode: 1    # boxes of each task's move list an episode uses (1 = single-object carry)
    # training wheels (ours, off in the paper: Yu et al. 2018's virtual assistant): the first `fraction`
    # of envs get a pelvis push toward the object at the walk speed and an upright torque (sim/env.py _apply_assist)
    assist: {fraction: 0.0, gain: 2.0, max_accel: 3.0, balance_kp: 1500.0, balance_kd: 30.0, decay_samples: 0, goal_push: false}  # share of envs, 1/s, m/s^2, N m/rad, N m s/rad, training samples over which it fades out linearly (0 = never), also push the lifted object's carrier toward its guidance waypoint
    # ours: an episode ends (no bootstrap) this long after the humanoid came within sim.near_radius of its
    # active object unless it has lifted it, so standing at the box stops paying (0 = off; sim/env.py _stalled)
    stall_seconds: 0.0        # s
  rearrange:                  # stage 2: adds transport and placement
    iterations: 2000          # PPO iterations of this stage
    reward_weights: {walk: 0.15, hands: 0.15, lift: 0.15, carry: 0.3, place: 0.25}   # task-reward weights w_j of paper Eq. 4
    rsi_skills: [locomotion, fetch, transport, release]  # RSI clip set of this stage
    rsi_fetch_tail: 0.0       # s; as in carry
    objects_per_episode: 1    # single-object episodes
    assist: {fraction: 0.0, gain: 2.0, max_accel: 3.0, balance_kp: 1500.0, balance_kd: 30.0, decay_samples: 0, goal_push: false}  # training wheels, as in carry (0 = off)
    stall_seconds: 0.0        # s; as in carry
  chain:                      # stage 3: adds transit, completion bonus, post-placement retreat; two-object episodes
    iterations: 2000          # PPO iterations of this stage
    reward_weights: {walk: 0.1, hands: 0.1, lift: 0.1, carry: 0.25, place: 0.2, retreat: 0.15, bonus: 0.1}  # w_j of paper Eq. 4
    rsi_skills: [locomotion, fetch, transport, release, transit]  # RSI clip set of this stage
    rsi_fetch_tail: 0.0       # s; as in carry
    objects_per_episode: 2    # two-object chains (paper stage 3)
    stall_seconds: 0.0        # s; as in carry

macro:
  k_steps: 20                 # K: LLC steps per HLC action (paper); a macro step stops early on a fall or a subtask completion
  seconds_per_object: 15.0    # episode budget per object (tasks.md), the same in prefill, hlc_train and evaluate (time_frac of s^H is measured against it)
  reward: sparse              # sparse (subtask + task completion; the paper's main LUCID) | dense (plus shaped progress: the LUCID-dense ablation)
  subtask_bonus: 1.0          # r^H per object placed (sparse and dense)
  task_bonus: 1.0             # r^H when every object of the task is placed
  progress_weight: 0.1        # dense only: per metre of decrease in humanoid-object + object-goal distance

prefill:
  transitions: 100000         # real macro transitions from pi_rand
  oracle_mix: 0.3             # probability a macro action takes the oracle's skill (coverage)
  num_envs: 256               # parallel envs collecting prefill transitions
  mcap: true                  # also write the transitions as an MCAP log (one message per transition, named fields, JSON schema; Foxglove)

wm:
  hidden: [512, 512, 512]     # residual MLP (paper: plain MLP over compact state)
  learning_rate: 1.0e-4       # DreamerV3
  grad_clip: 1000.0           # global grad-norm clip of the WM (DreamerV3)
  lambda_flags: 1.0           # lambda_f of Eq. 6
  lambda_cont: 1.0            # lambda_zeta of Eq. 6
  pretrain_updates: 5000      # N_WM
  batch_size: 1024            # transitions per WM update
  holdout: 0.1                # share of the buffer's episodes held out for one-step and open-loop errors
  eval_horizon: 12            # open-loop error horizons 1..H from real action sequences (paper Fig. 5: 12)

hlc:
  algo: wm                    # wm (LUCID, Algorithm 1) | mf (model-free PPO baseline)
  iterations: 1000            # Algorithm 1 iterations (collect, WM update, imagine, AC update)
  num_envs: 8192              # paper
  imagine_horizon: 12         # Q (paper)
  batch_size: 64              # paper; an imagination batch starts from batch_size x seq_len real states
  seq_len: 32                 # paper (the WM is not recurrent, so the start states are drawn uniformly from the buffer)
  gamma: 0.997                # DreamerV3 1 - 1/333
  lambda_ret: 0.95            # lambda of the return trace (paper Eq. 7; DreamerV3)
  entropy_coef: 3.0e-4        # eta_H (DreamerV3)
  actor_lr: 3.0e-5            # Adam, eps 1e-5, clip 100 (DreamerV3 2023)
  critic_lr: 3.0e-5           # Adam, eps 1e-5, clip 100 (DreamerV3 2023)
  critic_bins: 255            # two-hot bins on [-20, 20] in symlog space (DreamerV3)
  slow_critic_rate: 0.02      # EMA rate of the slow critic per update (DreamerV3)
  bc_start: 1.0               # beta_BC at iteration 0 (oracle warm start)
  bc_decay_iters: 200         # beta_BC anneals linearly to 0 over these iterations
  bc_heads: skill             # skill = the paper (BC on the categorical skill head only) | all = also the oracle's zero guidance offset and open gate (docs/DEVIATIONS.md)
  hidden: [512, 512]          # actor and critic MLP widths (Linear-LayerNorm-SiLU)
  collect_steps: 1            # real macro steps per env per iteration with the current HLC (Algorithm 1 l. 12)
  wm_updates: 1               # world-model updates per iteration (Algorithm 1 l. 14)
  updates_per_iter: 1         # imagination batches (critic + actor updates) per iteration (l. 15-18)
  buffer_capacity: 1000000    # replay buffer size; the oldest transitions leave first (FIFO refresh)
  actor_grad_clip: 100.0      # DreamerV3
  critic_grad_clip: 100.0     # DreamerV3
  slow_critic_weight: 1.0     # weight of the slow-critic regularizer (DreamerV3)
  checkpoint_every: 10        # iterations between checkpoints of both models (resume point)
  mf_rollout: 16              # mf only: real macro steps per env per PPO iteration
  mf_budget: own              # mf only: own = hlc.iterations; lucid = as many iterations as give LUCID's real transitions (prefill + its collection)
  mf_epochs: 4                # mf only: PPO epochs per iteration
  mf_minibatches: 4           # mf only
  mf_clip: 0.2                # mf only: PPO ratio clip (Schulman et al.)

evaluate:
  seeds: [0, 1, 2]            # three evaluation seeds (paper)
  threshold: 0.2              # m; placement success radius (paper)
  start_jitter: {root_xy: 0.1, root_yaw: 0.2, box_xy: 0.02, box_yaw: 0.1}  # m / rad: each seed's resets move the start pose and objects by uniform +- these, so seeds play different episodes (ours; 0 = the task's poses)
  methods: [lucid, fsm, oracle]  # lucid = this config's trained HLC (hlc.algo: wm or mf); fsm = TokenHSI-style adapter; oracle = psi
  fsm_dwell: 20               # control steps under 0.3 m before the FSM advances (TokenHSI adapter)
  fsm_reset: true             # FSM baseline: teleport the humanoid to a favourable pose at each handoff (paper's adapters)
  splits: [id, ood, ext]      # task splits to evaluate (ext = the 2..5-object extension set, Fig. 3)
  recordings_per_split: 2     # episodes per split written as rerun recordings, colored by skill
  frames_per_episode: 8       # Fig. 2 filmstrips: frames kept per room type (first lucid ID episode; needs EGL; 0 = none)
  probe_envs: 100             # Fig. 6: envs driven per interface, commands assigned round robin
  probe_steps: 6              # Fig. 6: macro steps each command is held, from a reachable state
  probe_approach: 15          # Fig. 6: oracle macro steps allowed to reach the object before a state is dropped
  probe_trees: 200            # Fig. 6: random-forest size of the five-fold command decoder
  probe_tsne_iters: 1000      # Fig. 6: t-SNE optimisation iterations (scikit-learn default)

report:
  filmstrip_frames: 6         # frames per filmstrip (Fig. 2 style), when frames are recorded
