"""The example configs shipped with sphkit: list them and copy them out of the installed
package (``sphkit examples``).

The configs are the files of the repository's ``examples/`` folder, which pyproject.toml maps
to the package ``sphkit.examples`` (package data ``*.toml`` and ``presets/*.toml``): a source
checkout, an editable install and a wheel all read the same files, so there is no second copy
to drift. A study is copied with the base config it names (``base = ...``), so the copy runs.
"""

from __future__ import annotations

import re
import shutil
import tomllib
from dataclasses import dataclass
from importlib.resources import as_file, files
from pathlib import Path

from sphkit.api.errors import ConfigError, did_you_mean

#: the package whose data files are the example configs (the repository's examples/ folder)
PACKAGE = "sphkit.examples"
_WIDTH = 100  # characters of a description at most


@dataclass(frozen=True)
class Example:
    """One shipped example: ``name`` (its path under examples/ without ``.toml``), ``kind``
    ("run", "study" or "preset"), a one-line ``description`` (the first sentence of its header
    comment) and ``needs``, the names of the other examples it reads (a study's base)."""

    name: str
    kind: str
    description: str
    needs: tuple[str, ...] = ()


def example_root() -> Path:
    """The folder holding the shipped example configs (inside the installed package, or the
    repository's examples/ in a source checkout or editable install)."""
    with as_file(files(PACKAGE)) as root:
        return Path(root)


def _description(text: str) -> str:
    """The first sentence of a config's leading comment block, on one line."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    para = " ".join(t for t in lines if t)
    m = re.match(r"(.+?)(?<!\bal)(?<!\be\.g)\.(\s+[A-Z(]|$)", para)
    first = m.group(1) if m else para
    if len(first) > _WIDTH:
        first = first[:_WIDTH].rsplit(" ", 1)[0].rstrip(",;:") + " ..."
    return first


def _example(root: Path, path: Path) -> Example:
    text = path.read_text()
    data = tomllib.loads(text)
    name = path.relative_to(root).with_suffix("").as_posix()
    if name.startswith("presets/"):
        return Example(name, "preset", _description(text))
    if "base" in data:
        base = (path.parent / str(data["base"])).resolve()
        try:
            needs = (base.relative_to(root.resolve()).with_suffix("").as_posix(),)
        except ValueError:
            needs = ()
        return Example(name, "study", _description(text), needs)
    return Example(name, "run", _description(text))


def list_examples() -> list[Example]:
    """Every shipped example, run configs and studies first (by name), then presets."""
    root = example_root()
    paths = sorted(root.glob("*.toml")) + sorted(root.glob("presets/*.toml"))
    return [_example(root, p) for p in paths]


def _resolve(names: list[str], known: dict[str, Example]) -> list[str]:
    """``names`` and every example they need, in a stable order; unknown names are refused."""
    out: list[str] = []
    todo = list(names)
    while todo:
        name = todo.pop(0).removesuffix(".toml")
        if name not in known:
            raise ConfigError(
                f"example {name!r}: no such example; shipped examples are "
                f"{', '.join(sorted(known))}{did_you_mean(name, known)} (sphkit examples "
                "lists them)")
        if name not in out:
            out.append(name)
            todo += list(known[name].needs)
    return out


def copy_examples(names: list[str], directory: str | Path = ".", *,
                  overwrite: bool = False) -> list[Path]:
    """Copy the named examples (and the base configs their studies name) into ``directory``
    (created if missing), keeping their relative paths (``presets/sand.toml``).

    A file already there with the same content is left as it is; one with other content is
    refused with a :class:`ConfigError` naming it unless ``overwrite`` — checked for every file
    before any is copied, so a refused call copies nothing. Returns the paths written or
    already current, in the order of ``names``.
    """
    root = example_root()
    known = {e.name: e for e in list_examples()}
    wanted = _resolve(list(names), known)
    dest = Path(directory)
    pairs = [(root / f"{n}.toml", dest / f"{n}.toml") for n in wanted]
    dirs = [str(d) for _, d in pairs if d.exists() and not d.is_file()]
    if dirs:
        raise ConfigError(f"examples: {', '.join(dirs)} is not a file; nothing copied")
    clash = [str(d) for s, d in pairs if d.is_file() and d.read_bytes() != s.read_bytes()]
    if clash and not overwrite:
        raise ConfigError(
            f"examples: {', '.join(clash)} already exist(s) with other content; nothing "
            "copied (pass --overwrite to replace, or -d DIR to copy elsewhere)")
    for src, dst in pairs:
        if dst.is_file() and dst.read_bytes() == src.read_bytes():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    return [d for _, d in pairs]
