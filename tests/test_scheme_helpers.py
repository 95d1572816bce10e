"""Helpers the plugin API gives scheme authors: wall requirements, the wall velocity, and the
start of a force evaluation (walls, then viscosity), as the EDAC example uses them."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sphkit.api import (
    VISCOSITY_STAGE,
    WALL_EXTRAPOLATED,
    WALL_STAGE,
    WALL_VELOCITY,
    NoOptions,
    Scheme,
    Stage,
    wall_requirements,
)


def test_wall_requirements_ask_the_capability_and_offer_the_fallback() -> None:
    press, vel = wall_requirements(WALL_EXTRAPOLATED, purpose="wall pressure")
    assert press.provider == "boundary" and press.capability == (WALL_EXTRAPOLATED,)
    assert not press.optional
    assert vel.field == WALL_VELOCITY and vel.optional and vel.fallback == "vel"


class _Recorder:
    def __init__(self, log: list[str], name: str) -> None:
        self.log, self.name = log, name

    def update(self, *args: object) -> None:
        self.log.append(self.name)


def _scheme(provides: tuple[str, ...], walls: bool, strain_rate: bool) -> tuple[Scheme, list]:
    log: list[str] = []

    class Boundary(_Recorder):
        pass

    Boundary.provides = provides

    class Probe(Scheme):
        name = "probe"
        Options = NoOptions

        @classmethod
        def stages(cls, options, needs):
            return ([Stage(WALL_STAGE)] if walls else []) + (
                [Stage(VISCOSITY_STAGE)] if strain_rate else [])

    fields = {"vel": np.zeros((3, 2)), WALL_VELOCITY: np.ones((3, 2)), "mu": np.full(3, 2e-3)}
    sim = SimpleNamespace(
        particles=SimpleNamespace(fields=fields, vel=fields["vel"], mu=fields["mu"]),
        boundary=Boundary(log, "walls"), viscosity=_Recorder(log, "viscosity"),
        needs=SimpleNamespace(viscous=strain_rate, walls=walls, strain_rate=strain_rate))
    scheme = Probe(NoOptions(), sim)
    scheme.trace = []
    return scheme, log


def test_wall_velocity_is_the_provided_field_else_vel() -> None:
    with_field, _ = _scheme((WALL_VELOCITY,), walls=True, strain_rate=False)
    assert with_field.wall_velocity() is with_field.sim.particles.fields[WALL_VELOCITY]
    without, _ = _scheme((), walls=True, strain_rate=False)
    assert without.wall_velocity() is without.sim.particles.vel


def test_walls_and_viscosity_run_the_planned_stages_in_order() -> None:
    scheme, log = _scheme((WALL_VELOCITY,), walls=True, strain_rate=True)
    vwall, mu = scheme.walls_and_viscosity()
    assert log == ["walls", "viscosity"] and scheme.trace == [WALL_STAGE, VISCOSITY_STAGE]
    assert vwall is scheme.sim.particles.fields[WALL_VELOCITY] and mu[0] == 2e-3
    inviscid, log = _scheme((), walls=False, strain_rate=False)
    vwall, mu = inviscid.walls_and_viscosity()
    assert log == [] and inviscid.trace == [] and mu.shape == (1,) and mu[0] == 0.0
