"""SR_k, APE and Time on hand-made episodes with hand-computed answers."""

import math

import pytest

from lucid_cli.errors import LucidError
from lucid_cli.evaluation import EpisodeRecord, ape, completion_time, mean_std, success_rate, summarize

E = EpisodeRecord.from_errors
SEED0 = [E("t1", 0, [0.10, 0.15], [4.0, 9.0], 20.0),    # both placed
         E("t2", 0, [0.10, 0.90], [5.0, None], 20.0),   # first only
         E("t3", 0, [0.50, 0.30], [None, None], 20.0)]  # neither
SEED1 = [E("t1", 1, [0.05, 0.10], [3.0, 7.0], 20.0),
         E("t2", 1, [0.10, 0.20], [6.0, 12.0], 20.0)]   # 0.20 is within the 0.2 m threshold
SEED2 = [E("t1", 2, [1.0, 2.0], [None, None], 20.0)]


def _sample_std(xs):
    m = sum(xs) / len(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


def test_per_seed_metrics():
    assert success_rate(SEED0, 1) == pytest.approx(200 / 3)
    assert success_rate(SEED0, 2) == pytest.approx(100 / 3)
    assert ape(SEED0) == pytest.approx((0.125 + 0.5 + 0.4) / 3)
    assert completion_time(SEED0) == pytest.approx(9.0)  # only t1 completed, last placement at 9 s
    assert success_rate(SEED1, 2) == 100.0
    assert completion_time(SEED1) == pytest.approx((7.0 + 12.0) / 2)
    assert math.isnan(completion_time(SEED2))


def test_mean_and_sample_std_over_seeds():
    s = summarize(SEED0 + SEED1 + SEED2)
    assert set(s) == {"SR_1", "SR_2", "APE", "Time"}
    sr1 = [200 / 3, 100.0, 0.0]
    assert s["SR_1"].mean == pytest.approx(sum(sr1) / 3) and s["SR_1"].std == pytest.approx(_sample_std(sr1))
    sr2 = [100 / 3, 100.0, 0.0]
    assert s["SR_2"].mean == pytest.approx(sum(sr2) / 3) and s["SR_2"].std == pytest.approx(_sample_std(sr2))
    apes = [1.025 / 3, 0.1125, 1.5]
    assert s["APE"].mean == pytest.approx(sum(apes) / 3) and s["APE"].std == pytest.approx(_sample_std(apes))
    # seed 2 completed nothing: Time is over the two seeds that did
    assert s["Time"].n == 2 and s["Time"].mean == pytest.approx(9.25) and s["Time"].std == pytest.approx(0.5 / math.sqrt(2))


def test_longer_chains_count_only_where_they_exist():
    chain = [E("x1", 0, [0.1, 0.1, 0.1, 0.5, 0.1], [2, 4, 6, None, 9], 75.0),
             E("x2", 0, [0.1, 0.1, 0.1, 0.1, 0.1], [2, 4, 6, 8, 10], 75.0)]
    s = summarize(chain + SEED0[:1])
    assert s["SR_3"].mean == 100.0      # the 2-object episode is not eligible for SR_3
    assert s["SR_4"].mean == 50.0 and s["SR_5"].mean == 50.0
    assert s["SR_1"].mean == 100.0
    assert s["Time"].mean == pytest.approx((10.0 + 9.0) / 2)
    assert math.isnan(s["SR_1"].std) and s["SR_1"].n == 1  # one seed: no sample std


def test_success_flags_follow_the_threshold_and_records_are_checked():
    r = E("t", 0, [0.25, 0.05], [None, 3.0], 10.0, threshold=0.3)
    assert r.success == (True, True)
    with pytest.raises(LucidError, match="one entry per object"):
        EpisodeRecord("t", 0, (0.1, 0.2), (1.0,), 10.0, (True, False))
    with pytest.raises(LucidError, match="no episode records"):
        summarize([])
    assert mean_std([]).n == 0
