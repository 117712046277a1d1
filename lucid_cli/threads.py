"""Torch's intra-op thread count while a stage body or benchmark runs.

Small networks on 2 cores shared with MuJoCo's physics threads: OpenMP spin-waiting made
two torch threads 5x slower than one for LLC training and about 20x slower for frozen-LLC
inference on this machine (measured, see docs/BENCHMARKS.md). `run.torch_threads` sets it.
"""

from __future__ import annotations

import contextlib
from typing import Iterator


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Use `n` torch threads inside the block (None or 0: leave torch's default)."""
    if not n:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(before)
