"""The geometry scene's block layout (docs/geometry.md): what overlaps do, and the example
examples/geometry_obstacle.toml runs."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.engine.assembly import build_scene
from sphkit.engine.config import load_config, validate_config
from sphkit.scenes.lattice import inside_polygon, lattice

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "geometry_obstacle.toml"
DX = 0.02


def scene(fluids, walls):
    return build_scene(validate_config({
        "run": {"end_time": 0.01, "output_interval": 0.01, "progress": False},
        "scene": {"name": "geometry", "dx": DX, "fluids": fluids, "walls": walls},
        "materials": [{"name": "water", "density": 1000.0},
                      {"name": "oil", "density": 900.0}]}))


def rect(x0, y0, x1, y1, **kw):
    return {"shape": "rectangle", "x0": x0, "y0": y0, "x1": x1, "y1": y1, **kw}


BOX = {"shape": "box", "x0": 0, "y0": 0, "x1": 1.0, "y1": 0.6}


def parts(setup, kind):
    return [b for b in setup.blocks if b.kind == kind]


def min_spacing(points):
    d, _ = cKDTree(points).query(points, k=2)
    return d[:, 1].min()


def test_overlapping_fluid_blocks_first_listed_keeps_its_particles():
    column = rect(0, 0, 0.2, 0.4, material="water")
    layer = rect(0, 0, 1.0, 0.1, material="oil")
    a, b = parts(scene([column, layer], [BOX]), "fluid")
    assert (a.material, b.material) == ("water", "oil")
    assert len(a.pos) == 10 * 20  # the whole column
    assert len(b.pos) == 50 * 5 - 10 * 5  # the layer less the 10 x 5 cells under the column
    both = np.concatenate([a.pos, b.pos])
    assert min_spacing(both) > 0.99 * DX  # no two particles share a place
    # listed the other way round, the layer keeps the overlap
    b2, a2 = parts(scene([layer, column], [BOX]), "fluid")
    assert (len(b2.pos), len(a2.pos)) == (250, 200 - 50)


def test_fluid_inside_a_solid_wall_is_removed_even_where_the_wall_is_hollow():
    """A solid rectangle keeps only the rows within `layers` dx of its outline: its core has
    no wall particle, yet fluid laid over it must not stay inside."""
    block = rect(0.3, 0.0, 0.7, 0.4)  # 20 x 20 cells: the core is empty of wall particles
    setup = scene([rect(0, 0, 1.0, 0.5, material="water")], [BOX, block])
    (fluid,) = parts(setup, "fluid")
    (walls,) = parts(setup, "wall")
    verts = np.array([[0.3, 0.0], [0.7, 0.0], [0.7, 0.4], [0.3, 0.4]])
    core = lattice(0.3, 0.0, 0.7, 0.4, DX)
    assert len(walls.pos) < len(core) + 3 * 60 * 3  # hollow: fewer than a full block
    assert not inside_polygon(fluid.pos, verts).any()
    assert cKDTree(walls.pos).query(fluid.pos)[0].min() > 0.99 * DX
    assert len(fluid.pos) == 50 * 25 - 20 * 20


def test_overlapping_walls_do_not_double_particles():
    floor = rect(-0.06, -0.06, 1.06, 0.0)  # the box's bottom rows again, and a bit more
    setup = scene([rect(0, 0, 0.2, 0.2, material="water")], [BOX, floor])
    (walls,) = parts(setup, "wall")
    (alone,) = parts(scene([rect(0, 0, 0.2, 0.2, material="water")], [BOX]), "wall")
    assert min_spacing(walls.pos) > 0.99 * DX
    assert len(walls.pos) == len(alone.pos)  # the floor adds nothing the box has


def test_a_fluid_block_left_empty_is_an_error_naming_it():
    inside = rect(0.4, 0.0, 0.6, 0.2, material="oil")
    with pytest.raises(ConfigError, match=r"scene\.fluids\.1 \(rectangle\) lays no fluid"):
        scene([rect(0, 0, 1.0, 0.5, material="water"), inside], [BOX])


def test_the_example_lays_out_its_blocks_as_documented():
    setup = build_scene(load_config(EXAMPLE, overrides={"scene.dx": DX}))
    column, floor = parts(setup, "fluid")
    assert len(column.pos) == 15 * 25  # 0.3 x 0.5 m in cells of 0.02 m
    wedge = np.array([[0.6, 0.0], [0.9, 0.0], [0.9, 0.15]])
    assert not inside_polygon(floor.pos, wedge).any()
    assert floor.pos[:, 0].min() > 0.3  # the column's cells belong to the column
    assert floor.pos[:, 1].max() < 0.04


def test_the_example_runs_a_few_steps(tmp_path):
    ds = sphkit.run(EXAMPLE, output=tmp_path / "geo.nc",
                    overrides={"scene.dx": DX, "run.end_time": 0.02,
                               "run.output_interval": 0.01, "run.progress": False})
    assert ds.attrs["status"] == "completed"
    assert int(ds.attrs["steps"]) >= 10
    fluid = (ds["kind"] == "fluid").values
    assert np.isfinite(ds["p"].values[-1][fluid]).all()
    # the column starts to fall: its top has moved down, nothing has left the tank
    y = ds["y"].values
    assert y[-1][fluid].max() < y[0][fluid].max()
    assert (ds["x"].values[-1][fluid] > 0).all() and (ds["x"].values[-1][fluid] < 1.2).all()
    ds.close()
