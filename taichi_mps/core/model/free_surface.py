"""The Dirichlet value of the total pressure on free-surface fluid particles (n* < β n⁰).

* ``ZeroSurfacePressure`` (the default; Koshizuka & Oka 1996): P_s = 0 at the particles' centres.
* ``SurfaceDepth`` (option ``surface_depth`` > 0): a particle stands for a cell, so the real surface
  lies δ above its centre (δ = ``surface_depth`` rows of the initial lattice; 0.5: the top of the
  cells). P = 0 at the centres put the whole field half a row low (the still tank's floor carried
  1.6 % less than the water's weight). P_s is the hydrostatic pressure at depth δ,

      P_s = ρ g δ s,   s = clamp(∇C·ĝ / (0.9 |∇C|_flat), 0, 1)

  s the share of a flat top the particle's surface faces up, ∇C the concentration gradient (inward
  normal × |∇C|, operators.concentration_gradient), |∇C|_flat its value at a flat top of the initial
  lattice (weight.lattice_surface_gradient; 0.52/D on the hex lattice). Flat or gently sloped tops
  (up to ~26°): ρgδ; vertical faces, undersides, ill-defined normals: 0; drops and spray
  (n* < split_min_density n⁰): 0. Wall and dummy neighbours count only where they are not above i:
  the surface meets a wall at a right angle (the dry wall above the water line would tilt the
  normal of the last particle by 30°). The hydrostatic limit of the surface-offset treatments of MPS
  (Tsukamoto & Koshizuka's virtual surface particles; Shibata et al.'s space potential particles)
  and of the ghost-fluid free surface. With the split, y_ref is raised by δ (hydrostatic.py).
"""

import taichi as ti

from ..particles import FLUID
from ..weight import lattice_surface_gradient
from .part import Part


@ti.data_oriented
class ZeroSurfacePressure(Part):
    active = False  # nothing to add to the neighbours' right-hand sides
    delta = 0.0  # the depth of the particles' centres below the real surface

    @ti.func
    def couple(self, known, a, j):
        """Σ a_ij P_s,j over the surface neighbours j, to the right-hand side: nothing to add."""
        return known

    @ti.func
    def value(self, i):
        """P_s of free-surface fluid particle i."""
        return ti.cast(0, self.sim.real)


@ti.data_oriented
class SurfaceDepth(ZeroSurfacePressure):
    active = True

    def __init__(self, sim, p):
        super().__init__(sim)
        s0 = sim.scenes[0]
        # δ = surface_depth × the initial lattice's row spacing (0.93 D hex, D square/cubic)
        self.delta = float(p.surface_depth) * float(s0.lattice_step()[1])
        self.flat = 0.9 * lattice_surface_gradient(sim.D, sim.re, sim.dim, sim.weight_code, sim.lattice)
        self.min_density = float(p.split_min_density) * sim.n0
        self.rho_g_delta = sim.rho * float(p.g) * self.delta
        self.g = float(p.g)
        self.psurf = ti.field(sim.real, sim.n)  # P_s on free-surface fluid (0 elsewhere)

    @ti.func
    def prepare(self):
        """P_s of every free-surface fluid particle into ``psurf`` (after the free-surface flags)."""
        s = self.sim
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            ps = ti.cast(0, s.real)
            if s.kind[i] == FLUID and s.surface[i] == 1:
                ps = self.pressure(i)
            self.psurf[i] = ps

    @ti.func
    def inward(self, i):
        """Σ_j r_ij w / r_ij² over the fluid neighbours and the walls and dummies not above i: ∇C_i / (d/n⁰),
        along the inward normal."""
        s = self.sim
        g = ti.Vector(s.gravity)
        gc = ti.Vector.zero(s.real, s.dim)
        xi = s.x[i]
        for k in range(s.grid.nnbr[i]):
            j = s.grid.nbr[i, k]
            rij = s.x[j] - xi
            if s.kind[j] == FLUID or rij.dot(g) >= 0:
                gc += rij * s.w_over_r2(i, k, rij, False)
        return gc

    @ti.func
    def pressure(self, i):
        s = self.sim
        ps = ti.cast(0, s.real)
        if s.nd[i] >= ti.static(self.min_density):
            up = s.grad_coef * self.inward(i).dot(ti.Vector(s.gravity)) / ti.static(self.g * self.flat)
            ps = ti.static(self.rho_g_delta) * ti.min(ti.max(up, 0), 1)
        return ps

    @ti.func
    def couple(self, known, a, j):
        return known + a * self.psurf[j]

    @ti.func
    def value(self, i):
        return self.psurf[i]
