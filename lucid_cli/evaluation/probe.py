"""The latent-controllability probe of the paper's Fig. 6.

Each frozen LLC is driven with each of its N commands from the same start states; every rollout
is described by the same kinematic features (`motion_features`), and

- a five-fold random forest decodes the command from the features (balanced accuracy: is the
  behaviour command-decodable at all?),
- t-SNE embeds the features in 2-D, fitted separately per interface,
- `lift_fractions` gives each command's mean fraction of time lifting the object, against the
  paper's 0.4 sustained threshold (is the behaviour task-relevant?).
"""

from __future__ import annotations

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.manifold import TSNE
from sklearn.metrics import balanced_accuracy_score
from sklearn.model_selection import StratifiedKFold

LIFT_THRESHOLD = 0.4  # paper Fig. 6: a command "lifts" when it holds the object up this share of the time


def probe_commands(features: np.ndarray, commands: np.ndarray, seed: int, n_folds: int = 5, n_trees: int = 200,
                   tsne_iters: int = 1000) -> dict:
    """Decode commands from features and embed the features.

    features (n, d) float; commands (n,) int in 0..N-1. Returns balanced_accuracy (mean over
    folds), fold_scores, chance (1 / number of classes), tsne (n, 2) and labels (n,).
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(commands).astype(int)
    if x.ndim != 2 or len(x) != len(y):
        raise ValueError(f"features must be (n, d) with n == len(commands); got {x.shape} and {y.shape}")
    classes, counts = np.unique(y, return_counts=True)
    folds = int(min(n_folds, counts.min()))
    if folds < 2:
        raise ValueError(f"every command needs at least 2 samples for cross-validation; counts {dict(zip(classes, counts))}")
    scale = x.std(axis=0)
    x = (x - x.mean(axis=0)) / np.where(scale > 1e-12, scale, 1.0)  # trees do not care; t-SNE does
    scores = []
    for train, test in StratifiedKFold(folds, shuffle=True, random_state=seed).split(x, y):
        forest = RandomForestClassifier(n_estimators=n_trees, random_state=seed, n_jobs=1)
        forest.fit(x[train], y[train])
        scores.append(float(balanced_accuracy_score(y[test], forest.predict(x[test]))))
    perplexity = float(min(30.0, max(2.0, (len(x) - 1) / 3.0)))
    tsne = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed, max_iter=max(250, int(tsne_iters))).fit_transform(x)
    return {
        "balanced_accuracy": float(np.mean(scores)),
        "fold_scores": scores,
        "chance": 1.0 / len(classes),
        "tsne": tsne,
        "labels": y,
        "n_states": int(len(y)),
    }


def motion_features(root_pos: np.ndarray, hands_pos: np.ndarray, object_pos: np.ndarray, object_rest_z: np.ndarray, dt: float) -> np.ndarray:
    """Identical kinematic descriptors for any interface: (n, 12) from rollouts of T steps.

    root_pos (n, T, 3), hands_pos (n, T, 3) mean hand, object_pos (n, T, 3), object_rest_z (n,),
    dt the control period in s. Features: mean/std planar root speed, root height mean/std,
    net heading change, root-object xy distance start/end change, hand-object distance mean/min,
    object lift mean/max, hand height mean, object planar displacement.
    """
    vel = np.diff(root_pos[..., :2], axis=1) / dt
    speed = np.linalg.norm(vel, axis=-1)
    heading = np.arctan2(vel[..., 1], vel[..., 0])
    dheading = np.angle(np.exp(1j * np.diff(heading, axis=1))).sum(axis=1) if heading.shape[1] > 1 else np.zeros(len(root_pos))
    ro = np.linalg.norm(root_pos[..., :2] - object_pos[..., :2], axis=-1)
    ho = np.linalg.norm(hands_pos - object_pos, axis=-1)
    lift = object_pos[..., 2] - object_rest_z[:, None]
    obj_move = np.linalg.norm(object_pos[:, -1, :2] - object_pos[:, 0, :2], axis=-1)
    return np.stack([
        speed.mean(1), speed.std(1), root_pos[..., 2].mean(1), root_pos[..., 2].std(1), dheading,
        ro[:, -1] - ro[:, 0], ho.mean(1), ho.min(1), lift.mean(1), lift.max(1), hands_pos[..., 2].mean(1), obj_move,
    ], axis=1)


def lift_fractions(lifting: np.ndarray, commands: np.ndarray, names: list[str]) -> dict[str, float]:
    """Each command's mean fraction of time lifting. lifting (n, T) bool (or (n,) fractions)."""
    frac = np.asarray(lifting, dtype=np.float64)
    frac = frac.mean(axis=1) if frac.ndim == 2 else frac
    y = np.asarray(commands).astype(int)
    return {name: float(frac[y == c].mean()) if (y == c).any() else 0.0 for c, name in enumerate(names)}


def probe_record(interface: str, names: list[str], features: np.ndarray, commands: np.ndarray, lifting: np.ndarray, seed: int,
                 **probe_kw) -> dict:
    """The probe.json the report reads (lucid_cli/report/build.py documents the format)."""
    res = probe_commands(features, commands, seed, **probe_kw)
    return {
        "interface": interface,
        "commands": list(names),
        "labels": res["labels"].tolist(),
        "tsne": np.round(res["tsne"], 5).tolist(),
        "balanced_accuracy": round(res["balanced_accuracy"], 6),
        "fold_scores": [round(s, 6) for s in res["fold_scores"]],
        "chance": res["chance"],
        "lift_fraction": {k: round(v, 6) for k, v in lift_fractions(lifting, commands, names).items()},
        "n_states": res["n_states"],
    }


def drive_commands(env, n_commands: int, command_steps: int, approach_steps: int, exclude: tuple[str, ...] = ("time_frac",),
                   require_reachable: bool = True) -> dict:
    """Collect probe data from a batched macro env (lucid_cli/macro/collect.py MacroEnv).

    Every env first follows the oracle until its `near` flag says the object is reachable
    (at most `approach_steps` macro steps; envs that never get there are dropped; with
    `require_reachable` False every env starts from its reset state), then holds command
    c = env index mod N for `command_steps` macro steps, guidance offset 0, gate open. An episode
    that ends inside the window (a fall) keeps its last state for the rest of it: falling is
    part of what the command did. Features are the same for every interface: mean, std and net
    change of each continuous s^c dimension over the window (minus `exclude`). Lifting is the
    `lifted` flag. Returns {"features" (n, 3 D), "commands" (n,), "lifting" (n, command_steps),
    "ended" (n,) bool}.
    """
    import torch

    lay = env.layout
    flags = list(lay.flag_names)
    near = flags.index("near") if ("near" in flags and require_reachable) else None
    lifted = next((flags.index(n) for n in ("lifted", "held") if n in flags), None)
    keep_dims = [i for i, n in enumerate(lay.cont_names) if n not in exclude]
    b = env.num_envs
    cmd = torch.arange(b) % n_commands
    s_c, s_f, _ = env.reset()
    started = (s_f[:, near] > 0.5) if near is not None else torch.ones(b, dtype=torch.bool)
    ended = np.zeros(b, bool)
    traj: list[list[np.ndarray]] = [[] for _ in range(b)]
    lift: list[list[bool]] = [[] for _ in range(b)]
    zero = torch.zeros(b, 2)
    for _ in range(approach_steps + command_steps):
        if all(len(traj[i]) > command_steps for i in range(b) if started[i]) and bool(started.all()):
            break
        skill = torch.where(started, cmd, env.oracle().long())
        out = env.step(skill, zero, torch.ones(b))
        for i in np.nonzero(started.numpy())[0]:
            if len(traj[i]) > command_steps:
                continue
            if not traj[i]:
                traj[i].append(s_c[i, keep_dims].numpy())
            if ended[i]:  # the episode ended inside the window: hold its last state
                traj[i].append(traj[i][-1])
                lift[i].append(False)
                continue
            traj[i].append(out.s_c_next[i, keep_dims].numpy())
            lift[i].append(bool(out.s_f_next[i, lifted] > 0.5) if lifted is not None else False)
            ended[i] = bool(out.done[i])
        if near is not None:
            started |= out.s_f[:, near] > 0.5
        s_c, s_f = out.s_c, out.s_f
    keep = [i for i in range(b) if len(traj[i]) == command_steps + 1]
    if not keep:
        return {"features": np.zeros((0, 3 * len(keep_dims))), "commands": np.zeros(0, int),
                "lifting": np.zeros((0, command_steps), bool), "ended": np.zeros(0, bool)}
    seqs = np.stack([np.stack(traj[i]) for i in keep])  # (n, W + 1, D)
    feats = np.concatenate([seqs.mean(1), seqs.std(1), seqs[:, -1] - seqs[:, 0]], axis=1)
    return {"features": feats, "commands": cmd[keep].numpy(), "lifting": np.array([lift[i] for i in keep], bool),
            "ended": ended[keep]}
