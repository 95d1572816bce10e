"""MkDocs hooks of the docs site (mkdocs.yml ``hooks:``). The pages are docs/*.md as they are
in the repository, readable on their own; this adds what a site needs on top:

- the home page, made from README.md (its ``docs/...`` links pointed at the site's pages);
- links that leave docs/ (to a config in examples/, a source file): a linked file is served
  under ``source/`` in the site, a linked folder becomes its path in code (a site has no
  folder listings);
- the executed examples: every run example in examples/ is run at the coarse settings of
  docs/scripts/example_pictures.py during the build and its fresh picture replaces the
  committed one, on a page that also shows each config verbatim. An example that raises or
  does not complete fails the build. ``SPHKIT_DOCS_EXAMPLES=committed`` skips the runs and
  shows the committed pictures (for quick builds while writing);
- the study examples are loaded and validated, every case, but not run (in both modes).
"""

from __future__ import annotations

import logging
import os
import posixpath
import re
import runpy
import time
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
SCRIPT = DOCS / "scripts" / "example_pictures.py"
LOG = logging.getLogger("mkdocs.hooks.sphkit")
_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^\s*(```|~~~)")
_state: dict[str, Any] = {}


def _outside(target: str) -> bool:
    return not re.match(r"^([a-z][a-z0-9+.-]*:|#|/)", target)


def _rewrite(markdown: str, base: Path, page_uri: str, linked: set[str]) -> str:
    """``markdown`` (a file in ``base``, shown as ``page_uri`` in the site) with every relative
    link resolved: into docs/ as a link to that page or file, out of docs/ as described in the
    module docstring (files are added to ``linked``). Fenced code is left alone."""
    page_dir = posixpath.dirname(page_uri)

    def fix(m: re.Match[str]) -> str:
        bang, text, target = m.groups()
        if not _outside(target):
            return m.group(0)
        path, _, anchor = target.partition("#")
        full = (base / path).resolve()
        anchor = f"#{anchor}" if anchor else ""
        try:
            uri = full.relative_to(DOCS).as_posix()
        except ValueError:
            uri = None
        if uri is None:
            rel = full.relative_to(ROOT).as_posix()
            if full.is_dir():
                shown = rel + "/"
                if text.strip("`") in (shown, rel):
                    return f"`{shown}`"
                return f"{text} (`{shown}` in the repository)"
            linked.add(rel)
            uri = f"source/{rel}"
        elif full.is_dir():
            uri = f"{uri}/README.md" if (full / "README.md").is_file() else f"{uri}/index.md"
        return f"{bang}[{text}]({posixpath.relpath(uri, page_dir or '.')}{anchor})"

    out, fenced = [], False
    for line in markdown.splitlines(keepends=True):
        if _FENCE.match(line):
            fenced = not fenced
        out.append(line if fenced else _LINK.sub(fix, line))
    return "".join(out)


def _examples() -> tuple[dict[str, dict], dict[str, bytes]] | None:
    """Run every example once per process (``mkdocs serve`` rebuilds reuse the result):
    results per example and the PNG bytes of each picture; None with
    SPHKIT_DOCS_EXAMPLES=committed."""
    mode = os.environ.get("SPHKIT_DOCS_EXAMPLES", "run")
    if mode not in ("run", "committed"):
        raise ValueError(f"SPHKIT_DOCS_EXAMPLES = {mode!r}: must be 'run' or 'committed'")
    if mode == "committed":
        return None
    if "examples" not in _state:
        import tempfile

        os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
        pictures = runpy.run_path(str(SCRIPT), run_name="docs_site")
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            results = pictures["run_examples"](pictures["check_settings"](), Path(tmp),
                                               log=LOG.info)
            pngs = {r["png"]: (Path(tmp) / r["png"]).read_bytes() for r in results.values()}
        bad = {n: r["status"] for n, r in results.items()
               if not r["status"].startswith("completed")}
        if bad:
            raise RuntimeError(f"examples that did not complete: {bad}")
        LOG.info("ran %d examples in %.0f s", len(results), time.perf_counter() - t0)
        _state["examples"] = (results, pngs, pictures["render"])
    results, pngs, _ = _state["examples"]
    return results, pngs


def _check_studies() -> None:
    """Load every study example (each case expanded and validated, nothing run): a study
    runs many cases, too long for a build, but a broken one still fails it."""
    import tomllib

    from sphkit.study.spec import load_study

    for path in sorted((ROOT / "examples").glob("*.toml")):
        if "base" in tomllib.loads(path.read_text()):
            study = load_study(path)
            LOG.info("%s: a study of %d cases, validated (not run)", path.stem,
                     len(study.cases))


def on_files(files: Files, config: Any) -> Files:
    """Add the home page (from README.md), the fresh example pictures and the repository
    files that pages link to."""
    linked: set[str] = set()
    readme = _rewrite((ROOT / "README.md").read_text(), ROOT, "index.md", linked)
    files.append(File.generated(config, "index.md", content=readme))
    for f in files.documentation_pages():
        if f.abs_src_path:
            _rewrite(Path(f.abs_src_path).read_text(), Path(f.abs_src_path).parent,
                     f.src_uri, linked)
    if "studies" not in _state:
        _check_studies()
        _state["studies"] = True
    fresh = _examples()
    if fresh is not None:
        for name, content in fresh[1].items():
            uri = f"examples/{name}"
            old = files.get_file_from_path(uri)
            if old is not None:
                files.remove(old)
            files.append(File.generated(config, uri, content=content))
    for rel in sorted(linked):
        files.append(File.generated(config, f"source/{rel}", abs_src_path=str(ROOT / rel)))
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    """Resolve links that leave docs/; the examples page from this build's runs."""
    uri = page.file.src_uri
    if uri == "index.md":
        return markdown
    if uri == "examples.md" and "examples" in _state:
        results, _, render = _state["examples"]
        markdown = render(results, site=True)
    return _rewrite(markdown, DOCS / posixpath.dirname(uri), uri, set())
