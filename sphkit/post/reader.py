"""Lazy, frame-by-frame access to a run's netCDF file (as :mod:`sphkit.engine.output` writes
it): the file is checked to be an sphkit run, then read one frame at a time.

:func:`sphkit.engine.runner.open_run` loads the whole file into memory; post-processing of a
long run must not, so this module opens it lazily and selects frames with ``isel``.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import xarray as xr

from sphkit.api.errors import ConfigError, did_you_mean
from sphkit.api.particles import KIND_NAMES
from sphkit.engine.output import complete_part

#: global attributes every run file of sphkit.engine.output carries
RUN_ATTRS = ("config", "sphkit_version", "status")
#: the derived colour field: |velocity| = sqrt(u^2 + v^2), m s-1
SPEED = "speed"


class NotARunError(ConfigError):
    """The file is not a run file written by sphkit (missing attributes, dims or variables)."""


def open_run_lazy(path: str | Path) -> xr.Dataset:
    """Open a run file lazily (no particle field is read) after checking that sphkit wrote
    it: global attributes ``config``, ``sphkit_version`` and ``status``, dims ``time`` and
    ``particle``, variables ``x`` and ``y``.  Only complete frames are shown: those the
    writer's counters mark complete (:func:`sphkit.engine.output.complete_part`, as
    :func:`sphkit.engine.runner.open_run` reads them), and in a file without counters a
    last frame whose positions were never written is left out.

    Raises :class:`NotARunError` naming what is missing."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"run file {str(p)!r} does not exist")
    try:
        with _small_chunk_cache():
            ds = xr.open_dataset(p, engine="netcdf4")
    except (OSError, ValueError) as exc:
        raise NotARunError(f"{str(p)!r} is not a netCDF run file written by sphkit run "
                           f"(it does not open as netCDF4: {exc})") from None
    missing = [f"attribute {a!r}" for a in RUN_ATTRS if a not in ds.attrs]
    missing += [f"dimension {d!r}" for d in ("time", "particle") if d not in ds.dims]
    missing += [f"variable {v!r}" for v in ("x", "y", "kind") if v not in ds.variables]
    if missing:
        ds.close()
        raise NotARunError(f"{str(p)!r} is not a run file written by sphkit run: it has no "
                           + ", no ".join(missing)
                           + " (sphkit export and sphkit plot read the netCDF of sphkit run)")
    # the writer's complete-frame counters first (the rule open_run applies), then, for a
    # file without them, a last frame whose positions were never written
    trimmed = complete_part(ds)
    n = trimmed.sizes["time"]
    if n and _unwritten(trimmed["x"].isel(time=n - 1).values):
        trimmed = trimmed.isel(time=slice(0, n - 1))
    if trimmed is not ds:
        trimmed.set_close(ds.close)
    return trimmed


#: HDF5 chunk cache per variable (bytes) while a run is read frame by frame
CHUNK_CACHE_BYTES = 1 << 20


@contextmanager
def _small_chunk_cache() -> Iterator[None]:
    """Open files with a 1 MiB chunk cache per variable: netCDF-C's default (64 MiB per
    variable) keeps every frame read, so reading all frames of a 50k-particle run once grew
    the process by 2.8 MB a frame (7 fields x 400 kB chunks) up to 7 x 64 MiB. The setting
    is taken when a file's variables are opened; the previous default is restored."""
    import netCDF4

    old = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(CHUNK_CACHE_BYTES, old[1], old[2])
    try:
        yield
    finally:
        netCDF4.set_chunk_cache(*old)


def _unwritten(x: np.ndarray) -> bool:
    """True if no position of a frame was written (NaN, or netCDF's default fill 9.97e36)."""
    x = np.asarray(x, dtype=float)
    return bool(x.size) and bool(np.all(~np.isfinite(x) | (np.abs(x) > 1e30)))


def particle_fields(ds: xr.Dataset) -> list[str]:
    """Numeric per-particle variables of a run: on (time, particle) or on particle alone
    (e.g. ``mass``), in file order; positions ``x`` and ``y`` included."""
    out = []
    for name, var in ds.data_vars.items():
        if var.dims in (("time", "particle"), ("particle",)) and var.dtype.kind in "fiu":
            out.append(str(name))
    return out


#: other names a user may give a field (besides its variable name and its long_name)
ALIASES = {"pressure": "p", "density": "rho", "viscosity": "mu", "velocity": SPEED,
           "velocity_magnitude": SPEED, "velocity magnitude": SPEED}


def check_fields(ds: xr.Dataset, fields: Sequence[str], option: str,
                 derived: Sequence[str] = ()) -> list[str]:
    """The variable names of ``fields``: each a particle field of ``ds`` (or one of
    ``derived``) given by its variable name (``p``), its long_name (``pressure``) or an alias
    of :data:`ALIASES`; anything else is a :class:`ConfigError` naming ``option``, the
    unknown name and the valid ones."""
    valid = [*derived, *particle_fields(ds)]
    names = {v: v for v in valid}
    for v in valid:
        if v in ds.variables and "long_name" in ds[v].attrs:
            names.setdefault(str(ds[v].attrs["long_name"]).lower(), v)
    names.update({a: v for a, v in ALIASES.items() if v in valid})
    out = []
    for f in fields:
        key = f if f in names else str(f).lower()
        if key not in names:
            raise ConfigError(f"{option} {f!r}: not a particle field of this run; valid "
                              f"fields: {', '.join(valid)}.{did_you_mean(f, list(names))}")
        out.append(names[key])
    return out


def frame_indices(ds: xr.Dataset, times: Sequence[float] | None, option: str = "--times"
                  ) -> list[int]:
    """Frame index nearest to each of ``times`` (s), in the order given; all frames when
    ``times`` is None; a frame asked for twice is listed once.  A time more than half a
    frame interval outside the run's frames is a :class:`ConfigError` naming the range."""
    t = np.asarray(ds["time"].values, dtype=float)
    if t.size == 0:
        raise ConfigError("the run file holds no complete frame")
    if times is None:
        return list(range(t.size))
    half = 0.5 * float(np.min(np.diff(t))) if t.size > 1 else 0.0
    out = []
    for want in times:
        if not np.isfinite(want) or want < t[0] - half or want > t[-1] + half:
            raise ConfigError(f"{option} {want:g}: outside the run's frames, which span "
                              f"t = {t[0]:g} to {t[-1]:g} s ({t.size} frames)")
        out.append(int(np.argmin(np.abs(t - want))))
    return list(dict.fromkeys(out))


def default_frames(ds: xr.Dataset) -> list[int]:
    """First, middle and last frame (fewer when the run has fewer frames)."""
    n = ds.sizes["time"]
    return sorted({0, (n - 1) // 2, n - 1}) if n else []


def read_frame(ds: xr.Dataset, k: int, fields: Sequence[str]) -> dict[str, np.ndarray]:
    """The arrays of frame ``k`` (one value per particle, float64): each of ``fields``
    (``speed`` is derived from ``u`` and ``v``); variables on ``particle`` alone are
    returned as they are."""
    out: dict[str, np.ndarray] = {}
    for f in fields:
        if f == SPEED:
            u = ds["u"].isel(time=k).values
            v = ds["v"].isel(time=k).values
            out[f] = np.hypot(u, v)
            continue
        var = ds[f]
        out[f] = np.asarray(var.isel(time=k).values if "time" in var.dims else var.values,
                            dtype=float)
    return out


def iter_frames(ds: xr.Dataset, frames: Sequence[int], fields: Sequence[str]
                ) -> Iterator[tuple[int, float, dict[str, np.ndarray]]]:
    """Yield ``(k, time in s, arrays of read_frame)`` for each frame index, one at a time."""
    for k in frames:
        yield k, float(ds["time"].values[k]), read_frame(ds, k, fields)


def kind_codes(ds: xr.Dataset) -> np.ndarray:
    """Particle kind as integers: the index in :data:`sphkit.api.particles.KIND_NAMES`
    (0 fluid, 1 wall, 2 body)."""
    names = np.asarray(ds["kind"].values).astype(str)
    codes = np.full(names.shape, -1, dtype=np.int32)
    for i, k in enumerate(KIND_NAMES):
        codes[names == k] = i
    return codes


def material_codes(ds: xr.Dataset) -> tuple[np.ndarray, list[str]]:
    """Particle material as integers and the names they index (order of first appearance
    in particle id order)."""
    if "material" not in ds.variables:
        return np.zeros(ds.sizes["particle"], dtype=np.int32), []
    names = np.asarray(ds["material"].values).astype(str)
    uniq, first, inverse = np.unique(names, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[inverse].astype(np.int32), [str(u) for u in uniq[order]]


def check_dpi(dpi: float) -> float:
    """``dpi`` (dots per inch of images) if it is a positive number; else a ConfigError."""
    if not (isinstance(dpi, int | float) and np.isfinite(dpi) and dpi > 0):
        raise ConfigError(f"--dpi {dpi!r}: must be a positive number of dots per inch")
    return float(dpi)


def field_units(ds: xr.Dataset, field: str) -> str:
    """The CF units of a field (``m s-1`` for ``speed``; empty when the file has none)."""
    if field == SPEED:
        return str(ds["u"].attrs.get("units", "m s-1"))
    return str(ds[field].attrs.get("units", ""))


def field_label(ds: xr.Dataset, field: str) -> str:
    """A readable name of a field: its long_name, else the variable name."""
    if field == SPEED:
        return "velocity magnitude"
    return str(ds[field].attrs.get("long_name", field))
