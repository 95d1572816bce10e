"""Continuing a run from a frame of its file (``sphkit run --continue RUN.nc``).

What it does (docs/continue.md): the run file holds every frame, the resolved config and,
at every frame, the restart state (:mod:`sphkit.engine.restart_state`). A continuation
rebuilds the simulation from the file's config (the scene, the plugins, their start-up
work and the first health measurement exactly as the run did them at t = 0), puts the
state of the chosen frame back, and steps on to ``run.end_time``.

It writes a new file: frames 0..k, their probe samples, step records and restart states are
copied from the source, the continuation appends after them, so the new file is the whole
run and the source is never written. Writing over the source needs ``overwrite``; the
continuation is then written beside it (``<source>.continuing``) and moved over it only
once it has ended (completed, interrupted or unstable, with its file closed).

Everything is checked before anything runs (:class:`ContinuationError`): a path that is not
an sphkit run file, a file without restart state, a frame time that is not a complete frame
of the file, a run another live process still writes, and any override other than the keys
of :data:`SAFE_KEYS`.
"""

from __future__ import annotations

import json
import math
import os
import time as _time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sphkit.api.errors import ContinuationError, OutputError
from sphkit.engine import restart_state
from sphkit.engine.output import (
    COMPLETE,
    FRAME_VARS,
    RunWriter,
    _read_superblock,
    _size_chunk_cache,
)
from sphkit.engine.output_policy import OutputLock, check_output, sphkit_kind

if TYPE_CHECKING:  # pragma: no cover
    import netCDF4

    from sphkit.api.state import Simulation
    from sphkit.engine.config import Config
    from sphkit.engine.health import HealthMonitor, Variable
    from sphkit.engine.registry import Registry

#: config keys a continuation may change (a key or a table of keys): they decide where the
#: run stops, which frames it writes, how it reports and judges, never a step it takes.
#: A changed run.output_interval changes the frame times, and with them the steps cut
#: short to land on them: from the first new frame time on, the run is not the run that
#: would have continued with the old interval (it is a valid run of the new one).
SAFE_KEYS = ("run.end_time", "run.output_interval", "run.max_steps", "run.max_speed",
             "run.output", "run.overwrite", "run.progress", "run.restart", "run.health",
             "run.limits")

#: global attributes the end of a run sets (dropped from the copy: the continuation sets
#: its own)
_CLOSING_ATTRS = ("wall_time", "steps", "mean_dt", "neighbor_builds",
                  "particle_steps_per_second", "health_notes", "health_settings")


def _flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted keys of a config dict (lists of named tables by name, as ``--set`` names
    them: ``materials.water.density``)."""
    out: dict[str, Any] = {}
    if isinstance(node, dict):
        for k, v in node.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        if not node and prefix:
            out[prefix[:-1]] = {}
        return out
    if isinstance(node, list) and node and all(isinstance(x, dict) for x in node):
        for i, x in enumerate(node):
            label = x.get("name", i) if isinstance(x, dict) else i
            out.update(_flatten(x, f"{prefix}{label}."))
        return out
    out[prefix[:-1]] = node
    return out


def _safe(key: str) -> bool:
    return any(key == s or key.startswith(s + ".") for s in SAFE_KEYS)


def config_changes(old: dict[str, Any], new: dict[str, Any]) -> list[tuple[str, Any, Any]]:
    """(key, value in the file, value now) for every key whose value differs."""
    a, b = _flatten(old), _flatten(new)
    missing = object()
    return [(k, a.get(k, missing), b.get(k, missing)) for k in sorted(set(a) | set(b))
            if a.get(k, missing) != b.get(k, missing)]


@dataclass
class Continuation:
    """A checked continuation: the source file, the frame it continues from (index on
    ``time`` and time in s), the continuation's config, where it writes (``output``) and,
    when it replaces the source, the temporary file it writes first (``staging``)."""

    source: Path
    frame: int
    time: float
    config: Config
    output: Path
    staging: Path | None
    state: restart_state.State
    findings: str
    counts: dict[str, int]

    @property
    def write_path(self) -> Path:
        """The file the continuation writes while it runs."""
        return self.staging or self.output


def default_continue_output(source: str | Path) -> Path:
    """``<source stem>_continued.nc`` beside the source."""
    p = Path(source)
    return p.with_name(p.stem + "_continued.nc")


def _fail(source: Path, text: str) -> ContinuationError:
    return ContinuationError(f"cannot continue {str(source)!r}: {text}")


def plan_continuation(source: str | Path, *, overrides: list[str] | dict | None = None,
                      from_time: float | None = None, output: str | Path | None = None,
                      overwrite: bool = False, registry: Registry | None = None
                      ) -> Continuation:
    """Check a continuation of the run file ``source`` and read the state it starts from
    (nothing is written). ``overrides`` as for ``sphkit run --set`` (only the keys of
    :data:`SAFE_KEYS`); ``from_time`` (s) a frame time of the file (default: its last frame
    with a complete restart state); ``output`` the new file (default
    :func:`default_continue_output`); ``overwrite`` allows ``output`` to be an existing run
    file, the source included. Raises :class:`ContinuationError` (or OutputError for the
    output path) naming what is wrong."""
    from sphkit.engine.config import parse_overrides, validate_config

    src = Path(source)
    if not src.is_file():
        raise _fail(src, "no such file")
    kind = sphkit_kind(src)
    if kind != "run":
        what = f"an sphkit {kind} file" if kind else "not a netCDF file written by sphkit"
        raise _fail(src, f"it is {what}; give a run file written by sphkit run")
    try:
        OutputLock(src).check()
    except OutputError as exc:
        raise _fail(src, f"a live run still writes it ({exc})") from None
    import netCDF4  # only where a run file is read or written

    with netCDF4.Dataset(src, "r") as nc:
        states = restart_state.states_complete(nc)
        if states is None:
            raise _fail(src, "the file holds no restart state (it was written with "
                        "run.restart = 'off' or by an sphkit without continuation); run it "
                        "again with run.restart = 'frames' to be able to continue it")
        fmt = getattr(nc.groups[restart_state.GROUP], "restart_format", None)
        if fmt != restart_state.FORMAT:
            raise _fail(src, f"its restart state is of format {fmt}, this sphkit reads "
                        f"format {restart_state.FORMAT}")
        frames = int(getattr(nc, "frames_complete", len(nc.dimensions["time"])))
        usable = min(frames, states)
        tvar = nc["time"]
        tvar.set_auto_mask(False)
        times = np.array(tvar[:usable], dtype=float)
        old_raw = json.loads(nc.config)
        if usable == 0:
            raise _fail(src, "it has no complete frame with its restart state")
        end_old = float(old_raw["run"]["end_time"])
        if from_time is None:
            k = usable - 1
        else:
            if not math.isfinite(from_time):
                raise _fail(src, f"--from-time = {from_time}: allowed: a frame time of the file")
            hits = np.flatnonzero(np.abs(times - from_time) <= 1e-9 * max(end_old, 1e-300))
            if not len(hits):
                near = times[np.argsort(np.abs(times - from_time))[:3]]
                raise _fail(src, f"--from-time = {from_time:g} s is not the time of a complete "
                            f"frame with restart state; the file has {usable} from t = "
                            f"{times[0]:g} to {times[-1]:g} s (nearest: "
                            f"{', '.join(f'{t:.9g}' for t in sorted(near))} s)")
            k = int(hits[0])
        t_k = float(times[k])
        state, findings = restart_state.read_state(nc, k)
        counts = _record_counts(nc, k, t_k)
        file_threads = getattr(nc.groups[restart_state.GROUP], "numba_threads", None)
    items = parse_overrides(overrides) if isinstance(overrides, list) else dict(overrides or {})
    old_cfg = validate_config(old_raw, registry=registry)
    cfg = old_cfg.with_overrides(items, registry=registry) if items else old_cfg
    for key, was, now in config_changes(old_cfg.to_dict(), cfg.to_dict()):
        if not _safe(key):
            raise _fail(src, f"{key} = {now!r} differs from the run's {key} = {was!r}: a "
                        "continuation steps the run of the file's config; only "
                        f"{', '.join(SAFE_KEYS)} may change (start a new run to change "
                        "anything else)")
    end = float(cfg.run.end_time)
    if end <= t_k * (1.0 + 1e-12):
        raise _fail(src, f"run.end_time = {end:g} s is not after the frame it continues from "
                    f"(t = {t_k:g} s); give a later end time, e.g. --set run.end_time="
                    f"{2 * max(t_k, end):g}")
    _check_threads(file_threads)
    out = Path(output) if output is not None else default_continue_output(src)
    staging = None
    if out.exists() and out.resolve() == src.resolve():
        if not overwrite:
            raise OutputError(f"output {str(out)!r} is the run file it continues: the "
                              "continuation would replace its frames after "
                              f"t = {t_k:g} s; pass --overwrite to replace it, or give another "
                              "path with -o")
        staging = out.with_name(out.name + ".continuing")
        check_output(staging, kind="run", overwrite=True)
    else:
        check_output(out, kind="run", overwrite=overwrite, protect=(src,))
    return Continuation(src, k, t_k, cfg, out, staging, state, findings, counts)


def _check_threads(file_threads: Any) -> None:
    """Warn when numba runs with another thread count than the run did: the continued
    frames then need not equal the uninterrupted run's to the bit."""
    if file_threads is None:
        return
    import numba

    now = int(numba.get_num_threads())
    if int(file_threads) != now:
        warnings.warn(f"the run used {int(file_threads)} numba threads and this continuation "
                      f"{now}: its frames equal the uninterrupted run's to rounding, not to "
                      "the bit (set NUMBA_NUM_THREADS to match)", RuntimeWarning, stacklevel=3)


def _record_counts(nc: netCDF4.Dataset, k: int, t_k: float) -> dict[str, int]:
    """Records of each unlimited dimension that belong to frames 0..k: ``time`` k + 1,
    ``probe_time`` and ``step`` those at t <= t_k among their complete records."""
    out = {"time": k + 1}
    for dim, var in (("probe_time", "probe_time"), ("step", "step_time")):
        if dim not in nc.dimensions:
            continue
        n = int(getattr(nc, COMPLETE[dim], len(nc.dimensions[dim])))
        v = nc[var]
        v.set_auto_mask(False)
        t = np.array(v[:n], dtype=float)
        out[dim] = int(np.count_nonzero(t <= t_k))
    return out


# -- copying frames 0..k -------------------------------------------------------------------
def _copy_var(src: netCDF4.Variable, dst_group: netCDF4.Group,
              sizes: dict[str, int]) -> None:
    fill = src.getncattr("_FillValue") if "_FillValue" in src.ncattrs() else None
    filters = src.filters() or {}
    kw: dict[str, Any] = {}
    if filters.get("zlib"):
        kw.update(zlib=True, complevel=filters.get("complevel", 4))
    kw["shuffle"] = bool(filters.get("shuffle", False))
    kw["fletcher32"] = bool(filters.get("fletcher32", False))
    chunks = src.chunking()
    if isinstance(chunks, list):
        kw["chunksizes"] = chunks
    var = dst_group.createVariable(src.name, src.datatype, src.dimensions, fill_value=fill,
                                   **kw)
    var.setncatts({a: src.getncattr(a) for a in src.ncattrs() if a != "_FillValue"})
    src.set_auto_mask(False)
    index = tuple(slice(0, sizes[d]) if d in sizes else slice(None) for d in src.dimensions)
    if any(s.stop == 0 for s in index if isinstance(s, slice) and s.stop is not None):
        return
    if src.dimensions:
        var[index] = src[index]
    else:
        var[...] = src[...]


def _copy_group(src: netCDF4.Group, dst: netCDF4.Group, sizes: dict[str, int]) -> None:
    """Dimensions, variables (cut to ``sizes`` along the dims it names) and subgroups."""
    for name, dim in src.dimensions.items():
        dst.createDimension(name, None if dim.isunlimited() else len(dim))
    for var in src.variables.values():
        _copy_var(var, dst, sizes)
    for name, g in src.groups.items():
        sub = dst.createGroup(name)
        sub.setncatts({a: g.getncattr(a) for a in g.ncattrs()})
        _copy_group(g, sub, {})


def copy_frames(plan: Continuation) -> None:
    """Write ``plan.write_path``: the source's frames 0..k with their probe samples, step
    records, health values and restart states, its attributes (the continuation's config,
    status 'running', the counters of what was copied, ``continued_from``)."""
    k = plan.frame
    dst_path = plan.write_path
    import netCDF4  # only where a run file is read or written

    with netCDF4.Dataset(plan.source, "r") as src, \
            netCDF4.Dataset(dst_path, "w", format="NETCDF4") as dst:
        for name, dim in src.dimensions.items():
            dst.createDimension(name, None if dim.isunlimited() else len(dim))
        for var in src.variables.values():
            _copy_var(var, dst, plan.counts)
        for name, g in src.groups.items():
            sub = dst.createGroup(name)
            sub.setncatts({a: g.getncattr(a) for a in g.ncattrs()})
            if name == restart_state.GROUP:
                for i in range(k + 1):
                    var = g[restart_state.frame_name(i)]
                    var.set_auto_mask(False)
                    sub.createDimension(var.name, var.size)
                    sub.createVariable(var.name, "u1", (var.name,), contiguous=True)[:] = var[:]
                sub.states_complete = k + 1
            else:
                _copy_group(g, sub, {})
        attrs = {a: src.getncattr(a) for a in src.ncattrs() if a not in _CLOSING_ATTRS}
        attrs.update(config=plan.config.to_json(), status="running",
                     continued_from=f"{plan.source.resolve()} at frame {k} (t = {plan.time!r} s)",
                     continued_from_time=plan.time)
        for dim, attr in COMPLETE.items():
            if dim in plan.counts:
                attrs[attr] = plan.counts[dim]
        dst.setncatts(attrs)


class AppendingRunWriter(RunWriter):
    """A :class:`RunWriter` that appends to a run file :func:`copy_frames` made (it does
    not create the file): its counters, variables and names are read from the file."""

    def __init__(self, path: str | Path, sim: Simulation) -> None:
        self.path = Path(path)
        self.sim = sim
        self._t0 = _time.perf_counter()
        self._failed = False
        import netCDF4  # only where a run file is read or written

        try:
            ds = netCDF4.Dataset(self.path, "a")
        except OSError as exc:
            raise OutputError(f"cannot open {str(self.path)!r} to continue it: {exc}") from None
        self.ds = ds
        self._fd = os.open(self.path, os.O_RDONLY)
        self.frames = int(ds.frames_complete)
        tvar = ds["time"]
        tvar.set_auto_mask(False)
        self.last_frame_time = float(tvar[self.frames - 1]) if self.frames else None
        self._counted = {attr: int(getattr(ds, attr)) for attr in COMPLETE.values()
                         if hasattr(ds, attr)}
        ps = sim.particles
        self.frame_vars = [k for k, (field, _, _, _) in FRAME_VARS.items() if ps.has(field)]
        missing = [k for k in self.frame_vars if k not in ds.variables]
        if missing:
            raise OutputError(f"{str(self.path)!r} lacks the frame variables {missing}")
        self.probes = sim.setup.probes
        on_time = [v for v in ds.variables.values() if v.dimensions == ("time",)
                   and v.name != "time"]
        diag = sorted(v.name for v in on_time
                      if str(getattr(v, "long_name", "")).startswith("scheme diagnostic "))
        self.diag_names = diag or None
        self.health_vars = [v.name for v in on_time if v.name not in diag]
        self.step_names = None
        if "step" in ds.dimensions:
            self.step_names = sorted(v.name[5:] for v in ds.variables.values()
                                     if v.dimensions == ("step",) and v.name != "step_time")
        self._health_meta = {}
        self._health_buffer = []
        self._health_written = _time.perf_counter()
        self._steps = []
        for var in ds.variables.values():
            _size_chunk_cache(var)
        self._frame_bytes = 8 * len(ps) * len(self.frame_vars) + 4096
        self._superblock = _read_superblock(self._fd)

    def define_health(self, variables: list[Variable]) -> None:
        """Only the health variables the copied file lacks are created."""
        self._health_meta = {v.name: v for v in variables}
        for v in variables:
            if v.name not in self.ds.variables:
                self._define_health(v)


class Resume:
    """What the time loop needs to continue ``plan``: the writer of the new file and the
    restoration of the state after the start-up work."""

    def __init__(self, plan: Continuation) -> None:
        self.plan = plan

    def writer(self, sim: Simulation) -> AppendingRunWriter:
        """Copy frames 0..k to the new file and open it for appending."""
        copy_frames(self.plan)
        return AppendingRunWriter(self.plan.write_path, sim)

    def restore(self, sim: Simulation, health: HealthMonitor, probes: Any
                ) -> tuple[int, float]:
        """Put the frame's state back (after ``initialise`` and the first health
        measurement); returns the index of the next frame time and the sum of the steps
        so far (s)."""
        state = self.plan.state
        restart_state.restore(sim, state)
        restart_state.restore_health(health, state, self.plan.findings)
        run = state["run"]
        probes.k = int(run["probe_k"])
        probes._cache = None
        # the loop's own rule after a frame (so a changed run.output_interval applies too)
        n_frame = int(np.floor(sim.t / sim.config.run.output_interval + 1e-6)) + 1
        return n_frame, float(run["dt_sum"])

    def finish(self) -> None:
        """Move the staged continuation over the source (when it replaces it)."""
        if self.plan.staging is not None:
            os.replace(self.plan.staging, self.plan.output)


__all__ = ["SAFE_KEYS", "AppendingRunWriter", "Continuation", "Resume", "config_changes",
           "copy_frames", "default_continue_output", "plan_continuation"]
