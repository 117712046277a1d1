"""Build the report folder from artifacts only (it never trains or simulates).

Inputs
------
`build_report(inputs, out_dir)` takes

    {"profile": "demo",
     "artifacts": {ROLE: {"stage": "evaluate", "key": "<sha256>", "path": "<dir>" | None,
                          "ablations": ["mf_sparse"], "command": "lucid ablate wm --profile demo"}},
     "frames": {ROOM: [["<png>", SKILL_INDEX], ...]},   # optional; default: evaluate's frames.json
     "filmstrip_frames": 6}                              # optional; frames per filmstrip

ROLE is one of ROLES below. A role whose path is None (or whose file is absent) is listed as
missing with its `command`; everything else is still written.

Files read from the artifacts
-----------------------------
evaluate/<key>/results.json (written by lucid_cli/evaluation/runner.py)::

    {"format": 1, "threshold_m": 0.2, "seeds": [0, 1, 2], "seconds_per_object": 15.0,
     "hlc_algo": "wm" | "mf", "latent_kind": "structured" | "unstructured",
     "methods": {METHOD: {"handoff_reset": bool,
                          SPLIT: {"n_tasks": int, "n_objects": int, "episodes": int,
                                  "SR1".."SR5": {"mean": %, "std": % | null, "per_seed": [%]} | null,
                                  "APE": {...m}, "Time": {...s}}}}}

  METHOD in lucid (the trained HLC of this config; `hlc_algo` says which), mf, fsm, oracle;
  SPLIT in id, ood, ext. SR_k beyond a split's n_objects is null. std is the sample std over
  seeds (null with one seed).

evaluate/<key>/episodes.jsonl: one JSON object a line, {"method", "split", "task", "seed",
  "n_objects", "final_error": [m], "placement_time": [s | null], "skills": [[t_s, skill]],
  "duration_s"}. Read only for the episode count in the provenance.

evaluate/<key>/probe.json (Fig. 6; lucid_cli/evaluation/probe.py)::

    {"interface": "structured", "commands": [name], "labels": [int], "tsne": [[x, y]],
     "balanced_accuracy": float, "fold_scores": [float], "chance": float,
     "lift_fraction": {name: float}, "n_states": int}

evaluate/<key>/frames.json (Fig. 2, only where offscreen rendering worked)::

    {"frames": {ROOM: [["frames/<task>/<k>.png", skill, t_s], ...]}}

llc_chain/<key>/eval.json (the frozen LLC under every measured row; lucid_cli/llc/skill_eval.py)::

    {"episodes": int, "horizon_s": float, "first_fell": share, "sr": {"1": share, ...},
     "per_attempt": {"locomotion" | "fetch" | "carry": {"attempts", "succeeded", "fell", "share"}}}

wm_pretrain/<key>/wm_eval.json (Fig. 5; eval.json in lucid_cli/wm/eval.py's form is read too)::

    {"one_step": {"dims": [name], "rmse": [float], "se": [float], "persistence": [float]},
     "open_loop": {"horizons": [1..H], "rmse": [float], "persistence": [float]},
     "rollout": {"dims": [name], "sim": [[float] * D] * (T + 1), "one_step": ..., "imagined": ...}}

Outputs (in out_dir)
--------------------
README.md (every table, the frozen LLC's skills, figure links, missing inputs, provenance), table1|table2|table3 .md and
.tex, fig3_extension.png, fig4_wm_rmse.png, fig5_wm_rollout.png, fig5_wm_horizon.png,
fig6_latent.png, fig2_filmstrip_<room>.png (only with frames), provenance.json. No timestamps or
absolute paths go into any of them: the same inputs give byte-identical files.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from rich.console import Console

from lucid_cli.report import figures, paper
from lucid_cli.report.tables import MEASURED, PAPER, Row, Table, to_latex, to_markdown, to_rich

WM_VARIANTS = ("mf_sparse", "mf_dense", "wm_sparse", "wm_dense", "mf_sparse_budget")
LATENT_VARIANTS = ("structured", "unstructured")
ROLES = ("evaluate", "wm_pretrain", "llc_chain") + tuple(f"wm/{v}" for v in WM_VARIANTS) + tuple(f"latent/{v}" for v in LATENT_VARIANTS)
METHOD_ORDER = ("lucid", "mf", "fsm", "oracle")
METHOD_LABELS = {"mf": "MF-HLC (ours)", "fsm": "TokenHSI-style FSM (ours)", "oracle": "Oracle ψ + LLC (ours)"}
# Compact-state dimensions the paper's Fig. 5 calls task-critical, matched by name fragment.
TASK_CRITICAL = ("goal", "lift", "hand", "progress")


# Every file build_report writes; only these are cleared from out_dir before a new report.
OUTPUT_PATTERNS = ("table[0-9]*.md", "table[0-9]*.tex", "fig[0-9]*.png", "extra_*.png", "filmstrip_*.png", "README.md", "provenance.json")


def default_command(role: str, profile: str) -> str:
    """The command that makes a role's artifact (the CLI builds ablation variants by overlay)."""
    if role.startswith("wm/"):
        return f"lucid ablate wm --profile {profile}"
    if role.startswith("latent/"):
        return f"lucid ablate latent --profile {profile}"
    return f"lucid run --stage {role} --profile {profile}"


class _Collector:
    """Reads artifact files and remembers what it could not find and where numbers came from."""

    def __init__(self, inputs: dict):
        self.profile = inputs.get("profile", "")
        self.refs: dict[str, dict] = inputs.get("artifacts", {})
        self.missing: dict[str, dict] = {}
        self.provenance: list[dict] = []
        self.notes: list[str] = []

    def json(self, role: str, filename: str, needed_for: str, record: bool = True):
        ref = self.refs.get(role)
        path = Path(ref["path"]) / filename if ref and ref.get("path") else None
        if path is None or not path.is_file():
            if not record:
                return None
            entry = self.missing.setdefault(role, {
                "role": role,
                "stage": (ref or {}).get("stage") or ("wm_pretrain" if role == "wm_pretrain" else "evaluate"),
                "command": (ref or {}).get("command") or default_command(role, self.profile),
                "files": [], "needed_for": [],
            })
            if filename not in entry["files"]:
                entry["files"].append(filename)
            entry["needed_for"].append(needed_for)
            return None
        return json.loads(path.read_text())

    def cite(self, item: str, role: str, field: str) -> None:
        ref = self.refs[role]
        self.provenance.append({
            "item": item, "profile": self.profile, "ablations": list(ref.get("ablations", [])),
            "stage": ref["stage"], "key": ref["key"], "field": field,
        })


def _cell(block: dict | None, metric: str):
    if not block or block.get(metric) is None:
        return None
    v = block[metric]
    return (v.get("mean"), v.get("std"))


def _measured_cells(method_block: dict | None, splits, metrics) -> dict:
    return {f"{s}.{m}": _cell((method_block or {}).get(s), m) for s in splits for m in metrics}


def _paper_cells(values: dict, splits, metrics) -> dict:
    return {f"{s}.{m}": values[s].get(m) for s in splits for m in metrics}


def _hlc_label(results: dict) -> str:
    return "LUCID (ours)" if results.get("hlc_algo", "wm") == "wm" else "MF-HLC (ours)"


def table1(c: _Collector) -> Table:
    splits, metrics = ["id", "ood"], ["SR1", "SR2", "APE", "Time"]
    t = Table("table1", "Table 1", "Comparison on the ID and OOD splits (mean ± sample std over evaluation seeds). "
              "The paper's baselines reset the humanoid at each handoff (as do our rows marked 'handoff reset'), so their Time is not comparable.",
              splits, metrics)
    for name, values in paper.TABLE1.items():
        t.rows.append(Row(name, PAPER, _paper_cells(values, splits, metrics), note=paper.NOT_REPRODUCED.get(name, "")))
    results = c.json("evaluate", "results.json", "Table 1, Fig. 3")
    if results is None:
        t.rows.append(Row("LUCID (ours)", MEASURED, _measured_cells(None, splits, metrics), note="missing"))
        return t
    methods = results.get("methods", {})
    order = [m for m in METHOD_ORDER if m in methods] + sorted(m for m in methods if m not in METHOD_ORDER)
    for m in order:
        label = _hlc_label(results) if m == "lucid" else METHOD_LABELS.get(m, m)
        note = "handoff reset" if methods[m].get("handoff_reset") else ""
        t.rows.append(Row(label, MEASURED, _measured_cells(methods[m], splits, metrics), note=note))
        c.cite(f"Table 1 · {label}", "evaluate", f"results.json methods.{m}.{{id,ood}}.{{SR1,SR2,APE,Time}}")
    return t


def _ablation_table(c: _Collector, name: str, title: str, caption: str, variants, labels, paper_values, prefix: str) -> Table:
    splits, metrics = ["id", "ood"], ["SR1", "SR2"]
    t = Table(name, title, caption, splits, metrics)
    for v in variants:
        if v in paper_values:  # our extra variants have no paper row
            t.rows.append(Row(labels[v], PAPER, _paper_cells(paper_values[v], splits, metrics)))
        role = f"{prefix}/{v}"
        results = c.json(role, "results.json", title)
        if results is None:
            t.rows.append(Row(labels[v], MEASURED, _measured_cells(None, splits, metrics), note="missing"))
            continue
        real = results.get("real_transitions")
        t.rows.append(Row(labels[v], MEASURED, _measured_cells(results["methods"].get("lucid"), splits, metrics),
                          note="" if real is None else f"{real} real transitions"))
        c.cite(f"{title} · {labels[v]}", role, "results.json methods.lucid.{id,ood}.{SR1,SR2}")
    return t


def table2(c: _Collector) -> Table:
    return _ablation_table(c, "table2", "Table 2", "World-model ablation under sparse and dense rewards.",
                           WM_VARIANTS, paper.TABLE2_LABELS, paper.TABLE2, "wm")


def table3(c: _Collector) -> Table:
    return _ablation_table(c, "table3", "Table 3", "Latent-interface ablation: each HLC trained and evaluated on its own frozen LLC.",
                           LATENT_VARIANTS, paper.TABLE3_LABELS, paper.TABLE3, "latent")


def budget_figure(c: _Collector, out: Path) -> Path | None:
    """Table 2's HLCs, success of their real training episodes against real transitions, from
    each variant's results.json `hlc_curve` (copied there by evaluate from hlc_train)."""
    curves = {}
    for v in WM_VARIANTS:
        results = c.json(f"wm/{v}", "results.json", "HLC budget figure", record=False)
        curve = (results or {}).get("hlc_curve") or {}
        if curve.get("real_transitions"):
            curves[paper.TABLE2_LABELS[v]] = (curve["real_transitions"], curve["success"])
    return figures.hlc_budget(curves, out / "extra_hlc_budget.png") if curves else None


def fig3(c: _Collector, out: Path) -> Path | None:
    results = c.json("evaluate", "results.json", "Fig. 3")
    if results is None:
        return None
    curves = {}
    for m in [m for m in METHOD_ORDER if m in results["methods"]]:
        ext = results["methods"][m].get("ext")
        if not ext:
            continue
        label = _hlc_label(results) if m == "lucid" else METHOD_LABELS.get(m, m)
        curves[label] = {k: _cell(ext, f"SR{k}") for k in range(1, 6)}
        c.cite(f"Fig. 3 · {label}", "evaluate", f"results.json methods.{m}.ext.SR1..SR5")
    if not curves:
        return None
    return figures.fig3_extension(curves, paper.FIG3_TEXT_POINTS, out / "fig3_extension.png")


def _task_critical(dims: list[str]) -> list[int]:
    idx = [i for i, d in enumerate(dims) if any(f in d for f in TASK_CRITICAL)]
    return idx or list(range(min(len(dims), 8)))


WM_FILES = ("wm_eval.json", "eval.json", "metrics.json", "manifest.json")


def normalize_wm_eval(wm: dict) -> dict:
    """Accept wm_pretrain's evaluation either in the format documented above or as
    lucid_cli/wm/eval.py writes it ({"one_step": {"rmse_per_dim", "persistence_rmse_per_dim",
    "se_per_dim"?}, "open_loop": {"horizon", "rmse", "persistence_rmse"}, "example": {"real",
    "one_step", "open_loop"}}, dimension names under "dims" or sim/macro_state.CONT_NAMES)."""
    if "one_step" not in wm and "metrics" in wm:  # a manifest: the evaluation lives in its metrics
        wm = wm["metrics"]
    out: dict = {}
    one = wm.get("one_step") or {}
    rmse = one.get("rmse_per_dim", one.get("rmse"))  # eval.py's "rmse" is the scalar over all dims
    if isinstance(rmse, list):
        dims = one.get("dims") or wm.get("dims") or _default_dims(len(rmse))
        se = one.get("se", one.get("se_per_dim"))
        out["one_step"] = {"dims": dims, "rmse": rmse, "se": se or [0.0] * len(rmse), "has_se": se is not None,
                           "persistence": one.get("persistence", one.get("persistence_rmse_per_dim"))}
    ol = wm.get("open_loop") or {}
    if ol.get("rmse"):
        out["open_loop"] = {"horizons": ol.get("horizons", ol.get("horizon")), "rmse": ol["rmse"],
                            "persistence": ol.get("persistence", ol.get("persistence_rmse"))}
    roll = wm.get("rollout")
    ex = wm.get("example") or wm.get("open_loop_example")
    if roll:
        out["rollout"] = roll
    elif ex and ex.get("real"):
        real = ex["real"]
        out["rollout"] = {"dims": wm.get("dims") or _default_dims(len(real[0])), "sim": real,
                          "one_step": [real[0]] + list(ex["one_step"]), "imagined": [real[0]] + list(ex["open_loop"])}
    return out


def _default_dims(n: int) -> list[str]:
    from lucid_cli.sim.macro_state import CONT_NAMES

    return list(CONT_NAMES) if n == len(CONT_NAMES) else [f"s_c[{i}]" for i in range(n)]


def wm_figures(c: _Collector, out: Path) -> list[tuple[str, Path]]:
    """Fig. 4 (one-step RMSE per task-critical dimension) and Fig. 5 (multi-step predictions)."""
    wm = None
    for name in WM_FILES:
        raw = c.json("wm_pretrain", name, "Figs. 4-5", record=False)
        if raw is not None:
            wm = normalize_wm_eval(raw)
            if wm:
                break
    final = c.json("evaluate", "wm_rmse.json", "Fig. 4", record=False)
    if not wm:
        c.json("wm_pretrain", WM_FILES[0], "Fig. 5")  # records it as missing
        wm = {}
    written = []
    one = wm.get("one_step")
    if final and final.get("rmse"):  # the paper's statistic: the final WM on evaluation rollouts, SE across envs
        idx = _task_critical(final["dims"])
        written.append(("Fig. 4: one-step RMSE of the final world model on evaluation rollouts (per-env mean, SE across envs)",
                        figures.fig4_rmse([final["dims"][i] for i in idx], [final["rmse"][i] for i in idx],
                                          [final["se"][i] for i in idx], None, out / "fig4_wm_rmse.png")))
        c.cite("Fig. 4 · one-step RMSE", "evaluate", "wm_rmse.json")
        one = None
    elif one:
        c.notes.append("Fig. 4 is the pretrained world model on held-out prefill transitions: the evaluate artifact has "
                       "no wm_rmse.json (an MF HLC, or an artifact from before it was written)")
    if one:
        idx = _task_critical(one["dims"])
        pers = one.get("persistence")
        written.append(("Fig. 4: world-model one-step RMSE", figures.fig4_rmse([one["dims"][i] for i in idx], [one["rmse"][i] for i in idx],
                                         [one["se"][i] for i in idx], [pers[i] for i in idx] if pers else None,
                                         out / "fig4_wm_rmse.png")))
        c.cite("Fig. 4 · one-step RMSE" + ("" if one["has_se"] else " (no per-env standard error in the artifact)"),
               "wm_pretrain", f"{name} one_step")
    roll = wm.get("rollout")
    if roll:
        idx = _task_critical(roll["dims"])[:4]
        pick = lambda k: np.asarray(roll[k], dtype=float)[:, idx]  # noqa: E731
        written.append(("Fig. 5: multi-step world-model predictions", figures.fig5_rollout([roll["dims"][i] for i in idx], pick("sim"), pick("one_step"), pick("imagined"),
                                            out / "fig5_wm_rollout.png")))
        c.cite("Fig. 5 · open-loop rollout", "wm_pretrain", f"{name} rollout")
    ol = wm.get("open_loop")
    if ol:
        written.append(("Fig. 5: open-loop error by horizon",
                        figures.fig5_horizon(ol["horizons"], ol["rmse"], ol.get("persistence"), out / "fig5_wm_horizon.png")))
        c.cite("Fig. 5 · open-loop error by horizon", "wm_pretrain", f"{name} open_loop")
    return written


def fig6(c: _Collector, out: Path) -> tuple[Path | None, list[str]]:
    probes = {}
    for v in LATENT_VARIANTS:
        p = c.json(f"latent/{v}", "probe.json", "Fig. 6")
        if p is not None and p.get("balanced_accuracy") is None:
            c.notes.append(f"Fig. 6 · {v} interface: probe not computed ({p.get('error', 'no value')})")
        elif p is not None:
            probes[v] = p
            if p.get("reachable_starts") is False:
                c.notes.append(f"Fig. 6 · {v} interface: the LLC reached the object in too few episodes, so commands were "
                               f"applied from reset states (not from reachable ones)")
            c.cite(f"Fig. 6 · {v} interface", f"latent/{v}", "probe.json")
    if not probes:
        return None, []
    lines = ["| Interface | Source | Balanced accuracy | Commands over 0.4 lift |", "|---|---|---|---|"]
    pair = " and ".join(f"{a:.2f}" for a in paper.FIG6_ACCURACIES)
    for v in LATENT_VARIANTS:
        lines.append(f"| {v} | {PAPER} | {pair} (which is which is not stated) | {paper.FIG6_COMMANDS_OVER_LIFT[v]} |")
        if v in probes:
            over = sum(1 for x in probes[v]["lift_fraction"].values() if x > paper.LIFT_THRESHOLD)
            lines.append(f"| {v} | {MEASURED} | {probes[v]['balanced_accuracy']:.2f} | {over} |")
    return figures.fig6_latent(probes, paper.FIG6_ACCURACIES, out / "fig6_latent.png"), lines


def _evaluate_frames(c: _Collector) -> dict:
    """{room: [[png, skill], ...]} from the evaluate artifact's frames.json (absolute paths)."""
    data = c.json("evaluate", "frames.json", "Fig. 2 filmstrips", record=False)
    if not data:
        return {}
    root = Path(c.refs["evaluate"]["path"])
    c.cite("Fig. 2 · filmstrips", "evaluate", "frames.json + frames/")
    return {room: [[str(root / rel), skill] for rel, skill, *_ in items] for room, items in data["frames"].items()}


def filmstrips(frames: dict, out: Path, per_strip: int) -> list[Path]:
    import matplotlib.image as mpimg

    written = []
    for room in sorted(frames):
        items = frames[room]
        pick = sorted(set(np.linspace(0, len(items) - 1, min(per_strip, len(items))).round().astype(int).tolist())) if items else []
        strip = [(mpimg.imread(str(items[k][0])), int(items[k][1])) for k in pick]
        if strip:
            written.append(figures.filmstrip(room, strip, out / f"fig2_filmstrip_{room}.png"))
    return written


LLC_SKILLS = {"locomotion": "walk to the box (from 2-6 m)", "fetch": "lift it after arriving",
              "carry": "place it after lifting"}


def llc_skills(c: _Collector) -> list[str]:
    """Markdown lines: what the frozen LLC under every measured row does with the oracle psi
    driving it (llc_chain's eval.json), per attempt, each fall charged to the skill under way:
    where those rows' successes and failures come from."""
    ev = c.json("llc_chain", "eval.json", "the frozen LLC's skills")
    if ev is None or not ev.get("per_attempt"):
        return []
    c.cite("The frozen LLC · per-attempt skills", "llc_chain", "eval.json per_attempt, first_fell, sr")
    lines = [f"**The frozen LLC under every measured row.** The oracle ψ driving it on {ev['episodes']} ID tasks, "
             f"{ev['horizon_s']} s each (the stage's training episode, `sim.episode_steps`; the policy's mean action, "
             f"no reference-state starts): {ev['first_fell']:.1%} of first episodes fall, SR1 {ev['sr'].get('1', 0.0):.1%}.", "",
             "| Skill | Attempt | Attempts | Succeeded | Fell |", "|---|---|---|---|---|"]
    for k, what in LLC_SKILLS.items():
        a = ev["per_attempt"].get(k)
        if a:
            share = "n/a" if a["share"] is None else f"{a['share']:.1%}"
            lines.append(f"| {k} | {what} | {a['attempts']} | {a['succeeded']} ({share}) | {a['fell']} |")
    return lines + [""]


def build_report(inputs: dict, out_dir: Path, console: Console | None = None) -> list[Path]:
    """Write every table and figure the inputs allow into out_dir; return the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for pattern in OUTPUT_PATTERNS:  # an earlier report's files must not outlive their inputs
        for old in out.glob(pattern):
            old.unlink()
    console = console or Console()
    c = _Collector(inputs)
    tables = [table1(c), table2(c), table3(c)]
    written: list[Path] = []
    for t in tables:
        written.append(out / f"{t.name}.md")
        written[-1].write_text(to_markdown(t))
        written.append(out / f"{t.name}.tex")
        written[-1].write_text(to_latex(t))
        console.print(to_rich(t))
    figs: list[tuple[str, Path]] = []
    f3 = fig3(c, out)
    if f3:
        figs.append(("Fig. 3: SR_k against the number of objects", f3))
    figs += wm_figures(c, out)
    fb = budget_figure(c, out)
    if fb is not None:
        figs.append(("Extra (not in the paper): HLC success in real training episodes against the real macro transitions it learned from", fb))
    f6, probe_lines = fig6(c, out)
    llc_lines = llc_skills(c)
    if f6:
        figs.append(("Fig. 6: latent controllability", f6))
    frames = inputs.get("frames") or _evaluate_frames(c)
    figs += [(f"Fig. 2: filmstrip, {p.stem[len('fig2_filmstrip_'):]} (frame color = commanded skill: locomotion blue, fetch yellow, "
              f"transport green, release red, transit purple)", p)
             for p in filmstrips(frames, out, int(inputs.get("filmstrip_frames", 6)))]
    written += [p for _, p in figs]

    prov = out / "provenance.json"
    prov.write_text(json.dumps({"profile": c.profile, "numbers": c.provenance, "missing": list(c.missing.values())}, indent=2, sort_keys=True) + "\n")
    written.append(prov)

    md = [f"# LUCID on MuJoCo: report (profile `{c.profile}`)", "",
          "Every measured number below comes from the artifacts named in the provenance section; "
          "rows marked \"reported in the paper\" are the LUCID paper's values.", ""]
    proto = c.json("evaluate", "results.json", "Table 1, Fig. 3", record=False)
    if proto:
        splits = {s: b for m in proto.get("methods", {}).values() for s, b in m.items() if isinstance(b, dict)}
        sizes = ", ".join(f"{s} {b.get('n_tasks')} tasks x {b.get('n_objects')} objects" for s, b in sorted(splits.items()))
        md += [f"Protocol of the measured rows: success within {proto.get('threshold_m')} m, evaluation seeds "
               f"{proto.get('seeds')}, horizon {proto.get('seconds_per_object')} s per object; {sizes}. "
               f"HLC: `{proto.get('hlc_algo')}`, reward `{proto.get('macro_reward')}`, latent `{proto.get('latent_kind')}`.", ""]
        if proto.get("skipped"):
            md += ["Not evaluated in this run: " + "; ".join(proto["skipped"]) + ".", ""]
    for t in tables:
        md += [to_markdown(t), ""]
    md += llc_lines
    if probe_lines:
        md += ["**Fig. 6 probe.** Five-fold random-forest balanced accuracy of command decoding, and how many commands lift the object more than 0.4 of the time.", ""] + probe_lines + [""]
    if figs:
        md += ["## Figures", ""] + [f"- {title}: ![{p.stem}]({p.name})" for title, p in figs] + [""]
    if c.notes:
        md += ["## Notes", ""] + [f"- {n}" for n in c.notes] + [""]
    md += ["## Missing inputs", ""]
    if c.missing:
        md += ["| Input | Needed for | Files | Make it with |", "|---|---|---|---|"]
        for m in c.missing.values():
            need = ", ".join(dict.fromkeys(m["needed_for"]))
            md.append(f"| {m['role']} | {need} | {', '.join(m['files'])} | `{m['command']}` |")
    else:
        md.append("None: every table and figure was made from artifacts.")
    md += ["", "## Provenance", "", "| Number | Profile | Overlays | Stage | Artifact key | Field |", "|---|---|---|---|---|---|"]
    for p in c.provenance:
        md.append(f"| {p['item']} | {p['profile']} | {', '.join(p['ablations']) or '-'} | {p['stage']} | `{p['key'][:16]}` | {p['field']} |")
    readme = out / "README.md"
    readme.write_text("\n".join(md) + "\n")
    written.append(readme)
    if c.missing:
        console.print("[yellow]missing inputs[/]: " + "; ".join(f"{m['role']} (`{m['command']}`)" for m in c.missing.values()))
    console.print(f"[bold]report[/]: {len(written)} files")
    return written
