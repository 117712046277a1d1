"""Task generation and validation: deterministic, disjoint splits, every task feasible, clear errors."""

import copy
import json
from pathlib import Path

import pytest
import yaml

from lucid_cli.errors import LucidError
from lucid_cli.sim.planner import PlannerConfig
from lucid_cli.sim.tasks import TaskError, build_splits, load_split, load_task, plan_for, validate_task, yaw_quat

ROOT = Path(__file__).resolve().parents[1]
BASE = yaml.safe_load((ROOT / "configs" / "base.yaml").read_text())
SLOTS = dict(max_boxes=BASE["sim"]["max_boxes"], max_furniture=BASE["sim"]["max_furniture"])
SPLITS = dict(SLOTS, box_density=BASE["sim"]["box_density"])  # what build_splits takes beside the tasks section
LOAD = dict(SLOTS, planner=PlannerConfig.from_config(BASE["tasks"]))  # what load_task and load_split take


def small_cfg(**kw):
    cfg = copy.deepcopy(BASE["tasks"])
    cfg.update(n_id=4, n_ood=2, n_ext=1, **kw)
    return cfg


@pytest.fixture(scope="module")
def splits(tmp_path_factory):
    out = tmp_path_factory.mktemp("tasks")
    summary = build_splits(small_cfg(), out, **SPLITS)
    return out, summary


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*.json"))}


def test_same_seeds_give_byte_identical_files(splits, tmp_path):
    out, _ = splits
    build_splits(small_cfg(), tmp_path, **SPLITS)
    assert _files(out) == _files(tmp_path)
    other = tmp_path / "other"
    build_splits(small_cfg(id_layout_seed=2000), other, **SPLITS)
    a, b = _files(out / "id"), _files(other / "id")
    assert a.keys() == b.keys() and all(a[k] != b[k] for k in a)  # a different seed, a different room


def test_splits_have_the_configured_sizes_and_rooms(splits):
    out, summary = splits
    cfg = small_cfg()
    counts = {"id": cfg["n_id"], "ood": cfg["n_ood"], "ext": cfg["n_ext"]}
    for split, n in counts.items():
        tasks = load_split(out, split, **LOAD)
        assert len(tasks) == n == summary["splits"][split]["count"]
        per = cfg["ext_objects"] if split == "ext" else cfg["objects_per_task"]
        assert all(len(t.move) == per and t.split == split for t in tasks)
    assert summary["splits"]["id"]["rooms"] == {"warehouse": 1, "kitchen": 1, "bedroom": 1, "living_room": 1}
    assert json.loads((out / "summary.json").read_text())["splits"]["ood"]["count"] == cfg["n_ood"]


def test_id_and_ood_never_share_layout_seeds_or_box_sizes(splits):
    out, _ = splits
    tasks = {s: load_split(out, s, **LOAD) for s in ("id", "ood", "ext")}
    seeds = {s: {t.layout_seed for t in ts} for s, ts in tasks.items()}
    assert not seeds["id"] & seeds["ood"] and not seeds["ext"] & seeds["ood"] and not seeds["id"] & seeds["ext"]
    sides = {s: [x for t in ts for b in t.boxes.values() for x in b.size] for s, ts in tasks.items()}
    id_lo, id_hi = BASE["tasks"]["box_size_id"]
    assert id_lo <= min(sides["id"]) and max(sides["id"]) < id_hi
    assert min(sides["ood"]) > max(sides["id"] + sides["ext"])  # OOD sizes never used in training


def test_every_generated_task_is_feasible(splits):
    out, summary = splits
    on_furniture = sum(s["goals_on_furniture"] for s in summary["splits"].values())
    assert on_furniture > 0  # the approach-from-beside path is exercised
    for path in sorted(out.rglob("*_*.json")):
        t = load_task(path, **LOAD)  # validates, including A* on every leg
        for m in t.move:
            assert t.plan[m]["pre"][-1] == [round(t.objects[m].init_pos[0], 4), round(t.objects[m].init_pos[1], 4)]
            assert t.plan[m]["post"][-1] == [round(t.objects[m].goal_pos[0], 4), round(t.objects[m].goal_pos[1], 4)]
            goal_z = t.objects[m].goal_pos[2] - t.objects[m].size[2] / 2
            assert goal_z <= BASE["tasks"]["max_furniture_top"] + 1e-6


def test_bad_split_config_is_refused(tmp_path):
    with pytest.raises(LucidError, match="layout seeds of the id and ood splits overlap"):
        build_splits(small_cfg(ood_layout_seed=BASE["tasks"]["id_layout_seed"] + 1), tmp_path, **SPLITS)
    with pytest.raises(LucidError, match="box_size_ood .* overlaps tasks.box_size_id"):
        build_splits(small_cfg(box_size_ood=[0.45, 0.6]), tmp_path, **SPLITS)
    with pytest.raises(LucidError, match="ext_objects = 5 exceeds sim.max_boxes = 3"):
        build_splits(small_cfg(), tmp_path, max_boxes=3, max_furniture=10, box_density=100.0)


# ------------------------------------------------------------------------ hand-written task

def _box(x, y, s=0.4, fixed=False, gx=None, gy=None, gz=None, sz=None):
    sz = s if sz is None else sz
    o = {"shape": "box", "size": [s, s, sz], "density": 100.0, "fixed": fixed,
         "init_pos": [x, y, sz / 2], "init_rot": list(yaw_quat(0.0))}
    if not fixed:
        o.update(goal_pos=[gx, gy, sz / 2 if gz is None else gz], goal_rot=list(yaw_quat(0.3)))
    return o


def task():
    return {"id": "hand_1", "room": "kitchen", "split": "id",
            "robot": {"init_pos": [-3.0, 0.0, 0.88], "init_rot": [1.0, 0.0, 0.0, 0.0]},
            "objects": {"table": _box(2.0, 2.0, s=1.0, fixed=True, sz=0.75),
                        "box_a": _box(-1.0, 0.0, gx=2.0, gy=-2.0),
                        "box_b": _box(0.0, 1.5, gx=2.0, gy=2.0, gz=0.75 + 0.2)},  # onto the table
            "move": ["box_a", "box_b"],
            "plan": {"box_a": {"pre": [[-1.0, 0.0]], "post": [[2.0, -2.0]]},
                     "box_b": {"pre": [[0.0, 1.5]], "post": [[2.0, 2.0]]}}}


def test_a_valid_hand_written_task_loads_and_plans(tmp_path):
    t = load_task(task(), **LOAD)
    assert list(t.furniture) == ["table"] and list(t.boxes) == ["box_a", "box_b"]
    plan = plan_for(t, LOAD["planner"])
    assert plan["box_b"]["post"][-1] == [2.0, 2.0]  # carried onto the table top
    path = tmp_path / "t.json"
    path.write_text(t.to_json())
    assert load_task(path, **LOAD) == t


def _bad(mutate, max_boxes=5, max_furniture=10):
    d = task()
    mutate(d)
    with pytest.raises(TaskError) as e:
        validate_task(d, max_boxes, max_furniture, LOAD["planner"])
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("task hand_1: ")
    return msg


def test_missing_fields_are_named():
    assert "missing field objects.box_a.size" in _bad(lambda d: d["objects"]["box_a"].pop("size"))
    assert "missing field plan" in _bad(lambda d: d.pop("plan"))
    assert "missing field plan.box_b" in _bad(lambda d: d["plan"].pop("box_b"))
    assert "missing field robot.init_rot" in _bad(lambda d: d["robot"].pop("init_rot"))
    assert "missing field objects.box_a.goal_pos" in _bad(lambda d: d["objects"]["box_a"].pop("goal_pos"))


def test_bad_values_are_named():
    assert "split 'train' is not one of" in _bad(lambda d: d.update(split="train"))
    assert "'table', which is fixed furniture" in _bad(lambda d: d.update(move=["table"]))
    assert "'box_z', which is not in objects" in _bad(lambda d: d.update(move=["box_a", "box_z"]))
    assert "not a unit quaternion" in _bad(lambda d: d["objects"]["box_a"].update(init_rot=[1.0, 0.0, 0.0, 0.5]))
    assert "rotation about z" in _bad(lambda d: d["objects"]["box_a"].update(init_rot=[0.0, 1.0, 0.0, 0.0]))


def test_overlapping_objects_are_refused():
    assert "objects box_a and box_b overlap" in _bad(lambda d: d["objects"]["box_b"].update(init_pos=[-0.8, 0.1, 0.2]))
    assert "goal of box_a overlaps table" in _bad(lambda d: d["objects"]["box_a"].update(goal_pos=[2.2, 2.0, 0.2]))
    # box_b's goal on the floor where box_a was already put down
    assert "goal of box_b overlaps box_a (already placed)" in _bad(lambda d: d["objects"]["box_b"].update(goal_pos=[2.1, -2.1, 0.2]))
    assert "robot starts inside or against box_a" in _bad(lambda d: d["robot"].update(init_pos=[-1.1, 0.0, 0.88]))
    assert "floats" in _bad(lambda d: d["objects"]["box_a"].update(goal_pos=[2.0, -2.0, 0.6]))


def _wall_at(x):
    def add(d):  # a wall across the whole room
        d["objects"]["wall"] = {"shape": "box", "size": [0.2, 12.0, 1.0], "density": 500.0, "fixed": True,
                                "init_pos": [x, 0.0, 0.5], "init_rot": [1.0, 0.0, 0.0, 0.0]}
    return add


def test_unreachable_goal_is_refused():
    # between box_a's start and its goal
    assert "goal of box_a at (2.00, -2.00) is unreachable from its start (-1.00, 0.00)" in _bad(_wall_at(1.0))
    # between the humanoid and box_a
    assert "box_a at (-1.00, 0.00) cannot be reached from (-3.00, 0.00)" in _bad(_wall_at(-2.0))


def test_more_objects_than_slots_are_refused():
    assert "2 movable boxes exceed the 1 box slots" in _bad(lambda d: None, max_boxes=1)
    assert "1 furniture pieces exceed the 0 furniture slots" in _bad(lambda d: None, max_furniture=0)


def test_unreadable_files_are_named(tmp_path):
    with pytest.raises(TaskError, match="does not exist"):
        load_task(tmp_path / "nope.json", **LOAD)
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(TaskError, match="broken.json is not valid JSON"):
        load_task(tmp_path / "broken.json", **LOAD)
