"""Record, per DAG stage, a hash of the code that implements it, next to its VERSION.

A stage's artifact key has its VERSION, not its code: a changed body under the same VERSION would
serve stale artifacts as cached. `tests/test_stage_sources.py` compares the stages with the record
in tests/fixtures/stage_sources.json and fails on a code change that kept the VERSION, naming the
stage. Then bump VERSION if outputs change, and re-record either way:

    python tools/stage_sources.py --write

The code of a stage is its module plus every `lucid_cli` module it imports, transitively (imports
inside functions included), read as source text.
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "tests" / "fixtures" / "stage_sources.json"
PACKAGE = "lucid_cli"


def _module_file(name: str) -> Path | None:
    base = ROOT / Path(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}  # `from pkg import module`
    return {n for n in out if n == PACKAGE or n.startswith(PACKAGE + ".")}


def implementing_files(stage_file: Path) -> list[Path]:
    """The stage module and the lucid_cli modules it reaches, sorted by path."""
    seen, todo = {stage_file}, [stage_file]
    while todo:
        for name in _imports(todo.pop()):
            path = _module_file(name)
            if path is not None and path not in seen:
                seen.add(path)
                todo.append(path)
    return sorted(seen)


def current() -> dict:
    """{stage NAME: {"version": VERSION, "sources": hash}} of the stages/ folder as it is now."""
    out = {}
    for stage_file in sorted((ROOT / "stages").glob("*.py")):
        tree = ast.parse(stage_file.read_text())
        consts = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
                  for t in n.targets if isinstance(t, ast.Name) and isinstance(n.value, ast.Constant)}
        if "NAME" not in consts:
            continue
        h = hashlib.sha256()
        for path in implementing_files(stage_file):
            h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
        out[consts["NAME"]] = {"version": consts.get("VERSION"), "sources": h.hexdigest()[:16]}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"re-record {RECORD.relative_to(ROOT)}")
    args = ap.parse_args()
    now = current()
    if args.write:
        RECORD.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(now)} stages in {RECORD.relative_to(ROOT)}")
        return 0
    print(json.dumps(now, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
