"""The collision correction (MPS-Basic's collision model), after the explicit move.

Pairs closer than c_D·D (``collision_distance`` = c_D) that approach lose (1+e)/2 of their normal
relative velocity (equal masses; walls count as fluid of the same density, at rest):

    u_i −= (1+e)/2 ((u_i − u_j)·e_ij) e_ij   for (u_i − u_j)·e_ij > 0,   e = ``restitution``

and the particle moves by Δt times that change. ``collision=false``: ``NoCollision``;
``collision_walls=normal``: ``NormalWallCollision``, fluid–wall pairs along the wall's normal alone.
"""

import taichi as ti

from ..particles import FLUID
from .part import Part


@ti.func
def pair_impulse(rij, dist, vrel, k1):
    """−(1+e)/2 of the approach along the pair, (vrel·e) e for vrel·e > 0 (e = r_ij/dist), else 0."""
    du = vrel * 0
    vn = vrel.dot(rij) / dist
    if vn > 0:
        du -= k1 * vn * rij / dist
    return du


@ti.data_oriented
class NoCollision(Part):
    def apply(self, dt):
        """Nothing (option collision=false)."""

    @ti.func
    def collide(self, dt):
        """Nothing."""


@ti.data_oriented
class Collision(Part):
    def __init__(self, sim, p):
        super().__init__(sim)
        self.distance = float(p.collision_distance) * sim.D
        self.factor = (1.0 + float(p.restitution)) * 0.5

    def apply(self, dt):
        self._collide(dt)

    @ti.kernel
    def _collide(self, dt_arg: ti.f64):
        self.collide(ti.cast(dt_arg, self.sim.real))  # the host passes f64; compute in the working precision

    @ti.func
    def impulse(self, j, rij, dist, vrel, k1):
        """The change of u_i from neighbour j at r_ij, |r_ij| = dist, approaching at vrel = u_i − u_j."""
        return pair_impulse(rij, dist, vrel, k1)

    @ti.func
    def collide(self, dt):
        """The collision loops (the time step calls them in its fused kernel)."""
        s = self.sim
        cd = ti.static(self.distance)
        k1 = ti.static(self.factor)
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                du = ti.Vector.zero(s.real, s.dim)
                xi, vi = s.x[i], s.v[i]
                for k in range(s.grid.nnbr[i]):  # every kind (the lists hold no lost particle)
                    j = s.grid.nbr[i, k]
                    rij = s.x[j] - xi
                    d2 = rij.norm_sqr()
                    if 0 < d2 < cd * cd:
                        du += self.impulse(j, rij, ti.sqrt(d2), vi - s.v[j], k1)
                s.dv[i] = du
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == FLUID:
                s.v[i] += s.dv[i]
                s.x[i] += dt * s.dv[i]


@ti.data_oriented
class NormalWallCollision(Collision):
    """Fluid–wall pairs lose their approach along the wall's normal alone (option
    ``collision_walls=normal``): water sliding along a wall passes the wall particles 0.54 D off on the
    hex lattice, inside c_D D = 0.75 D, and the pair collision then takes a share of its sliding at each
    one it passes (a rough wall); this keeps the wall impermeable and smooth. Fluid–fluid pairs, and walls
    without a normal, as before."""

    def __init__(self, sim, p, normals):
        super().__init__(sim, p)
        self.normals = normals  # wall_normals.WallNormals (found in the last assemble)

    @ti.func
    def impulse(self, j, rij, dist, vrel, k1):
        du = ti.Vector.zero(self.sim.real, self.sim.dim)
        n = self.normals.normal[j]
        if self.sim.kind[j] != FLUID and n.norm_sqr() > 0:
            vn = -vrel.dot(n)  # n̂ points out of the wall: approaching it is vrel·n̂ < 0
            if vn > 0:
                du += k1 * vn * n
        else:
            du = pair_impulse(rij, dist, vrel, k1)
        return du
