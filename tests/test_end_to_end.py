"""The whole real DAG on the smoke profile, the WM ablation and the report, through the CLI.

Slow by nature (minutes): it is the one test that proves every stage runs for real, in order,
on artifacts made by the stages before it, and that a second run is pure cache.
"""

import json

from typer.testing import CliRunner

from lucid_cli.cli import app

runner = CliRunner()


def lucid(*args):
    res = runner.invoke(app, list(args))
    assert res.exit_code == 0, res.output
    return res


def test_smoke_dag_ablation_and_report(tmp_path, monkeypatch):
    monkeypatch.setenv("LUCID_STORE", str(tmp_path / "artifacts"))
    monkeypatch.chdir(tmp_path)
    lucid("run", "--profile", "smoke")
    status = json.loads(lucid("status", "--profile", "smoke", "--json").stdout)["stages"]
    assert [s["state"] for s in status] == ["cached"] * 11

    again = lucid("run", "--profile", "smoke")
    assert again.output.count("cached, no work") == 11 and "building" not in again.output

    lucid("ablate", "wm", "--profile", "smoke")
    lucid("report", "--profile", "smoke", "--out", str(tmp_path / "report"))
    made = {p.name for p in (tmp_path / "report").iterdir()}
    for name in ("table1.md", "table1.tex", "table2.md", "table3.md", "fig3_extension.png", "fig6_latent.png", "README.md", "provenance.json"):
        assert name in made, sorted(made)
    table2 = (tmp_path / "report" / "table2.md").read_text()
    assert table2.count("measured here") >= 4  # all four WM-ablation variants were measured
    lucid("verify")
