"""`lucid bench wm`: world-model training throughput (single-step updates per second).

For each size (a profile name whose `wm:` section gives the hidden widths and batch size) one
update is: sample a mini-batch from a replay buffer of synthetic transitions with the humanoid's
s^H dimensions, update the running statistics, compute L_WM (Eq. 6), backward, clip, Adam.
Also timed in the same run: the forward pass alone, so the ratio says how much of an update is
the backward pass and the optimizer.
"""

from __future__ import annotations


import numpy as np
import torch

from lucid_cli.bench import rate
from lucid_cli.config import load_config
from lucid_cli.wm.buffer import WM_FIELDS, MacroBuffer
from lucid_cli.wm.losses import WMTrainer, wm_loss
from lucid_cli.wm.model import WorldModel


def synthetic_buffer(d_c: int, d_f: int, n: int, seed: int = 0) -> MacroBuffer:
    g = np.random.default_rng(seed)
    buf = MacroBuffer(d_c, d_f, capacity=n)
    s_c = g.normal(size=(n, d_c))
    buf.add({
        "s_c": s_c, "s_f": g.integers(0, 2, (n, d_f)), "skill": g.integers(0, 5, n), "offset": g.uniform(-0.5, 0.5, (n, 2)),
        "gate": g.integers(0, 2, n), "s_c_next": s_c + 0.1 * g.normal(size=(n, d_c)), "s_f_next": g.integers(0, 2, (n, d_f)),
        "cont": (g.uniform(size=n) > 0.05), "done": np.zeros(n), "oracle": g.integers(0, 5, n),
        "episode": np.arange(n) // 30, "step": np.arange(n) % 30,
    })
    return buf


def _dims(cfg: dict) -> tuple[int, int]:
    from lucid_cli.sim import macro_state as MS

    return MS.CONT_DIM, len(MS.flag_names(int(cfg["sim"]["max_boxes"])))


def bench_wm(sizes=("cpu", "paper"), updates: int = 30, device: str = "cpu", seed: int = 0, threads: int = 1) -> dict:
    """threads: torch intra-op threads (1 by default: on a shared 2-core machine more threads only
    add contention; the figures say which count produced them)."""
    torch.set_num_threads(max(1, int(threads)))
    results = []
    for size in sizes:
        cfg = load_config(size)
        w = cfg["wm"]
        d_c, d_f = _dims(cfg)
        torch.manual_seed(seed)
        wm = WorldModel(d_c, d_f, int(cfg["llc"]["latent"]["n_skills"]), float(cfg["sim"]["guidance_offset_max"]), list(w["hidden"])).to(device)
        trainer = WMTrainer(wm, float(w["learning_rate"]), float(w["grad_clip"]))
        bs = int(w["batch_size"])
        buf = synthetic_buffer(d_c, d_f, max(10 * bs, 10_000), seed)
        rng = np.random.default_rng(seed)
        fixed = buf.sample(bs, rng, device=device, fields=WM_FIELDS)
        ups = rate(lambda: trainer.update(buf.sample(bs, rng, device=device, fields=WM_FIELDS)), updates, warmup=3)

        def fwd():
            with torch.no_grad():
                wm_loss(wm, fixed)

        fps = rate(fwd, updates, warmup=3)
        results.append({
            "size": size, "hidden": "x".join(map(str, w["hidden"])), "batch": bs, "params": sum(p.numel() for p in wm.parameters()),
            "updates_per_s": ups, "transitions_per_s": ups * bs, "forward_per_s": fps, "update_vs_forward": ups / fps,
        })
    return {"device": device, "threads": torch.get_num_threads(), "results": results}
