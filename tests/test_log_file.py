"""The run's log beside its output, ``sphkit --version`` and the compile notice."""

import re
import warnings

import netCDF4
import numba
import pytest

import sphkit
from sphkit.cli import main
from sphkit.engine.runlog import HEADER, CompileNotice, log_path

QUICK = ["--set", "scene.dx=0.1", "--set", "run.end_time=0.02", "--set",
         "run.output_interval=0.01", "--no-progress"]


def _lines(path):
    return path.read_text().splitlines()


def test_log_records_command_config_versions_plan_warnings_and_status(examples, tmp_path,
                                                                      capsys):
    out = tmp_path / "tank.nc"
    cfg = examples / "hydrostatic_tank.toml"
    # width 1.05 m at dx 0.1 m is rounded by the lattice: a LatticeRoundingWarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["run", str(cfg), "-o", str(out), *QUICK, "--set",
                     "scene.width=1.05"]) == 0
    log = log_path(out)
    assert log == tmp_path / "tank.log"
    lines = _lines(log)
    assert lines[0].startswith(HEADER)
    text = "\n".join(lines)
    assert re.search(r"^\S+Z command: sphkit run .*hydrostatic_tank.toml -o .*tank.nc", text,
                     re.M)
    assert f"config: {cfg}" in text and f"output: {out.resolve()}" in text
    assert f"sphkit {sphkit.__version__}" in text and f"numba {numba.__version__}" in text
    assert f"HDF5 {netCDF4.__hdf5libversion__}" in text
    assert "plan:\n" in text and "scene hydrostatic_tank:" in text
    assert "warning: LatticeRoundingWarning: width = 1.05 m is not a whole number" in text
    assert re.search(r"compilation: (none|[0-9.]+ s wall)", text)
    with netCDF4.Dataset(out) as nc:
        status = nc.status
    assert lines[-1].endswith(f"status: {status}") and status.startswith("completed")


def test_an_unstable_run_logs_the_same_status_as_its_file(examples, tmp_path):
    out = tmp_path / "fast.nc"
    # a speed bound no falling particle keeps: unstable after the first step
    code = main(["run", str(examples / "dam_break.toml"), "-o", str(out), *QUICK, "--set",
                 "scene.dx=0.0292", "--set", "scene.tank_height=0.3504", "--set",
                 "run.max_speed=1e-9"])
    assert code == 2
    with netCDF4.Dataset(out) as nc:
        status = nc.status
    assert status.startswith("unstable:")
    assert _lines(log_path(out))[-1].endswith(f"status: {status}")


def test_a_log_path_holding_someone_elses_file_is_left_alone(examples, tmp_path):
    out = tmp_path / "tank.nc"
    notes = log_path(out)
    notes.write_text("my lab notes\n")
    with pytest.warns(RuntimeWarning, match="not writing the run log"):
        sphkit.run(examples / "hydrostatic_tank.toml", output=out, progress=False,
                   overrides={"scene.dx": 0.1, "run.end_time": 0.02,
                              "run.output_interval": 0.01})
    assert notes.read_text() == "my lab notes\n"
    # an sphkit log is replaced by the next run on the same output
    notes.write_text(f"{HEADER} (an earlier run)\n")
    sphkit.run(examples / "hydrostatic_tank.toml", output=out, progress=False, overwrite=True,
               overrides={"scene.dx": 0.1, "run.end_time": 0.02, "run.output_interval": 0.01})
    assert "an earlier run" not in notes.read_text()
    assert "status: completed" in notes.read_text()


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"sphkit {sphkit.__version__} (python ")
    assert f"numba {numba.__version__}" in out and "netCDF4 " in out


def test_compile_notice_says_so_when_numba_compiles_and_is_silent_on_cached_loops():
    said: list[str] = []

    @numba.njit(cache=False)
    def fresh(x):  # a new function: compiled inside the notice
        return x * 2.0 + 1.0

    with CompileNotice(said.append) as notice:
        assert fresh(1.5) == 4.0
        notice.report()
    assert said[0] == CompileNotice.MESSAGE and "first run only" in said[0]
    assert re.fullmatch(r"compiled in [0-9.]+ s", said[1])
    assert notice.functions >= 1 and notice.seconds > 0
    assert f"compiling {notice.functions} functions" in notice.summary()
    said.clear()
    with CompileNotice(said.append) as again:  # the same types: nothing to compile
        assert fresh(2.5) == 6.0
        again.report()
    assert said == [] and again.functions == 0
    assert again.summary().startswith("compilation: none")
