"""The restart state of a run: what a continued run (``sphkit run --continue``) needs, at a
frame, to equal the uninterrupted run bit for bit, and how it is kept in the output.

Captured at every frame (``run.restart = "frames"``, the default) into the netCDF group
``restart`` of the run file, one archive variable per frame (:class:`RestartWriter`),
holding by section:

- ``particles``: every per-particle field of the ParticleSet in its current row order (the
  neighbour search permutes rows, so the row order is part of the state), float64 and
  integer fields stored exactly as they are, boolean fields as uint8;
- ``neighbors``: the positions of the last Verlet-list build (m), the build count and the
  buffer stride, from which :meth:`sphkit.sph.neighbors.NeighborList.restore` rebuilds the
  very list that build made (pair order included);
- ``scheme``, ``boundary``, ``body_K`` (the K-th ``[[bodies]]`` entry): what each plugin
  names with :class:`sphkit.api.plugins.Restartable`;
- ``body_stage``: the last fluid force on each body (N/m);
- ``run``: time (s), step count, the frame and probe schedules, the sum of the steps (s),
  the particle set's reordering count, the energy check's accumulated work (J/m).

The health findings so far are JSON in the archive. The group's attribute
``states_complete`` counts the frames whose state was synced to disk (raised after the
sync, as ``frames_complete`` is), so a kill in the middle of a state write is never read
as a state. Values are stored losslessly (zlib, never a float32 conversion).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from sphkit.api.errors import OutputWriteError
from sphkit.engine.output import ROOM_MARGIN, _read_superblock, room_left

if TYPE_CHECKING:  # pragma: no cover
    import netCDF4

    from sphkit.api.state import Simulation
    from sphkit.engine.health import HealthMonitor
    from sphkit.engine.output import RunWriter

GROUP = "restart"
#: version of the layout above; a file of another version is refused on continuation
FORMAT = 3

State = dict[str, dict[str, Any]]


def capture(sim: Simulation, *, n_frame: int, dt_sum: float, probe_k: int,
            health: HealthMonitor | None) -> tuple[State, str]:
    """The state of ``sim`` now (just after a frame was written), by section, and the
    health findings as JSON. ``n_frame`` is the index of the next frame time, ``dt_sum``
    the sum of the steps taken (s) and ``probe_k`` the index of the next probe sample."""
    ps = sim.particles
    state: State = {"particles": {k: v.copy() for k, v in ps.fields.items()},
                    "neighbors": sim.neighbors.restart_state(),
                    "scheme": sim.scheme.restart_state()}
    if sim.boundary is not None:
        state["boundary"] = sim.boundary.restart_state()
    stage = sim.body_stage
    if stage is not None:
        state["body_stage"] = {"last_force": np.array(stage.last_force, dtype=float)}
        for k, body in enumerate(stage.bodies):
            state[f"body_{k}"] = body.restart_state()
    run: dict[str, Any] = {"t": float(sim.t), "step": int(sim.step), "n_frame": int(n_frame),
                           "dt_sum": float(dt_sum), "probe_k": int(probe_k),
                           "particles_version": int(ps.version)}
    findings = "[]"
    if health is not None:
        if hasattr(health, "work"):  # the energy check (only where it applies)
            run["health_work"] = float(health.work)
            run["health_power"] = float(health._power)
        findings = json.dumps([dataclasses.asdict(f) for f in health.findings.values()])
    state["run"] = run
    return state, findings


def restore(sim: Simulation, state: State) -> None:
    """Put a captured state back into a freshly assembled and initialised ``sim``: the
    particle fields in place (other objects hold references to them), the particle set's
    reordering count, the neighbour list, the plugins' own state, time and step."""
    ps = sim.particles
    saved = state["particles"]
    for name, arr in saved.items():
        if name in ps.fields:
            target = ps.fields[name]
            if target.shape != arr.shape:
                raise ValueError(f"restart state: particle field {name!r} has shape "
                                 f"{arr.shape}, the run's {target.shape}")
            target[...] = arr
        else:
            ps.fields[name] = np.array(arr, copy=True)
    ps.version = int(state["run"]["particles_version"])
    ps._index_cache.clear()
    sim.neighbors.restore(state["neighbors"])
    sim.scheme.restore_state(state["scheme"])
    if sim.boundary is not None:
        sim.boundary.restore_state(state.get("boundary", {}))
    stage = sim.body_stage
    if stage is not None:
        stage.last_force = np.array(state["body_stage"]["last_force"], dtype=float)
        for k, body in enumerate(stage.bodies):
            body.restore_state(state[f"body_{k}"])
    sim.t = float(state["run"]["t"])
    sim.step = int(state["run"]["step"])


def restore_health(health: HealthMonitor, state: State, findings: str) -> None:
    """The energy check's accumulated work and power, and the findings so far."""
    from sphkit.engine.health import Finding

    run = state["run"]
    if "health_work" in run:
        health.work = float(run["health_work"])
        health._power = float(run["health_power"])
    health.findings = {f["variable"]: Finding(**f) for f in json.loads(findings)}


# -- the netCDF group ----------------------------------------------------------------------
def encode(state: State, findings: str) -> np.ndarray:
    """One frame's state as bytes (uint8): an ``.npz`` archive (zlib, lossless) of every
    array and number under ``section/name``, with a JSON entry ``__meta__`` giving each
    value's Python type (None, bool, int, float, array) and the findings."""
    arrays: dict[str, np.ndarray] = {}
    types: dict[str, str] = {}
    for section, values in state.items():
        for name, value in values.items():
            key = f"{section}/{name}"
            if value is None:
                types[key] = "none"
                continue
            if isinstance(value, bool | np.bool_):
                types[key], value = "bool", np.array(bool(value))
            elif isinstance(value, int | np.integer):
                types[key], value = "int", np.array(int(value), dtype=np.int64)
            elif isinstance(value, float | np.floating):
                types[key], value = "float", np.array(float(value), dtype=np.float64)
            else:
                value = np.ascontiguousarray(value)
                if value.dtype.kind not in "biuf":
                    raise TypeError(f"restart state {key}: cannot store a {value.dtype} array")
                types[key] = "array"
            arrays[key] = value
    meta = json.dumps({"types": types, "sections": list(state), "findings": findings})
    arrays["__meta__"] = np.frombuffer(meta.encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return np.frombuffer(buf.getvalue(), dtype=np.uint8)


def decode(blob: np.ndarray) -> tuple[State, str]:
    """The state and findings JSON of :func:`encode` (no pickle is ever loaded)."""
    with np.load(io.BytesIO(np.asarray(blob, dtype=np.uint8).tobytes()),
                 allow_pickle=False) as npz:
        meta = json.loads(bytes(npz["__meta__"]).decode())
        state: State = {section: {} for section in meta["sections"]}
        for key, kind in meta["types"].items():
            section, name = key.split("/", 1)
            if kind == "none":
                value: Any = None
            else:
                arr = npz[key]
                value = {"bool": lambda a: bool(a), "int": lambda a: int(a),
                         "float": lambda a: float(a)}.get(kind, lambda a: a)(arr)
            state[section][name] = value
    return state, str(meta["findings"])


def frame_name(index: int) -> str:
    """The variable of the state archive of frame ``index`` in the group ``restart``."""
    return f"frame_{index:06d}"


class RestartWriter:
    """Appends the state of each frame to the group ``restart`` of an open run file (made
    if absent): the archive of :func:`encode` as one uint8 variable per frame,
    ``frame_NNNNNN`` (NNNNNN the index on ``time``), stored contiguously and written once,
    so that no later write rewrites it. ``enabled`` False writes nothing."""

    def __init__(self, target: netCDF4.Dataset | RunWriter, enabled: bool = True) -> None:
        """``target``: the run's :class:`RunWriter` (a failed write then marks it failed,
        so its close writes nothing more, and a good one updates the superblock it
        restores), or a bare open netCDF dataset."""
        self.writer = target if hasattr(target, "ds") else None
        ds = target.ds if self.writer is not None else target
        self.ds = ds
        self.group = None
        if not enabled:
            return
        if GROUP in ds.groups:
            self.group = ds.groups[GROUP]
            return
        g = self.group = ds.createGroup(GROUP)
        g.restart_format = FORMAT
        g.states_complete = 0
        g.comment = "state for sphkit run --continue (docs/continue.md); not for analysis"
        try:
            import numba

            g.numba_threads = int(numba.get_num_threads())
        except ImportError:  # pragma: no cover - numba is a core dependency
            pass

    def write(self, index: int, state: State, findings: str) -> None:
        """Write the state of frame ``index``, sync, then count it complete."""
        g = self.group
        if g is None:
            return
        data = encode(state, findings)
        writer = self.writer
        if writer is not None:
            room, why = room_left(writer.path)
            if room < 2 * len(data) + ROOM_MARGIN:
                raise OutputWriteError(
                    f"no room for frame {index}'s restart state ({len(data)} bytes) in "
                    f"{str(writer.path)!r}: {why} leaves {int(room)}; the file keeps "
                    f"{writer._kept()} (the last without restart state)")
            _reserve(writer, 2 * len(data) + RESERVE_SLACK,
                     f"frame {index}'s restart state ({len(data)} bytes)")
        try:
            if writer is not None:  # a frame with its state has its health values on disk
                writer._flush_health()
            name = frame_name(index)
            g.createDimension(name, len(data))
            var = g.createVariable(name, "u1", (name,), contiguous=True)
            var[:] = data
            self.ds.sync()
            g.states_complete = index + 1
            self.ds.sync()
            if writer is not None:
                writer._superblock = _read_superblock(writer._fd)
        except (OSError, RuntimeError) as exc:
            where, kept = "", ""
            if writer is not None:
                writer._failed = True
                where, kept = f" to {str(writer.path)!r}", f"; the file keeps {writer._kept()}"
            raise OutputWriteError(f"writing the restart state of frame {index}{where} failed "
                                   f"({exc}){kept}") from None


#: bytes reserved beyond twice the archive for the HDF5 objects a frame's state adds (its
#: dimension, variable header and the group's index entries: a few kB)
RESERVE_SLACK = 1 << 16


def _reserve(writer: RunWriter, nbytes: int, what: str) -> None:
    """Allocate ``nbytes`` on disk past the end of the run file before HDF5 writes: a write
    that HDF5 starts and the disk or a file-size limit cuts short can leave the new group
    objects half-written, which the superblock restore does not mend (the file no longer
    opens; measured under ``ulimit -f``), while a refused reservation leaves the file as it
    was. HDF5 writes into the reserved bytes; the file may end with up to ``nbytes`` of
    them unused. An OutputWriteError if the bytes cannot be had."""
    if not hasattr(os, "posix_fallocate"):  # pragma: no cover - not Linux
        return
    # from HDF5's end of allocation (the synced superblock's), where its next objects go, so
    # that the bytes reserved and not used are the same ones frame after frame
    block = _read_superblock(writer._fd)
    fd = os.open(writer.path, os.O_WRONLY)
    try:
        size = os.fstat(fd).st_size
        start = int.from_bytes(block[28:36], "little") if block else size
        try:
            os.posix_fallocate(fd, min(start, size), nbytes)
        except OSError as exc:
            with contextlib.suppress(OSError):  # give back what was had before the refusal
                os.ftruncate(fd, size)
            writer._failed = True  # nothing more may reach the file
            raise OutputWriteError(
                f"reserving {nbytes} bytes for {what} in {str(writer.path)!r} failed ({exc}); "
                f"the file keeps {writer._kept()} (the last without restart state)") from None
    finally:
        os.close(fd)


def states_complete(ds: netCDF4.Dataset) -> int | None:
    """Frames whose restart state is complete; None if the file has no restart group."""
    if GROUP not in ds.groups:
        return None
    return int(getattr(ds.groups[GROUP], "states_complete", 0))


def read_state(ds: netCDF4.Dataset, index: int) -> tuple[State, str]:
    """The state of frame ``index`` and its findings JSON."""
    var = ds.groups[GROUP][frame_name(index)]
    var.set_auto_mask(False)
    return decode(np.asarray(var[:]))


__all__ = ["GROUP", "RestartWriter", "capture", "decode", "encode", "read_state", "restore",
           "restore_health", "states_complete"]
