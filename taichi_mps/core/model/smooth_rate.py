"""The HS source's rate Ṅ_i with a kernel whose slope vanishes at r_e (option ``source_rate=smooth``).

The rate of source.py, Ṅ_i = (1/n⁰) Σ_j w'(r_ij) e_ij·(u_j − u_i), takes the weight's own slope, and
w = r_e/r − 1 leaves r_e with w'(r_e) = −1/r_e, about a quarter of a nearest neighbour's: Ṅ jumps
whenever a pair crosses r_e. In a lattice sliding along a wall, every particle of a column crosses at
the same instant: the dam-break column, a fraction of D into its fall, gets a pressure pulse along its
back wall that stops the top's fall for a step and leaves it slower than potential flow, at any D
(docs/validation.md §7, "The rate at the walls"). Here the slope is that of a C¹
kernel (Shakibaeinia & Jin 2010's w = r_e/r + r/r_e − 2 for the standard weight, (1 − r/r_e)² for the
linear one), scaled so that a uniform divergence reads as with the weight's own slope on the initial
lattice; at rest both are 0, so still water stays p' ≡ 0.
"""

import numpy as np
import taichi as ti

from ..weight import lattice_points, weight_derivative_np
from .part import Part


def smooth_slope_np(r, re, code):
    """w_s'(r) of the C¹ kernel: −r_e/r² + 1/r_e (standard) or −2 (1 − r/r_e)/r_e (linear), 0 outside."""
    r = np.asarray(r, dtype=float)
    d = np.zeros_like(r)
    m = (r > 0) & (r < re)
    d[m] = -re / r[m] ** 2 + 1.0 / re if code == 0 else -2.0 * (1.0 - r[m] / re) / re
    return d


def rate_scale(D, re, dim, code, lattice):
    """Σ w'(r) r / Σ w_s'(r) r over a full neighbourhood of the initial lattice: a uniform divergence
    ∇·u gives Ṅ = −(∇·u) Σ w'(r) r / (d n⁰) with either slope, so this factor makes the two read alike."""
    r = np.linalg.norm(lattice_points(D, re, dim, lattice), axis=1)
    return float((weight_derivative_np(r, re, code) * r).sum() / (smooth_slope_np(r, re, code) * r).sum())


@ti.func
def pair_slope(s: ti.template(), i, k, rij, smooth: ti.template()):
    """(w, w'(r)/r) of list entry k of particle i at r_ij: the weight's own slope, or (``smooth``) the C¹
    kernel's, unscaled. The standard weight reads r_e/r = w + 1 from the pair weight the number density
    stored (no square root)."""
    w = ti.cast(0, s.real)
    slope = ti.cast(0, s.real)
    if ti.static(s.weight_code == 0):
        w = s.pair_w[i, k]
        a = w + 1
        inv_re2 = ti.static(1.0 / (s.re * s.re))  # a product: the cpu's strict IEEE keeps a division per pair
        if ti.static(smooth):
            slope = ti.select(w > 0, a * (1 - a * a), 0) * inv_re2  # (−r_e/r² + 1/r_e)/r
        else:
            slope = -ti.select(w > 0, a * a * a, 0) * inv_re2  # −(r_e/r)³/r_e²
    else:
        r = rij.norm()
        w = s.w(r)
        rs = ti.select(r > 0, r, s.re)
        if ti.static(smooth):
            slope = ti.select(w > 0, -2 * w / (s.re * rs), 0)  # −2 (1 − r/r_e)/(r_e r)
        else:
            slope = ti.select(w > 0, -1 / (s.re * rs), 0)
    return w, slope


@ti.data_oriented
class SmoothRate(Part):
    """Ṅ_i = (κ/n⁰) Σ_j w_s'(r_ij) e_ij·(u_j − u_i) over every kind (dummies at rest), κ = :func:`rate_scale`."""

    def __init__(self, sim):
        super().__init__(sim)
        self.scale = rate_scale(sim.D, sim.re, sim.dim, sim.weight_code, sim.lattice)

    @ti.func
    def of(self, i):
        s = self.sim
        acc = ti.cast(0, s.real)
        xi, ui = s.x[i], s.v[i]
        for k in range(s.grid.nnbr[i]):
            j = s.grid.nbr[i, k]
            rij = s.x[j] - xi
            _, slope = pair_slope(s, i, k, rij, True)
            acc += slope * rij.dot(s.v[j] - ui)
        return ti.static(self.scale / s.n0) * acc
