"""Docs that are generated must be current."""

import runpy
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_config_reference_is_current():
    mod = runpy.run_path(str(DOCS / "scripts" / "config_reference.py"), run_name="check")
    assert (DOCS / "config.md").read_text() == mod["render"](), (
        "docs/config.md is stale: run python docs/scripts/config_reference.py")


def _documented_paths():
    import re

    for page in sorted(DOCS.rglob("*.md")):
        for path in sorted(set(re.findall(r"`((?:sphkit|sphkit_plugins)(?:\.\w+)+)",
                                          page.read_text()))):
            yield page.name, path


def test_documented_import_paths_exist_and_are_public():
    """Every `sphkit...` dotted name in docs/ resolves, and none goes through a private
    (underscore) module or attribute: a plugin author imports what the docs show."""
    import importlib

    missing, private = [], []
    for page, path in _documented_paths():
        parts = path.split(".")
        if any(p.startswith("_") for p in parts):
            private.append(f"{page}: {path}")
            continue
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
                break
            except ImportError:
                continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                missing.append(f"{page}: {path}")
                break
            obj = getattr(obj, attr)
    assert not missing, f"documented but not importable: {missing}"
    assert not private, f"docs point to private paths: {private}"


def test_plugin_guide_documents_the_contract():
    """docs/plugins.md documents every declaration of the data contract."""
    from sphkit.api import plugins

    text = (DOCS / "plugins.md").read_text()
    for name in ("requires", "provides", "capabilities", "Requirement", "runs(", "ran(",
                 "trace", "pipeline", "constant_viscosity", "check_contract", "MaterialNeeds",
                 "moving_bodies", plugins.WALL_EXTRAPOLATED, plugins.WALL_CONTINUITY,
                 plugins.BODY_PARTICLES):
        assert name in text, f"docs/plugins.md does not document {name!r}"


def _code_lines(path: Path) -> int:
    """Lines of a Python file that are not blank, a comment or part of a docstring."""
    import ast

    src = path.read_text()
    doc: set[int] = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                doc.update(range(first.lineno, first.end_lineno + 1))
    return sum(1 for i, line in enumerate(src.splitlines(), 1)
               if line.strip() and not line.strip().startswith("#") and i not in doc)


def test_the_guide_states_the_example_schemes_size():
    """docs/plugins.md quotes the EDAC example's size; the number must be the file's."""
    root = Path(__file__).resolve().parents[1]
    n = _code_lines(root / "examples/plugins/sphkit_example_plugins/edac.py")
    assert f"The whole scheme is {n} lines of code" in (root / "docs/plugins.md").read_text()
