"""benchmarks/bench_options.py's logic (no timing is asserted): every case's variants are
valid configs, a ratio is taken against the baseline of the same round, a disturbed round is
left out of the ratios, and the worker's stepping rate is particles x steps over its time."""

import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import bench_options  # noqa: E402

import sphkit  # noqa: E402


@pytest.mark.parametrize("case", sorted(bench_options.CASES))
def test_every_variant_of_every_case_is_a_valid_config(case):
    c = bench_options.CASES[case]
    assert next(iter(c["variants"])) == "baseline"
    for over in c["variants"].values():
        cfg = sphkit.load_config(bench_options.ROOT / c["example"],
                                 overrides={**c["set"], **over})
        for key, value in over.items():
            section, _, field = key.partition(".")
            part = getattr(cfg, section)
            assert getattr(getattr(part, "options", part), field) == value, key


def run(rnd, rate, disturbed=False):
    return {"round": rnd, "particle_steps_per_s": rate, "disturbed": disturbed,
            "particles": 100, "steps": 10}


def test_ratios_are_per_round_and_disturbed_rounds_are_left_out():
    result = {"runs": {
        "baseline": [run(1, 100.0), run(2, 200.0), run(3, 100.0, disturbed=True)],
        "option": [run(1, 50.0), run(2, 150.0), run(3, 10.0)],
    }}
    s = bench_options.summary(result)
    assert s["baseline"]["ratio"] == 1.0 and s["baseline"]["clean_rounds"] == 2
    # round 1: 0.5, round 2: 0.75; round 3 (baseline disturbed) is not a ratio
    assert s["option"]["ratio"] == pytest.approx(0.625)
    assert (s["option"]["ratio_min"], s["option"]["ratio_max"]) == (0.5, 0.75)
    assert s["option"]["clean_rounds"] == 2
    # the option's rate is the median of its own clean runs, all three here
    assert s["option"]["rate"] == 50.0


def test_the_worker_reports_particles_times_steps_over_its_stepping_time():
    r = bench_options.worker("examples/taylor_green.toml",
                             {"scene.dx": 0.1, "run.end_time": 0.2})
    assert r["particles"] == 100 and r["steps"] > 0
    assert r["particle_steps_per_s"] == pytest.approx(
        r["particles"] * r["steps"] / r["stepping_s"])
    assert 0 < r["stepping_s"] <= r["wall_s"]


def test_a_variant_with_every_round_disturbed_is_marked_loaded_not_dropped():
    result = {"runs": {"baseline": [run(1, 100.0, True), run(2, 100.0, True)],
                       "option": [run(1, 80.0), run(2, 60.0)]}}
    s = bench_options.summary(result)["option"]
    assert s["loaded"] and s["clean_rounds"] == 0
    assert s["ratio"] == pytest.approx(0.7)
    assert "loaded machine" in "\n".join(bench_options.table("case", {
        "about": "a", "example": "e", **result}))


def test_the_page_shows_a_case_measured_again_from_the_later_file_only(tmp_path):
    def result_file(name, rate):
        runs = {"baseline": [run(1, 100.0)], "option": [run(1, rate)]}
        data = {"cases": ["case"], "rounds": 1, "max_other_cores": 0.05, "date": "d",
                "commit": name, "machine": {"cpu": "cpu", "cores": 2}, "threads": 2,
                "largest_other_cores": 0.0,
                "results": {"case": {"about": "a", "example": "e", "runs": runs}}}
        path = tmp_path / f"{name}.json"
        path.write_text(__import__("json").dumps(data))
        return str(path)

    first, second = result_file("first", 50.0), result_file("second", 80.0)
    out = tmp_path / "page.md"
    bench_options.page([first, second], out)
    text = out.read_text()
    assert "| option | 80 | 10 | 0.800" in text and "0.500" not in text
    assert "Measured again below: case." in text
