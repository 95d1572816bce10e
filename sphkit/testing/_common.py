"""What the per-kind kits share: strict calls, option-model checks, the pytest wrapping, a
registry holding the plugin under test, and a small stepping loop.

Nothing here imports the engine, numba, scipy or xarray at import time.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ValidationError

from sphkit.api.errors import InstabilityError
from sphkit.api.plugins import Options, Plugin

if TYPE_CHECKING:  # pragma: no cover
    from sphkit.api.state import Simulation
    from sphkit.engine.config import Config
    from sphkit.engine.registry import Registry

#: relative slack allowed for rounding in ordering and bound checks
_ROUND = 1e-12

Check = tuple[str, Callable[[], None]]


def strict_call(fn: Callable[..., Any], *args: Any) -> Any:
    """Call ``fn`` with every Python warning and every numpy floating-point issue an error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            return fn(*args)


def as_params(label: str, checks: Iterable[Check], marks: Mapping[str, Any] | None = None
              ) -> list[Any]:
    """``pytest.param(fn, id="<label>-<name>")`` for each named check (pytest imported here).

    ``marks`` maps a check name to pytest marks for that case (e.g. an xfail)."""
    import pytest

    marks = marks or {}
    return [pytest.param(fn, id=f"{label}-{name}", marks=marks.get(name, ()))
            for name, fn in checks]


def xfail_marks(xfail: Mapping[str, str] | None) -> dict[str, Any]:
    """``xfail(strict=True, reason=...)`` marks by check name (pytest imported here)."""
    if not xfail:
        return {}
    import pytest

    return {name: pytest.mark.xfail(strict=True, reason=why) for name, why in xfail.items()}


# -- option models ---------------------------------------------------------------------------
def field_keys(model: type[BaseModel], name: str) -> set[str]:
    """The keys a field is accepted under: its name and its alias."""
    info = model.model_fields[name]
    return {name} | ({info.alias} if info.alias else set())


def loc_names(exc: ValidationError) -> set[str]:
    """Every location part named by a pydantic error."""
    return {str(p) for err in exc.errors() for p in err["loc"]}


def bounds(info: Any) -> dict[str, float]:
    """Numeric constraints (gt, ge, lt, le) of a pydantic field."""
    found: dict[str, float] = {}
    for meta in info.metadata:
        for key in ("gt", "ge", "lt", "le"):
            value = getattr(meta, key, None)
            if isinstance(value, int | float) and not isinstance(value, bool):
                found[key] = float(value)
    return found


def violations(limits: dict[str, float]) -> list[float]:
    """Values that break each bound."""
    out = []
    for key, v in limits.items():
        step = max(1.0, abs(v))
        if key == "gt":
            out += [v, v - step]
        elif key == "ge":
            out.append(v - step)
        elif key == "lt":
            out += [v, v + step]
        else:
            out.append(v + step)
    return out


def accepts_float(info: Any) -> bool:
    """Whether a field's annotation admits a float."""
    ann = info.annotation
    return ann is float or "float" in str(ann)


def without(example: Mapping[str, Any], model: type[BaseModel], name: str) -> dict[str, Any]:
    """The example without the field ``name`` under any of its keys (name or alias)."""
    keys = field_keys(model, name)
    return {k: v for k, v in example.items() if k not in keys}


def metadata_check(cls: type[Plugin], kind: str) -> Check:
    """name, description and citation non-empty strings, the right kind, Options a model."""

    def metadata() -> None:
        for attr in ("name", "description", "citation"):
            value = getattr(cls, attr, "")
            assert isinstance(value, str) and value.strip(), \
                f"{cls.__qualname__}.{attr} must be a non-empty string"
        assert cls.kind == kind, f"{cls.__qualname__}.kind is {cls.kind!r}, expected {kind!r}"
        assert isinstance(cls.Options, type) and issubclass(cls.Options, Options), \
            f"{cls.name}: Options must subclass sphkit.api.plugins.Options"

    return ("metadata", metadata)


def options_checks(cls: type[Plugin], example: Mapping[str, Any]) -> list[Check]:
    """Every option described; the example valid; unknown keys, out-of-bound numbers and
    nan / inf rejected with an error naming the field."""
    opts = cls.Options
    example = dict(example)

    def options_documented() -> None:
        missing = [n for n, info in opts.model_fields.items() if not info.description]
        assert not missing, (f"{cls.name}: every option needs description= (with its unit); "
                             f"missing for {', '.join(missing)}")

    def example_options_valid() -> None:
        try:
            opts.model_validate(example)
        except ValidationError as exc:
            raise AssertionError(f"{cls.name}: example options {example!r} do not "
                                 f"validate:\n{exc}") from exc

    def options_forbid_unknown_keys() -> None:
        key = "not_an_option_of_" + cls.name
        try:
            opts.model_validate({**example, key: 1.0})
        except ValidationError as exc:
            assert key in loc_names(exc), f"{cls.name}: the error does not name {key!r}"
            return
        raise AssertionError(f"{cls.name}: Options accepted an unknown key {key!r}")

    def options_reject_out_of_range() -> None:
        for name, info in opts.model_fields.items():
            for bad in violations(bounds(info)):
                try:
                    opts.model_validate({**without(example, opts, name), name: bad})
                except ValidationError as exc:
                    assert field_keys(opts, name) & loc_names(exc), (
                        f"{cls.name}: {name} = {bad!r} was rejected, but the error does not "
                        f"name the field:\n{exc}")
                    continue
                raise AssertionError(f"{cls.name}: {name} = {bad!r} breaks the field's "
                                     f"declared bounds {bounds(info)} but was accepted")

    def options_reject_nan() -> None:
        accepted = []
        for name, info in opts.model_fields.items():
            if not accepts_float(info):
                continue
            for bad in (math.nan, math.inf):
                try:
                    opts.model_validate({**without(example, opts, name), name: bad})
                except ValidationError:
                    continue
                accepted.append(f"{name} = {bad!r}")
        assert not accepted, (f"{cls.name}: accepted {', '.join(accepted)}; use "
                              "Field(allow_inf_nan=False)")

    return [("options_documented", options_documented),
            ("example_options_valid", example_options_valid),
            ("options_forbid_unknown_keys", options_forbid_unknown_keys),
            ("options_reject_out_of_range", options_reject_out_of_range),
            ("options_reject_nan", options_reject_nan)]


# -- configs and simulations -----------------------------------------------------------------
def registry_with(*classes: type[Plugin]) -> Registry:
    """A registry of every installed plugin, with ``classes`` added (each replacing an
    installed plugin of the same kind and name, e.g. a subclass under test)."""
    from sphkit.engine.registry import Registry, get_registry

    own = {(c.kind, c.name) for c in classes}
    reg = Registry()
    for entry in get_registry().entries():
        if (entry.kind, entry.name) not in own:
            reg.add(entry.cls)
    for cls in classes:
        reg.add(cls)
    return reg


def make_config(raw: dict[str, Any], registry: Registry) -> Config:
    """Validate a config dict (``run`` filled in when absent) against ``registry``."""
    from sphkit.engine.config import validate_config

    raw = {"run": {"end_time": 1.0, "output_interval": 1.0, "progress": False}, **raw}
    return validate_config(raw, registry=registry)


def assemble_config(raw: dict[str, Any], registry: Registry) -> Simulation:
    """Assemble (nothing stepped) a simulation from a config dict."""
    from sphkit.engine.assembly import assemble

    return assemble(make_config(raw, registry), registry=registry)


def advance(sim: Simulation, t_end: float = math.inf, steps: int | None = None,
            max_steps: int = 5000) -> int:
    """Step ``sim`` with its scheme's own time step until ``t_end`` (s) or for ``steps``
    steps: the runner's loop without output. Raises AssertionError when a time step is not
    finite and positive, the state stops being finite, or ``t_end`` needs more than
    ``max_steps`` steps, or the scheme refuses its own step (InstabilityError: the time step
    collapsed). Returns the number of steps taken."""
    scheme = sim.scheme
    ps = sim.particles
    name = sim.config.scheme.name
    n = 0
    dt = math.nan
    while sim.t < t_end * (1.0 - 1e-12) and (steps is None or n < steps):
        assert n < max_steps, (f"{name}: {max_steps} steps reached only t = {sim.t:.6g} s of "
                               f"{t_end:.6g} s (the time step collapsed to {dt:.3g} s)")
        try:
            dt = float(scheme.time_step())
        except InstabilityError as exc:  # e.g. the time-step floor: the step collapsed
            raise AssertionError(f"{name}: {exc}") from exc
        assert math.isfinite(dt) and dt > 0.0, \
            f"{name}: time_step() returned {dt!r} at t = {sim.t:.6g} s"
        dt = min(dt, t_end - sim.t)
        scheme.step(dt)
        sim.t += dt
        sim.step += 1
        n += 1
        for field in ("pos", "vel", "rho", "p"):
            arr = ps.fields[field]
            assert np.isfinite(arr).all(), \
                f"{name}: {field} not finite after step {sim.step} (t = {sim.t:.6g} s)"
    return n


def cached(fn: Callable[[], Any]) -> Callable[[], Any]:
    """A zero-argument function evaluated once (several checks share one simulation); a
    failure is remembered and raised again, so a broken run is not repeated per check."""
    box: list[Any] = []

    def get() -> Any:
        if not box:
            try:
                box.append((True, fn()))
            except Exception as exc:  # noqa: BLE001 - re-raised for every caller
                box.append((False, exc))
        ok, value = box[0]
        if not ok:
            raise value
        return value

    return get
