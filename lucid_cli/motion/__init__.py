"""Reference motions: clip formats, retargeting, procedural synthesis, the motion library.

Public surface:
  MotionLibrary (library.py)  load(folder) / save(folder); sample_states(n, rng, skills, history,
                              box_size) -> RSIStates; rsi_sampler(skills); demo_windows(n, rng,
                              history, skills); demo_sampler(history, skills, seed)
  build_library(cfg, control_dt) (build.py)  the `motion` stage's work
  load_clip(path, skill, fps) (loaders.py)  DeepMimic .txt, AMASS .npz, BVH
  skill_clips(skill, count, ...) (procedural.py)  the embedded default clips
  clip_quality(clip) (quality.py)  skating, penetration, limits, hand-box gap
  amp_features (amp_features.py)  the per-step feature function shared with the env
"""
