"""Helpers the plugin API gives scheme authors: wall requirements, the wall velocity, and the
start of a force evaluation (walls, then viscosity), as the EDAC example uses them."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from sphkit.api import (
    FLUID,
    VISCOSITY_STAGE,
    WALL,
    WALL_EXTRAPOLATED,
    WALL_STAGE,
    WALL_VELOCITY,
    NoOptions,
    Scheme,
    Stage,
    explicit_stages,
    wall_requirements,
)
from sphkit.engine.registry import get_registry
from sphkit.sph.kernel_ops import kernel_ops
from sphkit.sph.stability import explicit_limits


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


def _needs(walls: bool, strain_rate: bool, viscous: bool = True) -> SimpleNamespace:
    return SimpleNamespace(walls=walls, strain_rate=strain_rate, viscous=viscous)


def test_explicit_stages_include_walls_and_strain_rate_only_when_needed() -> None:
    plain = explicit_stages(_needs(False, False), ("continuity",))
    assert [st.name for st in plain] == ["neighbour list", "forces", "integrate"]
    full = explicit_stages(_needs(True, True), ("continuity", "gravity"), integrator="euler")
    assert [st.name for st in full] == ["neighbour list", WALL_STAGE, VISCOSITY_STAGE,
                                        "forces", "integrate"]
    assert full[3].terms == ("continuity", "gravity") and full[4].terms == ("euler",)


def test_speed_limit_defaults_to_the_sound_speed_else_inf() -> None:
    assert Scheme.speed_limit(SimpleNamespace(sound_speed=lambda: 12.5)) == 12.5
    assert Scheme.speed_limit(SimpleNamespace(sound_speed=lambda: None)) == float("inf")


def test_explicit_limits_are_the_acoustic_and_viscous_formulas() -> None:
    """cfl h / (c0 + u_max) over fluid rows only (a fast wall row does not count) and
    0.125 h^2 / nu; an inviscid run has no viscous limit."""
    ps = SimpleNamespace(vel=np.array([[3.0, 4.0], [1.0, 0.0], [100.0, 0.0]]),
                         kind=np.array([FLUID, FLUID, WALL]))
    visc = SimpleNamespace(max_kinematic=lambda: 1e-3)
    sim = SimpleNamespace(particles=ps, h=0.02, viscosity=visc)
    lim = explicit_limits(sim, 0.25, 20.0)
    assert lim == {"acoustic CFL": 0.25 * 0.02 / (20.0 + 5.0), "viscous": 0.125 * 0.02**2 / 1e-3}
    sim.viscosity = None
    assert explicit_limits(sim, 0.25, 20.0) == {"acoustic CFL": 0.25 * 0.02 / 25.0}


def test_kernel_pair_is_the_shortest_image_and_the_gradient_factor_inside_the_support() -> None:
    """pair(pos, a, b, px, py, h) = (dx, dy, r2, dW/dr / r) with the minimum image; fr = 0
    for a = b and at or beyond the support (a loop skips those pairs)."""
    ops = kernel_ops(get_registry().get("kernel", "cubic_spline"))
    h, px = 0.125, 1.0  # exact in binary, so the last pair lies exactly at 2 h
    pos = np.array([[0.05, 0.5], [0.97, 0.53], [0.5, 0.5], [0.05, 0.75]])
    dx, dy, r2, fr = ops.pair(pos, 0, 1, px, 0.0, h)
    assert np.isclose(dx, 0.08) and np.isclose(dy, -0.03) and np.isclose(r2, 0.08**2 + 0.03**2)
    r = np.sqrt(r2)
    assert np.isclose(fr, ops.dwdr(r, h) / r) and fr < 0.0
    assert ops.pair(pos, 0, 0, px, 0.0, h)[3] == 0.0
    assert ops.pair(pos, 0, 2, px, 0.0, h)[3] == 0.0  # 0.45 m > 2 h
    assert ops.pair(pos, 0, 3, px, 0.0, h)[3] == 0.0  # exactly 2 h: outside
