"""Stability maps: the largest clean and the first flagged value of a knob, by bisection with
the run's health checks as the judge.

For each value of a second knob (``against``: a resolution, a viscosity, a density ratio ...)
the first knob (``knob``: ``scheme.cfl``, ``scheme.alpha``, a time-step factor) is bisected
between ``lo`` and ``hi``. A probe run is

- **clean** when it completes without a health warning and without blowing up;
- **flagged** when a health check passes its bound (a warning, or a
  :class:`~sphkit.engine.health.HealthError`), the run blows up
  (:class:`~sphkit.api.errors.InstabilityError`: non-finite state, runaway speed, a particle
  leaving the domain), a solve fails, or the run fails otherwise;
- an **error** when the probe's config is refused when the run is set up (a
  :class:`~sphkit.api.errors.ConfigError` or ``PluginError`` from assembly, e.g. a geometry
  that a scheme cannot
  use at that resolution): that is bad input, not a limit, so the row's bisection stops there
  and the row has no bracket.

The bisection assumes that the values below the limit are clean and those above it flagged
(the usual shape of a time-step factor); it keeps the largest clean and the smallest flagged
value it has seen and halves the bracket until ``first_flagged - largest_clean <= tol *
first_flagged``: about ``2 + log2((hi - lo) / (tol * limit))`` runs per row. By default the
probes run their health checks in ``error`` mode (checks the config turns off stay off), so a
flagged run stops at the first frame past a bound instead of running to its end: the verdict
is the same, the flagging check is the first one passed, and its value is the value at that
frame.

Every probe is recorded (knob values, verdict, the flagging check, its value and bound, when
it passed, steps, wall time, status) in an :class:`xarray.Dataset` (dims ``probe`` and
``row``) written to netCDF; :func:`plot_stability` draws the map from that dataset alone.
Rows run in parallel, one worker process per row (the study's spawn-context pool), the probes
of a row one after another.
"""

from __future__ import annotations

import copy
import json
import math
import multiprocessing
import re
import shutil
import time as _time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from sphkit.api import errors
from sphkit.api.errors import ConfigError, InstabilityError, SolverError, SphkitError
from sphkit.engine.config import read_file, set_dotted, validate_config
from sphkit.engine.health import DEFAULTS as HEALTH_DEFAULTS
from sphkit.engine.health import HealthError

#: the ``kind`` attribute of a stability dataset (how ``sphkit plot`` recognises one)
KIND = "sphkit stability map"

CLEAN, FLAGGED, ERROR = "clean", "flagged", "error"


# -- verdicts and the bisection ------------------------------------------------------------
@dataclass(frozen=True)
class Verdict:
    """How one probe run ended: ``verdict`` is clean, flagged or error (the config was
    refused when the run was set up). ``check`` names what flagged it (a health check such as
    ``density_error``, ``blow-up (speed)``, ``solve`` or ``failed``), ``value`` and ``bound``
    the flagging quantity and its bound (NaN where there is none), ``time`` (s) when it was
    first passed."""

    verdict: str
    check: str = ""
    variable: str = ""
    value: float = math.nan
    bound: float = math.nan
    time: float = math.nan
    steps: int = -1
    wall_time: float = math.nan
    status: str = ""

    @property
    def clean(self) -> bool:
        return self.verdict == CLEAN


@dataclass
class Bracket:
    """The limit of one row: ``clean`` is the largest clean value probed (NaN: even ``lo``
    was flagged), ``flagged`` the smallest flagged value (NaN: ``hi`` was clean), with the
    verdict of that flagged run."""

    clean: float = math.nan
    flagged: float = math.nan
    flag: Verdict | None = None
    runs: int = 0
    probes: list[tuple[float, Verdict]] = field(default_factory=list)


Judge = Callable[[float], Verdict]


def bisect(judge: Judge, lo: float, hi: float, tol: float) -> Bracket:
    """Bracket the limit of ``judge`` in [lo, hi]: probe ``lo``, then ``hi``, then halve until
    ``flagged - clean <= tol * flagged`` (``tol`` relative). ``judge(value)`` returns the
    :class:`Verdict` of a run at that value; an ``error`` verdict ends the row without a
    bracket (its verdict is the row's ``flag``)."""
    out = Bracket()

    def probe(v: float) -> bool:
        """Judge ``v``; False if the row must stop (an error)."""
        res = judge(v)
        out.probes.append((v, res))
        out.runs += 1
        if res.verdict == ERROR:
            out.clean = out.flagged = math.nan
            out.flag = res
            return False
        if res.clean:
            out.clean = v if math.isnan(out.clean) else max(out.clean, v)
        elif math.isnan(out.flagged) or v < out.flagged:
            out.flagged, out.flag = v, res
        return True

    if not probe(lo) or not out.probes[-1][1].clean:
        return out  # an error, or flagged at the low end
    if not probe(hi) or out.probes[-1][1].clean:
        return out  # an error, or clean to the high end
    while out.flagged - out.clean > tol * out.flagged:
        if not probe(0.5 * (out.clean + out.flagged)):
            break
    return out


# -- one probe run -------------------------------------------------------------------------
_NUMBER = r"([-+0-9.eE]+|nan|inf)"


def _blow_up(exc: InstabilityError) -> Verdict:
    text = str(exc)
    value = math.nan
    m = re.search(r"is " + _NUMBER + r" m/s, above the bound " + _NUMBER, text)
    bound = math.nan
    if m:
        value, bound = float(m.group(1)), float(m.group(2))
    quantity = exc.quantity
    if "not finite" in text:
        quantity = f"non-finite {quantity}"
    elif quantity == "position":
        quantity = "left the domain"
    return Verdict(FLAGGED, f"blow-up ({quantity})", exc.quantity, value, bound, exc.time,
                   exc.step, status=f"unstable: {text}")


def _warned(path: Path) -> Verdict | None:
    """The variable that passed its warning bound by the largest factor in a finished run's
    file (None: none did)."""
    with xr.open_dataset(path) as ds:
        settings = json.loads(ds.attrs.get("health_settings", "{}"))
        worst: tuple[float, Verdict] | None = None
        for name, var in ds.data_vars.items():
            check = var.attrs.get("health_check")
            if not check or check not in settings or "time" not in var.dims:
                continue
            bound = float(settings[check][1])
            vals = np.asarray(var.values, dtype=float)
            over = np.flatnonzero(vals > bound)
            if not len(over):
                continue
            peak = float(np.nanmax(vals))
            if worst is None or peak / bound > worst[0]:
                t = float(ds["time"].values[over[0]])
                worst = (peak / bound, Verdict(FLAGGED, check, str(name), peak, bound, t))
    return None if worst is None else worst[1]


def probe_run(raw: dict[str, Any], source: str, output: str, keep: bool = False) -> Verdict:
    """Validate and run one probe config (plain data) to ``output`` and judge it; never
    raises for a run that fails: the failure is the verdict. The output file is removed
    afterwards unless ``keep``."""
    from sphkit.engine.assembly import assemble
    from sphkit.engine.runner import run_simulation

    t0 = _time.perf_counter()
    path = Path(output)
    path.parent.mkdir(parents=True, exist_ok=True)
    steps = -1
    try:
        cfg = validate_config(raw, source=source)
        sim = assemble(cfg)
        try:
            run_simulation(sim, path, progress=False)
        finally:
            steps = sim.step
        with xr.open_dataset(path) as ds:
            status = str(ds.attrs.get("status", "completed"))
        if not status.startswith("completed"):
            res = Verdict(FLAGGED, "incomplete", status=status)
        elif "health warnings" in status:
            res = _warned(path) or Verdict(FLAGGED, "health warning")
            res = Verdict(**{**asdict(res), "status": status})
        else:
            res = Verdict(CLEAN, status=status)
    except HealthError as exc:
        res = Verdict(FLAGGED, exc.check, exc.quantity, exc.value, exc.bound, exc.time,
                      status=f"unstable: {exc}")
    except InstabilityError as exc:
        res = _blow_up(exc)
    except (ConfigError, errors.PluginError) as exc:
        res = Verdict(ERROR, "config error", status=f"error: {type(exc).__name__}: {exc}")
    except SolverError as exc:
        res = Verdict(FLAGGED, "solve", status=f"failed: SolverError: {exc}")
    except Exception as exc:  # a failing probe is a verdict, not the end of the map
        res = Verdict(FLAGGED, "failed", status=f"failed: {type(exc).__name__}: {exc}")
    finally:
        if not keep:
            path.unlink(missing_ok=True)
    wall = _time.perf_counter() - t0
    return Verdict(**{**asdict(res), "steps": res.steps if res.steps >= 0 else steps,
                      "wall_time": wall})


# -- the map -------------------------------------------------------------------------------
@dataclass(frozen=True)
class MapSpec:
    """A validated stability map: the base config (plain data), the knob and its range, the
    second knob and its values, the tolerance, where the probe runs go."""

    raw: dict[str, Any]
    source: str
    knob: str
    lo: float
    hi: float
    against: str | None
    values: tuple[Any, ...]
    tol: float
    output: Path
    early_stop: bool = True
    keep_runs: bool = False

    def row_raw(self, i: int) -> dict[str, Any]:
        """The base config of row ``i`` (its ``against`` value set), progress off."""
        raw = copy.deepcopy(self.raw)
        if self.against is not None:
            set_dotted(raw, self.against, self.values[i])
        set_dotted(raw, "run.progress", False)
        if self.early_stop:
            _health_to_error(raw)
        return raw

    @property
    def runs_dir(self) -> Path:
        return self.output.with_name(self.output.stem + "_runs")


def _health_to_error(raw: dict[str, Any]) -> None:
    """Every health check not turned off runs in error mode (its bound unchanged)."""
    run = raw.setdefault("run", {})
    health = run.setdefault("health", {})
    if not isinstance(health, dict):
        return
    for check in HEALTH_DEFAULTS:
        item = health.get(check)
        if item is None:
            health[check] = {"mode": "error"}
        elif isinstance(item, str):
            health[check] = item if item == "off" else "error"
        elif isinstance(item, int | float) and not isinstance(item, bool):
            health[check] = {"mode": "error", "bound": item}
        elif isinstance(item, dict) and item.get("mode") != "off":
            health[check] = {**item, "mode": "error"}


def _lookup(data: Any, key: str) -> Any:
    """The value at a dotted key of resolved config data (lists of tables by name); raises
    ConfigError naming the key and the valid keys at the level where it is not found."""
    node = data
    parts = key.split(".")
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth])
        if isinstance(node, list):
            names = [it.get("name") for it in node if isinstance(it, dict)]
            if part not in names:
                raise ConfigError(f"unknown key {key!r}: no entry named {part!r} in "
                                  f"{where!r}.{errors.did_you_mean(part, names)} Entries: {names}")
            node = node[names.index(part)]
        elif isinstance(node, dict):
            if part not in node:
                keys = sorted(str(k) for k in node)
                raise ConfigError(f"unknown key {key!r}: {part!r} is not a key of "
                                  f"{where or 'the config'!r}.{errors.did_you_mean(part, keys)} "
                                  f"Valid keys: {', '.join(keys)}")
            node = node[part]
        else:
            raise ConfigError(f"unknown key {key!r}: {where!r} is a value, not a table")
    return node


def _is_real(value: Any) -> bool:
    return isinstance(value, float | int) and not isinstance(value, bool)


def _validated(raw: dict[str, Any], source: str, sets: dict[str, Any], what: str) -> dict:
    case = copy.deepcopy(raw)
    try:
        for key, value in sets.items():
            set_dotted(case, key, value)
        return validate_config(case, source=source).to_dict()
    except SphkitError as exc:
        raise ConfigError(f"{what}: {exc}") from None


def make_spec(config: str | Path | dict[str, Any], knob: str, lo: float, hi: float, *,
              against: str | None = None, values: Sequence[Any] = (), tol: float = 0.05,
              overrides: dict[str, Any] | None = None, output: str | Path | None = None,
              source: str | None = None, early_stop: bool = True,
              keep_runs: bool = False) -> MapSpec:
    """Validate a stability map before anything runs: the knob exists and holds a real
    number, ``lo < hi``, ``0 < tol < 1``, the second knob exists, and the config validates
    (as ``--set`` does) with every ``against`` value at both ends of the range.

    ``config`` is a config file or its plain data (then ``source`` names it); ``overrides``
    (dotted keys) apply to every probe; ``output`` defaults to ``<config stem>_stability.nc``.
    """
    if isinstance(config, dict):
        raw, src = copy.deepcopy(config), source or "<config>"
    else:
        raw, src = read_file(config), str(config)
    for key, value in (overrides or {}).items():
        set_dotted(raw, key, value)
    if not (_is_real(lo) and _is_real(hi) and math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"--range {lo!r} {hi!r}: both ends must be finite numbers")
    if not lo < hi:
        raise ConfigError(f"--range {lo:g} {hi:g}: LO must be below HI (the knob {knob!r} is "
                          "bisected between them)")
    if not (_is_real(tol) and 0 < tol < 1):
        raise ConfigError(f"--tol {tol!r}: must be a number in (0, 1) (the bracket's width "
                          "over its flagged end at which the bisection stops)")
    base = _validated(raw, src, {}, "the base config")
    current = _lookup(base, knob)
    if current is not None and not _is_real(current):
        raise ConfigError(f"--knob {knob}: not a number (the config holds {current!r}); a "
                          "stability map bisects a real-valued option such as scheme.cfl")
    if against is not None:
        if against == knob:
            raise ConfigError(f"--against {against}: the second knob must differ from --knob")
        _lookup(base, against)
        if not values:
            raise ConfigError(f"--against {against}: give at least one value")
    else:
        values = (None,)
    for v in values:
        sets = {} if against is None else {against: v}
        if against is not None:
            _validated(raw, src, sets, f"--against {against} {v!r}")
        for end in (lo, hi):
            what = f"--range {lo:g} {hi:g}" + (f" with {against} = {v!r}" if against else "")
            got = _lookup(_validated(raw, src, {**sets, knob: float(end)}, what), knob)
            if isinstance(got, int) or not _is_real(got):
                raise ConfigError(f"--knob {knob}: {knob} = {end:g} resolves to {got!r}; a "
                                  "stability map bisects a real-valued (float) option")
    out = Path(output) if output is not None else Path(
        (Path(src).stem if not isinstance(config, dict) else "stability") + "_stability.nc")
    return MapSpec(raw, src, knob, float(lo), float(hi), against, tuple(values), float(tol),
                   out.resolve(), early_stop, keep_runs)


def _slug(value: Any) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", str(value)).strip("_") or "base"


def run_row(spec: MapSpec, i: int) -> Bracket:
    """Bisect the knob on row ``i`` (probes one after another, in this process)."""
    raw = spec.row_raw(i)
    tag = f"{i:02d}_{_slug(spec.values[i])}"

    def judge(value: float) -> Verdict:
        case = copy.deepcopy(raw)
        set_dotted(case, spec.knob, float(value))
        out = spec.runs_dir / f"{tag}_{_slug(f'{value:.6g}')}.nc"
        return probe_run(case, spec.source, str(out), keep=spec.keep_runs)

    return bisect(judge, spec.lo, spec.hi, spec.tol)


Report = Callable[[str], None]


def row_line(spec: MapSpec, i: int, b: Bracket) -> str:
    """One line per row: the bracket and what flagged it."""
    head = f"{spec.against} = {spec.values[i]}: " if spec.against else ""
    return head + bracket_text(spec.knob, b.clean, b.flagged, b.flag, b.runs)


def bracket_text(knob: str, clean: float, flagged: float, flag: Verdict | None,
                 runs: int) -> str:
    if flag is not None and flag.verdict == ERROR:
        return f"{knob} not mapped ({flag.status}), {runs} runs"
    if math.isnan(flagged):
        return f"{knob} clean up to {clean:.4g} (no flagged value in the range), {runs} runs"
    why = _flag_text(flag.check, flag.value, flag.bound) if flag else ""
    if math.isnan(clean):
        return f"{knob} flagged from the range's low end {flagged:.4g} ({why}), {runs} runs"
    return f"{knob} clean up to {clean:.4g}, flagged from {flagged:.4g} ({why}), {runs} runs"


def _flag_text(check: str, value: float, bound: float) -> str:
    if math.isfinite(value) and math.isfinite(bound):
        return f"{check} {value:.3g} > {bound:.3g}"
    return check


def stability_map(spec: MapSpec, *, processes: int | None = None,
                  progress: Report | None = None) -> xr.Dataset:
    """Run every row of ``spec`` (``processes`` worker processes, default one per row up to
    the cores; 0: in this process), write the dataset to ``spec.output`` and return it."""
    from sphkit.study.spec import available_cores

    report = progress or (lambda _line: None)
    n = len(spec.values)
    procs = min(n, available_cores()) if processes is None else processes
    t0 = _time.perf_counter()
    rows: dict[int, Bracket] = {}
    if procs == 0:
        for i in range(n):
            rows[i] = run_row(spec, i)
            report(row_line(spec, i, rows[i]))
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=procs, mp_context=ctx) as pool:
            futures = {i: pool.submit(run_row, spec, i) for i in range(n)}
            for i, fut in futures.items():
                try:
                    rows[i] = fut.result()
                except BrokenProcessPool as exc:
                    b = Bracket(flag=Verdict(FLAGGED, "failed",
                                             status=f"failed: the worker died ({exc})"))
                    rows[i] = b
                report(row_line(spec, i, rows[i]))
    if not spec.keep_runs:
        shutil.rmtree(spec.runs_dir, ignore_errors=True)
    ds = map_dataset(spec, [rows[i] for i in range(n)], _time.perf_counter() - t0)
    spec.output.parent.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(spec.output)
    return ds


def _axis_values(values: Sequence[Any]) -> np.ndarray:
    if all(_is_real(v) for v in values):
        return np.asarray(values, dtype=float)
    return np.asarray(["(base)" if v is None else str(v) for v in values], dtype=str)


def map_dataset(spec: MapSpec, rows: Sequence[Bracket], wall_time: float) -> xr.Dataset:
    """The map as a dataset: every probe on dim ``probe``, every row's bracket on ``row``."""
    axis = _axis_values(spec.values)
    probes = [(i, v, r) for i, b in enumerate(rows) for v, r in b.probes]

    def col(fn: Callable[[Verdict], Any], dtype: Any) -> np.ndarray:
        return np.asarray([fn(r) for _, _, r in probes], dtype=dtype)

    flags = [b.flag or Verdict(FLAGGED) for b in rows]
    ds = xr.Dataset(
        {
            "value": ("probe", np.asarray([v for _, v, _ in probes], dtype=float),
                      {"long_name": f"{spec.knob} of the probe run"}),
            "probe_against": ("probe", axis[np.asarray([i for i, _, _ in probes], dtype=int)]
                              if probes else axis[:0],
                              {"long_name": f"{spec.against or '(none)'} of the probe run"}),
            "probe_row": ("probe", np.asarray([i for i, _, _ in probes], dtype=np.int32)),
            "verdict": ("probe", col(lambda r: r.verdict, str)),
            "check": ("probe", col(lambda r: r.check, str),
                      {"long_name": "what flagged the run ('' when clean)"}),
            "check_variable": ("probe", col(lambda r: r.variable, str)),
            "check_value": ("probe", col(lambda r: r.value, float),
                            {"long_name": "the flagging quantity's value"}),
            "check_bound": ("probe", col(lambda r: r.bound, float)),
            "flag_time": ("probe", col(lambda r: r.time, float),
                          {"units": "s", "long_name": "simulated time the check was passed"}),
            "steps": ("probe", col(lambda r: r.steps, np.int64)),
            "wall_time": ("probe", col(lambda r: r.wall_time, float),
                          {"units": "s", "long_name": "wall time of the probe (validation, "
                                                      "assembly and run)"}),
            "status": ("probe", col(lambda r: r.status, str)),
            "largest_clean": ("row", np.asarray([b.clean for b in rows], dtype=float),
                              {"long_name": f"largest clean {spec.knob} probed"}),
            "first_flagged": ("row", np.asarray([b.flagged for b in rows], dtype=float),
                              {"long_name": f"smallest flagged {spec.knob} probed"}),
            "flag_check": ("row", np.asarray([f.check for f in flags], dtype=str),
                           {"long_name": "what flagged the first flagged probe ('config "
                                         "error': the row was not mapped)"}),
            "flag_status": ("row", np.asarray([f.status for f in flags], dtype=str)),
            "flag_value": ("row", np.asarray([f.value for f in flags], dtype=float)),
            "flag_bound": ("row", np.asarray([f.bound for f in flags], dtype=float)),
            "runs": ("row", np.asarray([b.runs for b in rows], dtype=np.int32)),
        },
        coords={"against": ("row", axis, {"long_name": spec.against or "(none)"})},
        attrs={
            "kind": KIND,
            "knob": spec.knob,
            "against_knob": spec.against or "",
            "range": [spec.lo, spec.hi],
            "tol": spec.tol,
            "early_stop": int(spec.early_stop),
            "source": spec.source,
            "config": json.dumps(spec.raw, sort_keys=True),
            "wall_time": wall_time,
            "summary": "; ".join(row_line(spec, i, b) for i, b in enumerate(rows)),
        },
    )
    return ds


# -- reading and drawing -------------------------------------------------------------------
def is_stability_dataset(path: str | Path) -> bool:
    """Whether a netCDF file is a stability map (its ``kind`` attribute)."""
    try:
        import netCDF4

        with netCDF4.Dataset(str(path)) as nc:
            return getattr(nc, "kind", "") == KIND
    except (OSError, ImportError):
        return False


def open_stability(path: str | Path) -> xr.Dataset:
    """Load a stability dataset fully (and close the file)."""
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    if ds.attrs.get("kind") != KIND:
        raise ConfigError(f"{str(path)!r} is not a stability map (written by sphkit stability)")
    return ds


def format_map(ds: xr.Dataset) -> str:
    """The map's table: per row the bracket and what flagged it."""
    knob, against = ds.attrs["knob"], ds.attrs.get("against_knob") or "(none)"
    head = (against, "largest clean", "first flagged", "flagged by", "runs")
    body = []
    for r in range(ds.sizes["row"]):
        a = ds["against"].values[r]
        check = str(ds["flag_check"].values[r])
        if not np.isfinite(ds["first_flagged"].values[r]) and check != "config error":
            check = "-"
        body.append((f"{a:.4g}" if isinstance(a, float | np.floating) else str(a),
                     _num(ds["largest_clean"].values[r]), _num(ds["first_flagged"].values[r]),
                     _flag_text(check, float(ds["flag_value"].values[r]),
                                float(ds["flag_bound"].values[r])) if check != "-" else "-",
                     str(int(ds["runs"].values[r]))))
    widths = [max(len(row[k]) for row in [head, *body]) for k in range(len(head))]
    lines = [f"stability of {knob} in [{ds.attrs['range'][0]:g}, {ds.attrs['range'][1]:g}] "
             f"(tol {ds.attrs['tol']:g}), {ds.sizes['probe']} runs"]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
              for row in [head, *body]]
    return "\n".join(lines)


def _num(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v:.4g}"


def plot_stability(ds: xr.Dataset, path: str | Path) -> Path:
    """Draw the map (PNG at ``path``): the second knob on x, the first on y, clean probes as
    circles, flagged ones as crosses, each row's bracket as a bar from its largest clean to
    its first flagged value. Needs matplotlib (the ``plot`` extra)."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("plots need matplotlib: pip install 'sphkit[plot]'") from exc
    fig = Figure(figsize=(6.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    rows = ds["against"].values
    numeric = np.issubdtype(rows.dtype, np.number)
    xs = rows.astype(float) if numeric else np.arange(len(rows), dtype=float)
    px = xs[ds["probe_row"].values.astype(int)] if ds.sizes["probe"] else np.zeros(0)
    clean = ds["verdict"].values == CLEAN
    val = ds["value"].values
    ax.scatter(px[clean], val[clean], marker="o", facecolors="none", edgecolors="tab:green",
               label="clean")
    ax.scatter(px[~clean], val[~clean], marker="x", color="tab:red", label="flagged")
    lo_c, hi_f = ds["largest_clean"].values, ds["first_flagged"].values
    span = (xs.max() - xs.min()) if len(xs) > 1 else 1.0
    w = 0.02 * (span or 1.0)
    for x, c, f, chk in zip(xs, lo_c, hi_f, ds["flag_check"].values, strict=True):
        if np.isfinite(c) and np.isfinite(f):
            ax.fill_between([x - w, x + w], c, f, color="tab:orange", alpha=0.5, lw=0)
            ax.annotate(str(chk), (x, f), textcoords="offset points", xytext=(6, 2),
                        fontsize=7)
    mid = np.where(np.isfinite(lo_c) & np.isfinite(hi_f), 0.5 * (lo_c + hi_f), np.nan)
    if np.isfinite(mid).any():
        ax.plot(xs, mid, color="tab:orange", lw=1, label="limit (bracket)")
    if not numeric:
        ax.set_xticks(xs, [str(r) for r in rows])
    elif len(xs) > 1 and xs.min() > 0 and xs.max() / xs.min() > 10:
        ax.set_xscale("log")
    ax.margins(x=0.15)
    ax.set_xlabel(ds.attrs.get("against_knob") or "(base config)")
    ax.set_ylabel(ds.attrs["knob"])
    lo, hi = ds.attrs["range"]
    ax.set_ylim(lo - 0.03 * (hi - lo), hi + 0.03 * (hi - lo))
    scheme = json.loads(ds.attrs.get("config", "{}")).get("scheme", {}).get("name", "")
    ax.set_title(f"stability of {ds.attrs['knob']}: {Path(ds.attrs['source']).name}"
                 + (f", {scheme}" if scheme else ""), fontsize=9)
    ax.legend(fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out


__all__ = ["Bracket", "MapSpec", "Verdict", "bisect", "format_map", "is_stability_dataset",
           "make_spec", "map_dataset", "open_stability", "plot_stability", "probe_run",
           "run_row", "stability_map"]
