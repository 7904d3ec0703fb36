"""sph-gym: 2D SPH fluid simulation with Akinci boundaries and (two-way) rigid coupling.

    from sph_gym import Scene, Simulation
    sim = Simulation(Scene.from_file("scenes/dam_break.toml"))
    sim.run(until=1.0)
    sim.positions, sim.velocities, sim.densities, sim.pressures
"""

from . import _cache  # noqa: F401  first: Numba's cache folder (see sph_gym._cache)
from .rigid import Body, DelayedOscillation, Oscillation
from .scene import Fluid, FluidBlock, Output, Scene, SceneError, Solid, Solver, Tank
from .shapes import Box, Circle, Polygon
from .simulation import Simulation, SimulationError, StepInfo, UnresolvedBodyWarning

__version__ = "0.1.0"

__all__ = ["Body", "Box", "Circle", "DelayedOscillation", "Fluid", "FluidBlock", "Oscillation",
           "Output", "Polygon", "Scene", "SceneError", "Simulation", "SimulationError", "Solid",
           "Solver", "StepInfo", "Tank", "UnresolvedBodyWarning"]
