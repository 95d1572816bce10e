"""Every example config runs (a few steps), so no example in the docs goes stale."""

import tomllib
from pathlib import Path

import pytest

import sphkit

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FILES = sorted(EXAMPLES.glob("*.toml"))
SIMULATIONS = [p for p in FILES if "base" not in tomllib.loads(p.read_text())]
STUDIES = [p for p in FILES if p not in SIMULATIONS]


@pytest.mark.parametrize("path", SIMULATIONS, ids=lambda p: p.stem)
def test_example_simulation_runs(path, tmp_path):
    ds = sphkit.run(path, overrides={"run.max_steps": 3, "run.progress": False},
                    output=tmp_path / f"{path.stem}.nc")
    assert ds.attrs["steps"] == 3
    assert ds.attrs["status"].startswith("stopped after max_steps")


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_example_study_validates_and_runs(path, tmp_path):
    from sphkit.study.spec import load_study

    study = load_study(path)
    assert len(study.cases) >= 2
    over = {"run.max_steps": 2}
    if "scene.dx" not in tomllib.loads(path.read_text()).get("vary", {}):
        over["scene.dx"] = 0.05  # coarse: the cases only need to start
    ds = sphkit.compare(path, overrides=over,
                        output=tmp_path / f"{path.stem}.nc", processes=0, progress=False)
    assert ds.sizes["case"] == len(study.cases)
