"""What a fresh process loads: the plugin API, ``import sphkit`` and the engine load none of
the heavy libraries, and a WCSPH ``sphkit run`` loads only what it uses (netCDF4 when its
writer opens; never xarray, pandas, or scipy's sparse, spatial or ndimage modules).

numba itself imports the top-level ``scipy`` package (a version check) and, when it sets up
its CPU target for the first compiled or cached function, ``scipy.linalg`` (its BLAS
check): those two are numba's, so the run test names scipy's submodules instead. The
features that load a library lazily are tested where they are used (test_continue.py,
test_config_probes.py, test_study_lazy_merge.py, test_isph_scheme.py)."""

import json
import subprocess
import sys

import pytest

#: never loaded by the plugin API, by ``import sphkit`` or by importing the engine
HEAVY = ("numba", "scipy", "xarray", "pandas", "netCDF4", "matplotlib", "dask")
#: never loaded by a WCSPH run of the dam break
NOT_IN_A_WCSPH_RUN = ("xarray", "pandas", "scipy.sparse", "scipy.spatial", "scipy.ndimage",
                      "matplotlib", "dask", "sphkit.study", "sphkit.post", "sphkit.reference")


def loaded_after(code: str, watched: tuple[str, ...]) -> list[str]:
    """The ``watched`` modules in sys.modules of a fresh interpreter after ``code``."""
    probe = (f"{code}\nimport sys, json\n"
             f"print(json.dumps([m for m in {list(watched)!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("code", ["import sphkit.api", "import sphkit",
                                  "import sphkit; sphkit.ConfigError; sphkit.hookimpl"])
def test_plugin_api_and_package_load_no_heavy_library(code):
    assert loaded_after(code, HEAVY) == []


def test_engine_import_loads_no_dataset_or_file_library():
    code = ("import sphkit.engine.runner, sphkit.engine.continuation, sphkit.engine.output, "
            "sphkit.cli")
    assert loaded_after(code, ("xarray", "pandas", "netCDF4", "scipy.sparse",
                               "scipy.spatial", "matplotlib")) == []


def test_registry_loads_no_plugin_dependency():
    """Discovery imports every plugin module; none of them may import scipy's solvers or
    spatial trees (or xarray) at import: those load where a plugin uses them."""
    code = "from sphkit.engine.registry import get_registry; get_registry()"
    assert loaded_after(code, ("xarray", "pandas", "netCDF4", "scipy.sparse",
                               "scipy.spatial", "scipy.ndimage")) == []


def test_wcsph_run_loads_only_what_it_uses(examples, tmp_path):
    """A whole ``sphkit run`` of the WCSPH dam break, through the CLI's ``__main__``, in a
    child that lists its modules at exit."""
    out = tmp_path / "run.nc"
    dump = tmp_path / "modules.json"
    argv = ["sphkit", "run", str(examples / "dam_break.toml"), "-o", str(out),
            "--no-progress", "--set", "scene.dx=0.02", "--set", "run.end_time=0.01",
            "--set", "run.output_interval=0.005"]
    code = ("import atexit, json, runpy, sys\n"
            f"atexit.register(lambda: open({str(dump)!r}, 'w').write("
            "json.dumps(sorted(sys.modules))))\n"
            f"sys.argv = {argv!r}\n"
            "runpy.run_module('sphkit.cli', run_name='__main__')\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert out.exists()
    modules = set(json.loads(dump.read_text()))
    assert {"netCDF4", "numba", "sphkit_plugins.schemes.wcsph"} <= modules  # the dump works
    loaded = [m for m in NOT_IN_A_WCSPH_RUN if m in modules]
    assert loaded == [], f"a WCSPH sphkit run loaded {loaded}"
