"""Cost of the health checks: particle-steps per second with the checks on and off.

Usage:  python benchmarks/bench_health.py [--cases dam_break dam_break_isph] [--repeats 5]
                                          [--steps 400] [--frame-every 20]

For each example (at its own resolution) the same stretch of steps is run with every check
at its default and with every check off, alternated (on, off, on, off ...), each in the same
process after a warm-up run, so the numba compile and cache load are outside the timing.
A frame (the checks' measurement, and the output write the checks do not change) is taken
about every ``--frame-every`` steps: 20 is about what the examples' output intervals give
for ISPH (the WCSPH dam break example takes ~260 steps a frame), so the figure is an upper
bound for WCSPH. Also printed:
the checks' own time per frame (HealthMonitor.check_frame) over a step's time, i.e. the cost
if a frame were written every step.

The machine's speed drifts; run it only on an idle machine (``uptime`` load below 1) and
read the ratios of neighbouring runs, not single timings.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from sphkit.engine.health import DEFAULTS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
OFF = {f"run.health.{c}": "off" for c in DEFAULTS}  # every check, disorder included


def one_run(case: str, health: bool, steps: int, frame_every: int, out: Path) -> dict:
    """Run ``steps`` steps of an example; returns particle-steps/s and the checks' time."""
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.runner import run_simulation

    cfg = load_config(EXAMPLES / f"{case}.toml",
                      overrides={"run.progress": False, "run.max_steps": steps,
                                 "run.end_time": 10.0, **({} if health else OFF)})
    sim = assemble(cfg)
    # a frame about every `frame_every` steps (of the first step's length; the adaptive step
    # changes as the flow develops, so the steps per frame are counted and printed)
    sim.scheme.initialise()
    dt = sim.scheme.time_step()
    cfg = load_config(EXAMPLES / f"{case}.toml",
                      overrides={"run.progress": False, "run.max_steps": steps,
                                 "run.end_time": 10.0,
                                 "run.output_interval": frame_every * dt,
                                 **({} if health else OFF)})
    sim = assemble(cfg)
    t0 = time.perf_counter()
    run_simulation(sim, out, progress=False)
    wall = time.perf_counter() - t0
    import netCDF4

    with netCDF4.Dataset(out) as nc:
        frames = len(nc.dimensions["time"])
    return {"pss": len(sim.particles) * sim.step / wall, "n": len(sim.particles),
            "step_ms": 1e3 * wall / sim.step, "per_frame": sim.step / max(frames - 1, 1)}


def frame_cost(case: str, repeats: int = 20) -> float:
    """Seconds of HealthMonitor.check_frame on the example's initial state."""
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.health import HealthMonitor

    sim = assemble(load_config(EXAMPLES / f"{case}.toml"))
    sim.scheme.initialise()
    mon = HealthMonitor(sim, sim.config.run.health)
    diag = sim.scheme.diagnostics()
    mon.check_frame(diag)
    t0 = time.perf_counter()
    for _ in range(repeats):
        mon.check_frame(diag)
    return (time.perf_counter() - t0) / repeats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["dam_break", "dam_break_isph"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--frame-every", type=int, default=20)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.nc"
        for case in args.cases:
            one_run(case, True, 10, args.frame_every, out)  # warm-up: compile, cache load
            one_run(case, False, 10, args.frame_every, out)
            on, off = [], []
            for _ in range(args.repeats):
                on.append(one_run(case, True, args.steps, args.frame_every, out))
                off.append(one_run(case, False, args.steps, args.frame_every, out))
            p_on = np.array([r["pss"] for r in on])
            p_off = np.array([r["pss"] for r in off])
            ratio = p_off / p_on  # > 1: the checks cost time
            step_ms = np.median([r["step_ms"] for r in off])
            fc = frame_cost(case)
            per_frame = np.median([r["per_frame"] for r in on])
            print(f"{case}: {on[0]['n']} particles, {args.steps} steps, a frame every "
                  f"{per_frame:.0f} steps (median), {args.repeats} alternated pairs")
            print("  particle-steps/s  checks on : " + ", ".join(f"{p:.3g}" for p in p_on))
            print("  particle-steps/s  checks off: " + ", ".join(f"{p:.3g}" for p in p_off))
            print("  cost of the checks per pair (off/on - 1): "
                  + ", ".join(f"{100 * (r - 1):+.1f}%" for r in ratio)
                  + f"; median {100 * (np.median(ratio) - 1):+.1f}%")
            print(f"  check_frame {1e3 * fc:.3f} ms against a step of {step_ms:.2f} ms: "
                  f"{100 * fc / (step_ms * 1e-3):.1f}% of a step if every step were a frame, "
                  f"{100 * fc / (step_ms * 1e-3) / args.frame_every:.2f}% at one frame "
                  f"in {args.frame_every}")


if __name__ == "__main__":
    main()
