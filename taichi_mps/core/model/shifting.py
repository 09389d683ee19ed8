"""Particle shifting (option ``shifting`` = s; the Fickian form of Lind et al. 2012, a coefficient
per step), after the correction, for fluid particles:

    δr_i = −s D² ∇C_i,   ∇C_i = (d/n⁰) Σ_j (r_j − r_i) w / r_ij²   (operators.concentration_gradient)

On the free surface (n* < β n⁰) the component along ∇C (the surface normal) is removed, so the
surface does not diffuse outward. Velocities are not re-interpolated.
"""

import taichi as ti

from ..particles import FLUID
from .stabilization import Stabilization


@ti.data_oriented
class Shifting(Stabilization):
    @staticmethod
    def wanted(p):
        return float(p.shifting) > 0

    def __init__(self, sim, p):
        super().__init__(sim)
        self.coefficient = float(p.shifting) * sim.D * sim.D  # s D²

    def after_correction(self):
        self._shift()

    @ti.kernel
    def _shift(self):
        s = self.sim
        c = ti.static(self.coefficient)
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                gc = s.concentration_gradient(i)
                d = -c * gc
                if s.surface[i] == 1:
                    g2 = gc.norm_sqr()
                    if g2 > 0:
                        d -= d.dot(gc) / g2 * gc
                s.dv2[i] = d
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                s.x[i] += s.dv2[i]
