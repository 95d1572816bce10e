"""Config loading, validation errors (one paragraph each) and overrides."""

import json
import subprocess
import sys

import pytest

import sphkit
from sphkit.api.errors import ConfigError
from sphkit.engine.config import load_config, parse_value, validate_config

BASE = """
[run]
end_time = 0.1
output_interval = 0.05
[scene]
name = "dam_break"
column_width = 0.1
column_height = 0.2
tank_length = 0.4
tank_height = 0.3
dx = 0.01
[scheme]
name = "wcsph"
[kernel]
name = "cubic_spline"
[[materials]]
name = "water"
density = 1000.0
rheology = { model = "newtonian", mu = 1e-3 }
"""


@pytest.fixture
def cfg_file(tmp_path):
    def write(text=BASE, suffix=".toml"):
        p = tmp_path / f"case{suffix}"
        p.write_text(text)
        return p
    return write


def test_loads_toml_with_defaults(cfg_file):
    cfg = load_config(cfg_file())
    assert cfg.scene.options.dx == 0.01
    assert cfg.kernel.h_over_dx == 1.5
    assert cfg.boundary.name == "dummy_particles"
    assert cfg.material("water").rheology.options.mu == 1e-3


def test_yaml_and_json_load_to_the_same_config(cfg_file):
    import tomllib

    import yaml

    raw = tomllib.loads(BASE)
    a = load_config(cfg_file())
    b = load_config(cfg_file(yaml.safe_dump(raw), ".yaml"))
    c = load_config(cfg_file(json.dumps(raw), ".json"))
    assert a.to_dict() == b.to_dict() == c.to_dict()


def test_resolved_config_round_trips():
    cfg = load_config_text(BASE)
    again = validate_config(json.loads(cfg.to_json()))
    assert again.to_dict() == cfg.to_dict()


def load_config_text(text):
    import tomllib

    return validate_config(tomllib.loads(text))


def test_typo_in_key_names_key_plugin_and_suggestion():
    with pytest.raises(ConfigError) as info:
        load_config_text(BASE.replace("column_width", "colum_width"))
    msg = str(info.value)
    assert "unknown key 'scene.colum_width'" in msg
    assert "scene plugin 'dam_break'" in msg and "Did you mean 'column_width'" in msg


def test_unknown_plugin_name_lists_registered():
    with pytest.raises(ConfigError) as info:
        load_config_text(BASE.replace('name = "wcsph"', 'name = "wcspk"'))
    msg = str(info.value)
    assert "scheme.name = 'wcspk'" in msg and "Did you mean 'wcsph'" in msg
    assert "Registered scheme plugins:" in msg


def test_negative_dx_names_field_value_and_unit():
    with pytest.raises(ConfigError) as info:
        load_config_text(BASE.replace("dx = 0.01", "dx = -0.01"))
    msg = str(info.value)
    assert "scene.dx = -0.01" in msg and "greater than 0" in msg and "m" in msg
    assert "dam_break" in msg


def test_column_larger_than_tank():
    with pytest.raises(ConfigError, match="column_width = 0.5 m is larger than tank_length"):
        load_config_text(BASE.replace("column_width = 0.1", "column_width = 0.5"))


def test_unknown_top_level_section_and_missing_run():
    with pytest.raises(ConfigError, match="unknown key 'scheem'"):
        load_config_text(BASE + '\n[scheem]\nname = "x"\n')
    with pytest.raises(ConfigError, match="run is required"):
        load_config_text(BASE.split("[scene]")[0].replace("[run]", "[runx]") + "[scene]" +
                         BASE.split("[scene]")[1])


def test_rheology_parameters_validated_by_the_plugin():
    with pytest.raises(ConfigError) as info:
        load_config_text(BASE.replace("mu = 1e-3", "mu = -1"))
    assert "materials.water.rheology.mu = -1" in str(info.value)
    assert "rheology plugin 'newtonian'" in str(info.value)


def test_overrides_by_dotted_key_and_material_name(cfg_file):
    cfg = load_config(cfg_file(), overrides=["scene.dx=0.02", "materials.water.density=998",
                                             "scheme.integrator=symplectic"])
    assert cfg.scene.options.dx == 0.02
    assert cfg.material("water").density == 998
    assert cfg.scheme.options.integrator == "symplectic"
    again = cfg.with_overrides({"kernel.h_over_dx": 1.2})
    assert again.kernel.h_over_dx == 1.2 and again.scene.options.dx == 0.02


def test_override_of_unknown_material_is_an_error(cfg_file):
    with pytest.raises(ConfigError, match="no entry named 'sand'"):
        load_config(cfg_file(), overrides=["materials.sand.density=2000"])


def test_parse_value():
    assert parse_value("0.5") == 0.5 and parse_value("true") is True
    assert parse_value("[1, 2]") == [1, 2] and parse_value("wcsph") == "wcsph"
    assert parse_value('{ model = "newtonian", mu = 1.0 }') == {"model": "newtonian", "mu": 1.0}


def test_missing_file_and_bad_syntax(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\n")
    with pytest.raises(ConfigError, match="could not be parsed"):
        load_config(bad)


def test_scene_material_must_be_defined():
    cfg = load_config_text(BASE.replace('name = "water"', 'name = "oil"'))
    with pytest.raises(ConfigError, match="material 'water' is not defined"):
        sphkit.engine.assembly.plan(cfg)


@pytest.mark.parametrize("edit, expect", [
    (("column_width", "colum_width"), "unknown key 'scene.colum_width'"),
    (('name = "wcsph"', 'name = "wcspk"'), "unknown scheme plugin 'wcspk'"),
    (("dx = 0.01", "dx = -0.01"), "scene.dx = -0.01"),
    (("column_width = 0.1", "column_width = 0.5"), "larger than tank_length"),
])
def test_cli_prints_one_paragraph_without_traceback(tmp_path, edit, expect):
    p = tmp_path / "bad.toml"
    p.write_text(BASE.replace(*edit))
    res = subprocess.run([sys.executable, "-m", "sphkit.cli", "plan", str(p)],
                         capture_output=True, text=True)
    assert res.returncode == 2
    assert expect in res.stderr
    assert "Traceback" not in res.stderr and res.stderr.startswith("sphkit: error:")
    assert len(res.stderr.strip().splitlines()) <= 2
