"""The wall layer's compression relaxed (option ``wall_relaxation`` = τ_w > 0 s), on top of the PPE source.

The HS source is a rate and holds no target density; at a particle wall the exact rate's reading of
water sliding past the wall lattice as compression (the wall's roughness, docs/validation.md §7) is
also what keeps the first fluid layer off the wall. The slip rate removes that roughness, and then near
resonance the layer creeps into the wall lattice: its mean n*/n⁰ rises by about 3 % a second, the
second and third layers follow, and particles leave the tank through the wall. This term gives the
fluid particles that have a wall neighbour a target, on their compression alone,

    b_i += (ρ/Δt) max(ε_i, 0) / τ_w,    ε_i = (n*_i − n⁰)/n⁰,

i.e. asks the projection to expand them at the rate ε_i/τ_w: whatever Δt (a rate, not the
(ρ/Δt²) density term whose stiffness grows as Δt shrinks), and nothing at rest, where n* ≤ n⁰
everywhere on the initial lattice, so still water stays p′ ≡ 0.
"""

import taichi as ti

from ..particles import FLUID
from .part import Part


@ti.data_oriented
class WallLayerRelaxation(Part):
    """The PPE source ``inner`` plus the wall layer's compression term above."""

    def __init__(self, sim, inner, p):
        super().__init__(sim)
        self.inner = inner
        self.rate = 1.0 / float(p.wall_relaxation)  # 1/τ_w [1/s]

    @ti.func
    def prepare(self):
        self.inner.prepare()

    @ti.func
    def value(self, i, dt):
        s = self.sim
        b = self.inner.value(i, dt)
        if s.kind[i] == FLUID and s.nd[i] > s.n0:
            at_wall = 0
            for k in range(s.grid.nnbr[i]):
                j = s.grid.nbr[i, k]
                if (k >= s.grid.npres[i]) | (s.kind[j] != FLUID):
                    at_wall = 1
                    break
            if at_wall == 1:
                b += s.rho / dt * (s.nd[i] - s.n0) / s.n0 * ti.static(self.rate)
        return b
