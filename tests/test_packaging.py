"""pyproject.toml lists every package of the source tree, so that a wheel (a non-editable
install) ships what an editable install sees."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed_in_pyproject():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    dirs = {name: ROOT / path for name, path in cfg["package-dir"].items()}
    found = set()
    for top, base in dirs.items():
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base).parts
            if "__pycache__" in rel or any(p.endswith(".egg-info") for p in rel):
                continue
            # a folder with a pyproject.toml of its own is another distribution
            # (examples/plugins, the external-style plugin package)
            if any((base.joinpath(*rel[:i]) / "pyproject.toml").exists()
                   for i in range(1, len(rel) + 1)):
                continue
            found.add(".".join((top, *rel)))
    assert found - listed == set(), f"packages missing from pyproject.toml: {found - listed}"
    assert listed - found == set(), f"listed packages with no __init__.py: {listed - found}"
