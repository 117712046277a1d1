"""The ID (62), OOD (20) and extension task splits, each task a JSON scene spec."""

NAME = "tasks"
VERSION = 1
DEPENDS: list[str] = []
CONFIG = ["tasks", "sim.box_density", "sim.max_boxes", "sim.max_furniture"]
SEEDED = False  # layouts come from the split's own layout seeds, shared by every run seed


def run(ctx):
    from lucid_cli.sim.tasks import build_splits

    cfg, sim = ctx.cfg["tasks"], ctx.cfg["sim"]
    total = int(cfg["n_id"]) + int(cfg["n_ood"]) + int(cfg["n_ext"])
    with ctx.progress(total, "layouts") as advance:
        summary = build_splits(cfg, ctx.out, max_boxes=int(sim["max_boxes"]), max_furniture=int(sim["max_furniture"]),
                               box_density=float(sim["box_density"]), progress=advance)
    # the manifest keeps the figures; the task lists live in summary.json
    return {split: {k: v for k, v in stats.items() if k != "tasks"} for split, stats in summary["splits"].items()}
