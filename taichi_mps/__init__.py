"""taichi_mps — the MPS method (Moving Particle Semi-implicit) for incompressible free-surface flow,
in Taichi kernels that run on cpu, cuda and vulkan.

    import taichi_mps as tm
    scene = tm.load_scene("dam_break", {"D": 0.01})     # a bundled scene, or a scene file
    sim = tm.Simulation(scene, arch="cpu")
    sim.step(100)
    x, u, p = sim.positions(), sim.velocities(), sim.pressures()
"""

from .core.options import NUMERICS, SceneError
from .core.particles import DUMMY, FLUID, LOST, WALL
from .core.scene import Params, Scene, load_scene, resolve_parameters
from .core.simulation import Simulation, SimulationError
from .output.probes import DamBreakProbe, Probe
from .output.sensors import ForceProbe, PressureSensor, WaveGauge

__all__ = [
    "Scene",
    "SceneError",
    "Params",
    "NUMERICS",
    "load_scene",
    "resolve_parameters",
    "Simulation",
    "SimulationError",
    "Probe",
    "DamBreakProbe",
    "PressureSensor",
    "ForceProbe",
    "WaveGauge",
    "FLUID",
    "WALL",
    "DUMMY",
    "LOST",
]
__version__ = "0.1.0"
