"""The MPS model in parts: a module a term of the time step, each part chosen once, when a
Simulation is built (:func:`choose`, the one place where the options pick them). The step's kernels
call the parts and never ask which variant they have: a part is a ``ti.data_oriented`` object whose
``ti.func`` Taichi compiles in (``ti.static`` dispatch), so there is no run-time branch.

| part | module | variants (option) |
|---|---|---|
| body force | body_force.py, tank_frame.py, moving_walls.py | ``BodyForce``: gravity (unless the split carries it) + each case's force; ``TankFrameForce``: with the terms of a turning tank (a scene whose motion ``rotates``); ``MovingWalls``: the tank's walls moved instead, gravity alone on the water (``tank_motion=walls``) |
| viscosity | viscosity.py, fixed_hyperviscosity.py | ``Viscosity``, ``Hyperviscosity`` (``hyperviscosity`` > 0), ``FixedScaleHyperviscosity`` (and ``hyperviscosity_time`` > 0) |
| collision | collision.py | ``Collision``, ``NoCollision`` (``collision``), ``NormalWallCollision`` (``collision_walls=normal``) |
| wall normals | wall_normals.py | ``WallNormals`` where the slip rate or the normal wall collision asks for them, ``NoWallNormals`` |
| PPE source | source.py, smooth_rate.py, slip_rate.py, adjoint_source.py, wall_relaxation.py, volume_source.py | ``HSSource``, ``ECSSource``, ``DensitySource``, ``AdjointSource`` (``source``), the rate of the first two ``ExactRate``, ``SmoothRate``, ``SlipRate`` or ``SmoothSlipRate`` (``source_rate``); ``WallLayerRelaxation`` or ``WallLayerMeanRelaxation`` (``wall_relaxation`` > 0, ``wall_relaxation_scope``; wall_relaxation.py) and ``VolumeConserving`` (``volume_relaxation`` > 0) around it |
| free-surface pressure | free_surface.py, surface_extrapolation.py | ``ZeroSurfacePressure``, ``SurfaceDepth`` (``surface_depth`` > 0), ``ExtrapolatedSurfacePressure`` (``surface_pressure=extrapolated``) |
| what the PPE solves for | hydrostatic.py | ``PressureSplit``, ``TotalPressure`` (``pressure_split``) |
| pressure gradient | pressure_gradient.py, surface_gradient.py | ``StabilizedGradient``, ``PlainGradient`` (``gradient``); ``SurfaceCorrectedGradient`` around it (``surface_gradient=corrected``, ``tangential``) |
| stabilisations | dynamic_stabilization.py, shifting.py | ``DynamicStabilization`` (``ds``), ``Shifting`` (``shifting`` > 0) |

A new stabilisation is one file beside these (a :class:`~.stabilization.Stabilization` with its
hooks) and one entry in :data:`STABILIZATIONS`; its options go in core/options.py's model group.
"""

from dataclasses import dataclass

from .adjoint_source import AdjointSource
from .body_force import BodyForce
from .collision import Collision, NoCollision, NormalWallCollision
from .dynamic_stabilization import DynamicStabilization
from .fixed_hyperviscosity import FixedScaleHyperviscosity
from .free_surface import SurfaceDepth, ZeroSurfacePressure
from .hydrostatic import PressureSplit, TotalPressure
from .moving_walls import MovingWalls
from .pressure_gradient import GRADIENTS
from .shifting import Shifting
from .slip_rate import SlipRate, SmoothSlipRate
from .smooth_rate import SmoothRate
from .source import SOURCES as _SOURCES
from .source import ExactRate
from .surface_extrapolation import ExtrapolatedSurfacePressure
from .surface_gradient import SurfaceCorrectedGradient
from .tank_frame import TankFrameForce
from .viscosity import Hyperviscosity, Viscosity
from .volume_source import VolumeConserving
from .wall_normals import NoWallNormals, WallNormals
from .wall_relaxation import WallLayerMeanRelaxation, WallLayerRelaxation

#: the PPE sources by option value
SOURCES = {**_SOURCES, "adjoint": AdjointSource}
#: the rate of the hs / ecs sources by option value (``source_rate``)
RATES = {"exact": ExactRate, "smooth": SmoothRate, "slip": SlipRate, "smooth_slip": SmoothSlipRate}
#: the stabilisations, in the order the step applies them (each ``wanted(p)`` says if it is on)
STABILIZATIONS = (DynamicStabilization, Shifting)


@dataclass
class Model:
    """The parts of one Simulation's time step."""

    body_force: object
    viscosity: object
    collision: object
    source: object
    surface_pressure: object
    split: object
    pressure_gradient: object
    stabilizations: list
    wall_normals: object

    def parts(self):
        return [
            self.wall_normals,
            self.body_force,
            self.viscosity,
            self.collision,
            self.source,
            self.surface_pressure,
            self.split,
            self.pressure_gradient,
            *self.stabilizations,
        ]


def viscosity(sim, p):
    """The viscous term: with the hyperviscosity on the step's Δt or on a fixed time scale."""
    if not float(p.hyperviscosity) > 0:
        return Viscosity(sim)
    if float(p.hyperviscosity_time) > 0:
        return FixedScaleHyperviscosity(sim, p)
    return Hyperviscosity(sim, p)


def choose(sim, p):
    """The parts the options ``p`` name, bound to ``sim``."""
    split_on = bool(p.pressure_split)
    gradient = GRADIENTS[p.gradient](sim, surface_plain=split_on and bool(p.split_surface_plain))
    if p.surface_gradient != "mps":
        gradient = SurfaceCorrectedGradient(sim, gradient, tangential=p.surface_gradient == "tangential")
    surface = ZeroSurfacePressure(sim)
    if float(p.surface_depth) > 0:
        surface = (ExtrapolatedSurfacePressure if p.surface_pressure == "extrapolated" else SurfaceDepth)(sim, p)
    split = PressureSplit(sim, gradient, p, level=surface.delta) if split_on else TotalPressure(sim, gradient, p)
    slip = p.source_rate in ("slip", "smooth_slip")  # the options refuse a rate beside a source without one
    normals = WallNormals(sim) if slip or (p.collision and p.collision_walls == "normal") else NoWallNormals(sim)
    if p.source in ("hs", "ecs"):  # the sources of the number density's rate
        source = SOURCES[p.source](
            sim, p, rate=RATES[p.source_rate](sim, normals) if slip else RATES[p.source_rate](sim)
        )
    else:
        source = SOURCES[p.source](sim, p)
    if float(p.wall_relaxation) > 0:
        layer = p.wall_relaxation_scope == "layer"
        source = (WallLayerMeanRelaxation if layer else WallLayerRelaxation)(sim, source, p)
    if float(p.volume_relaxation) > 0:
        source = VolumeConserving(sim, source, p)
    turns = any(getattr(s.body_force, "rotates", False) for s in sim.scenes)
    body_force = TankFrameForce if turns else BodyForce
    if p.tank_motion == "walls" and any(s.body_force is not None for s in sim.scenes):
        body_force = MovingWalls
    return Model(
        body_force=body_force(sim, gravity_here=not split.carries_gravity),
        viscosity=viscosity(sim, p),
        collision=collision(sim, p, normals),
        source=source,
        surface_pressure=surface,
        split=split,
        pressure_gradient=gradient,
        stabilizations=[S(sim, p) for S in STABILIZATIONS if S.wanted(p)],
        wall_normals=normals,
    )


def collision(sim, p, normals):
    """MPS-Basic's pair collision, with fluid–wall pairs along the wall's normal (``collision_walls``), or none."""
    if not p.collision:
        return NoCollision(sim)
    return NormalWallCollision(sim, p, normals) if p.collision_walls == "normal" else Collision(sim, p)
