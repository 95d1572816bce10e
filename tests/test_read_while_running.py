"""A run file opens while sphkit writes it, in readers that never heard of
HDF5_USE_FILE_LOCKING: sphkit's processes turn HDF5's file lock off before HDF5 loads, and a
writer that does not lock lets even a locking reader open the file (netCDF4 1.7.5 with HDF5
2.2.0). The control: a writer told to lock (HDF5_USE_FILE_LOCKING=TRUE) keeps a plain reader
out, and warns that it does."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux",
                                reason="HDF5's file locking measured on Linux only")

#: the environment of the writer and the readers: no HDF5_USE_FILE_LOCKING at all
#: (tests/conftest.py sets it for this process)
BARE = {k: v for k, v in os.environ.items() if k != "HDF5_USE_FILE_LOCKING"}


def _frames(out: Path) -> int:
    try:
        with netCDF4.Dataset(out) as nc:
            return int(nc.frames_complete)
    except (OSError, AttributeError, RuntimeError):
        return 0


def _writer(examples: Path, out: Path, env: dict) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "sphkit.cli", "run", str(examples / "dam_break.toml"), "-o",
           str(out), "--no-progress", "--set", "scene.dx=0.0146", "--set",
           "scene.tank_height=0.3504", "--set", "run.end_time=50", "--set",
           "run.output_interval=0.005"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while proc.poll() is None and time.time() < deadline and _frames(out) < 2:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()
    assert out.with_name(out.name + ".lock").exists()  # the run is still writing
    return proc


def _again(cmd: list[str], attempts: int = 3) -> subprocess.CompletedProcess:
    """Run ``cmd`` (a reader, without HDF5_USE_FILE_LOCKING) until it exits 0, at most
    ``attempts`` times: a read that overlaps the writer's sync of a frame can fail, and
    docs/output.md tells a reader to read again (a locked file fails every attempt)."""
    for _ in range(attempts):
        res = subprocess.run(cmd, env=BARE, capture_output=True, text=True, timeout=300)
        if res.returncode == 0:
            break
        time.sleep(0.2)
    return res


def _read(code: str, out: Path) -> subprocess.CompletedProcess:
    return _again([sys.executable, "-c", code, str(out)])


PLAIN = "import sys, netCDF4; print(netCDF4.Dataset(sys.argv[1]).frames_complete)"
XARRAY = "import sys, xarray; print(xarray.open_dataset(sys.argv[1]).sizes['time'])"
# netCDF4 loads HDF5 (with its lock on) before sphkit is imported: sphkit's reader must
# still open the file, because the writer holds no lock
OPEN_RUN = ("import sys, netCDF4, sphkit; ds = sphkit.open_run(sys.argv[1]); "
            "print(ds.sizes['time'], int(ds.attrs['frames_complete']))")


def test_readers_without_the_variable_open_a_file_being_written(examples, tmp_path):
    """netCDF4, xarray, sphkit.open_run (netCDF4 imported first), sphkit probe and sphkit
    export, none with HDF5_USE_FILE_LOCKING, read the complete frames of a running run."""
    out = tmp_path / "run.nc"
    proc = _writer(examples, out, BARE)
    try:
        for code in (PLAIN, XARRAY, OPEN_RUN):
            res = _read(code, out)
            assert res.returncode == 0, (code, res.stderr)
            assert int(res.stdout.split()[0]) >= 2
        n, counted = (int(v) for v in _read(OPEN_RUN, out).stdout.split())
        # only complete frames: the file is read while the writer commits, so the counter
        # can be one frame ahead of the time axis read a moment before it (seen: 78 of 79
        # in CI), never behind it
        assert 2 <= n <= counted
        res = _again([sys.executable, "-m", "sphkit.cli", "probe", str(out), "--probe",
                      "point", "--set", "points=[[0.05, 0.05]]"])
        assert res.returncode == 0, res.stderr
        assert len(res.stdout.strip().splitlines()) >= 3  # header and >= 2 frames
        vtk = tmp_path / "vtk"
        res = _again([sys.executable, "-m", "sphkit.cli", "export", str(out), "--vtk", "-d",
                      str(vtk), "--no-progress", "--overwrite"])
        assert res.returncode == 0, res.stderr
        assert len(list(vtk.glob("*.vtu"))) >= 2
    finally:
        proc.send_signal(signal.SIGINT)
        code = proc.wait(120)
        stderr = proc.stderr.read().decode()
        assert code == 130, stderr[-3000:]  # the writer's own account if it stopped otherwise
    assert "HDF5 locks" not in stderr


def test_a_writer_that_locks_keeps_plain_readers_out_and_says_so(examples, tmp_path):
    out = tmp_path / "locked.nc"
    proc = _writer(examples, out, {**BARE, "HDF5_USE_FILE_LOCKING": "TRUE"})
    try:
        res = _read(PLAIN, out)  # three attempts, every one refused
        assert res.returncode != 0 and "HDF error" in res.stderr
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(120) == 130
    stderr = proc.stderr.read().decode()
    assert "RuntimeWarning: HDF5 locks" in stderr and "HDF5_USE_FILE_LOCKING=FALSE" in stderr


def test_sphkit_leaves_an_explicit_choice_of_the_variable_alone():
    code = "import os, sphkit; print(os.environ['HDF5_USE_FILE_LOCKING'])"
    for given, expected in ((None, "FALSE"), ("TRUE", "TRUE")):
        env = dict(BARE) if given is None else {**BARE, "HDF5_USE_FILE_LOCKING": given}
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=60)
        assert res.stdout.strip() == expected
