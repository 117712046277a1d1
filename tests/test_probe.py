"""The latent probe: decodable commands score high, shuffled labels score chance."""

import numpy as np

from lucid_cli.evaluation.probe import lift_fractions, motion_features, probe_commands, probe_record


def _separable(n_per=40, n_cmd=5, d=8, seed=0):
    rng = np.random.default_rng(seed)
    centers = rng.normal(size=(n_cmd, d)) * 4.0
    y = np.repeat(np.arange(n_cmd), n_per)
    return centers[y] + rng.normal(size=(len(y), d)), y


def test_separable_commands_decode_with_high_balanced_accuracy():
    x, y = _separable()
    res = probe_commands(x, y, seed=0)
    assert res["balanced_accuracy"] > 0.95
    assert len(res["fold_scores"]) == 5
    assert res["tsne"].shape == (len(y), 2) and np.isfinite(res["tsne"]).all()
    assert res["chance"] == 0.2


def test_shuffled_labels_score_chance():
    x, y = _separable()
    y = np.random.default_rng(1).permutation(y)
    res = probe_commands(x, y, seed=0)
    assert abs(res["balanced_accuracy"] - 0.2) < 0.12


def test_probe_is_deterministic_for_a_seed():
    x, y = _separable(n_per=15)
    a, b = probe_record("structured", list("abcde"), x, y, np.zeros(len(y)), 3), probe_record("structured", list("abcde"), x, y, np.zeros(len(y)), 3)
    assert a == b


def test_lift_fractions_average_per_command():
    lifting = np.array([[1, 1, 0, 0], [1, 1, 1, 1], [0, 0, 0, 0]], dtype=bool)
    assert lift_fractions(lifting, np.array([0, 0, 1]), ["a", "b", "c"]) == {"a": 0.75, "b": 0.0, "c": 0.0}


def test_motion_features_see_lifting_and_walking():
    t = np.linspace(0, 1, 31)
    n = 2
    root = np.zeros((n, 31, 3)); root[..., 2] = 0.9
    root[1, :, 0] = t  # env 1 walks 1 m in 1 s
    obj = np.zeros((n, 31, 3)); obj[..., 0] = 2.0; obj[..., 2] = 0.2
    obj[0, 15:, 2] = 0.6  # env 0 lifts the box
    hands = obj.copy()
    f = motion_features(root, hands, obj, np.full(n, 0.2), dt=1 / 30)
    assert f.shape == (2, 12)
    assert f[1, 0] > 0.9 and f[0, 0] < 1e-9  # mean planar speed
    assert f[0, 9] > 0.39 and f[1, 9] == 0.0  # max lift
