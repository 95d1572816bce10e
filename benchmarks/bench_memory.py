"""Resident memory of a long run: flat, or growing with what is written?

Usage:  python benchmarks/bench_memory.py [--dx 0.0021] [--frames 600] [--default-cache]

The WCSPH dam break (examples/dam_break.toml) at ``--dx`` (0.0021 m gives about 12k
particles) with a fixed time step and a frame every step, for ``--frames`` frames, after a
short warm-up run in the same process (so numba's compilation or cache load is outside the
figures). The resident set (VmRSS of /proc/self/status) is sampled every 50 ms while the run
writes; printed: RSS at the start of the run, at its end, the peak, and the bytes written.
``--default-cache`` leaves netCDF's default per-variable chunk cache (sphkit sizes each
variable's cache to one chunk), to show what the sizing buys.

Linux only (/proc). A benchmark, not a test: the figures depend on the netCDF and HDF5
builds and on the allocator.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def rss_mib() -> float:
    """This process's resident set size, MiB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


class Sampler(threading.Thread):
    """Samples the RSS every ``interval`` seconds until stopped; keeps the peak."""

    def __init__(self, interval: float = 0.05) -> None:
        super().__init__(daemon=True)
        self.interval = interval
        self.peak = rss_mib()
        self._stop_event = threading.Event()

    def run(self) -> None:
        while not self._stop_event.wait(self.interval):
            self.peak = max(self.peak, rss_mib())

    def stop(self) -> float:
        self._stop_event.set()
        self.join()
        return self.peak


def run(dx: float, frames: int, out: Path) -> tuple[int, int]:
    """One run of ``frames`` frames (one a step); returns (particles, steps)."""
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.runner import run_simulation

    dt = 1e-5
    cfg = load_config(EXAMPLES / "dam_break.toml", overrides={
        "scene.dx": dx, "run.dt": dt, "run.output_interval": dt,
        "run.end_time": dt * frames, "run.progress": False})
    sim = assemble(cfg)
    run_simulation(sim, out, progress=False, overwrite=True)
    return len(sim.particles), sim.step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.0021, help="particle spacing, m")
    ap.add_argument("--frames", type=int, default=600, help="frames written (one per step)")
    ap.add_argument("--default-cache", action="store_true",
                    help="keep netCDF's default per-variable chunk cache")
    args = ap.parse_args()
    if args.default_cache:
        import sphkit.engine.output as output

        output._size_chunk_cache = lambda var: None
    with tempfile.TemporaryDirectory() as tmp:
        run(args.dx, 3, Path(tmp) / "warm.nc")
        start = rss_mib()
        sampler = Sampler()
        sampler.start()
        t0 = time.perf_counter()
        n, steps = run(args.dx, args.frames, Path(tmp) / "long.nc")
        wall = time.perf_counter() - t0
        peak = sampler.stop()
        end = rss_mib()
        size = (Path(tmp) / "long.nc").stat().st_size
    cache = "netCDF default" if args.default_cache else "sized to one chunk (sphkit)"
    print(f"{n} particles, {steps} steps, {args.frames + 1} frames, {size / 1e6:.0f} MB "
          f"written in {wall:.0f} s; chunk cache {cache}")
    print(f"RSS start {start:.0f} MiB, end {end:.0f} MiB ({end - start:+.0f}), "
          f"peak {peak:.0f} MiB ({peak - start:+.0f})")


if __name__ == "__main__":
    main()
