"""The humanoid macro env: the batched LLC env driven by the frozen LLC, one HLC action at a time.

One macro step: the HLC's a^H = (skill c, guidance offset, gate) is written into the env (the
offset and gate into the guidance, z = Eq. 3 latent of c with fresh within-skill noise), then
the frozen LLC acts for K control steps. It returns s^H = (s^c, s^f) of lucid_cli.sim.macro_state.

Batching and episode ends. All envs advance together (one batched physics call per control
step), so a macro step lasts K control steps for every env, except that an env's transition
ends early when its episode ends (a fall or the time limit): its s_{t+1} is then the macro state
of the last control step before the LLC env's auto-reset (the reset state is never reported as a
successor), and its remaining control steps belong to the next episode, which the HLC takes
over at the next macro step. A subtask completed mid-step shows in s_{t+1} at the step's end:
placed flags are sticky. The LLC env does not end an episode when the task is done; an episode
counts as a success when every object is placed at its end, and from then on the reward pays
nothing more (and imagination stops there).
"""

from __future__ import annotations


import numpy as np
import torch

from lucid_cli.llc.oracle import OracleThresholds, oracle_skill
from lucid_cli.macro.collect import MacroStep
from lucid_cli.macro.reward import MacroLayout


def humanoid_layout(max_boxes: int) -> MacroLayout:
    from lucid_cli.sim import macro_state as MS

    flags = MS.flag_names(max_boxes)
    return MacroLayout(
        cont_names=tuple(MS.CONT_NAMES), flag_names=tuple(flags),
        subtask_flags=tuple(range(len(MS.FLAG_BASE), len(flags))), task_flag=MS.FLAG_BASE.index("all_done"),
        root_obj=(MS.CONT_NAMES.index("obj_rel_x"), MS.CONT_NAMES.index("obj_rel_y")),
        obj_goal=(MS.CONT_NAMES.index("goal_rel_x"), MS.CONT_NAMES.index("goal_rel_y")),
    )


class HumanoidMacroEnv:
    """MacroEnv over an LlcEnv (lucid_cli.sim.env) and a FrozenLLC (lucid_cli.llc.export)."""

    def __init__(self, env, llc, k_steps: int, seed: int = 0, goal_distances: bool = False):
        self.env, self.llc, self.k = env, llc, int(k_steps)
        self.goal_distances = goal_distances  # report info["obj_goal_dist"] (evaluation)
        self.num_envs = env.num_envs
        self.n_skills = llc.n_skills
        self.offset_max = float(env.cfg.guidance_offset_max)
        self.macro_dt = self.k * env.cfg.timestep * env.cfg.substeps
        self.layout = humanoid_layout(env.cfg.max_boxes)
        self.thresholds = OracleThresholds.from_config(llc.interface["oracle"], env.cfg.lift_threshold)
        self.g = torch.Generator().manual_seed(int(seed))
        self.control_steps = 0  # LLC control steps simulated, for throughput figures

    def state_dict(self) -> dict:
        """The LLC env's state and this env's random stream (hlc_train's exact resume)."""
        inner = self.env.state_dict()
        if inner is None:  # a backend without exportable physics: resume from fresh resets
            return None
        return {"env": inner, "g": self.g.get_state(), "control_steps": self.control_steps}

    def load_state_dict(self, state: dict) -> None:
        self.env.load_state_dict(state["env"])
        self.g.set_state(state["g"])
        self.control_steps = int(state["control_steps"])

    def _state(self) -> tuple[torch.Tensor, torch.Tensor]:
        c, f = self.env.macro_state()
        return torch.from_numpy(np.asarray(c, np.float32)), torch.from_numpy(np.asarray(f, np.float32))

    def reset(self):
        self.env.reset()
        s_c, s_f = self._state()
        return s_c, s_f, {}

    def oracle(self) -> torch.Tensor:
        from lucid_cli.llc.skill_env import skill_inputs

        return oracle_skill(**skill_inputs(self.env), thresholds=self.thresholds)

    def _goal_dist(self) -> torch.Tensor:
        """(B, M) object-to-goal distance (m) of every task object in move order; NaN for unused slots."""
        st = self.env.state()
        d = np.linalg.norm(st["box_pos"] - st["goal_pos"], axis=-1)
        d[np.arange(d.shape[1])[None, :] >= st["n_move"][:, None]] = np.nan
        return torch.from_numpy(d.astype(np.float32))

    def _latent(self, skill: torch.Tensor) -> torch.Tensor:
        eps = torch.randn(self.num_envs, self.llc.latent_dim - self.llc.n_skills, generator=self.g)
        return self.llc.command_latent(skill.long().cpu(), eps)

    @torch.no_grad()
    def step(self, skill: torch.Tensor, offset: torch.Tensor, gate: torch.Tensor) -> MacroStep:
        n = self.num_envs
        self.env.set_guidance(offset=offset.detach().cpu(), gate=(gate.detach().cpu() > 0.5))
        z = self._latent(skill)
        self.env.set_latent(z)
        last_c, last_f = self._state()
        s_c_next, s_f_next = last_c.clone(), last_f.clone()
        last_d = self._goal_dist() if self.goal_distances else None
        dist = last_d.clone() if last_d is not None else None
        ended = torch.zeros(n, dtype=torch.bool)
        cont = torch.ones(n)
        for _ in range(self.k):
            obs = self.env.get_observations()["policy"]
            _, _, done, extras = self.env.step(self.llc.act(obs, z))
            self.control_steps += 1
            done = done.bool()
            new = done & ~ended
            if new.any():
                s_c_next[new], s_f_next[new] = last_c[new], last_f[new]
                if dist is not None:
                    dist[new] = last_d[new]
                cont[new & extras["terminated"].bool()] = 0.0
                ended |= new
            last_c, last_f = self._state()
            if dist is not None:
                last_d = self._goal_dist()
            if ended.all():
                break
        live = ~ended
        s_c_next[live], s_f_next[live] = last_c[live], last_f[live]
        task = self.layout.task_flag
        success = ended & (s_f_next[:, task] > 0.5)
        info = {"subtasks": s_f_next[:, list(self.layout.subtask_flags)].sum(-1).long()}
        if dist is not None:
            dist[live] = last_d[live]
            info["obj_goal_dist"] = dist
        return MacroStep(s_c_next, s_f_next, cont, ended, success, last_c, last_f, info)


def build_macro_env(sim_cfg: dict, k_steps: int, tasks: list, llc, num_envs: int, seed: int, threads: int = 0,
                    task_mode: str = "random", seconds_per_object: float = 15.0, goal_distances: bool = False,
                    start_jitter: dict | None = None) -> HumanoidMacroEnv:
    """An LlcEnv of `num_envs` humanoid scenes on `tasks` and the frozen LLC (its obs layout checked).

    task_mode "random": each reset draws a task; "fixed": env i always plays tasks[i % len(tasks)].
    An episode lasts seconds_per_object per object of its task (macro.seconds_per_object), in
    training and in evaluation alike, and s^H's time_frac is measured against that budget.
    start_jitter (evaluate.start_jitter) perturbs every reset's start and object poses by seed.
    """
    from lucid_cli.llc.export import check_layout, obs_layout
    from lucid_cli.sim.env import EnvConfig, LlcEnv

    tasks = [t.to_dict() if hasattr(t, "to_dict") else t for t in tasks]
    env_cfg = EnvConfig.from_config(sim_cfg, num_envs=num_envs, threads=threads, latent_dim=llc.latent_dim, seed=seed,
                                    task_mode=task_mode, seconds_per_object=float(seconds_per_object),
                                    start_jitter=start_jitter)
    env = LlcEnv(env_cfg, tasks, device="cpu")
    check_layout(llc.interface, obs_layout(env))
    return HumanoidMacroEnv(env, llc, k_steps, seed=seed, goal_distances=goal_distances)


def make_macro_env(tasks: list, llc_dir, sim: dict, macro: dict, seed: int, threads: int = 0,
                   start_jitter: dict | None = None) -> HumanoidMacroEnv:
    """The evaluation view: env i plays tasks[i] and reports info["obj_goal_dist"]; its episode
    budget is the training one (macro.seconds_per_object per object); start_jitter makes each
    seed's episodes start from perturbed poses."""
    from lucid_cli.llc.export import load_llc

    tasks = [t.to_dict() if hasattr(t, "to_dict") else t for t in tasks]
    llc = load_llc(llc_dir)
    return build_macro_env(sim, int(macro["k_steps"]), tasks, llc, len(tasks), seed, threads, task_mode="fixed",
                           seconds_per_object=float(macro["seconds_per_object"]), goal_distances=True,
                           start_jitter=start_jitter)
