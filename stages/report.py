"""The report/ folder: the paper's tables and figures from this run's artifacts."""

NAME = "report"
VERSION = 3  # 2: the HLC budget figure (extra_hlc_budget.png); 3: the frozen LLC's per-attempt skills (llc_chain eval.json)
DEPENDS = ["evaluate", "wm_pretrain", "llc_chain"]
CONFIG = ["report"]
SEEDED = False


def run(ctx):
    # reads artifacts only; `lucid report` also gathers the ablation variants from the store
    import json

    from lucid_cli.report import build_report
    from lucid_cli.report.collect import inputs_from_artifacts

    inputs = inputs_from_artifacts(ctx.profile, ctx.inputs, filmstrip_frames=int(ctx.cfg["report"]["filmstrip_frames"]))
    files = build_report(inputs, ctx.out, console=ctx.console)
    prov = json.loads((ctx.out / "provenance.json").read_text())
    return {"files": len(files), "numbers_traced": len(prov["numbers"]), "missing_inputs": len(prov["missing"])}
