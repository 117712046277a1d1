"""requirements.lock must describe pyproject.toml: `make test|demo` install through it."""

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("tomllib")
from packaging.requirements import Requirement  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("lock_tool", ROOT / "tools" / "lock.py")
lock = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lock)


def test_lock_was_made_from_this_pyproject():
    # a dependency edited without `make lock` changes the digest
    assert lock.recorded_digest() == lock.spec_digest(), "requirements.lock is stale: run `make lock`"


def test_every_declared_dependency_is_pinned_within_its_bounds():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = lock.read_pins()
    declared = project["dependencies"] + project["optional-dependencies"][lock.EXTRAS]
    for text in declared:
        req = Requirement(text)
        name = lock.normalise(req.name)
        assert name in pins, f"{req.name} is declared but not in requirements.lock"
        version = pins[name].split("+")[0]  # torch's local tag (+cpu) is not part of the bound
        assert req.specifier.contains(version, prereleases=True), f"{req.name}=={pins[name]} breaks {req.specifier}"


def test_the_digest_sees_a_changed_bound(tmp_path):
    text = (ROOT / "pyproject.toml").read_text()
    edited = tmp_path / "pyproject.toml"
    edited.write_text(text.replace('"rsl-rl-lib>=5.5,<6"', '"rsl-rl-lib>=5.5,<7"'))
    assert lock.spec_digest(edited) != lock.spec_digest()
