"""A stage whose implementing code changed must have its VERSION bumped (or be re-recorded)."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("stage_sources", ROOT / "tools" / "stage_sources.py")
stage_sources = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stage_sources)

FIX = "python tools/stage_sources.py --write"


def stale(recorded: dict, now: dict) -> list[str]:
    """One line per stage whose record no longer matches the code."""
    out = []
    for name, cur in sorted(now.items()):
        rec = recorded.get(name)
        if rec is None:
            out.append(f"stage {name}: not recorded; run {FIX}")
        elif cur["sources"] != rec["sources"] and cur["version"] == rec["version"]:
            out.append(f"stage {name}: its code changed but VERSION is still {cur['version']}; bump VERSION "
                       f"in stages/{name}.py if its outputs change, then run {FIX} (re-record only if they do not)")
        elif cur != rec:
            out.append(f"stage {name}: VERSION {rec['version']} -> {cur['version']} is not recorded; run {FIX}")
    return out


def test_every_stage_code_change_has_a_version_bump_or_a_fresh_record():
    recorded = json.loads(stage_sources.RECORD.read_text())
    problems = stale(recorded, stage_sources.current())
    assert not problems, "\n".join(problems)


def test_a_changed_body_under_the_same_version_is_caught():
    recorded = stage_sources.current()
    edited = json.loads(json.dumps(recorded))
    edited["llc_carry"]["sources"] = "0" * 16  # what a changed body looks like against the record
    problems = stale(edited, recorded)
    assert len(problems) == 1 and problems[0].startswith("stage llc_carry: its code changed but VERSION is still")
    bumped = json.loads(json.dumps(recorded))
    bumped["llc_carry"]["version"] += 1
    assert "is not recorded" in stale(recorded, bumped)[0]


def test_implementing_files_follow_imports_inside_functions():
    files = {p.relative_to(ROOT).as_posix() for p in stage_sources.implementing_files(ROOT / "stages" / "llc_carry.py")}
    # run() imports lucid_cli.llc.stages inside the function; that reaches the env and its rewards
    assert {"stages/llc_carry.py", "lucid_cli/llc/stages.py", "lucid_cli/sim/env.py", "lucid_cli/sim/rewards.py"} <= files
