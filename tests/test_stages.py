"""The real eleven-stage DAG: declarations agree with DESIGN.md and with configs/."""

from lucid_cli.config import get_path, list_profiles, load_config
from lucid_cli.pipeline import Engine, Registry, Store

DAG = {
    "tasks": [],
    "motion": [],
    "llc_carry": ["tasks", "motion"],
    "llc_rearrange": ["tasks", "motion", "llc_carry"],
    "llc_chain": ["tasks", "motion", "llc_rearrange"],
    "llc_export": ["llc_chain"],
    "prefill": ["tasks", "llc_export"],
    "wm_pretrain": ["prefill"],
    "hlc_train": ["tasks", "llc_export", "wm_pretrain"],
    "evaluate": ["tasks", "llc_export", "hlc_train"],
    "report": ["evaluate", "wm_pretrain", "llc_chain"],
}


def test_all_eleven_stages_declared_with_their_dependencies():
    reg = Registry.discover("stages")
    assert {n: list(s.depends) for n, s in reg.stages.items()} == DAG
    assert reg.order.index("llc_carry") < reg.order.index("llc_rearrange") < reg.order.index("llc_chain")
    assert reg.order[-1] == "report"


def test_every_profile_resolves_and_every_declared_section_exists():
    reg = Registry.discover("stages")
    profiles = list_profiles()
    assert {"smoke", "demo", "cpu", "paper"} <= set(profiles)
    for p in profiles:
        cfg = load_config(p)
        for stage in reg.stages.values():
            for path in stage.config:
                get_path(cfg, path)


def test_ablation_overlays_change_only_downstream_keys():
    reg = Registry.discover("stages")
    base = Engine(reg, Store("unused"), load_config("smoke")).keys
    mf = Engine(reg, Store("unused"), load_config("smoke", ablations=["mf_sparse"])).keys
    same = [n for n in reg.order if base[n] == mf[n]]
    assert same == ["tasks", "motion", "llc_carry", "llc_rearrange", "llc_chain", "llc_export", "prefill", "wm_pretrain"]
    unstructured = Engine(reg, Store("unused"), load_config("smoke", ablations=["unstructured"])).keys
    assert unstructured["tasks"] == base["tasks"] and unstructured["motion"] == base["motion"]
    assert unstructured["llc_carry"] != base["llc_carry"]
