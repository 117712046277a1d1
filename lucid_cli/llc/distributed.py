"""Data-parallel LLC training: `llc.ppo.num_processes` ranks on this machine, each stepping its
own `num_envs` envs, gradients averaged through torch.distributed.

rsl-rl-lib does the collective work (gradient buckets, normaliser statistics, the KL of its
adaptive rule) but configures only CUDA + nccl; `init_process_group` here adds the gloo path
for CPU ranks. A stage launches its ranks with `launch`: rank 0 writes checkpoints and the
artifact, the others only train; rank 0 is the launching process itself. One iteration is `num_processes x num_envs x num_steps_per_env`
samples, so the result depends on the count, and it is part of the LLC stages' keys.
"""

from __future__ import annotations

import datetime
import os
import re
import socket
from typing import Callable

import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from lucid_cli.errors import LucidError

RANK_SEED_STRIDE = 10_000  # rank r's envs, oracle and action noise use seed + r * stride
GLOO_TIMEOUT_S = 300       # CPU ranks: rendezvous and every collective (an iteration takes seconds here)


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
    if str(device).startswith("cuda"):
        dist.init_process_group("nccl", rank=rank, world_size=size)
    else:  # a rank that died before joining, or a stuck collective, fails the others after this long
        dist.init_process_group("gloo", rank=rank, world_size=size, timeout=datetime.timedelta(seconds=GLOO_TIMEOUT_S))


def rank_threads(threads: int, world: int) -> int:
    """Physics threads of one rank: `run.threads` if set, else this machine's cores shared among the ranks."""
    if threads or world == 1:
        return threads
    return max(1, (os.cpu_count() or 1) // world)


def rank_device(device: str) -> str:
    """Rank r learns on cuda:r (its local GPU) when the run's device is CUDA."""
    if str(device).startswith("cuda"):
        return f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}"
    return str(device)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank_env(rank: int, size: int, port: int) -> dict[str, str]:
    return {"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(size),
            "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)}


def _spawned_rank(index: int, size: int, port: int, payload: bytes) -> None:
    """Ranks 1..n-1 in fresh interpreters: the stage's closures arrive cloudpickled."""
    import cloudpickle

    os.environ.update(_rank_env(index + 1, size, port))
    fn, args = cloudpickle.loads(payload)
    try:
        fn(*args)
    finally:
        if dist.is_initialized():
            dist.destroy_process_group()


def _rank_failure(e: Exception, n: int, what: str) -> LucidError:
    """One line for a spawned rank that raised or died (error_index counts from rank 1)."""
    if isinstance(e, mp.ProcessRaisedException):
        last = [line for line in str(e).strip().splitlines() if line.strip()][-1]
        last = re.sub(r"^[\w.]+: ", "", last)  # "lucid_cli.errors.LucidError: ..." -> the message
        return LucidError(f"{what}: rank {e.error_index + 1} of {n} failed: {last}")
    return LucidError(f"{what}: rank {e.error_index + 1} of {n} died (exit code {e.exit_code}); "
                      f"rerun to resume from the last checkpoint")


def launch(n: int, fn: Callable, args: tuple, what: str, rank0_args: tuple | None = None):
    """Run `fn(*args)` as ranks 1..n-1 in spawned processes and as rank 0 here (with `rank0_args`
    if given: what only this process can hold, such as a progress bar); return rank 0's result.
    Spawned, not forked: a fork of a process whose physics or torch threads already ran can
    deadlock. A failing rank stops all and is reported as `what: rank R of n failed: <message>`."""
    import cloudpickle

    port = _free_port()
    payload = cloudpickle.dumps((fn, args))
    ranks = mp.start_processes(_spawned_rank, args=(n, port, payload), nprocs=n - 1, join=False, start_method="spawn")
    saved = {k: os.environ.get(k) for k in _rank_env(0, n, port)}
    os.environ.update(_rank_env(0, n, port))
    try:
        try:
            out = fn(*(rank0_args if rank0_args is not None else args))
        except BaseException as e:
            # a rank that failed first makes rank 0's collective fail: report that rank's error
            if not isinstance(e, KeyboardInterrupt):
                try:
                    ranks.join(timeout=10)
                except (mp.ProcessRaisedException, mp.ProcessExitedException) as first:
                    raise _rank_failure(first, n, what) from None
            raise
        while not ranks.join():
            pass
    except (mp.ProcessRaisedException, mp.ProcessExitedException) as e:
        raise _rank_failure(e, n, what) from None
    finally:
        for p in ranks.processes:  # after a failure the others would wait in the next collective
            if p.is_alive():
                p.terminate()
        if dist.is_initialized():
            dist.destroy_process_group()
        for k, v in saved.items():  # this process goes on with other stages, alone
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return out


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
