"""Each wall particle's outward unit normal, for the parts that treat a wall as smooth (the slip rate,
model/slip_rate.py; the normal-only wall collision, model/collision.py).

    n̂_j ∝ Σ_k ± (r_k − r_j) w(r_jk)   over j's wall (+) and dummy (−) neighbours

points out of the solid, into the water, whatever the water does (wall particles have dummies behind
them and walls beside them); 0 where no direction stands out (a wall without dummies behind it). Found in
each assemble from the weights the number density stored (a turning tank's normals turn with it); the
collision before the next assemble reads them, so the memory re-sort carries them along.
"""

import taichi as ti

from ..particles import DUMMY, WALL
from .part import Part


@ti.data_oriented
class NoWallNormals(Part):
    """No part asks for them."""

    @ti.func
    def update(self):
        """Nothing."""


@ti.data_oriented
class WallNormals(Part):
    def __init__(self, sim):
        super().__init__(sim)
        self.normal = ti.Vector.field(sim.dim, sim.real, sim.n)  # 0 on fluid, dummies, walls without one
        self._moved = ti.Vector.field(sim.dim, sim.real, sim.n)

    @ti.func
    def update(self):
        s = self.sim
        ti.loop_config(serialize=s.serial)
        for j in range(s.n):
            out = ti.Vector.zero(s.real, s.dim)
            if s.kind[j] == WALL:
                xj = s.x[j]
                for k in range(s.grid.nnbr[j]):
                    m = s.grid.nbr[j, k]
                    km = s.kind[m]
                    sign = ti.select(km == WALL, 1.0, ti.select(km == DUMMY, -1.0, 0.0))
                    out += sign * s.pair_w[j, k] * (s.x[m] - xj)
                size = out.norm()
                out = ti.select(size > 1e-6 * s.D, out / ti.max(size, 1e-30), out * 0)
            self.normal[j] = out

    def permute(self, perm):
        self.permute_vectors(self.normal, self._moved, perm)
