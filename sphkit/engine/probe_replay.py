"""Sample config probes after a run, from the frames its netCDF file saved.

:func:`replay` reads the run's resolved config (the ``config`` attribute), rebuilds its
scene's geometry (domain, periodicity: nothing is stepped), and evaluates each probe on every
saved frame through the same :class:`~sphkit.api.probes.Snapshot` a run hands its probes
(particles in id order, float64 as written). So at a frame time the result equals the
in-run sample of the same probe bit for bit; between frames there is nothing to sample (the
run's own probe series interpolates between steps, a replay cannot). The result has the run
file's probe layout: dim ``probe_time``, vector probes over ``<name>_point`` with
``<name>_x`` (and ``<name>_y``) coordinates, units and long_name on every variable.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api.errors import ConfigError
from sphkit.api.particles import KIND_NAMES
from sphkit.api.probes import PROBE_FIELDS, ProbeContext, Snapshot
from sphkit.engine.config import Config, ProbeChoice, read_file, resolve_probes, validate_config
from sphkit.engine.probes import ConfigProbe, make_probes
from sphkit.engine.registry import Registry, get_registry

#: variables every replay needs: positions, density, mass and kind of each particle
BASE_VARIABLES = ("x", "y", "rho", "mass", "kind")


def open_run_file(path: str | Path) -> tuple[xr.Dataset, Config]:
    """The run file (opened lazily) and its resolved config; a clear error for a missing
    file or one that is not an sphkit run."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"run file {str(path)!r} does not exist")
    try:
        ds = xr.open_dataset(path)
    except Exception as exc:  # noqa: BLE001 - any reader failure means "not a run file"
        raise ConfigError(f"{str(path)!r} is not a netCDF file sphkit can read: {exc}") from None
    if "config" not in ds.attrs or "particle" not in ds.dims or "time" not in ds.dims:
        ds.close()
        raise ConfigError(f"{str(path)!r} is not an sphkit run file (it needs the attribute "
                          "'config' and the dims time and particle that sphkit run writes)")
    return ds, validate_config(json.loads(ds.attrs["config"]), source=None)


def probe_tables(kind: str | None = None, settings: dict[str, Any] | None = None,
                 name: str | None = None, file: str | Path | None = None
                 ) -> list[dict[str, Any]]:
    """``[[probes]]`` tables from a probes file (TOML/YAML/JSON with a ``probes`` list, as
    in a simulation config) and/or one probe given by its type and options."""
    tables: list[dict[str, Any]] = []
    if file is not None:
        data = read_file(file)
        if not isinstance(data.get("probes"), list):
            raise ConfigError(f"probes file {str(file)!r} needs [[probes]] tables")
        tables += [dict(t) for t in data["probes"]]
    if kind is not None:
        tables.append({"name": name or kind, "type": kind, **(settings or {})})
    if not tables:
        raise ConfigError("no probe given: pass --probe TYPE (with --set key=value options) "
                          "or --probes FILE")
    return tables


def _context(ds: xr.Dataset, cfg: Config, path: str) -> ProbeContext:
    from sphkit.engine.assembly import build_scene

    missing = [v for v in BASE_VARIABLES if v not in ds.variables]
    if missing:
        raise ConfigError(f"{path!r} lacks {', '.join(missing)}, which every probe reads "
                          "(particle positions, density, mass and kind of each frame)")
    setup = build_scene(cfg)
    fields = tuple(f for f in PROBE_FIELDS if f in ds.variables
                   and ds[f].dims == ("time", "particle"))
    return ProbeContext(domain=setup.domain, periodic=setup.periodic,
                        dx=float(ds.attrs.get("dx", setup.dx)),
                        h=float(ds.attrs.get("h", cfg.kernel.h_over_dx * setup.dx)),
                        kernel=cfg.kernel.cls, fields=fields,
                        source=f"the frames saved in {path!r}")


def frame_snapshot(ds: xr.Dataset, k: int, names: Sequence[str], kind: np.ndarray,
                   mass: np.ndarray) -> Snapshot:
    """Frame ``k`` of a run file as the snapshot a probe reads (rows in particle id order)."""
    frame = ds.isel(time=k)
    pos = np.column_stack([frame["x"].values, frame["y"].values]).astype(np.float64)
    return Snapshot(t=float(frame["time"].values), pos=pos, kind=kind, mass=mass,
                    rho=np.asarray(frame["rho"].values, dtype=np.float64),
                    fields={n: np.asarray(frame[n].values, dtype=np.float64) for n in names})


def replay(path: str | Path, tables: list[dict[str, Any]],
           registry: Registry | None = None) -> xr.Dataset:
    """Evaluate the probes of ``tables`` (``[[probes]]`` tables) on every frame of the run
    file ``path``; a Dataset in the run file's probe layout. Everything is checked (probe
    options, points inside the scene's domain, fields the file holds) before any frame is
    read."""
    reg = registry or get_registry()
    choices = resolve_probes(reg, tables)
    ds, cfg = open_run_file(path)
    try:
        ctx = _context(ds, cfg, str(path))
        probes = make_probes(choices, ctx)
        codes = {n: i for i, n in enumerate(KIND_NAMES)}
        kind = np.array([codes[str(s)] for s in ds["kind"].values], dtype=np.int8)
        mass = np.asarray(ds["mass"].values, dtype=np.float64)
        names = sorted({n for pr in probes for n in pr.plugin.reads()})
        times = np.asarray(ds["time"].values, dtype=float)
        values: list[list[Any]] = [[] for _ in probes]
        for k in range(len(times)):
            snap = frame_snapshot(ds, k, names, kind, mass)
            for i, pr in enumerate(probes):
                values[i].append(np.asarray(pr.sample(snap), dtype=float))
    finally:
        ds.close()
    return _dataset(probes, choices, times, values, path, cfg)


def _dataset(probes: list[ConfigProbe], choices: Sequence[ProbeChoice], times: np.ndarray,
             values: list[list[Any]], path: str | Path, cfg: Config) -> xr.Dataset:
    out = xr.Dataset(coords={"probe_time": ("probe_time", times,
                                            {"units": "s", "long_name": "time of probe samples"})})
    for pr, vals in zip(probes, values, strict=True):
        dims: tuple[str, ...] = ("probe_time",)
        if pr.points is not None:
            dim = f"{pr.name}_point"
            dims = ("probe_time", dim)
            pts = np.asarray(pr.points, dtype=float)
            axes = [("x", pts)] if pts.ndim == 1 else [("x", pts[:, 0]), ("y", pts[:, 1])]
            for label, coord in axes:
                out.coords[f"{pr.name}_{label}"] = (dim, coord, {"units": pr.point_units})
        out[pr.name] = (dims, np.stack(vals), {"units": pr.units, "long_name": pr.long_name})
    out.attrs.update(source=str(path), title=f"probes sampled after the run {Path(path).name} "
                     "from its saved frames", config=cfg.to_json(),
                     probes=json.dumps([c.dump() for c in choices]))
    return out


def to_csv(ds: xr.Dataset) -> str:
    """A replay Dataset as CSV text: a row per probe time, a column per probe value
    (``name`` for a scalar, ``name[k]`` for point k of a vector probe)."""
    names = [v for v in ds.data_vars]
    head = ["time"]
    cols = [ds["probe_time"].values.reshape(-1, 1)]
    for n in names:
        arr = ds[n].values.reshape(ds.sizes["probe_time"], -1)
        cols.append(arr)
        head += [n] if ds[n].ndim == 1 else [f"{n}[{k}]" for k in range(arr.shape[1])]
    table = np.hstack(cols)
    lines = [",".join(head)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in table]
    return "\n".join(lines) + "\n"
