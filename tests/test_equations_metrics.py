"""SR_k, APE, Time and their mean +- sample std over seeds (lucid_cli/evaluation/metrics.py) on
edge cases with hand-computed answers. Issue 13: a deliberately wrong equation must fail a test."""

import math

import pytest

from lucid_cli.errors import LucidError
from lucid_cli.evaluation import EpisodeRecord, ape, completion_time, mean_std, success_rate, summarize
from lucid_cli.evaluation.metrics import THRESHOLD, MeanStd, per_seed

E = EpisodeRecord.from_errors


def test_success_threshold_is_the_papers_20_cm_and_inclusive():
    """An object exactly at 0.2 m counts as placed; just beyond does not."""
    assert THRESHOLD == 0.2
    assert E("t", 0, [0.2, 0.2000001, 0.0], [1, 2, 3], 10).success == (True, False, True)


def test_from_errors_normalizes_types():
    """Records built from numpy-ish or int inputs hold plain floats/ints (they are written to JSON)."""
    r = E("t", "3", [1, 0], [None, 2], 7)
    assert r.task_id == "t"
    assert r.seed == 3 and isinstance(r.seed, int)
    assert r.final_error == (1.0, 0.0) and all(type(e) is float for e in r.final_error)
    assert r.place_time == (None, 2.0) and type(r.place_time[1]) is float
    assert r.length == 7.0 and type(r.length) is float
    assert r.success == (False, True)


def test_records_need_one_entry_per_object():
    """An episode with no objects, or mismatched per-object lists, is rejected."""
    with pytest.raises(LucidError):
        EpisodeRecord("t", 0, (), (), 1.0, ())
    with pytest.raises(LucidError):
        EpisodeRecord("t", 0, (0.1, 0.1), (1.0,), 1.0, (True, True))
    with pytest.raises(LucidError):
        EpisodeRecord("t", 0, (0.1, 0.1), (1.0, 2.0), 1.0, (True,))
    EpisodeRecord("t", 0, (0.1,), (1.0,), 1.0, (True,))


def test_completion_time_is_the_last_placement_else_the_episode_length():
    """Time of an episode = when its last object was placed; with no placement times, its length."""
    assert E("t", 0, [0.1, 0.1, 0.1], [4.0, 9.0, 6.0], 20.0).completion_time == 9.0
    assert E("t", 0, [0.1, 0.1], [None, None], 20.0).completion_time == 20.0
    assert E("t", 0, [0.1, 0.1], [None, 3.0], 20.0).completion_time == 3.0


def test_sr_k_uses_the_first_k_objects_in_move_order():
    """SR_k requires objects 1..k placed; a later object's success does not count for a smaller k."""
    recs = [E("t", 0, [0.5, 0.1], [None, 3.0], 10.0),   # first missed, second placed
            E("t", 0, [0.1, 0.5], [2.0, None], 10.0)]   # first placed, second missed
    assert success_rate(recs, 1) == 50.0
    assert success_rate(recs, 2) == 0.0
    assert math.isnan(success_rate(recs, 3))            # no episode holds 3 objects
    one = [E("t", 0, [0.1], [1.0], 5.0)]
    assert success_rate(one, 1) == 100.0                 # a 1-object episode is eligible for SR_1


def test_ape_and_time_of_no_episodes_are_nan_and_time_ignores_failures():
    """Empty inputs give NaN, not 0; Time averages only fully completed episodes."""
    assert math.isnan(ape([])) and math.isnan(completion_time([]))
    recs = [E("t", 0, [0.1, 0.1], [2.0, 4.0], 10.0), E("t", 0, [0.1, 0.9], [1.0, None], 10.0),
            E("t", 0, [0.0, 0.2], [3.0, 8.0], 10.0)]
    assert completion_time(recs) == pytest.approx((4.0 + 8.0) / 2)
    assert ape(recs) == pytest.approx((0.1 + 0.5 + 0.1) / 3)


def test_mean_std_skips_nan_seeds_and_uses_ddof_one():
    """Across seeds: mean and sample std (ddof 1) over the seeds that have a value."""
    m = mean_std([1.0, float("nan"), 3.0])
    assert (m.mean, m.std, m.n) == (2.0, pytest.approx(math.sqrt(2.0)), 2)
    one = mean_std([5.0, float("nan")])
    assert one.mean == 5.0 and math.isnan(one.std) and one.n == 1
    none = mean_std([float("nan")])
    assert math.isnan(none.mean) and math.isnan(none.std) and none.n == 0
    assert mean_std([]).n == 0


def test_mean_std_prints_as_the_tables_show_it():
    """Tables print "mean +- std" with two decimals, and only the mean for a single seed."""
    assert str(MeanStd(66.6666, 4.12345, 3)) == "66.67 +- 4.12"
    assert str(MeanStd(1.0, 0.5, 2)) == "1.00 +- 0.50"  # two seeds already have a sample std
    assert str(MeanStd(0.125, math.nan, 1)) == "0.12"
    assert MeanStd(1.5, 0.5, 2).as_dict() == {"mean": 1.5, "std": 0.5, "n": 2}


def test_per_seed_groups_records_by_seed_in_seed_order():
    """Each seed's metric sees exactly that seed's episodes; keys come out sorted."""
    recs = [E("a", 2, [0.1], [1.0], 5.0), E("a", 0, [0.5], [None], 5.0), E("b", 2, [0.5], [None], 5.0)]
    out = per_seed(recs, lambda rs: success_rate(rs, 1))
    assert list(out) == [0, 2] and out == {0: 0.0, 2: 50.0}


def test_summarize_defaults_max_k_to_the_longest_chain_and_honours_an_explicit_one():
    """SR_1..SR_K for K = longest chain unless max_k is given; an empty input is an error."""
    recs = [E("a", 0, [0.1, 0.1, 0.5], [1.0, 2.0, None], 9.0), E("b", 1, [0.1], [1.0], 9.0)]
    s = summarize(recs)
    assert list(s) == ["SR_1", "SR_2", "SR_3", "APE", "Time"]
    assert s["SR_3"].mean == 0.0 and s["SR_3"].n == 1          # seed 1 has no 3-object episode
    assert s["SR_2"].mean == 100.0 and s["SR_1"].mean == 100.0 and s["SR_1"].n == 2
    assert list(summarize(recs, max_k=1)) == ["SR_1", "APE", "Time"]
    with pytest.raises(LucidError):
        summarize([])
