"""Agreement statistics between measured (h_m) and computed (h_p) series, eqs. 53-58 of the
reference paper. All take equal-length 1-D arrays; NaNs are errors, not skipped."""

from __future__ import annotations

import numpy as np

from sphkit.api.errors import SphkitError


def _pair(measured: np.ndarray, predicted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = np.asarray(measured, dtype=float).ravel()
    p = np.asarray(predicted, dtype=float).ravel()
    if m.shape != p.shape or m.size < 2:
        raise SphkitError(f"metrics need two series of equal length >= 2; got {m.size} "
                          f"measured and {p.size} predicted values")
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(p))):
        raise SphkitError("metrics: series contain NaN or inf")
    return m, p


def pearson_r(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(53) r = cov(h_m, h_p) / (sigma_m sigma_p)."""
    m, p = _pair(measured, predicted)
    return float(np.corrcoef(m, p)[0, 1])


def mae(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(54) mean absolute error, in the series' unit."""
    m, p = _pair(measured, predicted)
    return float(np.mean(np.abs(m - p)))


def rmse(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(55) root-mean-square error, in the series' unit."""
    m, p = _pair(measured, predicted)
    return float(np.sqrt(np.mean((m - p) ** 2)))


def nse(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(56) Nash-Sutcliffe efficiency: 1 is perfect, 0 is no better than the measured mean."""
    m, p = _pair(measured, predicted)
    return float(1.0 - np.sum((m - p) ** 2) / np.sum((m - m.mean()) ** 2))


def nrmse(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(57) RMSE / mean(h_m)."""
    m, p = _pair(measured, predicted)
    return float(rmse(m, p) / np.mean(m))


def l2_relative(measured: np.ndarray, predicted: np.ndarray) -> float:
    """(58) e_L2 = (sum (h_p - h_m)^2 / sum h_m^2)^0.5."""
    m, p = _pair(measured, predicted)
    return float(np.sqrt(np.sum((p - m) ** 2) / np.sum(m**2)))


def all_metrics(measured: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """The six statistics as a dict (keys r, MAE, RMSE, NSE, NRMSE, eL2)."""
    return {"r": pearson_r(measured, predicted), "MAE": mae(measured, predicted),
            "RMSE": rmse(measured, predicted), "NSE": nse(measured, predicted),
            "NRMSE": nrmse(measured, predicted), "eL2": l2_relative(measured, predicted)}


def format_table(rows: dict[str, dict[str, float]]) -> str:
    """A plain-text table: one row per case, one column per statistic."""
    keys = ["r", "MAE", "RMSE", "NSE", "NRMSE", "eL2"]
    width = max([len(k) for k in rows] + [4])
    out = [f"{'case':<{width}}  " + "  ".join(f"{k:>8}" for k in keys)]
    for case, vals in rows.items():
        out.append(f"{case:<{width}}  " + "  ".join(f"{vals[k]:8.4f}" for k in keys))
    return "\n".join(out)


def mean_level(x: np.ndarray, level: np.ndarray, x_min: float, x_max: float) -> np.ndarray:
    """Mean of a free-surface probe (m) over the gauges with x_min <= x <= x_max (m), for
    each row of ``level`` (times x gauges; a 1-D ``level`` is one time). Gauges without
    water (NaN) are left out of a row's mean; a row with none in range is NaN."""
    x = np.asarray(x, dtype=float)
    lv = np.atleast_2d(np.asarray(level, dtype=float))
    sel = (x >= x_min - 1e-9 * abs(x_max - x_min)) & (x <= x_max + 1e-9 * abs(x_max - x_min))
    if not sel.any():
        raise SphkitError(f"mean_level: no gauge in {x_min} <= x <= {x_max} m "
                          f"(gauges span {x.min():g}-{x.max():g} m)")
    part = lv[:, sel]
    ok = np.isfinite(part)
    n = ok.sum(axis=1)
    with np.errstate(invalid="ignore"):
        out = np.where(n > 0, np.where(ok, part, 0.0).sum(axis=1) / np.maximum(n, 1), np.nan)
    return out if np.ndim(level) > 1 else out[:1]
