"""The humanoid macro env over the real LlcEnv: K control steps per HLC action, s^H layout,
episode ends reported with the pre-reset state, oracle labels, evaluation distances."""

import warnings

import numpy as np
import pytest
import torch
from torch import nn

from lucid_cli.llc.export import FrozenLLC
from lucid_cli.macro import Collector, MacroReward, random_policy
from lucid_cli.macro.env import HumanoidMacroEnv, humanoid_layout
from lucid_cli.sim import macro_state as MS
from lucid_cli.sim.env import LlcEnv
from helpers import env_config
from lucid_cli.config import base_config
from scenes import TWO_BOX_TASK  # tests/fixtures

TASK = {**TWO_BOX_TASK, "id": "m0"}


class _HoldStill(nn.Module):
    """A stand-in frozen LLC: zero actions (PD targets at the default pose)."""

    def forward(self, obs: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], 28)


def _llc(dim=8):
    interface = {"latent": {"kind": "structured", "dim": dim, "n_skills": 5, "sigma_z": 0.1}, "oracle": base_config()["llc"]["latent"]["oracle"], "skills": []}
    with warnings.catch_warnings():  # TorchScript is deprecated in torch 2.13 but is the export format
        warnings.simplefilter("ignore", DeprecationWarning)
        return FrozenLLC(interface, torch.jit.script(_HoldStill()))


def _env(n=3, episode_steps=25, k=10, goal=False):
    cfg = env_config(num_envs=n, max_boxes=3, max_furniture=1, episode_steps=episode_steps, threads=1, task_mode="fixed", latent_dim=8)
    return HumanoidMacroEnv(LlcEnv(cfg, [TASK]), _llc(), k_steps=k, seed=0, goal_distances=goal)


def test_layout_matches_the_sim_macro_state_table():
    lay = humanoid_layout(3)
    assert lay.cont_names == MS.CONT_NAMES and lay.flag_names == MS.flag_names(3)
    assert [lay.flag_names[i] for i in lay.subtask_flags] == ["placed_0", "placed_1", "placed_2"]
    assert lay.flag_names[lay.task_flag] == "all_done"
    assert [lay.cont_names[i] for i in lay.root_obj + lay.obj_goal] == ["obj_rel_x", "obj_rel_y", "goal_rel_x", "goal_rel_y"]


def test_one_macro_step_runs_k_control_steps_and_episode_ends_report_the_pre_reset_state():
    env = _env(n=3, episode_steps=25, k=10, goal=True)
    s_c, s_f, _ = env.reset()
    assert s_c.shape == (3, MS.CONT_DIM) and s_f.shape == (3, 8)
    assert env.macro_dt == pytest.approx(10 / 30)
    n = 3
    a = dict(skill=torch.zeros(n, dtype=torch.long), offset=torch.zeros(n, 2), gate=torch.ones(n))
    ended = torch.zeros(n, dtype=torch.bool)
    for _ in range(3):  # 30 control steps > the 25-step limit: every env's episode ends once
        out = env.step(**a)
        assert out.s_c_next.shape == (3, MS.CONT_DIM) and out.cont.shape == (3,)
        d = out.info["obj_goal_dist"]
        assert d.shape == (3, 3) and torch.isnan(d[:, 2]).all() and torch.isfinite(d[:, :2]).all()
        for i in torch.nonzero(out.done).flatten().tolist():
            # the successor is the last state before the LLC env's auto-reset, not the reset state
            assert not torch.allclose(out.s_c_next[i], out.s_c[i])
            assert out.s_c_next[i, MS.CONT_NAMES.index("time_frac")] > 0
        ended |= out.done
    assert ended.all()
    assert env.control_steps <= 30
    skills = env.oracle()
    assert skills.shape == (3,) and int(skills.min()) >= 0 and int(skills.max()) < 5


def test_collector_on_the_humanoid_env_fills_buffer_rows():
    env = _env(n=2, episode_steps=200, k=5)
    col = Collector(env, MacroReward(env.layout, "dense"))
    rows, _ = col.collect(random_policy(5, env.offset_max, 0.5, torch.Generator().manual_seed(0)), 2)
    assert rows["s_c"].shape == (4, MS.CONT_DIM) and rows["s_f"].shape == (4, 8)
    assert set(rows["oracle"].tolist()) <= set(range(5))
    assert np.isfinite(rows["s_c_next"].numpy()).all()
