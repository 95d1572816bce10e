"""Continuing a run from a frame of its file (sphkit run --continue, sphkit.continue_run):
the continued frames equal the uninterrupted run's bit for bit (WCSPH, ISPH three-step, a
body scene), a run ended by a signal or killed continues from its last complete frame, and
every refusal comes before anything runs."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ContinuationError, OutputError
from sphkit.api.particles import ParticleSet
from sphkit.api.plugins import Body, Restartable
from sphkit.cli import main
from sphkit.engine import restart_state
from sphkit.engine.output_policy import lock_path
from sphkit.engine.runner import open_run
from sphkit.sph.neighbors import NeighborList

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_files import write_run_file  # noqa: E402

ENV = {**os.environ, "HDF5_USE_FILE_LOCKING": "FALSE"}
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

WCSPH = {"scene.dx": 0.02, "run.end_time": 0.1, "run.output_interval": 0.02,
         "run.progress": False}
ISPH = {"scene.dx": 0.008, "run.end_time": 0.1, "run.output_interval": 0.02,
        "run.progress": False}
BODY = {"scene.dx": 0.04, "run.end_time": 0.1, "run.output_interval": 0.02,
        "run.progress": False}


def assert_same_run(a, b):
    """Every variable and coordinate of two run datasets equal exactly (NaN = NaN), and the
    run statistics that count steps and builds."""
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        x, y = a[name].values, b[name].values
        assert x.shape == y.shape, name
        if x.dtype.kind in "fc":
            assert np.array_equal(x, y, equal_nan=True), (name, np.nanmax(np.abs(x - y)))
        else:
            assert np.array_equal(x, y), name
    for attr in ("steps", "neighbor_builds", "mean_dt"):
        assert a.attrs[attr] == b.attrs[attr], attr


@pytest.fixture(scope="module")
def wcsph_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("wcsph") / "full.nc"
    return out, sphkit.run(EXAMPLES / "dam_break.toml", output=out, overrides=WCSPH)


# -- bit for bit ---------------------------------------------------------------------------
def test_wcsph_continued_from_a_frame_equals_the_uninterrupted_run(wcsph_run, tmp_path):
    src, full = wcsph_run
    assert full.sizes["time"] == 6 and full.attrs["steps"] > 100
    cont = sphkit.continue_run(src, output=tmp_path / "c.nc", from_time=float(full.time[2]))
    assert cont.attrs["continued_from_time"] == float(full.time[2])
    assert_same_run(full, cont)
    assert open_run(src).attrs["status"] == full.attrs["status"]  # the source is untouched


def test_a_later_end_time_continues_a_completed_run_as_if_it_had_been_longer(tmp_path,
                                                                            wcsph_run):
    _, full = wcsph_run
    short = tmp_path / "short.nc"
    sphkit.run(EXAMPLES / "dam_break.toml", output=short, overrides={**WCSPH,
                                                                     "run.end_time": 0.06})
    cont = sphkit.continue_run(short, output=tmp_path / "long.nc",
                               overrides=["run.end_time=0.1"])
    assert json.loads(cont.attrs["config"])["run"]["end_time"] == 0.1
    assert_same_run(full, cont)


def test_isph_continued_with_a_reused_multigrid_hierarchy_equals_the_uninterrupted_run(
        tmp_path):
    src = tmp_path / "isph.nc"
    full = sphkit.run(EXAMPLES / "dam_break_isph.toml", output=src, overrides=ISPH)
    with netCDF4.Dataset(src) as nc:
        state, _ = restart_state.read_state(nc, 3)
    # the frame continued from carries a hierarchy in mid-reuse and a reordered particle set
    assert state["scheme"]["ppe.has_base"] and state["scheme"]["ppe.reuses"] > 0
    assert state["run"]["particles_version"] > 1 and full.sizes["step"] > 20
    cont = sphkit.continue_run(src, output=tmp_path / "c.nc", from_time=float(full.time[3]))
    assert_same_run(full, cont)


def test_body_scene_continued_equals_the_uninterrupted_run(tmp_path):
    src = tmp_path / "body.nc"
    full = sphkit.run(EXAMPLES / "heinrich.toml", output=src, overrides=BODY)
    with netCDF4.Dataset(src) as nc:
        state, _ = restart_state.read_state(nc, 2)
    assert state["body_0"]["s"] > 0 and state["body_0"]["speed"] > 0  # the prism slides
    cont = sphkit.continue_run(src, output=tmp_path / "c.nc", from_time=float(full.time[2]))
    assert_same_run(full, cont)
    assert full["prism_displacement_x"].values[-1] > 0


def test_cli_continues_and_writes_the_default_path(wcsph_run, tmp_path, capsys):
    src, full = wcsph_run
    copy = tmp_path / "run.nc"
    copy.write_bytes(src.read_bytes())
    assert main(["run", "--continue", str(copy), "--from-time", str(float(full.time[4])),
                 "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert_same_run(full, open_run(tmp_path / "run_continued.nc"))


# -- signals and kills ---------------------------------------------------------------------
#: a run long enough (60 frames, about 1150 steps) to be stopped at its third frame
LONG_SET = ["scene.dx=0.02", "run.end_time=0.3", "run.output_interval=0.005",
            "run.progress=false"]


def _start_and_stop(out: Path, sig: int, frames: int = 3) -> None:
    cmd = [sys.executable, "-m", "sphkit.cli", "run", str(EXAMPLES / "dam_break.toml"), "-o",
           str(out), "--no-progress", *(a for kv in LONG_SET for a in ("--set", kv))]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        try:
            with netCDF4.Dataset(out) as nc:
                if int(nc.frames_complete) >= frames:
                    break
        except (OSError, AttributeError, RuntimeError):
            pass
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(sig)
    proc.wait(60)


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("long") / "full.nc"
    return sphkit.run(EXAMPLES / "dam_break.toml", output=out, overrides=LONG_SET)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_run_ended_by_a_signal_continues_from_its_last_complete_frame(tmp_path, long_run,
                                                                        sig):
    out = tmp_path / "run.nc"
    _start_and_stop(out, sig)
    with netCDF4.Dataset(out) as nc:
        status, frames = nc.status, int(nc.frames_complete)
        states = int(nc.groups["restart"].states_complete)
    if sig == signal.SIGTERM:
        assert status.startswith("interrupted at t = ") and not lock_path(out).exists()
    else:  # killed: the file says 'running' and a stale lock of a dead pid stays behind
        assert status == "running" and lock_path(out).exists()
    assert 3 <= frames < long_run.sizes["time"] and states in (frames, frames - 1)
    cont = sphkit.continue_run(out, output=tmp_path / "c.nc")
    assert cont.attrs["continued_from_time"] == pytest.approx(0.005 * (states - 1), rel=1e-9)
    assert cont.attrs["status"] == long_run.attrs["status"]
    assert_same_run(long_run, cont)


# -- refusals, before anything runs --------------------------------------------------------
def test_a_file_that_is_not_an_sphkit_run_is_refused(tmp_path):
    text = tmp_path / "notes.nc"
    text.write_text("not netCDF")
    other = tmp_path / "other.nc"
    with netCDF4.Dataset(other, "w") as nc:
        nc.title = "someone else's file"
    for path in (text, other):
        with pytest.raises(ContinuationError, match="not a netCDF file written by sphkit"):
            sphkit.continue_run(path, output=tmp_path / "c.nc")
    with pytest.raises(ContinuationError, match="no such file"):
        sphkit.continue_run(tmp_path / "missing.nc")
    assert not (tmp_path / "c.nc").exists()


def test_a_run_file_without_restart_state_is_refused(tmp_path):
    src = write_run_file(tmp_path / "old.nc", frames=3)
    with pytest.raises(ContinuationError, match="holds no restart state.*run.restart"):
        sphkit.continue_run(src, output=tmp_path / "c.nc")


def test_run_restart_off_writes_no_restart_group(tmp_path):
    out = tmp_path / "off.nc"
    sphkit.run(EXAMPLES / "dam_break.toml", output=out,
               overrides={**WCSPH, "run.end_time": 0.02, "run.restart": "off"})
    with netCDF4.Dataset(out) as nc:
        assert "restart" not in nc.groups and int(nc.frames_complete) == 2
    with pytest.raises(ContinuationError, match="holds no restart state"):
        sphkit.continue_run(out)


def test_a_frame_time_not_in_the_file_is_refused(wcsph_run, tmp_path):
    src, _ = wcsph_run
    with pytest.raises(ContinuationError, match=r"--from-time = 0.033 s is not the time .*"
                       r"nearest: 0.02, 0.04"):
        sphkit.continue_run(src, output=tmp_path / "c.nc", from_time=0.033)


@pytest.mark.parametrize(("override", "key", "was", "now"), [
    ("scheme.delta=0.2", "scheme.delta", "0.1", "0.2"),
    ("scene.dx=0.03", "scene.dx", "0.02", "0.03"),
    ("run.probe_interval=0.01", "run.probe_interval", "0.005", "0.01"),
    ("materials.water.density=998.0", "materials.water.density", "1000.0", "998.0"),
])
def test_a_config_that_differs_from_the_file_is_refused(wcsph_run, tmp_path, override, key,
                                                        was, now):
    src, _ = wcsph_run
    with pytest.raises(ContinuationError, match=rf"{key} = {now} differs from the run's "
                       rf"{key} = {was}.*only run.end_time"):
        sphkit.continue_run(src, output=tmp_path / "c.nc",
                            overrides=[override, "run.end_time=0.2"])
    assert not (tmp_path / "c.nc").exists()


def test_an_end_time_not_after_the_frame_is_refused(wcsph_run, tmp_path):
    src, _ = wcsph_run
    with pytest.raises(ContinuationError, match="run.end_time = 0.1 s is not after"):
        sphkit.continue_run(src, output=tmp_path / "c.nc")


def test_the_frames_continued_from_are_never_overwritten_unless_asked(wcsph_run, tmp_path):
    src, full = wcsph_run
    copy = tmp_path / "run.nc"
    copy.write_bytes(src.read_bytes())
    before = copy.read_bytes()
    with pytest.raises(OutputError, match="is the run file it continues.*--overwrite"):
        sphkit.continue_run(copy, output=copy, from_time=0.04)
    taken = tmp_path / "taken.nc"
    taken.write_bytes(before)
    with pytest.raises(OutputError, match="exists"):
        sphkit.continue_run(copy, output=taken, from_time=0.04)
    assert copy.read_bytes() == before and taken.read_bytes() == before
    cont = sphkit.continue_run(copy, output=copy, from_time=0.04, overwrite=True)
    assert_same_run(full, cont)
    assert not (tmp_path / "run.nc.continuing").exists()


def test_a_run_a_live_process_writes_is_refused(wcsph_run, tmp_path):
    src, _ = wcsph_run
    copy = tmp_path / "run.nc"
    copy.write_bytes(src.read_bytes())
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock_path(copy).write_text(json.dumps({"pid": holder.pid, "host": socket.gethostname(),
                                               "start": "now", "what": "sphkit run"}))
        with pytest.raises(ContinuationError, match="a live run still writes it"):
            sphkit.continue_run(copy, output=tmp_path / "c.nc")
    finally:
        holder.kill()
        holder.wait()


def test_cli_refusals_exit_2_with_one_message(wcsph_run, tmp_path, capsys):
    src, _ = wcsph_run
    assert main(["run", "--continue", str(src), "-o", str(tmp_path / "c.nc"), "--set",
                 "kernel.h_over_dx=1.5", "--set", "run.end_time=0.2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphkit: error: cannot continue") and "kernel.h_over_dx" in err
    assert main(["run", str(EXAMPLES / "dam_break.toml"), "--continue", str(src)]) == 2
    assert "give no config file" in capsys.readouterr().err
    assert main(["run", str(EXAMPLES / "dam_break.toml"), "--from-time", "0.02"]) == 2
    assert "--from-time applies to --continue" in capsys.readouterr().err


# -- the pieces ----------------------------------------------------------------------------
def test_neighbor_list_restore_rebuilds_the_last_builds_list_pair_for_pair():
    rng = np.random.default_rng(1)
    n = 400
    pos = rng.uniform(0.0, 1.0, (n, 2))
    ps = ParticleSet(pos, np.zeros(n, np.int8), np.zeros(n, np.int16), np.ones(n), np.ones(n))
    nl = NeighborList(0.1, 0.01, reorder_every=3)
    for _ in range(5):  # builds with and without reordering
        ps.pos[:] += rng.normal(scale=0.01, size=(n, 2))
        nl.update(ps, force=True)
        ps.pos[:] += rng.normal(scale=0.001, size=(n, 2))  # moved since the build
        saved = nl.restart_state()
        other = NeighborList(0.1, 0.01, reorder_every=3)
        other.restore(saved)
        assert np.array_equal(other.start, nl.start) and np.array_equal(other.index, nl.index)
        assert other.builds == nl.builds and other._stride == nl._stride


def test_restart_values_round_trip_with_their_types(tmp_path):
    state = {"s": {"none": None, "flag": True, "count": 7, "nan": float("nan"), "x": 0.1,
                   "mask": np.array([True, False, True]), "agg": np.arange(5, dtype=np.uint32),
                   "empty": np.zeros((0, 2)), "big": np.linspace(0, 1, 1000).reshape(500, 2)},
             "run": {"t": 0.3}}
    with netCDF4.Dataset(tmp_path / "s.nc", "w") as nc:
        restart_state.RestartWriter(nc).write(0, state, "[]")
    with netCDF4.Dataset(tmp_path / "s.nc") as nc:
        assert restart_state.states_complete(nc) == 1
        back, findings = restart_state.read_state(nc, 0)
    s = back["s"]
    assert s["none"] is None and s["flag"] is True and s["count"] == 7 and findings == "[]"
    assert np.isnan(s["nan"]) and s["x"] == 0.1 and s["mask"].dtype == np.bool_
    for k in ("mask", "agg", "empty", "big"):
        assert s[k].dtype == state["s"][k].dtype and np.array_equal(s[k], state["s"][k]), k


def test_restartable_defaults_keep_nothing_and_bodies_keep_their_motion():
    assert Restartable().restart_state() == {}
    body = Body.__new__(Body)
    body.displacement, body.velocity = np.array([0.1, -0.1]), np.array([1.0, 2.0])
    saved = body.restart_state()
    body.displacement[:] = 9.0  # a later step must not change what was saved
    other = Body.__new__(Body)
    other.restore_state(saved)
    assert np.array_equal(other.displacement, [0.1, -0.1])
    assert np.array_equal(other.velocity, [1.0, 2.0])


def test_the_coarse_inverse_of_a_restored_hierarchy_is_the_builds_to_the_bit():
    import scipy.sparse as sp

    from sphkit.sph.solvers.amg import build_hierarchy, last_level_inverse

    n = 40  # a 2D Laplacian with a diagonal shift: 1600 unknowns, several levels
    t = sp.diags([-1.0, 2.1, -1.0], [-1, 0, 1], shape=(n, n))
    a = sp.csr_matrix(sp.kron(sp.eye(n), t) + sp.kron(t, sp.eye(n)))
    h = build_hierarchy(a.indptr, a.indices, a.data, a.diagonal())
    assert h.levels >= 3 and h.coarse_inverse.shape[0] > 1
    assert np.array_equal(last_level_inverse(h), h.coarse_inverse)
