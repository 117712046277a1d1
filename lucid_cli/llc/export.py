"""The frozen LLC: TorchScript + ONNX actors with the observation normaliser inside, and
`interface.json`, the only thing later stages load from the LLC.

The exported actor takes two inputs, `obs` (B, obs_size): the env's `policy` group, raw; and
`latent` (B, latent_dim): the skill latent z, and returns the deterministic action means
(B, num_actions) in [-1, 1]-scaled PD-target units (the env maps them to PD targets).
"""

from __future__ import annotations

import copy
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
from tensordict import TensorDict

from lucid_cli.errors import LucidError
from lucid_cli.llc.latent import SKILLS, codebook, structured_latent
from lucid_cli.llc.models import LatentMLPModel

INTERFACE_VERSION = 1
TS_FILE, ONNX_FILE, INTERFACE_FILE = "llc.ts", "llc.onnx", "interface.json"


def _named_fields(env) -> list[tuple[str, int]] | None:
    """The env's names for the `policy` group: `env.obs_layout` as [(name, size), ...] or the
    env module's OBS_LAYOUT {name: (offset, size)} (lucid_cli.sim.env)."""
    layout = getattr(env, "obs_layout", None)
    if layout is None:
        import sys

        layout = getattr(sys.modules.get(type(env).__module__), "OBS_LAYOUT", None)
    if layout is None:
        return None
    if isinstance(layout, dict):
        spans = sorted((int(off), int(size), str(name)) for name, (off, size) in layout.items())
        pos = 0
        for off, size, name in spans:
            if off != pos:
                raise LucidError(f"env OBS_LAYOUT field {name!r} starts at {off}, expected {pos} (gap or overlap)")
            pos += size
        return [(name, size) for _, size, name in spans]
    return [(str(name), int(size)) for name, size in layout]


def obs_layout(env) -> dict:
    """What the policy sees: group sizes and, where the env names them, per-field offsets."""
    inner = getattr(env, "env", env)  # see through the trainer's SkillEnv wrapper
    obs = env.get_observations()
    groups = {k: int(v.shape[-1]) for k, v in obs.items()}
    fields, offset = [], 0
    for name, size in _named_fields(inner) or [("policy", groups["policy"])]:
        fields.append({"name": name, "offset": offset, "size": size})
        offset += size
    if offset != groups["policy"]:
        raise LucidError(
            f"env obs_layout covers {offset} values but the policy group has {groups['policy']}; fix the env's obs_layout"
        )
    return {"groups": groups, "policy_fields": fields}


class FrozenActor(nn.Module):
    """Normalise obs with the frozen running statistics, append z raw, run the actor MLP."""

    def __init__(self, model: LatentMLPModel) -> None:
        super().__init__()
        norm = model.obs_normalizer
        self.register_buffer("mean", norm._mean.detach().clone().squeeze(0))
        self.register_buffer("std", norm._std.detach().clone().squeeze(0))
        self.eps = float(norm.eps)
        self.latent_embed = copy.deepcopy(model.latent_embed)
        self.mlp = copy.deepcopy(nn.Sequential(*[m for m in model.mlp]))

    def forward(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        x = (obs - self.mean) / (self.std + self.eps)
        return self.mlp(torch.cat([x, self.latent_embed(latent)], dim=-1))


def rebuild_actor(checkpoint: dict) -> LatentMLPModel:
    """The training actor from a stage checkpoint (policy.pt with `meta`)."""
    meta = checkpoint["meta"]
    groups = meta["obs_layout"]["groups"]
    obs = TensorDict({k: torch.zeros(1, n) for k, n in groups.items()}, batch_size=[1])
    model = LatentMLPModel(
        obs, {"actor": ["policy", "latent"]}, "actor", int(meta["num_actions"]),
        hidden_dims=list(meta["policy"]["actor_hidden"]), activation="relu", obs_normalization=True,
        latent_embed_hidden=meta.get("latent_embed_hidden"),
        distribution_cfg={"class_name": "rsl_rl.modules:GaussianDistribution",
                          "init_std": float(meta["policy"]["action_std"]), "learn_std": False},
    )
    model.load_state_dict(checkpoint["actor_state_dict"], strict=True)
    model.eval()
    return model


def check_layout(interface: dict, env_layout: dict) -> None:
    """Refuse an interface whose observation layout differs from the env's, naming the mismatch."""
    want = interface["obs"]["fields"]
    have = env_layout["policy_fields"]
    if interface["obs"]["size"] != env_layout["groups"].get("policy"):
        raise LucidError(
            f"LLC interface expects a policy observation of {interface['obs']['size']} values but the env gives "
            f"{env_layout['groups'].get('policy')}; re-export the LLC from a run on this env"
        )
    if env_layout["groups"].get("latent") not in (None, interface["latent"]["dim"]):
        raise LucidError(
            f"LLC interface expects a latent of {interface['latent']['dim']} values but the env gives "
            f"{env_layout['groups']['latent']}; set llc.latent.dim to match and retrain"
        )
    for i, (w, h) in enumerate(zip(want, have)):
        if (w["name"], w["offset"], w["size"]) != (h["name"], h["offset"], h["size"]):
            raise LucidError(
                f"LLC interface observation field {i} is {w['name']!r} at offset {w['offset']} size {w['size']} but the "
                f"env has {h['name']!r} at offset {h['offset']} size {h['size']}; re-export the LLC from a run on this env"
            )
    if len(want) != len(have):
        raise LucidError(
            f"LLC interface has {len(want)} observation fields but the env has {len(have)}; re-export the LLC"
        )


def export_llc(policy_path: Path, out_dir: Path, latent_cfg: dict, seed: int, env_layout: dict | None = None) -> dict:
    """Write llc.ts, llc.onnx and interface.json into out_dir; returns metrics."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    checkpoint = torch.load(policy_path, weights_only=False, map_location="cpu")
    meta = checkpoint.get("meta")
    if meta is None:
        raise LucidError(f"{policy_path} has no `meta` block; it is not an LLC stage checkpoint (rerun llc_chain)")
    trained = meta["latent"]
    for key in ("kind", "dim", "n_skills"):
        if trained[key] != latent_cfg[key]:
            raise LucidError(
                f"llc.latent.{key} is {latent_cfg[key]!r} but the LLC was trained with {trained[key]!r}; "
                "export with the training config"
            )
    model = rebuild_actor(checkpoint)
    layout = meta["obs_layout"]
    if model.state_dim != layout["groups"]["policy"] or model.latent_dim != latent_cfg["dim"]:
        raise LucidError(
            f"actor inputs ({model.state_dim} obs + {model.latent_dim} latent) do not match the recorded layout "
            f"({layout['groups']['policy']} obs + {latent_cfg['dim']} latent); the checkpoint is inconsistent"
        )

    kind = latent_cfg["kind"]
    book = codebook(latent_cfg["n_skills"], latent_cfg["dim"], seed).tolist() if kind == "unstructured" else None
    interface = {
        "version": INTERFACE_VERSION,
        "files": {"torchscript": TS_FILE, "onnx": ONNX_FILE},
        "inputs": ["obs", "latent"],
        "outputs": ["actions"],
        "obs": {"group": "policy", "size": layout["groups"]["policy"], "fields": layout["policy_fields"]},
        "latent": {
            "kind": kind, "dim": latent_cfg["dim"], "n_skills": latent_cfg["n_skills"],
            "sigma_z": latent_cfg["sigma_z"], "resample_min": latent_cfg["resample_min"],
            "resample_max": latent_cfg["resample_max"],
        },
        "skills": list(SKILLS[: latent_cfg["n_skills"]]),
        "codebook": book,
        "oracle": dict(latent_cfg["oracle"]),
        "num_actions": meta["num_actions"],
        "action_std": meta["policy"]["action_std"],
        "control_rate_hz": meta["control_rate_hz"],
        "trained_iterations": meta["iterations"],
    }
    if env_layout is not None:
        check_layout(interface, env_layout)

    frozen = FrozenActor(model).eval()
    with warnings.catch_warnings():  # TorchScript is deprecated in torch 2.13 but is the format asked for
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(frozen)
        scripted.save(str(out_dir / TS_FILE))
    obs0 = torch.zeros(2, model.state_dim)
    z0 = torch.zeros(2, model.latent_dim)
    torch.onnx.export(
        frozen, (obs0, z0), str(out_dir / ONNX_FILE), input_names=["obs", "latent"], output_names=["actions"],
        dynamic_axes={"obs": {0: "batch"}, "latent": {0: "batch"}, "actions": {0: "batch"}},
        opset_version=18, dynamo=False,
    )
    (out_dir / INTERFACE_FILE).write_text(json.dumps(interface, indent=1))

    # The three forms must agree: training model, TorchScript, ONNX Runtime.
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(64, model.state_dim, generator=g) * model.obs_normalizer.std + model.obs_normalizer.mean
    z = torch.nn.functional.normalize(torch.randn(64, model.latent_dim, generator=g), dim=-1)
    with torch.no_grad():
        ref = model.forward_split(obs, z)
        ts = scripted(obs, z)
    onnx_out = onnx_actions(out_dir / ONNX_FILE, obs.numpy(), z.numpy())
    return {
        "obs_size": model.state_dim,
        "latent_dim": model.latent_dim,
        "num_actions": meta["num_actions"],
        "latent_kind": kind,
        "max_abs_diff_torchscript": float((ts - ref).abs().max()),
        "max_abs_diff_onnx": float(np.abs(onnx_out - ref.numpy()).max()),
    }


def onnx_actions(path: Path, obs: np.ndarray, latent: np.ndarray) -> np.ndarray:
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(["actions"], {"obs": obs.astype(np.float32), "latent": latent.astype(np.float32)})[0]


@dataclass
class FrozenLLC:
    """The exported LLC as later stages use it."""

    interface: dict
    actor: torch.jit.ScriptModule

    @property
    def latent_dim(self) -> int:
        return int(self.interface["latent"]["dim"])

    @property
    def n_skills(self) -> int:
        return int(self.interface["latent"]["n_skills"])

    @torch.no_grad()
    def act(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return self.actor(obs.float(), latent.float())

    def command_latent(self, skill: torch.Tensor, eps: torch.Tensor | None = None) -> torch.Tensor:
        """The latent the HLC sends for skill indices (B,): Eq. 3 for the structured interface
        (eps = 0 unless given), the codebook entry for the unstructured one."""
        if self.interface["latent"]["kind"] == "unstructured":
            book = torch.tensor(self.interface["codebook"], dtype=torch.float32, device=skill.device)
            return book[skill.long()]
        if eps is None:
            eps = torch.zeros(skill.shape[0], self.latent_dim - self.n_skills, device=skill.device)
        return structured_latent(skill, eps, float(self.interface["latent"]["sigma_z"]), self.n_skills)


def load_llc(export_dir: Path, env_layout: dict | None = None, device: str = "cpu") -> FrozenLLC:
    """Load an llc_export artifact folder; with `env_layout` (see `obs_layout(env)`) refuse a mismatch."""
    export_dir = Path(export_dir)
    path = export_dir / INTERFACE_FILE
    if not path.is_file():
        raise LucidError(f"{export_dir} holds no {INTERFACE_FILE}; run `lucid run --stage llc_export`")
    interface = json.loads(path.read_text())
    if interface.get("version") != INTERFACE_VERSION:
        raise LucidError(f"{path} is interface version {interface.get('version')}, expected {INTERFACE_VERSION}; re-export")
    if env_layout is not None:
        check_layout(interface, env_layout)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        actor = torch.jit.load(str(export_dir / interface["files"]["torchscript"]), map_location=device)
    actor.eval()
    return FrozenLLC(interface, actor)
