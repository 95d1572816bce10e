"""A rigid block sliding without friction down an incline: one degree of freedom."""

import math
from typing import ClassVar

import numpy as np
from pydantic import Field

from sphkit.api.plugins import Body, Options


class InclineOptions(Options):
    body: str = Field(description="scene body block this moves")
    angle: float = Field(45.0, gt=0, lt=90, description="incline angle below horizontal, deg")
    direction: float = Field(1.0, description="+1: slides towards +x, -1: towards -x")
    travel: float = Field(gt=0, description="distance along the incline to the stop at the "
                          "foot, m (the obstacle)")


class InclineSlide(Body):
    """M dV/dt = (M g + F) . t, t the unit vector down the incline, V >= 0 (frictionless);
    at ``travel`` the block hits the obstacle and stops. F is the fluid force per m width."""

    name = "incline_slide"
    description = "frictionless 1-DOF slide down an incline, stopped at the foot"
    citation = "Heinrich (1992), J. Waterway Port Coastal Ocean Eng. 118:249-266"
    Options = InclineOptions
    #: its velocity follows the fluid force (two-way coupling)
    capabilities: ClassVar[tuple[str, ...]] = ("fluid_force",)
    #: the slide's own degree of freedom beyond the base state
    restart_attributes: ClassVar[tuple[str, ...]] = ("displacement", "velocity", "s", "speed",
                                                     "stopped")

    def __init__(self, options, sim, mass, centroid):
        super().__init__(options, sim, mass, centroid)
        a = math.radians(options.angle)
        self.tangent = np.array([options.direction * math.cos(a), -math.sin(a)])
        self.s = 0.0  # m along the incline
        self.speed = 0.0  # m/s along the incline
        self.stopped = False

    def acceleration(self, force: np.ndarray) -> float:
        """Along-slope acceleration (m/s^2) for a fluid force (N/m)."""
        g = self.sim.gravity
        return float(np.dot(g, self.tangent) + np.dot(force, self.tangent) / self.mass)

    def advance(self, t: float, dt: float, force: np.ndarray) -> np.ndarray:
        if self.stopped:
            self.velocity = np.zeros(2)
            return self.velocity
        speed = max(0.0, self.speed + dt * self.acceleration(force))
        step = speed * dt
        if self.s + step >= self.options.travel:
            step = self.options.travel - self.s
            speed = step / dt
            self.stopped = True
        self.s += step
        self.speed = 0.0 if self.stopped else speed
        self.velocity = speed * self.tangent
        self.displacement = self.s * self.tangent
        return self.velocity
