"""Every hook specification is documented in docs/ (so docs cannot fall behind the API)."""

from pathlib import Path

from sphkit.api import hooks as hookspecs

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_every_hook_is_documented():
    text = "\n".join(p.read_text() for p in DOCS.rglob("*.md"))
    for hook in hookspecs.HOOKS:
        assert hook in text, f"{hook} is not documented in docs/"
