"""The macro level's env side: state-based rewards, the collector, pi_rand, the synthetic chain."""

import pytest
import torch

from lucid_cli.errors import ConfigError
from lucid_cli.hlc.distribution import HLAction
from lucid_cli.macro import Collector, MacroLayout, MacroReward, random_policy
from lucid_cli.macro.synthetic import ChainMacroEnv

LAYOUT = MacroLayout(cont_names=("rx", "ry", "og"), flag_names=("p0", "p1"), subtask_flags=(0, 1), root_obj=(0, 1), obj_goal=(2,))


def _r(mode, s_c, s_f, s_c2, s_f2):
    rew = MacroReward(LAYOUT, mode, subtask_bonus=1.0, task_bonus=2.0, progress_weight=0.5)
    t = lambda x: torch.tensor([x], dtype=torch.float32)
    return rew.terms(t(s_c), t(s_f), None, t(s_c2), t(s_f2)), rew(t(s_c), t(s_f), None, t(s_c2), t(s_f2))


def test_sparse_reward_pays_subtask_and_task_completion_only():
    terms, r = _r("sparse", [3, 4, 2], [0, 0], [0, 1, 1], [0, 0])  # progress but no completion
    assert float(r) == 0.0 and "progress" not in terms
    _, r = _r("sparse", [0, 0, 0.1], [0, 0], [0, 0, 0.1], [1, 0])  # first object placed
    assert float(r) == 1.0
    _, r = _r("sparse", [0, 0, 0.1], [1, 0], [0, 0, 0.1], [1, 1])  # second placed: subtask + task
    assert float(r) == 3.0


def test_dense_reward_adds_distance_progress_except_at_hand_offs():
    terms, r = _r("dense", [3, 4, 2], [0, 0], [0, 1, 1], [0, 0])  # root-object 5 -> 1 m, object-goal 2 -> 1 m
    assert float(terms["progress"]) == pytest.approx(0.5 * (4 + 1))
    _, r = _r("dense", [0, 0, 0.1], [0, 0], [3, 4, 6], [1, 0])  # placed; distances jump to the next object
    assert float(r) == 1.0


def test_unknown_reward_mode_is_a_one_line_config_error():
    with pytest.raises(ConfigError, match="macro.reward"):
        MacroReward(LAYOUT, "shaped")


def test_collector_tracks_episodes_and_emits_buffer_rows():
    env = ChainMacroEnv(4, max_steps=3, seed=0)
    col = Collector(env, MacroReward(env.layout, "sparse"), first_episode=100)
    rows, _ = col.collect(random_policy(5, 0.5, 0.0, torch.Generator().manual_seed(0)), 7)
    assert rows["s_c"].shape == (28, 3) and rows["skill"].shape == (28,)
    # every env times out after 3 steps: episodes 100..103, then 104.., steps 0,1,2,0,1,2,0
    assert rows["step"].reshape(7, 4)[:, 0].tolist() == [0, 1, 2, 0, 1, 2, 0]
    assert rows["episode"].reshape(7, 4)[:, 0].tolist()[:3] == [100, 100, 100]
    assert len(set(rows["episode"].tolist())) == 12
    assert rows["done"].reshape(7, 4)[2].tolist() == [1.0] * 4
    assert col.episode_stats()["episodes"] == 8


def test_pi_rand_with_full_oracle_mix_takes_the_oracle_skill_and_bounded_guidance():
    g = torch.Generator().manual_seed(0)
    oracle = torch.tensor([0, 1, 2, 3, 4] * 20)
    a = random_policy(5, 0.5, 1.0, g)(torch.zeros(100, 3), torch.zeros(100, 3), oracle)
    assert torch.equal(a.skill, oracle)
    assert a.offset.abs().max() <= 0.5 and set(a.gate.tolist()) <= {0.0, 1.0}
    b = random_policy(5, 0.5, 0.0, g)(torch.zeros(1000, 3), torch.zeros(1000, 3), torch.zeros(1000, dtype=torch.long))
    assert set(b.skill.tolist()) == {0, 1, 2, 3, 4}


def test_synthetic_chain_oracle_completes_both_objects_and_wrong_skills_do_not():
    env = ChainMacroEnv(8, seed=0)
    col = Collector(env, MacroReward(env.layout, "sparse"))
    col.collect(random_policy(5, 0.5, 1.0, torch.Generator().manual_seed(0)), 16)
    st = col.episode_stats()
    assert st["success"] == 1.0 and st["subtasks"] == 2.0 and st["length"] <= 12
    env = ChainMacroEnv(8, seed=0)
    col = Collector(env, MacroReward(env.layout, "sparse"))
    n = env.num_envs
    act = lambda s: HLAction(torch.full((n,), s), torch.zeros(n, 2), torch.zeros(n, 2), torch.ones(n))
    col.collect(lambda s_c, s_f, o: act(3), 16)  # release forever: nothing is ever held
    assert col.episode_stats()["success"] == 0.0
