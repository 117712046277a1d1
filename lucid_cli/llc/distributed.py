"""Data-parallel LLC training: `llc.ppo.num_processes` ranks on this machine, each stepping its
own `num_envs` envs, gradients averaged through torch.distributed.

rsl-rl-lib does the collective work (gradient buckets, normaliser statistics, the KL of its
adaptive rule) but configures only CUDA + nccl; `init_process_group` here adds the gloo path
for CPU ranks. A stage launches its ranks with `launch`: rank 0 writes checkpoints and the
artifact, the others only train. One iteration is `num_processes x num_envs x num_steps_per_env`
samples, so the result depends on the count, and it is part of the LLC stages' keys.
"""

from __future__ import annotations

import os
import re
import socket
from typing import Callable

import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from lucid_cli.errors import LucidError

RANK_SEED_STRIDE = 10_000  # rank r's envs, oracle and action noise use seed + r * stride


def world() -> tuple[int, int]:
    """(rank, world size) of this process; (0, 1) outside a launch."""
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))


def multi_gpu_config() -> dict | None:
    """rsl-rl's `multi_gpu` dict for this rank (None when training alone)."""
    rank, size = world()
    if size <= 1:
        return None
    return {"global_rank": rank, "local_rank": int(os.environ.get("LOCAL_RANK", rank)), "world_size": size}


def init_process_group(device: str) -> None:
    """Join the ranks' group: nccl on CUDA (rsl-rl's choice), gloo on CPU."""
    if dist.is_initialized():
        return
    rank, size = world()
    dist.init_process_group("nccl" if str(device).startswith("cuda") else "gloo", rank=rank, world_size=size)


def rank_device(device: str) -> str:
    """Rank r learns on cuda:r (its local GPU) when the run's device is CUDA."""
    if str(device).startswith("cuda"):
        return f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}"
    return str(device)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank_main(rank: int, size: int, port: int, fn: Callable, args: tuple, results) -> None:
    os.environ.update({"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(size),
                       "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)})
    try:
        out = fn(*args)
        if rank == 0:
            results.put(out)
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()


def launch(n: int, fn: Callable, args: tuple, what: str):
    """Run `fn(*args)` in `n` forked ranks; return rank 0's result. A failing rank stops all
    and is reported as `what: rank R failed: <its last line>`."""
    ctx = mp.get_context("fork")  # the stage's closures (env factory, demo source) are not picklable
    results = ctx.SimpleQueue()
    try:
        mp.start_processes(_rank_main, args=(n, _free_port(), fn, args, results), nprocs=n, join=True, start_method="fork")
    except mp.ProcessRaisedException as e:
        last = [line for line in str(e).strip().splitlines() if line.strip()][-1]
        last = re.sub(r"^[\w.]+: ", "", last)  # "lucid_cli.errors.LucidError: ..." -> the message
        raise LucidError(f"{what}: rank {e.error_index} of {n} failed: {last}") from None
    except mp.ProcessExitedException as e:
        raise LucidError(f"{what}: rank {e.error_index} of {n} died (exit code {e.exit_code}); "
                         f"rerun to resume from the last checkpoint") from None
    if results.empty():
        raise LucidError(f"{what}: rank 0 of {n} returned nothing")
    return results.get()


def all_reduce_mean(value: torch.Tensor) -> torch.Tensor:
    """The mean of `value` over the ranks (itself when training alone)."""
    if not dist.is_initialized():
        return value
    value = value.clone()
    dist.all_reduce(value)
    return value / dist.get_world_size()


def normalize_globally(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """(x - mean) / (std + eps) with mean and unbiased std of the union of every rank's x: what
    one process holding all ranks' samples computes."""
    stats = torch.stack([x.sum(), (x * x).sum(), torch.tensor(float(x.numel()), dtype=x.dtype, device=x.device)])
    dist.all_reduce(stats)
    total, squares, count = stats
    mean = total / count
    std = torch.sqrt(torch.clamp((squares - count * mean * mean) / (count - 1), min=0.0))
    return (x - mean) / (std + eps)
