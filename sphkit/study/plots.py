"""Comparison plots of a study (matplotlib, the ``plot`` extra): generic over the probes a
scene provides.

- every scalar probe on ``probe_time``: one figure, a line per case, data references as
  markers (in the reference's variables when it names a transform);
- every vector probe (on ``<name>_point``): one panel per chosen time, a line per case over
  the point coordinate ``<name>_x`` (or the point index when points are (x, y) pairs);
- the metrics: one panel per statistic, a bar per case and reference;
- the trade (a study with ``[trade]``): the Pareto plot of error against cost
  (:func:`sphkit.study.trade.plot_trade`).

Figures are built with :class:`matplotlib.figure.Figure` (no pyplot state, no GUI backend)
and saved as PNG.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import ConfigError, SphkitError
from sphkit.study.exact import compare_exact
from sphkit.study.scoring import STATS, completed_mask, point_coordinate, time_index
from sphkit.study.spec import CaseInfo, Reference, references_from_specs, resolve_transform
from sphkit.study.trade import plot_trade


def _figure(**kw: Any) -> Any:
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("plots need matplotlib: pip install 'sphkit[plot]'") from exc
    return Figure(**kw)


def probe_variables(ds: xr.Dataset) -> list[str]:
    """The probe series of a study dataset: variables on (case, probe_time, ...)."""
    return [v for v in ds.data_vars if ds[v].dims[:2] == ("case", "probe_time")]


def _stored(ds: xr.Dataset) -> dict[str, Any]:
    return json.loads(ds.attrs.get("study", "{}"))


def _references(ds: xr.Dataset) -> list[Reference]:
    """The stored references; missing data is a warning, a transform that is not a
    registered plugin an error (nothing named by a dataset is ever imported)."""
    specs = _stored(ds).get("reference", [])
    for i, spec in enumerate(specs):
        if isinstance(spec, dict) and spec.get("transform") is not None:
            try:
                resolve_transform(spec["transform"])
            except ConfigError as exc:
                raise ConfigError(f"saved study: reference.{i}.{exc}") from None
    try:
        return references_from_specs(specs)
    except SphkitError as exc:
        warnings.warn(f"reference data not drawn: {exc}", stacklevel=3)
        return [r for r in (_safe(s) for s in specs) if r is not None]


def _safe(spec: dict[str, Any]) -> Reference | None:
    try:
        return references_from_specs([spec])[0]
    except SphkitError:
        return None


def _colors(n: int) -> list[Any]:
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [cmap(i) for i in range(n)]
    cmap = colormaps["viridis"]
    return [cmap(i / max(n - 1, 1)) for i in range(n)]


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]+", "_", name).strip("_") or "probe"


def _info(ds: xr.Dataset, i: int) -> CaseInfo:
    cfg = json.loads(str(ds["config"].values[i])) if "config" in ds else {}
    return CaseInfo(str(ds["case"].values[i]), cfg)


def _default_times(ds: xr.Dataset, refs: Sequence[Reference], probe: str,
                   times: Sequence[float] | None) -> list[float]:
    if times:
        return list(times)
    own = sorted({r.time for r in refs if r.probe == probe and r.time is not None})
    if own:
        return own
    pt = ds["probe_time"].values
    if pt.size == 0:
        return []
    picks = sorted({int(round(f * (pt.size - 1))) for f in (1 / 3, 2 / 3, 1.0)})
    return [float(pt[k]) for k in picks]


def _legend_failed(ax: Any, ds: xr.Dataset, ok: np.ndarray) -> None:
    for i in np.flatnonzero(~ok):
        ax.plot([], [], " ", label=f"{ds['case'].values[i]} (failed)")


def plot_scalar_probe(ds: xr.Dataset, probe: str, refs: Sequence[Reference], path: Path
                      ) -> Path:
    """One figure: ``probe`` against probe_time for every case, with its references."""
    fig = _figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.subplots()
    mine = [r for r in refs if r.probe == probe and r.time is None]
    scaled = next((r for r in mine if r.kind == "data" and r.transform), None)
    fn = scaled.transform_fn() if scaled else None
    ref_cases = {r.case for r in mine if r.kind == "case"}
    ok = completed_mask(ds)
    t = ds["probe_time"].values
    for i, color in zip(range(ds.sizes["case"]), _colors(ds.sizes["case"]), strict=True):
        if not ok[i]:
            continue
        name = str(ds["case"].values[i])
        x, y = t, ds[probe].values[i]
        if fn is not None:
            x, y = fn(x, y, _info(ds, i))
        bold = name in ref_cases
        ax.plot(x, y, color="black" if bold else color, lw=2.2 if bold else 1.4,
                label=name + (" (reference)" if bold else ""))
    exact = [r for r in mine if r.kind == "exact"] if fn is None else []
    for r in exact:  # each case's own exact solution, dashed in the case's colour
        for i, color in zip(range(ds.sizes["case"]), _colors(ds.sizes["case"]), strict=True):
            pair = compare_exact(ds, i, str(r.exact), probe, None, time_index) if ok[i] else None
            if pair is not None and pair[0].shape == t.shape:
                ax.plot(t, pair[0], "--", color=color, lw=1.0,
                        label=f"{r.label} (dashed)" if i == int(np.argmax(ok)) else None)
    for r in mine:
        same_axes = r.transform == (scaled.transform if scaled else None)
        if r.kind == "data" and r.x is not None and same_axes:
            ax.plot(r.x, r.y, "ko", ms=5, mfc="none", label=r.label)
    _legend_failed(ax, ds, ok)
    units = ds[probe].attrs.get("units", "")
    ax.set_xlabel(scaled.x_name if scaled else "time (s)")
    ax.set_ylabel(scaled.y_name if scaled else f"{probe}" + (f" ({units})" if units else ""))
    ax.set_title(ds[probe].attrs.get("long_name", probe))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.savefig(path, dpi=110)
    return path


def plot_vector_probe(ds: xr.Dataset, probe: str, refs: Sequence[Reference], path: Path,
                      times: Sequence[float] | None = None) -> Path | None:
    """Panels of ``probe`` over its points at each of ``times``, a line per case."""
    times = _default_times(ds, refs, probe, times)
    if not times:
        return None
    ncols = min(len(times), 3)
    nrows = math.ceil(len(times) / ncols)
    fig = _figure(figsize=(4.6 * ncols, 3.8 * nrows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    ok = completed_mask(ds)
    colors = _colors(ds.sizes["case"])
    ref_cases = {r.case for r in refs if r.probe == probe and r.kind == "case"}
    pairs = f"{probe}_y" in ds
    units = ds[probe].attrs.get("units", "")
    for ax, t in zip(axes, times, strict=False):
        k = time_index(ds, t)
        if k is None:
            ax.set_title(f"t = {t:g} s: no sample")
            continue
        tk = float(ds["probe_time"].values[k])
        for i in range(ds.sizes["case"]):
            if not ok[i]:
                continue
            prof = ds[probe].values[i, k]
            x = point_coordinate(ds, probe, i)
            x = np.arange(prof.size) if x is None else x
            name = str(ds["case"].values[i])
            bold = name in ref_cases
            ax.plot(x, prof, "-" if not pairs else "o-", color="black" if bold else colors[i],
                    lw=2.2 if bold else 1.4, ms=3, label=name + (" (reference)" if bold else ""))
        for r in refs:
            if (r.probe == probe and r.kind == "data" and r.time is not None
                    and abs(r.time - tk) <= 1e-9 + 0.5 * _spacing(ds)):
                ax.plot(r.x, r.y, "ko", ms=5, mfc="none", label=r.label)
        if pairs:
            px, py = ds[f"{probe}_x"].values, ds[f"{probe}_y"].values
            if px.ndim == 1:
                ax.set_xticks(np.arange(px.size),
                              [f"({a:.3g}, {b:.3g})" for a, b in zip(px, py, strict=True)],
                              rotation=45, fontsize="x-small")
            ax.set_xlabel("point (x, y)")
        else:
            ax.set_xlabel(f"{probe}_x" + (f" ({ds[f'{probe}_x'].attrs.get('units', 'm')})"
                                          if f"{probe}_x" in ds else " (index)"))
        ax.set_ylabel(probe + (f" ({units})" if units else ""))
        ax.set_title(f"t = {tk:g} s")
        ax.grid(alpha=0.3)
    for ax in axes[len(times):]:
        ax.set_visible(False)
    _legend_failed(axes[0], ds, ok)
    if axes[0].get_legend_handles_labels()[0]:  # nothing to label when no case has data
        axes[0].legend(fontsize="small")
    fig.suptitle(ds[probe].attrs.get("long_name", probe))
    fig.savefig(path, dpi=110)
    return path


def _spacing(ds: xr.Dataset) -> float:
    pt = ds["probe_time"].values
    return float(np.median(np.diff(pt))) if pt.size > 1 else 0.0


def plot_metrics(metrics: xr.Dataset, path: Path) -> Path | None:
    """One panel per statistic: a bar per case, grouped by reference."""
    if not any(np.isfinite(metrics[k].values).any() for k in STATS):
        return None
    cases = [str(c) for c in metrics["case"].values]
    refs = [str(r) for r in metrics["reference"].values]
    fig = _figure(figsize=(12.0, 6.5), layout="constrained")
    axes = fig.subplots(2, 3).ravel()
    width = 0.8 / len(refs)
    x = np.arange(len(cases))
    colors = _colors(len(refs))
    for ax, stat in zip(axes, STATS, strict=True):
        for j, ref in enumerate(refs):
            ax.bar(x + (j - (len(refs) - 1) / 2) * width, metrics[stat].values[:, j], width,
                   color=colors[j], label=ref)
        ax.set_title(metrics[stat].attrs.get("long_name", stat), fontsize="medium")
        ax.set_xticks(x, cases, rotation=30, ha="right", fontsize="x-small")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize="x-small")
    fig.savefig(path, dpi=110)
    return path


def plot_study(ds: xr.Dataset, metrics: xr.Dataset | None = None, *,
               directory: str | Path = ".", stem: str = "study",
               times: Sequence[float] | None = None,
               probes: Sequence[str] | None = None,
               trade: xr.Dataset | None = None) -> list[Path]:
    """Draw every comparison plot of a study dataset as ``<directory>/<stem>_<probe>.png``
    (and ``<stem>_metrics.png``, and ``<stem>_pareto.png`` from the ``trade`` group);
    returns the files written. ``times`` and ``probes`` default to the study's ``[plot]``
    table, then to every probe at three times."""
    _figure()  # fail early, with the install hint, if matplotlib is missing
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    stored = _stored(ds).get("plot", {})
    times = times if times else stored.get("times")
    chosen = list(probes) if probes else (stored.get("probes") or probe_variables(ds))
    unknown = [p for p in chosen if p not in probe_variables(ds)]
    if unknown:
        raise SphkitError(f"plot probes {unknown}: not probe series of this study; probes: "
                          f"{', '.join(probe_variables(ds)) or '(none: no case completed)'}")
    refs = _references(ds)
    out: list[Path] = []
    if not completed_mask(ds).any():
        return out
    for probe in chosen:
        path = directory / f"{stem}_{_slug(probe)}.png"
        if ds[probe].dims == ("case", "probe_time"):
            out.append(plot_scalar_probe(ds, probe, refs, path))
        else:
            p = plot_vector_probe(ds, probe, refs, path, times)
            if p is not None:
                out.append(p)
    if metrics is not None:
        p = plot_metrics(metrics, directory / f"{stem}_metrics.png")
        if p is not None:
            out.append(p)
    if trade is not None:
        out.append(plot_trade(trade, directory / f"{stem}_pareto.png"))
    return out


__all__ = ["plot_metrics", "plot_scalar_probe", "plot_study", "plot_vector_probe",
           "probe_variables"]
