"""The submarine sand landslide: conservation and the wave features the literature reports."""

import numpy as np
import pytest

import sphkit

QUICK = {"scene.dx": 0.04, "run.end_time": 0.4, "run.output_interval": 0.2,
         "run.probe_interval": 0.02, "run.progress": False}


@pytest.fixture(scope="module")
def slide(tmp_path_factory):
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    return sphkit.run(examples / "landslide.toml", overrides=QUICK,
                      output=tmp_path_factory.mktemp("slide") / "slide.nc")


def test_mass_of_each_material_is_conserved(slide):
    for name in ("water", "sand"):
        sel = slide.material.values == name
        assert sel.sum() > 0
        # particles carry constant mass and none is created or destroyed
        assert slide.mass.values[sel].sum() == pytest.approx(
            sel.sum() * slide.mass.values[sel][0], rel=1e-12)
    assert np.isfinite(slide.x.values).all() and slide.attrs["status"] == "completed"


def test_leading_trough_above_the_slide_and_crest_ahead(slide):
    """At 0.4 s the surface is drawn down above the sliding sand and raised ahead of it
    (Rzadkiewicz et al. 1997; the reference paper's figures)."""
    eta = slide.surface.sel(probe_time=0.4, method="nearest")
    x = slide.surface_x.values
    trough = float(eta.where(x < 1.2).min())
    crest = float(eta.where(x > 0.8).max())
    x_trough = float(x[np.nanargmin(np.where(x < 1.2, eta.values, np.nan))])
    x_crest = float(x[np.nanargmax(np.where(x > 0.8, eta.values, np.nan))])
    print(f"\ntrough {trough:.4f} m at x = {x_trough:.2f} m, crest {crest:.4f} m at "
          f"x = {x_crest:.2f} m")
    assert trough < -0.02
    assert crest > 0.005
    assert x_crest > x_trough


def test_sand_front_advances_down_the_slope(slide):
    front = slide.sand_front.values
    # the foremost sand particle may jitter, but the front never recedes by half a spacing
    assert np.all(np.diff(front) >= -0.5 * 0.04)
    assert front[-1] - front[0] > 0.1  # m in 0.4 s
