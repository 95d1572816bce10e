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
from sphkit.engine.output_policy import OutputLock, lock_path
from sphkit.engine.runner import open_run

ENV = {**os.environ, "HDF5_USE_FILE_LOCKING": "FALSE"}
FIELDS = ("x", "y", "u", "v", "p", "rho")


#: the lengths the lattice lays at dx = 0.02 m for the example's column and tank (whole
#: spacings, so loading the config warns of no rounding and stderr holds only the error)
LATTICE = ("--set", "scene.column_width=0.14", "--set", "scene.column_height=0.3",
           "--set", "scene.tank_length=0.58", "--set", "scene.tank_height=0.36")


def _cmd(examples: Path, out: Path, *extra: str, python: tuple[str, ...] = ("-m", "sphkit.cli")
         ) -> list[str]:
    return [sys.executable, *python, "run", str(examples / "dam_break.toml"), "-o", str(out),
            "--no-progress", "--set", "scene.dx=0.02", "--set", "run.end_time=50",
            "--set", "run.output_interval=0.005", *LATTICE, *extra]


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
    for name in FIELDS:  # an unwritten value reads as NaN or netCDF's fill value 9.97e36
        values = ds[name].values
        assert np.isfinite(values).all() and (np.abs(values) < 1e30).all(), name
    assert (ds.rho.values > 0).all()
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


@pytest.mark.parametrize("route", ["room check", "write fails", "frame write fails"])
def test_a_file_size_limit_leaves_a_readable_file_and_a_clear_error(examples, tmp_path,
                                                                    route):
    """``ulimit -f``: either sphkit sees there is no room for the next frame, or (the room
    check defeated) a write fails with EFBIG: with the restart state (the default) its disk
    reservation is refused first, without it the frame write itself fails and the
    superblock is restored; SIGXFSZ must not kill the process."""
    out = tmp_path / "run.nc"
    limit = 1_200_000 if route == "room check" else 400_000
    if route == "room check":
        python = ("-m", "sphkit.cli")
    else:
        python = ("-c", "import sys, sphkit.engine.output as o; o.ROOM_MARGIN = -(1 << 40); "
                        "from sphkit.cli import main; sys.exit(main(sys.argv[1:]))")
    extra = ("--set", "run.restart=off") if route == "frame write fails" else ()

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

    res = subprocess.run(_cmd(examples, out, *extra, python=python), env=ENV,
                         capture_output=True, text=True, preexec_fn=cap, timeout=300)
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("sphkit: error: ")
    want = "no room for frame" if route == "room check" else "failed"
    assert want in res.stderr and "complete frames" in res.stderr and str(out) in res.stderr
    assert out.stat().st_size <= limit
    n = assert_complete_frames_sound(out)
    assert n >= 5
    assert f"keeps {n} complete frames" in res.stderr
    assert not lock_path(out).exists()


@pytest.mark.slow
def test_fifty_random_kills_never_present_a_half_frame(examples, tmp_path):
    """SIGKILL, SIGINT, SIGTERM or a file-size limit, at a random time, 50 times: every
    time the file opens, every complete frame reads whole, and no half frame is data."""
    rng = random.Random(int.from_bytes(os.urandom(4), "little"))
    modes = ["SIGKILL", "SIGINT", "SIGTERM", "size limit"]
    seen: dict[str, int] = dict.fromkeys(modes, 0)
    for i in range(50):
        mode = modes[i % 4] if i < 4 else rng.choice(modes)
        seen[mode] += 1
        out = tmp_path / f"run{i:02d}.nc"
        where = f"repeat {i}, {mode}"
        if mode == "size limit":
            limit = rng.randrange(400_000, 1_500_000)
            margin = rng.random() < 0.5  # half the time the room check is defeated
            python = (("-m", "sphkit.cli") if margin else
                      ("-c", "import sys, sphkit.engine.output as o; o.ROOM_MARGIN = "
                             "-(1 << 40); from sphkit.cli import main; "
                             "sys.exit(main(sys.argv[1:]))"))

            def cap(limit=limit):
                resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))

            res = subprocess.run(_cmd(examples, out, python=python), env=ENV, timeout=600,
                                 capture_output=True, text=True, preexec_fn=cap)
            assert res.returncode == 2, (where, res.stderr)
            assert "complete frames" in res.stderr, where
        else:
            proc = _start(_cmd(examples, out), out)
            time.sleep(rng.uniform(0.0, 1.5))
            proc.send_signal(getattr(signal, mode))
            code = proc.wait(120)
            want = {"SIGKILL": -signal.SIGKILL, "SIGINT": 130, "SIGTERM": 143}[mode]
            assert code == want, (where, proc.stderr.read().decode())
        n = assert_complete_frames_sound(out)
        with netCDF4.Dataset(out) as nc:
            status = nc.status
        if mode in ("SIGINT", "SIGTERM"):
            assert status.startswith("interrupted at t = ") and f"({mode})" in status, where
            assert f"{n} complete frames" in status, where
        if mode == "SIGKILL":
            assert status == "running", where
            assert lock_path(out).exists(), where  # left behind; the next run takes it over
            with pytest.warns(RuntimeWarning, match="stale lock"):
                OutputLock(out).acquire().release()
        assert not lock_path(out).exists(), where
        out.unlink()
    assert all(seen.values()), seen


def test_sigint_stops_a_study_without_writing_its_dataset(examples, tmp_path):
    """A study run in this process (processes = 0): the interrupted case ends at a frame
    boundary, the study stops (exit 130), no dataset is written and no lock is left."""
    study = tmp_path / "s.toml"
    study.write_text(f'base = "{(examples / "dam_break.toml").as_posix()}"\n'
                     'processes = 0\nnames = ["a", "b"]\n[plot]\nenabled = false\n'
                     '[overrides]\n"scene.dx" = 0.02\n"run.end_time" = 50.0\n'
                     '"run.output_interval" = 0.005\n'
                     '[vary]\n"scheme.artificial_viscosity" = [0.1, 0.2]\n')
    out = tmp_path / "s.nc"
    case = tmp_path / "s_cases" / "000_a.nc"
    cmd = [sys.executable, "-m", "sphkit.cli", "compare", str(study), "-o", str(out), "-q"]
    proc = _start(cmd, case)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(60) == 130
    assert "run interrupted by SIGINT" in proc.stderr.read().decode()
    assert not out.exists() and not lock_path(out).exists() and not lock_path(case).exists()
    assert assert_complete_frames_sound(case) >= 1
    assert not (tmp_path / "s_cases" / "001_b.nc").exists()
