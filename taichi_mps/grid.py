"""Neighbour search: a uniform grid of cells at least the search radius wide, rebuilt every step.

Particles are binned by atomic allocation into fixed-capacity cells (no prefix scan: Taichi's
PrefixSumExecutor raises on cpu and is wrong on lavapipe), then each particle that needs one gets a
neighbour list of every particle within ``cutoff`` from the 3^d surrounding cells: its fluid and wall
neighbours first (``npres``: those that carry pressure), then its dummy ones (up to ``nnbr``), so that
the loops of the pressure, viscosity and gradient models read no particle kind. The domain is open
upwards: a splash that rises above it stays in the top row of cells (the distance test keeps the lists
exact) and falls back. Particles that leave it sideways or downwards (through or over a wall) become
LOST, leave every list and are counted; cell or list overflows are counted too and reported by the
simulation (they mean the capacities are too small for the compression seen).
"""
import math

import numpy as np
import taichi as ti

from . import backend
from .particles import DUMMY, LOST

UP = 1   # the vertical axis (gravity is along −y): the domain is open that way


@ti.data_oriented
class NeighbourGrid:
    def __init__(self, x, kind, lo, hi, cutoff, max_neighbours, cell_capacity=None):
        self.x, self.kind = x, kind
        self.serial = backend.serial_loops()
        self.dim = x.n
        self.n = x.shape[0]
        self.cutoff = float(cutoff)
        self.lo = [float(v) for v in lo]
        self.cell = self.cutoff
        self.shape = tuple(max(1, int(math.ceil((h - l) / self.cell))) for l, h in zip(lo, hi))
        self.hi = [l + s * self.cell for l, s in zip(self.lo, self.shape)]
        self.sky = self.hi[UP] + 1e6 * max(self.hi[UP] - self.lo[UP], 1.0)   # finite bound of 'open'
        if cell_capacity is None:
            # a cell of side 'cutoff' holds (cutoff/D)^d particles on the lattice; allow 2.5x compression
            cell_capacity = 16 if self.dim == 2 else 48
        self.cap = int(cell_capacity)
        self.K = int(max_neighbours)
        self.count = ti.field(ti.i32, self.shape)
        self.cells = ti.field(ti.i32, self.shape + (self.cap,))
        self.nbr = ti.field(ti.i32, (self.n, self.K))
        self.nnbr = ti.field(ti.i32, self.n)    # neighbours of i: nbr[i, 0:nnbr[i]] ...
        self.npres = ti.field(ti.i32, self.n)   # ... the fluid and wall ones first, nbr[i, 0:npres[i]]
        self.overflow = ti.field(ti.i32, 2)   # [cell overflows, neighbour-list overflows]
        self.newly_lost = ti.field(ti.i32, ())

    @ti.func
    def cell_of(self, p):
        """Cell of position p; above the domain (axis UP), the top row of cells."""
        c = ti.Vector([0] * self.dim)
        for d in ti.static(range(self.dim)):
            c[d] = int(ti.floor((p[d] - self.lo[d]) / self.cell))
        c[UP] = ti.min(c[UP], self.shape[UP] - 1)
        return c

    @ti.func
    def inside(self, p):
        """Within the domain, which is open upwards: spray above it is kept (binned into the top
        row, where the distance test still finds exactly its neighbours), up to a finite bound
        (NaN and inf are outside)."""
        ok = True
        for d in ti.static(range(self.dim)):
            top = self.hi[d] if ti.static(d != UP) else self.sky
            if not (self.lo[d] <= p[d] < top):
                ok = False
        return ok

    @ti.kernel
    def build(self):
        """Bin all particles, drop those outside the domain, then list neighbours within cutoff."""
        ti.loop_config(serialize=self.serial)
        for I in ti.grouped(ti.ndrange(*self.shape)):
            self.count[I] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] != LOST:
                p = self.x[i]
                if not self.inside(p):
                    self.kind[i] = LOST
                    self.newly_lost[None] += 1
                else:
                    c = self.cell_of(p)
                    slot = ti.atomic_add(self.count[c], 1)
                    if slot < self.cap:
                        self.cells[c, slot] = i
                    else:
                        self.overflow[0] += 1
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            k = 0     # fluid and wall neighbours, from the front of the row
            kd = 0    # dummy neighbours, from the back (moved behind the others below)
            if self.kind[i] != LOST and self.kind[i] != DUMMY:
                p = self.x[i]
                c = self.cell_of(p)
                for off in ti.static(ti.grouped(ti.ndrange(*([(-1, 2)] * self.dim)))):
                    cc = c + off
                    ok = True
                    for d in ti.static(range(self.dim)):
                        if cc[d] < 0 or cc[d] >= self.shape[d]:
                            ok = False
                    if ok:
                        for s in range(ti.min(self.count[cc], self.cap)):
                            j = self.cells[cc, s]
                            if j != i and (self.x[j] - p).norm_sqr() < self.cutoff * self.cutoff:
                                if k + kd < self.K:
                                    if self.kind[j] == DUMMY:
                                        kd += 1
                                        self.nbr[i, self.K - kd] = j
                                    else:
                                        self.nbr[i, k] = j
                                        k += 1
                                else:
                                    self.overflow[1] += 1
                for q in range(kd):   # the dummies to k ... k + kd − 1 (the source lies at or after the target)
                    self.nbr[i, k + q] = self.nbr[i, self.K - kd + q]
            self.npres[i] = k
            self.nnbr[i] = k + kd

    def neighbour_sets(self):
        """Host copy of the lists as a list of sets (tests and debugging)."""
        nbr, nn = self.nbr.to_numpy(), self.nnbr.to_numpy()
        return [set(nbr[i, :nn[i]].tolist()) for i in range(self.n)]


def brute_force_neighbours(pos, cutoff, skip=None):
    """Reference O(N²) neighbour sets (numpy), for tests."""
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    out = []
    for i in range(len(pos)):
        if skip is not None and skip[i]:
            out.append(set())
            continue
        js = np.nonzero(d2[i] < cutoff * cutoff)[0]
        out.append(set(int(j) for j in js if j != i))
    return out
