"""Iterative solvers of the pressure Poisson system A P = b, in Taichi kernels on persistent fields.

The system (assembled by the time step, see ``simulation.py``) is stored row-wise for the particles
in it (fluid and wall particles off the free surface), listed in ``rows[0:nrows]``:
``diag[i]`` and the off-diagonal couplings ``coef[i, k]`` to particles ``col[i, k]``, k < ``ncol[i]``:

    (A P)_i = diag_i P_i − Σ_k coef_ik P_col(i,k)

Every other particle has P = 0 (free surface: Dirichlet; dummy, lost: no pressure) and is skipped.
Several independent cases may share the fields (batched runs): every particle carries its case id and
every reduction (dot products, residual norms), every step length and every convergence test is per
case, so each case converges on its own, as if it ran alone.

Convergence: |b − A P|₂ ≤ tol · |b|₂ per case (CG: r = b − A P as updated by the iteration, equal to
it in exact arithmetic, tested after every iteration). CG with the mic or ssor preconditioner on the
cpu backend (Eisenstat's form, ``CGSolver.eisenstat_single`` / ``eisenstat_batched``) runs the whole
solve in one kernel: the iteration count of each case is exact and at most ``max_iter``. Otherwise
iterations run in blocks of ``unroll`` per kernel launch and the host reads one flag per block; the
CG iteration count of each case is still exact (a converged case stops updating inside the block),
while the Jacobi solver checks once per block (counts are multiples of ``unroll``); the last block
may take a case up to ``unroll − 1`` iterations past ``max_iter``.
"""
import numpy as np
import taichi as ti

from . import backend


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
        self.nlow = ti.field(ti.i32, n)        # col[i, :nlow[i]] < i <= col[i, nlow[i]:ncol[i]]
        self.rows = ti.field(ti.i32, n)        # particle index of each system row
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
        for i in self.rows.to_numpy()[:self.nrows[None]]:
            A[i, i] = diag[i]
            b[i] = bb[i]
            for k in range(ncol[i]):
                A[i, col[i, k]] -= coef[i, k]
        return A, b


@ti.data_oriented
class _SolverBase:
    unroll = 4  # iterations per kernel launch (even); convergence is read back once per launch

    def __init__(self, system, p):
        self.sys, self.p = system, p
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
        from a field makes Taichi's SPIR-V backend launch 65,536 threads whatever the work (measured on
        lavapipe: 2 ms a loop over 94 rows, 10 ms a CG iteration)."""
        if ti.static(self.serial):
            return self.sys.nrows[None]
        else:
            return self.sys.n

    @ti.func
    def is_active(self, c, s, tol):
        return self.rr[c, s] > tol * tol * ti.max(self.bb[c], 1e-30)

    @ti.func
    def flag_active(self, s, tol):
        self.any_active[None] = 0
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            if self.is_active(c, s, tol):
                self.any_active[None] = 1


@ti.data_oriented
class CGSolver(_SolverBase):
    """Preconditioned conjugate gradient with per-case scalars.

    Preconditioners: ``jacobi`` (M = diag A, every backend), and two of the form
    M = (E + L) E⁻¹ (E + U), D, L, U the diagonal, strictly lower and strictly upper parts of A in row
    order, E diagonal:

    * ``ssor`` (symmetric successive over-relaxation): E = D/ω (M ∝ the ssor matrix);
    * ``mic`` (modified incomplete Cholesky, MIC(0) in its D-ILU form; the cpu default): E row by row,
      E_i = D_i − Σ_{j<i} c_ij ((1 − τ) c_ij + τ U_j) / E_j, c_ij = −a_ij the couplings, U_j the sum of
      row j's upper couplings. τ = 0 makes the diagonal of M that of A; τ = 1 makes the row sums of
      M those of A (the fill that the factorisation drops goes onto the diagonal), which is what keeps
      the smooth error modes cheap; τ = 0.97 as in Bridson's MIC(0) for fluid pressure. A row whose
      E_i falls below ``MIC_SAFE`` D_i keeps D_i. Measured on 9 sloshing cases at t = 1.5 s: 31 CG
      iterations a solve against 44 with ssor at ω = 1.7, at the same cost an iteration.

    Their triangular solves are sequential, so both need serialized loops, i.e. the cpu backend —
    elsewhere the solver falls back to jacobi and says so in ``self.preconditioner``.

    ssor runs in one of two ways (``variant``; the same iterates in exact arithmetic; mic only the
    first):

    * ``eisenstat`` (default): Eisenstat's trick, about one product with A an iteration (below,
      :meth:`eisenstat_single` / :meth:`eisenstat_batched`);
    * ``classic``: q = A d, then z = M⁻¹ r by a forward and a backward Gauss–Seidel sweep — about
      two products with A an iteration (kept for comparison).

    Jacobi-PCG and classic ssor (:meth:`start`, :meth:`iterate`): each thread derives its case's step
    lengths α = (r·z)/(d·Ad), β = (r·z)_new/(r·z) from the reductions of the previous loop, kept in
    two parity slots (s: written now, o: the previous iteration) so that a loop never reads a slot it
    accumulates into. A case is active while its last residual exceeds tol·|b|; an inactive case's
    vectors stay frozen.
    """
    name = "cg"
    MIC_SAFE = 0.25              # mic: a row whose E falls below this fraction of its diagonal keeps the diagonal
    SPREAD = 256                 # loop iterations a case in the batched solve (see eisenstat_batched)
    parallel_batches = True      # solve a batch's cases on all cpu threads (off in sweep worker processes)
    ssor_variant = "eisenstat"   # default of ``variant`` (class-wide, e.g. for timing the classic one)

    def __init__(self, system, p, preconditioner="jacobi", omega=1.5, variant=None, tau=0.97):
        super().__init__(system, p)
        variant = self.ssor_variant if variant is None else variant
        if preconditioner not in ("jacobi", "ssor", "mic"):
            raise ValueError(f"preconditioner {preconditioner}: use jacobi, ssor or mic")
        if variant not in ("eisenstat", "classic"):
            raise ValueError(f"ssor variant {variant}: use eisenstat or classic")
        if preconditioner in ("ssor", "mic") and not self.serial:
            preconditioner = "jacobi"
        if preconditioner == "mic":
            variant = "eisenstat"        # mic exists in Eisenstat's form only
        self.preconditioner = preconditioner
        self.ssor = preconditioner in ("ssor", "mic")    # sequential triangular sweeps
        self.mic = preconditioner == "mic"
        self.variant = variant if self.ssor else None
        self.eisenstat = self.variant == "eisenstat"
        self.omega = float(omega)
        self.tau = float(tau)
        n, nc, real = system.n, system.n_cases, system.real
        self.r = ti.field(real, n)       # eisenstat: r̃ (by row position m, as d̃, t, u below)
        self.z = ti.field(real, n)       # eisenstat: u
        self.d = ti.field(real, n)       # eisenstat: d̃
        self.q = ti.field(real, n)       # eisenstat: t
        self.rz = ti.field(real, (nc, 2))
        self.dq = ti.field(real, (nc, 2))
        if self.eisenstat:
            self.x = ti.field(real, n)              # P by row position
            self.dw = ti.field(real, n)             # E: diag / ω (ssor) or the mic diagonal
            self.wd = ti.field(real, n)             # 1 / E
            self.pos = ti.field(ti.i32, n)          # row position of particle i
            self.lb = ti.field(ti.i32, n)           # lower part of row m: ent[lb[m]:le[m]]
            self.le = ti.field(ti.i32, n)
            self.ub = ti.field(ti.i32, n)           # upper part of row m: ent[ub[m]:ue[m]]
            self.ue = ti.field(ti.i32, n)
            self.cbeg = ti.field(ti.i32, nc)        # rows of case c: [cbeg[c], cend[c])
            self.cend = ti.field(ti.i32, nc)
            self.ecol = ti.field(ti.i32, n * system.K)   # packed couplings, columns as row positions
            self.ecoef = ti.field(real, n * system.K)
            if self.mic:
                self.kd = ti.field(real, n)         # K = 2 E − diag (ssor: (2 − ω) diag/ω, not stored)
                self.us = ti.field(real, n)         # Σ of the row's upper couplings
        self.single_fast_path = True     # n_cases == 1: no per-case row ranges (eisenstat_single)
        # a batch's cases solved side by side on the cpu's threads (False: one after another on one);
        # may change between solves (a sweep's last running worker takes the idle cores this way)
        self.parallel_cases = nc > 1 and CGSolver.parallel_batches

    def solve(self, tol, max_iter):
        """Solve in place into ``p`` (warm start: its current values). Returns (iterations, relative
        residual) per case as numpy arrays."""
        if not self.eisenstat:
            return super().solve(tol, max_iter)
        # iterations, |r|², |b|² per case, written by the kernel into a numpy array (a field's
        # to_numpy costs 0.1-0.2 ms on cpu, a tenth of a solve at D = 0.005)
        out = np.zeros((self.sys.n_cases, 3))
        args = float(tol), int(min(max(max_iter, 0), 2**31 - 1)), out
        if self.sys.n_cases == 1 and self.single_fast_path:
            self.eisenstat_single(*args)
        else:
            self.eisenstat_batched(*args, self.parallel_cases)
        return out[:, 0].astype(np.int32), np.sqrt(out[:, 1] / np.maximum(out[:, 2], 1e-30))

    # ------------------------------------------------------------ ssor and mic with Eisenstat's trick
    #
    # Written for ssor, E = D/ω; mic is the same with its own E (E, 1/E and K = 2E − D per row: dw,
    # wd and kd, found in the packing pass, as E_m needs the rows before). With C = D/ω + L,
    # Cᵀ = D/ω + U (A symmetric) and K = 2D/ω − D = (2 − ω) D/ω:
    #
    #     A = C + Cᵀ − K,    M = C (D/ω)⁻¹ Cᵀ.
    #
    # PCG on A P = b with M is PCG on  Ã y = C⁻¹ b,  Ã = C⁻¹ A C⁻ᵀ,  P = C⁻ᵀ y,  with the diagonal
    # preconditioner D/ω (z̃ = (D/ω) r̃): r̃ = C⁻¹ r, d = C⁻ᵀ d̃, r·z = r̃·(D/ω)r̃ and d·Ad = d̃·Ãd̃, so
    # α, β and every iterate P are those of the classic ssor-PCG in exact arithmetic. Ã needs no
    # product with A (Eisenstat 1981; Saad, Iterative Methods, §9.2):
    #
    #     t = C⁻ᵀ d̃,   Ã d̃ = t + C⁻¹ (d̃ − K t),   d̃·Ã d̃ = tᵀ A t = t·(2 d̃ − K t),
    #
    # and P advances along t itself (P += α t). The residual tested is that of A P = b, r = C r̃,
    # formed in the forward sweep. One iteration is a backward sweep over the upper couplings and a
    # forward sweep over the lower ones, i.e. one product with A:
    #
    #   backward (rows descending): d̃ = (D/ω) r̃ + β d̃;  t = (D/ω + U)⁻¹ d̃;  d̃·Ãd̃ = Σ t (2 d̃ − K t)
    #   α = r̃·(D/ω)r̃ / d̃·Ãd̃
    #   forward (rows ascending):   u = (D/ω + L)⁻¹ (d̃ − K t);  P += α t;  r̃ −= α (t + u);
    #                               r = (D/ω + L) r̃ (the rows before are updated already);
    #                               r̃·(D/ω)r̃ and |r|² summed
    #   β = (r̃·(D/ω)r̃)_new / r̃·(D/ω)r̃;  the case stops when |r|² ≤ tol² |b|² or at max_iter.
    #
    # U is the upper couplings as stored (not Lᵀ), so A = (D/ω + L) + (D/ω + U) − K holds for the
    # matrix as stored. The start forms r = b − A P from the current P (warm start), r̃ = C⁻¹ r and
    # d̃ = 0 (so β d̃ = 0 in the first iteration). Like r in the classic variant, r̃ is updated by the
    # iteration, so r = C r̃ equals b − A P in exact arithmetic (and differs by round-off, as in any
    # CG). It is tested after every iteration: the iteration count of each case is exact (the number
    # of updates of its P, no rounding to blocks) and at most max_iter, and the returned residual is
    # |r| / |b| after the last.
    #
    # The solve runs in one kernel; each case's whole solve on one thread (the sweeps are sequential
    # anyway; the host reads nothing until it ends), the cases of a batch on the cpu's threads side
    # by side. It first packs the couplings by row position m (``pos``), a case's in its own range
    # ent[r0·K, r1·K) of its rows [r0, r1): the lower ones in ascending rows from the front, the
    # upper ones in descending rows from the back, so that both sweeps stream through memory (with
    # the padded col/coef rows a D = 0.0025 solve took 75 ms instead of 51), and it keeps every
    # vector by row position (P is copied in and out). The packed copy holds n·K entries, as many
    # as the system's col/coef.

    @ti.func
    def _e_pack_row(self, m, lo, hi):
        """Row m = rows[m]: copy its lower couplings to ent[lo:lo + nl], its upper ones to
        ent[hi − nu:hi] (bounds in lb, le, ub, ue); r̃_m = (r_m + Σ_{j<m} coef r̃_j) ω/diag with
        r = b − A P; d̃_m = 0. Returns (b², r², r̃ (D/ω) r̃) of the row and the new lo, hi."""
        i = self.sys.rows[m]
        bi = self.sys.b[i]
        r = bi - self.sys.row_product(self.p, i)
        nl, nc = self.sys.nlow[i], self.sys.ncol[i]
        tau = ti.static(self.tau)
        acc = r
        fill = ti.cast(0, self.sys.real)            # mic: Σ_j c (τ U_j + (1 − τ) c) / E_j
        for k in range(nl):
            j = self.pos[self.sys.col[i, k]]
            e = self.sys.coef[i, k]
            self.ecol[lo + k] = j
            self.ecoef[lo + k] = e
            acc += e * self.r[j]
            if ti.static(self.mic):
                fill += e * (tau * self.us[j] + (1.0 - tau) * e) * self.wd[j]
        hi_new = hi - (nc - nl)
        up = ti.cast(0, self.sys.real)
        for k in range(nl, nc):
            e = self.sys.coef[i, k]
            self.ecol[hi_new + k - nl] = self.pos[self.sys.col[i, k]]
            self.ecoef[hi_new + k - nl] = e
            if ti.static(self.mic):
                up += e
        self.lb[m], self.le[m] = lo, lo + nl
        self.ub[m], self.ue[m] = hi_new, hi
        if ti.static(self.mic):
            # E_m = diag − fill; where the factorisation breaks down (E below ``MIC_SAFE`` diag, as
            # Bridson's MIC(0) does) the row keeps its diagonal
            dg = self.sys.diag[i]
            em = dg - fill
            em = ti.select(em < self.MIC_SAFE * dg, dg, em)
            self.us[m] = up
            self.dw[m] = em
            self.wd[m] = 1.0 / em
            self.kd[m] = 2.0 * em - dg
        rt = acc * self.wd[m]
        self.r[m] = rt
        self.d[m] = 0
        return ti.Vector([bi * bi, r * r, rt * rt * self.dw[m]]), lo + nl, hi_new

    @ti.func
    def _e_setup(self, r0, r1):
        """By row position m in [r0, r1): pos (particle → m), P; ssor: E = diag/ω and 1/E (K is
        (2 − ω) E, not stored; mic: E, 1/E and K = 2E − diag in the packing pass, as E needs the
        rows before)."""
        w = ti.static(self.omega)
        for m in range(r0, r1):
            i = self.sys.rows[m]
            self.pos[i] = m
            self.x[m] = self.p[i]
            if ti.static(not self.mic):
                dg = self.sys.diag[i]
                self.dw[m] = dg * (1.0 / w)
                self.wd[m] = w / dg

    @ti.func
    def _e_k(self, m, dw):
        """K_m = 2 E_m − diag_m: stored (mic) or (2 − ω) diag/ω (ssor)."""
        k = ti.cast(0, self.sys.real)
        if ti.static(self.mic):
            k = self.kd[m]
        else:
            k = ti.static(2.0 - self.omega) * dw
        return k

    @ti.func
    def _e_backward_row(self, m, beta):
        """d̃_m = (D/ω) r̃_m + β d̃_m;  t_m = (d̃_m + Σ_{j>m} coef t_j) ω/diag.
        Returns t_m (2 d̃_m − K_m t_m), the row's term of d̃·Ãd̃ = tᵀA t."""
        dw = self.dw[m]
        dt = dw * self.r[m] + beta * self.d[m]
        self.d[m] = dt
        acc = dt
        for e in range(self.ub[m], self.ue[m]):
            acc += self.ecoef[e] * self.q[self.ecol[e]]
        t = acc * self.wd[m]
        self.q[m] = t
        return t * (2 * dt - self._e_k(m, dw) * t)

    @ti.func
    def _e_forward_row(self, m, alpha):
        """u_m = (d̃_m − K_m t_m + Σ_{j<m} coef u_j) ω/diag;  P_m += α t_m;  r̃_m −= α (t_m + u_m);
        r_m = (D/ω) r̃_m − Σ_{j<m} coef r̃_j (the rows j < m are updated already).
        Returns (r̃_m (D/ω) r̃_m, r_m²)."""
        su = ti.cast(0, self.sys.real)
        sr = ti.cast(0, self.sys.real)
        for e in range(self.lb[m], self.le[m]):
            j = self.ecol[e]
            c = self.ecoef[e]
            su += c * self.z[j]
            sr += c * self.r[j]
        dw = self.dw[m]
        t = self.q[m]
        u = (self.d[m] - self._e_k(m, dw) * t + su) * self.wd[m]
        self.z[m] = u
        self.x[m] += alpha * t
        rt = self.r[m] - alpha * (t + u)
        self.r[m] = rt
        dr = dw * rt
        r = dr - sr
        return ti.Vector([dr * rt, r * r])

    @ti.func
    def _e_solve_case(self, r0, r1, tol2, max_iter):
        """The whole ssor-PCG of the rows [r0, r1) (one case; its couplings are packed into
        ent[r0·K, r1·K), which holds them all as a row has at most K), its scalars in local
        variables (registers). P is copied back at the end. Returns (iterations, |r|², |b|²).
        (Keep the scalars local: mixing constant-index writes of the per-case fields, as rr[0, 1],
        with loop-indexed reads, rr[c, 1], in one kernel read back a stale value in Taichi 1.7.4.)"""
        self._e_setup(r0, r1)
        s = ti.Vector.zero(self.sys.real, 3)
        lo, hi = r0 * self.sys.K, r1 * self.sys.K
        for m in range(r0, r1):
            s1, lo1, hi1 = self._e_pack_row(m, lo, hi)
            s += s1
            lo, hi = lo1, hi1
        bb, rr, rz = s[0], s[1], s[2]
        rz_old = ti.cast(0, self.sys.real)
        it = 0
        while rr > tol2 * ti.max(bb, 1e-30) and it < max_iter:
            it += 1
            beta = rz / rz_old if rz_old > 0 else 0.0
            rz_old = rz
            dq = ti.cast(0, self.sys.real)
            for mm in range(r0, r1):                # backward sweep
                dq += self._e_backward_row(r1 - 1 - (mm - r0), beta)
            alpha = rz_old / dq if dq > 0 else 0.0
            s2 = ti.Vector.zero(self.sys.real, 2)
            for m in range(r0, r1):                 # forward sweep
                s2 += self._e_forward_row(m, alpha)
            rz, rr = s2[0], s2[1]
        for m in range(r0, r1):
            self.p[self.sys.rows[m]] = self.x[m]
        return it, rr, bb

    @ti.kernel
    def eisenstat_single(self, tol: ti.f64, max_iter: ti.i32, out: ti.types.ndarray()):
        """The ssor-PCG of one case (n_cases == 1) on one thread."""
        tol2 = ti.cast(tol * tol, self.sys.real)
        ti.loop_config(serialize=True)
        for _ in range(1):                          # one thread runs the whole solve
            it, rr, bb = self._e_solve_case(0, self.sys.nrows[None], tol2, max_iter)
            self.bb[0] = bb
            self.rr[0, 1] = rr
            self.iters[0] = it
            out[0, 0], out[0, 1], out[0, 2] = it, rr, bb

    @ti.kernel
    def eisenstat_batched(self, tol: ti.f64, max_iter: ti.i32, out: ti.types.ndarray(), parallel: ti.template()):
        """The ssor-PCG of every case at once, each case on its own thread (the cases are
        independent: a case's rows are contiguous, rows ascending by particle and particles
        grouped by case), so its P, iteration count and residual are those of the case solved
        alone, and a batch uses every core of the cpu (``parallel``: ``parallel_cases``, which may be
        switched between solves; each value compiles its own kernel)."""
        nc = ti.static(self.sys.n_cases)
        tol2 = ti.cast(tol * tol, self.sys.real)
        ti.loop_config(serialize=True)
        for _ in range(1):                          # each case's range of rows
            for c in range(nc):
                self.cbeg[c] = 0
                self.cend[c] = 0
            nr = self.sys.nrows[None]
            prev = -1
            for m in range(nr):
                c = self.sys.case[self.sys.rows[m]]
                if c != prev:
                    self.cbeg[c] = m
                    prev = c
                self.cend[c] = m + 1
        # one case a task: Taichi 1.7.4's cpu backend runs a loop of under ~1,000 iterations on one
        # thread whatever its block_dim (measured: 17 or 256 heavy iterations used one core, 1,088
        # both), so the loop is spread over SPREAD iterations a case, the first of each doing it
        spread = ti.static(self.SPREAD)
        ti.loop_config(serialize=ti.static(not parallel), block_dim=1)
        for t in range(nc * spread):
            if t % spread == 0:
                c = t // spread
                it, rr, bb = self._e_solve_case(self.cbeg[c], self.cend[c], tol2, max_iter)
                self.bb[c] = bb
                self.rr[c, 1] = rr
                self.iters[c] = it
                out[c, 0], out[c, 1], out[c, 2] = it, rr, bb

    # ------------------------------------------------------------ jacobi and classic ssor
    @ti.func
    def precondition(self, s, tol, all_rows: ti.template()):
        """z = M⁻¹ r and rz[c, s] += r·z on the rows of active cases (all rows at the start)."""
        if ti.static(not self.ssor):
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    c = self.sys.case[i]
                    if ti.static(all_rows) or self.is_active(c, 1 - s, tol):
                        z = self.r[i] / self.sys.diag[i]
                        self.z[i] = z
                        self.rz[c, s] += self.r[i] * z
        else:
            w = ti.static(self.omega)
            ti.loop_config(serialize=True)
            for m in range(self.sys.nrows[None]):          # forward: (D/ω + L) y = r
                i = self.sys.rows[m]
                if ti.static(all_rows) or self.is_active(self.sys.case[i], 1 - s, tol):
                    acc = self.r[i]
                    for k in range(self.sys.nlow[i]):
                        acc += self.sys.coef[i, k] * self.z[self.sys.col[i, k]]
                    self.z[i] = acc * w / self.sys.diag[i]
            ti.loop_config(serialize=True)
            for mm in range(self.sys.nrows[None]):         # backward: (D/ω + U) z = (D/ω) y
                i = self.sys.rows[self.sys.nrows[None] - 1 - mm]
                c = self.sys.case[i]
                if ti.static(all_rows) or self.is_active(c, 1 - s, tol):
                    acc = self.z[i] * self.sys.diag[i] / w
                    for k in range(self.sys.nlow[i], self.sys.ncol[i]):
                        acc += self.sys.coef[i, k] * self.z[self.sys.col[i, k]]
                    z = acc * w / self.sys.diag[i]
                    self.z[i] = z
                    self.rz[c, s] += self.r[i] * z

    @ti.kernel
    def start(self, tol: ti.template()) -> ti.i32:
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            self.bb[c] = 0
            self.iters[c] = 0
            for s in ti.static(range(2)):
                self.rr[c, s] = 0
                self.rz[c, s] = 0
                self.dq[c, s] = 0
        ti.loop_config(serialize=self.serial)
        for m in range(self.row_bound()):
            if m < self.sys.nrows[None]:
                i = self.sys.rows[m]
                c = self.sys.case[i]
                r = self.sys.b[i] - self.sys.row_product(self.p, i)
                self.r[i] = r
                self.bb[c] += self.sys.b[i] * self.sys.b[i]
                self.rr[c, 1] += r * r
        self.precondition(1, tol, True)
        ti.loop_config(serialize=self.serial)
        for m in range(self.row_bound()):
            if m < self.sys.nrows[None]:
                i = self.sys.rows[m]
                self.d[i] = self.z[i]
        self.flag_active(1, tol)
        return self.any_active[None]

    @ti.kernel
    def iterate(self, tol: ti.template()) -> ti.i32:
        for k in ti.static(range(self.unroll)):
            s, o = ti.static(k % 2, 1 - k % 2)
            ti.loop_config(serialize=self.serial)
            for c in range(self.sys.n_cases):                  # open the slots of this iteration
                if self.is_active(c, o, tol):
                    self.iters[c] += 1
                    self.dq[c, s] = 0
                    self.rz[c, s] = 0
                    self.rr[c, s] = 0
                else:
                    self.rz[c, s] = self.rz[c, o]
                    self.rr[c, s] = self.rr[c, o]
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):              # q = A d, d·q
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    c = self.sys.case[i]
                    if self.is_active(c, o, tol):
                        q = self.sys.row_product(self.d, i)
                        self.q[i] = q
                        self.dq[c, s] += self.d[i] * q
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):              # P += α d, r -= α q
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    c = self.sys.case[i]
                    if self.is_active(c, o, tol):
                        dq = self.dq[c, s]
                        a = self.rz[c, o] / dq if dq > 0 else 0.0
                        self.p[i] += a * self.d[i]
                        r = self.r[i] - a * self.q[i]
                        self.r[i] = r
                        self.rr[c, s] += r * r
            self.precondition(s, tol, False)            # z = M⁻¹ r, r·z
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):              # d = z + β d
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    c = self.sys.case[i]
                    if self.is_active(c, o, tol):
                        rz_old = self.rz[c, o]
                        beta = self.rz[c, s] / rz_old if rz_old > 0 else 0.0
                        self.d[i] = self.z[i] + beta * self.d[i]
        self.flag_active(1, tol)
        return self.any_active[None]


@ti.data_oriented
class JacobiSolver(_SolverBase):
    """Jacobi iteration P_i ← (b_i + Σ_k coef_ik P_k) / diag_i; the residual of each case is
    checked after every block of ``unroll`` sweeps (iteration counts are multiples of it)."""
    name = "jacobi"
    preconditioner = None

    def __init__(self, system, p):
        super().__init__(system, p)
        self.tmp = ti.field(system.real, system.n)
        self.active = ti.field(ti.i32, system.n_cases)

    @ti.func
    def residuals(self, tol):
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            self.rr[c, 1] = 0
        ti.loop_config(serialize=self.serial)
        for m in range(self.row_bound()):
            if m < self.sys.nrows[None]:
                i = self.sys.rows[m]
                r = self.sys.b[i] - self.sys.row_product(self.p, i)
                self.rr[self.sys.case[i], 1] += r * r
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            self.active[c] = 1 if self.is_active(c, 1, tol) else 0
        self.flag_active(1, tol)

    @ti.kernel
    def start(self, tol: ti.template()) -> ti.i32:
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            self.bb[c] = 0
            self.iters[c] = 0
        ti.loop_config(serialize=self.serial)
        for m in range(self.row_bound()):
            if m < self.sys.nrows[None]:
                i = self.sys.rows[m]
                self.bb[self.sys.case[i]] += self.sys.b[i] * self.sys.b[i]
        self.residuals(tol)
        return self.any_active[None]

    @ti.kernel
    def iterate(self, tol: ti.template()) -> ti.i32:
        for _ in ti.static(range(self.unroll)):
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    if self.active[self.sys.case[i]]:
                        acc = self.sys.b[i]
                        for k in range(self.sys.ncol[i]):
                            acc += self.sys.coef[i, k] * self.p[self.sys.col[i, k]]
                        self.tmp[i] = acc / self.sys.diag[i]
            ti.loop_config(serialize=self.serial)
            for m in range(self.row_bound()):
                if m < self.sys.nrows[None]:
                    i = self.sys.rows[m]
                    if self.active[self.sys.case[i]]:
                        self.p[i] = self.tmp[i]
        ti.loop_config(serialize=self.serial)
        for c in range(self.sys.n_cases):
            if self.active[c]:
                self.iters[c] += self.unroll
        self.residuals(tol)
        return self.any_active[None]


SOLVERS = {"cg": CGSolver, "jacobi": JacobiSolver}
