"""The frozen LLC export: torch and onnxruntime agree, the interface is checked against the env."""

import json

import numpy as np
import pytest
import torch

from lucid_cli.errors import LucidError
from lucid_cli.llc.export import export_llc, load_llc, obs_layout, onnx_actions, rebuild_actor
from lucid_cli.llc.train import train_stage
from test_llc_train import LATENT, _cfg, _env
from test_llc_toy_env import demo_windows


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("llc")
    cfg = _cfg(2)
    train_stage("llc_carry", cfg, _env, demo_windows(500), None, d / "w", d / "o")
    return cfg, d / "o" / "policy.pt", d


def test_torch_and_onnxruntime_agree(trained):
    cfg, policy, d = trained
    metrics = export_llc(policy, d / "export", cfg["llc"]["latent"], seed=0)
    assert metrics["max_abs_diff_onnx"] < 1e-5
    model = rebuild_actor(torch.load(policy, weights_only=False))
    g = torch.Generator().manual_seed(3)
    # inputs far from the normaliser's mean, so a missing normaliser would show
    obs = torch.randn(32, 4, generator=g) * 3 + 1
    z = torch.nn.functional.normalize(torch.randn(32, LATENT, generator=g), dim=-1)
    with torch.no_grad():
        ref = model.forward_split(obs, z).numpy()
    out = onnx_actions(d / "export" / "llc.onnx", obs.numpy(), z.numpy())
    assert np.abs(out - ref).max() < 1e-5
    llc = load_llc(d / "export")
    assert np.abs(llc.act(obs, z).numpy() - ref).max() < 1e-5
    interface = json.loads((d / "export" / "interface.json").read_text())
    assert interface["latent"]["dim"] == LATENT and interface["skills"][0] == "locomotion"
    assert [f["name"] for f in interface["obs"]["fields"]] == ["goal_rel", "vel"]
    assert interface["obs"]["fields"][1]["offset"] == 2
    # the structured command for skill c has its anchor on dim c
    assert llc.command_latent(torch.tensor([3]))[0, :5].argmax().item() == 3


def test_interface_mismatch_is_refused_naming_it(trained):
    cfg, policy, d = trained
    export_llc(policy, d / "export2", cfg["llc"]["latent"], seed=0)
    env = _env(2)
    load_llc(d / "export2", env_layout=obs_layout(env))  # the training env's layout matches
    env.obs_layout = [("goal_rel", 2), ("speed", 2)]
    with pytest.raises(LucidError, match="'vel' at offset 2 size 2 but the env has 'speed'"):
        load_llc(d / "export2", env_layout=obs_layout(env))
    with pytest.raises(LucidError, match="llc.latent.dim"):
        export_llc(policy, d / "export3", {**cfg["llc"]["latent"], "dim": 16}, seed=0)


def test_unstructured_export_carries_a_seeded_unit_codebook(tmp_path):
    cfg = _cfg(1)
    cfg["llc"]["latent"]["kind"] = "unstructured"
    train_stage("llc_carry", cfg, _env, demo_windows(300), None, tmp_path / "w", tmp_path / "o")
    metrics = export_llc(tmp_path / "o" / "policy.pt", tmp_path / "e", cfg["llc"]["latent"], seed=5)
    assert metrics["max_abs_diff_onnx"] < 1e-5  # ASE's style MLP on z is inside the export too
    llc = load_llc(tmp_path / "e")
    book = torch.tensor(llc.interface["codebook"])
    assert book.shape == (5, LATENT) and torch.allclose(book.norm(dim=-1), torch.ones(5), atol=1e-6)
    assert torch.equal(llc.command_latent(torch.tensor([2])), book[2:3])
