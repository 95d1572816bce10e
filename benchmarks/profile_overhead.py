"""What the run profile costs, off and on, as a share of a step of the dam break.

Usage: python benchmarks/profile_overhead.py [--scheme wcsph|isph] [--dx 0.0060833333]
                                             [--steps 200]

A profiled run of the example gives the marks per step (the profile's entries) and the
time per step; the cost of one mark is timed alone, best of several repeats of a million
calls: off, ``Scheme.ran`` with no trace and no profile plus the runner's ``if mark`` test;
on, ``Scheme.ran`` calling ``StageProfile.enter``. The share is marks per step x cost per
mark / time per step. On a loaded machine the step time is longer and the share smaller than
on an idle one: read the figures as an indication.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"wcsph": ROOT / "examples" / "dam_break.toml",
            "isph": ROOT / "examples" / "dam_break_isph.toml"}


def per_call(fn, calls: int = 1_000_000, repeats: int = 5) -> float:
    """Best seconds per call of ``fn()`` over ``repeats`` loops of ``calls`` calls."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def main() -> None:
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.profile import StageProfile
    from sphkit.engine.runner import run_simulation

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", choices=sorted(EXAMPLES), default="wcsph")
    ap.add_argument("--dx", type=float)
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    over = {"run.progress": False, "run.max_steps": args.steps}
    if args.dx:
        over["scene.dx"] = args.dx
    with tempfile.TemporaryDirectory() as tmp:
        warm = load_config(EXAMPLES[args.scheme], overrides={**over, "run.max_steps": 3})
        run_simulation(assemble(warm), f"{tmp}/warm.nc")
        cfg = load_config(EXAMPLES[args.scheme], overrides=over)
        sim = assemble(cfg)
        run_simulation(sim, f"{tmp}/run.nc", profile=True)
    prof = sim.scheme.profile.summary
    steps = prof["steps"]
    marks = sum(s["entries"] for s in prof["sections"]) / steps
    step_s = prof["total_s"] / steps
    sc = sim.scheme
    stage = sc.pipeline[0].name
    sc.profile = None
    sc.trace = None
    mark = None

    def off():
        sc.ran(stage)
        if mark:
            mark(stage)

    t_off = per_call(off)
    sc.profile = StageProfile()
    t_on = per_call(lambda: sc.ran(stage))
    print(f"{args.scheme}, {len(sim.particles)} particles, {steps} steps: {marks:.1f} marks per "
          f"step, {1e3 * step_s:.3f} ms per step (loaded machine: an indication only)")
    for name, t in (("off", t_off), ("on", t_on)):
        print(f"  profile {name}: {1e9 * t:.0f} ns per mark -> {100 * marks * t / step_s:.4f} % "
              "of a step")


if __name__ == "__main__":
    main()
