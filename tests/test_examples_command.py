"""`sphkit examples`: the example configs are package data (one copy: the repository's
examples/ folder is the package sphkit.examples), listed with a description and copied out
so that they run."""

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from sphkit.cli import main
from sphkit.engine.config import load_config
from sphkit.engine.examples import copy_examples, example_root, list_examples

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def cli(capsys, *argv):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_the_shipped_examples_are_the_repository_files():
    """In a checkout (editable install) the package data is examples/ itself: no copy."""
    assert example_root().resolve() == EXAMPLES.resolve()
    names = {e.name for e in list_examples()}
    on_disk = {p.relative_to(EXAMPLES).with_suffix("").as_posix()
               for p in [*EXAMPLES.glob("*.toml"), *EXAMPLES.glob("presets/*.toml")]}
    assert names == on_disk


def test_pyproject_ships_every_example_as_package_data():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert meta["package-dir"]["sphkit.examples"] == "examples"
    assert "sphkit.examples" in meta["packages"]
    globs = meta["package-data"]["sphkit.examples"]
    shipped = {p for g in globs for p in EXAMPLES.glob(g)}
    assert shipped == {*EXAMPLES.glob("*.toml"), *EXAMPLES.glob("presets/*.toml")}


def test_listing_names_every_example_with_its_kind_and_a_description(capsys):
    code, out, err = cli(capsys, "examples")
    assert code == 0, err
    lines = out.splitlines()
    for e in list_examples():
        (line,) = [x for x in lines if x.split()[0] == e.name]
        assert e.kind in line.split()[1]
        assert len(e.description) > 15 and e.description in line
    dam = {e.name: e for e in list_examples()}["dam_break"]
    assert dam.description.startswith("Dam break over a dry bed")
    assert all(len(x) < 140 for x in lines)


def test_a_copied_run_config_is_identical_and_loads(capsys, tmp_path):
    code, out, err = cli(capsys, "examples", "dam_break", "-d", tmp_path / "new")
    assert code == 0, err
    copied = tmp_path / "new" / "dam_break.toml"
    assert out.split() == [str(copied)]
    assert copied.read_bytes() == (EXAMPLES / "dam_break.toml").read_bytes()
    assert load_config(copied).scene.name == "dam_break"


def test_a_study_is_copied_with_its_base_config(tmp_path):
    paths = copy_examples(["landslide_rheologies"], tmp_path)
    assert [p.name for p in paths] == ["landslide_rheologies.toml", "landslide.toml"]
    from sphkit.study.spec import load_study

    study = load_study(tmp_path / "landslide_rheologies.toml")
    assert len(study.cases) == 4


def test_an_unknown_name_is_refused_with_a_suggestion(capsys, tmp_path):
    code, _, err = cli(capsys, "examples", "dam_brake", "-d", tmp_path)
    assert code == 2
    assert err.startswith("sphkit: error: example 'dam_brake': no such example")
    assert "Did you mean 'dam_break'" in err
    assert list(tmp_path.iterdir()) == []


def test_a_different_file_is_not_written_over_unless_asked(capsys, tmp_path):
    mine = tmp_path / "landslide.toml"
    mine.write_text("# my own landslide\n")
    code, _, err = cli(capsys, "examples", "landslide_schemes", "-d", tmp_path)
    assert code == 2 and str(mine) in err and "--overwrite" in err
    assert mine.read_text() == "# my own landslide\n"
    assert not (tmp_path / "landslide_schemes.toml").exists()  # nothing copied
    code, _, err = cli(capsys, "examples", "landslide_schemes", "-d", tmp_path, "--overwrite")
    assert code == 0, err
    assert mine.read_bytes() == (EXAMPLES / "landslide.toml").read_bytes()


def test_an_identical_file_is_left_alone_and_presets_keep_their_folder(tmp_path):
    copy_examples(["presets/sand"], tmp_path)
    target = tmp_path / "presets" / "sand.toml"
    before = target.stat().st_mtime_ns
    assert copy_examples(["presets/sand.toml"], tmp_path) == [target]
    assert target.stat().st_mtime_ns == before


def test_all_copies_every_example(capsys, tmp_path):
    code, out, err = cli(capsys, "examples", "--all", "-d", tmp_path)
    assert code == 0, err
    assert len(out.splitlines()) == len(list_examples())
    for e in list_examples():
        assert (tmp_path / f"{e.name}.toml").read_bytes() == \
            (EXAMPLES / f"{e.name}.toml").read_bytes()


def test_a_wheel_carries_the_examples_and_lists_them_when_installed(tmp_path):
    """What a pip user gets: build the wheel, install it into a folder without the
    repository, and list and copy the examples from there."""
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(ROOT)], capture_output=True, text=True)
    if build.returncode != 0:
        pytest.skip(f"pip wheel could not build here: {build.stderr[-300:]}")
    (wheel,) = wheels.glob("sphkit-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "sphkit/examples/dam_break.toml" in names
    assert "sphkit/examples/presets/sand.toml" in names
    assert not [n for n in names if n.startswith("sphkit/examples/plugins")]
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = ("from sphkit.engine.examples import example_root, copy_examples; "
            "print(example_root()); copy_examples(['dam_break'], 'out')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env={"PYTHONPATH": str(target), "PATH": ""})
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()) == target / "sphkit" / "examples"
    assert (tmp_path / "out" / "dam_break.toml").read_bytes() == \
        (EXAMPLES / "dam_break.toml").read_bytes()
