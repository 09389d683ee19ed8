"""The hyperviscosity on a fixed time scale (option ``hyperviscosity_time`` = k > 0):

    ν₄ = c₄ D⁴ / (k √(D/g))

instead of c₄ D⁴/Δt (viscosity.py). With Δt in the denominator ν₄ doubles when Δt halves, so a finer
time step dissipates more; here ν₄ is a property of the resolution D alone, and the run converges in
Δt. Its damping a step, 13.7 c₄ Δt/(k √(D/g)) on the lattice-scale mode, then shrinks with Δt while
that mode's growth is a fixed factor a step (docs/hydrostatics.md): halving Δt halves the margin.
Explicit stability, 13.9 c₄ Δt/(k √(D/g)) < 2, is checked with the options (core/options.py). With
g = 0 there is no such scale: ν₄ = c₄D⁴/Δt as in viscosity.py, so a weightless case keeps its damping.
"""

import math

import taichi as ti

from .viscosity import Hyperviscosity

#: the damping a step of the lattice-scale mode over c4 dt / (k sqrt(D/g)), and that mode's growth a
#: step under the HS and ECS sources (the projection's symbol, docs/validation.md §7: "item 5")
MODE_DAMPING = 13.7
MODE_GROWTH = 0.004


def damping_margin(c4, k, dt, D, g):
    """The mode's damping a step over its growth under the HS source (< 1: the still tank's lattice
    mode grows; source=adjoint has no growing mode)."""
    return MODE_DAMPING * c4 * dt / (k * math.sqrt(D / g)) / MODE_GROWTH


@ti.data_oriented
class FixedScaleHyperviscosity(Hyperviscosity):
    def __init__(self, sim, p):
        super().__init__(sim, p)
        c4, k = float(p.hyperviscosity), float(p.hyperviscosity_time)
        g = float(p.g)
        if g > 0:
            self.nu4 = c4 * sim.D**4 * math.sqrt(g / sim.D) / k
