"""sphkit plot RUN.nc: particle snapshots coloured by a field (walls grey, equal aspect,
colour bar with units) and gif animations of the frames; the study branch is untouched."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sphkit.cli import _dataset_kind, main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run_files import write_run_file  # noqa: E402

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")

FRAMES = 5


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> Path:
    return write_run_file(tmp_path_factory.mktemp("run") / "tank.nc", frames=FRAMES)


def test_default_snapshots_are_first_middle_and_last_frames(run_file, tmp_path):
    assert main(["plot", str(run_file), "-d", str(tmp_path), "--dpi", "50"]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["tank_speed_0000.png", "tank_speed_0002.png", "tank_speed_0004.png"]
    with Image.open(tmp_path / pngs[0]) as im:
        assert im.format == "PNG"
        assert im.size[0] == 320  # 6.4 in at 50 dpi


def test_figure_colours_non_wall_particles_by_the_field(run_file):
    from sphkit.post.reader import open_run_lazy, read_frame
    from sphkit.post.snapshots import WALL_GREY, ParticleFigure, scan

    with open_run_lazy(run_file) as ds:
        wall = ds["kind"].values.astype(str) == "wall"
        ext = scan(ds, [1, 3], "p")
        pic = ParticleFigure(ds, "p", ext, dpi=50)
        arr = read_frame(ds, 3, ["x", "y", "p"])
        pic.update(arr, 0.3)
        p13 = ds["p"].values[[1, 3]][:, ~wall]
    np.testing.assert_array_equal(pic.parts.get_array(), arr["p"][~wall])
    np.testing.assert_array_equal(pic.parts.get_offsets()[:, 0], arr["x"][~wall])
    assert len(pic.walls.get_offsets()) == wall.sum() > 0
    np.testing.assert_allclose(pic.walls.get_facecolor()[0][:3], [float(WALL_GREY)] * 3)
    assert pic.parts.get_clim() == (p13.min(), p13.max())  # shared by the frames drawn
    assert pic.ax.get_aspect() == 1.0
    assert pic.fig.axes[1].get_ylabel() == "pressure (Pa)"


def test_field_chosen_by_long_name_and_speed_by_default(run_file, tmp_path):
    from sphkit.post.reader import open_run_lazy, read_frame

    assert main(["plot", str(run_file), "-d", str(tmp_path), "--field", "density",
                 "--times", "0.2", "--dpi", "40"]) == 0
    assert [p.name for p in tmp_path.glob("*.png")] == ["tank_rho_0002.png"]
    with open_run_lazy(run_file) as ds:
        s = read_frame(ds, 2, ["speed"])["speed"]
        np.testing.assert_allclose(s, np.hypot(ds["u"].values[2], ds["v"].values[2]),
                                   rtol=1e-15)


def test_unknown_field_refused_naming_the_valid_ones(run_file, tmp_path, capsys):
    assert main(["plot", str(run_file), "-d", str(tmp_path), "--field", "vorticity"]) == 2
    err = capsys.readouterr().err
    assert "sphkit: error: --field 'vorticity': not a particle field of this run" in err
    assert "valid fields: speed, mass, x, y, u, v, p, rho, mu" in err
    assert not list(tmp_path.glob("*.png"))


def test_bad_dpi_refused(run_file, tmp_path, capsys):
    assert main(["plot", str(run_file), "-d", str(tmp_path), "--dpi", "0"]) == 2
    assert "--dpi 0.0: must be a positive number of dots per inch" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.png"))


def test_gif_animation_has_one_image_per_frame(run_file, tmp_path, monkeypatch):
    monkeypatch.setattr("shutil.which", lambda _name: None)  # no ffmpeg: gif
    from sphkit.post.animation import animate

    out = animate(run_file, output=tmp_path / "all.gif", dpi=30, progress=False)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == FRAMES
    assert main(["plot", str(run_file), "--animate", str(tmp_path / "two.gif"), "--times",
                 "0", "0.4", "--dpi", "30"]) == 0
    with Image.open(tmp_path / "two.gif") as im:
        assert im.n_frames == 2


def test_mp4_without_ffmpeg_refused(run_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("shutil.which", lambda _name: None)
    assert main(["plot", str(run_file), "--animate", str(tmp_path / "a.mp4")]) == 2
    assert "an mp4 animation needs ffmpeg on the PATH" in capsys.readouterr().err


def test_plain_counter_without_tqdm(monkeypatch, capsys):
    from sphkit.post.animation import progress_bar

    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm raises ImportError
    bar = progress_bar(3, "animating")
    for _ in range(3):
        bar.update(1)
    bar.close()
    assert "animating: frame 3/3" in capsys.readouterr().err


def test_an_option_of_the_other_kind_of_file_is_refused(run_file, capsys):
    assert main(["plot", str(run_file), "--probe", "front"]) == 2
    assert f"--probe applies to a study file; {str(run_file)!r} is a run file" in (
        capsys.readouterr().err)


def test_plot_dispatches_on_the_file_kind(run_file, tmp_path):
    study = tmp_path / "study.nc"
    xr.Dataset({"front": (("case", "probe_time"), np.zeros((2, 3)))}).to_netcdf(study)
    other = tmp_path / "other.nc"
    xr.Dataset({"a": ("t", np.zeros(3))}).to_netcdf(other)
    assert _dataset_kind(str(study)) == "study"
    assert _dataset_kind(str(run_file)) == "run"
    from sphkit.api.errors import ConfigError

    with pytest.raises(ConfigError, match="neither a study dataset .* nor a run file"):
        _dataset_kind(str(other))
