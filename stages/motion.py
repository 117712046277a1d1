"""The reference motion library: per-skill clips on the 28-DoF humanoid and AMP windows."""

NAME = "motion"
VERSION = 6  # 2: balanced lifts with the box mass, body-box clearance; 3: natural sway in the flat channels; 4: one quaternion home (sim.kinematics; last-bit changes); 5: crouches keep the centre of mass 3 cm ahead of the ankles (procedural.CROUCH_X); 6: crouches keep it 4 cm ahead (procedural.CROUCH_X)
DEPENDS: list[str] = []
CONFIG = ["motion", "sim.timestep", "sim.substeps", "sim.amp_history"]
SEEDED = False
FILES = ["motion.sources"]  # mocap files among the sources: their content joins the key


def run(ctx):
    from lucid_cli.motion.build import build_library, count_sources
    from lucid_cli.motion.recording import record_library
    from lucid_cli.motion.quality import library_metrics

    cfg = ctx.cfg["motion"]
    control_dt = ctx.cfg["sim"]["timestep"] * ctx.cfg["sim"]["substeps"]
    with ctx.progress(count_sources(cfg), "clips") as advance:
        lib, skipped = build_library(cfg, control_dt, progress=advance)
    lib.save(ctx.out, skipped)
    record_library(lib, ctx.out / "motion.rrd")
    return library_metrics(lib, skipped, ctx.cfg["sim"]["amp_history"])
