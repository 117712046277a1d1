"""The array namespace of the env's per-step math: NumPy itself for NumPy arrays (the cpu
backend; NumPy 2.1+ has the array API's names: concat, astype, linalg.vector_norm, clip(min=)),
array_api_compat's torch namespace for torch tensors (the warp backend's device arrays).

Why not array_api_compat's NumPy wrapper as well: measured on this machine, its clip costs 20 us
against NumPy's 3 us and every namespace lookup 1.4 us, at 64 envs a visible share of a step.
"""

from __future__ import annotations

import numpy as np
from array_api_compat import array_namespace, device, is_torch_array

__all__ = ["namespace", "device", "is_torch_array"]


def namespace(x):
    """The namespace to compute on x with: numpy for a NumPy array, else array_api_compat's."""
    return np if isinstance(x, np.ndarray) else array_namespace(x)
