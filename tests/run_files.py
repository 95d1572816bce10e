"""Run files for the post-processing tests, written by sphkit's own RunWriter from an
assembled (never stepped) simulation, with frames of known content."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sphkit.api.particles import FLUID
from sphkit.engine.assembly import assemble
from sphkit.engine.config import load_config
from sphkit.engine.output import RunWriter

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def write_run_file(path: Path, frames: int = 5, dx: float = 0.1, interval: float = 0.1
                   ) -> Path:
    """A hydrostatic tank (1 m x 0.5 m, spacing ``dx`` in m) with ``frames`` frames
    ``interval`` s apart: fluid particles shifted by (0.01 k, 0) m in frame k, velocities,
    pressures and densities drawn at random (seed 0), walls at rest."""
    cfg = load_config(EXAMPLES / "hydrostatic_tank.toml",
                      overrides={"scene.dx": dx, "run.progress": False})
    sim = assemble(cfg)
    ps = sim.particles
    fluid = ps.kind == FLUID
    x0 = ps.pos.copy()
    rng = np.random.default_rng(0)
    writer = RunWriter(path, sim)
    for k in range(frames):
        sim.t = k * interval
        ps.pos[fluid] = x0[fluid] + [0.01 * k, 0.0]
        ps.vel[fluid] = rng.normal(size=(int(fluid.sum()), 2))
        ps.p[:] = rng.uniform(0.0, 5000.0, len(ps))
        ps.rho[:] = rng.uniform(990.0, 1010.0, len(ps))
        writer.write_frame(sim, {})
    writer.close("completed", steps=frames)
    return Path(path)
