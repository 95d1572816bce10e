"""Study configs: a base simulation, the fields to vary, how to combine them, and what each
case is compared against.

A study file (TOML, YAML or JSON) reads::

    base = "dam_break.toml"              # relative to the study file
    mode = "product"                     # or "zip"
    reference = { data = "dambreak_front_KO1996_experiment_pysph", probe = "front",
                  transform = "dam_break_front" }    # or { case = "<case name>" }
                                                     # or { exact = "<solution name>" }
    [overrides]                          # applied to every case
    "run.end_time" = 0.3
    [vary]                               # dotted key -> list of values
    "scene.dx" = [0.012, 0.006]
    "scheme.artificial_viscosity" = [0.05, 0.1]
    [trade]                              # optional: the speed/accuracy trade
    bounds = "front vs KO1996 eL2 < 0.1 and density_error < 0.02"

:func:`load_study` validates the study and every case config (and builds each case's scene
geometry, which is cheap, to learn its probes) before anything runs, so a typo in the tenth
case is reported before the first one starts.
"""

from __future__ import annotations

import copy
import itertools
import json
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from sphkit.api.errors import ConfigError, PluginError, SphkitError, did_you_mean
from sphkit.api.plugins import CaseInfo, Transform
from sphkit.api.strict import NumbersNotBooleans, bounded_repr
from sphkit.engine.config import (
    Config,
    format_validation_error,
    read_file,
    set_dotted,
    validate_config,
)
from sphkit.engine.registry import Registry, get_registry
from sphkit.study.quantities import (
    LARGER_IS_BETTER,
    RICHARDSON,
    known_quantities,
    parse_bounds,
    resolve_quantity,
)

# -- transforms of a probe series into a reference's variables ---------------------------
TransformFn = Callable[[np.ndarray, np.ndarray, CaseInfo], tuple[np.ndarray, np.ndarray]]
"""``transform(x, values, case) -> (x', values')``: x is probe_time (s) for scalar probes or
the point coordinate (m) for a profile at one time."""


def resolve_transform(name: Any, registry: Registry | None = None) -> type[Transform]:
    """The registered transform plugin called ``name``; nothing is ever imported by name.

    A ``module:function`` reference (what earlier versions imported) is refused with the
    registered names: a study file or a saved study dataset may only name registered
    plugins (docs/trust.md)."""
    reg = registry or get_registry()
    known = reg.names("transform")
    listing = f"Registered transforms: {', '.join(known) or '(none)'}"
    if not isinstance(name, str):
        raise ConfigError(f"transform = {bounded_repr(name)}: must be the name of a registered "
                          f"transform plugin (a string). {listing}")
    if ":" in name or "." in name:
        raise ConfigError(
            f"transform = {bounded_repr(name)}: names Python code; sphkit never imports code "
            "named by a study file or a saved dataset. Give the name of a registered "
            f"transform plugin ({listing.lower()}); to add one, register a "
            "sphkit.api.Transform through the sphkit entry-point group (docs/plugins.md)")
    try:
        cls = reg.get("transform", name)
    except PluginError as exc:
        raise ConfigError(f"transform = {bounded_repr(name)}: {exc}") from None
    assert issubclass(cls, Transform)
    return cls


# -- the study file's schema ---------------------------------------------------------------
class _Strict(NumbersNotBooleans):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DataReference(_Strict):
    """Measured (or published) data: a CSV whose columns are the abscissa and the values."""

    data: str = Field(description="a shipped data name (sphkit.reference.data.available()) "
                                  "or a CSV path "
                                  "relative to the study file")
    probe: str = Field(description="the probe variable of the runs to compare")
    x: str | None = Field(None, description="CSV column of the abscissa (default: the first)")
    y: str | None = Field(None, description="CSV column of the values (default: the second)")
    time: float | None = Field(None, ge=0, description="for a vector probe: the probe_time (s) "
                                                       "of the profile to compare")
    transform: str | None = Field(None, description="maps a run's series into the data's "
                                                    "variables, e.g. 'dam_break_front'")
    x_range: tuple[float, float] | None = Field(
        None, description="compare only data points with x in [lo, hi] (data variables)")
    label: str | None = Field(None, description="name of this reference in tables and plots")


class CaseReference(_Strict):
    """Another case of the same study (e.g. the finest resolution)."""

    case: str = Field(description="name of the reference case")
    probe: str | None = Field(None, description="probe variable (default: every probe)")
    time: float | None = Field(None, ge=0, description="for a vector probe: the probe_time (s) "
                                                       "of the profile (default: all times)")
    transform: str | None = Field(None, description="applied to every case and the reference")
    label: str | None = Field(None, description="name of this reference in tables and plots")


class ExactReference(_Strict):
    """A named exact solution (:data:`sphkit.study.exact.SOLUTIONS`), evaluated per case."""

    exact: str = Field(description="name of the exact solution, e.g. "
                                   "'taylor_green_kinetic_energy'")
    probe: str | None = Field(None, description="the probe variable (default: the "
                                                "solution's own)")
    time: float | None = Field(None, ge=0, description="profile solutions: the probe_time "
                                                       "(s) of the profile (default: last)")
    label: str | None = Field(None, description="name of this reference in tables and plots")


class ConvergenceSpec(_Strict):
    """Self-convergence: Richardson extrapolation of one scalar over the resolutions."""

    probe: str = Field(description="a scalar probe of the cases, e.g. 'kinetic_energy'")
    time: float | None = Field(None, ge=0, description="the probe_time (s) at which it is "
                                                       "taken (default: the last sample)")
    by: str = Field("scene.dx", description="the varied key that is the resolution h (m)")
    tolerance: float = Field(0.1, gt=0, description="relative spread of the triples' orders "
                                                    "beyond which a warning says the "
                                                    "sequence is outside the asymptotic range")


class TradeSpec(_Strict):
    """The speed/accuracy trade of the study (see :mod:`sphkit.study.trade`)."""

    error: str | None = Field(None, description="the error quantity of the Pareto front "
                                                "(default: eL2 of the first reference, else "
                                                "richardson_error)")
    cost: Literal["wall_time", "step_time", "compile_time", "steps", "peak_memory"] = Field(
        "step_time", description="the cost axis: stepping wall time without compilation "
                                 "(default), or another cost column")
    bounds: str | list[str] | None = Field(
        None, description="'<quantity> < <number> and ...' (or a list of clauses): the "
                          "answer is the cheapest case meeting them all")
    convergence: ConvergenceSpec | None = Field(None, description="self-convergence table")


class PlotSpec(_Strict):
    """What the comparison plots show."""

    enabled: bool = Field(True, description="draw PNG plots next to the dataset")
    times: list[float] | None = Field(
        None, description="probe_times (s) at which vector probes are drawn "
                          "(default: the reference times, else three spread over the run)")
    probes: list[str] | None = Field(None, description="probe variables to draw (default: all)")


class StudySpec(_Strict):
    """The study file as written (paths unresolved)."""

    base: str = Field(description="the base simulation config, relative to the study file")
    vary: dict[str, Any] = Field(description="dotted config key -> list of values")
    mode: Literal["product", "zip"] = Field(
        "product", description="'product': every combination (first key slowest); 'zip': "
                               "the i-th value of every list together")
    overrides: dict[str, Any] = Field(default_factory=dict,
                                      description="dotted config key -> value, every case")
    names: list[str] | None = Field(None, description="case names in case order")
    reference: dict[str, Any] | list[dict[str, Any]] | None = Field(
        None, description="{ data = ..., probe = ... }, { case = ... } or { exact = ... }, "
                          "or a list of them")
    output: str | None = Field(None, description="study netCDF path (default: <study stem>.nc)")
    processes: int | None = Field(
        None, ge=0, description="local worker processes (default: the number of cores; 0 runs "
                                "the cases one after another in this process)")
    scheduler: str | None = Field(None, description="dask.distributed scheduler address")
    particle_fields: bool = Field(
        True, description="keep per-particle fields when every case has the same particles")
    plot: PlotSpec = Field(default_factory=PlotSpec, description="plot options")
    trade: TradeSpec | None = Field(None, description="the speed/accuracy trade")


# -- resolved objects ----------------------------------------------------------------------
@dataclass(frozen=True)
class ProbeInfo:
    """A probe a scene provides: a scalar series, or a vector over 1-D or 2-D points."""

    name: str
    point_ndim: int  # 0: scalar; 1: points are x positions; 2: points are (x, y)

    @property
    def vector(self) -> bool:
        return self.point_ndim > 0


@dataclass(frozen=True)
class Reference:
    """A resolved reference: the data arrays are loaded, paths are absolute."""

    kind: Literal["data", "case", "exact"]
    label: str
    probe: str
    time: float | None = None
    transform: str | None = None
    case: str | None = None
    data: str | None = None  # shipped name or absolute path
    exact: str | None = None  # name of an exact solution
    x_name: str | None = None
    y_name: str | None = None
    x_range: tuple[float, float] | None = None
    x: np.ndarray | None = field(default=None, compare=False, repr=False)
    y: np.ndarray | None = field(default=None, compare=False, repr=False)

    def spec(self) -> dict[str, Any]:
        """Plain data that :func:`references_from_specs` turns back into this reference."""
        out: dict[str, Any] = {"label": self.label, "probe": self.probe}
        if self.kind == "data":
            out.update(data=self.data, x=self.x_name, y=self.y_name)
            if self.x_range is not None:
                out["x_range"] = list(self.x_range)
        elif self.kind == "exact":
            out["exact"] = self.exact
        else:
            out["case"] = self.case
        if self.time is not None:
            out["time"] = self.time
        if self.transform is not None:
            out["transform"] = self.transform
        return out

    def transform_fn(self) -> TransformFn | None:
        """The ``apply`` of the registered transform this reference names, or None."""
        return resolve_transform(self.transform).apply if self.transform else None


@dataclass
class Case:
    """One case: its name, the values it takes for the varied keys, its raw config."""

    index: int
    name: str
    values: dict[str, Any]
    raw: dict[str, Any]
    output: Path
    end_time: float
    probes: dict[str, ProbeInfo]
    config: Config | None = None


@dataclass
class Study:
    """A validated study, ready to run: every case config has been checked."""

    spec: StudySpec
    path: Path | None
    base: Path
    varied: list[str]
    cases: list[Case]
    references: list[Reference]
    output: Path
    processes: int
    scheduler: str | None
    trade: TradeSpec | None = None

    @property
    def cases_dir(self) -> Path:
        return case_dir(self.output)

    @property
    def metrics_csv(self) -> Path:
        return self.output.with_name(self.output.stem + "_metrics.csv")

    def describe(self, scheduler: Any = None) -> str:
        """One line: how many cases, what varies, where they run."""
        sizes = (" x " if self.spec.mode == "product" else " with ").join(
            f"{k} ({len({_label(c.values[k]) for c in self.cases})})" for k in self.varied)
        sched = scheduler if scheduler is not None else self.scheduler
        if isinstance(sched, str):
            where = f"dask scheduler {sched}"
        elif sched is not None:
            where = f"dask cluster {getattr(sched, 'scheduler', sched)}"
        elif self.processes == 0:
            where = "this process"
        else:
            where = f"{min(self.processes, len(self.cases))} local processes"
        return (f"study {self.path or '(in memory)'}: {len(self.cases)} cases, {self.spec.mode} "
                f"of {sizes}, on {where}")

    def to_json(self) -> str:
        """The resolved study (absolute paths) as stored in the study dataset's attrs."""
        return json.dumps({
            "study_file": str(self.path.resolve()) if self.path else None,
            "base": str(self.base),
            "mode": self.spec.mode,
            "vary": {k: [c.values[k] for c in self.cases] for k in self.varied},
            "overrides": _flat_overrides(self.spec.overrides),
            "names": [c.name for c in self.cases],
            "reference": [r.spec() for r in self.references],
            "plot": self.spec.plot.model_dump(mode="json"),
            "trade": self.trade.model_dump(mode="json") if self.trade else None,
        }, default=str)


def case_dir(output: Path) -> Path:
    """Directory of the per-case netCDF files: ``<study output stem>_cases/``."""
    return output.with_name(output.stem + "_cases")


# -- loading -------------------------------------------------------------------------------
def load_study(path: str | Path, overrides: dict[str, Any] | list[str] | None = None, *,
               output: str | Path | None = None, processes: int | None = None,
               scheduler: str | None = None) -> Study:
    """Read and validate a study file and every case config it expands to.

    ``overrides`` (dotted keys, as ``--set``) apply to every case after the study's own
    ``[overrides]``; ``output``, ``processes`` and ``scheduler`` replace the file's values.
    """
    path = Path(path)
    raw = read_file(path)
    return study_from_dict(raw, path.parent, path=path, overrides=overrides, output=output,
                           processes=processes, scheduler=scheduler)


def study_from_dict(raw: dict[str, Any], directory: str | Path = ".", *,
                    path: Path | None = None,
                    overrides: dict[str, Any] | list[str] | None = None,
                    output: str | Path | None = None, processes: int | None = None,
                    scheduler: str | None = None) -> Study:
    """Validate a study given as plain data; relative paths are taken from ``directory``."""
    where = f"study {str(path)!r}: " if path else "study: "
    directory = Path(directory)
    try:
        spec = StudySpec.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(where + format_validation_error(exc, "", StudySpec, None)) from None
    base = (directory / spec.base).resolve()
    if not base.is_file():
        raise ConfigError(f"{where}base = {spec.base!r}: no such file ({base}); the base "
                          "config path is relative to the study file")
    base_raw = read_file(base)

    vary = _flat_vary(spec.vary, where)
    ovr = _flat_overrides(spec.overrides)
    if overrides:
        from sphkit.engine.config import parse_overrides

        ovr.update(parse_overrides(overrides) if isinstance(overrides, list) else overrides)
    _check_keys(vary, ovr, where)
    combos = expand(vary, spec.mode, where)
    names = _case_names(vary, combos, spec.names, where)

    out = Path(output) if output is not None else Path(spec.output or
                                                       f"{path.stem if path else 'study'}.nc")
    out = out.resolve()
    cdir = case_dir(out)
    cases, errors = [], []
    for i, (name, values) in enumerate(zip(names, combos, strict=True)):
        case_raw = copy.deepcopy(base_raw)
        try:
            for key, value in [*ovr.items(), *values.items()]:
                set_dotted(case_raw, key, value)
            set_dotted(case_raw, "run.output", str(cdir / f"{i:03d}_{_slug(name)}.nc"))
            set_dotted(case_raw, "run.progress", False)
            cfg = validate_config(case_raw, source=str(base))
            probes = _probes(cfg)
        except SphkitError as exc:
            errors.append((name, values, str(exc)))
            continue
        cases.append(Case(index=i, name=name, values=values, raw=case_raw,
                          output=Path(cfg.run.output), end_time=cfg.run.end_time,
                          probes=probes, config=cfg))
    if errors:
        raise ConfigError(where + _case_errors(errors, len(combos)))

    refs = _references(spec.reference, directory, cases, where)
    _check_plot(spec.plot, cases, where)
    trade = _check_trade(spec.trade, cases, refs, vary, where) if spec.trade else None
    sched = scheduler if scheduler is not None else spec.scheduler
    if sched:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ConfigError(f"{where}scheduler = {sched!r}: dask.distributed is not "
                              "installed; pip install 'sphkit[cluster]'") from None
    procs = processes if processes is not None else spec.processes
    if procs is None:
        procs = available_cores()
    elif procs < 0:
        raise ConfigError(f"{where}processes = {procs}: must be an integer >= 0")
    return Study(spec=spec, path=path, base=base, varied=list(vary), cases=cases,
                 references=refs, output=out, processes=int(procs), scheduler=sched or None,
                 trade=trade)


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _probes(cfg: Config) -> dict[str, ProbeInfo]:
    from sphkit.engine.assembly import build_scene

    setup = build_scene(cfg)
    out = {}
    for pr in setup.probes:
        nd = 0 if pr.points is None else np.asarray(pr.points).ndim
        out[pr.name] = ProbeInfo(pr.name, nd)
    return out


# -- vary / overrides ----------------------------------------------------------------------
def _flat_vary(vary: dict[str, Any], where: str, prefix: str = "") -> dict[str, list[Any]]:
    """Walk nested tables down to lists: ``{scene = {dx = [..]}}`` is ``"scene.dx" = [..]``."""
    out: dict[str, list[Any]] = {}
    for key, value in vary.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flat_vary(value, where, dotted + "."))
        elif isinstance(value, list | tuple):
            if not value:
                raise ConfigError(f"{where}vary.{dotted} = []: must list at least one value")
            out[dotted] = list(value)
        else:
            raise ConfigError(f"{where}vary.{dotted} = {bounded_repr(value)}: must be a list of "
                              f"values (write [{bounded_repr(value)}] for a single value, or "
                              "put it in "
                              "[overrides])")
    if not prefix and not out:
        raise ConfigError(f"{where}vary is empty: give at least one dotted key with a list "
                          "of values, e.g. \"scene.dx\" = [0.01, 0.005]")
    return out


def _flat_overrides(ovr: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables merge into the base (``run = {end_time = 1}`` sets run.end_time only);
    a value under a quoted dotted key (``"materials.sand.rheology" = {...}``) replaces."""
    out: dict[str, Any] = {}
    for key, value in ovr.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and "." not in key:
            out.update(_flat_overrides(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def _overlap(a: str, b: str) -> bool:
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _check_keys(vary: dict[str, list[Any]], ovr: dict[str, Any], where: str) -> None:
    keys = list(vary)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            if _overlap(a, b):
                raise ConfigError(f"{where}vary keys {a!r} and {b!r} overlap: one sets part "
                                  "of the other; vary the whole table, or only its fields")
    for a in keys:
        for b in ovr:
            if _overlap(a, b):
                raise ConfigError(f"{where}{b!r} is both overridden and varied ({a!r}); "
                                  "a varied key takes its values from [vary] only")


def expand(vary: dict[str, list[Any]], mode: str, where: str = "") -> list[dict[str, Any]]:
    """The cases' values: every combination (``product``, first key slowest) or the lists
    side by side (``zip``, all of one length)."""
    keys = list(vary)
    if mode == "zip":
        lengths = {k: len(v) for k, v in vary.items()}
        if len(set(lengths.values())) > 1:
            raise ConfigError(f"{where}mode = 'zip' needs lists of one length; got "
                              + ", ".join(f"{k}: {n}" for k, n in lengths.items())
                              + " (use mode = 'product' for every combination)")
        rows = zip(*vary.values(), strict=True)
    else:
        rows = itertools.product(*vary.values())
    return [dict(zip(keys, row, strict=True)) for row in rows]


def _label(value: Any, short: bool = False) -> str:
    """A value as text: numbers with %g, tables as ``model(k=v, ...)`` (``short``: model)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return f"{value:g}"
    if isinstance(value, str):
        return value
    if isinstance(value, dict):
        head = value.get("model", value.get("name"))
        rest = {k: v for k, v in value.items() if k not in ("model", "name")}
        if head is not None and (short or not rest):
            return str(head)
        inner = ", ".join(f"{k}={_label(v)}" for k, v in rest.items())
        return f"{head}({inner})" if head is not None else "{" + inner + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_label(v) for v in value) + "]"
    return str(value)


def value_label(value: Any) -> str:
    """The text of a varied value as the study's coordinates and tables show it."""
    return _label(value)


def _short_keys(keys: list[str]) -> dict[str, str]:
    def short(k: str) -> str:
        parts = k.split(".")
        if parts[-1] in ("name", "model") and len(parts) > 1:
            return parts[-2]
        return parts[-1]

    shorts = {k: short(k) for k in keys}
    counts = {s: list(shorts.values()).count(s) for s in shorts.values()}
    return {k: (s if counts[s] == 1 else k) for k, s in shorts.items()}


def _case_names(vary: dict[str, list[Any]], combos: list[dict[str, Any]],
                names: list[str] | None, where: str) -> list[str]:
    if names is not None:
        if len(names) != len(combos):
            raise ConfigError(f"{where}names lists {len(names)} names for {len(combos)} cases "
                              f"({'product' if len(vary) > 1 else 'values'} of "
                              + ", ".join(f"{k}: {len(v)}" for k, v in vary.items()) + ")")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"{where}names must be unique; repeated: {dup}")
        bad = [n for n in names if not n.strip()]
        if bad:
            raise ConfigError(f"{where}names: a case name must not be empty")
        return list(names)
    short = _short_keys(list(vary))
    out = []
    for combo in combos:
        out.append(",".join(f"{short[k]}={_label(v, short=True)}" for k, v in combo.items()))
    if len(set(out)) < len(out):  # e.g. two rheologies of one model: use full labels
        out = [",".join(f"{short[k]}={_label(v)}" for k, v in combo.items()) for combo in combos]
    seen: dict[str, int] = {}
    unique = []
    for n in out:
        seen[n] = seen.get(n, 0) + 1
        unique.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return unique


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]+", "_", name).strip("_")[:80] or "case"


def _case_errors(errors: list[tuple[str, dict[str, Any], str]], total: int) -> str:
    by_msg: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    for name, values, msg in errors:
        by_msg.setdefault(msg, []).append((name, values))
    parts = []
    for msg, who in by_msg.items():
        if len(who) == total and total > 1:
            head = f"every case ({total})"
        elif len(who) == 1:
            name, values = who[0]
            vals = ", ".join(f"{k} = {_label(v)}" for k, v in values.items())
            head = f"case {name!r} ({vals})"
        else:
            head = "cases " + ", ".join(repr(n) for n, _ in who)
        parts.append(f"{head}: {msg}")
    return "\n".join(parts)


# -- references ----------------------------------------------------------------------------
def read_csv_table(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV of numbers: ``#`` comment lines anywhere, then one header row of column names,
    then comma-separated rows (blank fields are NaN). Columns in file order."""
    lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
    rows = [ln for ln in lines if ln and not ln.startswith("#")]
    if len(rows) < 3:
        raise ValueError("needs a header row and at least two data rows")
    names = [c.strip() for c in rows[0].split(",")]
    values = []
    for k, row in enumerate(rows[1:], 2):
        cells = [c.strip() for c in row.split(",")]
        if len(cells) != len(names):
            raise ValueError(f"data row {k} has {len(cells)} fields, the header {len(names)}")
        try:
            values.append([float(c) if c else np.nan for c in cells])
        except ValueError:
            raise ValueError(f"data row {k} is not all numbers: {row!r}") from None
    arr = np.asarray(values, dtype=float)
    return {n: arr[:, j] for j, n in enumerate(names)}


def load_reference_data(name: str, directory: str | Path = "."
                        ) -> tuple[dict[str, np.ndarray], str]:
    """A shipped data set by name, or a CSV file relative to ``directory`` (see
    :func:`read_csv_table`); returns its columns and the resolved name or absolute path."""
    from importlib.resources import files

    from sphkit.reference import data

    shipped = data.available()
    if name in shipped:
        p = Path(str(files("sphkit.reference.data") / f"{name}.csv"))
        resolved = name
    else:
        p = Path(name)
        if not p.is_absolute():
            p = Path(directory) / p
        if not p.is_file():
            raise ConfigError(f"reference.data = {name!r}: neither a shipped data set nor a "
                              f"file ({p}).{did_you_mean(name, shipped)} Shipped: "
                              f"{', '.join(shipped)}")
        resolved = str(p.resolve())
    try:
        return read_csv_table(p), resolved
    except (ValueError, OSError) as exc:
        raise ConfigError(f"reference.data = {name!r}: cannot read {p}: {exc}") from None


def references_from_specs(specs: list[dict[str, Any]], directory: str | Path = "."
                          ) -> list[Reference]:
    """Resolve reference tables (as written, or as :meth:`Reference.spec` stored them).

    Probes and case names are not checked here (see :func:`load_study`)."""
    out = []
    for i, raw in enumerate(specs):
        where = "reference" if len(specs) == 1 else f"reference.{i}"
        out.append(_one_reference(raw, directory, where))
    return out


def _one_reference(raw: Any, directory: str | Path, where: str) -> Reference:
    if not isinstance(raw, dict) or sum(k in raw for k in ("data", "case", "exact")) != 1:
        raise ConfigError(f"{where} = {bounded_repr(raw)}: must be a table with one of "
                          "data = <shipped name or CSV path> and probe = <probe>, "
                          "case = <case name>, or "
                          "exact = <exact solution>")
    if "exact" in raw:
        return _exact_reference(raw, where)
    model: type[BaseModel] = DataReference if "data" in raw else CaseReference
    try:
        r = model.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where, model, None)) from None
    if r.transform is not None:
        try:
            resolve_transform(r.transform)
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None
    if isinstance(r, DataReference):
        arr, resolved = load_reference_data(r.data, directory)
        cols = list(arr)
        x_name = r.x or cols[0]
        y_name = r.y or (cols[1] if len(cols) > 1 else None)
        for key, col in (("x", x_name), ("y", y_name)):
            if col not in cols:
                raise ConfigError(f"{where}.{key} = {col!r}: no such column in {r.data!r}."
                                  f"{did_you_mean(str(col), cols)} Columns: {', '.join(cols)}")
        x = np.asarray(arr[x_name], dtype=float)
        y = np.asarray(arr[y_name], dtype=float)
        keep = np.isfinite(x) & np.isfinite(y)
        if r.x_range is not None:
            lo, hi = r.x_range
            if lo > hi:
                raise ConfigError(f"{where}.x_range = {list(r.x_range)}: lo must be <= hi")
            keep &= (x >= lo) & (x <= hi)
        if keep.sum() < 2:
            raise ConfigError(f"{where}: fewer than two data points of {r.data!r} are finite "
                              "and inside x_range")
        order = np.argsort(x[keep], kind="stable")
        stem = Path(r.data).stem
        label = r.label or (f"{r.probe} vs {stem}"
                            + (f" at t={r.time:g} s" if r.time is not None else ""))
        return Reference(kind="data", label=label, probe=r.probe, time=r.time,
                         transform=r.transform, data=resolved, x_name=x_name, y_name=y_name,
                         x_range=r.x_range, x=x[keep][order], y=y[keep][order])
    assert isinstance(r, CaseReference)
    label = r.label or (f"{r.probe or '*'} vs case {r.case}"
                        + (f" at t={r.time:g} s" if r.time is not None else ""))
    return Reference(kind="case", label=label, probe=r.probe or "", time=r.time,
                     transform=r.transform, case=r.case)


def _exact_reference(raw: dict[str, Any], where: str) -> Reference:
    from sphkit.study.exact import SOLUTIONS

    try:
        r = ExactReference.model_validate(raw)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, where, ExactReference, None)) from None
    if r.exact not in SOLUTIONS:
        raise ConfigError(f"{where}.exact = {r.exact!r}: unknown exact solution."
                          f"{did_you_mean(r.exact, SOLUTIONS)} Known: {', '.join(SOLUTIONS)}")
    sol = SOLUTIONS[r.exact]
    if r.time is not None and sol.form == "series":
        raise ConfigError(f"{where}.time = {r.time}: {r.exact!r} compares a whole time "
                          "series; drop time")
    probe = r.probe or sol.probe
    label = r.label or (f"{probe} vs {r.exact}" + (f" at t={r.time:g} s" if r.time is not None
                                                   else ""))
    return Reference(kind="exact", label=label, probe=probe, time=r.time, exact=r.exact)


def _check_exact(ref: Reference, cases: list[Case], where: str) -> None:
    """Every case must be one the exact solution applies to (scene, rheology, forcing)."""
    from sphkit.study.exact import SOLUTIONS, NoExactSolutionError

    sol = SOLUTIONS[str(ref.exact)]
    bad: dict[str, list[str]] = {}
    for c in cases:
        if c.config is None:
            continue
        try:
            sol.check(c.config)
        except NoExactSolutionError as exc:
            bad.setdefault(str(exc), []).append(c.name)
    if bad:
        msg, who = next(iter(bad.items()))
        whom = "every case" if len(who) == len(cases) else "cases " + ", ".join(map(repr, who))
        raise ConfigError(f"{where}exact = {ref.exact!r} ({whom}): {msg}. Exact solutions: "
                          + "; ".join(f"{s.name} ({', '.join(s.scenes)})"
                                      for s in SOLUTIONS.values()))


def _references(raw: dict[str, Any] | list[dict[str, Any]] | None, directory: Path,
                cases: list[Case], where: str) -> list[Reference]:
    if raw is None:
        return []
    specs = raw if isinstance(raw, list) else [raw]
    try:
        refs = references_from_specs(specs, directory)
    except ConfigError as exc:
        raise ConfigError(where + str(exc)) from None
    names = [c.name for c in cases]
    common = set.intersection(*(set(c.probes) for c in cases))
    out: list[Reference] = []
    for i, ref in enumerate(refs):
        at = "reference" if len(refs) == 1 else f"reference.{i}"
        if ref.kind == "exact":
            _check_exact(ref, cases, f"{where}{at}.")
        if ref.kind == "case" and ref.case not in names:
            raise ConfigError(f"{where}{at}.case = {ref.case!r}: no case of that name."
                              f"{did_you_mean(str(ref.case), names)} Cases: "
                              f"{', '.join(names)}")
        probes = [ref.probe] if ref.probe else sorted(common)
        for probe in probes:
            if probe not in common:
                lacking = [c.name for c in cases if probe not in c.probes]
                raise ConfigError(
                    f"{where}{at}.probe = {probe!r}: not a probe of "
                    + (f"cases {', '.join(map(repr, lacking))}" if len(lacking) < len(cases)
                       else f"scene {cases[0].raw['scene'].get('name')!r}") + "."
                    + did_you_mean(probe, common)
                    + f" Probes: {', '.join(sorted(common)) or '(none)'}")
            info = cases[0].probes[probe]
            if ref.time is not None:
                if not info.vector:
                    raise ConfigError(f"{where}{at}.time = {ref.time}: probe {probe!r} is a "
                                      "scalar series; time selects the profile of a vector "
                                      "probe (drop time to compare the whole series)")
                late = [c.name for c in cases if ref.time > c.end_time * (1 + 1e-9)]
                if late:
                    raise ConfigError(f"{where}{at}.time = {ref.time} s is after "
                                      f"run.end_time of cases {', '.join(map(repr, late))}")
            if ref.kind == "exact" and info.vector != _exact_vector(ref):
                raise ConfigError(f"{where}{at}.probe = {probe!r}: exact = {ref.exact!r} "
                                  f"compares a {'vector' if not info.vector else 'scalar'} "
                                  f"probe, and {probe!r} is a "
                                  f"{'vector' if info.vector else 'scalar'} probe")
            if ref.kind == "data" and info.vector:
                if ref.time is None:
                    raise ConfigError(f"{where}{at}: probe {probe!r} is a vector probe; "
                                      "give time = <s> to compare its profile at that time")
                if info.point_ndim != 1:
                    raise ConfigError(f"{where}{at}.probe = {probe!r}: its points are (x, y) "
                                      "pairs; data can be compared only with probes over x")
            if ref.probe:
                out.append(ref)
            else:
                label = ref.label.replace("* vs", f"{probe} vs", 1)
                out.append(Reference(kind="case", label=label, probe=probe, time=ref.time,
                                     transform=ref.transform, case=ref.case))
    labels = [r.label for r in out]
    dup = sorted({n for n in labels if labels.count(n) > 1})
    if dup:
        raise ConfigError(f"{where}reference labels must be unique; repeated: {dup} "
                          "(give label = ... to tell them apart)")
    return out


def _exact_vector(ref: Reference) -> bool:
    from sphkit.study.exact import SOLUTIONS

    return SOLUTIONS[str(ref.exact)].vector


def _check_trade(trade: TradeSpec, cases: list[Case], refs: list[Reference],
                 vary: dict[str, list[Any]], where: str) -> TradeSpec:
    """Check the [trade] table against the study before anything runs; returns it with the
    error quantity filled in."""
    conv = trade.convergence
    if conv is not None:
        if conv.by not in vary:
            raise ConfigError(f"{where}trade.convergence.by = {conv.by!r}: not a varied key."
                              f"{did_you_mean(conv.by, list(vary))} Varied: {', '.join(vary)}")
        bad = [v for v in vary[conv.by] if isinstance(v, bool)
               or not isinstance(v, int | float) or not v > 0]
        if bad:
            raise ConfigError(f"{where}trade.convergence.by = {conv.by!r}: its values must be "
                              f"positive numbers (a resolution h); got {bounded_repr(bad)}")
        common = set.intersection(*(set(c.probes) for c in cases))
        if conv.probe not in common:
            raise ConfigError(f"{where}trade.convergence.probe = {conv.probe!r}: not a probe "
                              f"of every case.{did_you_mean(conv.probe, common)} Probes: "
                              f"{', '.join(sorted(common))}")
        if cases[0].probes[conv.probe].vector:
            raise ConfigError(f"{where}trade.convergence.probe = {conv.probe!r}: a vector "
                              "probe; Richardson extrapolation takes a scalar probe")
        late = [c.name for c in cases if conv.time is not None
                and conv.time > c.end_time * (1 + 1e-9)]
        if late:
            raise ConfigError(f"{where}trade.convergence.time = {conv.time} s is after "
                              f"run.end_time of cases {', '.join(map(repr, late))}")
        others = [k for k in vary if k != conv.by]
        groups: dict[str, set[str]] = {}
        for c in cases:
            key = ", ".join(f"{k} = {_label(c.values[k])}" for k in others) or "all cases"
            groups.setdefault(key, set()).add(_label(c.values[conv.by]))
        few = {k: sorted(v) for k, v in groups.items() if len(v) < 3}
        if few:
            k, v = next(iter(few.items()))
            raise ConfigError(f"{where}trade.convergence: an observed order needs at least "
                              f"three resolutions ({conv.by}) per group; {k} has {len(v)}: "
                              f"{', '.join(v)}")
    diags = _diagnostics_of(cases) if _needs_diagnostics(trade, refs, conv) else []
    known = known_quantities([r.label for r in refs], diags, conv is not None)
    error = trade.error
    if error is None:
        if refs:
            error = f"{refs[0].label} eL2"
        elif conv is not None:
            error = RICHARDSON
        else:
            raise ConfigError(f"{where}trade: no error to trade against cost: give a "
                              "reference, trade.convergence, or trade.error = <quantity>")
    error = resolve_quantity(error, known, f"{where}trade.error")
    if error.rsplit(" ", 1)[-1] in LARGER_IS_BETTER:
        raise ConfigError(f"{where}trade.error = {error!r}: larger is better for that "
                          "quantity; the error axis needs smaller-is-better (eL2, RMSE, MAE, "
                          "NRMSE, a diagnostic, or richardson_error)")
    parse_bounds(trade.bounds, known, f"{where}trade.bounds")
    return trade.model_copy(update={"error": error})


def _needs_diagnostics(trade: TradeSpec, refs: list[Reference],
                       conv: ConvergenceSpec | None) -> bool:
    """Whether the bounds or the error name something that is not a reference statistic,
    a cost or the convergence error (then the scheme's diagnostics are looked up)."""
    known = known_quantities([r.label for r in refs], (), conv is not None)
    try:
        parse_bounds(trade.bounds, known)
        if trade.error is not None:
            resolve_quantity(trade.error, known, "trade.error")
    except ConfigError:
        return True
    return False


def _diagnostics_of(cases: list[Case]) -> list[str]:
    """The per-frame diagnostics the cases' schemes record: for the first case of each
    scheme, the scheme is assembled and initialised (no step is taken) and asked for them."""
    from sphkit.engine.assembly import assemble

    names: set[str] = set()
    seen: set[str] = set()
    for case in cases:
        if case.config is None or case.config.scheme.name in seen:
            continue
        seen.add(case.config.scheme.name)
        try:
            sim = assemble(case.config)
            sim.scheme.initialise()
            names.update(sim.scheme.diagnostics())
        except SphkitError:
            continue
    return sorted(names)


def _check_plot(plot: PlotSpec, cases: list[Case], where: str) -> None:
    common = set.intersection(*(set(c.probes) for c in cases))
    for p in plot.probes or []:
        if p not in common:
            raise ConfigError(f"{where}plot.probes: {p!r} is not a probe of every case."
                              f"{did_you_mean(p, common)} Probes: {', '.join(sorted(common))}")


__all__ = ["CaseInfo", "CaseReference", "ConvergenceSpec", "DataReference", "ExactReference",
           "PlotSpec", "TradeSpec", "ProbeInfo", "Reference",
           "Study", "StudySpec", "Case", "TransformFn", "case_dir", "expand",
           "load_reference_data", "load_study", "read_csv_table", "references_from_specs",
           "resolve_transform", "study_from_dict", "value_label"]
