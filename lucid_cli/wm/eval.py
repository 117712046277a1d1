"""Held-out evaluation of the world model against the persistence baseline (predict no change).

- one-step RMSE per continuous dimension (physical units), model and persistence;
- flag accuracy (threshold 0.5), model and persistence;
- continuation AUC (scikit-learn ROC AUC; None when the slice holds only one class);
- open-loop error by horizon h = 1..H: start from a real state, feed the real action sequence
  through the model (its own predictions as the next inputs, flags thresholded at 0.5), and
  compare with the real state h steps later (RMSE over all continuous dims, and per dim).
"""

from __future__ import annotations

import numpy as np
import torch

from lucid_cli.wm.buffer import MacroBuffer
from lucid_cli.wm.model import WorldModel


def _rmse(err: torch.Tensor) -> list[float]:
    return err.pow(2).mean(0).sqrt().tolist()


def _rmse_se(err: torch.Tensor) -> list[float]:
    """Standard error of each dimension's RMSE (delta method: se(MSE) / (2 RMSE))."""
    sq = err.pow(2)
    n = max(sq.shape[0], 1)
    rmse = sq.mean(0).sqrt().clamp(min=1e-12)
    return (sq.std(0, unbiased=n > 1) / n**0.5 / (2 * rmse)).tolist()


@torch.no_grad()
def one_step_metrics(wm: WorldModel, held: MacroBuffer) -> dict:
    b = held.tensors()
    p = wm.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])
    out: dict = {
        "n": len(held),
        "rmse_per_dim": _rmse(p["s_c"] - b["s_c_next"]),
        "se_per_dim": _rmse_se(p["s_c"] - b["s_c_next"]),
        "persistence_rmse_per_dim": _rmse(b["s_c"] - b["s_c_next"]),
    }
    out["rmse"] = float((p["s_c"] - b["s_c_next"]).pow(2).mean().sqrt())
    out["persistence_rmse"] = float((b["s_c"] - b["s_c_next"]).pow(2).mean().sqrt())
    if held.d_f:
        out["flag_accuracy"] = float(((p["flag_prob"] > 0.5).float() == b["s_f_next"]).float().mean())
        out["persistence_flag_accuracy"] = float((b["s_f"] == b["s_f_next"]).float().mean())
    cont = b["cont"].numpy()
    if len(np.unique(cont)) == 2:
        from sklearn.metrics import roc_auc_score

        out["cont_auc"] = float(roc_auc_score(cont, p["cont"].numpy()))
    else:
        out["cont_auc"] = None  # one class only: AUC undefined
    out["cont_rate"] = float(cont.mean()) if len(cont) else None
    return out


@torch.no_grad()
def open_loop_errors(wm: WorldModel, held: MacroBuffer, horizon: int = 12) -> dict:
    """RMSE by horizon over all sequences of length h in the held-out slice (h = 1..horizon)."""
    res = {"horizon": [], "rmse": [], "persistence_rmse": [], "rmse_per_dim": [], "sequences": []}
    for h in range(1, horizon + 1):
        seq = held.sequences(h)
        if len(seq) == 0:
            break
        d = held.data
        s_c = torch.as_tensor(d["s_c"][seq[:, 0]])
        s_f = torch.as_tensor(d["s_f"][seq[:, 0]])
        start = s_c.clone()
        for k in range(h):
            rows = seq[:, k]
            p = wm.predict(s_c, s_f, torch.as_tensor(d["skill"][rows]), torch.as_tensor(d["offset"][rows]), torch.as_tensor(d["gate"][rows]))
            s_c, s_f = p["s_c"], (p["flag_prob"] > 0.5).float()
        real = torch.as_tensor(d["s_c_next"][seq[:, -1]])
        res["horizon"].append(h)
        res["sequences"].append(int(len(seq)))
        res["rmse"].append(float((s_c - real).pow(2).mean().sqrt()))
        res["persistence_rmse"].append(float((start - real).pow(2).mean().sqrt()))
        res["rmse_per_dim"].append(_rmse(s_c - real))
    return res


@torch.no_grad()
def open_loop_example(wm: WorldModel, held: MacroBuffer, horizon: int = 12, which: int = 0) -> dict | None:
    """One real sequence of `horizon` steps: simulator states, one-step and open-loop predictions."""
    seq = held.sequences(horizon)
    if len(seq) == 0:
        return None
    rows = seq[which % len(seq)]
    d = held.data
    t = lambda k, r: torch.as_tensor(d[k][r])
    one = wm.predict(t("s_c", rows), t("s_f", rows), t("skill", rows), t("offset", rows), t("gate", rows))["s_c"]
    s_c, s_f = t("s_c", rows[:1]), t("s_f", rows[:1])
    imagined = []
    for r in rows:
        p = wm.predict(s_c, s_f, t("skill", [r]), t("offset", [r]), t("gate", [r]))
        s_c, s_f = p["s_c"], (p["flag_prob"] > 0.5).float()
        imagined.append(s_c[0].tolist())
    return {
        "episode": int(d["episode"][rows[0]]),
        "start_step": int(d["step"][rows[0]]),
        "real": [d["s_c"][rows[0]].tolist()] + d["s_c_next"][rows].tolist(),
        "one_step": one.tolist(),
        "open_loop": imagined,
        "skills": d["skill"][rows].tolist(),
    }


def evaluate_wm(wm: WorldModel, held: MacroBuffer, horizon: int = 12) -> dict:
    wm.eval()
    out = {"one_step": one_step_metrics(wm, held), "open_loop": open_loop_errors(wm, held, horizon)}
    wm.train()
    return out
