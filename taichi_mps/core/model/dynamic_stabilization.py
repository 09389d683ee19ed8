"""Dynamic stabilization (option ``ds``; after Tsuruta, Khayyer & Gotoh 2013): from the velocities
u + u' after the pressure correction, every pair closer than r_DS (``ds_distance`` D) whose
separation rate falls short of the rate that brings it back to r_DS gets the missing relative
velocity, shared by mass (operators.dynamic_stabilization):

    Δu_i = −Σ_j (m_j/(m_i+m_j)) max(0, c (r_DS − r_ij)/Δt − (u_j − u_i)·e_ij) e_ij,   c = ``ds_restore``

Zero for pairs farther apart than r_DS (< a = 1.075 D on the hex lattice: off in still water).
"""

import taichi as ti

from ..particles import FLUID
from .stabilization import Stabilization


@ti.data_oriented
class DynamicStabilization(Stabilization):
    @staticmethod
    def wanted(p):
        return bool(p.ds)

    def __init__(self, sim, p):
        super().__init__(sim)
        self.distance = float(p.ds_distance) * sim.D
        self.restore = float(p.ds_restore)

    @ti.func
    def correct_velocity(self, dt):
        s = self.sim
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                s.dv2[i] = s.dv[i] + s.dynamic_stabilization(i, s.dv, self.distance, self.restore, dt)
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                s.dv[i] = s.dv2[i]
