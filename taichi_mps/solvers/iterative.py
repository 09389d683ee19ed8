"""The common part of the iterative solvers: per-case scalars, the block loop, the row bound.

Convergence: |b − A P|₂ ≤ tol · |b|₂ per case. Iterations run in blocks of ``unroll`` per kernel
launch and the host reads one flag per block; a converged case stops updating inside the block, so
CG iteration counts are exact, while the Jacobi solver checks once per block (counts are multiples
of ``unroll``); the last block may take a case up to ``unroll − 1`` iterations past ``max_iter``.
(The Eisenstat CG runs a whole solve in one kernel instead, ``eisenstat_cg.py``.)
"""

import numpy as np
import taichi as ti

from .. import backend


@ti.data_oriented
class IterativeSolver:
    unroll = 4  # iterations per kernel launch (even); convergence is read back once per launch

    def __init__(self, system, pressure):
        self.system, self.pressure = system, pressure
        self.serial = backend.serial_loops()
        nc, real = system.n_cases, system.real
        self.bb = ti.field(real, nc)
        self.rr = ti.field(real, (nc, 2))
        self.iters = ti.field(ti.i32, nc)
        self.any_active = ti.field(ti.i32, ())

    def solve(self, tol, max_iter):
        """Solve in place into ``p`` (warm start: its current values). Returns (iterations, relative
        residual) per case as numpy arrays."""
        active = self.start(tol)
        done = 0
        while active and done < max_iter:
            active = self.iterate(tol)
            done += self.unroll
        rr, bb = self.rr.to_numpy()[:, 1], self.bb.to_numpy()
        return self.iters.to_numpy(), np.sqrt(rr / np.maximum(bb, 1e-30))

    @ti.func
    def row_bound(self):
        """Bound of the loops over system rows, ``for m in range(row_bound())`` with ``m < nrows``
        tested inside: nrows on the serial cpu loops; elsewhere the constant n, as a loop bound read
        from a field makes Taichi's SPIR-V backend launch 65,536 threads whatever the work."""
        if ti.static(self.serial):
            return self.system.nrows[None]
        else:
            return self.system.n

    @ti.func
    def is_active(self, c, s, tol):
        return self.rr[c, s] > tol * tol * ti.max(self.bb[c], 1e-30)

    @ti.func
    def flag_active(self, s, tol):
        self.any_active[None] = 0
        ti.loop_config(serialize=self.serial)
        for c in range(self.system.n_cases):
            if self.is_active(c, s, tol):
                self.any_active[None] = 1
