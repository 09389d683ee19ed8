"""The pressure Poisson system A P = b, stored row-wise on persistent Taichi fields.

The rows are the particles in the system (fluid and wall particles off the free surface), listed in
``rows[0:nrows]``: ``diag[i]`` and the off-diagonal couplings ``coef[i, k]`` to particles ``col[i, k]``,
k < ``ncol[i]``:

    (A P)_i = diag_i P_i − Σ_k coef_ik P_col(i,k)

Every other particle has P = 0 (free surface: Dirichlet; dummy, lost: no pressure) and is skipped.
Several independent cases may share the fields (batched runs): every particle carries its case id, and
the solvers keep every reduction, step length and convergence test per case.
"""

import numpy as np
import taichi as ti

from .. import backend


@ti.data_oriented
class PressureSystem:
    def __init__(self, n, n_cases, max_cols, case, real):
        self.n, self.n_cases, self.K = n, n_cases, max_cols
        self.serial = backend.serial_loops()
        self.case = case
        self.real = real
        self.diag = ti.field(real, n)
        self.b = ti.field(real, n)
        self.col = ti.field(ti.i32, (n, max_cols))
        self.coef = ti.field(real, (n, max_cols))
        self.ncol = ti.field(ti.i32, n)
        self.nlow = ti.field(ti.i32, n)  # col[i, :nlow[i]] < i <= col[i, nlow[i]:ncol[i]]
        self.rows = ti.field(ti.i32, n)  # particle index of each system row
        self.nrows = ti.field(ti.i32, ())

    @ti.func
    def add_row(self, i):
        """Register particle i as a row (ascending order when loops are serialized)."""
        self.rows[ti.atomic_add(self.nrows[None], 1)] = i

    @ti.func
    def row_product(self, v, i):
        s = self.diag[i] * v[i]
        for k in range(self.ncol[i]):
            s -= self.coef[i, k] * v[self.col[i, k]]
        return s

    def to_dense(self):
        """Dense numpy copy of A and b over all particles (rows outside the system: identity, b = 0)."""
        n = self.n
        A = np.eye(n)
        b = np.zeros(n)
        diag, col, coef, ncol, bb = (f.to_numpy() for f in (self.diag, self.col, self.coef, self.ncol, self.b))
        for i in self.rows.to_numpy()[: self.nrows[None]]:
            A[i, i] = diag[i]
            b[i] = bb[i]
            for k in range(ncol[i]):
                A[i, col[i, k]] -= coef[i, k]
        return A, b
