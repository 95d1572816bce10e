"""benchmarks/bench_startup.py's logic (no timing is asserted): the disturbed-run rule of its
summaries, a child's record, and the start-up section that benchmarks/anchors/page.py
renders from its JSON."""

import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))
sys.path.insert(0, str(BENCH / "anchors"))

import bench_startup  # noqa: E402
import page  # noqa: E402


def runs(*pairs):
    """Fake runs: (first_step_s, other_cores) each."""
    return [{"first_step_s": t, "other_cores": load} for t, load in pairs]


def test_summary_leaves_disturbed_runs_out_of_the_median():
    s = bench_startup.summary(runs((1.0, 0.0), (1.2, 0.01), (9.0, 1.5)), ("first_step_s",),
                              0.05)
    assert s["kept"] == 2 and s["runs"] == 3 and not s["all_disturbed"]
    assert s["first_step_s"] == {"median": pytest.approx(1.1), "min": 1.0, "max": 1.2}
    assert s["max_other_cores"] == 1.5


def test_summary_of_all_disturbed_runs_takes_them_all_and_says_so():
    s = bench_startup.summary(runs((3.0, 1.4), (5.0, 1.6), (4.0, 1.5)), ("first_step_s",),
                              0.05)
    assert s["kept"] == 0 and s["all_disturbed"]
    assert s["first_step_s"] == {"median": 4.0, "min": 3.0, "max": 5.0}


def test_import_child_records_its_import_its_memory_and_the_load():
    r = bench_startup.child(["import", "sphkit.api"])
    assert 0 < r["import_s"] < r["life_s"] <= r["wall_s"]
    assert r["peak_mb"] > 10  # an interpreter with numpy is more than 10 MB resident
    assert r["other_cores"] >= 0
    assert "numpy" in r["modules"] and "numba" not in r["modules"]


def startup_file(disturbed: bool) -> dict:
    load = 1.5 if disturbed else 0.0
    fig = {"runs": [{"particles": 12015}],
           "summary": bench_startup.summary(
               [{"first_step_s": 0.8, "cpu_s": 0.7, "peak_mb": 150.0,
                 "bytes_per_particle_above_floor": 2000.0, "other_cores": load}],
               ("first_step_s", "cpu_s", "peak_mb", "bytes_per_particle_above_floor"), 0.05)}
    return {"date": "2026-12-20", "commit": "abc1234", "machine": {"cpu": "Fake CPU",
                                                                   "cores": 2},
            "figures": {"warm": fig, "memory 12000": fig,
                        "slope": {"bytes_per_particle": 900.0, "between": [12015, 49951]}}}


def test_page_startup_section_marks_a_loaded_machine():
    text = "\n".join(page.startup_section([startup_file(disturbed=True)]))
    assert "2026-12-20, abc1234, Fake CPU (2 cores)" in text
    warm = next(line for line in text.splitlines() if "first step, warm cache |" in line)
    assert "0.80 (0.80-0.80) s, loaded machine: all 1 runs disturbed (up to 1.50" in warm
    assert "| <= 1.0 s |" in warm
    assert "peak RSS per particle, slope between 12015 and 49951 particles | 900 B" in text


def test_page_startup_section_counts_kept_runs_and_names_missing_figures():
    text = "\n".join(page.startup_section([startup_file(disturbed=False)]))
    assert "0.80 (0.80-0.80) s, 1 of 1 runs" in text
    empty = next(line for line in text.splitlines() if "empty cache" in line)
    assert page.NOT_MEASURED in empty
    assert "peak RSS of a run, 12015 particles | 150 (150-150) MB, 1 of 1 runs | <= 120 MB" \
        in text


def test_page_renders_the_startup_section_only_when_given_files():
    assert "## Start-up, import time and memory" not in page.render([])
    assert "## Start-up, import time and memory" in page.render(
        [], startup=[startup_file(disturbed=True)])
