"""File size and write time of a run's particle fields per encoding (zlib level, float32).

Runs the WCSPH dam break (examples/dam_break.toml, L/24 unless ``--dx``) uncompressed to
``--end`` s with a frame every ``--interval`` s, then writes the same frames again with each
encoding of :func:`sphkit.engine.output.particle_encoding` (a frame per chunk, synced after
each frame, as the run's writer does) and prints, per encoding, the size of the particle
fields, its change against uncompressed float64 and the write time per frame.

    python benchmarks/bench_output_size.py            # the table of docs/output.md
    python benchmarks/bench_output_size.py --end 0.2  # shorter
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

import netCDF4  # noqa: E402
import numpy as np  # noqa: E402

import sphkit  # noqa: E402
from sphkit.engine.output import FRAME_VARS, particle_encoding  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dam_break.toml"
ENCODINGS = [("float64", 0), ("float64", 1), ("float64", 4), ("float64", 6), ("float64", 9),
             ("float32", 0), ("float32", 1), ("float32", 4), ("float32", 9)]


def write(frames: dict[str, np.ndarray], path: Path, precision: str, level: int
          ) -> tuple[int, float]:
    """Write ``frames`` ({name: (time, particle) array}) with one encoding; (bytes of the
    file, seconds spent writing and syncing the frames)."""
    nt, n = next(iter(frames.values())).shape
    enc = particle_encoding(precision, level)
    with netCDF4.Dataset(path, "w", format="NETCDF4") as ds:
        ds.createDimension("time", None)
        ds.createDimension("particle", n)
        t = ds.createVariable("time", "f8", ("time",))
        vs = {k: ds.createVariable(k, dimensions=("time", "particle"), chunksizes=(1, n), **enc)
              for k in frames}
        ds.sync()
        t0 = time.perf_counter()
        for k in range(nt):
            t[k] = float(k)
            for name, var in vs.items():
                var[k, :] = frames[name][k]
            ds.sync()
        seconds = time.perf_counter() - t0
    return path.stat().st_size, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.146 / 24, help="particle spacing, m")
    ap.add_argument("--end", type=float, default=1.0, help="simulated time, s")
    ap.add_argument("--interval", type=float, default=0.01, help="s between frames")
    ap.add_argument("--source", help="an existing run file to re-encode instead of running")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(args.source) if args.source else Path(tmp) / "source.nc"
        if not args.source:
            sphkit.run(EXAMPLE, output=src, progress=False, overrides={
                "scene.dx": args.dx, "run.end_time": args.end,
                "run.output_interval": args.interval, "run.output_compression": 0})
        with netCDF4.Dataset(src) as nc:
            frames = {k: np.asarray(nc[k][:]) for k in FRAME_VARS if k in nc.variables}
        nt, n = next(iter(frames.values())).shape
        print(f"dam break, {n} particles, {nt} frames, fields {', '.join(frames)}; "
              f"netCDF4 {netCDF4.__version__}, HDF5 {netCDF4.__hdf5libversion__}")
        rows = []
        for precision, level in ENCODINGS:
            size, secs = write(frames, Path(tmp) / f"{precision}_{level}.nc", precision, level)
            rows.append((precision, level, size, secs))
        base = rows[0][2]
        print("| precision | zlib level | file | vs float64 uncompressed | write per frame |")
        print("|---|---|---|---|---|")
        for precision, level, size, secs in rows:
            print(f"| {precision} | {level or 'off'} | {size / 1e6:.2f} MB | "
                  f"{100 * (size / base - 1):+.0f} % | {1e3 * secs / nt:.2f} ms |")


if __name__ == "__main__":
    main()
