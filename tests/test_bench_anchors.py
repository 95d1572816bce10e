"""benchmarks/bench_anchors.py's logic with fake runs (no timing is asserted): the load
accounting, the disturbed-pair rule, the ratios, the list of setup differences, the equal
variant's overrides, the report and the docs page."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "anchors"))

import load  # noqa: E402
import page  # noqa: E402
import report  # noqa: E402
from sphkit_worker import rebuild_rates  # noqa: E402

SETTINGS_SPHKIT = {"code": "sphkit", "scheme": "wcsph", "kernel": "wendland_c2",
                   "h_over_dx": 1.3, "h_varies": False, "cfl": 0.25, "fixed_dt": None,
                   "integrator": "kdk", "xsph_eps": None, "wall_rows": 3,
                   "output": "2 frames", "neighbour_rebuild": "Verlet"}
SETTINGS_PYSPH = {**SETTINGS_SPHKIT, "code": "PySPH", "scheme": "WCSPHScheme",
                  "kernel": "WendlandQuintic", "h_varies": True, "cfl": 0.3,
                  "integrator": "EPECIntegrator", "xsph_eps": 0.5, "wall_rows": 4,
                  "output": "none", "neighbour_rebuild": "every step"}


def run(sim_time=1.0, wall=2.0, cpu=2.0, particles=1000, steps=100, other=0.0, **extra):
    return {"sim_time": sim_time, "wall_s": wall, "cpu_s": cpu, "particles": particles,
            "steps": steps, "other_cores": other, "settings": SETTINGS_SPHKIT, **extra}


# -- load accounting ------------------------------------------------------------------------
def test_busy_seconds_counts_all_but_idle_and_iowait():
    # user nice system idle iowait irq softirq steal guest guest_nice, at 100 ticks/s
    line = "cpu  100 20 30 1000 50 5 5 10 7 0"
    assert load.busy_seconds(line, 100) == pytest.approx((100 + 20 + 30 + 5 + 5 + 10) / 100)
    with pytest.raises(ValueError, match="aggregate cpu line"):
        load.busy_seconds("cpu0 1 2 3 4", 100)


def test_other_cores_is_machine_busy_minus_own_cpu_over_wall():
    assert load.other_cores(busy_s=3.0, own_cpu_s=1.0, wall_s=2.0) == pytest.approx(1.0)
    # tick resolution can put own CPU above the machine's count: never negative
    assert load.other_cores(busy_s=0.99, own_cpu_s=1.0, wall_s=1.0) == 0.0
    with pytest.raises(ValueError, match="positive"):
        load.other_cores(1.0, 1.0, 0.0)


def test_timed_window_reads_the_counters_around_the_block(monkeypatch):
    busy = iter([10.0, 14.0])  # machine: 4 busy s over the window
    cpu = iter([1.0, 3.0])  # this process: 2 CPU s
    clock = iter([100.0, 104.0])  # 4 wall s
    monkeypatch.setattr(load, "read_busy_seconds", lambda: next(busy))
    monkeypatch.setattr(load, "own_cpu_seconds", lambda: next(cpu))
    monkeypatch.setattr(load.time, "perf_counter", lambda: next(clock))
    with load.Timed() as t:
        pass
    w = t.window.as_dict()
    assert w["wall_s"] == 4.0 and w["cpu_s"] == 2.0 and w["machine_busy_s"] == 4.0
    assert w["other_cores"] == pytest.approx(0.5) and w["cpu_per_wall"] == pytest.approx(0.5)


def test_machine_reports_cpu_model_and_cores():
    m = load.machine()
    assert m["cores"] >= 1 and isinstance(m["cpu"], str) and m["cpu"]


# -- pairs and ratios -----------------------------------------------------------------------
def test_pairs_alternate_which_code_runs_first():
    assert [report.order_of(i) for i in range(3)] == [
        ("sphkit", "anchor"), ("anchor", "sphkit"), ("sphkit", "anchor")]


def test_pair_ratios_are_sphkit_over_anchor_for_every_figure():
    p = report.judge_pair(run(wall=2.0, cpu=4.0, particles=1000, steps=100),
                          run(wall=4.0, cpu=4.0, particles=2000, steps=50))
    assert not p["disturbed"]
    r = p["ratios"]
    assert r["sim_s_per_wall_s"] == pytest.approx(2.0)
    assert r["particle_steps_per_s"] == pytest.approx(2.0)  # 1e5/2 against 1e5/4
    assert r["sim_s_per_cpu_s"] == pytest.approx(1.0)
    assert r["particle_steps_per_cpu_s"] == pytest.approx(1.0)
    assert p["sphkit"]["particle_steps_per_s"] == pytest.approx(5e4)


def test_a_pair_is_disturbed_when_either_run_saw_other_load():
    p = report.judge_pair(run(other=0.01), run(other=0.2))
    assert p["disturbed"] and "anchor" in p["why"] and "0.200" in p["why"]
    assert "sphkit" not in p["why"]
    q = report.judge_pair(run(other=0.06), run(other=0.0), max_other=0.1)
    assert not q["disturbed"]


def test_summary_uses_only_undisturbed_pairs():
    pairs = [report.judge_pair(run(wall=1.0), run(wall=2.0)),  # ratio 2
             report.judge_pair(run(wall=1.0), run(wall=3.0)),  # ratio 3
             report.judge_pair(run(wall=1.0), run(wall=10.0, other=0.5))]  # 10, disturbed
    s = report.summarise(pairs)
    assert s["kept"] == 2 and s["refused"] == 1
    assert s["ratios"]["sim_s_per_wall_s"] == {"min": 2.0, "median": 2.5, "max": 3.0}
    none = report.summarise(pairs[2:])
    assert none["kept"] == 0 and none["ratios"] == {}


# -- setup differences and the equal variant ------------------------------------------------
def test_differences_list_every_setting_that_differs_and_the_measured_ones():
    sph = run(sim_time=1.0, steps=100, particles=1000, evaluations_per_step=1.0)
    anc = run(sim_time=1.0, steps=80, particles=1100, evaluations_per_step=2.0,
              settings=SETTINGS_PYSPH)
    d = {x["setting"]: x for x in report.differences(sph, anc)}
    assert "kernel" not in d  # PySPH's WendlandQuintic is sphkit's wendland_c2 in 2D
    quintic = {**SETTINGS_PYSPH, "kernel": "QuinticSpline"}
    assert "kernel" in {x["setting"] for x in report.differences(sph, run(settings=quintic))}
    for what in ("variable h", "CFL factor", "integrator", "XSPH", "wall rows",
                 "output in the timed window", "neighbour rebuild rule",
                 "mean dt (measured, s)", "force evaluations per step (measured)",
                 "particles", "timed window"):
        assert what in d, what
    assert "h / dx" not in d  # equal: not listed
    assert d["CFL factor"]["sphkit"] == "0.25" and d["CFL factor"]["anchor"] == "0.3"
    assert "0.80x" in d["mean dt (measured, s)"]["tilt"]
    same = report.differences(run(), run())
    assert [x["setting"] for x in same] == ["timed window"]


def test_equal_overrides_take_the_anchors_settings():
    anc = run(settings=SETTINGS_PYSPH, dt_min=1e-4, dt_max=2e-4)
    assert report.equal_overrides("wcsph", anc) == {
        "kernel.name": "wendland_c2", "kernel.h_over_dx": 1.3, "boundary.layers": 4,
        "scheme.cfl": 0.3}
    # a kernel sphkit lacks: its own kept, at the anchor's support radius in dx (quintic
    # spline, support 3 h at h = dx: cubic spline at h = 1.5 dx)
    fixed = run(settings={**SETTINGS_PYSPH, "kernel": "QuinticSpline", "h_over_dx": 1.0,
                          "cfl": None}, dt_min=5e-4, dt_max=5e-4)
    over = report.equal_overrides("isph", fixed, sphkit_kernel="cubic_spline")
    assert over["run.dt"] == 5e-4 and "kernel.name" not in over and "scheme.cfl" not in over
    assert over["kernel.h_over_dx"] == 1.5


def test_report_marks_disturbed_pairs_and_says_when_nothing_is_left():
    pairs = [report.judge_pair(run(), run(other=0.3))]
    pairs[0]["order"] = ["sphkit", "anchor"]
    case = {"label": "wcsph vs PySPH wcsph", "variant": "stock", "pairs": pairs,
            "sphkit_setup": SETTINGS_SPHKIT, "anchor_setup": SETTINGS_PYSPH,
            "summary": report.summarise(pairs),
            "differences": report.differences(run(), run(settings=SETTINGS_PYSPH))}
    text = report.format_case(case)
    assert "DISTURBED, excluded" in text and "no undisturbed pair: no ratio reported" in text
    assert "CFL factor: sphkit 0.25; PySPH 0.3" in text


# -- docs page ------------------------------------------------------------------------------
def _results(kept: bool) -> dict:
    pairs = [report.judge_pair(run(wall=1.0, profile=PROFILE),
                               run(wall=2.0, steps=50, other=0.0 if kept else 1.0,
                                   settings=SETTINGS_PYSPH))]
    pairs[0]["order"] = ["sphkit", "anchor"]
    case = {"label": "wcsph vs PySPH wcsph, 1 thread(s)", "variant": "stock", "pairs": pairs,
            "summary": report.summarise(pairs), "sphkit_overrides": {},
            "differences": report.differences(run(), run(settings=SETTINGS_PYSPH))}
    return {"date": "2026-12-21T10:00:00+00:00", "commit": "0123456789abcdef",
            "machine": {"cpu": "Fake CPU 9000", "cores": 2}, "cases": [case]}


PROFILE = {"sections": [{"name": "forces", "by": "scheme", "seconds": 0.5, "share": 1.0,
                         "entries": 10, "ms_per_step": 5.0}], "total_s": 0.5, "steps": 100}


def test_page_without_results_is_not_yet_measured():
    text = page.render([])
    assert text.count(page.NOT_MEASURED) >= 6 + 2
    assert "the lead's to produce" in text and "pysplishsplash" in text


def test_page_shows_a_kept_measurement_with_its_date_commit_machine_and_load():
    text = page.render([_results(kept=True)])
    assert "| 2.00 (2.00-2.00) |" in text  # sim s / wall s, median (range)
    assert "2026-12-21T10:00:00+00:00, 0123456789, Fake CPU 9000 (2 cores)" in text
    assert "| 0.000 |" in text  # the largest other-process load of the kept runs
    assert "| forces | scheme | 0.500 | 100.0 % | 5.000 |" in text
    assert "| CFL factor | 0.25 | 0.3 |" in text


def test_page_refuses_a_disturbed_measurement():
    text = page.render([_results(kept=False)])
    assert "not yet measured (1 pair(s) disturbed)" in text and "2.00 (" not in text


def test_rebuild_rates_per_third_of_the_run():
    # 30 steps: rebuilds at steps 1, 2, 3 (first third), 15 (middle), none in the last
    assert rebuild_rates([1, 2, 3, 15], 30) == [pytest.approx(10 / 3), 10.0, float("inf")]


def test_page_takes_only_the_setup_differences_from_a_smoke_run():
    smoke = _results(kept=True)  # even an undisturbed smoke run shows no figure
    smoke["cases"][0]["differences"].append({"setting": "mean dt (measured, s)",
                                             "sphkit": "1e-3", "anchor": "2e-3", "tilt": "x"})
    text = page.render([], setups=[smoke])
    assert "| CFL factor | 0.25 | 0.3 |" in text and "2.00 (" not in text
    assert "mean dt" not in text  # a measured row: not a setting
    assert page.setups_only([smoke])[0]["cases"][0].keys() == {
        "label", "variant", "sphkit_overrides", "differences"}
    assert "Fake CPU" not in text and text.count(page.NOT_MEASURED) >= 6


def test_page_rebuild_section_from_the_counts():
    counts = {"scheme": "wcsph", "particles": 1806, "dx": 0.006083, "skin_over_support": 0.1,
              "skin_over_dx": 0.26, "steps": 30, "rebuilds": 3,
              "spans": [{"T": [0.0, 1.0], "steps": 20, "rebuilds": 1, "steps_per_rebuild": 20.0,
                         "max_u_dt_over_dx": 0.015, "mean_u_dt_over_dx": 0.01,
                         "pairs_per_particle": 20.0},
                        {"T": [1.0, 2.0], "steps": 10, "rebuilds": 0, "steps_per_rebuild": None,
                         "max_u_dt_over_dx": 0.03, "mean_u_dt_over_dx": 0.02,
                         "pairs_per_particle": 20.7}]}
    text = page.render([], rebuilds=[counts])
    assert "| 0.00-1.00 | 20 | 1 | 20.0 | 0.0150 | 20.0 |" in text
    assert "| 1.00-2.00 | 10 | 0 | none | 0.0300 | 20.7 |" in text


def test_sphkit_set_values_are_read_as_toml():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_anchors import parse_set

    assert parse_set("run.neighbor_skin=0.2") == ("run.neighbor_skin", 0.2)
    assert parse_set("kernel.name = cubic_spline") == ("kernel.name", "cubic_spline")
    with pytest.raises(SystemExit, match="expected KEY=VALUE"):
        parse_set("run.neighbor_skin")
