"""The docs site (mkdocs.yml, docs/hooks/): every page is in the navigation, the reST bits of
the docstrings become Markdown, links that leave docs/ are resolved, and the examples page is
current with its recorded runs. The build itself (mkdocs build --strict, with every example
run) is CI's last step (.ci/run)."""

import runpy
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _nav_pages(items) -> list[str]:
    out = []
    for item in items:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += _nav_pages(value) if isinstance(value, list) else [value]
    return out


def test_every_page_is_in_the_navigation_and_every_entry_exists():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = _nav_pages(config["nav"])
    assert "index.md" in nav  # made from README.md by the hook
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    missing = sorted(pages - set(nav))
    assert not missing, f"pages not in mkdocs.yml's nav: {missing}"
    assert sorted(set(nav) - pages - {"index.md"}) == []
    assert len(nav) == len(set(nav))


def test_the_docs_extra_has_what_the_config_uses():
    import tomllib

    extra = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]["docs"]
    names = {e.split(">")[0].split("[")[0].split("<")[0] for e in extra}
    assert {"mkdocs", "mkdocs-material", "mkdocstrings", "matplotlib"} <= names
    assert any(e.startswith("mkdocstrings[python]") for e in extra)


def _hook(name):
    """A module of docs/hooks/, loaded from its file (it is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"docs_hooks_{name}",
                                                  DOCS / "hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rest_roles_literals_and_tables_become_markdown():
    rst = _hook("rst_docstrings").rst_to_markdown
    assert rst(":func:`sphkit.run` and :class:`~sphkit.api.Scheme`") == \
        "`sphkit.run` and `Scheme`"
    assert rst("a ``literal`` here") == "a `literal` here"
    assert rst("Usage::\n\n    sphkit run x") == "Usage:\n\n    sphkit run x"
    table = "\n".join(["====  =====", "a     b", "====  =====", "x     y y", "      z",
                       "====  =====", "after"])
    assert rst(table).split("\n") == ["", "| a | b |", "|---|---|", "| x | y y z |", "",
                                      "after"]


def test_links_that_leave_docs_are_resolved():
    pytest.importorskip("mkdocs")
    site = _hook("sphkit_site")
    linked: set[str] = set()
    md = ("[jit](../sphkit/sph/jit.py) [examples/](../examples/) "
          "[Benchmarks](../benchmarks/) [cfg](config.md#run) ![p](examples/dam_break.png) "
          "[web](https://example.org)\n```\n[kept](../sphkit/cli.py)\n```\n")
    out = site._rewrite(md, DOCS, "getting-started.md", linked)
    assert "[jit](source/sphkit/sph/jit.py)" in out
    assert "`examples/`" in out and "[examples/]" not in out
    assert "Benchmarks (`benchmarks/` in the repository)" in out
    assert "[cfg](config.md#run)" in out and "![p](examples/dam_break.png)" in out
    assert "[web](https://example.org)" in out and "[kept](../sphkit/cli.py)" in out
    assert linked == {"sphkit/sph/jit.py"}
    # the home page is README.md: its docs/ links point at the site's pages
    home = site._rewrite("[Getting started](docs/getting-started.md) "
                         "[Validation](docs/validation/README.md)", ROOT, "index.md", set())
    assert home == ("[Getting started](getting-started.md) "
                    "[Validation](validation/README.md)")
    nested = site._rewrite("[jit](../../sphkit/sph/jit.py)", DOCS / "validation",
                           "validation/wcsph.md", set())
    assert nested == "[jit](../source/sphkit/sph/jit.py)"


def test_the_examples_page_is_current_and_every_run_example_has_settings():
    pictures = runpy.run_path(str(DOCS / "scripts" / "example_pictures.py"), run_name="check")
    configs = pictures["check_settings"]()  # SystemExit if an example has no settings
    import json

    results = json.loads((DOCS / "examples" / "examples.json").read_text())
    assert sorted(results) == sorted(configs)
    assert (DOCS / "examples.md").read_text() == pictures["render"](results), (
        "docs/examples.md is stale: python docs/scripts/example_pictures.py --page-only")
    for name, r in results.items():
        assert (DOCS / "examples" / r["png"]).is_file(), name
        assert r["status"].startswith("completed"), (name, r["status"])
    site = pictures["render"](results, site=True)
    assert site.count('??? note "') == len(configs)  # each config shown verbatim
    assert (ROOT / "examples" / "geometry_obstacle.toml").read_text().splitlines()[0] in site
