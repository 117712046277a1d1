"""lucid report: tables and figures from fixture artifacts, deterministic, with missing inputs named."""

import json
from pathlib import Path

from rich.console import Console

from lucid_cli.report import build_report

FIX = Path(__file__).parent / "fixtures" / "report"
TEXT_FILES = ("table1.md", "table1.tex", "table2.md", "table2.tex", "table3.md", "table3.tex", "README.md", "provenance.json")


def _ref(folder, stage="evaluate", ablations=(), key=None):
    return {"stage": stage, "key": key or (folder * 8)[:64], "path": str(FIX / folder) if folder else None,
            "ablations": list(ablations), "command": None}


def fixture_inputs(drop=()):
    arts = {
        "evaluate": _ref("evaluate_main", key="e" * 64),
        "wm_pretrain": _ref("wm_pretrain", stage="wm_pretrain", key="a" * 64),
        "llc_chain": _ref("llc_chain", stage="llc_chain", key="c" * 64),
        "wm/mf_sparse": _ref("evaluate_mf_sparse", ablations=["mf_sparse"]),
        "wm/mf_dense": _ref("evaluate_mf_dense", ablations=["mf_dense"]),
        "wm/wm_sparse": _ref("evaluate_main", ablations=["wm_sparse"], key="e" * 64),
        "wm/wm_dense": _ref("evaluate_wm_dense", ablations=["wm_dense"]),
        "wm/mf_sparse_budget": _ref("evaluate_mf_sparse_budget", ablations=["mf_sparse_budget"]),
        "latent/structured": _ref("evaluate_main", key="e" * 64),
        "latent/unstructured": _ref("evaluate_unstructured", ablations=["unstructured"]),
    }
    for role in drop:
        arts[role]["path"] = None
    return {"profile": "smoke", "artifacts": arts}


def _build(tmp_path, name, **kw):
    out = tmp_path / name
    build_report(fixture_inputs(**kw), out, console=Console(quiet=True))
    return out


def test_same_artifacts_give_byte_identical_report(tmp_path):
    a, b = _build(tmp_path, "a"), _build(tmp_path, "b")
    for name in TEXT_FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    pngs = sorted(p.name for p in a.glob("*.png"))
    assert pngs == ["extra_hlc_budget.png", "fig3_extension.png", "fig4_wm_rmse.png", "fig5_wm_horizon.png", "fig5_wm_rollout.png", "fig6_latent.png"]
    for name in pngs:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


PAPER_TABLES = json.loads((Path(__file__).parent / "fixtures" / "paper_tables.json").read_text())


def _paper_rows():
    """(report table, row label, [(mean, std)] in the paper's column order) from paper.py."""
    from lucid_cli.report import paper

    for name, values in paper.TABLE1.items():
        yield "table1", name, [values[s][m] for s in ("id", "ood") for m in ("SR1", "SR2", "APE", "Time")]
    for table, values, labels in (("table2", paper.TABLE2, paper.TABLE2_LABELS), ("table3", paper.TABLE3, paper.TABLE3_LABELS)):
        for key, v in values.items():
            yield table, labels[key], [v[s][m] for s in ("id", "ood") for m in ("SR1", "SR2")]


def test_paper_values_match_the_papers_latex_cell_by_cell():
    """paper.py is typed by hand; tools/paper_values.py extracted the same tables from the LaTeX."""
    rows = list(_paper_rows())
    assert {(t, label) for t, label, _ in rows} == {(t, label) for t, r in PAPER_TABLES.items() for label in r}
    for table, label, cells in rows:
        assert [list(c) for c in cells] == PAPER_TABLES[table][label], (table, label)


def test_every_paper_cell_is_printed_in_the_report_tables(tmp_path):
    out = _build(tmp_path, "r")
    for table, label, cells in _paper_rows():
        md = (out / f"{table}.md").read_text()
        line = next(l for l in md.splitlines() if l.startswith(f"| {label}") and "reported in the paper" in l)
        digits = [1, 1, 2, 1] * 2 if table == "table1" else [1] * 4
        printed = [c.strip() for c in line.split("|")[3:-1]]
        assert printed == [f"{m:.{d}f} ± {sd:.{d}f}" for (m, sd), d in zip(cells, digits)], (table, label)


def test_table1_marks_the_baselines_not_reproduced_here(tmp_path):
    md = (_build(tmp_path, "r") / "table1.md").read_text()
    for system in ("HumanVLA", "InterMimic"):
        line = next(l for l in md.splitlines() if l.startswith(f"| {system} "))
        assert "reported in the paper" in line and "not reproduced here" in line
    tokenhsi = next(l for l in md.splitlines() if l.startswith("| TokenHSI "))
    assert "not reproduced" not in tokenhsi  # matched by our TokenHSI-style FSM


def test_table1_holds_measured_rows_beside_the_paper_rows(tmp_path):
    out = _build(tmp_path, "r")
    md = (out / "table1.md").read_text()
    res = json.loads((FIX / "evaluate_main" / "results.json").read_text())
    sr1 = res["methods"]["lucid"]["id"]["SR1"]
    ours = next(l for l in md.splitlines() if l.startswith("| LUCID (ours) |"))
    assert "measured here" in ours and f"{sr1['mean']:.1f} ± {sr1['std']:.1f}" in ours


def test_missing_inputs_are_listed_with_the_command_and_the_rest_is_written(tmp_path):
    inputs = fixture_inputs(drop=("wm/wm_dense", "wm_pretrain"))
    inputs["artifacts"]["wm/wm_dense"]["command"] = "lucid ablate wm --profile smoke"
    inputs["artifacts"]["wm_pretrain"]["command"] = "lucid run --stage wm_pretrain --profile smoke"
    out = tmp_path / "r"
    build_report(inputs, out, console=Console(quiet=True))
    readme = (out / "README.md").read_text()
    missing = readme.split("## Missing inputs")[1].split("## Provenance")[0]
    assert "`lucid ablate wm --profile smoke`" in missing and "wm/wm_dense" in missing
    assert "`lucid run --stage wm_pretrain --profile smoke`" in missing
    # Fig. 4 comes from the evaluate artifact (the final WM); Fig. 5 needs wm_pretrain
    assert (out / "fig4_wm_rmse.png").exists() and not (out / "fig5_wm_rollout.png").exists()
    assert (out / "fig3_extension.png").exists()
    t3 = (out / "table2.md").read_text()
    dense = [l for l in t3.splitlines() if l.startswith("| LUCID-dense")]
    assert "reported in the paper" in dense[0] and "90.8 ± 0.7" in dense[0]
    assert "missing" in dense[1] and "n/a" in dense[1]


def test_the_frozen_llc_under_the_measured_rows_is_reported_per_skill_with_its_falls(tmp_path):
    """Why the measured rows are what they are: the LLC they all drive, per attempt (llc_chain's
    eval.json), each count as the artifact has it and cited; without the artifact the section is
    left out and the command that makes it is named."""
    out = _build(tmp_path, "r")
    readme = (out / "README.md").read_text()
    ev = json.loads((FIX / "llc_chain" / "eval.json").read_text())
    section = readme.split("**The frozen LLC under every measured row.**")[1].split("## ")[0]
    assert f"on {ev['episodes']} ID tasks" in section and f"{ev['horizon_s']} s" in section and "9.7% of first episodes fall" in section
    rows = {l.split(" | ")[0].strip("| "): l for l in section.splitlines() if l.startswith("| ") and "---" not in l}
    for skill in ("locomotion", "fetch", "carry"):
        a = ev["per_attempt"][skill]
        assert f"| {a['attempts']} | {a['succeeded']} ({a['share']:.1%}) | {a['fell']} |" in rows[skill], skill
    prov = json.loads((out / "provenance.json").read_text())
    assert {"stage": "llc_chain", "key": "c" * 64} .items() <= next(
        p for p in prov["numbers"] if p["item"].startswith("The frozen LLC")).items()

    gone = _build(tmp_path, "g", drop=("llc_chain",))
    readme = (gone / "README.md").read_text()
    assert "The frozen LLC under every measured row" not in readme
    assert "`lucid run --stage llc_chain --profile smoke`" in readme.split("## Missing inputs")[1]


def test_missing_command_defaults_when_role_has_none(tmp_path):
    out = tmp_path / "r"
    build_report({"profile": "demo", "artifacts": {}}, out, console=Console(quiet=True))
    readme = (out / "README.md").read_text()
    assert "`lucid run --stage evaluate --profile demo`" in readme
    assert "`lucid ablate latent --profile demo`" in readme
    assert (out / "table1.md").is_file() and (out / "table3.tex").is_file()


def test_provenance_names_the_artifact_key_of_every_measured_row(tmp_path):
    out = _build(tmp_path, "r")
    prov = json.loads((out / "provenance.json").read_text())
    items = {p["item"]: p for p in prov["numbers"]}
    assert items["Table 1 · LUCID (ours)"]["key"] == "e" * 64
    assert items["Table 2 · MF-HLC-sparse"]["ablations"] == ["mf_sparse"]
    assert items["Fig. 4 · one-step RMSE"]["stage"] == "evaluate" and items["Fig. 4 · one-step RMSE"]["field"] == "wm_rmse.json"
    assert prov["missing"] == []


def test_fig5_reads_the_world_model_evaluation_as_wm_eval_writes_it(tmp_path):
    wm_dir = tmp_path / "wm"
    wm_dir.mkdir()
    d, h = 19, 4
    real = [[0.1 * i + j for i in range(d)] for j in range(h + 1)]
    (wm_dir / "eval.json").write_text(json.dumps({
        "one_step": {"rmse_per_dim": [0.1] * d, "persistence_rmse_per_dim": [0.3] * d, "rmse": 0.1},
        "open_loop": {"horizon": [1, 2, 3, 4], "rmse": [0.1, 0.2, 0.3, 0.4], "persistence_rmse": [0.3, 0.4, 0.5, 0.6]},
        "example": {"real": real, "one_step": real[1:], "open_loop": real[1:]},
    }))
    import shutil

    old_eval = tmp_path / "evaluate"  # an evaluate artifact without the final WM's errors
    shutil.copytree(FIX / "evaluate_main", old_eval)
    (old_eval / "wm_rmse.json").unlink()
    inputs = fixture_inputs()
    inputs["artifacts"]["wm_pretrain"]["path"] = str(wm_dir)
    inputs["artifacts"]["evaluate"]["path"] = str(old_eval)
    out = tmp_path / "r"
    build_report(inputs, out, console=Console(quiet=True))
    for name in ("fig4_wm_rmse.png", "fig5_wm_rollout.png", "fig5_wm_horizon.png"):
        assert (out / name).is_file(), name
    prov = json.loads((out / "provenance.json").read_text())
    assert any("no per-env standard error" in p["item"] for p in prov["numbers"])
    assert "Fig. 4 is the pretrained world model" in (out / "README.md").read_text()  # the fallback is said


def test_report_stage_body_builds_from_its_upstream_artifacts(tmp_path):
    from types import SimpleNamespace

    import stages.report as stage
    from lucid_cli.pipeline import Artifact

    def art(name, folder):
        files = {p.name: {} for p in (FIX / folder).iterdir()}
        return Artifact(name, name[0] * 64, FIX / folder, {"files": files})

    ctx = SimpleNamespace(profile="smoke", out=tmp_path, console=Console(quiet=True), cfg={"report": {"filmstrip_frames": 4}},
                          inputs={"evaluate": art("evaluate", "evaluate_main"), "wm_pretrain": art("wm_pretrain", "wm_pretrain")})
    metrics = stage.run(ctx)
    assert metrics["missing_inputs"] >= 1 and metrics["numbers_traced"] > 0
    readme = (tmp_path / "README.md").read_text()
    assert "`lucid ablate wm --profile smoke`" in readme and (tmp_path / "fig4_wm_rmse.png").is_file()


def test_a_new_report_leaves_no_figure_of_an_earlier_one_and_keeps_other_files(tmp_path):
    out = _build(tmp_path, "r")
    (out / "notes.txt").write_text("mine")
    inputs = fixture_inputs(drop=("wm_pretrain",))
    old = tmp_path / "evaluate"
    import shutil

    shutil.copytree(FIX / "evaluate_main", old)
    (old / "wm_rmse.json").unlink()
    inputs["artifacts"]["evaluate"]["path"] = str(old)
    build_report(inputs, out, console=Console(quiet=True))  # no world-model figures this time
    assert not list(out.glob("fig4_*.png")) and not list(out.glob("fig5_*.png"))
    assert (out / "notes.txt").read_text() == "mine"


def test_budget_figure_plots_each_hlc_against_its_real_transitions_and_is_skipped_without_curves(tmp_path):
    out = _build(tmp_path, "r")
    assert (out / "extra_hlc_budget.png").is_file()
    assert "extra_hlc_budget.png" in (out / "README.md").read_text()
    none = _build(tmp_path, "n", drop=("evaluate", "wm/mf_sparse", "wm/mf_dense", "wm/wm_sparse", "wm/wm_dense",
                                       "wm/mf_sparse_budget"))
    assert not (none / "extra_hlc_budget.png").exists()


def test_report_json_lists_the_files_written(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from lucid_cli.cli import app

    monkeypatch.setenv("LUCID_STORE", str(tmp_path / "empty-store"))
    res = CliRunner().invoke(app, ["report", "--profile", "smoke", "--out", str(tmp_path / "rep"), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["out"] == str((tmp_path / "rep").resolve())
    assert str(tmp_path / "rep" / "README.md") in out["files"]  # with nothing built, the README lists what is missing
