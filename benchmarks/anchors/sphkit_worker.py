"""One timed sphkit run of the anchors' dam break, in a fresh process (the project's venv).

The case is PySPH's stock 2D dam break: the Koshizuka & Oka column (H = 2 L, tank 4 L) at
L = 1 m in a 4 m x 4 m tank, from examples/dam_break.toml (wcsph) or
examples/dam_break_isph.toml (isph) with the geometry, spacing, end time and the variant's
overrides applied. A warm-up run of 3 steps (the same config, its own file) first loads or
compiles every jitted loop, so the timed window, :func:`sphkit.engine.runner.run_simulation`
with the profile on, holds no compilation: it does hold initialisation, the frames at
t = 0 and at the end, the probes, the health checks and the file's close. Rebuilds of the
neighbour list are recorded by step and simulated time (early and late rates).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from load import Timed  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {"wcsph": ROOT / "examples" / "dam_break.toml",
            "isph": ROOT / "examples" / "dam_break_isph.toml"}
#: PySPH's stock dam_break_2d geometry, m
GEOMETRY = {"scene.column_width": 1.0, "scene.column_height": 2.0,
            "scene.tank_length": 4.0, "scene.tank_height": 4.0}


def overrides(scheme: str, dx: float, end: float, extra: dict, output: str) -> dict:
    """The config overrides of a benchmark run: geometry, spacing, end time, one frame at
    the end (and one at t = 0), no progress bar, the variant's ``extra``."""
    return {**GEOMETRY, "scene.dx": dx, "run.end_time": end, "run.output_interval": end,
            "run.progress": False, "run.output": output, "run.overwrite": True, **extra}


def rebuild_rates(build_steps: list[int], steps: int, parts: int = 3) -> list[float]:
    """Steps per neighbour rebuild in each of ``parts`` equal spans of the run's steps
    (inf where a span had no rebuild)."""
    rates = []
    for k in range(parts):
        lo, hi = k * steps / parts, (k + 1) * steps / parts
        n = sum(1 for s in build_steps if lo < s <= hi)
        rates.append((hi - lo) / n if n else float("inf"))
    return rates


def setup_of(sim) -> dict:
    """The settings of a sphkit run that the report compares with the anchor's."""
    cfg = sim.config
    o = cfg.scheme.options
    nb = sim.neighbors
    return {"code": "sphkit", "scheme": cfg.scheme.name, "kernel": cfg.kernel.name,
            "h_over_dx": cfg.kernel.h_over_dx, "h_varies": False,
            "support_over_dx": sim.kops.support * sim.h / sim.dx,
            "cfl": (getattr(o, "cfl", None) if not hasattr(o, "alpha") or cfg.run.dt else
                    f"alpha = {o.alpha:g} (dt = alpha min(h / u_max, ...))"),
            "fixed_dt": cfg.run.dt, "dt_ramp_steps": 0,
            "integrator": getattr(o, "integrator", "three-step projection"),
            "xsph_eps": None, "artificial_viscosity": getattr(o, "artificial_viscosity", None),
            "delta_sph": getattr(o, "delta", None),
            "c0": float(sim.scheme.sound_speed() or 0.0) or None,
            "wall_rows": type(sim.boundary).wall_layers(cfg.boundary.options,
                                                        sim.kops.support * sim.h / sim.dx),
            "output": "2 frames (t = 0, end), probes every probe_interval, per-step "
                      "diagnostics",
            "neighbour_rebuild": f"Verlet list, skin {nb.skin / nb.cutoff:g} x support, "
                                 "rebuilt when a particle moved skin / 2"}


def run(scheme: str, dx: float, end: float, extra: dict) -> dict:
    import numba

    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.runner import run_simulation

    with tempfile.TemporaryDirectory() as tmp:
        warm = load_config(EXAMPLES[scheme], overrides={
            **overrides(scheme, dx, end, extra, f"{tmp}/warm.nc"), "run.max_steps": 3})
        run_simulation(assemble(warm), warm.run.output)
        cfg = load_config(EXAMPLES[scheme],
                          overrides=overrides(scheme, dx, end, extra, f"{tmp}/run.nc"))
        sim = assemble(cfg)
        nb = sim.neighbors
        builds: list[int] = []
        build = nb.build

        def recorded(ps):
            builds.append(sim.step + 1)  # the step in progress
            build(ps)

        nb.build = recorded
        with Timed() as timed:
            run_simulation(sim, cfg.run.output, profile=True)
    w = timed.window
    prof = sim.scheme.profile.summary
    evals = getattr(sim.scheme, "evaluations", None)  # wcsph: 1 in initialise
    return {"code": "sphkit", "scheme": scheme, "dx": dx, "particles": len(sim.particles),
            "threads": numba.get_num_threads(), "steps": sim.step, "sim_time": sim.t,
            **w.as_dict(), "profile": prof,
            "evaluations_per_step": (evals - 1) / sim.step if evals and sim.step else None,
            "steps_per_rebuild_thirds": rebuild_rates(builds, sim.step),
            "settings": setup_of(sim)}


if __name__ == "__main__":
    s, dx, end, extra = sys.argv[1:5]
    print("RESULT " + json.dumps(run(s, float(dx), float(end), json.loads(extra))))
