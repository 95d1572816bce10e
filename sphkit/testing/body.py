"""The body kit: named checks of a rigid-body plugin's ``advance``.

The body is constructed as the body stage does, ``BodyCls(options, sim, mass, centroid)``,
with ``sim`` an assembled (not stepped) hydrostatic tank whose gravity the check chooses,
and advanced by hand with a prescribed fluid force. Mass in kg per m of width, forces in
N/m, times in s, velocities in m/s.

=============================  ==============================================================
check                          what is asserted
=============================  ==============================================================
options_name_a_body            ``Options`` has the ``body`` field (the scene block it moves)
advance_finite                 ``advance`` returns a finite float array of shape (2,), equal
                               to ``body.velocity``; ``displacement`` finite, shape (2,)
displacement_integrates        the displacement equals the sum of v dt over the steps (the
                               body stage moves the particles by v dt), to 1e-12 relative
follows_prescription           (when a prescription is given) the displacement at each step's
                               end equals ``prescription(t)`` to 1e-12 relative
rest_without_force             (free bodies) no gravity, zero force: the velocity stays 0
no_climb_against_gravity       (free bodies) gravity on, zero force, at rest at t = 0: the
                               power of gravity stays >= 0 (v . g >= 0) and the body moves
=============================  ==============================================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from sphkit.api.plugins import Body

from ._common import (
    Check,
    as_params,
    assemble_config,
    cached,
    metadata_check,
    options_checks,
    registry_with,
    xfail_marks,
)

#: time step (s) and number of steps of the body runs
DT = 1.0e-3
STEPS = 50
MASS = 2.0  # kg/m
CENTROID = (0.05, 0.05)  # m
GRAVITY = 9.81


def _body_check_functions(cls: type[Body], options: Mapping[str, Any],
                          prescription: Callable[[float], np.ndarray] | None,
                          free: bool) -> list[Check]:
    opts = dict(options)
    registry = cached(lambda: registry_with(cls))

    def sim(gravity: tuple[float, float]) -> Any:
        return assemble_config({
            "scene": {"name": "hydrostatic_tank", "width": 0.1, "depth": 0.1, "dx": 0.01},
            "materials": [{"name": "water", "density": 1000.0}],
            "gravity": list(gravity)}, registry())

    with_g = cached(lambda: sim((0.0, -GRAVITY)))
    no_g = cached(lambda: sim((0.0, 0.0)))

    def make(s: Any) -> Body:
        return cls(cls.Options.model_validate(opts), s, MASS, np.array(CENTROID))

    def run(s: Any, force: np.ndarray | None = None
            ) -> tuple[Body, list[np.ndarray], list[np.ndarray]]:
        body = make(s)
        f = np.zeros(2) if force is None else force
        vs, ds = [], []
        for k in range(STEPS):
            v = body.advance(k * DT, DT, f.copy())
            vs.append(np.array(v, dtype=float, copy=True))
            ds.append(np.array(body.displacement, dtype=float, copy=True))
        return body, vs, ds

    def options_name_a_body() -> None:
        assert "body" in cls.Options.model_fields, (
            f"{cls.name}: Options needs a 'body' field naming the scene body block it moves")

    def advance_finite() -> None:
        body = make(with_g())
        for k in range(STEPS):
            v = body.advance(k * DT, DT, np.zeros(2))
            arr = np.asarray(v)
            assert arr.shape == (2,) and np.issubdtype(arr.dtype, np.floating), \
                f"{cls.name}: advance returned {v!r}, need a float array of shape (2,)"
            assert np.isfinite(arr).all(), f"{cls.name}: advance returned {v!r} at step {k}"
            assert np.array_equal(arr, np.asarray(body.velocity)), \
                f"{cls.name}: advance returned {v!r} but body.velocity is {body.velocity!r}"
            d = np.asarray(body.displacement)
            assert d.shape == (2,) and np.isfinite(d).all(), \
                f"{cls.name}: displacement {body.displacement!r} (need finite, shape (2,))"

    def displacement_integrates() -> None:
        _, vs, ds = run(with_g())
        path = np.cumsum(np.array(vs) * DT, axis=0)
        scale = max(float(np.abs(path).max()), float(np.abs(ds).max()), 1e-300)
        err = np.abs(np.array(ds) - path).max()
        assert err <= 1e-12 * scale + 1e-300, (
            f"{cls.name}: after {STEPS} steps the displacement is {ds[-1].tolist()} m but the "
            f"velocities it returned integrate to {path[-1].tolist()} m (the body stage moves "
            "the particles by v dt)")

    def follows_prescription() -> None:
        _, _, ds = run(with_g())
        want = np.array([np.asarray(prescription((k + 1) * DT), float) for k in range(STEPS)])
        scale = max(float(np.abs(want).max()), 1e-300)
        err = np.abs(np.array(ds) - want).max(axis=1)
        k = int(np.argmax(err))
        assert err[k] <= 1e-12 * scale, (
            f"{cls.name}: at t = {(k + 1) * DT:g} s the displacement is {ds[k].tolist()} m, "
            f"the prescription {want[k].tolist()} m")

    def rest_without_force() -> None:
        _, vs, ds = run(no_g())
        vmax = float(np.abs(vs).max())
        assert vmax == 0.0 and float(np.abs(ds).max()) == 0.0, (
            f"{cls.name}: without gravity and fluid force a body at rest moved: speed up to "
            f"{vmax:.3g} m/s, displacement {ds[-1].tolist()} m")

    def no_climb_against_gravity() -> None:
        s = with_g()
        _, vs, ds = run(s)
        g = np.asarray(s.gravity, float)
        power = np.array(vs) @ g
        assert np.all(power >= 0.0), (
            f"{cls.name}: released at rest with no fluid force, the body moves against "
            f"gravity: v . g = {power.min():.3g} m^2/s^3 < 0")
        assert float(np.abs(ds[-1]).max()) > 0.0 or free is False, (
            f"{cls.name}: released at rest under gravity with no fluid force, the body never "
            "moved (declare it not free if it is held)")

    checks: list[Check] = [metadata_check(cls, "body"), *options_checks(cls, opts),
                           ("options_name_a_body", options_name_a_body),
                           ("advance_finite", advance_finite),
                           ("displacement_integrates", displacement_integrates)]
    if prescription is not None:
        checks.append(("follows_prescription", follows_prescription))
    if free:
        checks += [("rest_without_force", rest_without_force),
                   ("no_climb_against_gravity", no_climb_against_gravity)]
    return checks


def body_checks(body_cls: type[Body], options: Mapping[str, Any],
                prescription: Callable[[float], np.ndarray] | None = None,
                free: bool | None = None, label: str | None = None,
                xfail: Mapping[str, str] | None = None) -> list[Any]:
    """The conformance checks of a body plugin, as ``pytest.param`` objects.

    ``options`` is a valid ``[[bodies]]`` table without ``name`` (it must include ``body``).
    ``prescription(t) -> displacement`` (m, shape (2,)), for a body whose motion is
    prescribed, is checked at each step's end. ``free`` (default: no prescription) says the
    body moves only under gravity and the fluid force, which adds the rest and gravity checks.
    """
    label = label or body_cls.name or body_cls.__qualname__
    if free is None:
        free = prescription is None
    return as_params(label, _body_check_functions(body_cls, options, prescription, free),
                     xfail_marks(xfail))
