"""The frozen LLC: TorchScript + ONNX with normalizers inside, and interface.json."""

from lucid_cli.pipeline import not_built

NAME = "llc_export"
VERSION = 1
DEPENDS = ["llc_chain"]
CONFIG = ["llc.latent"]

run = not_built(NAME, "issue 5: low-level controller")
