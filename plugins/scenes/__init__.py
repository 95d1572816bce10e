"""Built-in scenes: geometry and probes, parameterised by pydantic models."""

from sphkit.api.hooks import hookimpl
from sphkit_plugins.scenes.couette import Couette
from sphkit_plugins.scenes.dam_break import DamBreak
from sphkit_plugins.scenes.geometry import Geometry
from sphkit_plugins.scenes.heinrich_slide import HeinrichSlide
from sphkit_plugins.scenes.hydrostatic_tank import HydrostaticTank
from sphkit_plugins.scenes.lid_driven_cavity import LidDrivenCavity
from sphkit_plugins.scenes.poiseuille import Poiseuille
from sphkit_plugins.scenes.rzadkiewicz_landslide import RzadkiewiczLandslide
from sphkit_plugins.scenes.taylor_green import TaylorGreen


@hookimpl
def sphkit_register(registry):
    for cls in (DamBreak, HydrostaticTank, TaylorGreen, Geometry, Poiseuille, Couette,
                HeinrichSlide, RzadkiewiczLandslide, LidDrivenCavity):
        registry.add(cls)
