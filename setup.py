"""What pyproject.toml cannot say: the checkout's configs/ folder ships inside the package as
lucid_cli.configs, so an installed `lucid` finds it (the folder stays at the root, where
people edit it; lucid_cli/config/loader.py prefers it when it is there)."""

from setuptools import find_namespace_packages, setup

CONFIGS = ["lucid_cli.configs"] + [f"lucid_cli.configs.{p}" for p in find_namespace_packages("configs")]

setup(
    packages=find_namespace_packages(include=["lucid_cli*", "stages*"]) + CONFIGS,
    package_dir={"lucid_cli.configs": "configs"},
)
