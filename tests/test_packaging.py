"""A wheel of this checkout carries configs/ as lucid_cli.configs, and an install from it finds them."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    pytest.importorskip("setuptools")
    src = tmp_path_factory.mktemp("src")  # a copy, so the build leaves nothing in the checkout
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in ("lucid_cli", "stages", "configs"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(out)], check=True, capture_output=True)
    return next(out.glob("lucid_mujoco-*.whl"))


def test_wheel_ships_every_config_file_unchanged(wheel):
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        for path in sorted((ROOT / "configs").rglob("*.yaml")):
            packaged = f"lucid_cli/configs/{path.relative_to(ROOT / 'configs').as_posix()}"
            assert packaged in names, packaged
            assert zf.read(packaged) == path.read_bytes(), packaged
        assert "lucid_cli/sim/assets/humanoid.xml" in names and "stages/llc_carry.py" in names


def test_installed_package_loads_its_shipped_configs(wheel, tmp_path):
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    probe = ("from lucid_cli.config import CONFIG_DIR, load_config; "
             "print(CONFIG_DIR); print(sorted(load_config('smoke')))")
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("LUCID_CONFIGS", None)
    res = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    config_dir, sections = res.stdout.splitlines()
    assert Path(config_dir) == site / "lucid_cli" / "configs"
    assert "llc" in sections
