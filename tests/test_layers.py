"""The package layout is the architecture: each layer of sphkit imports only the layers below
it (TYPE_CHECKING and function-level imports included), and the plugin API loads no engine,
numba, scipy, xarray or netCDF4."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "sphkit"
# rank of each subpackage; a module may import its own subpackage and lower ranks only
RANK = {"api": 0, "sph": 1, "engine": 2, "scenes": 3, "reference": 3, "study": 4, "post": 4}
TOP = 5  # sphkit/__init__.py, cli.py, testing.py


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "sphkit":
        return None
    return parts[1] if len(parts) > 1 and parts[1] in RANK else "<top>"


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
            if node.module == "sphkit":
                out += [(node.lineno, f"sphkit.{a.name}") for a in node.names]
    return out


def _modules():
    return sorted(p for p in ROOT.rglob("*.py"))


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT.parent)))
def test_module_imports_only_lower_layers(path):
    rel = path.relative_to(ROOT)
    own = rel.parts[0] if len(rel.parts) > 1 else "<top>"
    rank = RANK.get(own, TOP)
    bad = []
    for line, mod in _imports(path):
        if mod.startswith("sphkit_plugins"):
            bad.append((line, mod))
            continue
        layer = _layer(mod)
        if layer is None or layer == own:
            continue
        if layer == "<top>" and mod not in ("sphkit", "sphkit.api.errors"):
            # sphkit.cli / sphkit.testing are top-level tools: nothing below imports them
            bad.append((line, mod))
            continue
        if layer != "<top>" and RANK[layer] >= rank:
            bad.append((line, mod))
    assert not bad, f"{rel} imports from its own layer or above: {bad}"


def test_plugin_api_import_is_light():
    code = ("import sys, sphkit.api; heavy = [m for m in ('xarray', 'netCDF4', 'scipy', 'numba',"
            " 'sphkit.engine', 'sphkit.sph') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"import sphkit.api loaded {out}"
