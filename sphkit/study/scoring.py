"""Scoring: every case of a study dataset against every reference (measured data, another
case, or a named exact solution), with the agreement statistics of eqs. 53-58 and the cost
per case; the metrics as a table, a pandas DataFrame and a CSV."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import ConfigError
from sphkit.reference import metrics as _metrics
from sphkit.study.exact import compare_exact
from sphkit.study.quantities import COSTS, STATS
from sphkit.study.spec import CaseInfo, Reference, references_from_specs


def _case_info(ds: xr.Dataset, i: int) -> CaseInfo:
    cfg = json.loads(str(ds["config"].values[i])) if "config" in ds else {}
    return CaseInfo(str(ds["case"].values[i]), cfg)


def time_index(ds: xr.Dataset, t: float) -> int | None:
    """Index of the probe sample nearest ``t``, None if none lies within half a spacing."""
    pt = ds["probe_time"].values
    if pt.size == 0:
        return None
    k = int(np.argmin(np.abs(pt - t)))
    spacing = float(np.median(np.diff(pt))) if pt.size > 1 else 0.0
    return k if abs(pt[k] - t) <= 0.5 * spacing + 1e-9 * max(1.0, abs(t)) else None


def point_coordinate(ds: xr.Dataset, probe: str, i: int) -> np.ndarray | None:
    """The x of a vector probe's points for case ``i``; None if its points are (x, y)."""
    name = f"{probe}_x"
    if name not in ds or f"{probe}_y" in ds:
        return None
    c = ds[name]
    return (c.isel(case=i) if "case" in c.dims else c).values.astype(float)


def case_series(ds: xr.Dataset, i: int, probe: str, time: float | None = None
                ) -> tuple[np.ndarray | None, np.ndarray] | None:
    """The series of case ``i`` a reference compares: (probe_time, values) for a scalar
    probe; (point x, profile) of a vector probe at ``time``; (None, all values flattened)
    for a vector probe without a time. None if the case has no sample at ``time``."""
    da = ds[probe].isel(case=i)
    if da.dims == ("probe_time",):
        return ds["probe_time"].values.astype(float), da.values.astype(float)
    if time is None:
        return None, da.values.astype(float).ravel()
    k = time_index(ds, time)
    if k is None:
        return None
    prof = da.isel(probe_time=k).values.astype(float)
    x = point_coordinate(ds, probe, i)
    return (x if x is not None else np.arange(prof.size, dtype=float)), prof


def _score(measured: np.ndarray, predicted: np.ndarray) -> tuple[dict[str, float], int]:
    ok = np.isfinite(measured) & np.isfinite(predicted)
    if ok.sum() < 2:
        return {k: float("nan") for k in STATS}, int(ok.sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        return _metrics.all_metrics(measured[ok], predicted[ok]), int(ok.sum())


def _interp_at(xq: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Linear interpolation of (x, y) at xq, NaN outside the finite part's span."""
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return np.full(xq.shape, np.nan)
    order = np.argsort(x[ok], kind="stable")
    return np.interp(xq, x[ok][order], y[ok][order], left=np.nan, right=np.nan)


def score_case(ds: xr.Dataset, i: int, ref: Reference) -> tuple[dict[str, float], int]:
    """Metrics of case ``i`` against one reference, and the number of points compared."""
    nan = ({k: float("nan") for k in STATS}, 0)
    if ref.probe not in ds:
        return nan
    got = case_series(ds, i, ref.probe, ref.time)
    if got is None:
        return nan
    x, y = got
    fn = ref.transform_fn()
    if ref.kind == "exact":
        assert ref.exact is not None
        pair = compare_exact(ds, i, ref.exact, ref.probe, ref.time, time_index)
        return nan if pair is None else _score(*pair)
    if ref.kind == "data":
        assert ref.x is not None and ref.y is not None and x is not None
        if fn is not None:
            x, y = fn(x, y, _case_info(ds, i))
        return _score(ref.y, _interp_at(ref.x, np.asarray(x), np.asarray(y)))
    j = list(ds["case"].values).index(ref.case)
    ref_got = case_series(ds, j, ref.probe, ref.time)
    if ref_got is None:
        return nan
    xr_, yr = ref_got
    if x is None or xr_ is None:
        return _score(yr, y) if yr.shape == y.shape else nan
    if fn is not None:
        x, y = fn(x, y, _case_info(ds, i))
        xr_, yr = fn(xr_, yr, _case_info(ds, j))
    return _score(yr, _interp_at(np.asarray(xr_), np.asarray(x), np.asarray(y)))


def study_metrics(ds: xr.Dataset, references: Sequence[Reference] | None = None
                  ) -> xr.Dataset | None:
    """r, MAE, RMSE, NSE, NRMSE and eL2 (eqs. 53-58) of every case against every reference:
    a Dataset on (case, reference), with ``n`` the points compared. The reference is the
    "measured" series h_m, the case the "predicted" h_p; a case's series is interpolated
    (linearly, after the reference's transform) at the reference's abscissae, and points
    outside the case's span are left out. Failed cases score NaN. ``references`` default to
    those stored with the study; None if there are none."""
    if references is None:
        specs = json.loads(ds.attrs.get("study", "{}")).get("reference", [])
        try:  # a stored transform resolves through the registry only, never an import
            references = references_from_specs(specs) if specs else []
        except ConfigError as exc:
            raise ConfigError(f"saved study: {exc}") from None
    if not references:
        return None
    cases = ds["case"].values
    shape = (len(cases), len(references))
    table = {k: np.full(shape, np.nan) for k in STATS}
    count = np.zeros(shape, dtype=int)
    ok = completed_mask(ds)
    for i in range(len(cases)):
        if not ok[i]:
            continue
        for j, ref in enumerate(references):
            vals, npts = score_case(ds, i, ref)
            count[i, j] = npts
            for k in STATS:
                table[k][i, j] = vals[k]
    long = {"r": "Pearson correlation (53)", "MAE": "mean absolute error (54)",
            "RMSE": "root-mean-square error (55)", "NSE": "Nash-Sutcliffe efficiency (56)",
            "NRMSE": "RMSE / mean of the reference (57)",
            "eL2": "L2 relative error norm (58)"}
    data = {k: (("case", "reference"), table[k], {"long_name": long[k]}) for k in STATS}
    data["n"] = (("case", "reference"), count, {"long_name": "points compared"})
    for k in COSTS:  # the cost columns, as the study dataset has them
        if k in ds:
            data[k] = ("case", ds[k].values, dict(ds[k].attrs))
    coords = {"case": cases, "reference": [r.label for r in references]}
    for name, c in ds.coords.items():
        if c.dims == ("case",) and name != "case" and name != "case_file":
            coords[name] = ("case", c.values)
    out = xr.Dataset(data, coords=coords)
    out.attrs["references"] = json.dumps([r.spec() for r in references])
    return out


def completed_mask(ds: xr.Dataset) -> np.ndarray:
    """Per case: True where the run completed (or stopped on purpose) and has data."""
    status = ds["status"].values if "status" in ds.coords else np.full(ds.sizes["case"],
                                                                       "completed")
    return np.asarray([str(s).startswith(("completed", "stopped")) for s in status])


def metrics_frame(m: xr.Dataset) -> Any:
    """The metrics as a pandas DataFrame in long form: one row per case and reference."""
    import pandas as pd

    extra = [c for c in m.coords if m[c].dims == ("case",) and c not in ("case", "status")]
    rows = []
    for i, case in enumerate(m["case"].values):
        for j, ref in enumerate(m["reference"].values):
            row: dict[str, Any] = {"case": str(case), "reference": str(ref)}
            for c in extra:
                row[c] = m[c].values[i]
            row["status"] = str(m["status"].values[i]) if "status" in m.coords else ""
            for k in (*STATS, "n"):
                row[k] = m[k].values[i, j]
            for k in COSTS:
                if k in m:
                    row[k] = m[k].values[i]
            rows.append(row)
    return pd.DataFrame(rows)


def format_metrics(m: xr.Dataset) -> str:
    """The metrics as plain-text tables, one per reference (failed cases marked)."""
    out = []
    ok = completed_mask(m)
    for j, ref in enumerate(m["reference"].values):
        rows = {}
        for i, case in enumerate(m["case"].values):
            label = str(case) + ("" if ok[i] else " (failed)")
            rows[label] = {k: float(m[k].values[i, j]) for k in STATS}
        out.append(f"against {ref}:\n{_metrics.format_table(rows)}")
    return "\n\n".join(out)


def format_costs(ds: xr.Dataset) -> str:
    """The cost per case as a plain-text table (the study dataset or its metrics); '' if
    there is none."""
    cols = [k for k in COSTS if k in ds]
    if not cols:
        return ""
    heads = {"wall_time": "wall (s)", "step_time": "stepping (s)", "compile_time":
             "compile (s)", "steps": "steps", "particle_steps_per_second": "particle-steps/s",
             "peak_memory": "peak (MiB)"}
    names = [str(c) for c in ds["case"].values]
    width = max([len(n) for n in names] + [4])
    lines = ["cost:", f"{'case':<{width}}  " + "  ".join(f"{heads[k]:>16}" for k in cols)]
    for i, n in enumerate(names):
        cells = []
        for k in cols:
            v = float(ds[k].values[i])
            cells.append(f"{'-':>16}" if not np.isfinite(v) else
                         f"{v:16.0f}" if k == "steps" else
                         f"{v:16.4g}" if k == "particle_steps_per_second" else f"{v:16.2f}")
        lines.append(f"{n:<{width}}  " + "  ".join(cells))
    return "\n".join(lines)


__all__ = ["STATS", "case_series", "completed_mask", "format_costs", "format_metrics",
           "metrics_frame", "point_coordinate", "score_case", "study_metrics", "time_index"]
