"""Peak memory of exporting and plotting a large run: a 50k-particle, 200-frame run file
(written by sphkit's own RunWriter from an assembled, never stepped hydrostatic tank with
synthetic frames), then ``sphkit export --vtk``, ``sphkit plot`` (three snapshots) and
``sphkit plot --animate`` each in a child process, whose peak resident set size is printed
beside the size of the file's particle fields (what loading them whole would take).

Must stay under 2 GB for each. A benchmark, not a test: it prints its figures.

Usage::

    python benchmarks/bench_export_memory.py                 # 50k particles, 200 frames
    python benchmarks/bench_export_memory.py --dx 0.01 --frames 20   # a quick look
    python benchmarks/bench_export_memory.py --keep DIR       # keep the files in DIR
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 2 * 1024**3  # bytes


def write_run(path: Path, dx: float, frames: int) -> tuple[int, int]:
    """A hydrostatic tank (1 m x 0.5 m at spacing ``dx``, m) with ``frames`` synthetic frames
    (fluid drifting, random velocities and pressures); returns (particles, bytes of the
    particle fields on (time, particle))."""
    import numpy as np

    from sphkit.api.particles import FLUID
    from sphkit.engine.assembly import assemble
    from sphkit.engine.config import load_config
    from sphkit.engine.output import RunWriter

    cfg = load_config(ROOT / "examples" / "hydrostatic_tank.toml",
                      overrides={"scene.dx": dx, "run.progress": False})
    sim = assemble(cfg)
    ps = sim.particles
    fluid = ps.kind == FLUID
    x0 = ps.pos.copy()
    rng = np.random.default_rng(0)
    w = RunWriter(path, sim)
    for k in range(frames):
        sim.t = 0.01 * k
        ps.pos[fluid] = x0[fluid] + [0.001 * np.sin(0.1 * k), 0.0]
        ps.vel[fluid] = rng.normal(scale=0.1, size=(int(fluid.sum()), 2))
        ps.p[:] = rng.uniform(0.0, 5000.0, len(ps))
        w.write_frame(sim, {})
    w.close("completed", steps=frames)
    return len(ps), len(ps) * frames * 8 * len(w.frame_vars)


def peak_rss(cmd: list[str]) -> tuple[int, float]:
    """Run ``cmd``; return its peak resident set size (bytes) and wall time (s). This
    process imports nothing heavy: a forked child's peak counts its parent's pages."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed with status {proc.returncode}")
    return usage.ru_maxrss * 1024, time.perf_counter() - t0  # ru_maxrss is in KiB on Linux


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.0032, help="spacing, m (0.0032: ~51k)")
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--keep", help="directory for the files (default: a temporary one)")
    ap.add_argument("--write-only", metavar="PATH", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.write_only:
        n, field_bytes = write_run(Path(args.write_only), args.dx, args.frames)
        print(f"{n} {field_bytes}")
        return
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(args.keep or tmp)
        d.mkdir(parents=True, exist_ok=True)
        run = d / "big.nc"
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, __file__, "--dx", str(args.dx), "--frames",
                              str(args.frames), "--write-only", str(run)], check=True,
                             capture_output=True, text=True).stdout.split()
        n, field_bytes = int(out[-2]), int(out[-1])
        print(f"run file: {n} particles, {args.frames} frames, "
              f"{run.stat().st_size / 1e6:.0f} MB on disk, particle fields "
              f"{field_bytes / 1e6:.0f} MB if loaded whole (written in "
              f"{time.perf_counter() - t0:.0f} s)")
        sk = [sys.executable, "-m", "sphkit.cli"]
        stages = {
            "export --vtk": [*sk, "export", str(run), "--vtk", "-d", str(d / "vtk"),
                             "--no-progress"],
            "plot (3 snapshots)": [*sk, "plot", str(run), "-d", str(d)],
            "plot --animate (gif)": [*sk, "plot", str(run), "--animate", str(d / "big.gif"),
                                     "--dpi", "60"],
        }
        worst = 0
        for label, cmd in stages.items():
            rss, wall = peak_rss(cmd)
            worst = max(worst, rss)
            print(f"{label:22s} peak RSS {rss / 1e6:7.0f} MB   ({wall:.0f} s wall)")
        verdict = "under" if worst < LIMIT else "OVER"
        print(f"largest peak RSS {worst / 1e6:.0f} MB: {verdict} the 2 GB bound")


if __name__ == "__main__":
    main()
