"""The run's netCDF4 file, written frame by frame and flushed, so a crash loses at most the
frame in flight; the file opens straight into xarray.

Layout: dims ``time`` (frames) and ``particle``; coords ``time`` (s), ``particle`` (id),
``kind`` and ``material`` (names); per-frame data vars ``x``, ``y``, ``u``, ``v``, ``p``,
``rho`` (and ``mu``, ``shear_rate`` where the scene has them) and scheme diagnostics on
``time``; health-check values on ``time`` (``health_*``, ``energy_*``, see
:mod:`sphkit.engine.health`); probe series on their own dim ``probe_time`` (vector probes
add a point dim named ``<probe>_point``). Attributes: CF units, the resolved config as JSON,
versions, status.

Complete frames: ``frames_complete`` (and ``probe_samples_complete``, ``steps_complete``)
count what was written and synced to disk; each is raised only after the data it counts are
synced, so a frame cut short by a kill, a full disk or a file-size limit is never counted,
and :func:`complete_part` (used by ``open_run`` and the study merge) presents only complete
frames. Before each frame the writer checks there is room for it (the file-size limit of
the process and the free space of the disk) and stops with OutputWriteError if not.

Encoding: the per-particle fields are chunked a frame per chunk and compressed with zlib
(deflate, level ``run.output_compression``, default 1) after the shuffle filter, as
``run.output_precision`` (float64, or float32); time, mass, probes and diagnostics are
float64. Metadata follow CF 1.11 (:data:`TIME_UNITS`, :data:`FEATURE_TYPE`): UDUNITS units
on every numeric variable ("1" for a dimensionless one).

Memory: each variable's HDF5 chunk cache is sized to one chunk (a frame of a per-particle
field), so the resident memory of a long run stays flat instead of growing with netCDF's
default per-variable cache.
"""

from __future__ import annotations

import json
import os
import time as _time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphkit.api.errors import OutputWriteError
from sphkit.engine.health import Variable

if TYPE_CHECKING:  # pragma: no cover
    import netCDF4
    import xarray as xr

    from sphkit.api.state import Simulation

FRAME_VARS = {
    "x": ("pos", 0, "m", "x position"),
    "y": ("pos", 1, "m", "y position"),
    "u": ("vel", 0, "m s-1", "x velocity"),
    "v": ("vel", 1, "m s-1", "y velocity"),
    "p": ("p", None, "Pa", "pressure"),
    "rho": ("rho", None, "kg m-3", "density"),
    "mu": ("mu", None, "Pa s", "apparent dynamic viscosity"),
    "shear_rate": ("shear_rate", None, "s-1", "shear rate sqrt(2 D:D)"),
}


#: CF version of the metadata, and the discrete-sampling-geometry type of a run: each
#: particle is a trajectory (cf_role trajectory_id on ``particle``) sampled at the frames
CONVENTIONS = "CF-1.11"
FEATURE_TYPE = "trajectory"

#: units of every time variable (``time``, ``probe_time``, ``step_time``): seconds of
#: simulated time from t = 0 at the start of the run. Not a CF calendar time: CF 1.11
#: section 4.4 gives a time coordinate (standard_name "time" or axis "T") units "<unit>
#: since <datetime>" in a calendar, and a simulation has no date; calendar "none" makes
#: xarray refuse to open the file and a nominal date turns the seconds into dates of year
#: 1 (docs/output.md). So the time variables are plain coordinates in "s" (valid UDUNITS)
#: without standard_name or axis, and the run's wall-clock start is the global attribute
#: ``time_coverage_start``.
TIME_UNITS = "s"

#: zlib levels accepted by ``run.output_compression`` (0: no compression)
COMPRESSION_LEVELS = range(10)


def time_attrs(var: netCDF4.Variable, long_name: str) -> None:
    """Attributes of a simulated-time variable (:data:`TIME_UNITS`: s from t = 0)."""
    var.units, var.long_name = TIME_UNITS, long_name
    var.comment = ("simulated time, s from t = 0 at the start of the run (not a calendar "
                   "time; the run's wall-clock start is the global time_coverage_start)")


def particle_encoding(precision: str, level: int) -> dict:
    """netCDF4 ``createVariable`` arguments of a per-particle field: its type (``precision``
    "float64" or "float32") and zlib ``level`` 0-9 with the shuffle filter (0: none)."""
    dtype = {"float64": "f8", "float32": "f4"}[precision]
    if level not in COMPRESSION_LEVELS:
        raise ValueError(f"zlib level {level!r}: must be an integer 0-9")
    if level == 0:
        return {"datatype": dtype}
    return {"datatype": dtype, "compression": "zlib", "complevel": int(level), "shuffle": True}


def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def plugin_versions(sim: Simulation) -> dict[str, str]:
    """Version of the distribution of each plugin the run used."""
    from sphkit.engine.registry import get_registry

    used = {("scene", sim.config.scene.name), ("scheme", sim.config.scheme.name),
            ("kernel", sim.config.kernel.name), ("boundary", sim.config.boundary.name)}
    used |= {("rheology", m.rheology.name) for m in sim.config.materials}
    out = {}
    for e in get_registry().entries():
        if (e.kind, e.name) in used:
            out[f"{e.kind}:{e.name}"] = f"{e.source.distribution} {e.source.version}"
    return out


#: health values are buffered and written at most this often (wall seconds), and at close:
#: a killed run loses at most this much of them, never a frame
HEALTH_FLUSH_SECONDS = 1.0

#: the counters of complete records per dimension (global attributes)
COMPLETE = {"time": "frames_complete", "probe_time": "probe_samples_complete",
            "step": "steps_complete"}

#: bytes kept free beyond twice the next frame's size (HDF5 metadata, the closing attributes)
ROOM_MARGIN = 1 << 18


def complete_part(ds: xr.Dataset) -> xr.Dataset:
    """The part of a run dataset that was completely written: each dimension of
    :data:`COMPLETE` cut to its counter (a file without counters, from an older sphkit, is
    returned whole)."""
    cut = {}
    for dim, attr in COMPLETE.items():
        if attr in ds.attrs and dim in ds.dims and ds.sizes[dim] > int(ds.attrs[attr]):
            cut[dim] = slice(0, int(ds.attrs[attr]))
    return ds.isel(cut) if cut else ds


def _size_chunk_cache(var: netCDF4.Variable) -> None:
    """Size ``var``'s chunk cache to one of its chunks (at least 64 KiB)."""
    chunks = var.chunking()
    if not isinstance(chunks, list):
        return
    size = int(np.prod(chunks)) * var.dtype.itemsize if var.dtype != str else 1 << 16
    var.set_var_chunk_cache(size=max(size, 1 << 16), nelems=7, preemption=1.0)


#: bytes of an HDF5 superblock of version 2 or 3 (the versions netCDF4 writes), with checksum
_SUPERBLOCK = 48


def _read_superblock(fd: int) -> bytes:
    """The HDF5 superblock of the file open as ``fd`` (b"" if not of version 2 or 3)."""
    head = os.pread(fd, _SUPERBLOCK, 0)
    return head if len(head) == _SUPERBLOCK and head[8] in (2, 3) else b""


def _restore_superblock(path: Path, block: bytes) -> None:
    """Write back the superblock of the last complete frame (it holds the end-of-file
    address; a write cut short by a full disk or a size limit leaves one that points past
    the end of the file, and HDF5 then refuses to open it). The superblock is rewritten in
    place, so this needs no room on the disk."""
    if not block:
        return
    try:
        fd = os.open(path, os.O_WRONLY)
    except OSError:
        return
    try:
        os.pwrite(fd, block, 0)
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def room_left(path: Path) -> tuple[float, str]:
    """Bytes that may still be written to ``path`` and what bounds them: the process's
    file-size limit (RLIMIT_FSIZE) or the free space of its file system."""
    room, why = float("inf"), ""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if soft != resource.RLIM_INFINITY:
            room, why = soft - path.stat().st_size, f"the file-size limit ({soft} bytes)"
    except (ImportError, OSError):
        pass
    try:
        st = os.statvfs(path.parent)
        free = st.f_bavail * st.f_frsize
        if free < room:
            room, why = free, f"the free space of the disk ({free} bytes)"
    except (AttributeError, OSError):
        pass
    return room, why


class RunWriter:
    """Creates the file, appends frames and probe samples, records the run's status."""

    def __init__(self, path: str | Path, sim: Simulation, started: float | None = None
                 ) -> None:
        """``started``: the perf_counter time the run's wall time counts from (default:
        now)."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.sim = sim
        self._t0 = _time.perf_counter() if started is None else started
        self.frames = 0  # complete frames
        self._failed = False  # a write failed: nothing more may reach the file
        self._superblock = b""  # the HDF5 superblock as of the last complete frame
        self.last_frame_time: float | None = None
        import netCDF4  # when the writer opens, not when the engine is imported

        try:
            ds = netCDF4.Dataset(self.path, "w", format="NETCDF4")
        except OSError as exc:
            raise OutputWriteError(f"cannot create the output {str(self.path)!r}: {exc}"
                                   ) from None
        self.ds = ds
        self._fd = os.open(self.path, os.O_RDONLY)  # to read the superblock after each frame
        self._counted: dict[str, int] = {}
        ps = sim.particles
        n = len(ps)
        ds.createDimension("time", None)
        ds.createDimension("particle", n)
        ds.createDimension("probe_time", None)
        t = ds.createVariable("time", "f8", ("time",))
        time_attrs(t, "simulated time since the start of the run")
        pid = ds.createVariable("particle", "i8", ("particle",))
        pid.long_name, pid.units, pid.cf_role = "particle id", "1", "trajectory_id"
        pid[:] = np.arange(n)
        for name in ("kind", "material"):
            var = ds.createVariable(name, str, ("particle",))
            var[:] = np.asarray(sim.initial_names[name], dtype=object)
        mass = ds.createVariable("mass", "f8", ("particle",))
        mass.units, mass.long_name = "kg m-1", "particle mass per unit width (constant)"
        mass[:] = ps.in_id_order("m")
        self.frame_vars = [k for k, (field, _, _, _) in FRAME_VARS.items() if ps.has(field)]
        enc = particle_encoding(sim.config.run.output_precision,
                                sim.config.run.output_compression)
        for k in self.frame_vars:
            _, _, units, long = FRAME_VARS[k]
            var = ds.createVariable(k, dimensions=("time", "particle"), chunksizes=(1, n),
                                    **enc)
            _size_chunk_cache(var)
            var.units, var.long_name = units, long
            var.coordinates = "kind material"
        pt = ds.createVariable("probe_time", "f8", ("probe_time",))
        time_attrs(pt, "simulated time of the probe samples")
        self.probes = sim.setup.probes
        for pr in self.probes:
            dims: tuple[str, ...] = ("probe_time",)
            if pr.points is not None:
                pts = np.asarray(pr.points, dtype=float)
                dim = f"{pr.name}_point"
                ds.createDimension(dim, len(pts))
                dims = ("probe_time", dim)
                if pts.ndim == 1:
                    c = ds.createVariable(f"{pr.name}_x", "f8", (dim,))
                    c[:] = pts
                    c.units, c.long_name = pr.point_units, f"x of the points of {pr.name}"
                else:
                    for ax, label in enumerate("xy"):
                        c = ds.createVariable(f"{pr.name}_{label}", "f8", (dim,))
                        c[:] = pts[:, ax]
                        c.units = pr.point_units
                        c.long_name = f"{label} of the points of {pr.name}"
            var = ds.createVariable(pr.name, "f8", dims, fill_value=np.nan)
            _size_chunk_cache(var)
            var.units, var.long_name = pr.units, pr.long_name
        self.diag_names: list[str] | None = None
        self.step_names: list[str] | None = None
        self.health_vars: list[str] = []
        self._health_meta: dict[str, Variable] = {}
        self._health_buffer: list[tuple[int, dict[str, float]]] = []
        self._health_written = _time.perf_counter()
        self._steps: list[tuple[float, dict[str, float]]] = []
        cfg = sim.config
        ds.Conventions = CONVENTIONS
        ds.featureType = FEATURE_TYPE
        ds.source = f"sphkit {_version('sphkit')}"
        ds.time_coverage_start = _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime())
        ds.title = f"sphkit run of scene {cfg.scene.name} with scheme {cfg.scheme.name}"
        ds.config = cfg.to_json()
        ds.sphkit_version = _version("sphkit")
        ds.plugin_versions = json.dumps(plugin_versions(sim), sort_keys=True)
        ds.h = sim.h
        ds.dx = sim.dx
        ds.status = "running"
        ds.scene_attrs = json.dumps(sim.setup.attrs, sort_keys=True, default=float)
        for attr in COMPLETE.values():
            setattr(ds, attr, 0)
        for var in (t, pt):
            _size_chunk_cache(var)
        ds.sync()
        # compression only shrinks a frame (zlib adds at most ~0.1 % to data it cannot
        # shrink), so the uncompressed size bounds it
        itemsize = np.dtype(enc["datatype"]).itemsize
        self._frame_bytes = itemsize * n * len(self.frame_vars) + 4096

    def define_health(self, variables: list[Variable]) -> None:
        """Create the per-frame variables of the health checks (on ``time``)."""
        self.health_vars = []
        self._health_meta = {v.name: v for v in variables}
        for v in variables:
            self._define_health(v)

    def _define_health(self, v: Variable) -> None:
        var = self.ds.createVariable(v.name, "f8", ("time",), fill_value=np.nan)
        _size_chunk_cache(var)
        var.units, var.long_name = v.units, v.long_name
        if v.check is not None:
            var.health_check = v.check
        self.health_vars.append(v.name)

    def write_frame(self, sim: Simulation, diagnostics: dict[str, float],
                    health: dict[str, float] | None = None) -> None:
        """Append one frame (all particles in id order, the scheme's diagnostics and the
        health values of :mod:`sphkit.engine.health`), flush it to disk, then count it in
        ``frames_complete``. OutputWriteError if there is no room for it or the write fails
        (the file keeps the frames before it)."""
        room, why = room_left(self.path)
        need = 2 * self._frame_bytes + ROOM_MARGIN
        if room < need:
            raise OutputWriteError(
                f"no room for frame {self.frames} (t = {sim.t:.6g} s) in {str(self.path)!r}: "
                f"it needs about {need} bytes and {why} leaves {int(room)}; the file keeps "
                f"{self._kept()}")
        try:
            self._write_frame(sim, diagnostics, health)
            self.ds.sync()
            self._commit()
            self.ds.sync()
            self._superblock = _read_superblock(self._fd)
        except (OSError, RuntimeError) as exc:
            self._failed = True
            raise OutputWriteError(
                f"writing frame {self.frames} (t = {sim.t:.6g} s) to {str(self.path)!r} "
                f"failed ({exc}); the file keeps {self._kept()}") from None
        self.frames += 1
        self.last_frame_time = float(sim.t)

    def _kept(self) -> str:
        if not self.frames:
            return "no complete frame"
        return f"{self.frames} complete frames (to t = {self.last_frame_time:.6g} s)"

    def _commit(self) -> None:
        """Count every record written so far as complete (after a sync)."""
        ds = self.ds
        for dim, attr in COMPLETE.items():
            if dim in ds.dimensions:
                n = len(ds.dimensions[dim])
                if self._counted.get(attr) != n:
                    setattr(ds, attr, n)
                    self._counted[attr] = n

    def _write_frame(self, sim: Simulation, diagnostics: dict[str, float],
                     health: dict[str, float] | None) -> None:
        ds = self.ds
        k = len(ds.dimensions["time"])
        ps = sim.particles
        order = ps._id_order()
        ds["time"][k] = sim.t
        for name in self.frame_vars:
            field, col, _, _ = FRAME_VARS[name]
            arr = ps.fields[field]
            ds[name][k, :] = arr[order] if col is None else arr[order, col]
        if self.diag_names is None:
            self.diag_names = sorted(diagnostics)
            for d in self.diag_names:
                var = ds.createVariable(d, "f8", ("time",), fill_value=np.nan)
                _size_chunk_cache(var)
                var.long_name = f"scheme diagnostic {d}"
                var.units = self._diagnostic_units(d)
        for d in self.diag_names:
            ds[d][k] = diagnostics.get(d, np.nan)
        if health:
            for name in health:
                if name not in self.health_vars:
                    meta = self._health_meta.get(name) or Variable(name, None, "1", name)
                    self._define_health(meta)
            self._health_buffer.append((k, health))
            if _time.perf_counter() - self._health_written >= HEALTH_FLUSH_SECONDS:
                self._flush_health()
        self._flush_steps()

    def _diagnostic_units(self, name: str) -> str:
        """UDUNITS units of scheme diagnostic ``name`` (the scheme's ``diagnostic_units``;
        "1" where it declares none)."""
        return str(getattr(self.sim.scheme, "diagnostic_units", {}).get(name, "1"))

    def _flush_health(self) -> None:
        """Write the buffered health values, one slice per variable (a scalar write into
        netCDF costs ~0.15 ms, as much as a few WCSPH steps of a small run)."""
        self._health_written = _time.perf_counter()
        if not self._health_buffer:
            return
        frames = np.array([k for k, _ in self._health_buffer])
        lo, hi = int(frames.min()), int(frames.max())
        for name in self.health_vars:
            block = np.full(hi - lo + 1, np.nan)
            for k, values in self._health_buffer:
                block[k - lo] = values.get(name, np.nan)
            self.ds[name][lo:hi + 1] = block
        self._health_buffer = []

    def add_step(self, t: float, values: dict[str, float]) -> None:
        """Buffer one step's scheme diagnostics (time ``t`` at the end of the step, s); they
        are written with the next frame, or at close."""
        if values:
            self._steps.append((t, values))

    def _flush_steps(self) -> None:
        if not self._steps:
            return
        ds = self.ds
        if self.step_names is None:
            self.step_names = sorted(self._steps[0][1])
            ds.createDimension("step", None)
            st = ds.createVariable("step_time", "f8", ("step",))
            _size_chunk_cache(st)
            time_attrs(st, "simulated time at the end of each step")
            for d in self.step_names:
                var = ds.createVariable(f"step_{d}", "f8", ("step",), fill_value=np.nan)
                _size_chunk_cache(var)
                var.long_name = f"scheme diagnostic {d} of every step"
                var.units = self._diagnostic_units(d)
                var.coordinates = "step_time"
        k = len(ds.dimensions["step"])
        m = len(self._steps)
        ds["step_time"][k:k + m] = np.array([t for t, _ in self._steps])
        for d in self.step_names:
            ds[f"step_{d}"][k:k + m] = np.array([v.get(d, np.nan) for _, v in self._steps])
        self._steps = []

    def write_probes(self, sim: Simulation) -> None:
        """Append one sample of every probe, evaluated now."""
        self.write_probe_values(sim.t, [pr(sim) for pr in self.probes])

    def write_probe_values(self, t: float, values: list) -> None:
        """Append one probe sample at time ``t`` (s): ``values`` in the order of the
        scene's probes."""
        ds = self.ds
        try:
            k = len(ds.dimensions["probe_time"])
            ds["probe_time"][k] = t
            for pr, v in zip(self.probes, values, strict=True):
                ds[pr.name][k, ...] = v
        except (OSError, RuntimeError) as exc:
            self._failed = True
            raise OutputWriteError(
                f"writing a probe sample (t = {t:.6g} s) to {str(self.path)!r} failed ({exc}); "
                f"the file keeps {self._kept()}") from None

    def _detach(self) -> None:
        """After a failed write: point every descriptor the process holds on the file at
        /dev/null, so that closing the netCDF file writes nothing more into it (HDF5 would
        otherwise rewrite its superblock with an end of file past what the disk took, and
        the file would no longer open). The file keeps its state as of the last sync."""
        target = str(self.path.resolve())
        try:
            fds = [int(fd) for fd in os.listdir("/proc/self/fd")]
        except OSError:  # not Linux: nothing to do but close
            return
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            for fd in fds:
                try:
                    if fd != null and os.readlink(f"/proc/self/fd/{fd}") == target:
                        os.dup2(null, fd)
                except OSError:
                    continue
        finally:
            os.close(null)

    def write_masses(self) -> None:
        """Rewrite ``mass`` (kg per m of width) from the particles: the scheme's
        ``initialise`` may set the masses from the initial densities (wcsph with
        ``initial_mass = 'density'`` or the transport velocity), after this file was laid
        out. Called once, before the first frame."""
        self.ds["mass"][:] = self.sim.particles.in_id_order("m")

    def close(self, status: str, *, complete: bool = True, **attrs: float | int | str) -> None:
        """Record the final status and run statistics, then close the file.

        ``complete`` (the run ended between writes: finished, interrupted at a frame
        boundary, unstable) counts every record written as complete; after a failed write it
        is False, the counters keep the last complete frame and the close is best effort;
        if a write failed, nothing more is written (the status stays 'running')."""
        ds = self.ds
        if self._failed:
            self._detach()
            _restore_superblock(self.path, self._superblock)
        try:
            if complete:
                self._flush_steps()
                self._flush_health()
                ds.sync()
                self._commit()
            ds.status = status
            ds.wall_time = _time.perf_counter() - self._t0
            for k, v in attrs.items():
                setattr(ds, k, v)
        except (OSError, RuntimeError):
            if complete:
                raise
        finally:
            os.close(self._fd)
            try:
                ds.close()
            except (OSError, RuntimeError):
                if complete:
                    raise
