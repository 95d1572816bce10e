"""The time loop: time-step control, output schedule, blow-up detection, progress bar."""

from __future__ import annotations

import math
import sys
import time as _time
from pathlib import Path

import numpy as np
import xarray as xr

from sphkit.api.errors import InstabilityError
from sphkit.api.particles import FLUID
from sphkit.api.state import Simulation
from sphkit.engine.assembly import assemble
from sphkit.engine.config import Config
from sphkit.engine.output import RunWriter
from sphkit.engine.registry import Registry
from sphkit.sph.jit import jit

CHECKED = (("pos", "position"), ("vel", "velocity"), ("rho", "density"), ("p", "pressure"))


def default_output(config: Config) -> Path:
    """``run.output``, else ``<config file stem>.nc``, else ``<scene>.nc`` (in the cwd)."""
    if config.run.output:
        return Path(config.run.output)
    if config.source:
        return Path(Path(config.source).stem + ".nc")
    return Path(f"{config.scene.name}.nc")


@jit
def _first_bad(pos, vel, rho, p, kind, limit2, x0, x1, y0, y1):
    """(0, -1) if the state is sound, else (code, row) of the first problem found:
    1 not finite, 2 too fast (fluid), 3 outside the domain (fluid)."""
    for i in range(pos.shape[0]):
        s = pos[i, 0] + pos[i, 1] + vel[i, 0] + vel[i, 1] + rho[i] + p[i]
        if not math.isfinite(s):
            return 1, i
        if kind[i] == 0:
            if vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] > limit2:
                return 2, i
            if pos[i, 0] < x0 or pos[i, 0] > x1 or pos[i, 1] < y0 or pos[i, 1] > y1:
                return 3, i
    return 0, -1


def check_state(sim: Simulation, speed_limit: float) -> None:
    """Raise InstabilityError naming step, time, particle and quantity if the state is bad."""
    ps = sim.particles
    (x0, x1), (y0, y1) = sim.setup.domain
    code, _ = _first_bad(ps.pos, ps.vel, ps.rho, ps.p, ps.kind, speed_limit**2, x0, x1, y0, y1)
    if code == 0:
        return
    for field, label in CHECKED:
        arr = ps.fields[field]
        ok = np.isfinite(arr)
        if not ok.all():
            row = int(np.flatnonzero(~ok.reshape(len(ps), -1).all(axis=1))[0])
            raise InstabilityError(
                f"unstable at step {sim.step}, t = {sim.t:.6g} s: {label} of particle "
                f"{ps.id[row]} is {arr[row]} (not finite)", step=sim.step, time=sim.t,
                particle=int(ps.id[row]), quantity=label)
    fluid = ps.indices(FLUID)
    speed2 = np.einsum("ij,ij->i", ps.vel[fluid], ps.vel[fluid])
    k = int(np.argmax(speed2))
    if speed2[k] > speed_limit**2:
        row = fluid[k]
        raise InstabilityError(
            f"unstable at step {sim.step}, t = {sim.t:.6g} s: speed of particle {ps.id[row]} "
            f"is {np.sqrt(speed2[k]):.4g} m/s, above the bound {speed_limit:.4g} m/s "
            "(reduce the time step or its safety factor, or raise run.max_speed)",
            step=sim.step, time=sim.t, particle=int(ps.id[row]), quantity="speed")
    (x0, x1), (y0, y1) = sim.setup.domain
    pos = ps.pos[fluid]
    out = (pos[:, 0] < x0) | (pos[:, 0] > x1) | (pos[:, 1] < y0) | (pos[:, 1] > y1)
    if out.any():
        row = fluid[int(np.flatnonzero(out)[0])]
        raise InstabilityError(
            f"unstable at step {sim.step}, t = {sim.t:.6g} s: particle {ps.id[row]} left the "
            f"domain [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m at {ps.pos[row].tolist()}",
            step=sim.step, time=sim.t, particle=int(ps.id[row]), quantity="position")


class _Progress:
    def __init__(self, enabled: bool, end: float) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=end, unit="s sim", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} s [{elapsed}<"
                            "{remaining}{postfix}]")
        self._shown = 0.0
        self._t0 = _time.perf_counter()

    def update(self, t: float, step: int) -> None:
        if self.bar is None:
            return
        now = _time.perf_counter()
        if now - self._shown < 0.25:
            return
        self._shown = now
        self.bar.n = t
        self.bar.set_postfix_str(f"{step} steps, {step / max(now - self._t0, 1e-9):.0f} steps/s",
                                 refresh=False)
        self.bar.refresh()

    def close(self, t: float, step: int) -> None:
        if self.bar is not None:
            self._shown = 0.0
            self.update(t, step)
            self.bar.close()


def run_simulation(sim: Simulation, output: str | Path, progress: bool | None = None
                   ) -> Path:
    """Step ``sim`` to ``run.end_time``, writing frames and probes to ``output``."""
    cfg = sim.config.run
    end = cfg.end_time
    eps = 1e-9 * end
    frame_dt = cfg.output_interval
    probe_dt = cfg.probe_interval or cfg.output_interval
    writer = RunWriter(output, sim)
    scheme = sim.scheme
    status = "completed"
    wall0 = _time.perf_counter()
    bar = _Progress(cfg.progress if progress is None else progress, end)
    try:
        scheme.initialise()
        limit = cfg.max_speed or scheme.speed_limit()
        check_state(sim, limit)
        writer.write_frame(sim, scheme.diagnostics())
        writer.write_probes(sim)
        n_frame, n_probe = 1, 1
        dt_sum = 0.0
        while sim.t < end - eps:
            if cfg.max_steps is not None and sim.step >= cfg.max_steps:
                status = f"stopped after max_steps = {cfg.max_steps}"
                break
            next_event = min(n_frame * frame_dt, n_probe * probe_dt, end)
            dt = cfg.dt if cfg.dt is not None else scheme.time_step()
            if not np.isfinite(dt) or dt <= 0:
                raise InstabilityError(
                    f"unstable at step {sim.step}, t = {sim.t:.6g} s: time step is {dt}",
                    step=sim.step, time=sim.t, particle=None, quantity="time step")
            dt = min(dt, next_event - sim.t)
            scheme.step(dt)
            sim.t = next_event if abs(sim.t + dt - next_event) <= eps else sim.t + dt
            sim.step += 1
            dt_sum += dt
            writer.add_step(sim.t, scheme.step_diagnostics())
            check_state(sim, limit)
            if sim.t >= n_probe * probe_dt - eps:
                writer.write_probes(sim)
                n_probe += 1
            if sim.t >= n_frame * frame_dt - eps or sim.t >= end - eps:
                writer.write_frame(sim, scheme.diagnostics())
                n_frame = int(np.floor(sim.t / frame_dt + 1e-6)) + 1
            bar.update(sim.t, sim.step)
    except InstabilityError as exc:
        writer.close(f"unstable: {exc}", steps=sim.step)
        bar.close(sim.t, sim.step)
        raise
    except BaseException as exc:
        writer.close(f"aborted: {type(exc).__name__}: {exc}", steps=sim.step)
        bar.close(sim.t, sim.step)
        raise
    bar.close(sim.t, sim.step)
    wall = _time.perf_counter() - wall0
    writer.close(status, steps=sim.step, mean_dt=dt_sum / max(sim.step, 1),
                 neighbor_builds=sim.neighbors.builds,
                 particle_steps_per_second=len(sim.particles) * sim.step / max(wall, 1e-9))
    return Path(output)


def run(config: Config | str | Path, output: str | Path | None = None,
        overrides: list[str] | dict | None = None, progress: bool | None = None,
        registry: Registry | None = None) -> xr.Dataset:
    """Run a simulation and return its output as an xarray Dataset (also on disk).

    ``config`` is a :class:`sphkit.engine.config.Config` or a path to a config file.
    """
    from sphkit.engine.config import load_config

    if not isinstance(config, Config):
        config = load_config(config, overrides=overrides, registry=registry)
    elif overrides:
        config = config.with_overrides(overrides, registry=registry)
    out = Path(output) if output is not None else default_output(config)
    sim = assemble(config, registry=registry)
    run_simulation(sim, out, progress=progress)
    return open_run(out)


def open_run(path: str | Path) -> xr.Dataset:
    """Load a run's netCDF file fully into memory (and close the file)."""
    with xr.open_dataset(path) as ds:
        return ds.load()
