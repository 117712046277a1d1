"""Per-skill success and fall rate from the oracle's segments."""

import pytest
import numpy as np
import torch

from helpers import skill_tracker


def _s(root_x, obj=(3.0, 0.0, 0.2), placed=False, goal=(6.0, 0.0, 0.2)):
    return {
        "root_pos": torch.tensor([[root_x, 0.0, 0.9]]), "hands_pos": torch.tensor([[root_x, 0.0, 0.9]]),
        "object_pos": torch.tensor([obj]), "object_rest_z": torch.tensor([0.2]),
        "goal_pos": torch.tensor([goal]), "placed": torch.tensor([placed]),
    }


def test_walk_that_reaches_the_object_counts_as_locomotion_success():
    t = skill_tracker(1)
    for x in (0.0, 1.0, 2.0, 2.6):  # 2.6 is within 0.5 m: the step that ends locomotion
        t.observe(_s(x))
    t.episode_end(torch.tensor([1]), torch.tensor([True]))
    out = t.summary()
    assert out["skill_segments"]["locomotion"] == 1 and out["skill_success"]["locomotion"] == 1.0
    assert out["skill_segments"]["fetch"] == 1 and out["skill_success"]["fetch"] == 0.0  # never lifted
    assert out["fall_rate"] == 0.0


def test_fall_before_arrival_is_a_failed_segment_and_a_fall():
    t = skill_tracker(1)
    for x in (0.0, 0.5, 1.0):
        t.observe(_s(x))
    t.episode_end(torch.tensor([1]), torch.tensor([False]))
    out = t.summary()
    assert out["skill_success"]["locomotion"] == 0.0 and out["fall_rate"] == 1.0
    assert out["skill_success"]["transport"] is None  # never reached: no segment, no number


def test_transit_needs_a_one_metre_retreat():
    t = skill_tracker(1)
    placed = dict(obj=(6.0, 0.0, 0.2), placed=True)
    for x in (5.6, 5.2, 4.9):  # 0.4 -> 1.1 m from the placed box: a 0.7 m retreat
        t.observe(_s(x, **placed))
    t.episode_end(torch.tensor([1]), torch.tensor([True]))
    assert t.summary()["skill_success"]["transit"] == 0.0
    t.clear_counts()
    for x in (5.6, 5.0, 4.5, 4.3):  # reaches 1.7 m: 1.3 m gained
        t.observe(_s(x, **placed))
    t.episode_end(torch.tensor([1]), torch.tensor([True]))
    assert t.summary()["skill_success"]["transit"] == 1.0


def test_attempts_count_one_per_arrival_and_a_lift_only_after_arriving():
    """skill_eval's per-attempt fetch share: an arrival opens one attempt however often the root
    leaves and returns; a lift closes it as a success; a fall, or the next object, as a failure; a
    box that is already up on arrival (a carry start) is no attempt."""
    from lucid_cli.llc.skill_eval import Attempts

    f = Attempts(3)

    def see(near, up):
        f.observe(start=np.array(near) & ~np.array(up), success=np.array(up))

    see([True, True, True], [False, False, True])     # rows 0, 1 arrive
    see([False, True, True], [False, False, True])    # row 0 steps away
    see([True, False, False], [False, False, False])  # and back: no new attempt
    f.end(np.array([False, True, False]))              # row 1 falls
    see([True, True, False], [True, False, False])    # row 0 lifts; row 1 arrives again
    see([True, True, False], [True, True, False])     # counted once each
    assert f.summary() == {"attempts": 3, "succeeded": 2, "fell": 0, "share": 0.6667}
    assert Attempts(2).summary() == {"attempts": 0, "succeeded": 0, "fell": 0, "share": None}


def test_attempts_charge_a_fall_to_the_skill_under_way_and_a_placement_to_the_step_that_made_it():
    """`checkpoint eval`'s per-attempt falls: an attempt still open when its episode ends in a
    fall counts as fallen, one that ended by a time-out or the next object does not, and one
    already met is no longer open; a carry's placement is seen on the step itself, even where
    that step moves on to the next object (which would otherwise close it as failed)."""
    from lucid_cli.llc.skill_eval import Attempts

    no = np.zeros(4, dtype=bool)
    w = Attempts(4)
    w.observe(start=np.ones(4, dtype=bool), success=np.array([True, False, False, False]))  # row 0 met at once: none
    w.observe(start=no, success=np.array([False, True, False, False]))                        # row 1 arrives
    w.end(rows=np.array([True, True, True, True]), fell=np.array([True, True, True, False]))  # rows 1-3 end, 2 falls
    assert w.summary() == {"attempts": 3, "succeeded": 1, "fell": 1, "share": 0.3333}

    c = Attempts(2)
    c.observe(start=np.array([True, True]), success=no[:2])                   # both lifted
    c.end(rows=np.array([True, False]), fell=no[:2], met=np.array([True, False]))  # row 0 placed, moves on
    c.end(rows=np.array([False, True]), fell=np.array([True, True]))          # row 1 falls with its box
    assert c.summary() == {"attempts": 2, "succeeded": 1, "fell": 1, "share": 0.5}


def _run(episodes, falls, first_fell, walk_ok, walk_tries, sr1, loco, segs):
    return {"episodes": episodes, "horizon_s": 20.0, "objects": 1, "falls_per_episode": falls, "first_fell": first_fell,
            "skill_success": {"locomotion": loco, "transit": None}, "skill_segments": {"locomotion": segs, "transit": 0},
            "sr": {"1": sr1}, "approach_m": {"start": 3.5, "closest": 1.0},
            "per_attempt": {"locomotion": {"attempts": walk_tries, "succeeded": walk_ok, "fell": walk_tries - walk_ok - 5,
                                           "share": walk_ok / walk_tries}}}


def test_pooled_seeds_count_every_episode_and_attempt_once():
    """`lucid checkpoint eval --seeds N`: the seeds' episodes pool into one evaluation, rates
    weighted by episodes or segments, per-attempt shares from the summed counts."""
    from lucid_cli.llc.skill_eval import pool

    one = _run(62, 0.5, 0.25, 30, 40, 0.0, 0.5, 100)
    assert pool([one]) is one  # one seed: the evaluation itself, no `seeds` field
    both = pool([one, _run(124, 0.2, 0.1, 10, 60, 0.1, 0.2, 50)])
    assert both["episodes"] == 186 and both["seeds"] == 2
    assert both["falls_per_episode"] == pytest.approx((62 * 0.5 + 124 * 0.2) / 186, abs=1e-4)
    assert both["first_fell"] == pytest.approx((62 * 0.25 + 124 * 0.1) / 186, abs=1e-4)
    assert both["sr"]["1"] == pytest.approx(124 * 0.1 / 186, abs=1e-4)
    assert both["per_attempt"]["locomotion"] == {"attempts": 100, "succeeded": 40, "fell": 50, "share": 0.4}
    assert both["skill_segments"] == {"locomotion": 150, "transit": 0}
    assert both["skill_success"]["locomotion"] == pytest.approx((0.5 * 100 + 0.2 * 50) / 150, abs=1e-4)
    assert both["skill_success"]["transit"] is None
