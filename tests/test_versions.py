"""`lucid --version` and the `versions` field of every manifest name the same library versions."""

import json
import re
from importlib import metadata
from pathlib import Path

from typer.testing import CliRunner

from lucid_cli import __version__
from lucid_cli.cli import app
from lucid_cli.versions import LIBRARIES, NOT_INSTALLED, PROJECT, versions

runner = CliRunner()


def test_version_prints_the_project_and_each_library():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0, res.output
    lines = dict(line.split(" ", 1) for line in res.stdout.splitlines())
    assert list(lines) == [PROJECT, *LIBRARIES]
    assert lines[PROJECT] == __version__
    assert lines["torch"] == metadata.version("torch")


def test_a_missing_library_reads_not_installed(monkeypatch):
    real = metadata.version

    def without_warp(name):
        if name == "mujoco-warp":
            raise metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(metadata, "version", without_warp)
    assert versions()["mujoco-warp"] == NOT_INSTALLED
    assert versions()["mujoco"] == real("mujoco")


def test_package_version_is_pyproject_version():
    pyproject = (Path(__file__).parents[1] / "pyproject.toml").read_text()
    assert re.search(r'^version = "([^"]+)"$', pyproject, re.M).group(1) == __version__


def test_every_manifest_records_the_versions(fixture_dag):
    res = runner.invoke(app, ["run", "--stage", "b", "--profile", "test"])
    assert res.exit_code == 0, res.output
    manifests = [json.loads(p.read_text()) for p in fixture_dag.root.glob("*/*/manifest.json")]
    assert {m["stage"] for m in manifests} == {"a", "b"}
    for m in manifests:
        assert m["versions"] == versions()
