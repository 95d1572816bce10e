"""The restart state of a run: what a continued run (``sphkit run --continue``) needs, at a
frame, to equal the uninterrupted run bit for bit, and how it is kept in the output.

Captured at every frame (``run.restart = "frames"``, the default) into the netCDF group
``restart`` of the run file, one subgroup ``frame_NNNNNN`` per frame (NNNNNN the index on
``time``), holding one subgroup per section:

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

The health findings so far are a JSON attribute of the frame group. The group's attribute
``states_complete`` counts the frames whose state was synced to disk (raised after the
sync, as ``frames_complete`` is), so a kill in the middle of a state write is never read
as a state. Values are stored losslessly (zlib, never a float32 conversion).
"""

from __future__ import annotations

import dataclasses
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from sphkit.api.errors import OutputWriteError

if TYPE_CHECKING:  # pragma: no cover
    import netCDF4

    from sphkit.api.state import Simulation
    from sphkit.engine.health import HealthMonitor

GROUP = "restart"
#: version of the layout above; a file of another version is refused on continuation
FORMAT = 1
#: arrays of at least this many elements are zlib-compressed (lossless)
COMPRESS_FROM = 256

State = dict[str, dict[str, Any]]


def frame_group_name(index: int) -> str:
    """The subgroup of the state at frame ``index`` (on ``time``)."""
    return f"frame_{index:06d}"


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
def _put(group: netCDF4.Group, name: str, value: Any) -> None:
    """One value as a variable of ``group``, its Python type in attribute ``restart_type``."""
    if value is None:
        var = group.createVariable(name, "i1", ())
        var.restart_type = "none"
        return
    if isinstance(value, bool | np.bool_):
        var = group.createVariable(name, "i1", ())
        var[...] = int(value)
        var.restart_type = "bool"
        return
    if isinstance(value, int | np.integer):
        var = group.createVariable(name, "i8", ())
        var[...] = int(value)
        var.restart_type = "int"
        return
    if isinstance(value, float | np.floating):
        var = group.createVariable(name, "f8", ())
        var[...] = float(value)
        var.restart_type = "float"
        return
    arr = np.ascontiguousarray(value)
    kind = "array"
    if arr.dtype == np.bool_:
        arr, kind = arr.astype(np.uint8), "bool_array"
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"restart state {group.path}/{name}: cannot store a {arr.dtype} array")
    dims = []
    for axis, size in enumerate(arr.shape):
        dim = f"{name}__{axis}"
        group.createDimension(dim, size)
        dims.append(dim)
    big = arr.size >= COMPRESS_FROM
    var = group.createVariable(name, arr.dtype, tuple(dims), zlib=big, complevel=1,
                               shuffle=big)
    var.restart_type = kind
    if arr.size:
        var[...] = arr


def _get(var: netCDF4.Variable) -> Any:
    kind = var.restart_type
    if kind == "none":
        return None
    var.set_auto_mask(False)
    if kind == "bool":
        return bool(var[...])
    if kind == "int":
        return int(var[...])
    if kind == "float":
        return float(var[...])
    arr = np.array(var[...]) if var.size else np.zeros(var.shape, dtype=var.dtype)
    return arr.astype(np.bool_) if kind == "bool_array" else arr


class RestartWriter:
    """Appends the state of each frame to the group ``restart`` of an open run file (made
    if absent); ``enabled`` False writes nothing."""

    def __init__(self, ds: netCDF4.Dataset, enabled: bool = True) -> None:
        self.ds = ds
        self.enabled = enabled
        self.group = None
        if not enabled:
            return
        if GROUP in ds.groups:
            self.group = ds.groups[GROUP]
        else:
            self.group = ds.createGroup(GROUP)
            self.group.restart_format = FORMAT
            self.group.states_complete = 0
            self.group.comment = ("state for sphkit run --continue (docs/continue.md); "
                                  "not for analysis")
            try:
                import numba

                self.group.numba_threads = int(numba.get_num_threads())
            except ImportError:  # pragma: no cover - numba is a core dependency
                pass

    def write(self, index: int, state: State, findings: str) -> None:
        """Write the state of frame ``index``, sync, then count it complete."""
        if self.group is None:
            return
        try:
            fg = self.group.createGroup(frame_group_name(index))
            fg.findings = findings
            for section, values in state.items():
                sg = fg.createGroup(section)
                for name, value in values.items():
                    _put(sg, name, value)
            self.ds.sync()
            self.group.states_complete = index + 1
            self.ds.sync()
        except (OSError, RuntimeError) as exc:
            raise OutputWriteError(f"writing the restart state of frame {index} failed "
                                   f"({exc})") from None


def states_complete(ds: netCDF4.Dataset) -> int | None:
    """Frames whose restart state is complete; None if the file has no restart group."""
    if GROUP not in ds.groups:
        return None
    return int(getattr(ds.groups[GROUP], "states_complete", 0))


def read_state(ds: netCDF4.Dataset, index: int) -> tuple[State, str]:
    """The state of frame ``index`` and its findings JSON (KeyError if absent)."""
    fg = ds.groups[GROUP].groups[frame_group_name(index)]
    state = {section: {name: _get(var) for name, var in sg.variables.items()}
             for section, sg in fg.groups.items()}
    return state, str(getattr(fg, "findings", "[]"))


__all__ = ["GROUP", "RestartWriter", "capture", "read_state", "restore", "restore_health",
           "states_complete"]
