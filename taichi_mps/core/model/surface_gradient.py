"""The pressure gradient of free-surface particles with the corrective matrix (option
``surface_gradient=corrected`` or ``tangential``; Khayyer & Gotoh 2011's gradient correction, after
Randles & Libersky 1996), the rest of the fluid as before (pressure_gradient.py):

    ⟨∇P⟩_i = C_i⁻¹ (d/n⁰) Σ_j (P_j − P̂_i) r_ij w_ij / r_ij²,   C_i = (d/n⁰) Σ_j w_ij r_ij ⊗ r_ij / r_ij²

over the neighbours the gradient sums (fluid and wet walls). Why: the MPS gradient is exact for a
linear field only in a full neighbourhood (C = I); a surface particle has about half of one, C ≈ (n/n⁰) I,
so it feels about n/n⁰ ≈ 0.55 of the pressure's slope along the surface — the top row rides on the
wave as a mass the slope does not push, and the sloshing tank's own frequency came out 1 % (D = 0.01 m)
to 1.6 % (0.02 m) low (docs/sloshing.md, "Sloshing frequency and volume"). Where C is near singular
(det C < 0.05: a particle with neighbours on one line) the plain gradient is kept, and where it is
lopsided (a splash, a jet's tip: det C / (tr C/d)^(d−1) below 0.3) the correction fades out by 0.1.

``tangential``: only the component along the surface is corrected, (I − n̂n̂ᵀ) C⁻¹⟨∇P⟩ + n̂n̂ᵀ⟨∇P⟩ with
n̂ ∥ Σ_j r_ij w_ij / r_ij² over the same neighbours (the inward normal); the normal component stays the
MPS one, whose Dirichlet value P_s restores the particle up and down as the rest of the model is tuned
to (pressure_gradient.py: ``split_surface_plain``).
"""

import taichi as ti

from .part import Part

MIN_DET = 0.05  # det C below this (1 in a full neighbourhood, 1/4 in a flat half): keep the MPS gradient
# ... and blended into it as the spread det C / (tr C / d)^(d−1) (C's smallest eigenvalue where the others are
# equal, at most d times it otherwise; 0.5 in a flat half) falls from SPREAD_FULL to SPREAD_NONE: neighbours
# crowded along one direction (a jet's tip, a splash), where C⁻¹ would amplify the pressure's particle-scale
# noise across it (without it the default dam break threw splashes at Courant 5 and lost particles; a switch
# instead of the blend let a Lobovsky run blow up; docs/validation.md §7)
SPREAD_NONE, SPREAD_FULL = 0.1, 0.3


@ti.data_oriented
class SurfaceCorrectedGradient(Part):
    """``inner`` (a gradient of pressure_gradient.py) inside the fluid, corrected on the free surface."""

    def __init__(self, sim, inner, tangential=False):
        super().__init__(sim)
        self.inner = inner
        self.tangential = bool(tangential)
        self.surface_plain = inner.surface_plain

    @ti.func
    def base(self, f, i, wet_only: ti.template()):
        return self.inner.base(f, i, wet_only)

    @ti.func
    def of(self, f, i, wet_only: ti.template()):
        s = self.sim
        g = self.inner.of(f, i, wet_only)
        if s.surface[i] == 1:
            c = s.moment_matrix(i, True, wet_only)
            det = c.determinant()
            mean = c.trace() / s.dim
            if det > MIN_DET and mean > 0:
                spread = det / mean ** (s.dim - 1)
                share = ti.min(ti.max((spread - SPREAD_NONE) / (SPREAD_FULL - SPREAD_NONE), 0), 1)
                gc = c.inverse() @ g
                if ti.static(self.tangential):
                    inward = ti.Vector.zero(s.real, s.dim)  # Σ w r_ij / r_ij² over the same neighbours
                    for k in range(s.grid.npres[i]):
                        j = s.grid.nbr[i, k]
                        if ti.static(not wet_only) or s.wet(j):
                            rij = s.x[j] - s.x[i]
                            inward += s.w_over_r2(i, k, rij, True) * rij
                    size = inward.norm()
                    if size > 0:
                        nn = inward / size
                        gc -= nn * nn.dot(gc - g)  # the normal component back to the MPS one
                g += share * (gc - g)
        return g
