"""The run profile (sphkit.engine.profile): stage marks attribute wall time to the section
in progress, schemes mark their declared stages through Scheme.ran, the runner writes the
table into the run file, and ``sphkit run --profile`` prints it."""

import json

import netCDF4
import pytest

import sphkit
from sphkit.cli import main as cli_main
from sphkit.engine.assembly import assemble
from sphkit.engine.profile import (
    ENGINE_SECTIONS,
    OUTPUT,
    STEP_START,
    TIME_STEP,
    StageProfile,
    format_profile,
)
from sphkit.engine.runner import run_simulation

QUICK = {"run.end_time": 0.02, "run.output_interval": 0.01, "scene.dx": 0.02,
         "run.progress": False}


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_marks_attribute_time_to_the_section_in_progress():
    clock = FakeClock()
    prof = StageProfile(clock)
    prof.enter("a")
    clock.t = 2.0
    prof.enter("b")
    clock.t = 2.5
    prof.enter("a")
    clock.t = 3.0
    prof.stop()
    clock.t = 10.0  # after stop: counted nowhere
    prof.stop()
    assert prof.seconds == {"a": 2.5, "b": 0.5} and prof.entries == {"a": 2, "b": 1}
    assert prof.total == 3.0
    d = prof.as_dict(steps=5)
    assert [s["name"] for s in d["sections"]] == ["a", "b"]  # by decreasing time
    assert d["sections"][0]["share"] == pytest.approx(2.5 / 3.0)
    assert d["sections"][0]["ms_per_step"] == pytest.approx(500.0)
    assert {s["by"] for s in d["sections"]} == {"scheme"}


def test_engine_sections_are_labelled_engine():
    clock = FakeClock()
    prof = StageProfile(clock)
    prof.enter(TIME_STEP)
    clock.t = 1.0
    prof.enter("forces")
    clock.t = 3.0
    prof.stop()
    by = {s["name"]: s["by"] for s in prof.as_dict(1)["sections"]}
    assert by == {TIME_STEP: "engine", "forces": "scheme"}
    text = format_profile(prof.as_dict(1, {"neighbor_builds": 2, "neighbor_build_s": 0.5,
                                           "steps_per_build": 0.5}))
    assert "forces" in text and "66.7%" in text and "rebuilt 2 times" in text


def test_ran_marks_stage_and_part_on_the_profile(examples):
    sim = assemble(sphkit.load_config(examples / "dam_break_isph.toml", overrides=QUICK))
    sc = sim.scheme
    seen = []

    class Recorder:
        def enter(self, name):
            seen.append(name)

    sc.profile = Recorder()
    sc.trace = []
    sc.ran("pressure Poisson equation", "assembly")
    sc.ran("pressure Poisson equation", "solve")
    sc.ran("projection")
    assert seen == ["pressure Poisson equation: assembly", "pressure Poisson equation: solve",
                    "projection"]
    # the trace names the stage once, whatever its parts
    assert sc.trace == ["pressure Poisson equation", "projection"]


@pytest.mark.parametrize("example", ["dam_break.toml", "dam_break_isph.toml"])
def test_profiled_run_writes_every_stage_and_engine_section(examples, tmp_path, example):
    cfg = sphkit.load_config(examples / example, overrides=QUICK)
    sim = assemble(cfg)
    out = run_simulation(sim, tmp_path / "run.nc", profile=True)
    with netCDF4.Dataset(out) as ds:
        data = json.loads(ds.profile)
        wall = float(ds.wall_time)
    names = {s["name"].split(": ")[0] for s in data["sections"]}
    planned = {st.name for st in sim.scheme.pipeline}
    assert planned <= names, planned - names  # every declared stage was timed
    assert {TIME_STEP, STEP_START, OUTPUT} <= names
    assert names <= planned | set(ENGINE_SECTIONS)  # nothing unnamed
    assert data["steps"] == sim.step and data["neighbor_builds"] >= 1
    # the sections partition the time loop, which lies inside the run's wall time
    assert 0 < data["total_s"] <= wall
    assert sum(s["share"] for s in data["sections"]) == pytest.approx(1.0)
    assert sim.scheme.profile.summary == data
    if "isph" in example:
        parts = {s["name"] for s in data["sections"]}
        assert {"pressure Poisson equation: assembly",
                "pressure Poisson equation: solve"} <= parts


def test_unprofiled_run_has_no_profile(examples, tmp_path):
    sim = assemble(sphkit.load_config(examples / "dam_break.toml", overrides=QUICK))
    out = run_simulation(sim, tmp_path / "run.nc")
    assert sim.scheme.profile is None
    with netCDF4.Dataset(out) as ds:
        assert "profile" not in ds.ncattrs()


def test_config_run_profile_turns_it_on(examples, tmp_path):
    cfg = sphkit.load_config(examples / "dam_break.toml",
                             overrides={**QUICK, "run.profile": True})
    sim = assemble(cfg)
    run_simulation(sim, tmp_path / "run.nc")
    assert sim.scheme.profile is not None and sim.scheme.profile.summary["steps"] == sim.step


def test_cli_run_profile_prints_the_table(examples, tmp_path, capsys):
    args = ["run", str(examples / "dam_break.toml"), "-o", str(tmp_path / "r.nc"),
            "--no-progress", "--profile"]
    for k, v in QUICK.items():
        args += ["--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}"]
    assert cli_main(args) == 0
    out = capsys.readouterr().out
    assert "where the time went" in out and "forces" in out and "neighbour list" in out
