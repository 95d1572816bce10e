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

import contextlib
import os
import threading
import uuid
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

#: target size of one block read from a case file and written to the study file (bytes)
BLOCK_BYTES = 32 << 20

#: files :func:`files_kept_open` keeps open at once (the least recently read is closed first;
#: the streamed write reads case by case, so one is enough)
KEEP_OPEN = 1

# Reads open the file, read and close it: no handle outlives a read, because netCDF-C
# segfaults when a file that the process holds open is opened again (pydata/xarray#8289;
# seen here: a study held open by open_study, then `sphkit plot` of it). Inside
# files_kept_open() (a study file being written, case by case) the last few files read stay
# open instead: an open parses the file's metadata and builds its indexes.
_LOCK = threading.RLock()
_kept: OrderedDict[tuple[int, int], xr.Dataset] | None = None


@contextlib.contextmanager
def files_kept_open() -> Iterator[None]:
    """Inside the block, :func:`read_field` keeps the last :data:`KEEP_OPEN` files it read
    open; all are closed on leaving. For a write that reads many blocks of the same files
    while nothing else opens them."""
    global _kept
    with _LOCK:
        outer = _kept is not None
        if not outer:
            _kept = OrderedDict()
    try:
        yield
    finally:
        if not outer:
            with _LOCK:
                kept, _kept = _kept or OrderedDict(), None
                for ds in kept.values():
                    ds.close()


def _kept_open(path: str) -> xr.Dataset:
    """The dataset of ``path`` among the kept ones (keyed by inode: a file under two names
    is opened once), opened if it is not, closing the least recently used beyond
    :data:`KEEP_OPEN`."""
    assert _kept is not None
    st = os.stat(path)
    key = (st.st_dev, st.st_ino)
    ds = _kept.get(key)
    if ds is None:
        ds = _kept[key] = xr.open_dataset(path, engine="netcdf4")
        while len(_kept) > max(1, KEEP_OPEN):
            _kept.popitem(last=False)[1].close()
    _kept.move_to_end(key)
    return ds


def read_field(path: str, name: str, key: tuple[int | slice, ...]) -> np.ndarray:
    """Variable ``name`` of the netCDF file ``path`` at a basic index, decoded by xarray as
    ``xr.open_dataset`` decodes it; the file is closed again unless
    :func:`files_kept_open` is active. Reads are serialised (netCDF-C is not
    thread-safe)."""
    with _LOCK:
        if _kept is not None:
            return np.asarray(_kept_open(path)[name].variable[key].values)
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return np.asarray(ds[name].variable[key].values)


def _bounded(key: tuple[int | slice, ...], shape: tuple[int, ...]) -> tuple[int | slice, ...]:
    """A basic index with explicit, non-negative bounds within ``shape`` (so that it selects
    the same elements of a longer array: a case file's frames beyond its complete ones)."""
    key = tuple(key) + (slice(None),) * (len(shape) - len(key))
    for k in key:
        if isinstance(k, slice) and (k.step or 1) < 0:  # xarray and dask never ask for one
            raise ValueError(f"a lazy study field takes slices of positive step; got {k}")
    return tuple(slice(*k.indices(n)) if isinstance(k, slice) else range(n)[k]
                 for k, n in zip(key, shape, strict=True))


def _selected_shape(key: tuple[int | slice, ...], shape: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(len(range(n)[k]) for k, n in zip(key, shape, strict=True)
                 if isinstance(k, slice))


class FileField(BackendArray):
    """Variable ``name`` of the netCDF file ``path``, its first ``shape`` elements (a run's
    complete frames), read where indexed (:func:`read_field`)."""

    def __init__(self, path: str | Path, name: str, shape: tuple[int, ...],
                 dtype: Any = np.float64) -> None:
        self.path, self.name = str(path), name
        self.shape, self.dtype = tuple(int(n) for n in shape), np.dtype(dtype)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape,
                                                  indexing.IndexingSupport.BASIC, self.read)

    def read(self, key: tuple[int | slice, ...]) -> np.ndarray:
        """The values at a basic index (integers and slices), as ``dtype``."""
        return read_field(self.path, self.name, _bounded(key, self.shape)).astype(
            self.dtype, copy=False)


class CaseStack(BackendArray):
    """A per-particle field of every case on a leading ``case`` axis, float64, read from
    the case files only where it is indexed; NaN for a case that has no data (failed, or
    without the field). Shape ``(cases, time, particle)``."""

    def __init__(self, fields: dict[int, FileField], n_cases: int) -> None:
        """``fields``: the field in each case's file, by case index (equal shapes)."""
        if not fields:
            raise ValueError("CaseStack: no case has the field")
        first = next(iter(fields.values()))
        for i, f in fields.items():
            if f.shape != first.shape:
                raise ValueError(f"CaseStack: field {f.name!r} of case {i} has shape "
                                 f"{f.shape}, the first case's {first.shape}")
        self._fields = fields
        self.shape = (n_cases, *first.shape)
        self.dtype = np.dtype(np.float64)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape,
                                                  indexing.IndexingSupport.BASIC, self.read)

    def read(self, key: tuple[int | slice, ...]) -> np.ndarray:
        """The values at a basic index (integers and slices, one per axis, or fewer), read
        from the files of the cases that the first index selects."""
        key = _bounded(key, self.shape)
        rest, out_rest = key[1:], _selected_shape(key[1:], self.shape[1:])

        def one(i: int) -> np.ndarray:
            f = self._fields.get(i)
            return np.full(out_rest, np.nan) if f is None else f.read(rest)

        picked = range(self.shape[0])[key[0]]
        if isinstance(picked, int):
            return one(picked)
        out = np.empty((len(picked), *out_rest))
        for j, i in enumerate(picked):  # a loop over cases, one read each
            out[j] = one(i)
        return out


def frames_per_block(n_particles: int, n_frames: int, block_bytes: int | None = None) -> int:
    """Frames of one case read and written together: as many float64 frames of
    ``n_particles`` as fit in ``block_bytes`` (default :data:`BLOCK_BYTES`; at least one
    frame, at most ``n_frames``)."""
    block_bytes = BLOCK_BYTES if block_bytes is None else block_bytes
    per_frame = max(1, 8 * n_particles)
    return max(1, min(max(n_frames, 1), block_bytes // per_frame))


def lazy_case_stack(runs: dict[int, xr.Dataset], paths: dict[int, str], name: str,
                    n_cases: int, use_dask: bool) -> Any:
    """The per-particle field ``name`` of every case as a lazy ``(case, time, particle)``
    array (:class:`CaseStack`). ``runs``: each case's opened dataset (its complete part),
    ``paths``: its file. A dask array chunked one case by :func:`frames_per_block` frames if
    ``use_dask``, else an xarray lazily indexed array."""
    fields = {i: FileField(paths[i], name, ds[name].shape)
              for i, ds in runs.items() if name in ds}
    stack = CaseStack(fields, n_cases)
    if not use_dask:
        return indexing.LazilyIndexedArray(stack)
    import dask.array as da

    _, n_frames, n_particles = stack.shape
    chunks = (1, frames_per_block(n_particles, n_frames), n_particles)
    return da.from_array(_DaskView(stack), chunks=chunks, asarray=True, lock=False,
                         name=f"sphkit-study-{name}-{uuid.uuid4().hex}",
                         meta=np.empty((0, 0, 0)))


class _DaskView:
    """A backend array as dask indexes it: a plain tuple of slices."""

    def __init__(self, array: CaseStack | FileField) -> None:
        self.array = array
        self.shape = array.shape
        self.dtype = array.dtype
        self.ndim = len(array.shape)

    def __getitem__(self, key: tuple[int | slice, ...]) -> np.ndarray:
        return self.array.read(key)


# -- writing -------------------------------------------------------------------------------
def streamed_names(ds: xr.Dataset) -> list[str]:
    """The variables of a study dataset that :func:`write_streamed` writes: every data
    variable on ``(case, ..., particle)``, lazy, dask-backed or in memory."""
    return [str(v) for v in ds.data_vars
            if "particle" in ds[v].dims and ds[v].dims[:1] == ("case",)]


def _case_blocks(shape: tuple[int, ...], i: int) -> Iterator[tuple[int | slice, ...]]:
    """Basic indexes that cover case ``i`` of an array of ``shape`` = (case, time, ...),
    :func:`frames_per_block` frames at a time."""
    if len(shape) < 2:
        yield (i,)
        return
    rest = int(np.prod(shape[2:])) if len(shape) > 2 else 1
    step = frames_per_block(rest, shape[1])
    for t0 in range(0, shape[1], step):
        yield (i, slice(t0, min(t0 + step, shape[1])))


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
    rest of ``ds``, written by xarray), a block at a time (one case, a few frames; case by
    case, so that a case's file is read while it is kept open), each with the header it has
    in ``template`` (:func:`header_template`); the file's global attributes are set to the
    template's (xarray records coordinates that no variable of the partial write uses in a
    global ``coordinates`` attribute)."""
    import netCDF4

    with netCDF4.Dataset(template) as tmpl, netCDF4.Dataset(path, "a") as nc:
        out = {}
        for name in names:
            src = tmpl.variables[name]
            attrs = {k: src.getncattr(k) for k in src.ncattrs() if k != "_FillValue"}
            fill = src.getncattr("_FillValue") if "_FillValue" in src.ncattrs() else None
            out[name] = nc.createVariable(name, src.dtype, src.dimensions, fill_value=fill)
            out[name].setncatts(attrs)
        for i in range(ds.sizes["case"]):  # case by case: each case file read in turn
            for name in names:
                var = ds[name].variable
                for key in _case_blocks(var.shape, i):
                    out[name][key] = np.asarray(var[key].values, dtype=out[name].dtype)
        for k in set(nc.ncattrs()) - set(tmpl.ncattrs()):
            nc.delncattr(k)
        nc.setncatts({k: tmpl.getncattr(k) for k in tmpl.ncattrs()})


__all__ = ["BLOCK_BYTES", "KEEP_OPEN", "CaseStack", "FileField", "files_kept_open",
           "frames_per_block", "header_template", "lazy_case_stack", "read_field",
           "streamed_names", "write_streamed"]
