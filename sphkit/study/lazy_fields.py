"""The per-particle fields of a study: every case's ``(time, particle)`` field stacked on
``case`` without being read, and written to the study file a block at a time.

A study of 100 cases of 50k particles with 200 frames holds 8 GB per field in float64, so
the merge never stacks the fields in memory. :func:`lazy_case_stack` makes a
``(case, time, particle)`` array that reads, from the case files, only the part it is
indexed with (a dask array where dask is used, else an xarray lazily indexed array);
:func:`write_streamed` writes such variables into a netCDF4 file one case and one block of
frames at a time, with the header (dtype, fill value, attributes, ``coordinates``) that
xarray would have written for the whole array.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

#: target size of one block read from a case file and written to the study file (bytes)
BLOCK_BYTES = 32 << 20


class CaseStack(BackendArray):
    """The per-particle field ``name`` of every case on a leading ``case`` axis, float64,
    read from the case files only where it is indexed; NaN for a case that has no data
    (failed, or without the field). Shape ``(cases, time, particle)``."""

    def __init__(self, runs: dict[int, xr.Dataset], name: str, n_cases: int) -> None:
        """``runs``: the opened (lazy) dataset of each case that has data, by case index."""
        have = {i: ds[name].variable for i, ds in runs.items() if name in ds}
        if not have:
            raise ValueError(f"CaseStack: no case has the field {name!r}")
        first = next(iter(have.values()))
        for i, var in have.items():
            if var.shape != first.shape:
                raise ValueError(f"CaseStack: field {name!r} of case {i} has shape "
                                 f"{var.shape}, the first case's {first.shape}")
        self.name = name
        self._vars = have
        self.shape = (n_cases, *first.shape)
        self.dtype = np.dtype(np.float64)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape,
                                                  indexing.IndexingSupport.BASIC, self.read)

    def read(self, key: tuple[int | slice, ...]) -> np.ndarray:
        """The values at a basic index (integers and slices, one per axis, or fewer), read
        from the case files that the case index selects."""
        key = tuple(key) + (slice(None),) * (len(self.shape) - len(tuple(key)))
        cases, rest = key[0], key[1:]
        out_rest = tuple(len(range(n)[k]) for n, k in zip(self.shape[1:], rest, strict=True)
                         if isinstance(k, slice))
        picked = range(self.shape[0])[cases]

        def one(i: int) -> np.ndarray:
            var = self._vars.get(i)
            if var is None:
                return np.full(out_rest, np.nan)
            return np.asarray(var[rest].values, dtype=np.float64)

        if isinstance(picked, int):
            return one(picked)
        out = np.empty((len(picked), *out_rest))
        for j, i in enumerate(picked):  # a loop over cases, each one block read
            out[j] = one(i)
        return out


def frames_per_block(n_particles: int, n_frames: int, block_bytes: int | None = None) -> int:
    """Frames of one case read and written together: as many float64 frames of
    ``n_particles`` as fit in ``block_bytes`` (default :data:`BLOCK_BYTES`; at least one
    frame, at most ``n_frames``)."""
    block_bytes = BLOCK_BYTES if block_bytes is None else block_bytes
    per_frame = max(1, 8 * n_particles)
    return max(1, min(max(n_frames, 1), block_bytes // per_frame))


def lazy_case_stack(runs: dict[int, xr.Dataset], name: str, n_cases: int,
                    use_dask: bool) -> Any:
    """The per-particle field ``name`` of every case as a lazy ``(case, time, particle)``
    array (see :class:`CaseStack`): a dask array chunked one case by
    :func:`frames_per_block` frames if ``use_dask``, else an xarray lazily indexed array."""
    stack = CaseStack(runs, name, n_cases)
    if not use_dask:
        return indexing.LazilyIndexedArray(stack)
    import dask.array as da

    _, n_frames, n_particles = stack.shape
    chunks = (1, frames_per_block(n_particles, n_frames), n_particles)
    return da.from_array(_DaskView(stack), chunks=chunks, asarray=True, lock=False,
                         name=f"sphkit-study-{name}-{uuid.uuid4().hex}",
                         meta=np.empty((0, 0, 0)))


class _DaskView:
    """A :class:`CaseStack` as dask indexes it: a plain tuple of slices."""

    def __init__(self, stack: CaseStack) -> None:
        self.stack = stack
        self.shape = stack.shape
        self.dtype = stack.dtype
        self.ndim = len(stack.shape)

    def __getitem__(self, key: tuple[int | slice, ...]) -> np.ndarray:
        return self.stack.read(key)


# -- writing -------------------------------------------------------------------------------
def streamed_names(ds: xr.Dataset) -> list[str]:
    """The variables of a study dataset that :func:`write_streamed` writes: every data
    variable on ``(case, ..., particle)`` that is not a dask array (dask arrays are written
    by xarray, chunk by chunk)."""
    return [str(v) for v in ds.data_vars
            if "particle" in ds[v].dims and ds[v].dims[:1] == ("case",)
            and ds[v].chunks is None]


def _blocks(shape: tuple[int, ...]) -> Iterator[tuple[int | slice, ...]]:
    """Basic indexes that cover an array of ``shape`` = (case, time, ...) one case and
    :func:`frames_per_block` frames at a time."""
    n_cases, n_frames = shape[0], shape[1] if len(shape) > 1 else 1
    rest = int(np.prod(shape[2:])) if len(shape) > 2 else 1
    step = frames_per_block(rest, n_frames)
    for i in range(n_cases):
        if len(shape) == 1:
            yield (i,)
            continue
        for t0 in range(0, n_frames, step):
            yield (i, slice(t0, min(t0 + step, n_frames)))


def header_template(ds: xr.Dataset, names: Sequence[str], path: Path) -> None:
    """Write to ``path`` a copy of ``ds`` with every dimension of the ``names`` variables
    but ``case`` cut to one element, their values replaced by NaN (their attributes and
    encoding kept): a file of the headers xarray writes for ``ds``, cheap to make."""
    cut = {d: slice(0, 1) for n in names for d in ds[n].dims if d != "case"}
    small = ds.drop_vars(list(names)).isel(cut)
    for n in names:
        v = ds[n].variable
        shape = tuple(small.sizes.get(d, 1) if d != "case" else v.shape[0] for d in v.dims)
        small[n] = xr.Variable(v.dims, np.full(shape, np.nan, dtype=v.dtype), attrs=v.attrs,
                               encoding=v.encoding)
    small.to_netcdf(path, engine="netcdf4")


def write_streamed(ds: xr.Dataset, names: Sequence[str], path: Path, template: Path) -> None:
    """Add the ``names`` variables of ``ds`` to the netCDF4 file ``path`` (which holds the
    rest of ``ds``, written by xarray), a block at a time (one case, a few frames), each with
    the header it has in ``template`` (:func:`header_template`); the file's global
    attributes are set to the template's (xarray records coordinates that no variable of
    the partial write uses in a global ``coordinates`` attribute)."""
    import netCDF4

    with netCDF4.Dataset(template) as tmpl, netCDF4.Dataset(path, "a") as nc:
        for name in names:
            src = tmpl.variables[name]
            attrs = {k: src.getncattr(k) for k in src.ncattrs() if k != "_FillValue"}
            fill = src.getncattr("_FillValue") if "_FillValue" in src.ncattrs() else None
            out = nc.createVariable(name, src.dtype, src.dimensions, fill_value=fill)
            out.setncatts(attrs)
            var = ds[name].variable
            for key in _blocks(var.shape):
                out[key] = np.asarray(var[key].values, dtype=src.dtype)
        for k in set(nc.ncattrs()) - set(tmpl.ncattrs()):
            nc.delncattr(k)
        nc.setncatts({k: tmpl.getncattr(k) for k in tmpl.ncattrs()})


__all__ = ["BLOCK_BYTES", "CaseStack", "frames_per_block", "header_template",
           "lazy_case_stack", "streamed_names", "write_streamed"]
