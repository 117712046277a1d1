"""r^H (lucid_cli/macro/reward.py) on hand-computed cases: batching, task completion, hand-offs,
and the layout's round trip through artifact metadata. Issue 13: a wrong equation must fail."""

import json

import pytest
import torch

from lucid_cli.macro import MacroLayout, MacroReward

# two objects; root-object distance from s^c[0:2], object-goal distance from s^c[2]
LAYOUT = MacroLayout(cont_names=("rx", "ry", "og"), flag_names=("p0", "p1"), subtask_flags=(0, 1),
                     root_obj=(0, 1), obj_goal=(2,))
# the same two objects with an explicit all-placed flag at s^f[2]
LAYOUT_TASK_FLAG = MacroLayout(cont_names=("rx", "ry", "og"), flag_names=("p0", "p1", "all"),
                               subtask_flags=(0, 1), task_flag=2, root_obj=(0, 1), obj_goal=(2,))


def _t(x):
    return torch.tensor(x, dtype=torch.float32)


def test_dense_progress_is_computed_per_row_of_a_batch():
    """Each transition in a batch gets its own distance decrease, not one pooled over the batch."""
    rew = MacroReward(LAYOUT, "dense", progress_weight=1.0)
    s_c = _t([[3, 4, 2], [0, 0, 2]])        # root-object 5 m and 0 m; object-goal 2 m both
    s_c2 = _t([[0, 1, 1], [0, 0, 2]])       # row 0: 5 -> 1 and 2 -> 1; row 1: nothing moves
    s_f = torch.zeros(2, 2)
    r = rew(s_c, s_f, None, s_c2, s_f)
    assert r.tolist() == pytest.approx([5.0, 0.0])


def test_dense_progress_is_suppressed_only_on_the_row_with_a_hand_off():
    """A flag change in one row zeroes that row's progress term, not its neighbours'."""
    rew = MacroReward(LAYOUT, "dense", subtask_bonus=1.0, task_bonus=2.0, progress_weight=1.0)
    s_c = _t([[3, 4, 2], [3, 4, 2]])
    s_c2 = _t([[0, 1, 1], [0, 1, 1]])       # progress 4 + 1 = 5 m in both rows
    s_f = torch.zeros(2, 2)
    s_f2 = _t([[0, 0], [1, 0]])             # row 1 places object 0
    terms = rew.terms(s_c, s_f, None, s_c2, s_f2)
    assert terms["progress"].tolist() == pytest.approx([5.0, 0.0])
    assert rew(s_c, s_f, None, s_c2, s_f2).tolist() == pytest.approx([5.0, 1.0])


def test_dense_progress_counts_after_the_first_object_stays_placed():
    """A flag that stays set (placed earlier) is not a hand-off: progress toward object 2 counts."""
    rew = MacroReward(LAYOUT, "dense", progress_weight=0.5)
    s_f = _t([[1, 0]])
    r = rew(_t([[3, 4, 2]]), s_f, None, _t([[0, 1, 1]]), s_f)
    assert r.tolist() == pytest.approx([0.5 * 5.0])


def test_reward_accepts_any_leading_batch_dims():
    """A (T, B, d) block of transitions scores as its rows do one by one (the `...` contract)."""
    g = torch.Generator().manual_seed(0)
    for layout in (LAYOUT, LAYOUT_TASK_FLAG):
        rew = MacroReward(layout, "dense", subtask_bonus=1.0, task_bonus=2.0, progress_weight=0.3)
        s_c, s_c2 = torch.rand(3, 4, 3, generator=g), torch.rand(3, 4, 3, generator=g)
        s_f = torch.bernoulli(torch.full((3, 4, layout.d_f), 0.5), generator=g)
        s_f2 = torch.maximum(s_f, torch.bernoulli(torch.full((3, 4, layout.d_f), 0.5), generator=g))
        block = rew(s_c, s_f, None, s_c2, s_f2)
        assert block.shape == (3, 4)
        rows = torch.stack([torch.stack([rew(s_c[i, j], s_f[i, j], None, s_c2[i, j], s_f2[i, j])
                                         for j in range(4)]) for i in range(3)])
        assert torch.allclose(block, rows)
        assert torch.equal(rew.task_done(s_f), torch.stack([torch.stack([rew.task_done(s_f[i, j]) for j in range(4)])
                                                            for i in range(3)]))


def test_task_done_only_when_every_object_is_placed():
    """task_done ends an (imagined) episode: true exactly when all subtask flags are set."""
    rew = MacroReward(LAYOUT)
    s_f = _t([[0, 0], [1, 0], [0, 1], [1, 1]])
    assert rew.task_done(s_f).tolist() == [False, False, False, True]
    rew = MacroReward(LAYOUT_TASK_FLAG)  # explicit flag: read it, not the subtask flags
    s_f = _t([[1, 1, 0], [0, 0, 1], [1, 1, 1]])
    assert rew.task_done(s_f).tolist() == [False, True, True]


def test_task_bonus_is_paid_once_when_the_task_flag_rises():
    """With an explicit task flag the bonus follows that flag's rise, per row."""
    rew = MacroReward(LAYOUT_TASK_FLAG, "sparse", subtask_bonus=1.0, task_bonus=10.0)
    s_f = _t([[1, 0, 0], [1, 1, 1]])
    s_f2 = _t([[1, 1, 1], [1, 1, 1]])   # row 0 completes the task; row 1 was already complete
    r = rew(torch.zeros(2, 3), s_f, None, torch.zeros(2, 3), s_f2)
    assert r.tolist() == pytest.approx([11.0, 0.0])


def test_from_config_reads_mode_and_weights_and_base_yaml_gives_sparse_unit_bonuses():
    """The config keys macro.reward / subtask_bonus / task_bonus / progress_weight reach r^H."""
    rew = MacroReward.from_config(LAYOUT, {"reward": "dense", "subtask_bonus": 2, "task_bonus": 3, "progress_weight": 0.25})
    assert (rew.layout, rew.mode, rew.subtask_bonus, rew.task_bonus, rew.progress_weight) == (LAYOUT, "dense", 2.0, 3.0, 0.25)
    assert all(isinstance(v, float) for v in (rew.subtask_bonus, rew.task_bonus, rew.progress_weight))
    from lucid_cli.config import base_config

    d = MacroReward.from_config(LAYOUT, base_config()["macro"])
    assert (d.layout, d.mode, d.subtask_bonus, d.task_bonus, d.progress_weight) == (LAYOUT, "sparse", 1.0, 1.0, 0.1)


def test_layout_round_trips_through_json_artifact_metadata():
    """Stages store the layout as JSON in artifact meta; it must come back equal and hashable."""
    for layout in (LAYOUT, LAYOUT_TASK_FLAG):
        d = layout.to_dict()
        assert d == json.loads(json.dumps(d))  # JSON-native (lists, ints, None): meta compares equal after reload
        back = MacroLayout.from_dict(json.loads(json.dumps(d)))
        assert back == layout and hash(back) == hash(layout)
        assert back.sticky_flags == layout.sticky_flags
