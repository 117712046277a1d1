"""The project's version and those of the libraries whose releases change results: what
`lucid --version` prints and every artifact manifest records under `versions`.

Read from the installed distributions' metadata, not by importing them, so `lucid --version`
stays fast and a missing optional library (mujoco-warp) reads "not installed".
"""

from __future__ import annotations

from importlib import metadata

from lucid_cli import __version__

PROJECT = "lucid-mujoco"
# pip's names; each one's internals or numerics reach the artifacts (simulation, training, recordings)
LIBRARIES = ("torch", "mujoco", "rsl-rl-lib", "mujoco-warp", "rerun-sdk")
NOT_INSTALLED = "not installed"


def versions() -> dict[str, str]:
    """{distribution name: version} for the project, then each of LIBRARIES."""
    found = {PROJECT: __version__}
    for name in LIBRARIES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = NOT_INSTALLED
    return found
