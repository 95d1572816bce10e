"""The speed/accuracy trade of a study: a sweep turned into the answer to "which config gets
error e for the least cost".

From the study dataset and its metrics, per case:

- the **quantities** a bound or an axis may name: ``<reference label> <stat>`` (stat one of
  r, MAE, RMSE, NSE, NRMSE, eL2), the costs (``wall_time``, ``step_time``, ``compile_time``,
  ``steps``, ``particle_steps_per_second``, ``peak_memory``, ``n_particles``), every per-frame
  scheme diagnostic by name (its largest absolute value over the frames, e.g.
  ``density_error``), and with a convergence table ``richardson_error``;
- **self-convergence** (:func:`richardson`): within each group of cases that differ only in
  the resolution key, Richardson extrapolation of a scalar functional, the observed order,
  an error estimate per case, and a warning outside the asymptotic range;
- the **Pareto front** (:func:`pareto_front`) of error against cost, dominated cases marked;
- **bounds** on several quantities at once (:func:`parse_bounds`) and the **answer line**
  (:func:`answer_line`): the cheapest case meeting them, or none and the nearest miss.

The result is the ``trade`` group of the study file (:func:`study_trade`); everything it
prints and draws is recomputed from that group alone (:func:`evaluate_saved`), which is what
``sphkit plot STUDY.nc`` does.
"""

from __future__ import annotations

import json
import math
import re
import textwrap
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import ConfigError
from sphkit.study.quantities import (
    CASE_QUANTITIES,
    RICHARDSON,
    STATS,
    Bound,
    parse_bounds,
    resolve_quantity,
)
from sphkit.study.quantities import CLAUSE as _CLAUSE
from sphkit.study.quantities import normal as _normal
from sphkit.study.scoring import completed_mask, time_index


# -- Pareto front ------------------------------------------------------------------------------
def pareto_front(error: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Per case: 1 on the Pareto front of (error, cost), both smaller-is-better; 0 dominated
    (another case is no worse in both and better in one); -1 no data (either is NaN)."""
    e = np.asarray(error, dtype=float)
    c = np.asarray(cost, dtype=float)
    ok = np.isfinite(e) & np.isfinite(c)
    out = np.where(ok, 1, -1).astype(np.int8)
    idx = np.flatnonzero(ok)
    if idx.size:
        E, C = e[idx], c[idx]
        no_worse = (E[None, :] <= E[:, None]) & (C[None, :] <= C[:, None])
        better = (E[None, :] < E[:, None]) | (C[None, :] < C[:, None])
        dominated = (no_worse & better).any(axis=1)
        out[idx[dominated]] = 0
    return out


# -- Richardson extrapolation -------------------------------------------------------------------
@dataclass(frozen=True)
class Convergence:
    """Self-convergence of a functional q(h) over resolutions h (sorted fine to coarse).

    ``order`` and ``extrapolated`` come from the three finest resolutions; ``orders`` and
    ``ratios`` (e21 / e32, in (0, 1) for monotone convergence) from every consecutive triple,
    finest first; ``warning`` says why the sequence is not in the asymptotic range (None if it
    is, as far as the resolutions can tell)."""

    h: np.ndarray
    q: np.ndarray
    order: float
    extrapolated: float
    orders: tuple[float, ...]
    ratios: tuple[float, ...]
    warning: str | None

    @property
    def asymptotic(self) -> bool:
        return self.warning is None

    def errors(self) -> np.ndarray:
        """|q - q_extrapolated| / |q_extrapolated| per resolution (the error estimate)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(self.q - self.extrapolated) / abs(self.extrapolated)


def observed_order(h: Sequence[float], q: Sequence[float]) -> float:
    """The order p of q(h) = q* + C h^p from three resolutions h1 < h2 < h3 (any ratios):
    the root of g(p) = ln|e32 / e21| + ln((r21^p - s) / (r32^p - s)) - p ln r21 with
    e21 = q2 - q1, e32 = q3 - q2, r21 = h2 / h1, r32 = h3 / h2, s = sign(e32 / e21) (Celik
    et al. 2008, J. Fluids Eng. 130:078001), bracketed on (0, 50] and bisected to round-off
    (with equal ratios the root is ln|e32 / e21| / ln r). NaN if a difference is zero or
    g has no root there."""
    h1, h2, h3 = (float(v) for v in h)
    q1, q2, q3 = (float(v) for v in q)
    e21, e32 = q2 - q1, q3 - q2
    if e21 == 0.0 or e32 == 0.0 or not all(map(math.isfinite, (e21, e32))):
        return math.nan
    r21, r32 = h2 / h1, h3 / h2
    s = math.copysign(1.0, e32 / e21)
    lr = math.log(abs(e32 / e21))

    def g(p: float) -> float:
        a, b = r21**p - s, r32**p - s
        if a <= 0.0 or b <= 0.0:  # s = 1 and p -> 0: the ratio tends to ln r21 / ln r32
            return lr + math.log(math.log(r21) / math.log(r32)) - p * math.log(r21)
        return lr + math.log(a / b) - p * math.log(r21)

    grid = np.linspace(1e-6, 50.0, 2001)
    vals = [g(float(p)) for p in grid]
    for k in range(len(grid) - 1):
        if vals[k] == 0.0:
            return float(grid[k])
        if (vals[k] > 0) != (vals[k + 1] > 0):
            lo, hi, glo = float(grid[k]), float(grid[k + 1]), vals[k]
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                gm = g(mid)
                if (gm > 0) == (glo > 0):
                    lo, glo = mid, gm
                else:
                    hi = mid
                if hi - lo <= 4e-16 * hi:
                    break
            return 0.5 * (lo + hi)
    return math.nan


def richardson(h: Sequence[float], q: Sequence[float], tolerance: float = 0.1
               ) -> Convergence:
    """Richardson extrapolation of q over resolutions h (at least three, distinct, finite).

    The sequence is taken to be in the asymptotic range when every consecutive triple
    converges monotonically (0 < e21 / e32 < 1), the finest order is positive, and (with four
    or more resolutions) every triple's order is within ``tolerance`` (relative) of the
    finest one; otherwise ``warning`` says which test failed. ValueError for fewer than three
    usable resolutions."""
    h = np.asarray(h, dtype=float)
    q = np.asarray(q, dtype=float)
    ok = np.isfinite(h) & np.isfinite(q)
    h, q = h[ok], q[ok]
    order_ = np.argsort(h)
    h, q = h[order_], q[order_]
    if h.size < 3 or np.unique(h).size < h.size:
        raise ValueError(f"Richardson extrapolation needs at least three distinct resolutions "
                         f"with data; got h = {h.tolist()}")
    orders, ratios = [], []
    for k in range(h.size - 2):
        orders.append(observed_order(h[k:k + 3], q[k:k + 3]))
        e21, e32 = q[k + 1] - q[k], q[k + 2] - q[k + 1]
        ratios.append(e21 / e32 if e32 != 0 else math.inf)
    p = orders[0]
    warn = []
    bad = [f"h = {h[k]:g}..{h[k + 2]:g} (e21/e32 = {r:.3g})" for k, r in enumerate(ratios)
           if not 0.0 < r < 1.0]
    if bad:
        warn.append("not monotone convergence: " + "; ".join(bad))
    if not (math.isfinite(p) and p > 0):
        warn.append("no positive order p fits q = q* + C h^p on the finest three")
        q_inf = math.nan
    else:
        q_inf = float(q[0] + (q[0] - q[1]) / ((h[1] / h[0]) ** p - 1.0))
        spread = [o for o in orders[1:] if not (math.isfinite(o)
                                               and abs(o - p) <= tolerance * abs(p))]
        if spread:
            warn.append(f"orders of the coarser triples {[round(o, 3) for o in orders[1:]]} "
                        f"differ from the finest ({p:.3g}) by more than {tolerance:.0%}")
    warning = ("outside the asymptotic range: " + "; ".join(warn)) if warn else None
    return Convergence(h, q, float(p), q_inf, tuple(orders), tuple(ratios), warning)


# -- quantities of a study ---------------------------------------------------------------------
def diagnostic_names(ds: xr.Dataset) -> list[str]:
    """The per-frame scheme diagnostics of a study dataset (variables on (case, time))."""
    return [str(v) for v in ds.data_vars if ds[v].dims == ("case", "time")]


def case_quantities(ds: xr.Dataset, metrics: xr.Dataset | None) -> dict[str, np.ndarray]:
    """Every quantity per case (NaN for failed cases), as :func:`known_quantities` names
    them (``richardson_error`` is added by :func:`study_trade`)."""
    n = ds.sizes["case"]
    out: dict[str, np.ndarray] = {}
    if metrics is not None:
        for j, label in enumerate(metrics["reference"].values):
            for s in STATS:
                out[f"{label} {s}"] = metrics[s].values[:, j].astype(float)
    for k in CASE_QUANTITIES:
        vals = ds[k].values.astype(float) if k in ds else np.full(n, np.nan)
        out[k] = np.where(vals < 0, np.nan, vals) if k == "n_particles" else vals
    for d in diagnostic_names(ds):
        if d in out:
            continue
        vals = np.abs(ds[d].values.astype(float))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows of failed cases
            out[d] = np.where(np.isfinite(vals).any(axis=1), np.nanmax(vals, axis=1), np.nan)
    return out


# -- the answer ------------------------------------------------------------------------------------
def _fmt(x: float) -> str:
    return "NaN" if not math.isfinite(x) else f"{x:.4g}"


def answer_line(cases: Sequence[str], values: Mapping[str, np.ndarray], bounds: Sequence[Bound],
                cost: str, front: np.ndarray | None = None) -> str:
    """The cheapest case meeting every bound, or none and the nearest miss (the case whose
    largest relative excess over a bound is smallest; the cheaper on a tie)."""
    c = np.asarray(values[cost], dtype=float)
    unit = " s" if cost.endswith("_time") else " MiB" if cost == "peak_memory" else ""
    if not bounds:
        ok = np.flatnonzero(np.isfinite(c) & (front == 1 if front is not None else True))
        if ok.size == 0:
            return "answer: no case has data"
        names = ", ".join(cases[i] for i in ok[np.argsort(c[ok], kind="stable")])
        return f"answer: no bounds given; the Pareto front, cheapest first: {names}"
    text = " and ".join(b.text for b in bounds)
    meets = np.asarray([all(b.holds(float(values[b.quantity][i])) for b in bounds)
                        for i in range(len(cases))])
    cand = np.flatnonzero(meets & np.isfinite(c))
    if cand.size:
        i = int(cand[np.argmin(c[cand])])
        got = ", ".join(f"{b.quantity} = {_fmt(float(values[b.quantity][i]))}" for b in bounds)
        return (f"answer: {cases[i]} is the cheapest case meeting {text}: {cost} = "
                f"{_fmt(float(c[i]))}{unit} ({got})")
    miss = np.asarray([max(b.excess(float(values[b.quantity][i])) for b in bounds)
                       for i in range(len(cases))])
    finite = np.flatnonzero(np.isfinite(miss))
    if finite.size == 0:
        return f"answer: no case meets {text}, and no case has data for every bounded quantity"
    key = np.lexsort((np.nan_to_num(c[finite], nan=np.inf), miss[finite]))
    i = int(finite[key[0]])
    parts = []
    for b in bounds:
        v = float(values[b.quantity][i])
        ex = b.excess(v)
        parts.append(f"{b.quantity} = {_fmt(v)}" + (f" ({ex:.0%} past {b.op} {b.value:g})"
                                                    if ex > 0 else ""))
    return (f"answer: no case meets {text}; nearest miss: {cases[i]} ({cost} = "
            f"{_fmt(float(c[i]))}{unit}): " + ", ".join(parts))


# -- the trade of a study ------------------------------------------------------------------------
def _convergence(ds: xr.Dataset, spec: Any) -> tuple[np.ndarray, list[dict[str, Any]],
                                                       dict[str, np.ndarray]]:
    """Richardson per group of cases that differ only in ``spec.by``: the error estimate per
    case, the group summaries, and per-case arrays (functional, extrapolation, order)."""
    n = ds.sizes["case"]
    err = np.full(n, np.nan)
    arrays = {k: np.full(n, np.nan) for k in ("richardson_q", "richardson_extrapolated",
                                              "observed_order")}
    pt = ds["probe_time"].values
    t = float(spec.time) if spec.time is not None else float(pt[-1])
    k = time_index(ds, t)
    varied = json.loads(ds.attrs.get("varied", "[]"))
    others = [v for v in varied if v != spec.by]
    h = ds[spec.by].values.astype(float)
    q = np.full(n, np.nan) if k is None else ds[spec.probe].values[:, k].astype(float)
    q = np.where(completed_mask(ds), q, np.nan)
    groups: dict[tuple[str, ...], list[int]] = {}
    for i in range(n):
        groups.setdefault(tuple(str(ds[o].values[i]) for o in others), []).append(i)
    summaries = []
    for key, rows in groups.items():
        label = ", ".join(f"{o} = {v}" for o, v in zip(others, key, strict=True)) or "all cases"
        arrays["richardson_q"][rows] = q[rows]
        try:
            conv = richardson(h[rows], q[rows], spec.tolerance)
        except ValueError as exc:
            summaries.append({"group": label, "cases": [str(ds["case"].values[i]) for i in rows],
                              "order": math.nan, "extrapolated": math.nan,
                              "warning": f"no order: {exc}"})
            continue
        e = np.abs(q[rows] - conv.extrapolated) / abs(conv.extrapolated)
        err[rows] = e
        arrays["richardson_extrapolated"][rows] = conv.extrapolated
        arrays["observed_order"][rows] = conv.order
        summaries.append({"group": label, "cases": [str(ds["case"].values[i]) for i in rows],
                          "order": conv.order, "orders": list(conv.orders),
                          "extrapolated": conv.extrapolated, "warning": conv.warning})
    for s in summaries:
        s["quantity"] = f"{spec.probe} at t = {t:g} s"
    return err, summaries, arrays


def study_trade(ds: xr.Dataset, metrics: xr.Dataset | None, spec: Any) -> xr.Dataset:
    """The trade of a study (``spec`` a :class:`sphkit.study.spec.TradeSpec`, already
    checked against the study by :func:`sphkit.study.spec.load_study`): a Dataset on
    (case, quantity) with ``value``, the chosen ``error`` and ``cost`` per case, ``pareto``
    (1 front, 0 dominated, -1 no data), ``meets`` (1 if every bound holds) and, with a
    convergence table, the Richardson functional, extrapolation and order per case; attrs
    hold the axes, the bounds, the convergence summaries, the warnings and the answer."""
    values = case_quantities(ds, metrics)
    summaries: list[dict[str, Any]] = []
    extra: dict[str, np.ndarray] = {}
    if spec.convergence is not None:
        values[RICHARDSON], summaries, extra = _convergence(ds, spec.convergence)
    n = ds.sizes["case"]
    for q in _named(spec):  # e.g. a diagnostic no completed case recorded: NaN, not an error
        if q not in values and q.replace(" ", "_") not in values:
            values[q] = np.full(n, np.nan)
    names = list(values)
    cases = [str(c) for c in ds["case"].values]
    if not spec.error:
        raise ConfigError("trade.error: no error quantity (load_study chooses one)")
    error_q = resolve_quantity(spec.error, names, "trade.error")
    table = np.column_stack([values[q] for q in names])
    tr = xr.Dataset(
        {"value": (("case", "quantity"), table,
                   {"long_name": "every quantity per case (see attrs 'quantities')"})},
        coords={"case": np.asarray(cases, dtype=str), "quantity": np.asarray(names, dtype=str)})
    for k, arr in extra.items():
        tr[k] = ("case", arr)
    tr.attrs.update({
        "error": error_q, "cost": spec.cost,
        "bounds": json.dumps(_bounds_list(spec.bounds)),
        "convergence": json.dumps(summaries, default=_plain),
    })
    ev = evaluate_saved(tr)
    tr["error"] = ("case", ev["error"], {"long_name": error_q})
    tr["cost"] = ("case", ev["cost"], {"long_name": spec.cost})
    tr["pareto"] = ("case", ev["pareto"], {"long_name": "1: on the Pareto front of error "
                                                        "against cost; 0: dominated; -1: no data"})
    tr["meets"] = ("case", ev["meets"], {"long_name": "1: meets every bound"})
    tr.attrs["answer"] = ev["answer"]
    tr.attrs["warnings"] = json.dumps(ev["warnings"])
    return tr


def _named(spec: Any) -> list[str]:
    """The quantity names the error and the bounds of a trade spec use, as written."""
    out = [_normal(spec.error)] if spec.error else []
    for part in _bounds_list(spec.bounds):
        for clause in re.split(r"\s+and\s+", part.strip(), flags=re.I):
            m = _CLAUSE.match(clause)
            if m is not None:
                out.append(_normal(m["q"]))
    return out


def _plain(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    return str(x)


def _bounds_list(bounds: str | Sequence[str] | None) -> list[str]:
    if bounds is None:
        return []
    return [bounds] if isinstance(bounds, str) else list(bounds)


def evaluate_saved(tr: xr.Dataset) -> dict[str, Any]:
    """Pareto marks, bound checks, the answer line and the warnings, recomputed from a trade
    dataset alone (as saved in the study file's ``trade`` group)."""
    names = [str(q) for q in tr["quantity"].values]
    cases = [str(c) for c in tr["case"].values]
    table = tr["value"].values.astype(float)
    values = {q: table[:, j] for j, q in enumerate(names)}
    error_q, cost_q = str(tr.attrs["error"]), str(tr.attrs["cost"])
    bounds = parse_bounds(json.loads(tr.attrs.get("bounds", "[]")) or None, names)
    front = pareto_front(values[error_q], values[cost_q])
    meets = np.asarray([int(bool(bounds) and all(b.holds(float(values[b.quantity][i]))
                                                  for b in bounds)) for i in range(len(cases))],
                       dtype=np.int8)
    warnings = [f"convergence of {s['quantity']} ({s['group']}): {s['warning']}"
                for s in json.loads(tr.attrs.get("convergence", "[]")) if s.get("warning")]
    return {"error": values[error_q], "cost": values[cost_q], "pareto": front, "meets": meets,
            "bounds": bounds, "values": values, "cases": cases, "warnings": warnings,
            "answer": answer_line(cases, values, bounds, cost_q, front)}


def format_trade(tr: xr.Dataset) -> str:
    """The trade as text, recomputed from the trade dataset alone: the Pareto table (cases by
    cost, dominated ones marked, every bounded quantity), the convergence summaries, the
    warnings and the answer line."""
    ev = evaluate_saved(tr)
    cases, values = ev["cases"], ev["values"]
    error_q, cost_q = str(tr.attrs["error"]), str(tr.attrs["cost"])
    cols = [cost_q, error_q] + [b.quantity for b in ev["bounds"]
                                if b.quantity not in (cost_q, error_q)]
    width = max([len(c) for c in cases] + [4])
    cw = [max(10, len(c)) for c in cols]
    lines = [f"trade: {error_q} against {cost_q}",
             f"{'case':<{width}}  {'front':<9}  " + "  ".join(f"{c:>{w}}" for c, w in
                                                              zip(cols, cw, strict=True))]
    order = np.lexsort((np.arange(len(cases)), np.nan_to_num(ev["cost"], nan=np.inf)))
    mark = {1: "front", 0: "dominated", -1: "no data"}
    for i in order:
        cells = "  ".join(f"{_fmt(float(values[c][i])):>{w}}" for c, w in
                          zip(cols, cw, strict=True))
        lines.append(f"{cases[i]:<{width}}  {mark[int(ev['pareto'][i])]:<9}  {cells}")
    for s in json.loads(tr.attrs.get("convergence", "[]")):
        o = s.get("order", math.nan)
        lines.append(f"convergence of {s['quantity']} ({s['group']}): observed order "
                     f"{_fmt(float(o))}, extrapolated {_fmt(float(s.get('extrapolated')))}")
    lines += [f"warning: {w}" for w in ev["warnings"]]
    lines.append(ev["answer"])
    return "\n".join(lines)


def plot_trade(tr: xr.Dataset, path: Any) -> Any:
    """The Pareto plot (error against cost, log axes): front cases joined, dominated cases
    grey, the bound on the error axis (if any) dashed, the answer starred. Needs
    matplotlib; drawn from the trade dataset alone."""
    from matplotlib.figure import Figure

    ev = evaluate_saved(tr)
    e, c, front = ev["error"], ev["cost"], ev["pareto"]
    error_q, cost_q = str(tr.attrs["error"]), str(tr.attrs["cost"])
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax = fig.subplots()
    on = np.flatnonzero(front == 1)
    off = np.flatnonzero(front == 0)
    on = on[np.argsort(c[on], kind="stable")]
    ax.plot(c[on], e[on], "o-", color="tab:blue", label="Pareto front")
    ax.plot(c[off], e[off], "x", color="0.55", ms=7, label="dominated")
    for i in [*on, *off]:
        ax.annotate(ev["cases"][i], (c[i], e[i]), textcoords="offset points", xytext=(4, 4),
                    fontsize="x-small")
    for b in ev["bounds"]:
        if b.quantity == error_q:
            ax.axhline(b.value, ls="--", color="tab:red", lw=1, label=b.text)
        if b.quantity == cost_q:
            ax.axvline(b.value, ls="--", color="tab:red", lw=1, label=b.text)
    best = next((i for i in np.argsort(np.nan_to_num(c, nan=np.inf), kind="stable")
                 if ev["meets"][i] == 1), None)
    if best is not None:
        ax.plot([c[best]], [e[best]], "*", color="tab:green", ms=16, mfc="none",
                label=f"answer: {ev['cases'][best]}")
    pos = np.isfinite(e) & np.isfinite(c)
    for vals, set_scale in ((c, ax.set_xscale), (e, ax.set_yscale)):
        v = vals[pos]
        if v.size and (v > 0).all() and v.max() > 20 * v.min():  # log only over decades
            set_scale("log")
    unit = " (s)" if cost_q.endswith("_time") else " (MiB)" if cost_q == "peak_memory" else ""
    ax.set_xlabel(cost_q + unit)
    ax.set_ylabel(error_q)
    ax.set_title(textwrap.fill(ev["answer"], 90), fontsize="small")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=110)
    return path


__all__ = ["Convergence", "answer_line", "case_quantities", "diagnostic_names",
           "evaluate_saved", "format_trade", "observed_order", "pareto_front", "plot_trade",
           "richardson", "study_trade"]
