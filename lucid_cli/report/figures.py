"""The paper's figures as PNGs (matplotlib, Agg).

Every figure is a pure function of its data; PNGs are written without a Software/date tag, so
the same data give the same bytes on the same matplotlib build.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import numpy as np  # noqa: E402

from lucid_cli.report.paper import LIFT_THRESHOLD  # noqa: E402

# Skill colors of the paper's Fig. 2 caption: locomotion blue, fetch yellow, transport green,
# release red, transit purple.
SKILL_COLORS = ("#1f77b4", "#e6b800", "#2ca02c", "#d62728", "#9467bd")
MEASURED_COLORS = ("#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
METHOD_COLORS = {"LUCID": "#ff7f0e", "HumanVLA": "#1f77b4", "InterMimic": "#7f7f7f", "TokenHSI": "#2ca02c"}
DPI = 120


def _style() -> None:
    plt.rcParams.update({"svg.hashsalt": "lucid", "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return path


def fig3_extension(curves: dict[str, dict[int, tuple[float, float | None]]], paper_points: dict[str, dict[int, float]], path: Path) -> Path:
    """SR_k (%) against the number of objects k = 1..5: measured curves with std whiskers, and
    the paper's values stated in its text as hollow markers."""
    _style()
    fig, ax = plt.subplots(figsize=(4.6, 3.4))
    for i, (label, pts) in enumerate(curves.items()):
        ks = sorted(k for k, v in pts.items() if v is not None and v[0] is not None)
        if not ks:
            continue
        mean = [pts[k][0] for k in ks]
        std = [pts[k][1] or 0.0 for k in ks]
        ax.errorbar(ks, mean, yerr=std, marker="o", capsize=3, label=f"{label} (measured)",
                    color=MEASURED_COLORS[i % len(MEASURED_COLORS)])
    for label, pts in paper_points.items():
        ks = sorted(pts)
        ax.plot(ks, [pts[k] for k in ks], linestyle="none", marker="D", markerfacecolor="none",
                color=METHOD_COLORS.get(label, "k"), label=f"{label} (paper text)")
    ax.set_xticks([1, 2, 3, 4, 5])
    ax.set_xlim(0.7, 5.3)
    ax.set_ylim(-3, 103)
    ax.set_xlabel("number of objects k")
    ax.set_ylabel("SR$_k$ (%)")
    ax.set_title("Success rate against the number of objects")
    ax.legend(fontsize=6, loc="upper right")
    return _save(fig, path)


def hlc_budget(curves: dict[str, tuple[list[int], list[float | None]]], path: Path) -> Path:
    """Success of each HLC's real training episodes (%) against the real macro transitions it had
    learned from (log x): the equal-real-samples view of Table 2 (not a figure of the paper)."""
    _style()
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for label, (x, y) in curves.items():
        ax.plot(x, [math.nan if v is None else 100.0 * v for v in y], label=label, lw=1.2)
    ax.set_xscale("log")
    ax.set_xlabel("real macro transitions learned from")
    ax.set_ylabel("success of real training episodes (%)")
    ax.set_ylim(-2, 102)
    ax.set_title("HLC learning against real data")
    ax.legend(fontsize=6, loc="upper left")
    return _save(fig, path)


def fig4_rmse(dims: list[str], rmse: list[float], se: list[float], persistence: list[float] | None, path: Path) -> Path:
    """One-step RMSE per task-critical dimension, standard-error whiskers, persistence beside."""
    _style()
    fig, ax = plt.subplots(figsize=(4.6, 3.2))
    x = np.arange(len(dims))
    width = 0.38 if persistence is not None else 0.6
    ax.bar(x, rmse, width, yerr=se, capsize=3, color="#1f77b4", label="world model")
    if persistence is not None:
        ax.bar(x + width, persistence, width, color="#bbbbbb", label="persistence (s' = s)")
        ax.set_xticks(x + width / 2)
    else:
        ax.set_xticks(x)
    ax.set_xticklabels([d.replace("_", "\n") for d in dims], fontsize=7)
    ax.set_ylabel("one-step RMSE")
    ax.set_title("World-model one-step error")
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig5_rollout(dims: list[str], sim: np.ndarray, one_step: np.ndarray, imagined: np.ndarray, path: Path) -> Path:
    """Open-loop rollout (T+1, D): simulator (black), one-step predictions (dashed blue),
    imagined rollout (orange), one panel per dimension."""
    _style()
    d = len(dims)
    cols = min(d, 2)
    rows = int(np.ceil(d / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.6, 1.8 * rows), squeeze=False)
    t = np.arange(sim.shape[0])
    for i, name in enumerate(dims):
        ax = axes[i // cols][i % cols]
        ax.plot(t, sim[:, i], color="black", label="simulator")
        ax.plot(t, one_step[:, i], color="#1f77b4", linestyle="--", label="one-step")
        ax.plot(t, imagined[:, i], color="#ff7f0e", label="imagined")
        ax.set_title(name, fontsize=8)
        ax.set_xlabel("macro step")
    for j in range(d, rows * cols):
        axes[j // cols][j % cols].axis("off")
    axes[0][0].legend(fontsize=6)
    return _save(fig, path)


def fig5_horizon(horizons: list[int], rmse: list[float], persistence: list[float] | None, path: Path) -> Path:
    """Open-loop error against the imagination horizon, persistence as the reference."""
    _style()
    fig, ax = plt.subplots(figsize=(4.6, 3.0))
    ax.plot(horizons, rmse, marker="o", color="#ff7f0e", label="imagined (open loop)")
    if persistence is not None:
        ax.plot(horizons, persistence, marker="s", color="#7f7f7f", label="persistence")
    ax.set_xlabel("horizon (macro steps)")
    ax.set_ylabel("RMSE, continuous state")
    ax.set_title("Open-loop error by horizon")
    ax.legend(fontsize=7)
    return _save(fig, path)


def fig6_latent(probes: dict[str, dict], paper_accuracies: tuple[float, ...], path: Path) -> Path:
    """Top: t-SNE per interface colored by command. Bottom left: balanced accuracy (measured
    bars, the paper's unassigned pair as lines, chance line). Bottom right: each command's lift fraction vs 0.4."""
    _style()
    names = list(probes)
    fig = plt.figure(figsize=(6.4, 5.6))
    grid = fig.add_gridspec(2, max(2, len(names)))
    for i, name in enumerate(names):
        ax = fig.add_subplot(grid[0, i])
        emb = np.asarray(probes[name]["tsne"], dtype=float)
        labels = np.asarray(probes[name]["labels"], dtype=int)
        cmds = probes[name]["commands"]
        for c in range(len(cmds)):
            sel = labels == c
            if sel.any():
                ax.scatter(emb[sel, 0], emb[sel, 1], s=6, color=SKILL_COLORS[c % len(SKILL_COLORS)], label=cmds[c])
        ax.set_title(f"{name} (t-SNE)", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        if i == 0:
            ax.legend(fontsize=5, markerscale=1.5)
    ax = fig.add_subplot(grid[1, 0])
    x = np.arange(len(names))
    ax.bar(x, [probes[n]["balanced_accuracy"] for n in names], 0.6, color="#1f77b4", label="measured")
    for k, acc in enumerate(paper_accuracies):  # the paper does not say which interface has which
        ax.axhline(acc, color="k", linestyle="--", linewidth=0.8, label="paper (unassigned pair)" if k == 0 else None)
    ax.axhline(probes[names[0]]["chance"], color="gray", linestyle=":", label="chance")
    ax.set_xticks(x)
    ax.set_xticklabels(names, fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("balanced accuracy (5-fold RF)")
    ax.legend(fontsize=6)
    ax = fig.add_subplot(grid[1, 1])
    width = 0.8 / max(1, len(names))
    for i, name in enumerate(names):
        lf = probes[name]["lift_fraction"]
        cmds = probes[name]["commands"]
        ax.bar(np.arange(len(cmds)) + i * width, [lf[c] for c in cmds], width, label=name, color=f"C{i}")
    ax.axhline(LIFT_THRESHOLD, color="red", linestyle="--", label=f"{LIFT_THRESHOLD} sustained")
    n_cmd = len(probes[names[0]]["commands"])
    ax.set_xticks(np.arange(n_cmd) + width * (len(names) - 1) / 2)
    ax.set_xticklabels([f"c{c}" for c in range(n_cmd)], fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of time lifting")
    ax.legend(fontsize=6)
    return _save(fig, path)


def filmstrip(room: str, frames: list[tuple[np.ndarray, int]], path: Path) -> Path:
    """Fig. 2 style: evaluation frames side by side, each framed in its active skill's color."""
    _style()
    fig, axes = plt.subplots(1, len(frames), figsize=(1.6 * len(frames), 1.8), squeeze=False)
    for ax, (img, skill) in zip(axes[0], frames):
        ax.imshow(img)
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_edgecolor(SKILL_COLORS[skill % len(SKILL_COLORS)])
            spine.set_linewidth(4)
    fig.suptitle(room, fontsize=9)
    return _save(fig, path)
