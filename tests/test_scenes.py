"""Scene layouts: particle counts, spacing, walls, and the geometry primitives."""

import numpy as np
import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.engine.assembly import assemble, build_scene, plan
from sphkit.engine.config import validate_config
from sphkit.scenes.lattice import (
    box_walls,
    distance_to_polygon,
    fill_polygon,
    inside_polygon,
    lattice,
)


def test_lattice_spacing_and_count():
    pts = lattice(0.0, 0.0, 1.0, 0.5, 0.1)
    assert len(pts) == 50
    np.testing.assert_allclose(pts.min(axis=0), [0.05, 0.05])
    np.testing.assert_allclose(np.unique(np.round(np.diff(np.unique(pts[:, 0])), 12)), [0.1])


def test_box_walls_layers_and_corners():
    walls = box_walls(0.0, 0.0, 1.0, 1.0, 0.1, 3, ("left", "bottom", "right"))
    # 3 rows under the bottom (16 wide incl. corners) + 3 columns each side of height 10
    assert len(walls) == 3 * 16 + 2 * 3 * 10
    assert walls[:, 1].min() == pytest.approx(-0.25)
    assert not np.any((walls[:, 0] > 0) & (walls[:, 0] < 1) & (walls[:, 1] > 0))


def test_polygon_fill_and_distance():
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    pts = fill_polygon(tri, 0.01)
    assert abs(len(pts) * 0.01**2 - 0.5) < 0.01  # area within 2%
    assert inside_polygon(np.array([[0.2, 0.2], [0.8, 0.8]]), tri).tolist() == [True, False]
    np.testing.assert_allclose(distance_to_polygon(np.array([[0.5, -0.5]]), tri), [0.5])


def test_dam_break_counts(examples):
    cfg = sphkit.load_config(examples / "dam_break.toml", overrides={"scene.dx": 0.146 / 24})
    p = plan(cfg)
    assert p.counts["fluid"] == 24 * 48
    assert p.needs.walls and not any(p.needs.periodic)


def test_taylor_green_needs_zero_gravity(examples):
    cfg = sphkit.load_config(examples / "taylor_green.toml", overrides={"gravity": [0.0, -9.81]})
    with pytest.raises(ConfigError, match="taylor_green scene needs gravity"):
        build_scene(cfg)


def test_taylor_green_initial_field_is_divergence_free_and_periodic(examples):
    cfg = sphkit.load_config(examples / "taylor_green.toml", overrides={"scene.dx": 0.05})
    sim = assemble(cfg)
    ps = sim.particles
    assert sim.needs.periodic == (True, True)
    # mean kinetic energy of the sampled field: 1/4 U^2 on a lattice that samples a period
    assert 0.5 * np.mean(np.sum(ps.vel**2, axis=1)) == pytest.approx(0.25, rel=1e-9)


GEOMETRY = {
    "run": {"end_time": 0.01, "output_interval": 0.01, "progress": False},
    "scene": {"name": "geometry", "dx": 0.02,
              "fluids": [{"shape": "rectangle", "x0": 0, "y0": 0, "x1": 0.2, "y1": 0.4,
                          "material": "water"},
                         {"shape": "polygon", "vertices": [[0.5, 0], [0.8, 0], [0.8, 0.3]],
                          "material": "water"}],
              "walls": [{"shape": "box", "x0": 0, "y0": 0, "x1": 1.0, "y1": 0.6},
                        {"shape": "rectangle", "x0": 0.4, "y0": 0, "x1": 0.45, "y1": 0.2}]},
    "materials": [{"name": "water", "density": 1000.0}],
}


def test_geometry_scene_builds_and_removes_overlaps(tmp_path):
    cfg = validate_config(GEOMETRY)
    setup = build_scene(cfg)
    fluid = np.concatenate([b.pos for b in setup.blocks if b.kind == "fluid"])
    walls = np.concatenate([b.pos for b in setup.blocks if b.kind == "wall"])
    from scipy.spatial import cKDTree

    d, _ = cKDTree(walls).query(fluid)
    assert d.min() >= 0.02 * 0.99  # no fluid on top of a wall particle
    assert len(fluid) == 10 * 20 + len(fill_polygon(np.array([[0.5, 0], [0.8, 0], [0.8, 0.3]]),
                                                     0.02))
    ds = sphkit.run(cfg, output=tmp_path / "geo.nc")
    assert ds.attrs["status"] == "completed"


def test_geometry_scene_rejects_bad_primitives():
    bad = {**GEOMETRY, "scene": {**GEOMETRY["scene"], "fluids": [
        {"shape": "rectangle", "x0": 0.3, "y0": 0, "x1": 0.2, "y1": 0.4, "material": "water"}]}}
    with pytest.raises(ConfigError, match="x1 > x0"):
        validate_config(bad)
    worse = {**GEOMETRY, "scene": {**GEOMETRY["scene"], "fluids": [
        {"shape": "circle", "r": 1, "material": "water"}]}}
    with pytest.raises(ConfigError, match="scene.fluids.0"):
        validate_config(worse)
