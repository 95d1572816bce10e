"""Interrupted runs: SIGINT and SIGTERM end at a frame boundary, a frame cut short is never
presented as data, and a file-size limit leaves a readable file and a clear error."""

import os
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest

import sphkit
from sphkit.engine.output import COMPLETE
from sphkit.engine.output_policy import lock_path
from sphkit.engine.runner import open_run

ENV = {**os.environ, "HDF5_USE_FILE_LOCKING": "FALSE"}
FIELDS = ("x", "y", "u", "v", "p", "rho")


def _cmd(examples: Path, out: Path, *extra: str, python: tuple[str, ...] = ("-m", "sphkit.cli")
         ) -> list[str]:
    return [sys.executable, *python, "run", str(examples / "dam_break.toml"), "-o", str(out),
            "--no-progress", "--set", "scene.dx=0.02", "--set", "run.end_time=50",
            "--set", "run.output_interval=0.005", *extra]


def _frames_on_disk(out: Path) -> int:
    """frames_complete of a file being written (0 while it cannot be read)."""
    try:
        with netCDF4.Dataset(out) as nc:
            return int(nc.frames_complete)
    except (OSError, AttributeError, RuntimeError):
        return 0


def _start(cmd: list[str], out: Path, frames: int = 1, **kw) -> subprocess.Popen:
    """Start a run and wait until ``frames`` frames are complete on disk."""
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            **kw)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline and _frames_on_disk(out) < frames:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()
    return proc


def assert_complete_frames_sound(out: Path) -> int:
    """open_run presents only complete frames, each with finite fields on every particle;
    returns how many."""
    ds = open_run(out)
    n = ds.sizes["time"]
    with netCDF4.Dataset(out) as nc:
        assert n == int(nc.frames_complete) <= len(nc.dimensions["time"])
    assert n >= 1
    for name in FIELDS:
        assert np.isfinite(ds[name].values).all(), name
    assert np.all(np.diff(ds.time.values) > 0)
    if "probe_time" in ds.dims:
        assert np.isfinite(ds.probe_time.values).all()
    return n


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_ends_the_run_at_a_frame_boundary(examples, tmp_path, sig, code):
    out = tmp_path / "run.nc"
    proc = _start(_cmd(examples, out), out)
    time.sleep(random.uniform(0.0, 1.0))
    proc.send_signal(sig)
    assert proc.wait(60) == code
    err = proc.stderr.read().decode()
    name = signal.Signals(sig).name
    assert f"run interrupted by {name} at t = " in err and "complete frames" in err
    n = assert_complete_frames_sound(out)
    with netCDF4.Dataset(out) as nc:
        assert nc.status.startswith("interrupted at t = ") and f"({name})" in nc.status
        assert len(nc.dimensions["time"]) == n  # nothing half-written at a clean stop
        t_stop = float(nc.status.split("t = ")[1].split(" s")[0])
        assert t_stop >= float(nc["time"][n - 1]) - 1e-9
    assert not lock_path(out).exists()


def test_a_half_written_last_frame_is_not_presented(examples, tmp_path):
    """A frame appended after the last commit (as a kill in the middle of a frame leaves it:
    time and x written, the rest not) is cut by open_run."""
    out = tmp_path / "run.nc"
    cfg = sphkit.load_config(examples / "dam_break.toml", overrides={
        "scene.dx": 0.02, "run.end_time": 0.02, "run.output_interval": 0.01,
        "run.progress": False})
    full = sphkit.run(cfg, output=out)
    with netCDF4.Dataset(out, "a") as nc:
        k = len(nc.dimensions["time"])
        nc["time"][k] = 0.03
        nc["x"][k, :] = 1.0
        nc["probe_time"][len(nc.dimensions["probe_time"])] = 0.03
        assert len(nc.dimensions["time"]) == k + 1
    ds = open_run(out)
    assert ds.sizes["time"] == full.sizes["time"] == k
    assert ds.sizes["probe_time"] == full.sizes["probe_time"]
    np.testing.assert_array_equal(ds.x.values, full.x.values)
    assert all(a in ds.attrs for a in COMPLETE.values())


@pytest.mark.parametrize("route", ["room check", "write fails"])
def test_a_file_size_limit_leaves_a_readable_file_and_a_clear_error(examples, tmp_path,
                                                                    route):
    """``ulimit -f``: either sphkit sees there is no room for the next frame, or (the room
    check defeated) the write itself fails with EFBIG; SIGXFSZ must not kill the process."""
    out = tmp_path / "run.nc"
    limit = 600_000 if route == "room check" else 400_000
    if route == "room check":
        python = ("-m", "sphkit.cli")
    else:
        python = ("-c", "import sys, sphkit.engine.output as o; o.ROOM_MARGIN = -(1 << 40); "
                        "from sphkit.cli import main; sys.exit(main(sys.argv[1:]))")

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

    res = subprocess.run(_cmd(examples, out, python=python), env=ENV, capture_output=True,
                         text=True, preexec_fn=cap, timeout=300)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("sphkit: error: ")
    want = "no room for frame" if route == "room check" else "failed"
    assert want in res.stderr and "complete frames" in res.stderr and str(out) in res.stderr
    assert out.stat().st_size <= limit
    n = assert_complete_frames_sound(out)
    assert n >= 5
    assert f"keeps {n} complete frames" in res.stderr
    assert not lock_path(out).exists()
