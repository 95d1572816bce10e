"""The names of what a study measures per case, and bounds on them: the agreement
statistics, the cost columns, the convergence error, and the grammar of ``[trade] bounds``
(``"front eL2 < 0.03 and density_error < 2 %"``). Imports nothing else of the study, so the
study file's checks (:mod:`~sphkit.study.spec`) and the trade (:mod:`~sphkit.study.trade`)
share it without an import cycle."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from sphkit.api.errors import ConfigError, did_you_mean

STATS = ("r", "MAE", "RMSE", "NSE", "NRMSE", "eL2")
"""The agreement statistics of eqs. 53-58 (:mod:`sphkit.reference.metrics`)."""
COSTS = ("wall_time", "step_time", "compile_time", "steps", "particle_steps_per_second",
         "peak_memory")
"""The cost columns of the study dataset, the metrics table and CSV, in order."""
LARGER_IS_BETTER = ("r", "NSE", "particle_steps_per_second")
CASE_QUANTITIES = (*COSTS, "n_particles")
#: cost quantities the Pareto front may use (smaller is cheaper)
COST_AXES = ("wall_time", "step_time", "compile_time", "steps", "peak_memory")
RICHARDSON = "richardson_error"

# -- bounds ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Bound:
    """One clause ``<quantity> <op> <value>``; ``text`` as written."""

    quantity: str
    op: str
    value: float
    text: str

    def holds(self, x: float) -> bool:
        """Whether x meets the bound (NaN never does)."""
        if not math.isfinite(x):
            return False
        return {"<": x < self.value, "<=": x <= self.value, ">": x > self.value,
                ">=": x >= self.value}[self.op]

    def excess(self, x: float) -> float:
        """How far x is outside the bound, relative to |value| (0 inside; inf for NaN)."""
        if not math.isfinite(x):
            return math.inf
        if self.holds(x):
            return 0.0
        gap = x - self.value if self.op in ("<", "<=") else self.value - x
        return gap / abs(self.value) if self.value != 0 else gap


CLAUSE = re.compile(r"^\s*(?P<q>.+?)\s*(?P<op><=|>=|<|>)\s*"
                     r"(?P<v>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?P<pct>%)?\s*$")


def normal(name: str) -> str:
    return " ".join(name.split())


def resolve_quantity(name: str, known: Sequence[str], where: str) -> str:
    """``name`` as one of ``known`` (spaces collapsed; ``density error`` also matches
    ``density_error``), else a ConfigError naming the known quantities."""
    q = normal(name)
    if q in known:
        return q
    under = q.replace(" ", "_")
    if under in known:
        return under
    raise ConfigError(f"{where}: unknown quantity {q!r}.{did_you_mean(q, list(known))} "
                      f"Known: {', '.join(known)}")


def parse_bounds(text: str | Sequence[str] | None, known: Sequence[str],
                 where: str = "trade.bounds") -> list[Bound]:
    """Bounds from ``"front eL2 < 0.03 and density_error < 2 %"`` (or a list of clauses).

    Each clause is ``<quantity> <op> <number>`` with op one of <, <=, >, >=; a trailing ``%``
    divides the number by 100. Quantities must be in ``known``."""
    if text is None:
        return []
    parts = [text] if isinstance(text, str) else list(text)
    clauses = [c for part in parts for c in re.split(r"\s+and\s+", part.strip(), flags=re.I)]
    out = []
    for clause in clauses:
        m = CLAUSE.match(clause)
        if m is None:
            raise ConfigError(f"{where} = {text!r}: cannot read {clause.strip()!r}: write "
                              "'<quantity> < <number>' (or <=, >, >=; a trailing % divides "
                              "by 100), clauses joined by 'and'")
        value = float(m["v"]) / (100.0 if m["pct"] else 1.0)
        q = resolve_quantity(m["q"], known, f"{where} ({clause.strip()!r})")
        out.append(Bound(q, m["op"], value, f"{q} {m['op']} {value:g}"))
    if not out:
        raise ConfigError(f"{where} = {text!r}: no clause; write e.g. 'front eL2 < 0.03'")
    return out



def known_quantities(reference_labels: Sequence[str], diagnostics: Sequence[str] = (),
                     convergence: bool = False) -> list[str]:
    """Every quantity name a bound or an axis may use, in a fixed order."""
    out = [f"{label} {s}" for label in reference_labels for s in STATS]
    out += [*CASE_QUANTITIES, *[d for d in diagnostics if d not in CASE_QUANTITIES]]
    if convergence:
        out.append(RICHARDSON)
    return out


__all__ = ["CASE_QUANTITIES", "COSTS", "COST_AXES", "LARGER_IS_BETTER", "RICHARDSON", "STATS",
           "Bound", "known_quantities", "normal", "parse_bounds", "resolve_quantity"]
