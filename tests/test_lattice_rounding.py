"""Lattice rounding (issue 15 item 7): every scene length that the particle lattice cannot
lay exactly is a LatticeRoundingWarning (or, for the lengths a scene cannot round, a
ConfigError) naming the option, the length laid and the nearest valid values."""

import re
import warnings

import pytest

import sphkit
from sphkit.api.errors import ConfigError, LatticeRoundingWarning
from sphkit.engine.assembly import build_scene
from sphkit.engine.config import validate_config
from sphkit.scenes.lattice import rounding_message, whole_spacings


def _config(examples, name, **overrides):
    return sphkit.load_config(examples / name, overrides=overrides)


def _rounding_warnings(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = fn()
    return result, [str(w.message) for w in caught
                    if issubclass(w.category, LatticeRoundingWarning)]


def test_message_names_the_length_laid_and_the_nearest_valid_values():
    msg = rounding_message("tank_length", 1.61, 0.0075)
    # 1.61 / 0.0075 = 214.67 spacings: 215 are laid (1.6125 m); 214 (1.605 m) or 215
    assert "tank_length = 1.61 m" in msg and "214.667 spacings" in msg
    assert "lays 215 spacings (1.6125 m)" in msg
    assert "tank_length = 1.605 or tank_length = 1.6125 m" in msg
    assert "dx = 0.007488372093 m" in msg  # 1.61 / 215
    assert rounding_message("tank_length", 1.605, 0.0075) is None


def test_a_dx_written_to_six_digits_counts_as_whole():
    # 0.146 m / 0.0121667 m = 11.99997 (the study's L/12): 3e-5 spacings off
    assert rounding_message("column_width", 0.146, 0.0121667) is None
    assert rounding_message("column_width", 0.146, 0.0121) is not None
    assert whole_spacings(0.146, 0.0121667, "column_width") == 12


def test_dam_break_tank_length_of_the_issue_warns_and_the_wall_is_where_it_says(examples):
    """Issue 15: tank_length 1.61 m at dx 7.5 mm puts the wall at 1.6125 m; the warning says
    so, and the first wall column is half a spacing beyond 1.6125 m."""
    def build():
        return build_scene(_config(examples, "dam_break.toml", **{
            "scene.dx": 0.0075, "scene.column_width": 0.15, "scene.column_height": 0.3,
            "scene.tank_length": 1.61, "scene.tank_height": 0.3525}))

    setup, messages = _rounding_warnings(build)
    assert len(messages) == 1, messages
    assert "tank_length = 1.61 m" in messages[0] and "(1.6125 m)" in messages[0]
    walls = next(b.pos for b in setup.blocks if b.kind == "wall")
    right = walls[(walls[:, 0] > 0.8) & (walls[:, 1] > 0)][:, 0]  # the right wall, not the bed
    assert right.min() == pytest.approx(1.6125 + 0.0075 / 2, abs=1e-9)


@pytest.mark.parametrize(("example", "option", "value", "dx"), [
    ("dam_break.toml", "column_width", 0.155, 0.0075),
    ("dam_break.toml", "column_height", 0.29, 0.0075),
    ("dam_break.toml", "tank_length", 0.61, 0.0075),
    ("dam_break.toml", "tank_height", 0.35, 0.0075),
    ("hydrostatic_tank.toml", "width", 1.01, 0.02),
    ("hydrostatic_tank.toml", "depth", 0.51, 0.02),
    ("hydrostatic_tank.toml", "tank_height", 0.63, 0.02),
    ("heinrich.toml", "depth", 1.01, 0.02),
    ("heinrich.toml", "length", 6.01, 0.02),
    ("landslide.toml", "depth", 1.61, 0.02),
    ("landslide.toml", "length", 4.01, 0.02),
])
def test_each_rounded_scene_length_warns_naming_it(examples, example, option, value, dx):
    base = {"dam_break.toml": {"scene.column_width": 0.15, "scene.column_height": 0.3,
                               "scene.tank_length": 0.6, "scene.tank_height": 0.36},
            "hydrostatic_tank.toml": {"scene.tank_height": 0.6}}.get(example, {})
    good = {**base, "scene.dx": dx}  # every length whole
    _, clean = _rounding_warnings(lambda: _config(examples, example, **good))
    assert clean == []
    _, messages = _rounding_warnings(
        lambda: _config(examples, example, **{**good, f"scene.{option}": value}))
    assert len(messages) == 1, messages
    k = round(value / dx)
    assert messages[0].startswith(f"{option} = {value:g} m is not a whole number")
    assert f"lays {k} spacings ({k * dx:.10g} m)" in messages[0]
    assert re.search(rf"{option} = [0-9.]+ or {option} = [0-9.]+ m", messages[0])


def test_the_default_tank_height_of_a_hydrostatic_tank_is_checked_too(examples):
    # depth 0.42 m is 21 dx, the default wall height 1.2 x 0.42 m is 25.2 dx
    _, messages = _rounding_warnings(lambda: _config(
        examples, "hydrostatic_tank.toml", **{"scene.depth": 0.42, "scene.dx": 0.02}))
    assert len(messages) == 1 and messages[0].startswith("tank_height (default 1.2 x depth)")


def test_geometry_rectangles_and_boxes_warn_with_their_index():
    cfg = {"scene": {"name": "geometry", "dx": 0.02,
                     "fluids": [{"shape": "rectangle", "x0": 0.0, "y0": 0.0, "x1": 0.31,
                                 "y1": 0.2, "material": "water"}],
                     "walls": [{"shape": "box", "x0": 0.0, "y0": 0.0, "x1": 1.0, "y1": 0.55}]},
           "run": {"end_time": 0.1, "output_interval": 0.1},
           "materials": [{"name": "water", "density": 1000.0,
                          "rheology": {"model": "newtonian", "mu": 1e-3}}],
           "scheme": {"name": "wcsph"}, "boundary": {"name": "dummy_particles"}}
    _, messages = _rounding_warnings(lambda: validate_config(cfg))
    assert sorted(m.split(" =")[0] for m in messages) == ["fluids[0].x1 - x0",
                                                          "walls[0].y1 - y0"]


@pytest.mark.parametrize(("example", "overrides", "option", "near"), [
    ("taylor_green.toml", {"scene.dx": 0.03}, "length", "length = 0.99 or length = 1.02 m"),
    ("lid_driven_cavity.toml", {"scene.dx": 0.03}, "length",
     "length = 0.99 or length = 1.02 m"),
    ("poiseuille.toml", {"scene.dx": 3e-4}, "width", "width = 0.0009 or width = 0.0012 m"),
])
def test_lengths_a_scene_cannot_round_are_errors_with_the_same_message(examples, example,
                                                                       overrides, option,
                                                                       near):
    with pytest.raises(ConfigError) as info:
        _config(examples, example, **overrides)
    msg = str(info.value)
    assert f"{option} = " in msg and "is not a whole number of particle spacings" in msg
    assert near in msg


def test_shipped_dam_break_examples_lay_their_geometry_exactly(examples):
    """The dam-break examples give tank_height as the 58 spacings (L/24) the lattice laid
    for 0.35 m, so they load without a warning and build the particles they always did."""
    for name in ("dam_break.toml", "dam_break_isph.toml"):
        setup, messages = _rounding_warnings(
            lambda name=name: build_scene(_config(examples, name)))
        assert messages == []
        walls = next(b.pos for b in setup.blocks if b.kind == "wall")
        dx = 0.146 / 24
        assert walls[:, 1].max() == pytest.approx(58 * dx - dx / 2, abs=1e-6)


def test_a_warning_filter_that_makes_rounding_an_error_gives_a_config_error(examples):
    """warnings.simplefilter("error", LatticeRoundingWarning) (or -W error::UserWarning):
    the rounding is a ConfigError naming the scene, the option and the nearest values."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", LatticeRoundingWarning)
        with pytest.raises(ConfigError) as info:
            _config(examples, "dam_break.toml", **{"scene.dx": 0.02})
    msg = str(info.value)
    assert "scene plugin 'dam_break'" in msg
    assert "column_width = 0.146 m is not a whole number" in msg
    assert "column_width = 0.14 or column_width = 0.16 m" in msg
