"""World model (Eq. 5-6), its replay buffer and MCAP log, and the held-out evaluation."""

import json

import numpy as np
import pytest
import torch

from lucid_cli.macro import Collector, MacroReward, random_policy
from lucid_cli.macro.synthetic import ChainMacroEnv
from lucid_cli.wm import FIELDS, MacroBuffer, RunningNorm, WMTrainer, WorldModel, evaluate_wm, fit, read_mcap_counts, wm_loss, write_mcap


def _pin(wm: WorldModel, delta_bias, flag_bias, cont_bias):
    """Zero every weight of the heads so their outputs are their biases; unit statistics."""
    with torch.no_grad():
        for head, b in ((wm.f_head, delta_bias), (wm.g_head, flag_bias)):
            head.weight.zero_(); head.bias.copy_(torch.tensor(b))
        wm.flag_skip.zero_()
        last = wm.h_net[-1]
        last.weight.zero_(); last.bias.fill_(cont_bias)
        for norm in (wm.in_norm, wm.delta_norm):
            norm.mean.zero_(); norm.var.fill_(1.0 - norm.eps)  # std exactly 1


def test_wm_loss_on_a_known_transition_matches_eq6():
    wm = WorldModel(d_c=2, d_f=1, n_skills=3, offset_max=0.5, hidden=[8])
    _pin(wm, [0.5, -1.0], [0.0], 2.0)
    batch = {
        "s_c": torch.tensor([[1.0, 2.0]]), "s_f": torch.tensor([[0.0]]),
        "skill": torch.tensor([1]), "offset": torch.tensor([[0.1, -0.2]]), "gate": torch.tensor([1.0]),
        "s_c_next": torch.tensor([[2.0, 2.0]]), "s_f_next": torch.tensor([[1.0]]), "cont": torch.tensor([1.0]),
    }
    loss, terms = wm_loss(wm, batch, lambda_flags=2.0, lambda_cont=3.0)
    mse = ((0.5 - 1.0) ** 2 + (-1.0 - 0.0) ** 2) / 2  # residual target (1, 0), prediction (0.5, -1)
    flag = np.log(2.0)  # sigmoid(0) = 0.5 against 1
    cont = -np.log(1 / (1 + np.exp(-2.0)))
    assert terms["wm/mse"] == pytest.approx(mse, rel=1e-5)
    assert float(loss.detach()) == pytest.approx(mse + 2.0 * flag + 3.0 * cont, rel=1e-5)
    pred = wm.predict(batch["s_c"], batch["s_f"], batch["skill"], batch["offset"], batch["gate"])
    assert pred["s_c"][0].tolist() == pytest.approx([1.5, 1.0], rel=1e-5)  # s + f: residual form
    assert float(pred["cont"].detach()) == pytest.approx(1 / (1 + np.exp(-2.0)), rel=1e-5)


def test_continuation_head_reads_the_state_only():
    wm = WorldModel(2, 1, 3, 0.5, [8])
    s_c, s_f = torch.randn(4, 2), torch.zeros(4, 1)
    a = [wm.predict(s_c, s_f, torch.full((4,), k), torch.zeros(4, 2), torch.ones(4))["cont"] for k in range(3)]
    assert torch.equal(a[0], a[1]) and torch.equal(a[1], a[2])


def test_running_norm_matches_the_statistics_of_all_batches_seen():
    n = RunningNorm(3)
    xs = [torch.randn(50, 3) * 4 + 2, torch.randn(7, 3), torch.randn(100, 3) * 0.1 - 5]
    for x in xs:
        n.update(x)
    allx = torch.cat(xs)
    assert torch.allclose(n.mean, allx.mean(0), atol=1e-4)
    assert torch.allclose(n.var, allx.var(0, unbiased=False), rtol=1e-4)


def _rows(n, d_c=2, d_f=1, episode=None):
    g = np.random.default_rng(n)
    return {
        "s_c": g.normal(size=(n, d_c)), "s_f": g.integers(0, 2, (n, d_f)), "skill": g.integers(0, 5, n),
        "offset": g.uniform(-0.5, 0.5, (n, 2)), "gate": g.integers(0, 2, n), "s_c_next": g.normal(size=(n, d_c)),
        "s_f_next": g.integers(0, 2, (n, d_f)), "cont": np.ones(n), "done": np.zeros(n), "oracle": g.integers(0, 5, n),
        "episode": np.arange(n) // 4 if episode is None else episode, "step": np.arange(n) % 4,
    }


def test_buffer_round_trips_through_npz_and_refreshes_fifo(tmp_path):
    buf = MacroBuffer(2, 1, capacity=10)
    buf.add(_rows(8))
    buf.add(_rows(6))
    assert len(buf) == 10
    assert np.allclose(buf.data["s_c"][-6:], _rows(6)["s_c"])  # newest kept
    buf.save(tmp_path / "b.npz")
    back = MacroBuffer.load(tmp_path / "b.npz")
    for k in FIELDS:
        assert np.array_equal(back.data[k], buf.data[k]), k
    with pytest.raises(Exception, match="prefill"):
        MacroBuffer.load(tmp_path / "missing.npz")


def test_buffer_load_keeps_the_saved_capacity_or_a_smaller_one_and_names_missing_fields(tmp_path):
    from lucid_cli.errors import ArtifactError

    buf = MacroBuffer(2, 1, capacity=10)
    buf.add(_rows(8))
    buf.save(tmp_path / "b.npz")
    assert MacroBuffer.load(tmp_path / "b.npz").capacity == 10
    small = MacroBuffer.load(tmp_path / "b.npz", capacity=5)          # the newest 5 rows
    assert small.capacity == 5 and np.array_equal(small.data["s_c"], buf.data["s_c"][-5:])
    with np.load(tmp_path / "b.npz") as z:
        kept = {k: z[k] for k in z.files if k not in ("oracle", "step")}
    np.savez(tmp_path / "old.npz", **kept)
    with pytest.raises(ArtifactError, match=r"lacks fields \['oracle', 'step'\]; rerun `lucid run --stage prefill`"):
        MacroBuffer.load(tmp_path / "old.npz")


def test_holdout_split_keeps_whole_episodes_and_sequences_are_consecutive():
    buf = MacroBuffer(2, 1)
    buf.add(_rows(40))  # 10 episodes of 4 steps
    train, held = buf.split_by_episode(0.2, seed=0)
    assert len(train) + len(held) == 40 and len(held) == 8
    assert not set(train.data["episode"]) & set(held.data["episode"])
    seq = buf.sequences(3)
    assert seq.shape == (20, 3)  # 2 windows of 3 in each 4-step episode
    for row in seq:
        assert len(set(buf.data["episode"][row])) == 1
        assert np.array_equal(np.diff(buf.data["step"][row]), [1, 1])


def _buffer(episodes, steps):
    rows = _rows(len(episodes))
    rows["episode"], rows["step"] = np.asarray(episodes), np.asarray(steps)
    buf = MacroBuffer(2, 1, capacity=50)
    buf.add(rows)
    return buf


def test_buffer_add_and_sample_refuse_bad_input_by_name_and_reach_every_row():
    buf = MacroBuffer(2, 1)
    rows = _rows(4)
    with pytest.raises(KeyError, match="missing field 'oracle'"):
        buf.add({k: v for k, v in rows.items() if k != "oracle"})
    with pytest.raises(ValueError, match="field 's_f' has 3 rows, expected 4"):
        buf.add({**rows, "s_f": rows["s_f"][:3]})
    with pytest.raises(ValueError, match=r"^MacroBuffer\.sample: the buffer is empty$"):
        buf.sample(1, np.random.default_rng(0))
    buf.add({k: torch.as_tensor(np.asarray(v)[:2]) for k, v in rows.items()})    # torch rows too
    assert len(buf) == 2 and buf.data["skill"].dtype == np.int64
    drawn = buf.sample(64, np.random.default_rng(0))["step"]
    assert set(drawn.tolist()) == {0, 1}                                       # row 0 as well
    one = MacroBuffer(2, 1)
    one.add({k: np.asarray(v)[:1] for k, v in rows.items()})
    assert one.sample(3, np.random.default_rng(0))["s_c"].shape == (3, 2)


def test_subset_keeps_the_buffers_shape_and_capacity():
    part = _buffer(range(6), [0] * 6).subset(np.array([1, 3]))
    assert (part.d_c, part.d_f, part.capacity, len(part)) == (2, 1, 50, 2)
    assert part.data["episode"].tolist() == [1, 3]


def test_holdout_split_is_seeded_and_bounded():
    buf = _buffer(range(10), [0] * 10)                     # 10 one-step episodes
    held = lambda holdout, seed=0: sorted(buf.split_by_episode(holdout, seed)[1].data["episode"].tolist())
    assert held(0.3) == held(0.3) and held(0.3, seed=0) != held(0.3, seed=5)   # the seed decides
    assert len(held(0.3)) == 3
    assert len(held(0.01)) == 1 and len(held(0.99)) == 9        # at least one, never all
    assert held(0.0) == [] and held(-1.0) == []
    two = _buffer([0, 1], [0, 0])
    assert len(two.split_by_episode(0.5, 0)[1]) == 1            # two episodes: one each way
    one = _buffer([7, 7], [0, 1])
    train, hold = one.split_by_episode(0.5, 0)
    assert len(train) == 2 and len(hold) == 0                   # one episode cannot be split


def test_sequences_stay_inside_one_episode_even_where_step_counts_run_on():
    buf = _buffer([0, 0, 1, 1], [0, 1, 2, 3])                  # episode 1's steps continue episode 0's count
    seq = buf.sequences(2)
    assert seq.tolist() == [[0, 1], [2, 3]]
    exact = _buffer([0, 0, 0], [0, 1, 2]).sequences(3)
    assert exact.tolist() == [[0, 1, 2]]                        # a buffer exactly one window long
    short = _buffer([0, 0], [0, 1]).sequences(3)
    assert short.shape == (0, 3) and short.dtype == np.int64


def _matches(schema: dict, value) -> bool:
    """value against the subset of JSON schema write_mcap uses (object, number, integer, boolean, string enum)."""
    kind = schema["type"]
    if kind == "object":
        return isinstance(value, dict) and set(value) == set(schema["required"]) == set(schema["properties"]) \
            and all(_matches(schema["properties"][k], v) for k, v in value.items())
    if kind == "string":
        return isinstance(value, str) and value in schema.get("enum", [value])
    py = {"number": (int, float), "integer": int, "boolean": bool}[kind]
    return isinstance(value, py) and (kind == "boolean" or not isinstance(value, bool))


def test_mcap_log_names_every_field_and_lays_episodes_back_to_back(tmp_path):
    from mcap.reader import make_reader

    buf = MacroBuffer(2, 1)
    rows = _rows(12)
    rows["episode"] = np.arange(12) % 3            # three envs' episodes interleaved, as collected
    rows["step"] = np.arange(12) // 3
    buf.add(rows)
    skills = ["locomotion", "fetch", "transport", "release", "transit"]
    counts = write_mcap(buf, tmp_path / "t.mcap", macro_dt=2 / 3, names={"s_c": ["dist", "speed"], "s_f": ["held"]},
                        skills=skills)
    assert read_mcap_counts(tmp_path / "t.mcap") == counts == {"/macro/transitions": 12}
    with open(tmp_path / "t.mcap", "rb") as fh:
        read = [(json.loads(s.data), c, m) for s, c, m in make_reader(fh).iter_messages(log_time_order=False)]
    schema = read[0][0]
    assert read[0][1].message_encoding == "json" and all(_matches(schema, json.loads(m.data)) for _, _, m in read)
    msgs = [json.loads(m.data) for _, _, m in read]
    # episode after episode, each in step order, on one monotonic timeline; t is episode-local
    assert [(m["episode"], m["step"]) for m in msgs] == [(e, s) for e in range(3) for s in range(4)]
    assert [m.log_time for _, _, m in read] == [int(round(k * 2e9 / 3)) for k in range(12)]
    assert [m.publish_time for _, _, m in read] == [int(round(m["step"] * 2e9 / 3)) for m in msgs]
    first = msgs[0]                                  # row 0: episode 0, step 0
    assert first["s_c"] == pytest.approx({"dist": float(buf.data["s_c"][0, 0]), "speed": float(buf.data["s_c"][0, 1])})
    assert first["s_f"] == {"held": bool(buf.data["s_f"][0, 0])} and first["skill"] == skills[buf.data["skill"][0]]
    assert first["offset"] == pytest.approx({"x": float(buf.data["offset"][0, 0]), "y": float(buf.data["offset"][0, 1])})
    assert first["t"] == 0.0 and msgs[5]["t"] == pytest.approx(msgs[5]["step"] * 2 / 3)


def _read_mcap(path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return [(s, c, m, json.loads(m.data)) for s, c, m in make_reader(fh).iter_messages(log_time_order=False)]


def test_every_mcap_message_carries_its_rows_values(tmp_path):
    buf = MacroBuffer(2, 2)
    rows = _rows(10, d_f=2)
    rows["done"] = (np.arange(10) % 4 == 3).astype(float)      # each episode's last step
    buf.add(rows)
    skills = ["locomotion", "fetch", "transport", "release", "transit"]
    write_mcap(buf, tmp_path / "t.mcap", macro_dt=2 / 3, names={"s_c": ["a", "b"], "s_f": ["p", "q"]}, skills=skills)
    read = _read_mcap(tmp_path / "t.mcap")
    from mcap.reader import make_reader

    with open(tmp_path / "t.mcap", "rb") as fh:
        header = make_reader(fh).get_header()
    assert (header.library, header.profile) == ("lucid", "")
    assert [m.sequence for _, _, m, _ in read] == list(range(10))
    schema, channel = read[0][0], read[0][1]
    assert schema.name == "lucid.macro.Transition" and schema.encoding == "jsonschema"
    body = json.loads(schema.data)
    assert body["title"] == "lucid.macro.Transition" and body["additionalProperties"] is False
    assert all(body["properties"][k]["additionalProperties"] is False for k in ("s_c", "s_f", "offset"))
    assert channel.topic == "/macro/transitions" and channel.message_encoding == "json"
    d = buf.data
    row = {(int(e), int(t)): i for i, (e, t) in enumerate(zip(d["episode"], d["step"]))}
    for _, _, _, m in read:
        i = row[(m["episode"], m["step"])]
        assert m["skill"] == skills[d["skill"][i]] and m["oracle"] == skills[d["oracle"][i]]
        assert m["gate"] is bool(d["gate"][i]) and m["cont"] is bool(d["cont"][i]) and m["done"] is bool(d["done"][i])
        for field, names in (("s_c", "ab"), ("s_c_next", "ab")):
            assert m[field] == {n: pytest.approx(float(v)) for n, v in zip(names, d[field][i])}
        for field in ("s_f", "s_f_next"):
            assert m[field] == {n: bool(v) for n, v in zip("pq", d[field][i])}
        assert m["offset"] == {"x": pytest.approx(float(d["offset"][i, 0])), "y": pytest.approx(float(d["offset"][i, 1]))}
        assert m["t"] == round(m["step"] * 2 / 3, 6)


def test_mcap_names_default_when_the_layout_gives_none_or_the_wrong_count(tmp_path):
    buf = MacroBuffer(2, 1)
    rows = _rows(4)
    rows["skill"], rows["oracle"] = np.zeros(4), np.zeros(4)
    rows["s_f"] = rows["s_f_next"] = np.full((4, 1), 0.5)   # exactly 0.5 is not set
    rows["gate"] = rows["cont"] = rows["done"] = np.full(4, 0.5)
    buf.add(rows)
    write_mcap(buf, tmp_path / "t.mcap", macro_dt=1.0, names={"s_c": ["only_one"]})
    read = _read_mcap(tmp_path / "t.mcap")
    m = read[0][3]
    assert set(m["s_c"]) == {"c0", "c1"} and m["s_f"] == {"f0": False} and m["skill"] == "skill0"
    assert (m["gate"], m["cont"], m["done"]) == (False, False, False) and m["s_f_next"] == {"f0": False}
    assert json.loads(read[0][0].data)["properties"]["skill"]["enum"] == ["skill0"]
    buf.data["skill"][:] = 2
    write_mcap(buf, tmp_path / "u.mcap", macro_dt=1.0, skills=["locomotion"])   # too few names for skill 2
    assert json.loads(_read_mcap(tmp_path / "u.mcap")[0][0].data)["properties"]["skill"]["enum"] == ["skill0", "skill1", "skill2"]


def test_an_empty_buffer_writes_a_readable_log_without_messages(tmp_path):
    assert write_mcap(MacroBuffer(2, 1), tmp_path / "e.mcap", macro_dt=1.0) == {"/macro/transitions": 0}
    assert read_mcap_counts(tmp_path / "e.mcap") == {}


def test_mcap_schema_refuses_a_message_missing_a_field_or_with_an_unknown_one():
    from lucid_cli.wm.mcap_log import transition_schema

    schema = transition_schema(["dist"], ["held"], ["locomotion"])
    good = {"episode": 0, "step": 0, "t": 0.0, "skill": "locomotion", "oracle": "locomotion",
            "offset": {"x": 0.0, "y": 0.0}, "gate": True, "s_c": {"dist": 1.0}, "s_f": {"held": False},
            "s_c_next": {"dist": 1.0}, "s_f_next": {"held": False}, "cont": True, "done": False}
    assert _matches(schema, good)
    assert not _matches(schema, {**good, "s_c": {}})
    assert not _matches(schema, {**good, "extra": 1})
    assert not _matches(schema, {**good, "skill": "dance"})


def _synthetic_buffer(steps=20, envs=32, seed=0):
    env = ChainMacroEnv(envs, seed=seed)
    col = Collector(env, MacroReward(env.layout, "dense"))
    rows, _ = col.collect(random_policy(5, 0.5, 0.3, torch.Generator().manual_seed(seed)), steps)
    buf = MacroBuffer(3, 3)
    buf.add(rows)
    return buf


def test_trained_wm_beats_persistence_on_held_out_synthetic_transitions(tmp_path):
    torch.manual_seed(0)
    train, held = _synthetic_buffer().split_by_episode(0.2, seed=0)
    wm = WorldModel(3, 3, 5, 0.5, [64, 64])
    fit(WMTrainer(wm, lr=1e-3), train, 250, 128, np.random.default_rng(0))
    ev = evaluate_wm(wm, held, horizon=12)
    one = ev["one_step"]
    assert one["rmse"] < 0.5 * one["persistence_rmse"]
    assert one["flag_accuracy"] > one["persistence_flag_accuracy"]
    assert one["cont_auc"] is None  # the chain never fails: one class, AUC undefined
    assert len(one["rmse_per_dim"]) == 3
    ol = ev["open_loop"]
    assert ol["horizon"][0] == 1 and len(ol["rmse"]) >= 6
    assert ol["rmse"][0] == pytest.approx(one["rmse"], rel=1e-4)  # horizon 1 is the one-step error
    assert all(m < p for m, p in zip(ol["rmse"], ol["persistence_rmse"]))
    assert evaluate_wm(wm, held)["open_loop"]["horizon"] == list(range(1, 13))  # the default: 12 macro steps
    assert evaluate_wm(wm, held, horizon=3)["open_loop"]["horizon"] == [1, 2, 3]
    wm.save(tmp_path / "wm.pt")
    back = WorldModel.load(tmp_path / "wm.pt")
    b = held.tensors()
    assert torch.equal(back.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])["s_c"],
                       wm.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])["s_c"])


def test_continuation_auc_separates_failing_states():
    from lucid_cli.wm.eval import one_step_metrics

    torch.manual_seed(0)
    buf = MacroBuffer(2, 1)
    rows = _rows(400)
    rows["cont"] = (rows["s_c"][:, 0] < 1.0).astype(float)  # states with x >= 1 fail
    buf.add(rows)
    train, held = buf.split_by_episode(0.25, seed=0)
    wm = WorldModel(2, 1, 5, 0.5, [32])
    fit(WMTrainer(wm, lr=3e-3), train, 120, 64, np.random.default_rng(0))
    assert one_step_metrics(wm, held)["cont_auc"] > 0.9
