"""Config probes (``[[probes]]``) made into the run's probes, and the snapshots they read.

:func:`config_probes` instantiates each probe plugin against the scene (its domain, the
run's fields) and refuses a name that a scene probe already records, before anything is
allocated. Each becomes a :class:`ConfigProbe`, which the run writes and samples exactly as
it does a scene's probes (same ``probe_time`` series, units and long_name). A snapshot of the
particle state in id order is what a probe plugin reads: :func:`snapshot_from_sim` during a
run, :mod:`sphkit.engine.probe_replay` from a saved frame, so both give the same numbers.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from sphkit.api.errors import ConfigError
from sphkit.api.plugins import SceneSetup
from sphkit.api.probes import PROBE_FIELDS, Probe, ProbeContext, ProbePlugin, Snapshot
from sphkit.api.state import Simulation
from sphkit.engine.config import Config, ProbeChoice
from sphkit.engine.output import FRAME_VARS


def probe_context(config: Config, setup: SceneSetup, fields: Iterable[str]) -> ProbeContext:
    """The context of this config's probes: the scene's domain and periodicity, dx, h, the
    kernel and the output names of ``fields`` (the run's allocated particle fields)."""
    have = set(fields)
    names = tuple(k for k in PROBE_FIELDS if FRAME_VARS[k][0] in have)
    return ProbeContext(domain=setup.domain, periodic=setup.periodic, dx=setup.dx,
                        h=config.kernel.h_over_dx * setup.dx, kernel=config.kernel.cls,
                        fields=names)


def make_probes(choices: Iterable[ProbeChoice], context: ProbeContext,
                taken: Iterable[str] = ()) -> list[ConfigProbe]:
    """One :class:`ConfigProbe` per choice; a name among ``taken`` (the scene's probes) or
    repeated is an error naming both."""
    taken = list(taken)
    out: list[ConfigProbe] = []
    for choice in choices:
        where = f"probes.{choice.variable}"
        if choice.variable in taken:
            raise ConfigError(
                f"{where}.name = {choice.variable!r}: the scene already records a probe of "
                f"that name (scene probes: {', '.join(taken)}); choose another name")
        if choice.variable in (p.name for p in out):
            raise ConfigError(f"{where}.name = {choice.variable!r}: repeated; probe names "
                              "must be unique")
        plugin = choice.cls(choice.options, context, where)
        out.append(ConfigProbe(plugin, choice.variable))
    return out


def config_probes(config: Config, setup: SceneSetup, fields: Iterable[str]) -> list[Probe]:
    """The run's probes made from ``config.probes`` (empty without ``[[probes]]``)."""
    if not config.probes:
        return []
    ctx = probe_context(config, setup, fields)
    return list(make_probes(config.probes, ctx, [p.name for p in setup.probes]))


def check_unique_names(probes: Iterable[Probe], mine: Iterable[str]) -> None:
    """Refuse a ``[[probes]]`` name (among ``mine``) that another probe of the run (the
    scene's, or one the body stage adds, e.g. ``prism_force_x``) also records."""
    names = [p.name for p in probes]
    for name in mine:
        if names.count(name) > 1:
            others = [n for n in dict.fromkeys(names) if n not in set(mine)]
            raise ConfigError(
                f"probes.{name}.name = {name!r}: the run already records a probe of that name "
                f"(its scene and bodies record: {', '.join(others)}); choose another name")


def snapshot_from_sim(sim: Simulation, names: Iterable[str]) -> Snapshot:
    """The particle state of ``sim`` in id order, with the fields ``names`` (output names)."""
    ps = sim.particles
    order = ps._id_order()
    fields = {}
    for name in names:
        src, col, _, _ = FRAME_VARS[name]
        arr = ps.fields[src]
        fields[name] = arr[order] if col is None else arr[order, col]
    return Snapshot(t=float(sim.t), pos=ps.fields["pos"][order], kind=ps.fields["kind"][order],
                    mass=ps.fields["m"][order], rho=ps.fields["rho"][order], fields=fields)


class ConfigProbe(Probe):
    """A probe plugin instance seen as a run's probe: ``name`` is its output variable."""

    def __init__(self, plugin: ProbePlugin, name: str) -> None:
        pts = plugin.points
        super().__init__(name, plugin.units, plugin.long_name,
                         points=None if pts is None else np.asarray(pts, dtype=float),
                         point_units=plugin.point_units)
        self.plugin = plugin

    def __call__(self, sim: Simulation) -> float | np.ndarray:
        return self.plugin.sample(snapshot_from_sim(sim, self.plugin.reads()))

    def sample(self, snap: Snapshot) -> float | np.ndarray:
        """The value for a snapshot (e.g. of a saved frame)."""
        return self.plugin.sample(snap)

