"""A griffe extension for the API reference: sphkit's docstrings use a little reST (roles such
as :func:`name`, double-backtick literals, ``::`` literal blocks and simple tables), which
mkdocstrings renders as Markdown; this rewrites those pieces into their Markdown equivalents
before rendering. Nothing else in a docstring is changed."""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|attr|data|exc|obj|const):`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+?)``")
_BORDER = re.compile(r"^\s*=+( +=+)+\s*$")


def _role(m: re.Match[str]) -> str:
    short, target = m.group(1), m.group(2)
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


def _columns(border: str) -> list[tuple[int, int]]:
    return [(m.start(), m.end()) for m in re.finditer(r"=+", border)]


def _table(lines: list[str]) -> list[str]:
    """A reST simple table (border, header, border, rows, border) as a Markdown table; a row
    whose first column is blank continues the row above."""
    cols = _columns(lines[0])
    rows: list[list[str]] = []
    header: list[str] | None = None
    for line in lines[1:]:
        if _BORDER.match(line):
            if header is None and rows:
                header, rows = rows[0], []
            continue
        cells = [line[a:(cols[i + 1][0] if i + 1 < len(cols) else len(line))].strip()
                 for i, (a, _) in enumerate(cols)]
        if rows and not cells[0]:
            rows[-1] = [f"{old} {new}".strip() for old, new in zip(rows[-1], cells, strict=True)]
        else:
            rows.append(cells)
    header = header or [""] * len(cols)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return out


def rst_to_markdown(text: str) -> str:
    """The docstring ``text`` with reST roles, literals, ``::`` and simple tables in Markdown."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        if _BORDER.match(lines[i]):
            j, borders = i, 0
            while j < len(lines) and lines[j].strip() and borders < 3:
                borders += bool(_BORDER.match(lines[j]))
                j += 1
            if borders == 3:
                out += ["", *_table(lines[i:j]), ""]
                i = j
                continue
        out.append(lines[i])
        i += 1
    text = "\n".join(out)
    text = _ROLE.sub(_role, text)
    text = _LITERAL.sub(r"`\1`", text)
    return re.sub(r"(\S)::[ \t]*$", r"\1:", text, flags=re.MULTILINE)


class RstToMarkdown(griffe.Extension):
    """Rewrite every docstring with :func:`rst_to_markdown` as griffe loads it."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rst_to_markdown(obj.docstring.value)
