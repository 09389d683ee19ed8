"""The pressure gradient of the correction (operators.gradient):

    ⟨∇P⟩_i = (d/n⁰) Σ_j (P_j − P̂_i)(r_j − r_i) w(r_ij) / r_ij²

* ``stabilized`` (the default; Koshizuka & Oka 1996): P̂_i = min(P_i, P_j over the neighbourhood),
  so every pair term repels — no tensile clumping;
* ``plain``: P̂_i = P_i.

``wet_only`` (a compile-time parameter of the kernels, the mask of operators.wet): leave the dry wall
particles out (free-surface flagged: above the water), as the hydrostatic split needs.
``surface_plain`` (option ``split_surface_plain``, with the split): free-surface particles take the
plain gradient — their own p' = −P_h restores them up and down (docs/hydrostatics.md).
"""

import taichi as ti

from .part import Part


@ti.data_oriented
class PlainGradient(Part):
    def __init__(self, sim, surface_plain=False):
        super().__init__(sim)
        self.surface_plain = bool(surface_plain)

    @ti.func
    def base(self, f, i, wet_only: ti.template()):
        """P̂_i."""
        return f[i]

    @ti.func
    def of(self, f, i, wet_only: ti.template()):
        """⟨∇f⟩_i with the pair weights stored by the last assemble."""
        return self.sim.gradient(f, i, self.base(f, i, wet_only), True, wet_only)


@ti.data_oriented
class StabilizedGradient(PlainGradient):
    @ti.func
    def base(self, f, i, wet_only: ti.template()):
        b = f[i]
        if ti.static(not self.surface_plain) or self.sim.surface[i] == 0:
            b = self.sim.neighbourhood_min(f, i, wet_only)
        return b


GRADIENTS = {"stabilized": StabilizedGradient, "plain": PlainGradient}
