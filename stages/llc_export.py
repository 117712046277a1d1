"""The frozen LLC: TorchScript + ONNX with normalizers inside, and interface.json."""

NAME = "llc_export"
VERSION = 1
DEPENDS = ["llc_chain"]
CONFIG = ["llc.latent"]


def run(ctx):
    from lucid_cli.llc.stages import run_export

    return run_export(ctx)
