"""What one case's run hands back to the study: where its file is, how it ended and what it
cost. Shared by :mod:`~sphkit.study.execution` (which makes them) and
:mod:`~sphkit.study.merge` (which reads them)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class CaseResult:
    """A case's outcome.

    ``wall_time`` (s) is the run's own wall time as its file records it (from the run's
    first checks, before the output file is created, to the file's close), so the console
    line and the study dataset show the same number. ``compile_time`` (s) is the time numba
    spent compiling (or loading from its cache) while the case was assembled and run, and
    ``step_time`` (s) the run's wall time without the compilation that happened inside it:
    the stepping cost. ``total_time``
    (s) is the worker's whole time for the case (validation, assembly and the run);
    ``peak_memory`` (MiB) the worker process's peak resident memory while it ran this case.
    NaN where a value could not be measured.
    """

    name: str
    path: str
    status: str
    steps: int | None = None
    wall_time: float = float("nan")
    total_time: float = float("nan")
    peak_memory: float = float("nan")
    compile_time: float = float("nan")
    step_time: float = float("nan")

    @property
    def ok(self) -> bool:
        """A completed run (health warnings included: "completed with health warnings: ..."),
        or one stopped on purpose (run.max_steps): its data are valid."""
        return self.status.startswith(("completed", "stopped"))


def summary(names: Sequence[str], results: Sequence[CaseResult]) -> str:
    """One line: how many cases completed, and which failed with their first words."""
    bad = [(n, r.status) for n, r in zip(names, results, strict=True) if not r.ok]
    line = f"{len(results)} cases: {len(results) - len(bad)} completed, {len(bad)} failed"
    if bad:
        line += " (" + "; ".join(f"{n}: {_clip(s)}" for n, s in bad) + ")"
    return line


def _clip(text: str, n: int = 100) -> str:
    return text if len(text) <= n else text[: n - 3].rsplit(" ", 1)[0] + " ..."


__all__ = ["CaseResult", "summary"]
