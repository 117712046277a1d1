"""Copies of an object's stateful attributes, and putting them back: what an exact resume of a
long run saves of objects rsl-rl does not checkpoint (lucid_cli/llc/resume.py, LlcEnv.state_dict)."""

from __future__ import annotations

import numbers

import numpy as np
import torch


def copy_state(obj, skip=()) -> dict:
    """Copies of obj's attributes that carry state: arrays, tensors, random generators, numbers."""
    out = {}
    for name, value in vars(obj).items():
        if name in skip:
            continue
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
        elif isinstance(value, torch.Tensor):
            out[name] = value.detach().clone()
        elif isinstance(value, np.random.Generator):
            out[name] = {"numpy_generator": value.bit_generator.state}
        elif isinstance(value, torch.Generator):
            out[name] = {"torch_generator": value.get_state()}
        elif isinstance(value, (numbers.Number, np.generic)):
            out[name] = value
    return out


def load_state(obj, state: dict) -> None:
    """Put copy_state's copies back: arrays and tensors in place where the shape matches (other
    objects may hold references to them), generators by their state."""
    for name, value in state.items():
        current = getattr(obj, name, None)
        if isinstance(value, dict) and "numpy_generator" in value:
            current.bit_generator.state = value["numpy_generator"]
        elif isinstance(value, dict) and "torch_generator" in value:
            current.set_state(value["torch_generator"])
        elif isinstance(current, np.ndarray) and current.shape == value.shape and current.flags.writeable:
            current[...] = value
        elif isinstance(current, torch.Tensor) and current.shape == value.shape:
            current.copy_(value)
        else:
            setattr(obj, name, value.copy() if hasattr(value, "copy") else value)
