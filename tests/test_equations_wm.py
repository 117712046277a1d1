"""The macro world model (lucid_cli/wm/model.py, Eq. 5) and its loss (lucid_cli/wm/losses.py,
Eq. 6) on hand-set weights with hand-computed values. Issue 13: a wrong equation must fail."""

import math

import pytest
import torch

from lucid_cli.errors import ArtifactError, LucidError
from lucid_cli.wm import RunningNorm, WMTrainer, WorldModel, fit, wm_loss
from lucid_cli.nets import mlp
from lucid_cli.wm.model import encode_action


def _sp(x):
    return math.log1p(math.exp(x))


def _pin(wm, delta_bias, flag_bias, cont_bias, skip=0.0):
    """Heads output their biases; unit running statistics (std exactly 1)."""
    with torch.no_grad():
        wm.f_head.weight.zero_(); wm.f_head.bias.copy_(torch.tensor(delta_bias))
        wm.g_head.weight.zero_(); wm.g_head.bias.copy_(torch.tensor(flag_bias))
        wm.flag_skip.fill_(skip)
        wm.h_net[-1].weight.zero_(); wm.h_net[-1].bias.fill_(cont_bias)
        for norm in (wm.in_norm, wm.delta_norm):
            norm.mean.zero_(); norm.var.fill_(1.0 - norm.eps)


def _batch(b=2):
    return {
        "s_c": torch.tensor([[1.0, 2.0], [0.0, 0.0]])[:b], "s_f": torch.tensor([[0.0, 1.0], [1.0, 1.0]])[:b],
        "skill": torch.tensor([1, 2])[:b], "offset": torch.tensor([[0.1, -0.2], [0.0, 0.3]])[:b],
        "gate": torch.tensor([1.0, 0.0])[:b],
        "s_c_next": torch.tensor([[2.0, 2.0], [3.0, -1.0]])[:b], "s_f_next": torch.tensor([[1.0, 1.0], [1.0, 0.0]])[:b],
        "cont": torch.tensor([1.0, 0.0])[:b],
    }


def test_eq6_loss_on_a_two_row_batch_with_two_flags():
    """L = mean_b ||delta_hat - delta||^2 / d_c + l_f mean BCE(flags) + l_z mean BCE(cont), per row then batch."""
    wm = WorldModel(d_c=2, d_f=2, n_skills=3, offset_max=0.5, hidden=[8])
    _pin(wm, [0.5, -1.0], [0.0, 1.0], -1.0)
    loss, terms = wm_loss(wm, _batch(), lambda_flags=2.0, lambda_cont=3.0)
    # residual targets (1, 0) and (3, -1); prediction (0.5, -1) for both rows
    mse = (((0.5 - 1) ** 2 + (-1 - 0) ** 2) + ((0.5 - 3) ** 2 + (-1 + 1) ** 2)) / 2 / 2
    # flag logits (0, 1) for both rows against (1, 1) and (1, 0)
    flags = (_sp(-0.0) + _sp(-1.0) + _sp(-0.0) + _sp(1.0)) / 4
    cont = (_sp(1.0) + _sp(-1.0)) / 2  # logit -1 against 1 and 0
    assert terms["wm/mse"] == pytest.approx(mse, rel=1e-5)
    assert terms["wm/flag_bce"] == pytest.approx(flags, rel=1e-5)
    assert terms["wm/cont_bce"] == pytest.approx(cont, rel=1e-5)
    assert float(loss.detach()) == pytest.approx(mse + 2 * flags + 3 * cont, rel=1e-5)
    assert terms["wm/loss"] == pytest.approx(float(loss.detach()), rel=1e-6)
    default, _ = wm_loss(wm, _batch())  # lambdas default to 1
    assert float(default.detach()) == pytest.approx(mse + flags + cont, rel=1e-5)


def test_eq6_without_flags_has_no_flag_term():
    """A layout with d_f = 0 trains on the residual and continuation only."""
    wm = WorldModel(d_c=2, d_f=0, n_skills=3, offset_max=0.5, hidden=[8])
    _pin(wm, [0.0, 0.0], [], 0.0)
    b = _batch(1)
    b["s_f"], b["s_f_next"] = torch.zeros(1, 0), torch.zeros(1, 0)
    loss, terms = wm_loss(wm, b, lambda_flags=5.0)
    assert terms["wm/flag_bce"] == 0.0
    assert float(loss.detach()) == pytest.approx((1.0 + 0.0) / 2 + math.log(2.0), rel=1e-5)


def test_residual_error_is_measured_in_normalized_units():
    """The target residual is divided by the residual's running std: a 10x larger scale weighs the same."""
    wm = WorldModel(d_c=2, d_f=1, n_skills=3, offset_max=0.5, hidden=[8])
    _pin(wm, [0.0, 0.0], [0.0], 0.0)
    with torch.no_grad():
        wm.delta_norm.mean.copy_(torch.tensor([1.0, 0.0]))
        wm.delta_norm.var.copy_(torch.tensor([4.0, 100.0]) - wm.delta_norm.eps)
    b = _batch(1)
    b["s_f"], b["s_f_next"] = torch.zeros(1, 1), torch.zeros(1, 1)
    b["s_c_next"] = b["s_c"] + torch.tensor([[5.0, 10.0]])   # normalized target ((5-1)/2, 10/10) = (2, 1)
    _, terms = wm_loss(wm, b)
    assert terms["wm/mse"] == pytest.approx((4 + 1) / 2, rel=1e-5)


def test_predict_is_residual_in_physical_units_and_flags_persist_through_the_skip():
    """Eq. 5: s^c' = s^c + denorm(f), s^f' = sigmoid(g + w (2 s^f - 1)), zeta = sigmoid(h(s))."""
    wm = WorldModel(d_c=2, d_f=2, n_skills=3, offset_max=0.5, hidden=[8])
    _pin(wm, [0.5, -1.0], [0.0, 0.0], 2.0, skip=3.0)
    with torch.no_grad():
        wm.delta_norm.mean.copy_(torch.tensor([1.0, 0.0]))
        wm.delta_norm.var.copy_(torch.tensor([4.0, 1.0]) - wm.delta_norm.eps)
    b = _batch()
    p = wm.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])
    # residual 0.5 * 2 + 1 = 2 and -1 * 1 + 0 = -1
    assert torch.allclose(p["s_c"], torch.tensor([[3.0, 1.0], [2.0, -1.0]]), atol=1e-5)
    s3 = 1 / (1 + math.exp(-3.0))
    assert torch.allclose(p["flag_prob"], torch.tensor([[1 - s3, s3], [s3, s3]]), atol=1e-6)
    assert p["cont"].tolist() == pytest.approx([1 / (1 + math.exp(-2.0))] * 2, rel=1e-5)
    assert torch.equal(wm.continuation(b["s_c"], b["s_f"]), p["cont"])
    fresh = WorldModel(d_c=2, d_f=2, n_skills=3, offset_max=0.5, hidden=[8])
    assert torch.equal(fresh.flag_skip, torch.full((2,), 3.0))  # starts at p = 0.95 of "unchanged"


def test_action_encoding_is_onehot_scaled_offset_and_gate():
    """a^H = [onehot(skill) over N; offset / offset_max; gate], with all N slots whatever the batch holds."""
    a = encode_action(torch.tensor([0, 1]), torch.tensor([[0.25, -0.5], [0.0, 0.5]]), torch.tensor([1, 0]), 4, 0.5)
    assert a.tolist() == [[1, 0, 0, 0, 0.5, -1.0, 1.0], [0, 1, 0, 0, 0.0, 1.0, 0.0]]
    assert a.dtype == torch.float32


def test_mlp_is_linear_layernorm_silu_blocks_and_zero_out_zeroes_the_output():
    """DreamerV3's recipe per hidden layer; zero_out makes the output exactly 0 at init."""
    net = mlp(3, [4, 5], 2, dreamer=True)
    kinds = [type(m).__name__ for m in net]
    assert kinds == ["Linear", "LayerNorm", "SiLU", "Linear", "LayerNorm", "SiLU", "Linear"]
    assert [net[0].in_features, net[3].in_features, net[6].in_features, net[6].out_features] == [3, 4, 5, 2]
    assert net[-1].weight.abs().sum() > 0
    z = mlp(3, [4], 2, dreamer=True, zero_out=True)
    assert torch.equal(z(torch.randn(5, 3)), torch.zeros(5, 2))
    amp = mlp(3, [4], 2, out_act=torch.nn.Tanh)  # the ReLU recipe (AMP, ASE), with an output activation
    assert [type(m).__name__ for m in amp] == ["Linear", "ReLU", "Linear", "Tanh"]
    assert [type(m).__name__ for m in mlp(3, [4, 5])] == ["Linear", "ReLU", "Linear", "ReLU"]  # a trunk


def test_running_norm_std_eps_empty_batches_and_count_cap():
    """std = sqrt(var + eps); an empty batch changes nothing; the count saturates at max_count."""
    n = RunningNorm(2, eps=1e-4, max_count=10)
    assert torch.allclose(n.std(), torch.full((2,), math.sqrt(1 + 1e-4)))
    n.update(torch.zeros(0, 2))
    assert float(n.count) == 0 and torch.equal(n.mean, torch.zeros(2))
    n.update(torch.tensor([[0.0, 0.0], [2.0, 4.0]]))
    assert n.mean.tolist() == [1.0, 2.0] and n.var.tolist() == [1.0, 4.0] and float(n.count) == 2
    x = torch.tensor([[3.0, -1.0]])
    assert torch.allclose(n.denormalize(n.normalize(x)), x, atol=1e-6)
    assert torch.allclose(n.normalize(x), torch.tensor([[2 / math.sqrt(1 + 1e-4), -3 / math.sqrt(4 + 1e-4)]]))
    n.update(torch.ones(20, 2))
    assert float(n.count) == 10
    # after the cap the next batch of 10 weighs 10 / 20, not 10 / 32
    before = n.mean.clone()
    n.update(torch.full((10, 2), 5.0))
    assert torch.allclose(n.mean, before + (5.0 - before) * 10 / 20)
    assert RunningNorm(1).eps == 1e-4 and RunningNorm(1).max_count == 1e8


def test_trainer_updates_statistics_then_steps_and_rejects_nan():
    """One update fits the running stats to the batch, lowers L_WM, reports a grad norm; NaN is an error."""
    torch.manual_seed(0)
    wm = WorldModel(2, 2, 3, 0.5, [16])
    tr = WMTrainer(wm, lr=1e-2)
    b = _batch()
    t0 = tr.update(b)
    assert torch.allclose(wm.in_norm.mean, b["s_c"].mean(0))
    assert torch.allclose(wm.delta_norm.mean, (b["s_c_next"] - b["s_c"]).mean(0))
    assert t0["wm/grad_norm"] > 0
    for _ in range(30):
        t = tr.update(b)
    assert t["wm/loss"] < t0["wm/loss"]
    assert tr.opt.param_groups[0]["eps"] == 1e-8 and WMTrainer(wm).opt.param_groups[0]["lr"] == 1e-4
    bad = dict(b, s_c_next=torch.full((2, 2), float("nan")))
    with pytest.raises(LucidError):
        tr.update(bad)


def test_trainer_clips_the_gradient_norm():
    """grad_clip bounds the step: with a tiny clip the gradient after clipping has that norm."""
    torch.manual_seed(0)
    wm = WorldModel(2, 2, 3, 0.5, [16])
    tr = WMTrainer(wm, lr=0.0, grad_clip=1e-3)
    t = tr.update(_batch())
    total = torch.sqrt(sum(p.grad.pow(2).sum() for p in wm.parameters() if p.grad is not None))
    assert t["wm/grad_norm"] > 1e-3 and float(total) == pytest.approx(1e-3, rel=1e-3)


def test_trainer_state_round_trips_and_fit_runs_the_requested_updates():
    """A resumed trainer continues identically; fit calls on_step once per update."""
    torch.manual_seed(0)
    wm = WorldModel(2, 2, 3, 0.5, [8])
    tr = WMTrainer(wm, lr=1e-2, lambda_flags=2.0, lambda_cont=0.5)
    t = tr.update(_batch())  # the trainer's lambdas weigh the terms it optimizes
    assert t["wm/loss"] == pytest.approx(t["wm/mse"] + 2.0 * t["wm/flag_bce"] + 0.5 * t["wm/cont_bce"], rel=1e-5)
    t1 = WMTrainer(WorldModel(2, 2, 3, 0.5, [8]), lr=1e-2).update(_batch())  # lambdas default to 1 (lucid bench wm)
    assert t1["wm/loss"] == pytest.approx(t1["wm/mse"] + t1["wm/flag_bce"] + t1["wm/cont_bce"], rel=1e-5)
    clone = WMTrainer(WorldModel(2, 2, 3, 0.5, [8]), lr=1e-2)
    clone.load_state_dict(tr.state_dict())
    assert all(torch.equal(a, b) for a, b in zip(wm.state_dict().values(), clone.wm.state_dict().values()))
    assert clone.opt.state_dict()["state"].keys() == tr.opt.state_dict()["state"].keys()

    class Buf:
        def sample(self, n, rng, fields=None):
            assert n == 2
            return _batch()
    seen = []
    out = fit(tr, Buf(), 3, 2, None, on_step=lambda i, t: seen.append((i, t["wm/loss"])))
    assert [i for i, _ in seen] == [0, 1, 2] and out["wm/loss"] == seen[-1][1]  # progress callbacks get the terms
    assert fit(tr, Buf(), 0, 2, None) == {}


def test_checkpoint_round_trips_and_a_mismatched_one_is_an_artifact_error(tmp_path):
    """save/load rebuilds the same model from its spec; a checkpoint of another shape is refused clearly."""
    torch.manual_seed(0)
    wm = WorldModel(2, 2, 3, 0.5, [8, 8])
    wm.in_norm.update(torch.randn(10, 2))
    wm.save(tmp_path / "wm.pt")
    back = WorldModel.load(tmp_path / "wm.pt")
    assert back.spec() == {"d_c": 2, "d_f": 2, "n_skills": 3, "offset_max": 0.5, "hidden": [8, 8]}
    b = _batch()
    assert torch.equal(wm.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])["s_c"],
                       back.predict(b["s_c"], b["s_f"], b["skill"], b["offset"], b["gate"])["s_c"])
    ckpt = torch.load(tmp_path / "wm.pt", weights_only=True)
    ckpt["state_dict"]["flag_skip"] = torch.zeros(5)
    torch.save(ckpt, tmp_path / "bad.pt")
    with pytest.raises(ArtifactError, match="wm_pretrain"):
        WorldModel.load(tmp_path / "bad.pt")
    ckpt = torch.load(tmp_path / "wm.pt", weights_only=True)
    ckpt["extra"] = _NotATensor()
    torch.save(ckpt, tmp_path / "pickle.pt")
    with pytest.raises(Exception):  # weights only: a checkpoint carrying arbitrary objects is not unpickled
        WorldModel.load(tmp_path / "pickle.pt")


class _NotATensor:
    pass


def test_trunk_depth_follows_hidden_and_ends_in_layernorm_silu():
    """hidden = [h_1..h_k]: k linear layers in the trunk, the last one's output normalized then SiLU."""
    for hidden in ([8], [8, 6], [8, 6, 4]):
        wm = WorldModel(2, 1, 3, 0.5, hidden)
        linears = [m for m in wm.trunk if isinstance(m, torch.nn.Linear)]
        assert [l.out_features for l in linears] == hidden
    wm = WorldModel(2, 1, 3, 0.5, [4])
    with torch.no_grad():
        wm.trunk[0].weight.zero_(); wm.trunk[0].bias.copy_(torch.tensor([0.0, 1.0, 2.0, 3.0]))
        wm.f_head.weight.zero_(); wm.f_head.weight[0, 0] = 1.0; wm.f_head.weight[1, 3] = 1.0; wm.f_head.bias.zero_()
    delta_n, _, _ = wm.heads(torch.zeros(1, 2), torch.zeros(1, 1), encode_action(torch.tensor([0]), torch.zeros(1, 2), torch.ones(1), 3, 0.5))
    z = torch.nn.functional.silu((torch.tensor([0.0, 1, 2, 3]) - 1.5) / math.sqrt(1.25 + 1e-5))
    assert torch.allclose(delta_n[0], z[[0, 3]], atol=1e-5)


def test_rmse_and_its_standard_error_per_dimension():
    """RMSE = sqrt(mean err^2) per column; its SE by the delta method, sd(err^2) / sqrt(n) / (2 RMSE)."""
    import statistics

    from lucid_cli.wm.eval import _rmse, _rmse_se

    cols = [[1.0, -3.0, 2.0], [0.1, -0.2, 0.2]]  # 3 rows x 2 dims; the second RMSE is below 1
    err = torch.tensor(cols).T
    rmse = [math.sqrt(sum(e * e for e in c) / 3) for c in cols]
    assert _rmse(err) == pytest.approx(rmse)
    se = [statistics.stdev([e * e for e in c]) / math.sqrt(3) / (2 * r) for c, r in zip(cols, rmse)]
    assert _rmse_se(err) == pytest.approx(se, rel=1e-5)
    assert _rmse_se(torch.tensor([[2.0, 0.5]])) == pytest.approx([0.0, 0.0], abs=1e-6)  # one row: no spread
    two = [statistics.stdev([1.0, 9.0]) / math.sqrt(2) / (2 * math.sqrt(5.0))]  # the sample sd from n = 2 on
    assert _rmse_se(torch.tensor([[1.0], [3.0]])) == pytest.approx(two, rel=1e-5)
