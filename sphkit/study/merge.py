"""Merging: the runs of a study's cases on one ``case`` dimension, and the study file.

The merged study dataset holds what a study compares: probe series on a shared
``probe_time`` axis, per-frame diagnostics on ``time``, per-case run statistics and costs,
plus the per-particle fields when every case has the same particles and frames. Coordinates
on ``case`` name the value each varied key takes (numbers stay numbers; tables become text).
The metrics and the trade are written as netCDF groups of the same file.

The per-particle fields are lazy, read from the case files (or the study file) where they
are used and written a block at a time (:mod:`sphkit.study.lazy_fields`), so a study whose
particle fields exceed the memory still merges, writes and opens.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from xarray.core import indexing

from sphkit.api.errors import SphkitError
from sphkit.engine.output import complete_part
from sphkit.study.lazy_fields import (
    FileField,
    files_kept_open,
    header_template,
    lazy_case_stack,
    streamed_names,
    write_streamed,
)
from sphkit.study.quantities import COSTS
from sphkit.study.result import CaseResult, summary
from sphkit.study.spec import Study, value_label

RUN_STATS = {"wall_time": ("s", "wall-clock time of the run's time loop (as its file "
                                "records it)"),
             "steps": ("1", "time steps taken"),
             "mean_dt": ("s", "mean time step")}


def _common_grid(grids: Sequence[np.ndarray]) -> tuple[np.ndarray, bool]:
    """The union of the cases' sample times (times within 1e-9 of the span count as one),
    and whether every case already has exactly that grid."""
    if not grids:
        return np.zeros(0), True
    allt = np.sort(np.concatenate([np.asarray(g, dtype=float) for g in grids]))
    if allt.size == 0:
        return allt, True
    tol = 1e-9 * max(1.0, float(np.abs(allt).max()))
    keep = np.concatenate([[True], np.diff(allt) > tol])
    grid = allt[keep]
    same = all(len(g) == len(grid) and np.allclose(g, grid, rtol=0, atol=tol) for g in grids)
    return grid, same


def _on_grid(da: xr.DataArray, dim: str, grid: np.ndarray, same: bool) -> np.ndarray:
    """Values of ``da`` on ``grid`` along ``dim`` (linear in time, NaN outside its span)."""
    if same:
        return da.values
    src = da[dim].values if dim in da.coords else None
    if src is None:
        raise SphkitError(f"variable {da.name!r} has no {dim} coordinate")
    moved = np.moveaxis(da.values, da.dims.index(dim), 0)
    flat = moved.reshape(len(src), -1)
    out = np.full((len(grid), flat.shape[1]), np.nan)
    for j in range(flat.shape[1]):
        ok = np.isfinite(flat[:, j])
        if ok.sum() >= 2:
            out[:, j] = np.interp(grid, src[ok], flat[ok, j], left=np.nan, right=np.nan)
        elif ok.sum() == 1:
            hit = np.isclose(grid, src[ok][0], rtol=0, atol=1e-12)
            out[hit, j] = flat[ok, j][0]
    out = out.reshape((len(grid), *moved.shape[1:]))
    return np.moveaxis(out, 0, da.dims.index(dim))


def _pad(arr: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    if arr.shape == shape:
        return arr
    out = np.full(shape, np.nan)
    out[tuple(slice(0, n) for n in arr.shape)] = arr
    return out


def _coord_values(values: list[Any]) -> np.ndarray:
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float)
    return np.asarray([value_label(v) for v in values], dtype=str)


def merge_cases(study: Study, results: Sequence[CaseResult], *, dask: bool | None = None
                ) -> xr.Dataset:
    """One dataset of every case along ``case``; failed cases hold NaN and their status.

    Probe series, frame diagnostics and run statistics are read into memory (they are small:
    case x time x probe points). The per-particle fields stay in the case files: each is a
    lazy ``(case, time, particle)`` array that reads only the part indexed, a dask array
    when ``dask`` is true or, by default, when dask is installed, else an xarray lazily
    indexed array. So neither merging nor :func:`write_study` holds every case's particles
    at once. No case file is left open: each read opens and closes its file
    (:func:`sphkit.study.lazy_fields.read_field`), so a case file must stay where it is
    while the dataset is used."""
    use_dask = _want_dask(dask)
    with contextlib.ExitStack() as stack:
        runs: dict[int, xr.Dataset] = {}
        for i, res in enumerate(results):
            if res.ok:  # opened lazily: only what the study keeps is read; complete frames
                runs[i] = complete_part(
                    stack.enter_context(xr.open_dataset(res.path, engine="netcdf4")))
        return _merge(study, results, runs, use_dask)


def _want_dask(asked: bool | None) -> bool:
    """Whether to make the particle fields dask arrays: as ``asked`` if given (True needs
    dask installed), else whether dask is installed."""
    try:
        import dask.array  # noqa: F401
    except ImportError:
        if asked:
            raise SphkitError("merge_cases(dask=True): dask is not installed; pip install "
                              "'sphkit[cluster]' or pass dask=False") from None
        return False
    return True if asked is None else bool(asked)


def _merge(study: Study, results: Sequence[CaseResult], runs: dict[int, xr.Dataset],
           use_dask: bool) -> xr.Dataset:
    names = [c.name for c in study.cases]
    n = len(results)
    ok_runs = list(runs.values())

    data_vars: dict[str, xr.Variable] = {}
    coords: dict[str, Any] = {"case": np.asarray(names, dtype=str)}
    note = "included"

    def series(dim: str) -> list[str]:
        names_ = []
        for ds in ok_runs:
            for v in ds.data_vars:
                if ds[v].dims[:1] == (dim,) and "particle" not in ds[v].dims and v not in names_:
                    names_.append(v)
        return names_

    for dim in ("probe_time", "time"):
        present = [ds for ds in ok_runs if dim in ds.dims]
        if not present:
            continue
        grid, same = _common_grid([ds[dim].values for ds in present])
        coords[dim] = xr.Variable(dim, grid, attrs=dict(present[0][dim].attrs))
        for var in series(dim):
            have = [ds for ds in present if var in ds]
            first = have[0][var]
            other = [d for d in first.dims if d != dim]
            sizes = {d: max(ds.sizes[d] for ds in have) for d in other}
            shape = (len(grid), *[sizes[d] for d in other])
            stack = np.full((n, *shape), np.nan)
            for i, ds in runs.items():
                if var in ds:
                    vals = _on_grid(ds[var], dim, grid, same)
                    stack[i] = _pad(np.asarray(vals, dtype=float), shape)
            data_vars[var] = xr.Variable(("case", *first.dims), stack, attrs=dict(first.attrs))
            for d in other:  # point coordinates of vector probes, e.g. surface_x
                for cvar in [c for c in have[0].data_vars if have[0][c].dims == (d,)]:
                    _point_coord(coords, cvar, d, sizes[d], runs, n)

    # per-particle fields: only when every completed case has the same particles and frames
    pvars = [v for v in (ok_runs[0].data_vars if ok_runs else [])
             if ok_runs[0][v].dims == ("time", "particle")]
    if not study.spec.particle_fields:
        note = "omitted (particle_fields = false)"
    elif not ok_runs:
        note = "omitted (no case completed)"
    elif len({ds.sizes["particle"] for ds in ok_runs}) > 1:
        note = ("omitted: particle counts differ ("
                + ", ".join(str(ds.sizes["particle"]) for ds in ok_runs) + ")")
    elif not _common_grid([ds["time"].values for ds in ok_runs])[1]:
        note = "omitted: frame times differ"
    else:
        npart = ok_runs[0].sizes["particle"]
        paths = {i: str(results[i].path) for i in runs}
        coords["particle"] = np.arange(npart)
        for label in ("kind", "material"):
            first = ok_runs[0][label].values  # compared one case at a time
            if all(np.array_equal(ds[label].values, first) for ds in ok_runs[1:]):
                coords[label] = ("particle", first.astype(str))
            else:
                arr = np.full((n, npart), "", dtype=object)
                for i, ds in runs.items():
                    arr[i] = ds[label].values
                coords[label] = (("case", "particle"), arr.astype(str))
        for var in pvars:
            data_vars[var] = xr.Variable(("case", "time", "particle"),
                                         lazy_case_stack(runs, paths, var, n, use_dask),
                                         attrs=dict(ok_runs[0][var].attrs))

    for stat, (units, long) in RUN_STATS.items():
        vals = np.full(n, np.nan)
        for i, ds in runs.items():
            if stat in ds.attrs:
                vals[i] = float(ds.attrs[stat])
        data_vars[stat] = xr.Variable("case", vals, attrs={"units": units, "long_name": long})
    npart = np.asarray([runs[i].sizes["particle"] if i in runs else -1 for i in range(n)])
    data_vars.update(_costs(data_vars, npart, results))
    for stat, long in (("dx", "initial particle spacing"), ("h", "smoothing length")):
        vals = np.full(n, np.nan)
        for i, ds in runs.items():
            if stat in ds.attrs:
                vals[i] = float(ds.attrs[stat])
        data_vars[stat] = xr.Variable("case", vals, attrs={"units": "m", "long_name": long})
    data_vars["n_particles"] = xr.Variable(
        "case", npart, attrs={"long_name": "number of particles (-1: no data)"})
    data_vars["config"] = xr.Variable(
        "case", np.asarray([json.dumps(c.raw, sort_keys=True, default=str)
                            for c in study.cases], dtype=str),
        attrs={"long_name": "the case's config as given to the runner (JSON)"})

    for key in study.varied:
        coords[key] = ("case", _coord_values([c.values[key] for c in study.cases]))
    coords["status"] = ("case", np.asarray([r.status for r in results], dtype=str))
    coords["case_file"] = ("case", np.asarray(
        [_relative(Path(r.path), study.output.parent) for r in results], dtype=str))

    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs.update({
        "Conventions": "CF-1.8",
        "title": f"sphkit study {study.path.name if study.path else ''}".strip(),
        "study": study.to_json(),
        "varied": json.dumps(study.varied),
        "summary": summary(names, results),
        "particle_fields": note,
        "sphkit_version": _sphkit_version(),
    })
    return ds



def _costs(stats: dict[str, xr.Variable], npart: np.ndarray,
           results: Sequence[CaseResult]) -> dict[str, xr.Variable]:
    """Cost per case: ``wall_time`` as the case's file records it (in RUN_STATS), and from
    what its worker measured (:class:`~sphkit.study.result.CaseResult`) the stepping time
    without compilation, the compilation time, the peak memory; particle-steps per second
    from the stepping time."""
    def col(name: str) -> np.ndarray:
        return np.asarray([getattr(r, name) for r in results], dtype=float)

    step_time = col("step_time")
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(npart > 0, npart * stats["steps"].values / step_time, np.nan)
    return {
        "step_time": xr.Variable("case", step_time, attrs={
            "units": "s", "long_name": "stepping wall time without compilation: the run's "
                                       "wall time minus numba compiling inside it"}),
        "compile_time": xr.Variable("case", col("compile_time"), attrs={
            "units": "s", "long_name": "numba compiling or loading cached loops, during "
                                       "assembly and the run"}),
        "particle_steps_per_second": xr.Variable("case", rate, attrs={
            "units": "s-1", "long_name": "particles x steps / step_time (without compilation)"}),
        "peak_memory": xr.Variable("case", col("peak_memory"), attrs={
            "units": "MiB", "long_name": "peak resident memory of the worker process while it "
                                         "ran the case"}),
    }


def _point_coord(coords: dict[str, Any], cvar: str, dim: str, size: int,
                 runs: dict[int, xr.Dataset], n: int) -> None:
    vals = [ds[cvar].values for ds in runs.values() if cvar in ds]
    attrs = dict(next(ds[cvar].attrs for ds in runs.values() if cvar in ds))
    if all(v.shape == (size,) and np.array_equal(v, vals[0]) for v in vals):
        coords[cvar] = xr.Variable(dim, vals[0], attrs=attrs)
        return
    arr = np.full((n, size), np.nan)
    for i, ds in runs.items():
        if cvar in ds:
            arr[i] = _pad(ds[cvar].values.astype(float), (size,))
    coords[cvar] = xr.Variable(("case", dim), arr, attrs=attrs)


def _relative(p: Path, root: Path) -> str:
    try:
        return str(p.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(p)


def _sphkit_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("sphkit")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


# -- the study file ------------------------------------------------------------------------
def write_study(ds: xr.Dataset, path: str | Path, metrics: xr.Dataset | None = None,
                trade: xr.Dataset | None = None, overwrite: bool = False) -> Path:
    """Write the study dataset to netCDF4, the metrics (if any) as group ``metrics`` and the
    trade (if any) as group ``trade``.

    An existing file at ``path`` is replaced only if ``overwrite`` is set and it is an sphkit
    study file (else OutputError, :func:`sphkit.engine.output_policy.check_output`). The file
    is written beside ``path`` under a temporary name and renamed into place, so a failure
    while writing leaves any previous study file whole.

    Memory: the per-particle fields are written a block at a time (one case, a few frames:
    :mod:`sphkit.study.lazy_fields`), dask-backed ones by xarray chunk by chunk on dask's
    synchronous scheduler, the others by :func:`~sphkit.study.lazy_fields.write_streamed`;
    the file is the one xarray writes from the dataset held in memory, variable for
    variable (the streamed variables come last in the file's order)."""
    from sphkit.engine.output_policy import check_output

    path = Path(path)
    check_output(path, kind="study", overwrite=overwrite)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    header = path.with_name(f".{path.name}.{os.getpid()}.header")
    streamed = streamed_names(ds)
    try:
        with files_kept_open(), _dask_in_this_thread():
            ds.drop_vars(streamed).to_netcdf(tmp, engine="netcdf4")
            if streamed:
                header_template(ds, streamed, header)
                write_streamed(ds, streamed, tmp, header)
        if metrics is not None:
            metrics.to_netcdf(tmp, mode="a", group="metrics", engine="netcdf4")
        if trade is not None:
            trade.to_netcdf(tmp, mode="a", group="trade", engine="netcdf4")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        header.unlink(missing_ok=True)
    return path


def _dask_in_this_thread() -> contextlib.AbstractContextManager[Any]:
    """dask's synchronous scheduler, where dask is installed: dask-backed particle fields
    are then read and written one chunk at a time, in this process (never on a
    dask.distributed client a user has made the default)."""
    try:
        import dask
    except ImportError:
        return contextlib.nullcontext()
    return dask.config.set(scheduler="synchronous")


def open_study(path: str | Path) -> xr.Dataset:
    """Open a saved study dataset: everything but the per-particle fields is read into
    memory and the file is closed; the per-particle fields ``(case, time, particle)`` are
    lazy, read from the file where they are used (``ds["x"].isel(case=0, time=-1).values``
    reads one frame of one case; ``.load()`` reads them all), so the file must stay where
    it is while they are used."""
    path = str(path)
    with xr.open_dataset(path, engine="netcdf4") as ds:
        lazy = [str(v) for v in ds.data_vars
                if "particle" in ds[v].dims and "case" in ds[v].dims]
        fields = {v: (ds[v].dims, ds[v].shape, ds[v].dtype, dict(ds[v].attrs),
                      dict(ds[v].encoding)) for v in lazy}
        out = ds.drop_vars(lazy).load()
    for v, (dims, shape, dtype, attrs, encoding) in fields.items():
        out[v] = xr.Variable(dims, indexing.LazilyIndexedArray(FileField(path, v, shape, dtype)),
                             attrs=attrs, encoding=encoding)
    return out


def _open_group(path: str | Path, group: str) -> xr.Dataset | None:
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        if group not in nc.groups:
            return None
    with xr.open_dataset(path, group=group, engine="netcdf4") as m:
        return m.load()


def open_metrics(path: str | Path) -> xr.Dataset | None:
    """The metrics group of a saved study, or None if the study had no reference."""
    return _open_group(path, "metrics")


def open_trade(path: str | Path) -> xr.Dataset | None:
    """The trade group of a saved study, or None if the study had no ``[trade]``."""
    return _open_group(path, "trade")


__all__ = ["COSTS", "RUN_STATS", "merge_cases", "open_metrics", "open_study", "open_trade",
           "write_study"]
