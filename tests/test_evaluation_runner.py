"""The episode runner on the synthetic macro chain: protocol, records, results, decision log."""

import json
from types import SimpleNamespace

import pytest
import torch
from rich.console import Console

from lucid_cli.evaluation.runner import EvalProtocol, FSMPolicy, OraclePolicy, evaluate_methods, run_episodes
from lucid_cli.hlc.distribution import HLAction
from lucid_cli.macro.synthetic import ChainMacroEnv


class ChainEvalEnv(ChainMacroEnv):
    """The synthetic chain plus what evaluation reads: per-object goal distances in info."""

    def __init__(self, tasks, seed):
        super().__init__(len(tasks), max_steps=16, seed=seed)

    def reset(self):
        out = super().reset()
        self.err = torch.stack([self.s_c[:, 1], torch.ones(self.num_envs)], 1)
        return out

    def step(self, skill, offset, gate):
        before = self.s_c[:, 1].clone()
        out = super().step(skill, offset, gate)
        first = out.s_f_next[:, 1] > 0.5
        second = out.s_f_next[:, 2] > 0.5
        err = self.err.clone()
        err[~first, 0] = out.s_c_next[~first, 1]
        newly_second = second & (self.err[:, 1] != before)
        err[first & ~second, 1] = out.s_c_next[first & ~second, 1]
        err[newly_second, 1] = before[newly_second]
        self.err = err
        out.info["obj_goal_dist"] = err.clone()
        done = out.done
        if done.any():  # the auto-reset starts new episodes
            self.err[done] = torch.stack([self.s_c[done, 1], torch.ones(int(done.sum()))], 1)
        return out


class Stand:
    """Never leaves locomotion: nothing is ever placed."""

    def act(self, s_c, s_f, oracle):
        b = s_c.shape[0]
        return HLAction(torch.zeros(b, dtype=torch.long), torch.zeros(b, 2), torch.zeros(b, 2), torch.ones(b))


def _tasks(n):
    return [SimpleNamespace(id=f"t{i}", move=["a", "b"]) for i in range(n)]


def test_oracle_places_both_objects_and_standing_places_none():
    tasks = _tasks(6)
    env = ChainEvalEnv(tasks, 0)
    eps = run_episodes(env, OraclePolicy(env), [t.id for t in tasks], [2] * 6, seed=0, threshold=0.2, seconds_per_object=15.0)
    assert all(len(e["placement_time"]) == 2 and None not in e["placement_time"] for e in eps)
    assert all(max(e["final_error"]) < 0.3 for e in eps)
    assert all(e["skills"][0] == [0.0, 0] for e in eps)
    env = ChainEvalEnv(tasks, 0)
    eps = run_episodes(env, Stand(), [t.id for t in tasks], [2] * 6, seed=0, threshold=0.2, seconds_per_object=15.0)
    assert all(e["placement_time"] == [None, None] for e in eps)
    assert all(e["skills"] == [[0.0, 0]] for e in eps)


def test_evaluate_methods_writes_results_episodes_and_decisions(tmp_path):
    from mcap.reader import make_reader

    proto = EvalProtocol(seeds=(0, 1), threshold=0.3, seconds_per_object=15.0, fsm_dwell=20, k_steps=20, methods=("oracle", "fsm"))
    factories = {"oracle": OraclePolicy, "fsm": lambda env, tasks: FSMPolicy(env, tasks, dwell=20, k_steps=20, lift_threshold=0.1)}
    res = evaluate_methods(ChainEvalEnv, factories, {"id": _tasks(4), "ood": _tasks(3)}, proto, tmp_path, meta={"hlc_algo": "wm"})
    assert json.loads((tmp_path / "results.json").read_text()) == res
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2 * (4 + 3) * 2
    oracle = res["methods"]["oracle"]["id"]
    assert oracle["SR2"]["mean"] == 100.0 and oracle["SR2"]["per_seed"] == [100.0, 100.0] and oracle["SR3"] is None
    assert oracle["episodes"] == 8 and oracle["n_tasks"] == 4
    assert res["methods"]["fsm"]["handoff_reset"] is False  # the synthetic env cannot teleport
    assert res["methods"]["fsm"]["id"]["SR1"]["mean"] == 100.0  # the scripted plan solves the chain
    with open(tmp_path / "decisions.mcap", "rb") as f:
        read = list(make_reader(f).iter_messages(topics=["/macro/oracle/id"]))
    msgs = [json.loads(m.data) for _, _, m in read]
    assert msgs and {m["skill"] for m in msgs} >= {0, 1, 2, 3}
    schema = json.loads(read[0][0].data)          # every message has exactly the schema's fields
    assert all(set(m) == set(schema["required"]) == set(schema["properties"]) for m in msgs)
    assert all(len(m["offset"]) == 2 and isinstance(m["episode"], int) for m in msgs)


def test_report_reads_what_the_runner_writes(tmp_path):
    from lucid_cli.report import build_report

    proto = EvalProtocol(seeds=(0, 1), threshold=0.3, seconds_per_object=15.0, fsm_dwell=20, k_steps=20, methods=("oracle",))
    evaluate_methods(ChainEvalEnv, {"oracle": OraclePolicy}, {"id": _tasks(3), "ood": _tasks(2)}, proto, tmp_path / "ev")
    out = tmp_path / "rep"
    build_report({"profile": "smoke", "artifacts": {"evaluate": {"stage": "evaluate", "key": "k" * 64, "path": str(tmp_path / "ev")}}},
                 out, console=Console(quiet=True))
    row = next(l for l in (out / "table1.md").read_text().splitlines() if l.startswith("| Oracle"))
    assert "measured here" in row and "100.0 ± 0.0" in row


def test_recordings_are_written_from_the_llc_state_of_the_first_envs(tmp_path):
    from lucid_cli.sim.env import LlcEnv
    from helpers import env_config

    scene = {"id": "t0", "room": "warehouse", "split": "id",
             "robot": {"init_pos": [0.0, 0.0, 0.0], "init_rot": [1.0, 0.0, 0.0, 0.0]},
             "objects": {"a": {"shape": "box", "size": [0.3, 0.3, 0.3], "init_pos": [1.5, 0.5, 0.15], "goal_pos": [3.0, 2.0, 0.15]}},
             "move": ["a"], "plan": {"a": {"pre": [[1.2, 0.4]], "post": [[3.0, 2.0]]}}}

    class WithLlc(ChainEvalEnv):
        def __init__(self, tasks, seed):
            super().__init__(tasks, seed)
            self.llc_env = LlcEnv(env_config(num_envs=len(tasks), task_mode="fixed"), [scene])

    proto = EvalProtocol(seeds=(0,), threshold=0.3, seconds_per_object=15.0, fsm_dwell=20, k_steps=20, methods=("oracle",),
                         recordings_per_split=1, frames_per_episode=3)
    evaluate_methods(WithLlc, {"oracle": OraclePolicy}, {"id": _tasks(2)}, proto, tmp_path)
    recs = sorted(p.name for p in (tmp_path / "recordings").glob("*.rrd"))
    assert recs == ["oracle_id_t0.rrd"] and (tmp_path / "recordings" / recs[0]).stat().st_size > 1000

    from lucid_cli.evaluation.frames import FrameRenderer

    if FrameRenderer.open(WithLlc(_tasks(1), 0).llc_env) is None:
        pytest.skip("no offscreen GL (EGL) on this machine: filmstrip frames are not made")
    frames = json.loads((tmp_path / "frames.json").read_text())["frames"]
    assert list(frames) == ["scene"]  # one room type (the test tasks name none)
    # rendered every horizon/(2 x 3) steps, at most 3 kept, the first from the start state
    assert 1 < len(frames["scene"]) <= 3 and frames["scene"][0][2] == 0.0
    assert all((tmp_path / rel).is_file() for rel, _, _ in frames["scene"])
    from lucid_cli.report import build_report

    out = tmp_path / "rep"
    build_report({"profile": "smoke", "artifacts": {"evaluate": {"stage": "evaluate", "key": "k" * 64, "path": str(tmp_path)}}},
                 out, console=Console(quiet=True))
    assert (out / "fig2_filmstrip_scene.png").is_file()


def test_wm_errors_average_per_env_rmse_with_the_standard_error_across_envs():
    """Fig. 4's statistic: RMSE per env over its first episode, then mean and SE across envs."""
    from types import SimpleNamespace

    from lucid_cli.evaluation.runner import WMErrors
    from lucid_cli.hlc.distribution import HLAction

    class Shift:  # predicts s_{t+1} = s_t + 1
        def eval(self):
            return self

        def predict(self, s_c, s_f, skill, offset, gate):
            return {"s_c": s_c + 1.0}

    errs = WMErrors(Shift(), ["a", "b"])
    a = HLAction(torch.zeros(2, dtype=torch.long), torch.zeros(2, 2), torch.zeros(2, 2), torch.ones(2))
    s = torch.zeros(2, 2)
    # env 0 is off by 1 then 3 in dim a (RMSE sqrt(5)); env 1 by 2 then ends, its next step ignored
    for miss, done in (([1.0, 2.0], [False, True]), ([3.0, 100.0], [False, False])):
        nxt = s + 1.0
        nxt[:, 0] += torch.tensor(miss)
        errs.add(s, s, a, SimpleNamespace(s_c_next=nxt, done=torch.tensor(done)))
    res = errs.summary()
    per_env = torch.tensor([5.0 ** 0.5, 2.0])
    assert res["n_envs"] == 2 and res["steps"] == 3
    assert res["rmse"][0] == pytest.approx(float(per_env.mean()), abs=1e-5) and res["rmse"][1] == 0.0
    assert res["se"][0] == pytest.approx(float(per_env.std() / 2 ** 0.5), abs=1e-5)


def test_wm_errors_of_the_id_shards_alone_reach_wm_rmse_json(tmp_path):
    """Every shard of a WM-scored policy scores its own rollouts; the merge keeps the ID ones."""
    from lucid_cli.evaluation.runner import WMErrors

    class Still:  # a world model predicting no change, so every moving step costs error
        def eval(self):
            return self

        def predict(self, s_c, s_f, skill, offset, gate):
            return {"s_c": s_c}

    class OracleScored(OraclePolicy):
        def __init__(self, env, tasks=None):
            super().__init__(env, tasks)
            self.wm_errors, self._last = WMErrors(Still(), list(env.layout.cont_names)), None

        def act(self, s_c, s_f, oracle):
            a = super().act(s_c, s_f, oracle)
            self._last = (s_c, s_f, a)
            return a

        def observe(self, out):  # as HLCPolicy scores its decisions (while it has a recorder)
            if self.wm_errors is not None:
                self.wm_errors.add(*self._last, out)

    proto = EvalProtocol(seeds=(0, 1), threshold=0.3, seconds_per_object=15.0, fsm_dwell=20, k_steps=20, methods=("oracle",))
    evaluate_methods(ChainEvalEnv, {"oracle": OracleScored}, {"id": _tasks(3), "ood": _tasks(2)}, proto, tmp_path)
    rec = json.loads((tmp_path / "wm_rmse.json").read_text())
    assert rec["split"] == "id" and rec["method"] == "oracle"
    assert rec["n_envs"] == 3 * 2  # 3 ID tasks x 2 seeds; the 2 OOD tasks' envs are not in it
    assert max(rec["rmse"]) > 0


def test_the_episode_tracker_ends_each_episode_once_on_a_fall_its_horizon_or_completion():
    import numpy as np

    from lucid_cli.evaluation.runner import EpisodeTracker

    # s^f: [placed_0, placed_1]; env 0 places both at step 2, env 1 falls at step 1, env 2 runs out at 3
    tr = EpisodeTracker(["a", "b", "c"], [2, 2, 1], subtask_flags=[0, 1], task_flag=None, horizon=np.array([5, 5, 3]), dt=0.5)
    dist = np.array([[1.0, 2.0], [1.0, 2.0], [0.4, 9.0]])
    no = np.zeros(3, bool)
    live = tr.record(np.array([0, 0, 1]), dist, np.array([[1, 0], [0, 0], [0, 0.]]), np.array([False, True, False]), np.array([1, 0, 1.]))
    assert live.tolist() == [True, True, True] and tr.live.tolist() == [True, False, True]
    tr.record(np.array([1, 3, 1]), dist * 0.1, np.array([[1, 1], [1, 1], [0, 0.]]), no, np.ones(3))
    tr.record(np.array([1, 1, 1]), dist * 0.2, np.zeros((3, 2)), no, np.ones(3))
    assert not tr.live.any()
    a, b, c = tr.episodes(seed=7)
    assert a["placement_time"] == [0.5, 1.0] and a["duration_s"] == 1.0 and not a["fell"]
    assert a["skills"] == [[0.0, 0], [0.5, 1]] and a["final_error"] == [0.1, 0.2]
    assert b["fell"] and b["duration_s"] == 0.5 and b["placement_time"] == [None, None] and b["final_error"] == [1.0, 2.0]
    assert c["duration_s"] == 1.5 and not c["fell"] and c["final_error"] == [0.08] and c["seed"] == 7
