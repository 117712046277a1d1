"""Write requirements.lock: every package of the CPU dev environment at an exact version.

    python tools/lock.py            # fresh venv, torch==2.13.0 first, then `.[dev]`; freeze
    python tools/lock.py --keep     # the same, constrained to the current pins: only new packages resolve
    python tools/lock.py --check    # exit 1 if requirements.lock is stale for pyproject.toml

The lock's first line records a digest of pyproject.toml's dependency lists, so a change to
them without a new lock is caught (tests/test_lock.py, `make lock-check`). Installs read the
lock as a pip constraints file: `pip install -c requirements.lock -e '.[dev]'`.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
TORCH = "torch==2.13.0"  # the CPU wheel on these machines; an unpinned torch pulls a CUDA build
EXTRAS = "dev"           # the locked environment: the package, its tests and the warp parity test
DIGEST_PREFIX = "# pyproject-digest: "


def spec_digest(pyproject: Path = ROOT / "pyproject.toml") -> str:
    """sha256 of the dependency lists, the Python bound and the lock's own inputs."""
    project = tomllib.loads(pyproject.read_text())["project"]
    spec = {"requires-python": project.get("requires-python"),
            "dependencies": sorted(project.get("dependencies", [])),
            "optional-dependencies": {k: sorted(v) for k, v in
                                      sorted(project.get("optional-dependencies", {}).items())},
            "torch": TORCH, "extras": EXTRAS}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def read_pins(lock: Path = LOCK) -> dict[str, str]:
    """{normalised name: version} of every `name==version` line."""
    pins = {}
    for line in lock.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, version = line.split("==", 1)
            pins[normalise(name)] = version.strip()
    return pins


def recorded_digest(lock: Path = LOCK) -> str | None:
    for line in lock.read_text().splitlines():
        if line.startswith(DIGEST_PREFIX):
            return line[len(DIGEST_PREFIX):].strip()
    return None


def normalise(name: str) -> str:
    return name.strip().lower().replace("_", "-").replace(".", "-")


def _freeze(keep: bool = False) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        pip = [str(venv / "bin" / "python"), "-m", "pip"]
        # --keep: adding a dependency moves nothing else (pip fails if a pin no longer fits pyproject)
        pins = []
        if keep:
            constraints = Path(tmp) / "constraints.txt"
            constraints.write_text("\n".join(f"{k}=={v}" for k, v in read_pins().items()) + "\n")
            pins = ["-c", str(constraints)]
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run(pip + ["install", "-q", "--upgrade", "pip"] + pins, check=True)
        subprocess.run(pip + ["install", "-q", TORCH] + pins, check=True)
        subprocess.run(pip + ["install", "-q", f"{ROOT}[{EXTRAS}]"] + pins, check=True)
        out = subprocess.run(pip + ["freeze", "--all", "--exclude", "lucid-mujoco"],
                             check=True, capture_output=True, text=True).stdout
    return sorted((line for line in out.splitlines() if "==" in line), key=str.lower)


def main(argv: list[str]) -> int:
    if "--check" in argv:
        if not LOCK.exists() or recorded_digest() != spec_digest():
            print("requirements.lock is stale for pyproject.toml's dependencies; run `make lock`")
            return 1
        print("requirements.lock matches pyproject.toml")
        return 0
    pins = _freeze(keep="--keep" in argv)
    header = [
        "# The whole CPU environment of `.[dev]` at exact versions (Python 3.11, x86_64 Linux).",
        "# Made by `make lock` (tools/lock.py); read as a pip constraints file by `make demo|test`.",
        f"{DIGEST_PREFIX}{spec_digest()}",
    ]
    LOCK.write_text("\n".join(header + pins) + "\n")
    print(f"wrote {LOCK.name}: {len(pins)} packages")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
