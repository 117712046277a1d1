"""Measurements behind docs/BENCHMARKS.md's "LLC: what blocked learning" table (issue 11).

    python tools/llc_checks.py stand  [--profile cpu]   seconds the default pose stands under action noise
    python tools/llc_checks.py resets [--profile cpu]   box speed after reference-state resets, sizes matched or not
    python tools/llc_checks.py amp    [--profile cpu]   AMP features with no variance in the demo windows
    python tools/llc_checks.py curve FILE [--window 1000000]  a checkpoint's training history as a table
    python tools/llc_checks.py balance [--limit 0.08]   the pick-up reference's centre of mass (box included) ahead
                                                        of the ankles along the clip, per grid box (and with
                                                        sim.pickup.balance at --limit)
    python tools/llc_checks.py physics                  raw mujoco.batch control steps/s of the scene, standing
    python tools/llc_checks.py overlap [--profile cpu]  env steps/s and update passes/s alone and side by side in two
                                                        threads, at 2 and 1 physics threads (what overlapping
                                                        collection with the update would buy)
    python tools/llc_checks.py falls FILE [--profile cpu]   where a checkpoint's evaluation falls happen (oracle
                                                        skill, time, distance and heading error to the waypoint)
    python tools/llc_checks.py reach FILE [--profile cpu]   how close it comes to its box: the root, and while
                                                        fetching, the hands (to the surface, and their height)
    python tools/llc_checks.py start FILE [--profile cpu]  evaluation episodes: why the pickup prior does not start
                                                        (the box ahead of the stance, to the side, the stride still on)
    python tools/llc_checks.py lift [FILE] [--profile cpu]  from the fetch clips' frames 0 / 0.8 / 1.8 s before
                                                        contact: how often the box is gripped and held up, and
                                                        falls (and which way), for the clip's targets open loop, zero action with
                                                        the pickup prior, and FILE with the prior off and on
    python tools/llc_checks.py carry [FILE] [--profile cpu]  from a transport clip's first frame, the box in the hands:
                                                        gripped, dropped, fell, set-down started, placed, for zero
                                                        action and FILE (the pickup prior on; what follows a fetch)
    python tools/llc_checks.py setdown [FILE] [--profile cpu]  the same from a release clip's first frame, placed where
                                                        its box ends on the task's goal (what follows a carry)
    python tools/llc_checks.py follow FILE [--profile cpu] [--seconds 30]  evaluation episodes from the task's start:
                                                        what follows each first lift (back down, fell, carried,
                                                        brought near its goal, placed) and which way quick falls go
    python tools/llc_checks.py lifts FILE [--profile cpu] [--seeds 5]  the same episodes: the falls after a first lift by
                                                        the prior's phase, sideways or back lean, heading error, and
                                                        the lifts that fall within 1.5 s by the box's height
    python tools/llc_checks.py timeline FILE [--profile cpu] [--seconds 30] [--seeds 1] [--first-seed 0]  the same episodes: when each
                                                        lifting one arrived, picked up, lifted, came within 2 / 1 /
                                                        0.5 m of its goal, set down and placed; the carry's pace;
                                                        --seeds N pools N seeds (10 to compare placements)

stand, resets, amp, overlap, falls, reach, start, lift, carry, setdown, follow, timeline and lifts read the profile's `tasks` and `motion` artifacts from the store (LUCID_STORE, default
artifacts/): run `lucid run --stage motion --profile cpu` (and tasks) first.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

from lucid_cli.config import load_config  # noqa: E402
from lucid_cli.llc.stages import SET_DOWN_SKILLS, default_pose_action, load_training_tasks, motion_sources  # noqa: E402
from lucid_cli.pipeline import Engine, Registry, Store  # noqa: E402
from lucid_cli.sim import gait as G  # noqa: E402
from lucid_cli.sim import kinematics as K  # noqa: E402
from lucid_cli.sim.env import EnvConfig, LlcEnv  # noqa: E402

ENVS = 64


def _setup(profile: str, overrides: list[str] | None = None):
    cfg = load_config(profile, overrides=overrides)
    eng = Engine(Registry.discover("stages"), Store(os.environ.get("LUCID_STORE", "artifacts")), cfg)
    return cfg, load_training_tasks(eng.artifact("tasks").path, 1), eng.artifact("motion").path


def _env(cfg, tasks, seed=0, rsi=None, rsi_fraction=0.0) -> LlcEnv:
    ec = EnvConfig.from_config(cfg["sim"], num_envs=ENVS, threads=1, latent_dim=int(cfg["llc"]["latent"]["dim"]),
                               seed=seed, rsi_fraction=rsi_fraction, reward_weights={"walk": 1.0})
    return LlcEnv(ec, tasks, rsi_sampler=rsi)


def stand(cfg, tasks, motion_dir) -> None:
    torch.manual_seed(0)
    steps = int(cfg["sim"]["episode_steps"])
    for std in (0.0, 0.01, 0.025, 0.055):
        env = _env(cfg, tasks)
        hold = default_pose_action(cfg["sim"]).repeat(ENVS, 1)
        fell_at, alive = np.full(ENVS, float(steps)), np.ones(ENVS, bool)
        for t in range(steps):
            _, _, done, extras = env.step(hold + std * torch.randn_like(hold))
            fell = extras["terminated"].numpy() & alive
            fell_at[fell] = t + 1
            alive &= ~done.numpy().astype(bool)
        print(f"action std {std}: stands {fell_at.mean() / 30:.1f} s on average of {steps / 30:.0f} s, "
              f"{np.mean(fell_at == steps) * 100:.0f}% the whole episode")


def resets(cfg, tasks, motion_dir) -> None:
    _, rsi = motion_sources(motion_dir, ["fetch"], 0, history=int(cfg["sim"]["amp_history"]))

    def any_size(n, rng, box_size=None):
        return rsi(n, rng, None)

    for name, sampler in (("nearest the task box", rsi), ("any clip size", any_size)):
        speeds = []
        for seed in range(4):
            env = _env(cfg, tasks, seed=seed, rsi=sampler, rsi_fraction=1.0)
            env.step(default_pose_action().repeat(ENVS, 1))
            adr = env.layout.box_qvel_adr[0]
            speeds.append(np.linalg.norm(env._qvel[:, adr:adr + 3], axis=1))
        v = np.concatenate(speeds)
        print(f"fetch resets, clips {name}: box speed after one control step median {np.median(v):.2f} m/s, "
              f"above 1 m/s in {np.mean(v > 1) * 100:.0f}% of {len(v)}")


def amp(cfg, tasks, motion_dir) -> None:
    from lucid_cli.motion.amp_features import AMP_FEATURE_DIM, AMP_LAYOUT

    demo, _ = motion_sources(motion_dir, ["locomotion"], 0, history=int(cfg["sim"]["amp_history"]))
    windows = demo(20000)[:, :AMP_FEATURE_DIM].numpy()
    names = [f"{n}[{j}]" for n, (_, w) in AMP_LAYOUT.items() for j in range(w)]
    flat = [names[i] for i in np.flatnonzero(windows.std(axis=0) < 1e-4)]
    print(f"{len(flat)} of {AMP_FEATURE_DIM} AMP features have no variance over 20000 demo windows: {', '.join(flat)}")


def curve(path: str, window: int) -> None:
    """Means over windows of `window` samples of a checkpoint's per-iteration history (Markdown)."""
    history = torch.load(path, weights_only=False, map_location="cpu")["infos"]["history"]
    # the skills this run has segments of (the carry stage: locomotion and fetch)
    skills = [k for k in history[-1]["skill_segments"] if any(r["skill_segments"][k] for r in history)]
    print("| samples | task r/step | style r/step | disc acc demo/policy | fall rate | episode return | " + " | ".join(skills) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(skills))
    for lo in range(0, history[-1]["samples"], window):
        rows = [r for r in history if lo < r["samples"] <= lo + window]

        def mean(get):
            vals = [v for v in map(get, rows) if v is not None]
            return sum(vals) / len(vals) if vals else float("nan")

        def success(skill):  # segment-weighted, as the stage metrics
            segs = sum(r["skill_segments"][skill] for r in rows)
            wins = sum((r["skill_success"][skill] or 0.0) * r["skill_segments"][skill] for r in rows)
            return wins / segs if segs else float("nan")

        print(f"| {rows[-1]['samples'] / 1e6:.1f}M | {mean(lambda r: r['task_reward']):.3f} | "
              f"{mean(lambda r: r['style_reward']):.2f} | {mean(lambda r: r['disc_acc_demo']):.2f} / "
              f"{mean(lambda r: r['disc_acc_policy']):.2f} | {mean(lambda r: r['fall_rate']):.2f} | "
              f"{mean(lambda r: r['episode_return']):.1f} | " + " | ".join(f"{success(k):.2f}" for k in skills) + " |")


def falls(cfg, tasks, path: str) -> None:
    """The oracle driving a checkpoint on the ID split for one 20 s episode per task (the stage
    evaluation's setting): where each fall happens, as counts per bin."""
    from collections import Counter

    from lucid_cli.llc.latent import SKILLS
    from lucid_cli.llc.skill_env import SkillEnv, skill_inputs
    from lucid_cli.llc.skill_eval import frozen_actor

    llc = cfg["llc"]
    ec = EnvConfig.from_config(cfg["sim"], num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                               reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed", rsi_fraction=0.0)
    env = LlcEnv(ec, tasks)
    actor, tracked = frozen_actor(Path(path), cfg, "llc_carry", env), SkillEnv(env, llc["latent"], seed=0)
    obs, rows = tracked.get_observations(), []
    for _ in range(int(cfg["sim"]["episode_steps"])):
        st, S = skill_inputs(env), env.state()
        dist = (st["root_pos"][:, :2] - st["object_pos"][:, :2]).norm(dim=-1).numpy()
        to = S["waypoint"] - st["root_pos"][:, :2].numpy()
        fwd = S["body_quat"][:, 0]  # pelvis wxyz: its heading
        yaw = np.arctan2(2 * (fwd[:, 0] * fwd[:, 3] + fwd[:, 1] * fwd[:, 2]), 1 - 2 * (fwd[:, 2] ** 2 + fwd[:, 3] ** 2))
        err = np.degrees(np.abs((np.arctan2(to[:, 1], to[:, 0]) - yaw + np.pi) % (2 * np.pi) - np.pi))
        skill, t = tracked.skill.numpy().copy(), env.episode_length_buf.numpy().copy()
        phase = _pickup_phase(env)
        obs, _, _, extras = tracked.step(actor.act(obs["policy"], obs["latent"]))
        rows += [(SKILLS[skill[i]], t[i] / 30.0, dist[i], err[i], phase[i]) for i in np.flatnonzero(extras["terminated"].numpy())]
    print(f"{len(rows)} falls in {len(tasks)} episodes of {cfg['sim']['episode_steps'] / 30:.0f} s")
    for name, key, width in (("skill", 0, None), ("time s", 1, 2.0), ("distance to the box m", 2, 1.0),
                             ("heading error to the waypoint deg", 3, 45.0), ("pickup prior", 4, None)):
        bins = Counter(r[key] if width is None else int(r[key] // width * width) for r in rows)
        label = (lambda k: k) if width is None else (lambda k: f"{k}-{k + int(width)}")
        print(f"  by {name}: " + ", ".join(f"{label(k)}: {v}" for k, v in sorted(bins.items())))


def _pickup_phase(env) -> list[str]:
    """Each env's place in the pickup prior (sim/pickup.py): off, idle, crouch (the reference's
    frames before its hands reach the faces), lift, carry or set-down."""
    from lucid_cli.sim import pickup as PK

    p = env.pickup
    if p is None:
        return ["off"] * env.num_envs
    last, contact = p.table.frames - 1, p.table.contact[p.ref]
    return ["idle" if f == PK.IDLE else "set-down" if d < 0 else "carry" if f >= last else "crouch" if f < c else "lift"
            for f, d, c in zip(p.frame, p.direction, contact)]


def reach(cfg, tasks, path: str) -> None:
    """The oracle driving a checkpoint on the ID split (one 20 s episode per task): the closest
    root-object approach, and in the fetch steps the hands' distance to the box surface and
    their height beside the box centre's (percentiles over episodes)."""
    from lucid_cli.llc.skill_env import SkillEnv, skill_inputs
    from lucid_cli.llc.skill_eval import frozen_actor
    from lucid_cli.sim import grip as GR
    from lucid_cli.sim import humanoid as H

    llc = cfg["llc"]
    ec = EnvConfig.from_config(cfg["sim"], num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                               reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed", rsi_fraction=0.0)
    env = LlcEnv(ec, tasks)
    actor, tracked = frozen_actor(Path(path), cfg, "llc_carry", env), SkillEnv(env, llc["latent"], seed=0)
    n, obs = env.num_envs, tracked.get_observations()
    closest, hand_gap, heights = np.full(n, np.inf), np.full(n, np.inf), []
    for _ in range(int(cfg["sim"]["episode_steps"])):
        st, S = skill_inputs(env), env.state()
        closest = np.minimum(closest, (st["root_pos"][:, :2] - st["object_pos"][:, :2]).norm(dim=-1).numpy())
        fetch = tracked.skill.numpy() == 1
        if fetch.any():
            i = np.arange(n)
            hands = S["body_pos"][:, list(H.HAND_IDX)]
            box_mat = np.stack([np.asarray(K.quat_to_mat(q)) for q in S["box_quat"][i, S["active"]]])
            _, dist = GR.surface_distance(hands, S["box_pos"][i, S["active"]], box_mat, 0.5 * S["box_size"][i, S["active"]])
            hand_gap[fetch] = np.minimum(hand_gap[fetch], dist[fetch].max(axis=1))  # the farther hand: both must touch
            heights.append(np.stack([hands[fetch, :, 2].mean(axis=1), S["box_pos"][i, S["active"]][fetch, 2]], 1))
        obs, _, _, _ = tracked.step(actor.act(obs["policy"], obs["latent"]))
    pct = lambda x: " / ".join(f"{v:.2f}" for v in np.percentile(x, [10, 50, 90]))  # noqa: E731
    print(f"{len(tasks)} episodes of {cfg['sim']['episode_steps'] / 30:.0f} s; percentiles 10 / 50 / 90")
    print(f"  closest root-object xy (m): {pct(closest)}; within 0.5 m: {np.mean(closest < 0.5):.0%}")
    seen = np.isfinite(hand_gap)
    if seen.any():
        h = np.concatenate(heights)
        print(f"  {seen.sum()} episodes fetch; closest both-hands gap to the box surface (m): {pct(hand_gap[seen])}; "
              f"within the grip's reach {cfg['sim']['grip']['reach']} m: {np.mean(hand_gap[seen] < cfg['sim']['grip']['reach']):.0%}")
        print(f"  while fetching: hands' mean height {h[:, 0].mean():.2f} m, box centre {h[:, 1].mean():.2f} m")


def start(cfg, tasks, path: str) -> None:
    """The oracle driving a checkpoint on the ID split (first 20 s episode per task), with the
    pickup prior on: in the fetch steps with no pick-up under way, how often each condition for
    starting one holds (sim/pickup.py in_front: the box ahead by less than the stance + margin,
    less than `lateral` to the side; the stride blended out), and where the box lies the first
    time the humanoid stands still at it."""
    from lucid_cli.llc.skill_env import SkillEnv
    from lucid_cli.llc.skill_eval import frozen_actor

    llc = cfg["llc"]
    sim = {**cfg["sim"], "pickup": {**cfg["sim"]["pickup"], "enabled": True}}
    ec = EnvConfig.from_config(sim, num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                               reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed", rsi_fraction=0.0)
    env = LlcEnv(ec, tasks)
    actor, tracked = frozen_actor(Path(path), cfg, "llc_carry", env), SkillEnv(env, llc["latent"], seed=0)
    n, obs, pk = env.num_envs, tracked.get_observations(), env.pickup
    over, counts, started = np.zeros(n, bool), dict.fromkeys(("fetch", "ahead", "side", "still", "all"), 0), np.zeros(n, bool)
    first_still = np.full((n, 2), np.nan)
    for _ in range(int(cfg["sim"]["episode_steps"])):
        view = env._box_view(env._S, np.arange(n))
        fetch = (tracked.skill.numpy() == 1) & ~over & ~pk.under_way & ~pk.carrying
        ahead = (view.ahead[:, 0] > 0) & (view.ahead[:, 0] < pk.table.stance[pk.ref] + pk.params.margin)
        side, still = np.abs(view.ahead[:, 1]) < pk.params.lateral, env._gait_w <= 0
        for key, ok in (("fetch", fetch), ("ahead", fetch & ahead), ("side", fetch & side), ("still", fetch & still),
                        ("all", fetch & ahead & side & still)):
            counts[key] += int(ok.sum())
        new = fetch & still & np.isnan(first_still[:, 0])
        first_still[new] = view.ahead[new]
        started |= pk.under_way & ~over
        obs, _, dones, _ = tracked.step(actor.act(obs["policy"], obs["latent"]))
        over |= dones.numpy().astype(bool)
    f = max(counts["fetch"], 1)
    print(f"{len(tasks)} episodes; {counts['fetch']} fetch steps with no pick-up under way: the box ahead within the stance "
          f"+ margin {counts['ahead'] / f:.0%}, within {pk.params.lateral} m to the side {counts['side'] / f:.0%}, "
          f"the stride blended out {counts['still'] / f:.0%}, all three {counts['all']} steps (a pick-up starts on the first)")
    seen = ~np.isnan(first_still[:, 0])
    pct = lambda x: " / ".join(f"{v:.2f}" for v in np.percentile(x, [10, 50, 90]))  # noqa: E731
    if seen.any():
        bearing = np.degrees(np.abs(np.arctan2(first_still[seen, 1], first_still[seen, 0])))
        print(f"  first standing still at the box ({seen.sum()} episodes; percentiles 10 / 50 / 90): ahead {pct(first_still[seen, 0])} m, "
              f"to the left {pct(first_still[seen, 1])} m, bearing {pct(bearing)} deg")
    print(f"  episodes with a pick-up started: {started.sum()} of {n}")


def _clip_sampler(lib, clips: np.ndarray, frame_of, history: int, chosen: dict | None = None, at_goal: bool = False):
    """An env rsi_sampler: for each reset row one of `clips` (the nearest the task box's side
    between the hands) at frame `frame_of(clip)`, in the env's sampler format; `chosen` gets the
    clips and frames of the last call. `at_goal`: placed where the clip's box ends on the task's
    goal (the training resets' set-down anchor) instead of on the task's box."""
    sides = np.array([float(np.max(lib.clips[i].box_size)) for i in clips])

    def rsi(n, rng, box_size=None):
        clip = np.array([rng.choice(clips[np.abs(sides - s) <= np.abs(sides - s).min() + 1e-9]) for s in box_size])
        frame = np.array([frame_of(c) for c in clip])
        if chosen is not None:
            chosen["clip"], chosen["frame"] = clip, frame
        st = lib.states_at(clip, frame, history)
        rot = K.quat_to_mat(st.box_quat)
        out = {"qpos": st.qpos, "qvel": st.qvel, "amp_history": st.amp_history[:, :-1][:, ::-1],
               "box_pos": st.box_pos, "box_quat": st.box_quat, "box_linvel": st.box_vel[:, :3],
               "box_angvel": np.einsum("nij,nj->ni", rot, st.box_vel[:, 3:])}
        if at_goal:
            out["box_end"] = np.stack([lib.clips[c].box_pos[-1] for c in clip])
        return out

    return rsi


def lift(cfg, tasks, motion_dir, path: str | None) -> None:
    """Every ID task's box, the humanoid reset to a fetch clip's frame (the clip nearest the box's
    side) some time before first contact; then 5 s of one controller per row: the share of
    episodes whose box is held by the grip and over the lift threshold for 0.5 s without a break,
    ever gripped, and fallen (first episode), and of the falls those forward (head ahead of the feet
    along the starting heading)."""
    from lucid_cli.llc.skill_env import SkillEnv
    from lucid_cli.llc.skill_eval import frozen_actor
    from lucid_cli.motion.library import MotionLibrary
    from lucid_cli.sim import humanoid as H

    lib = MotionLibrary.load(motion_dir)
    fetch = np.array([i for i, c in enumerate(lib.clips) if c.skill == "fetch"])
    contact = {i: int(np.argmax(lib.clips[i].held)) for i in fetch}
    llc, history = cfg["llc"], int(cfg["sim"]["amp_history"])
    # a checkpoint that observes the prior's phase (sim.pickup.observe) has no input layout with the prior off
    off = [] if cfg["sim"]["pickup"]["observe"] else [f"{Path(path).name}, prior off"] if path else []
    controllers = ["clip targets", "zero action, pickup prior"] + off + ([f"{Path(path).name}, prior on"] if path else [])
    print(f"{len(tasks)} episodes of 5 s per row; held up 0.5 s / gripped / fell (of the falls, how many forward: head ahead of the feet)")
    for before in (0.0, 0.8, 1.8):
        chosen = {}
        rsi = _clip_sampler(lib, fetch, lambda c: max(contact[c] - int(round(before * lib.fps)), 0), history, chosen)

        cells = []
        for name in controllers:
            sim = {**cfg["sim"], "pickup": {**cfg["sim"]["pickup"], "enabled": name.endswith("prior") or name.endswith("on")}}
            ec = EnvConfig.from_config(sim, num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                                       reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed", rsi_fraction=1.0)
            env = LlcEnv(ec, tasks, rsi_sampler=rsi)
            clip0, frame0 = chosen["clip"].copy(), chosen["frame"].copy()
            policy = None
            if path and "prior" in name and not name.startswith("zero"):
                policy = SkillEnv(env, llc["latent"], seed=0)
                actor, obs = frozen_actor(Path(path), cfg, "llc_carry", env), policy.get_observations()
            n = env.num_envs
            first, fell, gripped, run, best = (np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool), np.zeros(n), np.zeros(n))
            S = env.state()
            yaw = K.heading(S["qpos"][:, 3:7])
            facing, forward = np.stack([np.cos(yaw), np.sin(yaw)], axis=1), np.zeros(n, bool)  # the head ahead of the feet when it fell
            for t in range(150):
                body = S["body_pos"]  # the state this step starts from
                ahead = np.einsum("ni,ni->n", body[:, H.HEAD_IDX, :2] - body[:, list(H.FOOT_IDX), :2].mean(axis=1), facing)
                if policy is not None:
                    obs, _, dones, extras = policy.step(actor.act(obs["policy"], obs["latent"]))
                else:
                    a = torch.zeros(n, env.num_actions)
                    if name == "clip targets":  # the residual that makes the PD targets the clip's
                        target = np.stack([lib.clips[c].qpos[min(f + t + 1, lib.clips[c].num_frames - 1), 7:] for c, f in zip(clip0, frame0)])
                        a = torch.as_tensor((target - env._gait.reference(env._phase, env._gait_w)) / env._scale_pd, dtype=torch.float32)
                    _, _, dones, extras = env.step(a)
                d = dones.numpy().astype(bool)
                new = d & extras["terminated"].numpy().astype(bool) & ~first
                fell |= new
                forward |= new & (ahead > 0)
                first |= d
                S, i = env.state(), np.arange(n)
                up = S["box_pos"][i, S["active"], 2] - env.task.obj_start_z > env.cfg.lift_threshold
                run = np.where(~first & up & env._held, run + 1, 0)
                best, gripped = np.maximum(best, run), gripped | (~first & env._held)
            cells.append(f"{name}: {np.mean(best >= 15):.0%} / {gripped.mean():.0%} / {fell.mean():.0%} ({forward.sum()} of {fell.sum()} forward)")
        print(f"  {before:.1f} s before contact: " + "; ".join(cells))


def carry(cfg, tasks, motion_dir, path: str | None, skill: str = "transport") -> None:
    """Every ID task's box, the humanoid reset to the first frame of a transport clip (the clip
    nearest the box's side) with the box in its hands where the task's box stands; then one 20 s
    episode per controller with the pickup prior on and the oracle choosing skills: what happens
    after a fetch succeeds (gripped, dropped, fell, stood where a set-down lands the box on its
    goal, set-down started, placed) and the closest box-goal distance. skill "release" (the
    `setdown` check): from a release clip's first frame placed where its box ends on the task's
    goal, a metre's carry before it: what follows a carry."""
    from lucid_cli.llc.skill_env import SkillEnv
    from lucid_cli.llc.skill_eval import frozen_actor
    from lucid_cli.motion.library import MotionLibrary

    lib = MotionLibrary.load(motion_dir)
    llc, history = cfg["llc"], int(cfg["sim"]["amp_history"])
    rsi = _clip_sampler(lib, np.array([i for i, c in enumerate(lib.clips) if c.skill == skill]), lambda c: 0, history,
                        at_goal=skill in SET_DOWN_SKILLS)  # anchored as the training resets are

    sim = {**cfg["sim"], "pickup": {**cfg["sim"]["pickup"], "enabled": True}}
    steps = int(cfg["sim"]["episode_steps"])
    print(f"{len(tasks)} episodes of {steps / 30:.0f} s from a {skill} clip's first frame, the pickup prior on (first episode)")
    for name in ["zero action"] + ([Path(path).name] if path else []):
        ec = EnvConfig.from_config(sim, num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                                   reward_weights=dict(llc["carry"]["reward_weights"]), task_mode="fixed", rsi_fraction=1.0)
        env = LlcEnv(ec, tasks, rsi_sampler=rsi)
        tracked = SkillEnv(env, llc["latent"], seed=0)
        actor = frozen_actor(Path(path), cfg, "llc_carry", env) if name != "zero action" else None
        n, obs, pk = env.num_envs, tracked.get_observations(), env.pickup
        over, fell = np.zeros(n, bool), np.zeros(n, bool)
        gripped, dropped, at_goal, down, placed = (np.zeros(n, bool) for _ in range(5))
        S0, i = env.state(), np.arange(n)
        start_gap = np.median(np.linalg.norm(S0["box_pos"][i, 0, :2] - env._goal_pos[i, 0, :2], axis=-1))
        closest = np.full(n, np.inf)
        err_sum, err_n = np.zeros(2), np.zeros(2)  # heading error to the waypoint: first second, 10-20 s
        for t in range(steps):
            a = actor.act(obs["policy"], obs["latent"]) if actor is not None else torch.zeros(n, env.num_actions)
            was_held = env._held.copy()
            obs, _, dones, extras = tracked.step(a)
            d = dones.numpy().astype(bool)
            fell |= d & extras["terminated"].numpy().astype(bool) & ~over
            live = ~over & ~d
            S = env.state()
            gripped |= live & env._held
            dropped |= live & was_held & ~env._held & ~env.task.placed[:, 0]
            at_goal |= live & pk.at_goal
            down |= live & (pk.direction < 0) & pk.under_way
            placed |= live & env.task.placed[:, 0]
            gap = np.linalg.norm(S["box_pos"][i, 0, :2] - env._goal_pos[i, 0, :2], axis=-1)
            closest = np.where(live, np.minimum(closest, gap), closest)
            err = np.abs(G.heading_error(S["qpos"][:, :2], K.heading(S["qpos"][:, 3:7]), env._waypoint()))
            for k, on in enumerate((t < 30, t >= steps // 2)):
                if on:
                    err_sum[k], err_n[k] = err_sum[k] + err[live].sum(), err_n[k] + live.sum()
            over |= d
        med = np.median(closest[np.isfinite(closest)]) if np.isfinite(closest).any() else float("nan")
        print(f"  {name}: gripped {gripped.mean():.0%}, dropped {dropped.mean():.0%}, fell {fell.mean():.0%}, "
              f"at the set-down spot {at_goal.mean():.0%}, set-down started {down.mean():.0%}, placed {placed.mean():.0%}; "
              f"box-goal xy median {start_gap:.2f} m at the start, closest {med:.2f} m; heading error to the "
              f"waypoint (mean) {np.degrees(err_sum[0] / max(err_n[0], 1)):.0f} deg in the first second, "
              f"{np.degrees(err_sum[1] / max(err_n[1], 1)):.0f} in the second half")


def _episodes(cfg, tasks, path: str, steps: int, seed: int = 0):
    """The evaluation's env (one per ID task, the oracle driving) and the frozen actor. Seed 0
    starts from each task's own poses; seed k > 0 moves them by evaluate.start_jitter, as the
    evaluate stage's seeds do, so more seeds give more (different) episodes of the same tasks."""
    from lucid_cli.llc.skill_env import SkillEnv
    from lucid_cli.llc.skill_eval import frozen_actor, seed_jitter

    llc = cfg["llc"]
    ec = EnvConfig.from_config(cfg["sim"], num_envs=len(tasks), threads=1, latent_dim=int(llc["latent"]["dim"]),
                               reward_weights=dict(llc["rearrange"]["reward_weights"]), task_mode="fixed",
                               rsi_fraction=0.0, episode_steps=steps, seed=seed, start_jitter=seed_jitter(cfg, seed))
    env = LlcEnv(ec, tasks)
    return env, frozen_actor(Path(path), cfg, "llc_rearrange", env), SkillEnv(env, llc["latent"], seed=0)


def follow(cfg, tasks, path: str, seconds: float) -> None:
    """The evaluation's episodes (the oracle driving, the policy's mean action, each task's start),
    `seconds` long, each env's first episode only: of the first lifts (the box lift_threshold over
    its rest height), how many had the box back down before the end, fell, spent most of the rest
    in the carry posture, brought the box within 0.3 m (xy) of its goal and placed it; and for the
    falls within 3 s of a lift, the pelvis's forward lean (sin of its pitch) then."""
    steps = int(round(seconds * 30))
    env, actor, tracked = _episodes(cfg, tasks, path, steps)
    n, obs, carry_frame = env.num_envs, tracked.get_observations(), env.pickup.table.frames - 1
    i = np.arange(n)
    lift_t, end, fell = np.full(n, -1), np.full(n, steps), np.zeros(n, bool)
    down_after, near, placed = (np.zeros(n, bool) for _ in range(3))
    carry_steps, lean_at = np.zeros(n), np.zeros((steps, n))
    for t in range(steps):
        obs, _, dones, extras = tracked.step(actor.act(obs["policy"], obs["latent"]))
        d = dones.numpy().astype(bool)
        fell |= (end == steps) & d & extras["terminated"].numpy().astype(bool)
        end = np.where((end == steps) & d, t, end)
        live = end == steps  # a reset env's state is its next episode's
        S = env.state()
        up = S["box_pos"][i, 0, 2] - env.task.obj_start_z > cfg["sim"]["lift_threshold"]
        lift_t = np.where(live & up & (lift_t < 0), t, lift_t)
        after = live & (lift_t >= 0)
        down_after |= after & ~up & ~env.task.placed[:, 0]
        carry_steps += after & (env.pickup.frame >= carry_frame)
        near |= live & (np.linalg.norm(S["box_pos"][i, 0, :2] - env._goal_pos[i, 0, :2], axis=-1) < 0.3)
        placed |= live & env.task.placed[:, 0]
        pelvis_up, yaw = env._S["bmat"][:, 0, :, 2], env._S["yaw"]   # the pelvis's z axis, world frame
        lean_at[t] = pelvis_up[:, 0] * np.cos(yaw) + pelvis_up[:, 1] * np.sin(yaw)
    lifted = lift_t >= 0
    carried = lifted & (carry_steps > 0.5 * (end - lift_t))
    print(f"{n} first episodes of {seconds:.0f} s: lifted {lifted.sum()}; of these back down {(down_after & lifted).sum()}, "
          f"fell {(fell & lifted).sum()}, carried {carried.sum()}; box within 0.3 m of its goal {near.sum()}, placed {placed.sum()}")
    quick = np.nonzero(lifted & fell & (end - lift_t < 90))[0]
    for k in quick:
        before = lean_at[max(end[k] - 9, lift_t[k]), k]
        print(f"  env {k}: fell {(end[k] - lift_t[k]) / 30:.1f} s after its lift, forward lean {lean_at[min(lift_t[k] + 9, end[k] - 1), k]:+.2f} "
              f"0.3 s after it, {before:+.2f} 0.3 s before the fall; box {np.round(env._box_size[k, 0], 2).tolist()} m")


def lifts(cfg, tasks, path: str, seconds: float, seeds: int) -> None:
    """The `timeline` episodes, pooled over `seeds`: each first episode's fall after its box first
    rose (lift_threshold), by the pickup prior's phase a step before it, with how many leaned
    sideways or back (the pelvis's z axis over 0.3 to the side of the heading, or behind it) and
    faced more than 45 deg off the waypoint; and the share of first lifts that fell within 1.5 s,
    by box height."""
    from collections import Counter

    steps, falls, quick = int(round(seconds * 30)), [], []  # falls: (phase, sideways, turned, back); quick: (height, fell)
    for seed in range(seeds):
        env, actor, tracked = _episodes(cfg, tasks, path, steps, seed)
        n, obs, i = env.num_envs, tracked.get_observations(), np.arange(env.num_envs)
        end, lift_t = np.full(n, steps), np.full(n, -1)
        for t in range(steps):
            E = env._S  # this step's state, before the action
            up_x, up_y, c, s = E["bmat"][:, 0, 0, 2], E["bmat"][:, 0, 1, 2], np.cos(E["yaw"]), np.sin(E["yaw"])
            tilt, lean = -up_x * s + up_y * c, up_x * c + up_y * s  # the pelvis's z axis: to the left, ahead
            off = np.abs(G.heading_error(E["root_pos"][:, :2], E["yaw"], env._waypoint())) > np.pi / 4
            phase = _pickup_phase(env)
            obs, _, dones, extras = tracked.step(actor.act(obs["policy"], obs["latent"]))
            ended = (end == steps) & dones.numpy().astype(bool)
            fell = ended & extras["terminated"].numpy().astype(bool) & (lift_t >= 0)
            falls += [(phase[k], abs(tilt[k]) > 0.3, off[k], lean[k] < -0.3) for k in np.flatnonzero(fell)]
            quick += [(env._box_size[k, 0, 2], bool(fell[k]) and t - lift_t[k] < 45) for k in np.flatnonzero(ended & (lift_t >= 0))]
            end = np.where(ended, t, end)
            up = env.state()["box_pos"][i, 0, 2] - env.task.obj_start_z > cfg["sim"]["lift_threshold"]
            lift_t = np.where((end == steps) & up & (lift_t < 0), t, lift_t)
        quick += [(env._box_size[k, 0, 2], False) for k in np.flatnonzero((end == steps) & (lift_t >= 0))]
    print(f"{seeds * len(tasks)} first episodes of {seconds:.0f} s, {len(quick)} lifting their box, {len(falls)} of these then fell")
    for ph, c in sorted(Counter(f[0] for f in falls).items(), key=lambda kv: -kv[1]):
        rows = [f for f in falls if f[0] == ph]
        print(f"  in {ph}: {c}, sideways {sum(f[1] for f in rows)}, back {sum(f[3] for f in rows)}, "
              f"facing over 45 deg off the waypoint {sum(f[2] for f in rows)}")
    h, q = np.array([r[0] for r in quick]), np.array([r[1] for r in quick])
    for lo, hi in ((0.0, 0.3), (0.3, 0.4), (0.4, 1.0)):
        band = (h >= lo) & (h < hi)
        print(f"  boxes {lo:.1f}-{min(hi, 0.5):.1f} m tall: {q[band].sum()} of {band.sum()} lifts fell within 1.5 s")


MARKS = ("arrive", "pick", "lift", "2 m", "1 m", "0.5 m", "set-down", "placed")


def _marks(cfg, tasks, path: str, steps: int, seed: int):
    """One seed's first episodes: the time (s, NaN = never) of each of MARKS per env, the end
    step, whether it fell, and the box's start distance to its goal."""
    env, actor, tracked = _episodes(cfg, tasks, path, steps, seed)
    n, obs, pk, i = env.num_envs, tracked.get_observations(), env.pickup, np.arange(env.num_envs)
    at = {m: np.full(n, np.nan) for m in MARKS}
    end, fell, start_gap = np.full(n, steps), np.zeros(n, bool), None
    for t in range(steps):
        obs, _, dones, extras = tracked.step(actor.act(obs["policy"], obs["latent"]))
        d = dones.numpy().astype(bool)
        fell |= (end == steps) & d & extras["terminated"].numpy().astype(bool)
        end = np.where((end == steps) & d, t, end)
        live, S = end == steps, env.state()
        box, goal = S["box_pos"][i, 0], env._goal_pos[i, 0]
        gap = np.linalg.norm(box[:, :2] - goal[:, :2], axis=-1)
        start_gap = gap if start_gap is None else start_gap
        lifted = ~np.isnan(at["lift"])
        carried = live & lifted & env._held
        now = {"arrive": pk.arrived, "pick": pk.frame == 0, "lift": box[:, 2] - env.task.obj_start_z > cfg["sim"]["lift_threshold"],
               "2 m": carried & (gap < 2.0), "1 m": carried & (gap < 1.0), "0.5 m": carried & (gap < 0.5),
               "set-down": carried & (pk.direction < 0) & pk.under_way & (gap < 0.5), "placed": env.task.placed[:, 0]}
        for m in MARKS:
            at[m] = np.where(np.isnan(at[m]) & live & now[m], t / 30, at[m])
    return at, end, fell, start_gap


def timeline(cfg, tasks, path: str, seconds: float, seeds: int = 1, first: int = 0) -> None:
    """The same episodes as `follow`: for each first episode that lifts its box, when (s) it
    arrived in front of the box, the pick-up began, the box rose, the held box came within 2, 1
    and 0.5 m of its goal, a set-down began there and the box was placed; then the median of each
    mark and the carry's pace (metres from the lift to 0.5 m from the goal, over the time taken).
    Where an episode's budget goes (the demo's is 15 s an object). With `seeds` > 1 the jittered
    seeds' episodes are pooled into the summary (the table lists seed 0's): a count over 62
    episodes moves by a few from a small change in the policy, so compare pooled counts."""
    steps = int(round(seconds * 30))
    runs = [_marks(cfg, tasks, path, steps, seed) for seed in range(first, first + seeds)]
    at, end, fell, start_gap = runs[0]
    lifted = ~np.isnan(at["lift"])
    print(f"{len(end)} first episodes of {seconds:.0f} s, {lifted.sum()} lifting their box; box-goal at the start (m), then s:")
    print("env  gap  " + " ".join(f"{m:>8}" for m in MARKS) + "   end")
    for k in np.nonzero(lifted)[0]:
        cells = " ".join("       -" if np.isnan(at[m][k]) else f"{at[m][k]:8.1f}" for m in MARKS)
        print(f"{k:3d} {start_gap[k]:4.1f}  {cells} {end[k] / 30:5.1f}{' fell' if fell[k] else ''}")
    if seeds > 1:
        at = {m: np.concatenate([r[0][m] for r in runs]) for m in MARKS}
        end, fell, start_gap = (np.concatenate([r[i] for r in runs]) for i in (1, 2, 3))
        lifted = ~np.isnan(at["lift"])
        print(f"pooled over seeds {first}-{first + seeds - 1} (seed 0 the tasks' own starts, the others jittered by evaluate.start_jitter): "
              f"{len(end)} first episodes, {lifted.sum()} lifting their box; placed per seed "
              + ", ".join(str(int((~np.isnan(r[0]["placed"])).sum())) for r in runs))
    print("median " + ", ".join(f"{m} {np.nanmedian(at[m]):.1f} s ({(~np.isnan(at[m])).sum()})" for m in MARKS
                                if (~np.isnan(at[m])).any()))
    reached = lifted & ~np.isnan(at["0.5 m"])
    pace = (start_gap - 0.5)[reached] / (at["0.5 m"] - at["lift"])[reached]
    print(f"lifted and fell {(lifted & fell).sum()}; carry pace, lift to 0.5 m from the goal: "
          + (f"median {np.median(pace):.2f} m/s over {reached.sum()} carries" if reached.any() else "no carry got there"))


def balance(limit: float = 0.0) -> None:
    """The pickup prior's reference (motion/procedural.py `pickup_clip`) for each grid box: the
    kinematic centre of mass, the box's mass included once the hands hold it, ahead of the ankles
    along the soles every 0.2 s of the clip (pickup.com_ahead); the soles end 0.134 m ahead of the
    ankles (procedural.SUPPORT_X keeps postures 2 cm inside that). With `limit` > 0, also with the
    ankle lean of `sim.pickup.balance` at that value. A reference that passes over the toes while
    it lifts must be held back by the policy's residual."""
    from lucid_cli.motion import procedural as P
    from lucid_cli.sim import pickup as PK

    every = 6  # frames at 30 Hz
    print(f"com ahead of the ankles (m), every {every / 30:.1f} s of the pick-up; the soles end at {P.SUPPORT_X[1] + 0.02:.3f}")
    for w in PK.GRID:
        for h in PK.GRID:
            clip, mass = P.pickup_clip(30.0, (float(w), float(w), float(h))), P.BOX_DENSITY * w * w * h
            ahead, height = PK.com_ahead(clip, mass)
            rows = [("", ahead)]
            if limit > 0:
                tilt = PK.lean_back(ahead, height, limit)
                rows.append((f" leaning back up to {tilt.max():.3f} rad", PK.com_ahead(clip, mass, tilt)[0]))
            for label, a in rows:
                print(f"  box {w:.1f} x {h:.1f} m, {mass:4.1f} kg{label}: peak {a.max():.2f}: " + " ".join(f"{v:.2f}" for v in a[::every]))


def overlap(cfg, tasks, motion_dir) -> None:
    """The training scene stepped with zero actions in this thread while another thread runs
    forward and backward passes of an actor-sized MLP on a minibatch, each also alone."""
    import threading
    import time

    llc = cfg["llc"]
    hidden = int(llc["policy"]["actor_hidden"][0])
    net = torch.nn.Sequential(torch.nn.Linear(300, hidden), torch.nn.ELU(), torch.nn.Linear(hidden, hidden), torch.nn.ELU(),
                              torch.nn.Linear(hidden, 28))
    x = torch.randn(llc["ppo"]["num_envs"] * llc["ppo"]["num_steps_per_env"] // llc["ppo"]["num_mini_batches"], 300)

    def rate(fn, seconds=6.0, stop=None):
        t0, n = time.perf_counter(), 0
        while (stop is None and time.perf_counter() - t0 < seconds) or (stop is not None and not stop.is_set()):
            fn()
            n += 1
        return n / (time.perf_counter() - t0)

    def update():
        net(x).sum().backward()

    for threads in (2, 1):
        ec = EnvConfig.from_config(cfg["sim"], num_envs=ENVS, threads=threads, latent_dim=int(llc["latent"]["dim"]),
                                   reward_weights={"walk": 1.0})
        env = LlcEnv(ec, tasks)
        a = torch.zeros(ENVS, env.num_actions)
        alone_env, alone_upd = rate(lambda: env.step(a)), rate(update)
        stop, out = threading.Event(), {}
        worker = threading.Thread(target=lambda: out.setdefault("upd", rate(update, stop=stop)))
        worker.start()
        both_env = rate(lambda: env.step(a))
        stop.set()
        worker.join()
        print(f"physics threads {threads}: env steps/s alone {alone_env:.1f}, update passes/s alone {alone_upd:.1f}; "
              f"side by side {both_env:.1f} and {out['upd']:.1f}")


def physics() -> None:
    """Raw physics of the training scene (5 box and 10 furniture slots, 64 worlds), standing."""
    import time

    import mujoco

    from lucid_cli.sim import humanoid as H
    from lucid_cli.sim.backends import make_backend
    from lucid_cli.sim.scene import build_scene

    model, _ = build_scene(5, 10)
    for threads in (1, 2):
        backend = make_backend("cpu", model, ENVS, threads)
        backend.bind("qpos")[:, :H.NQ] = H.default_qpos()
        backend.bind("ctrl")[:, :H.NUM_HINGES] = H.default_qpos()[7:]
        backend.forward(np.arange(ENVS))
        t0 = time.perf_counter()
        for _ in range(100):
            backend.step(4)
        print(f"mujoco {mujoco.__version__}, {threads} thread(s): {100 * ENVS / (time.perf_counter() - t0):.0f} control steps/s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("check", choices=["stand", "resets", "amp", "curve", "physics", "falls", "reach", "start", "lift", "carry", "setdown",
                                     "follow", "timeline", "lifts", "overlap", "balance"])
    ap.add_argument("file", nargs="?", help="curve, falls, reach, start, lift, carry, setdown, follow, timeline, lifts: a stage checkpoint (pretrained/*.pt, a policy.pt or a resume point)")
    ap.add_argument("--profile", default="cpu")
    ap.add_argument("--set", action="append", dest="overrides", metavar="KEY=VALUE",
                    help="config override, as lucid's --set (e.g. sim.pickup.observe=true for a checkpoint trained with it)")
    ap.add_argument("--window", type=int, default=1_000_000, help="curve: samples per row")
    ap.add_argument("--png", help="curve: also draw the stage's learning-curve figure to this file")
    ap.add_argument("--limit", type=float, default=0.0, help="balance: also with sim.pickup.balance at this value (m)")
    ap.add_argument("--seconds", type=float, default=30.0, help="follow, timeline: episode length (30 s: the demo's for two objects)")
    ap.add_argument("--seeds", type=int, default=1, help="timeline, lifts: seeds pooled (seed 0 the tasks' own starts, the others jittered)")
    ap.add_argument("--first-seed", type=int, default=0, help="timeline: the first of the seeds (a fresh draw of episodes: 10 after --seeds 10)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.check == "curve":
        if not args.file:
            ap.error("curve needs a checkpoint file")
        curve(args.file, args.window)
        if args.png:
            from lucid_cli.llc.train import plot_learning_curve

            history = torch.load(args.file, weights_only=False, map_location="cpu")["infos"]["history"]
            plot_learning_curve(history, Path(args.png), title=f"{Path(args.file).name}: {history[-1]['samples']:,} samples")
        return
    if args.check == "physics":
        physics()
        return
    if args.check == "balance":
        balance(args.limit)
        return
    if args.check in ("lift", "carry", "setdown"):
        check = {"lift": lift, "carry": carry, "setdown": lambda *a: carry(*a, skill="release")}[args.check]
        check(*_setup(args.profile, args.overrides), args.file)
        return
    if args.check in ("falls", "reach", "start", "follow", "timeline", "lifts"):
        if not args.file:
            ap.error(f"{args.check} needs a checkpoint file")
        cfg, tasks, _ = _setup(args.profile, args.overrides)
        over = {"follow": lambda *a: follow(*a, args.seconds), "timeline": lambda *a: timeline(*a, args.seconds, args.seeds, args.first_seed),
                "lifts": lambda *a: lifts(*a, args.seconds, args.seeds)}
        {"falls": falls, "reach": reach, "start": start, **over}[args.check](cfg, tasks, args.file)
        return
    {"stand": stand, "resets": resets, "amp": amp, "overlap": overlap}[args.check](*_setup(args.profile, args.overrides))


if __name__ == "__main__":
    main()
