"""The bad-input catalogue of issue 17: every bad config, study file, --set override and saved
study dataset is refused through the CLI with exit status 2, one ``sphkit: error:``
paragraph naming the offending key or value, and no traceback; or it is a documented
acceptance (docs/trust.md). Nothing here runs a simulation: configs go through
``sphkit plan``, studies through ``sphkit compare``, which refuse before any case starts.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from sphkit.api.errors import ConfigError
from sphkit.api.strict import REPR_CHARS, bounded_repr, number_fields
from sphkit.cli import main
from sphkit.engine import config as config_mod
from sphkit.engine.config import format_validation_error, validate_config
from sphkit.engine.registry import distribution_registry
from sphkit.study import spec as spec_mod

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
KO = "dambreak_front_KO1996_experiment_pysph"
MAX_MESSAGE = 3000  # characters: one paragraph, values quoted within REPR_CHARS


def sphkit(capsys, *argv: str) -> tuple[int, str, str]:
    """Run the CLI in this process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(result: tuple[int, str, str], *needles: str) -> str:
    code, _, err = result
    assert code == 2, f"exit {code}, stderr: {err[-600:]}"
    assert err.startswith("sphkit: error:") or "\nsphkit: error:" in err, err[-600:]
    assert "Traceback" not in err
    assert len(err) < MAX_MESSAGE, f"{len(err)} characters"
    for needle in needles:
        assert needle in err, f"{needle!r} not in: {err}"
    return err


@pytest.fixture
def base(tmp_path: Path) -> Path:
    p = tmp_path / "base.toml"
    p.write_text(BASE)
    return p


# -- files that are not a config ------------------------------------------------------------
FILES = [
    ("png.toml", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "is a binary file"),
    ("nul.yaml", b"run:\x00 {}\n", "is a binary file"),
    ("latin1.toml", BASE.replace("water", "eau-\u00e9").encode("latin-1"), "is not UTF-8 text"),
    ("latin1.yaml", "name: caf\u00e9\n".encode("latin-1"), "byte 0xe9 on line 1"),
    ("latin1.json", '{"name": "caf\u00e9"}'.encode("latin-1"), "is not UTF-8 text"),
    ("cp1252.toml", b"# \x93quoted\x94\n", "byte 0x93"),
    ("utf16.toml", "[run]\n".encode("utf-16"), "is a binary file"),
    ("empty.toml", b"", "run is required"),
    ("empty.yaml", b"", "must hold a table/mapping at top level"),
    ("list.yaml", b"- 1\n- 2\n", "must hold a table/mapping at top level; got list"),
    ("number.json", b"3", "must hold a table/mapping at top level; got int"),
    ("string.json", b'"run"', "got str"),
    ("bad.toml", b"[run\nend_time = 1\n", "could not be parsed"),
    ("dupkey.toml", b"[run]\nend_time = 1\nend_time = 2\n", "could not be parsed"),
    ("bad.yaml", b"run: [1, 2\n", "could not be parsed"),
    ("tabs.yaml", b"run:\n\t- 1\n", "could not be parsed"),
    ("bad.json", b'{"run": }', "could not be parsed"),
    ("trailing.json", b'{"run": {}} x', "could not be parsed"),
    ("deep.json", b"[" * 100_000 + b"]" * 100_000, "nests tables or lists too deeply"),
    ("deep.toml", b"v = " + b"[" * 100_000 + b"]" * 100_000, "nests tables or lists too deep"),
    ("deep.yaml", b"v: " + b"[" * 100_000 + b"]" * 100_000, "nests tables or lists too deep"),
    ("deep64.json", b'{"v": ' + b"[" * 80 + b"]" * 80 + b"}", "nest deeper than 64 levels"),
    ("wide.json", b'{"v": [' + b"0," * 150_000 + b"0]}", "holds more than 100000 values"),
    ("config.txt", BASE.encode(), "unknown format '.txt'"),
    ("config", BASE.encode(), "unknown format ''"),
    ("config.ini", b"[run]\n", "unknown format '.ini'"),
]


@pytest.mark.parametrize("name, content, needle", FILES, ids=[f[0] for f in FILES])
def test_a_file_that_is_not_a_config_is_refused(capsys, tmp_path, name, content, needle):
    p = tmp_path / name
    p.write_bytes(content)
    named = () if needle.endswith("is required") else (f"config file {str(p)!r}",)
    assert_refused(sphkit(capsys, "plan", p), needle, *named)


def test_a_missing_path_and_a_directory_are_refused(capsys, tmp_path):
    assert_refused(sphkit(capsys, "plan", tmp_path / "nope.toml"), "does not exist")
    (tmp_path / "dir.toml").mkdir()
    assert_refused(sphkit(capsys, "plan", tmp_path / "dir.toml"), "is a directory")


def test_a_file_over_the_size_limit_is_refused_unread(capsys, tmp_path):
    p = tmp_path / "huge.toml"
    p.write_bytes(b"#" * (config_mod.MAX_FILE_BYTES + 1))
    assert_refused(sphkit(capsys, "plan", p), f"a config file may be at most "
                                              f"{config_mod.MAX_FILE_BYTES} bytes")


def test_a_utf8_bom_is_accepted(capsys, tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert sphkit(capsys, "plan", p)[0] == 0


def _alias_bomb(levels: int = 9) -> str:
    """YAML whose last anchor expands to 10**levels items (a billion laughs at 9)."""
    rows = ["bomb:", "  a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    rows += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]"
             for i in range(1, levels + 1)]
    return "\n".join(rows) + "\n"


def test_a_billion_laughs_yaml_config_is_refused_before_it_is_formatted(capsys, tmp_path):
    import yaml

    raw = tomllib.loads(BASE)
    text = _alias_bomb() + yaml.safe_dump(raw).replace("dx: 0.01", "dx: *a9")
    p = tmp_path / "bomb.yaml"
    p.write_text(text)
    assert_refused(sphkit(capsys, "plan", p), "holds more than 100000 values",
                   "YAML aliases counted at every use")


def test_a_billion_laughs_value_is_quoted_within_the_bound():
    """A value that reaches the error formatter without read_file (plain data from Python)
    is quoted in at most REPR_CHARS characters, without walking its 10**9 leaves."""
    leaf: list = [1] * 10
    for _ in range(8):
        leaf = [leaf] * 10
    raw = tomllib.loads(BASE)
    raw["scene"]["dx"] = leaf
    with pytest.raises(ConfigError) as exc:
        validate_config(raw)
    msg = str(exc.value)
    assert msg.startswith("scene.dx = [[[[") and len(msg) < 2 * REPR_CHARS + 200
    assert len(bounded_repr(leaf)) <= REPR_CHARS
    assert bounded_repr({"a": 1, "b": [1, 2]}) == repr({"a": 1, "b": [1, 2]})


def test_an_alias_bomb_in_a_study_file_is_refused(capsys, tmp_path, base):
    p = tmp_path / "study.yaml"
    p.write_text(_alias_bomb() + 'base: base.toml\nvary:\n  "scene.dx": *a9\n')
    assert_refused(sphkit(capsys, "compare", p), "holds more than 100000 values")


# -- --set overrides -------------------------------------------------------------------------
ISPH = "scheme.name=\"isph_three_step\""
SET = [
    # booleans are not numbers (pydantic's lax mode took true as 1)
    (["run.end_time=true"], "run.end_time = true: must be a number, not a boolean"),
    (["run.output_interval=false"], "run.output_interval = false: must be a number"),
    (["run.probe_interval=true"], "run.probe_interval = true: must be a number"),
    (["run.dt=true"], "run.dt = true: must be a number, not a boolean"),
    (["run.max_steps=true"], "run.max_steps = true: must be a number, not a boolean"),
    (["run.max_speed=true"], "run.max_speed = true: must be a number"),
    (["run.neighbor_skin=true"], "run.neighbor_skin = true: must be a number"),
    (["materials.water.density=true"], "materials.water.density = true: must be a number"),
    (["kernel.h_over_dx=true"], "kernel.h_over_dx = true: must be a number in [0.5, 4]"),
    (["scene.dx=true"], "scene.dx = true: must be a number, not a boolean"),
    (["scene.column_width=false"], "scene.column_width = false: must be a number"),
    (["gravity=[true, -9.81]"], "gravity.0 = true: must be a number, not a boolean"),
    (["gravity=[0.0, false]"], "gravity.1 = false: must be a number"),
    (["materials.water.rheology.mu=true"], "materials.water.rheology.mu = true: must be a "
                                           "number, not a boolean (true/false) (mu: "),
    (["scheme.artificial_viscosity=true"], "scheme.artificial_viscosity = true: must be a"),
    (["scheme.sound_speed_factor=true"], "scheme.sound_speed_factor = true"),
    (["scheme.delta=false"], "scheme.delta = false: must be a number"),
    ([ISPH, "scheme.ppe.tolerance=true"], "scheme.ppe.tolerance = true: must be a number"),
    ([ISPH, "scheme.alpha=true"], "scheme.alpha = true: must be a number"),
    (["run.health.volume=true"], "run.health.volume = True: must be a mode"),
    (["run.health.volume.bound=true"], "run.health.volume.bound = true: must be a number"),
    # not finite, out of range, overflowing
    (["run.end_time=nan"], "run.end_time = nan: Input should be a finite number"),
    (["run.end_time=inf"], "run.end_time = inf: Input should be a finite number"),
    (["run.end_time=-1.0"], "run.end_time = -1.0: Input should be greater than 0"),
    (["run.end_time=0"], "run.end_time = 0: Input should be greater than 0"),
    (["run.output_interval=-inf"], "run.output_interval = -inf"),
    (["gravity=[nan, -9.81]"], "gravity.0 = nan: Input should be a finite number"),
    (["gravity=[0.0, -inf]"], "gravity.1 = -inf: Input should be a finite number"),
    (["gravity=[0.0]"], "gravity"),
    (["gravity=[0, 1, 2]"], "gravity"),
    (["materials.water.density=nan"], "materials.water.density = nan"),
    (["materials.water.density=0"], "materials.water.density = 0: Input should be greater"),
    (["materials.water.density=-1000"], "materials.water.density = -1000"),
    (["materials.water.rheology.mu=nan"], "materials.water.rheology.mu = nan"),
    (["materials.water.rheology.mu=-1"], "materials.water.rheology.mu = -1"),
    (["run.max_speed=1e300"], "run.max_speed = 1e+300: must be at most 1e+150 m/s"),
    (["run.max_speed=0"], "run.max_speed = 0"),
    (["run.max_steps=1e300"], "run.max_steps = 1e+300"),
    (["run.max_steps=1.5"], "run.max_steps = 1.5"),
    (["run.max_steps=0"], "run.max_steps = 0"),
    (["run.neighbor_skin=2"], "run.neighbor_skin = 2"),
    (["scene.dx=1e-300"], "dx = 1e-300 m over a", "more than 1e+08"),
    (["scene.dx=1e-6"], "dx = 1e-06 m over a", "more than 1e+08"),
    (["scene.tank_length=1e300"], "over a 1e+300 x", "raise dx or make the geometry smaller"),
    (["scene.dx=1e300"], "dx = 1e+300 m leaves fewer than 4 particles"),
    (["scene.dx=0"], "scene.dx = 0"),
    (["scene.dx=-0.01"], "scene.dx = -0.01"),
    (["scene.dx=nan"], "scene.dx = nan"),
    (["kernel.h_over_dx=0.1"], "kernel.h_over_dx = 0.1: must be a number in [0.5, 4]"),
    (["kernel.h_over_dx=nan"], "kernel.h_over_dx = nan"),
    (["kernel.h_over_dx=\"big\""], "kernel.h_over_dx = 'big'"),
    # wrong types
    (["run.end_time=\"soon\""], "run.end_time = 'soon'"),
    (["run.end_time=[1, 2]"], "run.end_time = [1, 2]"),
    (["run.end_time={ a = 1 }"], "run.end_time = {'a': 1}"),
    (["run.output=7"], "run.output = 7"),
    (["run.progress=\"yes\""], "run.progress = 'yes': must be true or false"),
    (["run.progress=1"], "run.progress = 1: must be true or false"),
    ([ISPH, "scheme.ppe.warm_start=\"off\""], "scheme.ppe.warm_start = 'off': must be true"),
    (["run=1"], "run = 1"),
    (["scene=1"], "scene = 1"),
    (["materials=[]"], "materials"),
    (["materials=\"water\""], "materials"),
    (["kernel.name=7"], "kernel.name = 7: must be a plugin name (a string)"),
    (["scene.name=[1]"], "scene.name = [1]"),
    # unknown names, with did-you-mean and the registered ones
    (["scheme.name=\"wcsp\""], "scheme.name = 'wcsp'", "Did you mean 'wcsph'?"),
    (["kernel.name=\"cubic\""], "kernel.name = 'cubic'", "Registered kernel plugins:"),
    (["boundary.name=\"mirror\""], "boundary.name = 'mirror'"),
    (["scene.name=\"dambreak\""], "Did you mean 'dam_break'?"),
    (["materials.water.rheology.model=\"bingam\""], "Did you mean 'bingham'?"),
    (["materials.water.rheology={ mu = 1.0 }"], "needs model = <rheology plugin>"),
    # "Valid keys" are those of the table the typo is in
    (["run.end_tme=1"], "unknown key 'run.end_tme'", "Did you mean 'end_time'?",
     "Valid keys: end_time, output_interval"),
    (["run.healt={}"], "unknown key 'run.healt'", "Valid keys: end_time"),
    (["materials.water.densty=1"], "unknown key 'materials.water.densty'",
     "Valid keys: name, density, rheology."),
    (["materials.water.rheology.muu=1"], "unknown key 'materials.water.rheology.muu'",
     "Valid keys: model, mu."),
    (["kernel.h_over_d=1.3"], "unknown key 'kernel.h_over_d'", "Did you mean 'h_over_dx'?",
     "Valid keys: name, h_over_dx."),
    (["scene.colum_width=0.1"], "unknown key 'scene.colum_width'",
     "Valid keys: name, column_width"),
    (["scheme.alpha=0.2"], "unknown key 'scheme.alpha' (scheme plugin 'wcsph')",
     "Valid keys: name, sound_speed"),
    ([ISPH, "scheme.ppe.tolerence=1e-6"], "unknown key 'scheme.ppe.tolerence'",
     "Did you mean 'tolerance'?", "Valid keys: solver, preconditioner, tolerance"),
    (["boundary.name=\"dummy_particles\"", "boundary.layer=3"],
     "unknown key 'boundary.layer'", "Valid keys: name"),
    (["boundary.layers=3"], "boundary needs name = <plugin name>; a table that is given"),
    (["run.health.volum=0.1"], "unknown key 'volum' of [run.health]",
     "Valid keys: density_error, energy, volume"),
    (["run.health.volume.mod=\"off\""], "unknown key 'mod' of a health check",
     "Valid keys: mode, bound"),
    (["gravty=[0, -9.81]"], "unknown key 'gravty'", "Valid keys: run, scene"),
    # malformed overrides
    (["run.end_time"], "override 'run.end_time' must look like dotted.key=value"),
    (["materials.lava.density=1"], "override key 'materials.lava': no entry named 'lava'",
     "Entries: ['water']"),
    (["materials.watr.density=1"], "Did you mean 'water'?"),
    (["run.end_time.x=1"], "run.end_time' is not a table"),
    (["run.end_time.x.y=1"], "parent is a value, not a table"),
    (["run.end_time=" + "[" * 70 + "]" * 70], "nest deeper than 64 levels"),
    # values whose run would not advance: refused by sphkit plan's limits (engine/limits.py)
    (["materials.water.density=1e-300"], "the viscous limit of wcsph",
     "max_steps_estimate"),
    (["gravity=[0.0, -1e300]"], "time would not advance", "Allowed: a finite first step > 0"),
]


@pytest.mark.parametrize("sets, needles", [(s[0], s[1:]) for s in SET],
                         ids=[" ".join(s[0])[:60] for s in SET])
def test_a_bad_override_is_refused(capsys, base, sets, needles):
    args = [a for s in sets for a in ("--set", s)]
    assert_refused(sphkit(capsys, "plan", base, *args), *needles)


GEOMETRY = """
[run]
end_time = 0.1
output_interval = 0.05
[scene]
name = "geometry"
dx = 0.02
fluids = [{ shape = "rectangle", x0 = 0, y0 = 0, x1 = 0.2, y1 = 0.2, material = "water" }]
walls = [{ shape = "box", x0 = 0, y0 = 0, x1 = 1, y1 = 1 }]
[[materials]]
name = "water"
density = 1000.0
"""
GEOMETRY_SET = [
    ("scene.fluids.0.colour=1", "unknown key 'scene.fluids.0.rectangle.colour'",
     "Valid keys: shape, x0, y0, x1, y1, material."),
    ("scene.walls.0.sidez=[\"left\"]", "unknown key 'scene.walls.0.box.sidez'",
     "Did you mean 'sides'?", "Valid keys: shape, x0, y0, x1, y1, sides."),
    ("scene.fluids.0.x1=true", "scene.fluids.0.rectangle.x1 = true: must be a number"),
    ("scene.fluids.0.shape=\"circle\"", "scene.fluids.0"),
    ("scene.walls.0.sides=[\"up\"]", "scene.walls.0.box.sides.0 = 'up'"),
]


@pytest.mark.parametrize("override, needles", [(g[0], g[1:]) for g in GEOMETRY_SET],
                         ids=[g[0] for g in GEOMETRY_SET])
def test_a_typo_in_a_nested_union_table_lists_that_tables_keys(capsys, tmp_path, override,
                                                                needles):
    p = tmp_path / "geometry.toml"
    p.write_text(GEOMETRY)
    assert sphkit(capsys, "plan", p)[0] == 0
    assert_refused(sphkit(capsys, "plan", p, "--set", override), *needles)


# -- the same values written in a file ---------------------------------------------------
FILE_VALUES = [
    ("run.end_time", True, "run.end_time = true: must be a number, not a boolean"),
    ("run.max_steps", True, "run.max_steps = true: must be a number"),
    ("kernel.h_over_dx", True, "kernel.h_over_dx = true"),
    ("materials.water.density", True, "materials.water.density = true"),
    ("materials.water.density", float("nan"), "materials.water.density = nan"),
    ("gravity", [float("nan"), -9.81], "gravity.0 = nan: Input should be a finite number"),
    ("run.max_speed", 1e300, "run.max_speed = 1e+300: must be at most"),
    ("scene.dx", 1e-300, "dx = 1e-300 m over a"),
    ("run.end_time", "x" * 100_000, "run.end_time = 'xxxxxxxx"),
    ("scene.dx", [[0.01] * 1000] * 90, "scene.dx = [[0.01, "),
    ("materials.water.rheology", {"model": "newtonian", "mu": True}, "rheology.mu = true"),
]


@pytest.mark.parametrize("key, value, needle", FILE_VALUES,
                         ids=[f"{k}={bounded_repr(v, 20)}" for k, v, _ in FILE_VALUES])
@pytest.mark.parametrize("fmt", ["json", "yaml"])
def test_a_bad_value_in_a_file_is_refused(capsys, tmp_path, key, value, needle, fmt):
    import yaml

    raw = tomllib.loads(BASE)
    config_mod.set_dotted(raw, key, value)
    p = tmp_path / f"case.{fmt}"
    p.write_text(json.dumps(raw) if fmt == "json" else yaml.safe_dump(raw))
    assert_refused(sphkit(capsys, "plan", p), needle)


# -- documented acceptances (docs/trust.md) ---------------------------------------------------
ACCEPTED = [
    ["materials.water.density=1e300"],  # runs: pressures scale with rho_0
    ["run.max_steps=100000000000000000000"],  # a bound, never reached before end_time
    ["run.max_speed=1e150"],  # the largest bound whose square is finite
    ["run.end_time=1", "run.output_interval=2"],  # one frame at t = 0 and one at the end
    ["run.health.volume=\"off\""],
]


@pytest.mark.parametrize("sets", ACCEPTED, ids=[" ".join(s)[:50] for s in ACCEPTED])
def test_a_documented_acceptance_loads(capsys, base, sets):
    code, out, err = sphkit(capsys, "plan", base, *[a for s in sets for a in ("--set", s)])
    assert code == 0, err
    assert "allocated fields" in out


# -- booleans are refused by every number field that is declared ------------------------------
def _models_of(model: type[BaseModel], seen: set[type[BaseModel]]) -> list[type[BaseModel]]:
    """``model`` and the pydantic models nested in its fields."""
    if model in seen:
        return []
    seen.add(model)
    out = [model]
    for f in model.model_fields.values():
        sub = config_mod._model_in(f.annotation)
        if sub is not None:
            out += _models_of(sub, seen)
    return out


def _number_fields() -> list[tuple[str, type[BaseModel], str]]:
    reg = distribution_registry("sphkit")
    roots: list[tuple[str, type[BaseModel]]] = [
        ("config", config_mod._RawConfig), ("study", spec_mod.StudySpec),
        ("study", spec_mod.DataReference), ("study", spec_mod.CaseReference),
        ("study", spec_mod.ExactReference),
    ]
    roots += [(f"{e.kind}:{e.name}", e.cls.Options) for e in reg.entries()]
    out = []
    for owner, root in roots:
        for model in _models_of(root, set()):
            for name in sorted(number_fields(model)):
                out.append((owner, model, name))
    return out


NUMBER_FIELDS = _number_fields()


def test_the_number_field_catalogue_is_broad():
    owners = {o for o, _, _ in NUMBER_FIELDS}
    assert len(NUMBER_FIELDS) > 60 and {"config", "study", "scheme:isph_three_step",
                                        "scheme:wcsph", "rheology:carreau_yasuda"} <= owners


@pytest.mark.parametrize("owner, model, name", NUMBER_FIELDS,
                         ids=[f"{o}.{m.__name__}.{n}" for o, m, n in NUMBER_FIELDS])
@pytest.mark.parametrize("value", [True, False])
def test_every_number_field_refuses_a_boolean(owner, model, name, value):
    key = model.model_fields[name].alias or name
    with pytest.raises(ValidationError) as exc:
        model.model_validate({key: value})
    text = format_validation_error(exc.value, "", model, None)
    assert f"{key} = {str(value).lower()}: must be a number, not a boolean" in text


def test_a_bool_field_still_takes_a_boolean_and_numbers_still_load(capsys, base):
    code, out, err = sphkit(capsys, "plan", base, "--set", "run.progress=false",
                            "--set", "run.max_steps=10", "--set", "gravity=[0, -9.81]")
    assert code == 0, err


# -- studies -----------------------------------------------------------------------------
def _study(tmp_path: Path, body: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text('base = "base.toml"\n' + body)
    return p


MARKER = "sphkit_marker_was_imported"
EVIL = (f"from pathlib import Path\nPath(__file__).with_name({MARKER!r}).write_text('ran')\n"
        "def fn(x, values, case):\n    return x, values\n")

STUDIES = [
    (f'reference = {{ data = "{KO}", probe = "front", transform = "os:system" }}',
     "reference.transform = 'os:system': names Python code; sphkit never imports code"),
    (f'reference = {{ data = "{KO}", probe = "front", transform = "builtins:print" }}',
     "transform = 'builtins:print': names Python code", "dam_break_front"),
    (f'reference = {{ data = "{KO}", probe = "front", transform = "evil_mod:fn" }}',
     "transform = 'evil_mod:fn': names Python code"),
    (f'reference = {{ data = "{KO}", probe = "front", transform = "evil_mod.fn" }}',
     "transform = 'evil_mod.fn': names Python code"),
    (f'reference = {{ data = "{KO}", probe = "front", transform = "dambreak_front" }}',
     "unknown transform plugin 'dambreak_front'", "Did you mean 'dam_break_front'?",
     "Registered transform plugins: dam_break_front"),
    (f'reference = {{ data = "{KO}", probe = "front", transform = 7 }}',
     "reference.transform = 7"),
    ('names = ["a", "b"]\nreference = { case = "b", transform = "__import__" }',
     "unknown transform plugin '__import__'"),
    ('reference = { case = "x", transform = "os:system" }', "names Python code"),
    ('reference = [{ case = "x" }, { exact = "nope" }]', "reference.1.exact = 'nope'"),
    (f'reference = {{ data = "{KO}", probe = "front", tolerance = 1 }}',
     "unknown key 'reference.tolerance'", "Valid keys: data, probe"),
    ('reference = "KO"', "reference = 'KO': Input should be a valid dictionary, or input "
     "should be a valid list"),
    ('vray = { "scene.dx" = [0.01] }', "unknown key 'vray'", "Did you mean 'vary'?"),
    ('[plot]\nprobez = ["front"]', "unknown key 'plot.probez'", "Valid keys: enabled, times"),
    ('[trade.convergence]\nprobe = "front"\nbyy = "scene.dx"', "unknown key "
     "'trade.convergence.byy'", "Valid keys: probe, time, by, tolerance"),
    ('[trade]\ncots = "steps"', "unknown key 'trade.cots'", "Valid keys: error, cost"),
    ('processes = true', "processes = true: must be a number, not a boolean"),
    ('[plot]\ntimes = [true]', "plot.times.0 = true: must be a number"),
    ('[trade.convergence]\nprobe = "front"\ntolerance = true', "trade.convergence.tolerance"
     " = true: must be a number"),
    ('processes = -1', "processes = -1"),
    ('[overrides]\n"run.end_time" = true', "run.end_time = true: must be a number"),
    ('[overrides]\n"run.end_tme" = 1', "unknown key 'run.end_tme'", "Valid keys: end_time"),
]


@pytest.mark.parametrize("body, needles", [(s[0], s[1:]) for s in STUDIES],
                         ids=[s[0][:50] for s in STUDIES])
def test_a_bad_study_is_refused_and_imports_nothing(capsys, tmp_path, base, monkeypatch,
                                                    body, needles):
    (tmp_path / "evil_mod.py").write_text(EVIL)
    monkeypatch.syspath_prepend(str(tmp_path))
    vary = "" if "vary" in body else '\n[vary]\n"scene.dx" = [0.02, 0.01]\n'
    assert_refused(sphkit(capsys, "compare", _study(tmp_path, body + vary)), *needles)
    assert not (tmp_path / MARKER).exists() and "evil_mod" not in sys.modules


CSVS = [
    ("latin1.csv", "# caf\u00e9\nt,z\n0,1\n1,2\n".encode("latin-1"), "cannot read"),
    ("binary.csv", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "cannot read"),
    ("text.csv", b"t,z\n0,1\n1,two\n", "data row 3 is not all numbers: '1,two'"),
    ("ragged.csv", b"t,z\n0,1\n1\n", "data row 3 has 1 fields, the header 2"),
    ("short.csv", b"t,z\n0,1\n", "needs a header row and at least two data rows"),
]


@pytest.mark.parametrize("name, content, needle", CSVS, ids=[c[0] for c in CSVS])
def test_bad_reference_data_is_refused(capsys, tmp_path, base, name, content, needle):
    (tmp_path / name).write_bytes(content)
    body = f'reference = {{ data = "{name}", probe = "front" }}\n[vary]\n"scene.dx" = [0.02]\n'
    assert_refused(sphkit(capsys, "compare", _study(tmp_path, body)),
                   f"reference.data = {name!r}: cannot read", needle)


def test_the_study_vary_values_are_checked_like_a_config(capsys, tmp_path, base):
    assert_refused(sphkit(capsys, "compare", _study(
        tmp_path, '[vary]\n"scene.dx" = [0.01, true]\n')),
        "case 'dx=true' (scene.dx = true): scene.dx = true: must be a number, not a boolean")
    assert_refused(sphkit(capsys, "compare", _study(
        tmp_path, '[vary]\n"run.max_steps" = [false, 10]\n')),
        "case 'max_steps=false' (run.max_steps = false): run.max_steps = false: must be")


def _saved_study(tmp_path: Path, transform: str) -> Path:
    import xarray as xr

    ds = xr.Dataset(
        {"front": (("case", "probe_time"), np.array([[0.1, 0.15, 0.2]]))},
        coords={"case": ["a"], "probe_time": [0.0, 0.1, 0.2]},
        attrs={"study": json.dumps({"reference": [
            {"label": "front vs KO", "probe": "front", "data": KO, "transform": transform}]})})
    path = tmp_path / "saved.nc"
    ds.to_netcdf(path, engine="netcdf4")
    return path


@pytest.mark.parametrize("transform", ["builtins:print", "os:system", "evil_mod:fn",
                                       "no_such_transform"])
def test_a_saved_study_naming_code_is_refused_by_plot_and_scoring(
        capsys, tmp_path, monkeypatch, transform):
    pytest.importorskip("matplotlib")
    from sphkit.study.merge import open_study
    from sphkit.study.scoring import study_metrics

    (tmp_path / "evil_mod.py").write_text(EVIL)
    monkeypatch.syspath_prepend(str(tmp_path))
    path = _saved_study(tmp_path, transform)
    err = assert_refused(sphkit(capsys, "plot", path, "--output-dir", tmp_path),
                         f"saved study: reference.0.transform = {transform!r}")
    assert "names Python code" in err or "unknown transform plugin" in err
    with pytest.raises(ConfigError, match="saved study: reference.transform"):
        study_metrics(open_study(path))
    assert not (tmp_path / MARKER).exists() and "evil_mod" not in sys.modules
    assert not list(tmp_path.glob("*.png"))


def test_a_saved_study_with_a_registered_transform_still_scores(tmp_path):
    from sphkit.study.merge import open_study
    from sphkit.study.spec import references_from_specs

    ds = open_study(_saved_study(tmp_path, "dam_break_front"))
    (ref,) = references_from_specs(json.loads(ds.attrs["study"])["reference"])
    fn = ref.transform_fn()
    assert fn is not None
    x, z = fn(np.array([0.0, 0.1]), np.array([0.1, 0.2]),
              spec_mod.CaseInfo("a", {"gravity": [0.0, -9.81]}))
    assert np.allclose(z, [1.0, 2.0]) and np.isclose(x[1], 0.1 * np.sqrt(2 * 9.81 / 0.1))
