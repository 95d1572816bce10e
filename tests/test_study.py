"""Study files: case expansion, names, overrides, references, and one-paragraph errors that
name the dotted key, the value and what is allowed -- all before anything runs."""

import json
import math

import numpy as np
import pytest

from sphkit.api.errors import ConfigError
from sphkit.study.spec import (
    CaseInfo,
    expand,
    load_reference_data,
    load_study,
    read_csv_table,
    resolve_transform,
)

BASE = """
[run]
end_time = 0.05
output_interval = 0.025
[scene]
name = "dam_break"
column_width = 0.1
column_height = 0.2
tank_length = 0.4
tank_height = 0.3
dx = 0.02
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


@pytest.fixture
def study(tmp_path):
    """Write base.toml and a study file with the given body; return its path."""
    (tmp_path / "base.toml").write_text(BASE)

    def write(body: str, name: str = "study.toml"):
        p = tmp_path / name
        p.write_text(body)
        return p

    return write


def test_product_first_key_slowest_and_default_names(study):
    st = load_study(study('base = "base.toml"\n[vary]\n"scene.dx" = [0.02, 0.01]\n'
                          '"kernel.name" = ["cubic_spline", "wendland_c2"]\n'))
    assert [c.values for c in st.cases] == [
        {"scene.dx": 0.02, "kernel.name": "cubic_spline"},
        {"scene.dx": 0.02, "kernel.name": "wendland_c2"},
        {"scene.dx": 0.01, "kernel.name": "cubic_spline"},
        {"scene.dx": 0.01, "kernel.name": "wendland_c2"}]
    assert [c.name for c in st.cases] == [
        "dx=0.02,kernel=cubic_spline", "dx=0.02,kernel=wendland_c2",
        "dx=0.01,kernel=cubic_spline", "dx=0.01,kernel=wendland_c2"]
    assert st.varied == ["scene.dx", "kernel.name"]
    # each case config carries its values, its own output file, and no progress bar
    c = st.cases[3]
    assert c.raw["scene"]["dx"] == 0.01 and c.raw["kernel"]["name"] == "wendland_c2"
    assert c.raw["run"]["progress"] is False
    assert c.output.parent == st.cases_dir and c.output.name.startswith("003_")
    assert st.output.name == "study.nc" and st.cases_dir.name == "study_cases"


def test_zip_pairs_values_and_needs_equal_lengths(study):
    st = load_study(study('base = "base.toml"\nmode = "zip"\nnames = ["a", "b"]\n[vary]\n'
                          '"scene.dx" = [0.02, 0.01]\n"run.dt" = [1e-4, 5e-5]\n'))
    assert [(c.name, c.values["scene.dx"], c.values["run.dt"]) for c in st.cases] == [
        ("a", 0.02, 1e-4), ("b", 0.01, 5e-5)]
    with pytest.raises(ConfigError, match=r"mode = 'zip' needs lists of one length; got "
                                          r"scene.dx: 2, run.dt: 3"):
        load_study(study('base = "base.toml"\nmode = "zip"\n[vary]\n"scene.dx" = [0.02, 0.01]\n'
                         '"run.dt" = [1e-4, 5e-5, 1e-5]\n'))


def test_nested_tables_in_vary_and_overrides_are_dotted_keys(study):
    st = load_study(study('base = "base.toml"\n[overrides]\nrun.end_time = 0.02\n'
                          '"materials.water.rheology" = { model = "newtonian", mu = 0.01 }\n'
                          '[vary.scheme]\nartificial_viscosity = [0.05, 0.1]\n'))
    assert st.varied == ["scheme.artificial_viscosity"]
    raw = st.cases[0].raw
    # a nested table merges (output_interval is kept); a quoted dotted key replaces the table
    assert raw["run"]["end_time"] == 0.02 and raw["run"]["output_interval"] == 0.025
    assert raw["materials"][0]["rheology"] == {"model": "newtonian", "mu": 0.01}
    assert [c.name for c in st.cases] == ["artificial_viscosity=0.05",
                                          "artificial_viscosity=0.1"]


def test_table_values_get_model_names_and_cli_overrides_apply(study):
    st = load_study(study('base = "base.toml"\n[vary]\n"materials.water.rheology" = [\n'
                          '  { model = "newtonian", mu = 1e-3 },\n'
                          '  { model = "power_law", K = 0.01, n = 0.8 }]\n'),
                    overrides=["run.end_time=0.01"], processes=3)
    assert [c.name for c in st.cases] == ["rheology=newtonian", "rheology=power_law"]
    assert all(c.raw["run"]["end_time"] == 0.01 for c in st.cases)
    assert st.processes == 3


def test_yaml_and_json_studies_load_like_toml(study):
    import yaml

    body = {"base": "base.toml", "vary": {"scene.dx": [0.02, 0.01]},
            "reference": {"data": KO, "probe": "front", "transform": "dam_break_front"}}
    a = load_study(study(json.dumps(body), "s.json"))
    b = load_study(study(yaml.safe_dump(body), "s.yaml"))
    assert [c.raw for c in a.cases] != []
    assert [c.values for c in a.cases] == [c.values for c in b.cases]
    assert a.references[0].spec() == b.references[0].spec()


@pytest.mark.parametrize("body, message", [
    ('base = "base.toml"\nmode = "prod"\n[vary]\n"scene.dx" = [0.02]\n',
     r"mode = 'prod': Input should be 'product' or 'zip'"),
    ('base = "base.toml"\nvaryy = 1\n[vary]\n"scene.dx" = [0.02]\n',
     r"unknown key 'varyy'\. Did you mean 'vary'\?"),
    ('base = "nowhere.toml"\n[vary]\n"scene.dx" = [0.02]\n',
     r"base = 'nowhere.toml': no such file"),
    ('base = "base.toml"\n[vary]\n"scene.dx" = 0.02\n',
     r"vary.scene.dx = 0.02: must be a list of values"),
    ('base = "base.toml"\n[vary]\n',
     r"vary is empty"),
    ('base = "base.toml"\nnames = ["a"]\n[vary]\n"scene.dx" = [0.02, 0.01]\n',
     r"names lists 1 names for 2 cases"),
    ('base = "base.toml"\n[overrides]\n"scene.dx" = 0.01\n[vary]\n"scene.dx" = [0.02]\n',
     r"'scene.dx' is both overridden and varied"),
    ('base = "base.toml"\n[vary]\n"scene" = [{name = "dam_break"}]\n"scene.dx" = [0.02]\n',
     r"vary keys 'scene' and 'scene.dx' overlap"),
    ('base = "base.toml"\nprocesses = -1\n[vary]\n"scene.dx" = [0.02]\n',
     r"processes = -1: Input should be greater than or equal to 0"),
])
def test_study_errors_name_the_key_the_value_and_what_is_allowed(study, body, message):
    with pytest.raises(ConfigError, match=message) as err:
        load_study(study(body))
    assert str(err.value).startswith("study ")


def test_a_bad_case_is_reported_with_its_name_and_values_before_anything_runs(study):
    with pytest.raises(ConfigError) as err:
        load_study(study('base = "base.toml"\n[vary]\n"scene.dx" = [0.02, -1.0, 0.06]\n'))
    msg = str(err.value)
    assert "case 'dx=-1' (scene.dx = -1): scene.dx = -1.0: Input should be greater than 0" in msg
    # a too-coarse dx fails the scene's own cross-field check
    assert "case 'dx=0.06' (scene.dx = 0.06)" in msg and "fewer than 4 particles" in msg
    assert "dx=0.02" not in msg


def test_a_mistyped_varied_key_is_caught_with_a_suggestion(study):
    with pytest.raises(ConfigError) as err:
        load_study(study('base = "base.toml"\n[vary]\n"scene.dxx" = [0.02, 0.01]\n'))
    # the same error in every case is reported once
    assert str(err.value).count("\n") == 0
    assert "every case (2): unknown key 'scene.dxx'" in str(err.value)
    assert "Did you mean 'dx'?" in str(err.value)


def test_references_resolve_and_check_probes_and_cases(study):
    st = load_study(study(f'base = "base.toml"\nnames = ["coarse", "fine"]\nreference = [\n'
                          f'{{ data = "{KO}", probe = "front", transform = "dam_break_front" }},\n'
                          '{ case = "fine" }]\n[vary]\n"scene.dx" = [0.02, 0.01]\n'))
    labels = [r.label for r in st.references]
    # a case reference without a probe compares every probe of the scene
    assert labels == [f"front vs {KO}", "column_height vs case fine", "front vs case fine",
                      "kinetic_energy vs case fine"]
    ko = st.references[0]
    assert ko.x_name == "T_t_sqrt_2g_over_L" and ko.y_name == "Z_z_over_L"
    assert ko.x[0] == 0.0 and ko.y[0] == 1.0 and ko.x.size == 9


@pytest.mark.parametrize("ref, message", [
    ('{ case = "fien" }', r"reference.case = 'fien': no case of that name\. Did you mean "
                          r"'fine'\?"),
    (f'{{ data = "{KO}", probe = "frnt" }}', r"reference.probe = 'frnt': not a probe of scene "
                                             r"'dam_break'\. Did you mean 'front'\?"),
    ('{ data = "no_such_data", probe = "front" }', r"reference.data = 'no_such_data': neither "
                                                   r"a shipped data set nor a file"),
    (f'{{ data = "{KO}", probe = "front", y = "Z" }}', r"reference.y = 'Z': no such column"),
    (f'{{ data = "{KO}", probe = "front", transform = "dambreak" }}',
     r"transform = 'dambreak': unknown transform plugin 'dambreak'\. Did you mean "
     r"'dam_break_front'\? Registered transform plugins: dam_break_front"),
    (f'{{ data = "{KO}", probe = "front", time = 0.01 }}',
     r"reference.time = 0.01: probe 'front' is a scalar series"),
    ('{ probe = "front" }', r"must be a table with one of data = "),
    (f'{{ data = "{KO}", probe = "front", tolerance = 1 }}',
     r"unknown key 'reference.tolerance'"),
])
def test_reference_errors(study, ref, message):
    with pytest.raises(ConfigError, match=message):
        load_study(study(f'base = "base.toml"\nnames = ["coarse", "fine"]\nreference = {ref}\n'
                         '[vary]\n"scene.dx" = [0.02, 0.01]\n'))


def test_csv_reference_relative_to_the_study_file(study, tmp_path):
    (tmp_path / "gauge.csv").write_text("# measured\n# units: s, m\nt,z\n0,0.1\n0.5,0.2\n1,\n")
    st = load_study(study('base = "base.toml"\nreference = { data = "gauge.csv", probe = "front",'
                          ' y = "z" }\n[vary]\n"scene.dx" = [0.02]\n'))
    ref = st.references[0]
    assert ref.data == str((tmp_path / "gauge.csv").resolve())
    assert ref.x.tolist() == [0.0, 0.5] and ref.y.tolist() == [0.1, 0.2]  # blank field dropped


def test_read_csv_table_skips_comments_and_reads_the_header_row():
    cols, name = load_reference_data(KO)
    assert name == KO and list(cols) == ["T_t_sqrt_2g_over_L", "Z_z_over_L"]
    assert cols["T_t_sqrt_2g_over_L"].tolist()[:3] == [0.0, 0.381, 0.769]
    assert cols["Z_z_over_L"][-1] == 3.624 and np.isfinite(cols["Z_z_over_L"]).all()


def test_read_csv_table_rejects_ragged_rows(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("a,b\n1,2\n3\n")
    with pytest.raises(ValueError, match="data row 3 has 1 fields, the header 2"):
        read_csv_table(p)


def test_dam_break_front_transform_is_the_koshizuka_oka_scaling():
    t = np.array([0.0, 0.1, 0.2])
    z = np.array([0.146, 0.2, 0.3])
    fn = resolve_transform("dam_break_front").apply
    T, Z = fn(t, z, CaseInfo("c", {"gravity": [0.0, -9.81]}))
    assert np.allclose(T, t * math.sqrt(2 * 9.81 / 0.146))
    assert np.allclose(Z, z / 0.146)


def test_a_transform_named_as_module_function_is_refused_not_imported():
    with pytest.raises(ConfigError, match=r"names Python code; sphkit never imports code .*"
                                          r"registered transforms: dam_break_front"):
        resolve_transform("sphkit_plugins.transforms.dam_break_front:DamBreakFront")


def test_expand_single_key():
    assert expand({"a": [1, 2]}, "zip") == [{"a": 1}, {"a": 2}]


def test_shipped_example_study_loads(examples):
    st = load_study(examples / "dam_break_study.toml")
    assert [c.name for c in st.cases] == ["L12_av0.05", "L12_av0.1", "L24_av0.05",
                                          "L24_av0.1", "L36_av0.05", "L36_av0.1"]
    assert st.cases[4].values == {"scene.dx": 0.0040556, "scheme.artificial_viscosity": 0.05}
    assert all(c.raw["run"]["end_time"] == 0.3 for c in st.cases)
    assert [r.label for r in st.references] == ["front vs KO1996", "front vs finest"]
    assert st.references[0].transform == "dam_break_front"


def test_the_docs_show_the_example_study_verbatim(examples):
    docs = (examples.parent / "docs" / "studies.md").read_text()
    assert "```toml\n" + (examples / "dam_break_study.toml").read_text() + "```" in docs
