"""Studies: run every case of a study as an independent process (or on a dask.distributed
cluster), merge the runs on a ``case`` dimension, and score each case against references.

Each case writes its own netCDF file under ``<study>_cases/`` (the ordinary run layout of
:mod:`sphkit.engine.output`); a case that fails is recorded with its status and the others finish.
The merged study dataset holds what a study compares — probe series on a shared
``probe_time`` axis, per-frame diagnostics on ``time``, per-case run statistics — plus the
per-particle fields when every case has the same particles and frames. Coordinates on
``case`` name the value each varied key takes (numbers stay numbers; tables become text).
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import sys
import time as _time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import InstabilityError, SphkitError
from sphkit.reference import metrics as _metrics
from sphkit.study.spec import (
    CaseInfo,
    Reference,
    Study,
    load_study,
    references_from_specs,
    value_label,
)

STATS = ("r", "MAE", "RMSE", "NSE", "NRMSE", "eL2")
RUN_STATS = {"wall_time": ("s", "wall-clock time of the run"),
             "steps": ("1", "time steps taken"),
             "mean_dt": ("s", "mean time step"),
             "particle_steps_per_second": ("s-1", "particles x steps / wall time")}


# -- one case ------------------------------------------------------------------------------
@dataclass(frozen=True)
class CaseResult:
    """What a case's worker returns: where its file is and how the run ended."""

    name: str
    path: str
    status: str
    steps: int | None = None
    wall_time: float = float("nan")

    @property
    def ok(self) -> bool:
        """A completed run (health warnings included: "completed with health warnings: ..."),
        or one stopped on purpose (run.max_steps): its data are valid."""
        return self.status.startswith(("completed", "stopped"))


def run_case(name: str, raw: dict[str, Any], source: str, output: str,
             threads: int | None = None) -> CaseResult:
    """Validate and run one case config (plain data) to ``output``; never raises for a
    failing run: the failure is the returned status. The top-level function every executor
    (local process pool, dask) calls."""
    t0 = _time.perf_counter()
    steps = None
    try:
        import netCDF4

        from sphkit.engine.assembly import assemble
        from sphkit.engine.config import validate_config
        from sphkit.engine.runner import run_simulation

        if threads:
            import numba

            numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        cfg = validate_config(raw, source=source)
        sim = assemble(cfg)
        run_simulation(sim, output, progress=False)
        steps = sim.step
        with netCDF4.Dataset(output) as nc:
            status = str(nc.status)
    except InstabilityError as exc:
        status = str(exc) if str(exc).startswith("unstable") else f"unstable: {exc}"
        steps = exc.step
    except Exception as exc:  # a failing case must not stop the study
        status = f"failed: {type(exc).__name__}: {exc}"
    return CaseResult(name, output, status, steps, _time.perf_counter() - t0)


@dataclass(frozen=True)
class _Job:
    index: int
    name: str
    args: tuple[Any, ...]

    def failed(self, why: str) -> CaseResult:
        return CaseResult(self.name, self.args[3], f"failed: {why}")


def _jobs(study: Study, threads: int | None) -> list[_Job]:
    return [_Job(c.index, c.name, (c.name, c.raw, str(study.base), str(c.output), threads))
            for c in study.cases]


Report = Callable[[str], None]


def _case_line(res: CaseResult, done: int, total: int) -> str:
    width = len(str(total))
    head = f"[{done:>{width}}/{total}] {res.name}: "
    if res.ok:
        return head + f"{res.status}, {res.steps} steps in {res.wall_time:.1f} s"
    return head + f"FAILED after {res.wall_time:.1f} s: {res.status}"


def run_cases(study: Study, report: Report | None = None,
              scheduler: str | Any | None = None) -> list[CaseResult]:
    """Run every case; results in case order. ``scheduler`` (an address or a
    ``distributed.Client``) overrides the study's; otherwise local processes."""
    report = report or (lambda _line: None)
    sched = scheduler if scheduler is not None else study.scheduler
    total = len(study.cases)
    results: dict[int, CaseResult] = {}

    def done(job: _Job, res: CaseResult) -> None:
        results[job.index] = res
        report(_case_line(res, len(results), total))

    if sched is not None:
        _run_dask(_jobs(study, None), sched, done)
    elif study.processes == 0:
        for job in _jobs(study, None):
            done(job, run_case(*job.args))
    else:
        procs = min(study.processes, total)
        from sphkit.study.spec import available_cores

        threads = max(1, available_cores() // procs)
        _run_local(_jobs(study, threads), procs, done)
    return [results[c.index] for c in study.cases]


def _run_local(jobs: list[_Job], processes: int, done: Callable[[_Job, CaseResult], None],
               fn: Callable[..., CaseResult] = run_case) -> None:
    """A spawn-context process pool (numba and fork do not mix). If a worker dies (e.g. a
    segfault), the pool breaks for every case in it: those are rerun one per fresh process,
    so only the case that kills its process is reported as failed."""
    ctx = multiprocessing.get_context("spawn")
    retry: list[_Job] = []
    with ProcessPoolExecutor(max_workers=processes, mp_context=ctx) as pool:
        futures = {pool.submit(fn, *job.args): job for job in jobs}
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                done(job, fut.result())
            except BrokenProcessPool:
                retry.append(job)
            except Exception as exc:  # e.g. a config that does not pickle
                done(job, job.failed(f"{type(exc).__name__}: {exc}"))
    for job in sorted(retry, key=lambda j: j.index):
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            try:
                done(job, pool.submit(fn, *job.args).result())
            except BrokenProcessPool as exc:
                done(job, job.failed(f"the worker process died ({exc})"))


def _run_dask(jobs: list[_Job], scheduler: str | Any,
              done: Callable[[_Job, CaseResult], None]) -> None:
    """Submit :func:`run_case` per case to a dask.distributed cluster. Case files are
    written by the workers: the study's output directory must be on a file system they
    share with this process."""
    import uuid

    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SphkitError("a scheduler was given but dask.distributed is not installed; "
                          "pip install 'sphkit[cluster]'") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout="20s", set_as_default=False) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise SphkitError(f"could not connect to the dask scheduler {scheduler!r}: {exc}"
                          ) from None
    try:
        tag = uuid.uuid4().hex[:8]
        futures = {client.submit(run_case, *job.args, pure=False,
                                 key=f"sphkit-case-{job.index:03d}-{tag}"): job for job in jobs}
        for fut in dask_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                done(job, fut.result())
            except Exception as exc:  # e.g. distributed.KilledWorker
                done(job, job.failed(f"{type(exc).__name__}: {exc}"))
    finally:
        if own:
            client.close()


# -- merging -------------------------------------------------------------------------------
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


def merge_cases(study: Study, results: Sequence[CaseResult]) -> xr.Dataset:
    """One dataset of every case along ``case``; failed cases hold NaN and their status."""
    with contextlib.ExitStack() as stack:
        runs: dict[int, xr.Dataset] = {}
        for i, res in enumerate(results):
            if res.ok:  # opened lazily: only what the study keeps is read
                runs[i] = stack.enter_context(xr.open_dataset(res.path, engine="netcdf4"))
        return _merge(study, results, runs)


def _merge(study: Study, results: Sequence[CaseResult], runs: dict[int, xr.Dataset]
           ) -> xr.Dataset:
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
        coords["particle"] = np.arange(npart)
        for label in ("kind", "material"):
            vals = [ds[label].values for ds in ok_runs]
            if all(np.array_equal(v, vals[0]) for v in vals):
                coords[label] = ("particle", vals[0].astype(str))
            else:
                arr = np.full((n, npart), "", dtype=object)
                for i, ds in runs.items():
                    arr[i] = ds[label].values
                coords[label] = (("case", "particle"), arr.astype(str))
        for var in pvars:
            shape = ok_runs[0][var].shape
            stack = np.full((n, *shape), np.nan)
            for i, ds in runs.items():
                if var in ds:
                    stack[i] = ds[var].values
            data_vars[var] = xr.Variable(("case", "time", "particle"), stack,
                                         attrs=dict(ok_runs[0][var].attrs))

    for stat, (units, long) in RUN_STATS.items():
        vals = np.full(n, np.nan)
        for i, ds in runs.items():
            if stat in ds.attrs:
                vals[i] = float(ds.attrs[stat])
        data_vars[stat] = xr.Variable("case", vals, attrs={"units": units, "long_name": long})
    for stat, long in (("dx", "initial particle spacing"), ("h", "smoothing length")):
        vals = np.full(n, np.nan)
        for i, ds in runs.items():
            if stat in ds.attrs:
                vals[i] = float(ds.attrs[stat])
        data_vars[stat] = xr.Variable("case", vals, attrs={"units": "m", "long_name": long})
    data_vars["n_particles"] = xr.Variable(
        "case", np.asarray([runs[i].sizes["particle"] if i in runs else -1 for i in range(n)]),
        attrs={"long_name": "number of particles (-1: no data)"})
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


def summary(names: Sequence[str], results: Sequence[CaseResult]) -> str:
    """One line: how many cases completed, and which failed with their first words."""
    bad = [(n, r.status) for n, r in zip(names, results, strict=True) if not r.ok]
    line = f"{len(results)} cases: {len(results) - len(bad)} completed, {len(bad)} failed"
    if bad:
        line += " (" + "; ".join(f"{n}: {_clip(s)}" for n, s in bad) + ")"
    return line


def _clip(text: str, n: int = 100) -> str:
    return text if len(text) <= n else text[: n - 3].rsplit(" ", 1)[0] + " ..."


# -- metrics -------------------------------------------------------------------------------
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
        references = references_from_specs(specs) if specs else []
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


# -- files ---------------------------------------------------------------------------------
def write_study(ds: xr.Dataset, path: str | Path, metrics: xr.Dataset | None = None) -> Path:
    """Write the study dataset to netCDF4, the metrics (if any) as group ``metrics``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(path, engine="netcdf4")
    if metrics is not None:
        metrics.to_netcdf(path, mode="a", group="metrics", engine="netcdf4")
    return path


def open_study(path: str | Path) -> xr.Dataset:
    """Load a saved study dataset fully into memory (and close the file)."""
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def open_metrics(path: str | Path) -> xr.Dataset | None:
    """The metrics group of a saved study, or None if the study had no reference."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        if "metrics" not in nc.groups:
            return None
    with xr.open_dataset(path, group="metrics", engine="netcdf4") as m:
        return m.load()


# -- the whole thing -----------------------------------------------------------------------
def _reporter(progress: bool | Report) -> Report:
    if callable(progress):
        return progress
    if progress:
        return lambda line: print(line, file=sys.stdout, flush=True)
    return lambda _line: None


def compare(study: str | Path | Study, *, overrides: dict[str, Any] | list[str] | None = None,
            output: str | Path | None = None, processes: int | None = None,
            scheduler: str | Any | None = None, plots: bool | None = None,
            progress: bool | Report = True) -> xr.Dataset:
    """Run a study: every case, merged along ``case``, scored and plotted.

    Writes ``<output>`` (netCDF; default ``<study stem>.nc`` in the working directory) with
    the metrics as group ``metrics``, ``<output stem>_metrics.csv``, the PNG plots next to
    it, and the per-case runs in ``<output stem>_cases/``. Returns the study dataset as
    saved. ``progress`` prints a line per case and a summary (or is called with each line);
    ``scheduler`` is a dask.distributed address (or Client); ``plots`` defaults to the
    study's ``plot.enabled``, and is skipped with a note if matplotlib is missing.
    """
    report = _reporter(progress)
    if not isinstance(study, Study):
        study = load_study(study, overrides, output=output, processes=processes,
                           scheduler=scheduler if isinstance(scheduler, str) else None)
    elif overrides or output is not None or processes is not None:
        raise SphkitError("compare(): overrides, output and processes apply when loading; "
                          "pass them to load_study()")
    sched = scheduler if scheduler is not None else study.scheduler
    report(study.describe(sched))
    results = run_cases(study, report, scheduler=sched)
    ds = merge_cases(study, results)
    met = study_metrics(ds, study.references)
    write_study(ds, study.output, met)
    report(ds.attrs["summary"])
    report(f"wrote {study.output}")
    if met is not None:
        metrics_frame(met).to_csv(study.metrics_csv, index=False)
        report(format_metrics(met))
        report(f"wrote {study.metrics_csv}")
    draw = study.spec.plot.enabled if plots is None else plots
    if draw:
        try:
            from sphkit.study.plots import plot_study

            files = plot_study(ds, met, directory=study.output.parent, stem=study.output.stem)
        except ImportError:
            report("plots skipped: matplotlib is not installed (pip install 'sphkit[plot]')")
        else:
            report(f"wrote {len(files)} plots: " + ", ".join(str(f.name) for f in files))
    return open_study(study.output)


__all__ = ["CaseResult", "compare", "case_series", "completed_mask", "point_coordinate",
           "time_index", "format_metrics", "merge_cases",
           "metrics_frame", "open_metrics", "open_study", "run_case", "run_cases",
           "score_case", "study_metrics", "summary", "write_study"]
