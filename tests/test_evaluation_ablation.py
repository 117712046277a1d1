"""`lucid ablate`: variants built from configs/ablations overlays share upstream artifacts by key."""

import json
import shutil
import textwrap
from pathlib import Path

from rich.console import Console

from lucid_cli.config import load_config
from lucid_cli.evaluation.ablation import VARIANTS, run_ablation
from lucid_cli.pipeline import Engine, Registry, Store

REPO_ABLATIONS = Path(__file__).resolve().parents[1] / "configs" / "ablations"

BASE = """
seed: 0
profile: smoke
run: {progress: false}
llc: {latent: {kind: structured}, init_from: none}
macro: {reward: sparse}
hlc: {algo: wm, mf_budget: own}
evaluate: {seeds: [0, 1], methods: [lucid, fsm, oracle]}
"""

STAGES = {
    "__init__.py": "",
    "llc_export.py": '''
        import os
        NAME, VERSION, DEPENDS, CONFIG = "llc_export", 1, [], ["llc.latent"]
        def run(ctx):
            open(os.environ["ABL_LOG"], "a").write("llc_export\\n")
            (ctx.out / "kind.txt").write_text(ctx.cfg["llc"]["latent"]["kind"])
            return {}
    ''',
    "hlc_train.py": '''
        import os
        NAME, VERSION, DEPENDS, CONFIG = "hlc_train", 1, ["llc_export"], ["macro", "hlc"]
        def run(ctx):
            open(os.environ["ABL_LOG"], "a").write("hlc_train\\n")
            kind = ctx.inputs["llc_export"].file("kind.txt").read_text()
            (ctx.out / "what.txt").write_text(f"{ctx.cfg['hlc']['algo']} {ctx.cfg['macro']['reward']} {kind}")
            return {}
    ''',
    "evaluate.py": '''
        import json, os
        NAME, VERSION, DEPENDS, CONFIG = "evaluate", 1, ["hlc_train"], ["evaluate"]
        SCORE = {"wm": 70.0, "mf": 50.0}
        def run(ctx):
            open(os.environ["ABL_LOG"], "a").write("evaluate\\n")
            open(os.environ["ABL_LOG"] + ".methods", "a").write(",".join(ctx.cfg["evaluate"]["methods"]) + "\\n")
            algo, reward, kind = ctx.inputs["hlc_train"].file("what.txt").read_text().split()
            sr = SCORE[algo] + (5.0 if reward == "sparse" else 0.0) - (60.0 if kind == "unstructured" else 0.0)
            block = {m: {"mean": sr, "std": 1.0, "per_seed": [sr - 1, sr + 1]} for m in ("SR1", "SR2", "APE")}
            res = {"hlc_algo": algo, "methods": {"lucid": {"id": block, "ood": block}}}
            (ctx.out / "results.json").write_text(json.dumps(res))
            return {}
    ''',
}


def _setup(tmp_path, monkeypatch):
    cfg = tmp_path / "configs"
    (cfg / "profiles").mkdir(parents=True)
    (cfg / "base.yaml").write_text(BASE)
    (cfg / "profiles" / "smoke.yaml").write_text("{}\n")
    shutil.copytree(REPO_ABLATIONS, cfg / "ablations")
    pkg = tmp_path / "abl_stages"
    pkg.mkdir()
    for name, body in STAGES.items():
        (pkg / name).write_text(textwrap.dedent(body))
    monkeypatch.syspath_prepend(str(tmp_path))
    log = tmp_path / "builds.log"
    monkeypatch.setenv("ABL_LOG", str(log))
    registry = Registry.discover("abl_stages")
    store = Store(tmp_path / "store")

    def factory(ablations):
        return Engine(registry, store, load_config("smoke", ablations=ablations, config_dir=cfg), console=Console(quiet=True))

    return factory, log, cfg


def test_wm_ablation_trains_its_hlcs_on_one_llc_and_latent_reuses_the_default(tmp_path, monkeypatch):
    factory, log, cfg = _setup(tmp_path, monkeypatch)
    rows = run_ablation("wm", "smoke", factory, console=Console(quiet=True))
    assert [r["variant"] for r in rows] == list(VARIANTS["wm"])
    assert {r["variant"]: r["id.SR2"][0] for r in rows} == {"mf_sparse": 55.0, "mf_dense": 50.0, "wm_sparse": 75.0, "wm_dense": 70.0,
                                                           "mf_sparse_budget": 55.0}
    builds = log.read_text().split()
    assert builds.count("llc_export") == 1 and builds.count("hlc_train") == 5 and builds.count("evaluate") == 5
    # the main config's variant plays every method; the others their own HLC only
    assert sorted(Path(f"{log}.methods").read_text().split()) == ["lucid"] * 4 + ["lucid,fsm,oracle"]

    rows = run_ablation("latent", "smoke", factory, console=Console(quiet=True))
    assert [r["variant"] for r in rows] == ["structured", "unstructured"]
    assert rows[0]["id.SR1"][0] == 75.0 and rows[1]["id.SR1"][0] == 15.0  # the default reward is sparse
    builds = log.read_text().split()
    # structured == the default config == wm_sparse (the paper's main LUCID): cached; unstructured retrains the LLC chain
    assert builds.count("llc_export") == 2 and builds.count("hlc_train") == 6 and builds.count("evaluate") == 6

    from lucid_cli.report.collect import collect_inputs

    monkeypatch.setenv("LUCID_CONFIGS", str(cfg))
    inputs = collect_inputs("smoke", tmp_path / "store", stages="abl_stages", config_dir=cfg)
    arts = inputs["artifacts"]
    assert arts["latent/structured"]["key"] == arts["wm/wm_sparse"]["key"] == arts["evaluate"]["key"]
    assert all(arts[r]["path"] for r in arts if r not in ("wm_pretrain", "llc_chain"))
    assert arts["wm_pretrain"]["path"] is None and arts["llc_chain"]["path"] is None  # stages this test DAG lacks


def test_unknown_ablation_is_refused_with_the_choices(tmp_path, monkeypatch):
    import pytest

    from lucid_cli.errors import LucidError

    factory, _, _ = _setup(tmp_path, monkeypatch)
    with pytest.raises(LucidError, match="choose one of: wm, latent"):
        run_ablation("reward", "smoke", factory)


def test_ablate_command_uses_the_store_and_stages_from_the_environment(tmp_path, monkeypatch):
    from lucid_cli.evaluation.ablation import ablate_command

    _, log, cfg = _setup(tmp_path, monkeypatch)
    monkeypatch.setenv("LUCID_CONFIGS", str(cfg))
    monkeypatch.setenv("LUCID_STAGES", "abl_stages")
    monkeypatch.setenv("LUCID_STORE", str(tmp_path / "store2"))
    rows = ablate_command("latent", "smoke", console=Console(quiet=True))
    assert [r["variant"] for r in rows] == ["structured", "unstructured"]
    assert (tmp_path / "store2" / "evaluate").is_dir()


def test_ablate_json_prints_one_row_per_variant_and_nothing_else(tmp_path, monkeypatch):
    import json

    from typer.testing import CliRunner

    from lucid_cli.cli import app

    _, _, cfg = _setup(tmp_path, monkeypatch)
    monkeypatch.setenv("LUCID_CONFIGS", str(cfg))
    monkeypatch.setenv("LUCID_STAGES", "abl_stages")
    monkeypatch.setenv("LUCID_STORE", str(tmp_path / "store3"))
    res = CliRunner().invoke(app, ["ablate", "latent", "--profile", "smoke", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["which"] == "latent" and [r["variant"] for r in out["variants"]] == ["structured", "unstructured"]


def test_only_the_main_configs_variants_evaluate_the_baselines():
    """The repository's overlays: wm_sparse and structured are the main DAG's config (its evaluate
    is reused); every other variant plays its own HLC alone."""
    main = load_config("smoke")
    for which, variants in VARIANTS.items():
        for name, overlays in variants.items():
            ev = load_config("smoke", ablations=overlays)["evaluate"]
            if name in ("wm_sparse", "structured"):
                assert load_config("smoke", ablations=overlays) == main, name
            else:
                assert ev["methods"] == ["lucid"], name
