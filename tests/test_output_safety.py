"""Nothing lost: an existing output is refused unless asked, never the config or a file
sphkit did not write, and two runs on one path (the lock)."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest
import xarray as xr

import sphkit
from sphkit.api.errors import InstabilityError, OutputError
from sphkit.cli import main
from sphkit.engine.output_policy import OutputLock, check_output, lock_path

QUICK = {"run.end_time": 0.02, "run.output_interval": 0.01, "scene.dx": 0.02,
         "run.progress": False}


def quick(examples, **extra):
    return sphkit.load_config(examples / "dam_break.toml", overrides={**QUICK, **extra})


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# -- refusing an existing output ----------------------------------------------------------
def test_existing_run_is_refused_and_left_as_it_was(examples, tmp_path):
    out = tmp_path / "db.nc"
    sphkit.run(quick(examples), output=out)
    before = out.read_bytes()
    with pytest.raises(OutputError) as info:
        sphkit.run(quick(examples, **{"run.end_time": 0.01}), output=out)
    msg = str(info.value)
    assert str(out) in msg and "exists" in msg
    assert "--overwrite" in msg and "run.overwrite = true" in msg
    assert out.read_bytes() == before
    assert not lock_path(out).exists()


def test_overwrite_argument_and_config_key_replace_an_sphkit_run(examples, tmp_path):
    out = tmp_path / "db.nc"
    sphkit.run(quick(examples), output=out)
    ds = sphkit.run(quick(examples, **{"run.end_time": 0.01}), output=out, overwrite=True)
    np.testing.assert_allclose(ds.time.values, [0.0, 0.01])
    ds = sphkit.run(quick(examples, **{"run.overwrite": True}), output=out)
    np.testing.assert_allclose(ds.time.values, [0.0, 0.01, 0.02])
    assert ds.attrs["status"] == "completed"


def test_cli_refuses_then_overwrites(examples, tmp_path, capsys):
    out = tmp_path / "cli.nc"
    args = ["run", str(examples / "dam_break.toml"), "-o", str(out), "--no-progress",
            *[f"--set={k}={v}" for k, v in QUICK.items() if k != "run.progress"]]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphkit: error: output ") and "--overwrite" in err
    assert main([*args, "--overwrite"]) == 0


def test_a_run_never_writes_over_its_config(examples, tmp_path, capsys):
    cfg = tmp_path / "db.toml"
    shutil.copy(examples / "dam_break.toml", cfg)
    text = cfg.read_text()
    sets = [f"--set={k}={v}" for k, v in QUICK.items() if k != "run.progress"]
    assert main(["run", str(cfg), "-o", str(cfg), "--overwrite", "--no-progress", *sets]) == 2
    err = capsys.readouterr().err
    assert "own config file" in err and str(cfg) in err
    # the same through run.output, by another spelling of the path
    other = f"--set=run.output={tmp_path}/./db.toml"
    assert main(["run", str(cfg), "--overwrite", "--no-progress", other, *sets]) == 2
    assert "own config file" in capsys.readouterr().err
    assert cfg.read_text() == text


@pytest.mark.parametrize("kind", ["text", "foreign netCDF"])
def test_a_file_sphkit_did_not_write_is_refused_even_with_overwrite(examples, tmp_path, kind):
    out = tmp_path / "data.nc"
    if kind == "text":
        out.write_text("a week of lab notes\n")
    else:
        xr.Dataset({"depth": ("x", np.arange(3.0))}, attrs={"title": "survey"}).to_netcdf(out)
    before = out.read_bytes()
    with pytest.raises(OutputError) as info:
        sphkit.run(quick(examples), output=out, overwrite=True)
    msg = str(info.value)
    assert str(out) in msg and "not a netCDF file written by sphkit" in msg
    assert "even with overwrite" in msg
    assert out.read_bytes() == before


def test_a_directory_is_refused(examples, tmp_path):
    with pytest.raises(OutputError, match="is a directory"):
        sphkit.run(quick(examples), output=tmp_path, overwrite=True)


# -- the lock ------------------------------------------------------------------------------
def test_lock_is_removed_after_a_run_that_fails(examples, tmp_path):
    out = tmp_path / "bad.nc"
    cfg = quick(examples, **{"run.dt": 2e-3, "run.end_time": 0.5, "run.output_interval": 0.004})
    with pytest.raises(InstabilityError):
        sphkit.run(cfg, output=out)
    assert not lock_path(out).exists()
    with netCDF4.Dataset(out) as nc:
        assert nc.status.startswith("unstable")


def test_second_run_on_a_path_refuses_naming_the_first(examples, tmp_path):
    """A real first run in a subprocess holds the path; the second names its pid and host."""
    out = tmp_path / "long.nc"
    cmd = [sys.executable, "-m", "sphkit.cli", "run", str(examples / "dam_break.toml"),
           "-o", str(out), "--no-progress", "--set", "scene.dx=0.02",
           "--set", "run.end_time=50", "--set", "run.output_interval=0.01"]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        while not out.exists() and first.poll() is None and time.time() < deadline:
            time.sleep(0.1)
        assert out.exists(), first.stderr.read().decode()
        with pytest.raises(OutputError) as info:
            sphkit.run(quick(examples), output=out, overwrite=True)
        msg = str(info.value)
        assert f"pid {first.pid} on host {socket.gethostname()}" in msg
        assert "being written by another sphkit run" in msg and "started" in msg
    finally:
        first.send_signal(signal.SIGINT)
        code = first.wait(60)
    assert code == 130
    assert not lock_path(out).exists()  # the first run removed its lock as it ended


def test_lock_of_a_live_process_is_respected_and_a_stale_one_taken_over(examples, tmp_path):
    out = tmp_path / "db.nc"
    lock = lock_path(out)
    lock.write_text(json.dumps({"pid": os.getppid(), "host": socket.gethostname(),
                                "start": "2026-01-01T00:00:00+00:00", "what": "sphkit run"}))
    with pytest.raises(OutputError, match=f"pid {os.getppid()} on host"):
        sphkit.run(quick(examples), output=out)
    assert not out.exists()
    dead = _dead_pid()
    lock.write_text(json.dumps({"pid": dead, "host": socket.gethostname(),
                                "start": "2026-01-01T00:00:00+00:00", "what": "sphkit run"}))
    with pytest.warns(RuntimeWarning, match=f"stale lock .*pid {dead}"):
        ds = sphkit.run(quick(examples), output=out)
    assert ds.attrs["status"] == "completed"
    assert not lock.exists()


def test_lock_of_another_host_or_unreadable_is_not_taken_over(tmp_path):
    out = tmp_path / "db.nc"
    lock_path(out).write_text(json.dumps({"pid": _dead_pid(), "host": "elsewhere",
                                          "start": "2026-01-01T00:00:00+00:00"}))
    with pytest.raises(OutputError, match="on host elsewhere"):
        OutputLock(out).acquire()
    lock_path(out).write_text("")
    with pytest.raises(OutputError, match="cannot be read; .* delete the lock file"):
        OutputLock(out).acquire()


# -- the study dataset ---------------------------------------------------------------------
def test_study_dataset_refused_before_any_case_runs_and_overwritten_on_request(examples,
                                                                             tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f'base = "{(examples / "dam_break.toml").as_posix()}"\n'
                     'processes = 0\n[plot]\nenabled = false\n'
                     '[overrides]\n"scene.dx" = 0.02\n"run.end_time" = 0.01\n'
                     '"run.output_interval" = 0.01\n'
                     '[vary]\n"scheme.artificial_viscosity" = [0.1, 0.2]\n')
    out = tmp_path / "s.nc"
    sphkit.compare(study, output=out, progress=False)
    cases = sorted((tmp_path / "s_cases").glob("*.nc"))
    stamps = [out.stat().st_mtime_ns, *[c.stat().st_mtime_ns for c in cases]]
    with pytest.raises(OutputError) as info:
        sphkit.compare(study, output=out, progress=False)
    assert str(out) in str(info.value) and "--overwrite" in str(info.value)
    assert [out.stat().st_mtime_ns, *[c.stat().st_mtime_ns for c in cases]] == stamps
    ds = sphkit.compare(study, output=out, progress=False, overwrite=True)
    assert ds.attrs["summary"].startswith("2 cases: 2 completed")
    # a case file that is not sphkit's is refused before anything runs, even with overwrite
    cases[1].write_text("not a run")
    kept = cases[0].stat().st_mtime_ns
    with pytest.raises(OutputError, match="1 case files .* not a netCDF file written by"):
        sphkit.compare(study, output=out, progress=False, overwrite=True)
    assert cases[0].stat().st_mtime_ns == kept and cases[1].read_text() == "not a run"
    assert not lock_path(out).exists()


def test_open_run_of_a_file_held_by_a_run_says_how_to_read_it(tmp_path):
    """A file that HDF5 will not open while its lock file says a run writes it: the error
    names the run and HDF5_USE_FILE_LOCKING (the bare netCDF error says neither)."""
    out = tmp_path / "busy.nc"
    out.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))  # as unreadable as a locked file
    with OutputLock(out):
        with pytest.raises(OutputError) as info:
            sphkit.open_run(out)
        assert "HDF5_USE_FILE_LOCKING=FALSE" in str(info.value)
        assert f'"pid": {os.getpid()}' in str(info.value)
    with pytest.raises(OSError):  # no lock: the error is netCDF's own
        sphkit.open_run(out)


def test_an_unwritable_location_is_a_clear_error(examples, tmp_path):
    """The output's directory cannot be made (a file stands in its place): an OutputError,
    not a traceback, and the file in the way is untouched."""
    (tmp_path / "notes").write_text("keep me")
    with pytest.raises(OutputError, match="cannot be written: its directory cannot be made"):
        sphkit.run(quick(examples), output=tmp_path / "notes" / "db.nc")
    assert (tmp_path / "notes").read_text() == "keep me"


def test_a_file_still_being_created_under_a_lock_is_refused_for_the_lock(tmp_path):
    """The first run has created its file but not yet its attributes: the second is told
    about the run holding the path, not that the file is not sphkit's."""
    out = tmp_path / "db.nc"
    out.write_bytes(b"\x89HDF\r\n\x1a\n")  # half-made
    lock_path(out).write_text(json.dumps({"pid": os.getppid(), "host": socket.gethostname(),
                                          "start": "2026-01-01T00:00:00+00:00",
                                          "what": "sphkit run"}))
    with pytest.raises(OutputError, match=f"being written by another sphkit run .pid "
                                          f"{os.getppid()}"):
        check_output(out, overwrite=True)
