"""The probe kit: named checks of a probe plugin (``[[probes]]`` tables).

The probe is made as a run makes it, ``ProbeCls(options, context, where)``, against the kit's
tank: water at rest in [0, 0.1] m x [0, 0.1] m (dx 0.01 m, hydrostatic pressure, walls of
``dummy_particles`` left, bottom and right, the domain about [-0.04, 0.14] x [-0.04, 0.26] m),
assembled and initialised, never stepped. ``options`` must be valid there, e.g. points
inside the water.

=============================  ==============================================================
check                          what is asserted
=============================  ==============================================================
metadata, options_*            as every kit (name, description, citation; options described,
                               unknown keys, out-of-range numbers and NaN refused)
describes_itself               ``units`` and ``long_name`` non-empty strings; ``points`` None
                               or finite, shape (k, 2) or (k,)
sample_shape                   ``sample`` gives a float for a scalar probe, else a float
                               array of one value per point, finite somewhere
reads_declared                 ``sample`` works on a snapshot that holds only the fields
                               ``reads()`` declares (a run's snapshots hold no others)
snapshot_untouched             ``sample`` writes to no array of the snapshot (they are the
                               run's data), and two calls give the same value
=============================  ==============================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sphkit.api.probes import ProbePlugin, Snapshot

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

#: the kit's tank: water at rest, m
TANK = {"name": "hydrostatic_tank", "width": 0.1, "depth": 0.1, "dx": 0.01}


def _probe_check_functions(cls: type[ProbePlugin], options: Mapping[str, Any]) -> list[Check]:
    opts = dict(options)

    def build() -> tuple[Any, ProbePlugin]:
        from sphkit.engine.assembly import fields_of
        from sphkit.engine.probes import probe_context

        sim = assemble_config({"scene": dict(TANK), "materials": [
            {"name": "water", "density": 1000.0}]}, registry_with(cls))
        sim.scheme.initialise()
        ctx = probe_context(sim.config, sim.setup, fields_of(sim.config, sim.needs))
        return sim, cls(cls.Options.model_validate(opts), ctx, f"probes.{cls.name}")

    made = cached(build)

    def snapshot(probe: ProbePlugin, frozen: bool) -> Snapshot:
        from sphkit.engine.probes import snapshot_from_sim

        snap = snapshot_from_sim(made()[0], probe.reads())
        if frozen:
            for arr in (snap.pos, snap.kind, snap.mass, snap.rho, *snap.fields.values()):
                arr.flags.writeable = False
        return snap

    def describes_itself() -> None:
        _, probe = made()
        for attr in ("units", "long_name"):
            value = getattr(probe, attr)
            assert isinstance(value, str) and value.strip(), \
                f"{cls.name}: {attr} must be a non-empty string, got {value!r}"
        pts = probe.points
        if pts is not None:
            arr = np.asarray(pts, dtype=float)
            assert arr.ndim in (1, 2) and (arr.ndim == 1 or arr.shape[1] == 2) and len(arr), \
                f"{cls.name}: points must have shape (k, 2) or (k,), got {arr.shape}"
            assert np.isfinite(arr).all(), f"{cls.name}: points not finite: {arr.tolist()}"

    def sample_shape() -> None:
        _, probe = made()
        value = probe.sample(snapshot(probe, frozen=False))
        if probe.points is None:
            assert isinstance(value, float | np.floating), \
                f"{cls.name}: a scalar probe (points None) must sample a float, got {value!r}"
            assert np.isfinite(value), f"{cls.name}: sampled {value!r} in the kit's tank"
        else:
            arr = np.asarray(value)
            n = len(np.asarray(probe.points))
            assert arr.shape == (n,) and np.issubdtype(arr.dtype, np.floating), \
                f"{cls.name}: sampled shape {arr.shape}, need ({n},) floats (one per point)"
            assert np.isfinite(arr).any(), f"{cls.name}: every value NaN in the kit's tank"

    def reads_declared() -> None:
        _, probe = made()
        try:
            probe.sample(snapshot(probe, frozen=False))
        except KeyError as exc:
            raise AssertionError(f"{cls.name}: sample read the field {exc} that reads() "
                                 f"does not declare ({probe.reads()})") from None

    def snapshot_untouched() -> None:
        _, probe = made()
        snap = snapshot(probe, frozen=True)
        try:
            first = probe.sample(snap)
        except ValueError as exc:
            if "read-only" in str(exc):
                raise AssertionError(f"{cls.name}: sample writes to the snapshot's arrays "
                                     f"({exc})") from None
            raise
        again = probe.sample(snap)
        np.testing.assert_array_equal(np.asarray(first), np.asarray(again),
                                      err_msg=f"{cls.name}: two samples of one snapshot differ")

    return [metadata_check(cls, "probe"), *options_checks(cls, opts),
            ("describes_itself", describes_itself), ("sample_shape", sample_shape),
            ("reads_declared", reads_declared), ("snapshot_untouched", snapshot_untouched)]


def probe_checks(probe_cls: type[ProbePlugin], options: Mapping[str, Any] | None = None,
                 label: str | None = None, xfail: Mapping[str, str] | None = None
                 ) -> list[Any]:
    """The conformance checks of a probe plugin, as ``pytest.param`` objects.

    ``options`` is a valid ``[[probes]]`` table without ``name`` and ``type``, placed in the
    kit's tank (:data:`TANK`); default: the class's ``example_options``.
    """
    label = label or probe_cls.name or probe_cls.__qualname__
    opts = dict(probe_cls.example_options if options is None else options)
    return as_params(label, _probe_check_functions(probe_cls, opts), xfail_marks(xfail))
