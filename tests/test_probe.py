"""The latent probe: decodable commands score high, shuffled labels score chance."""

import numpy as np

from lucid_cli.evaluation.probe import drive_commands, lift_fractions, motion_features, probe_commands, probe_record


def _separable(n_per=20, n_cmd=5, d=8, seed=0):
    rng = np.random.default_rng(seed)
    centers = rng.normal(size=(n_cmd, d)) * 4.0
    y = np.repeat(np.arange(n_cmd), n_per)
    return centers[y] + rng.normal(size=(len(y), d)), y


def test_separable_commands_decode_with_high_balanced_accuracy():
    x, y = _separable()
    res = probe_commands(x, y, seed=0, n_trees=50, tsne_iters=250)
    assert res["balanced_accuracy"] > 0.95
    assert len(res["fold_scores"]) == 5
    assert res["tsne"].shape == (len(y), 2) and np.isfinite(res["tsne"]).all()
    assert res["chance"] == 0.2


def test_shuffled_labels_score_chance():
    x, y = _separable()
    y = np.random.default_rng(1).permutation(y)
    res = probe_commands(x, y, seed=0, n_trees=50, tsne_iters=250)
    assert abs(res["balanced_accuracy"] - 0.2) < 0.12


def test_probe_is_deterministic_for_a_seed():
    x, y = _separable(n_per=6)
    kw = dict(n_trees=20, tsne_iters=250)
    a = probe_record("structured", list("abcde"), x, y, np.zeros(len(y)), 3, **kw)
    b = probe_record("structured", list("abcde"), x, y, np.zeros(len(y)), 3, **kw)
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


def test_drive_commands_on_the_synthetic_chain_separates_commands():
    from lucid_cli.macro.synthetic import ChainMacroEnv

    env = ChainMacroEnv(50, max_steps=40, seed=0)
    data = drive_commands(env, n_commands=5, command_steps=4, approach_steps=0)
    assert data["features"].shape == (50, 9) and sorted(set(data["commands"].tolist())) == [0, 1, 2, 3, 4]
    frac = lift_fractions(data["lifting"], data["commands"], ["loco", "fetch", "transport", "release", "transit"])
    assert frac["loco"] == 0.0 and frac["transit"] == 0.0  # neither ever lifts
    res = probe_commands(data["features"], data["commands"], seed=0, n_trees=50, tsne_iters=250)
    # far from the object only locomotion changes the state: it alone is decodable (1 of 5 + chance)
    assert 0.3 < res["balanced_accuracy"] < 0.7
