"""The free-surface Dirichlet value extrapolated from the pressure's slope (option
``surface_pressure=extrapolated``, with ``surface_depth`` = δ in rows of the initial lattice):

    P_s,i = δ m_i max(0, n̂_i · ⟨∇P⟩_i),   m_i = clamp(|∇C_i| / (0.9 |∇C|_flat), 0, 1)

with ⟨∇P⟩_i the corrected gradient (Randles & Libersky 1996; C_i⁻¹ of the half neighbourhood,
model/surface_gradient.py) of the pressure the last step left, over the wet neighbours at the current
positions, and n̂_i the inward normal of free_surface.py's concentration gradient. Why: a particle's
centre lies δ inside the real surface, so P = 0 belongs δ further out along the normal. P = 0 at the
centres leaves the face of a collapsing column unpushed (its acceleration at t = 0+ a tenth of the
potential-flow one, studies/validation/impulsive_start.py) and the surface's restoring pressure off by
ρ δ a_n. The first-order ghost-fluid condition (P at the particle = δ ∂P/∂n; Gibou et al. 2002), with
the lagged slope: on a flat top at rest it is free_surface.py's ρ g δ, so still water stays an exact
equilibrium (y_ref raised by δ, hydrostatic.py); on a vertical face it is the push the face carries.
Drops and spray (n* < split_min_density n⁰) and particles with no neighbourhood to fit (det C small):
P_s = 0. No state: the last step's pressure is ``pres``, which the checkpoint keeps; the start reads
the hydrostatic field the split solves around.
"""

import numpy as np
import taichi as ti

from ..particles import FLUID, WALL
from .free_surface import SurfaceDepth
from .surface_gradient import MIN_DET


@ti.data_oriented
class ExtrapolatedSurfacePressure(SurfaceDepth):
    def upload(self):
        """``pres`` at the start: the hydrostatic field from δ above each case's highest fluid particle
        (what P_s extrapolates at the first step)."""
        s = self.sim
        fl = s.kind0 == FLUID
        top = np.array([s.pos0[fl & (s.case0 == c), 1].max() + self.delta for c in range(s.n_cases)])
        carries = (s.kind0 == FLUID) | (s.kind0 == WALL)
        p0 = np.where(carries, s.rho * self.g * np.maximum(top[s.case0] - s.pos0[:, 1], 0.0), 0.0)
        s.pres.from_numpy(p0.astype(s.np_real))  # the fields are still in the built order

    @ti.func
    def pressure(self, i):
        s = self.sim
        ps = ti.cast(0, s.real)
        if s.nd[i] >= ti.static(self.min_density):
            inward = s.grad_coef * self.inward(i)
            c = s.moment_matrix(i, False, True)
            size = inward.norm()
            if size > 0 and c.determinant() > MIN_DET:
                share = ti.min(size / ti.static(self.flat), 1)
                slope = s.gradient(s.pres, i, s.pres[i], False, True)  # the last P's, P̂ = P_i, wet neighbours
                ps = ti.static(self.delta) * share * ti.max((c.inverse() @ slope).dot(inward / size), 0)
        return ps
