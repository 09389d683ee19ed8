"""The pressure Poisson equation's rows, assembled on the device at the positions r*.

For every fluid and wall particle i not on the free surface (n*_i ≥ β n⁰):

    −⟨∇²u⟩_i + (ρα/Δt²) u_i = b_i,   ⟨∇²u⟩_i = (2d / (λ n⁰)) Σ_j (u_j − u_i) w(r_ij)

u the unknown (the total P, or p' with the hydrostatic split: model/hydrostatic.py), b_i the source
(model/source.py). Free-surface fluid neighbours are Dirichlet: their known value (the surface
pressure P_s of model/free_surface.py, minus P_h with the split) moves to the right-hand side; a
free-surface row is u_i = its known value (dry walls and dummies: 0). ``PressureEquation`` is mixed
into the Simulation, whose fields it reads; the rows go to ``system`` (solvers.PressureSystem).
"""

import taichi as ti

from .particles import FLUID


@ti.data_oriented
class PressureEquation:
    def assemble(self, dt):
        """n*, free surface and the PPE rows at the current positions (``_assemble``)."""
        self._assemble(dt)
        self._assembled = True

    @ti.kernel
    def _assemble(self, dt_arg: ti.f64):
        self.rows(ti.cast(dt_arg, self.real))  # the host passes f64; compute in the working precision

    @ti.func
    def rows(self, dt):
        """n* (all kinds), the free-surface flags (n* < β n⁰), and the rows on fluid + wall particles."""
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):  # a flag needs only its own n*: one loop for both
            s = ti.cast(0, self.real)
            if self.carries_pressure(i):
                s = self.number_density_at(i, True)
            self.nd[i] = s
            # fluid: the free surface (Dirichlet); a wall particle: dry, above the water (its own threshold)
            beta = ti.select(self.kind[i] == FLUID, ti.static(self.beta), ti.static(self.beta_wall))
            self.surface[i] = 1 if self.carries_pressure(i) and s < beta * self.n0 else 0
        self.model.wall_normals.update()  # the walls' normals, from the weights just stored (model/wall_normals.py)
        self.model.surface_pressure.prepare()  # P_s on the surface fluid
        self.model.source.prepare()  # per-case sums a source needs (model/volume_source.py)
        self.model.split.to_unknown()  # pres holds the total P between steps: the warm start of the unknown
        self.system.nrows[None] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.carries_pressure(i) and self.surface[i] == 0:
                self.pressure_row(i, dt)
            else:
                self.system.ncol[i] = 0
                self.system.diag[i] = 1
                self.system.b[i] = 0
                self.pres[i] = 0
                if self.kind[i] == FLUID:
                    self.pres[i] = self.model.surface_pressure.value(i)  # the total P = P_s on the free surface
                    self.model.split.surface_unknown(i)  # ... as the unknown (dry walls, dummies: 0)

    @ti.func
    def interior_density_excess(self, excess, count):
        """Per case: Σ (n*/n⁰ − 1) over the fluid off the free surface into ``excess``, how many into
        ``count`` (after ``rows``): the volume as the interior sees it (output/volume.py,
        model/volume_source.py); surface particles' n* measures the air around them, not their spacing."""
        self.fluid_density_excess(excess, count, self.surface, 0)

    @ti.func
    def fluid_density_excess(self, excess, count, flag: ti.template(), value: ti.template()):
        """Per case: Σ (n*/n⁰ − 1) over the fluid particles whose ``flag`` is ``value`` into ``excess``,
        how many into ``count``."""
        ti.loop_config(serialize=self.serial)
        for c in range(self.n_cases):
            excess[c] = 0
            count[c] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID and flag[i] == value:
                c = self.case[i]
                excess[c] += self.nd[i] / ti.static(self.n0) - 1
                count[c] += 1

    @ti.func
    def pressure_row(self, i, dt):
        """Row i: the Laplacian's couplings to the fluid and wall neighbours, the diagonal with the
        compressibility term, and b_i with the known values of the Dirichlet neighbours."""
        self.system.add_row(i)
        diag = ti.cast(0, self.real)
        over = 0
        # couplings to lower-numbered rows (the ssor sweeps use each part on its own) from the
        # front of the row, to higher-numbered ones from its back, moved behind them below;
        # every neighbour is written to the next free slot and kept by the counts, no jump
        K = ti.static(self.system.K)
        lo = 0
        up = 0
        xi = self.x[i]
        known = ti.cast(0, self.real)  # Σ a_ij u_j over the Dirichlet (surface fluid) neighbours
        for k in range(self.grid.npres[i]):  # fluid and wall neighbours
            j = self.grid.nbr[i, k]
            wij = ti.cast(0, self.real)
            if ti.static(self.re_lap == self.re):
                wij = self.pair_w[i, k]  # stored by the number density above
            else:
                wij = self.w_lap((self.x[j] - xi).norm())
            a = self.lap_coef * wij
            diag += a
            keep = (a > 0) & (self.surface[j] == 0)
            if a > 0 and self.surface[j] == 1 and self.kind[j] == FLUID:
                known = self.model.surface_pressure.couple(self.model.split.couple(known, a, j), a, j)
            if lo + up < K:
                slot = ti.select(j > i, K - 1 - up, lo)
                self.system.col[i, slot] = j
                self.system.coef[i, slot] = a
                lo += ti.select(keep & (j < i), 1, 0)
                up += ti.select(keep & (j > i), 1, 0)
            elif keep:
                over += 1
        for q in range(up):  # the source lies at or after the target
            self.system.col[i, lo + q] = self.system.col[i, K - up + q]
            self.system.coef[i, lo + q] = self.system.coef[i, K - up + q]
        self.system.nlow[i] = lo
        if over > 0:  # one atomic per row, outside the neighbour loop (lavapipe drops the row otherwise)
            self.grid.overflow[1] += over
        self.system.ncol[i] = lo + up
        self.system.diag[i] = diag + self.rho * self.alpha / (dt * dt)
        self.system.b[i] = self.model.source.value(i, dt)
        if ti.static(self.model.split.active or self.model.surface_pressure.active):
            self.system.b[i] += known
