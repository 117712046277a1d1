"""`lucid bench train` reports the training rate against the raw physics rate of one run."""

import pytest

from lucid_cli.bench.train import bench_train
from lucid_cli.config import load_config


def test_bench_train_reports_the_ratio_to_raw_physics():
    cfg = load_config("smoke", overrides=["run.threads=1"])
    (row,) = bench_train(cfg, iterations=1)["results"]
    assert row["samples"] == cfg["llc"]["ppo"]["num_envs"] * cfg["llc"]["ppo"]["num_steps_per_env"]
    assert row["raw_physics_steps_per_s"] > row["total_samples_per_s"] > 0
    assert row["ratio_to_raw_physics"] == pytest.approx(row["total_samples_per_s"] / row["raw_physics_steps_per_s"])


def test_bench_sim_runs_the_warp_backend_against_its_own_raw_physics():
    """The prepared GPU check (tools/gpu_check.sh) runs this at 1024-8192 envs; here warp's CPU device."""
    import pytest

    pytest.importorskip("mujoco_warp")
    from lucid_cli.bench.sim import bench_sim

    row = bench_sim(envs_list=(2,), steps=4, rounds=2, backend="warp")["results"][0]
    assert row["backend"] == "warp" and row["env_steps_per_s"] > 0 and row["raw_steps_per_s"] > 0


def test_bench_by_rank_count_collects_n_times_the_samples_per_iteration():
    from lucid_cli.bench.train import bench_processes

    res = bench_processes(load_config("smoke"), iterations=1, counts=(1, 2))
    one, two = res["results"]
    assert (one["processes"], two["processes"]) == (1, 2)
    assert two["samples"] == 2 * one["samples"] == 2 * load_config("smoke")["llc"]["ppo"]["num_envs"] * load_config("smoke")["llc"]["ppo"]["num_steps_per_env"]
    assert one["ratio_to_first"] == 1.0 and two["ratio_to_first"] == two["samples_per_s"] / one["samples_per_s"] > 0
    for row in (one, two):  # each count against the raw physics measured in the same run
        assert row["ratio_to_raw_physics"] == pytest.approx(row["samples_per_s"] / res["raw_physics_steps_per_s"])
