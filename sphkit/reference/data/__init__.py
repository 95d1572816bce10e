"""Reference measurements and analytic data shipped with sphkit (each CSV names its source
in its ``#`` header lines)."""

from __future__ import annotations

from importlib.resources import files

import numpy as np

from sphkit.api.errors import SphkitError


def available() -> list[str]:
    """Names of the shipped data files (without .csv)."""
    return sorted(p.name[:-4] for p in files(__name__).iterdir() if p.name.endswith(".csv"))


def load(name: str) -> np.ndarray:
    """A shipped CSV as a numpy structured array with the header's column names."""
    path = files(__name__) / f"{name}.csv"
    if not path.is_file():
        raise SphkitError(f"no reference data {name!r}; available: {', '.join(available())}")
    lines = path.read_text().splitlines()
    n_comments = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    # the first non-comment line is the header row of column names
    return np.genfromtxt(str(path), delimiter=",", skip_header=n_comments, names=True)


def header(name: str) -> str:
    """The ``#`` lines of a shipped CSV (its source and units)."""
    text = (files(__name__) / f"{name}.csv").read_text()
    return "\n".join(line for line in text.splitlines() if line.startswith("#"))
