"""The viscous term of the explicit step.

Viscosity (Koshizuka & Oka 1996; MPS-Basic's viscosity term), ν per case:

    a_visc,i = ν ⟨∇²u⟩_i,   ⟨∇²u⟩_i = (2d / (λ n⁰)) Σ_j (u_j − u_i) w(r_ij)

Hyperviscosity (option ``hyperviscosity`` = c₄, the default 0.005), added to it:

    a_visc,i = ν ⟨∇²u⟩_i − ν₄ ⟨∇²⟩⟨∇²u⟩_i,   ν₄ = c₄ D⁴/Δt

the Laplacian model applied twice, with ⟨∇²u⟩ = 0 taken at the walls: the square of the fluid block of
the (symmetric, negative semi-definite) Laplacian matrix, dissipative on any geometry. It damps the
lattice-scale mode that the projection with the MPS gradient amplifies on the hex lattice (its symbol
N G / (n⁰L) dips below zero near k ≈ (2.45, −2.51)/D) by c₄ (L(k)D²)² = 13.7 c₄ a step (L(k) = 3.70/D²),
while a sloshing mode loses c₄ (kD)⁴ a step: nothing. Explicit stability: 13.9 c₄ < 2 (L_max = 3.73/D²).
docs/hydrostatics.md has the measurements.
"""

import taichi as ti

from ..particles import FLUID
from .part import Part


@ti.data_oriented
class Viscosity(Part):
    @ti.func
    def term(self, i):
        """ν ⟨∇²u⟩_i (fluid particle i)."""
        return self.sim.case_nu[self.sim.case[i]] * self.sim.laplacian(self.sim.v, i)


@ti.data_oriented
class Hyperviscosity(Viscosity):
    def __init__(self, sim, p):
        super().__init__(sim)
        self.nu4 = float(p.hyperviscosity) * sim.D**4 / sim.dt  # ν₄ = c₄ D⁴/Δt [m⁴/s]

    @ti.func
    def prepare(self):
        """⟨∇²u⟩ on the fluid into ``dv2`` (0 on walls and dummies), for the second Laplacian."""
        s = self.sim
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            lv = ti.Vector.zero(s.real, s.dim)
            if s.kind[i] == FLUID:
                lv = s.laplacian(s.v, i)
            s.dv2[i] = lv

    @ti.func
    def term(self, i):
        """ν ⟨∇²u⟩_i − ν₄ ⟨∇²⟩⟨∇²u⟩_i (after ``prepare``)."""
        s = self.sim
        return s.case_nu[s.case[i]] * s.dv2[i] - ti.static(self.nu4) * s.laplacian(s.dv2, i)
