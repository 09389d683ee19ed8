"""The HS source's rate Ṅ_i blind to water sliding along a wall (option ``source_rate=slip``).

Ṅ_i = (1/n⁰) Σ_j w'(r_ij) e_ij·(u_j − u_i) (source.py) counts every fluid–wall pair, and a fluid
particle sliding along the wall particles approaches the ones ahead and leaves the ones behind: on a
lattice the two do not cancel, so a film sliding down a wall reads as compressed, and the PPE pushes it
off the wall and holds it up: the dam-break column's top at the back wall falls slower than potential
flow, and Martin & Moyce's residual column reads high, at any D (docs/validation.md §7, "The rate at
the walls", has the figures). A smooth wall's share of n depends on
the distance to it alone, so its rate on the normal velocity alone: here each fluid–solid pair keeps
the component of u_j − u_i along the wall's normal n̂,

    Ṅ_i = (1/n⁰) [Σ_{same side} w' e_ij·Δu_ij + n̂ᵀ (Σ_{fluid–solid} w' e_ij Δu_ijᵀ) n̂],

n̂ a wall particle's own (wall_normals.py), and at a fluid particle the mean of its wall neighbours'
(weighted by w). Where no normal is found (a wall without dummies behind it) the pair
keeps its whole relative velocity. At rest every term is 0: still water stays p' ≡ 0.
"""

import taichi as ti

from ..particles import FLUID
from .part import Part
from .smooth_rate import pair_slope, rate_scale


@ti.data_oriented
class SlipRate(Part):
    """Ṅ_i with the fluid–solid pairs' relative velocity along the wall normal alone."""

    smooth = False  # the weight's own slope (SmoothSlipRate: smooth_rate.py's C¹ slope)

    def __init__(self, sim, normals):
        super().__init__(sim)
        self.normals = normals  # wall_normals.WallNormals: each wall particle's outward normal
        self.scale = rate_scale(sim.D, sim.re, sim.dim, sim.weight_code, sim.lattice) if self.smooth else 1.0

    @ti.func
    def of(self, i):
        s = self.sim
        d = ti.static(s.dim)
        same = ti.cast(0, s.real)  # Σ w' e·Δu over pairs of one side (fluid–fluid, solid–solid)
        cross = ti.Matrix.zero(s.real, d, d)  # Σ w' e Δuᵀ over fluid–solid pairs
        nn = ti.Vector.zero(s.real, d)  # the normal: a wall particle's own, or Σ w n̂ of the wall neighbours
        xi, ui = s.x[i], s.v[i]
        fluid_i = s.kind[i] == FLUID
        if not fluid_i:
            nn = self.normals.normal[i]
        for k in range(s.grid.nnbr[i]):
            j = s.grid.nbr[i, k]
            rij = s.x[j] - xi
            w, slope = pair_slope(s, i, k, rij, self.smooth)  # w'(r)/r
            du = s.v[j] - ui
            fluid_j = (k < s.grid.npres[i]) & (s.kind[j] == FLUID)
            if fluid_j == fluid_i:
                same += slope * rij.dot(du)
            else:
                cross += slope * rij.outer_product(du)
                if fluid_i:
                    nn += w * self.normals.normal[j]  # dummies: 0
        size2 = nn.norm_sqr()
        along = cross.trace()
        if size2 > 0:
            along = nn.dot(cross @ nn) / size2
        return ti.static(self.scale / s.n0) * (same + along)


@ti.data_oriented
class SmoothSlipRate(SlipRate):
    """The slip rate with smooth_rate.py's C¹ slope (scaled alike): neither the wall's roughness nor the
    jump where a pair crosses r_e (option ``source_rate=smooth_slip``)."""

    smooth = True
