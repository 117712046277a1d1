"""What a bit-identical LLC resume needs beyond rsl-rl's checkpoint (issue 12).

rsl-rl's checkpoint holds the networks, the optimisers and the iteration. A run resumed from that
alone starts its next rollout from fresh resets, an empty AMP replay and fresh random streams: a
valid continuation, but other weights than an uninterrupted run commits. `capture` records the
rest at the point where the checkpoint is written (after an update, before the next rollout):
the env's physics rows and task arrays (`LlcEnv.state_dict`), the oracle wrapper's latent,
tracker and guidance state, the AMP replay, every random stream (torch's global one, the env's,
the samplers') and the logger's running episode sums. `restore` puts them back.

Limits: an env without `state_dict` (a test double, the warp backend) resumes as before; with
`--nproc N` only rank 0 writes checkpoints, so ranks 1..N-1 resume from fresh resets.
"""

from __future__ import annotations

import collections

import numpy as np
import torch

from lucid_cli.state_copy import copy_state, load_state


def _sampler_stream(sampler):
    """The random generator a demo sampler draws from (its `rng` or `generator` attribute)."""
    return getattr(sampler, "rng", None) or getattr(sampler, "generator", None)


def _stream_state(gen):
    return gen.bit_generator.state if isinstance(gen, np.random.Generator) else gen.get_state()


def _set_stream(gen, state) -> None:
    if isinstance(gen, np.random.Generator):
        gen.bit_generator.state = state
    else:
        gen.set_state(state)


def capture(tracked, alg, logger) -> dict | None:
    """The resume state of one stage (the SkillEnv `tracked`, AMPPPO `alg`, the runner's logger),
    or None when the env cannot give its state."""
    env = tracked.env
    env_state = env.state_dict() if callable(getattr(env, "state_dict", None)) else None
    if env_state is None:
        return None
    demo = _sampler_stream(alg.demo_sampler)
    return {
        "env": env_state,
        "skill_env": {"skill": tracked.skill.clone(), "sampler": copy_state(tracked.sampler),
                      "tracker": copy_state(tracked.tracker),
                      "guidance": copy_state(tracked.guidance) if tracked.guidance is not None else None},
        "alg": {"replay": {**alg.replay.state_dict(), "generator": alg.replay.generator.get_state()},
                "generator": alg.generator.get_state(), "learning_rate": alg.learning_rate},
        "demo_stream": None if demo is None else _stream_state(demo),
        "torch_rng": torch.get_rng_state(),
        "logger": {"rewbuffer": list(logger.rewbuffer), "lenbuffer": list(logger.lenbuffer),
                   "cur_reward_sum": logger.cur_reward_sum.clone(),
                   "cur_episode_length": logger.cur_episode_length.clone()},
    }


def restore(tracked, alg, logger, state: dict) -> None:
    """Put capture's state back (the networks come from the rsl-rl part of the checkpoint)."""
    tracked.env.load_state_dict(state["env"])
    sk = state["skill_env"]
    tracked.skill = sk["skill"].clone()
    load_state(tracked.sampler, sk["sampler"])
    load_state(tracked.tracker, sk["tracker"])
    if sk["guidance"] is not None and tracked.guidance is not None:
        load_state(tracked.guidance, sk["guidance"])
    a = state["alg"]
    alg.replay.load_state_dict(a["replay"])
    alg.replay.generator.set_state(a["replay"]["generator"])
    alg.generator.set_state(a["generator"])
    alg.learning_rate = a["learning_rate"]
    demo = _sampler_stream(alg.demo_sampler)
    if demo is not None and state["demo_stream"] is not None:
        _set_stream(demo, state["demo_stream"])
    torch.set_rng_state(state["torch_rng"])
    lg = state["logger"]
    logger.rewbuffer = collections.deque(lg["rewbuffer"], maxlen=logger.rewbuffer.maxlen)
    logger.lenbuffer = collections.deque(lg["lenbuffer"], maxlen=logger.lenbuffer.maxlen)
    logger.cur_reward_sum.copy_(lg["cur_reward_sum"])
    logger.cur_episode_length.copy_(lg["cur_episode_length"])
