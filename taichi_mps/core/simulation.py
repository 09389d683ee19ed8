"""The MPS time step on the device.

One step (``Simulation.step``), all in Taichi kernels:

1. explicit:   u* = u + Δt (ν ⟨∇²u⟩ + g + f_ext),  r* = r + Δt u*           (fluid)
               ⟨∇²φ⟩_i = (2d / (λ n⁰)) Σ_j (φ_j − φ_i) w(r_ij)
2. neighbour grid rebuilt at r* (search radius r_e + skin);
3. collision:  pairs closer than c_D·D that approach: u_i −= (1+e)/2 ((u_i − u_j)·e_ij) e_ij  (MPS-Basic)
4. n*_i = Σ_j w(r_ij) (all kinds, dummies too); free surface where n*_i < β n⁰ → P = 0 (Dirichlet);
   PPE on fluid + wall particles not on the surface:
     −⟨∇²P⟩_i + (ρα/Δt²) P_i = γ (ρ/Δt²) (n*_i − n⁰)/n⁰
5. iterative solve (CG or Jacobi, warm start from the last pressure);
6. correction: P ← max(P, 0) (option); ⟨∇P⟩_i = (d/n⁰) Σ_j (P_j − P̂_i)(r_j − r_i) w / r_ij²,
   P̂_i = min(P_i, P_j) (stabilised) or P_i (plain);  u' = −(Δt/ρ)⟨∇P⟩,  u = u* + u',  r = r* + Δt u'.

Dummy particles count in n but take no part in the PPE, the viscosity or the gradient.
Several cases can run in one set of fields (batched): their particles are laid side by side, far
enough apart never to interact, and each carries its case id for per-case forcing and solver scalars.
"""

import math
import time

import numpy as np
import taichi as ti

from ..solvers import PressureSystem, make_solver
from . import backend
from .backend import not_finite
from .grid import NeighbourGrid
from .hyperviscosity import hyper_laplacian, viscous_laplacian
from .operators import MPSOperators
from .particles import DUMMY, FLUID, LOST, WALL
from .weight import (
    lattice_gradient_norm,
    lattice_reference,
    lattice_surface_gradient,
    weight_code,
    weight_derivative,
)

SKIN = 0.3  # neighbour-list skin, in D: lists built at r* stay valid through the correction


#: the parameters batched cases must share (the fields and kernels hold them as constants)
BATCH_SHARED = (
    "D",
    "dt",
    "re_over_D",
    "re_laplacian_over_D",
    "rho",
    "weight",
    "beta",
    "gamma",
    "alpha",
    "source",
    "mixed_gamma",
    "hs_gamma",
    "ds",
    "ds_distance",
    "ds_restore",
    "shifting",
    "pressure_split",
    "hyperviscosity",
    "hyperviscosity_walls",
    "surface_depth",
    "split_min_density",
    "split_surface_plain",
    "settle_time",
    "settle_damping",
    "preconditioner",
    "ssor_omega",
    "mic_tau",
    "mg_cell",
    "mg_levels",
    "mg_coarse",
    "mg_nu",
    "mg_coarse_sweeps",
    "mg_smoother",
    "mg_omega",
    "mg_scale",
    "solver",
    "tol",
    "max_iter",
    "gradient",
    "clamp_negative",
    "collision",
    "collision_distance",
    "restitution",
    "g",
    "lattice",
    "reorder_interval",
)


def lattice_count(radius, dim, allowance=1.6):
    """Capacity of a neighbour list: lattice points within ``radius`` (in D), times ``allowance``."""
    m = int(math.ceil(radius))
    axis = np.arange(-m, m + 1)
    grid = np.stack(np.meshgrid(*([axis] * dim)), -1).reshape(-1, dim)
    count = int(((grid**2).sum(1) < radius * radius).sum()) - 1
    return int(count * allowance) + 8


class SimulationError(RuntimeError):
    """The run cannot go on (NaN, lost control); the message names the step and likely cause."""


@ti.data_oriented
class Simulation(MPSOperators):
    """A set of cases (scenes) stepped together on one Taichi backend.

    ``Simulation(scene)`` or ``Simulation([scene_a, scene_b, ...])`` (batched; the cases must share
    D, Δt, r_e, ρ and the numerical options). Reads: ``positions()``, ``velocities()``,
    ``pressures()``, ``number_density()``, ``kinds()`` as numpy, per case or all.
    """

    def __init__(self, scenes, arch="cpu", precision=None, init=True, parallel_solves=True):
        scenes = list(scenes) if isinstance(scenes, (list, tuple)) else [scenes]
        self.parallel_solves = bool(parallel_solves)  # a batch's pressure solves on every cpu thread
        self.scenes = scenes
        s0 = scenes[0]
        self.dim = s0.dim
        self.p = s0.p
        for s in scenes[1:]:
            for key in BATCH_SHARED:
                if s.p[key] != s0.p[key] or s.dim != s0.dim:
                    raise ValueError(f"batched cases must share '{key}' ({s.p[key]} vs {s0.p[key]})")
        t0 = time.perf_counter()
        if init:
            self.arch, self.precision = backend.init(arch, precision)
        else:
            cur = backend.current()
            self.arch, self.precision = cur["arch"], cur["precision"]
        self.real = ti.f64 if self.precision == "f64" else ti.f32
        self.np_real = np.float64 if self.precision == "f64" else np.float32  # host arrays for the fields
        self.serial = backend.serial_loops()
        p = self.p
        self.D = float(p.D)
        self.dt = float(p.dt)
        self.re = float(p.re_over_D) * self.D
        self.rho = float(p.rho)
        self.weight_code = weight_code(p.weight)
        self.re_lap = float(p.re_laplacian_over_D) * self.D
        self.lattice = s0.lattice_kind  # n⁰, λ of the initial lattice (hex in 2D by default)
        self.n0, self.lam = lattice_reference(self.D, self.re, self.dim, self.weight_code, self.lattice)
        self.n0_lap, self.lam_lap = lattice_reference(self.D, self.re_lap, self.dim, self.weight_code, self.lattice)
        self.lap_coef = 2.0 * self.dim / (self.lam_lap * self.n0_lap)
        self.cutoff = max(self.re, self.re_lap) + SKIN * self.D
        self.grad_coef = float(self.dim) / self.n0
        self.n1 = lattice_gradient_norm(self.D, self.re, self.dim, self.weight_code, self.lattice)
        self.sym_coef = float(self.dim) / self.n1  # gradient=symmetric
        self.gravity = [0.0] * self.dim
        self.gravity[1] = -float(p.g)
        self.beta, self.gamma, self.alpha = float(p.beta), float(p.gamma), float(p.alpha)
        self.stabilized = p.gradient in ("stabilized", "cmps")
        self.cmps = p.gradient == "cmps"
        self.symmetric = p.gradient == "symmetric"
        self.mixed = p.source == "mixed"
        self.source = p.source
        self.hs_gamma = float(p.hs_gamma)
        self.ds = bool(p.ds)
        self.ds_distance = float(p.ds_distance) * self.D
        self.ds_restore = float(p.ds_restore)
        self.shifting = float(p.shifting)
        self.split = bool(p.pressure_split)
        self.hyper = float(p.hyperviscosity) * self.D**4 / self.dt  # ν₄ = c₄ D⁴/Δt [m⁴/s]
        self.hyper_walls = str(p.hyperviscosity_walls)  # which neighbours its Laplacian sums (hyperviscosity.py)
        self.split_min = float(p.split_min_density)
        # surface_depth: δ = surface_depth × the initial lattice's row spacing (0.93 D hex, D square/cubic)
        self.surface_delta = float(p.surface_depth) * float(s0.lattice_step()[1])
        self.surface_c = 0.9 * lattice_surface_gradient(self.D, self.re, self.dim, self.weight_code, self.lattice)
        self.split_surface_plain = bool(p.split_surface_plain)
        self.mixed_gamma = float(p.mixed_gamma)
        self.clamp = bool(p.clamp_negative)
        self.collision_dist = float(p.collision_distance) * self.D
        self.collision_k = (1.0 + float(p.restitution)) * 0.5
        self._build_particles()
        self._allocate()
        self._upload()
        self.t = 0.0
        self.steps = 0
        self.reorder_interval = int(p.reorder_interval)
        # sort cells 0.6 D wide: strips about as high as the rows of the initial lattice, so that
        # memory runs along rows of particles as it does at the start (the fewest CG iterations)
        self.reorder_cell = 0.6 * self.D
        self.order = np.arange(self.n)  # particle (original index) held by each memory slot
        self._slot = None  # memory slot of each particle (None: the identity)
        # each case's own origin for the sort cells (in its scene's coordinates): a case is
        # ordered the same in a batch as alone
        local0 = self.pos0.copy()
        local0[:, 0] -= self.case_offset[self.case0]
        self._case_lo = np.array([local0[self.case0 == c].min(axis=0) for c in range(self.n_cases)])
        self._sort_origin = self._case_lo[self.case0]  # ... per slot, in memory coordinates
        self._sort_origin[:, 0] += self.case_offset[self.case0]
        self.last_iterations = np.zeros(self.n_cases, np.int32)
        self.last_residual = np.zeros(self.n_cases)
        self.grid.build()
        self.settle_steps = int(round(float(p.settle_time) / self.dt))
        if self.settle_steps > 0:
            self.settle(self.settle_steps, float(p.settle_damping))
        self.setup_seconds = time.perf_counter() - t0

    # ------------------------------------------------------------------ set-up
    def _build_particles(self):
        gap = 2.0 * self.cutoff + 4 * self.D
        pos, vel, kind, case, offsets = [], [], [], [], []
        x_at = 0.0
        for c, s in enumerate(self.scenes):
            ps, vs, ks = s.particles.arrays()
            lo = ps.min(axis=0)
            shift = x_at - lo[0]
            offsets.append(shift)
            q = ps.copy()
            q[:, 0] += shift
            pos.append(q)
            vel.append(vs)
            kind.append(ks)
            case.append(np.full(len(ps), c, np.int32))
            x_at = q[:, 0].max() + gap
        self.case_offset = np.array(offsets)
        self.pos0 = np.concatenate(pos)
        self.vel0 = np.concatenate(vel)
        self.kind0 = np.concatenate(kind).astype(np.int32)
        self.case0 = np.concatenate(case).astype(np.int32)
        self.n = len(self.pos0)
        self.n_cases = len(self.scenes)
        self.counts = {
            name: int((self.kind0 == k).sum()) for name, k in (("fluid", FLUID), ("wall", WALL), ("dummy", DUMMY))
        }
        # domain: the particles' box, with room above an open tank for splashes
        lo = self.pos0.min(axis=0) - 4 * self.D
        hi = self.pos0.max(axis=0) + 4 * self.D
        height = hi[1] - lo[1]
        hi[1] += height
        for c, s in enumerate(self.scenes):
            if s.domain is not None:
                slo, shi = (np.asarray(v, float) for v in s.domain)
                slo[0] += self.case_offset[c]
                shi[0] += self.case_offset[c]
                lo = np.minimum(lo, slo)
                hi = np.maximum(hi, shi)
        self.domain = (lo, hi)

    def _allocate(self):
        d, n, nc, real = self.dim, self.n, self.n_cases, self.real
        self.x = ti.Vector.field(d, real, n)
        self.v = ti.Vector.field(d, real, n)
        self.dv = ti.Vector.field(d, real, n)
        self.dv2 = ti.Vector.field(d, real, n)  # scratch: DS, shifting
        self.pres = ti.field(real, n)
        self.pmin = ti.field(real, n)
        self.ptot = ti.field(real, n)  # pressure_split: the total pressure P_h + p'
        self.psurf = ti.field(real, n)  # Dirichlet value of the total P on free-surface fluid (surface_depth)
        self.href = ti.field(real, nc)  # ... the level of P_h = 0 per case
        self.nd = ti.field(real, n)
        self.kind = ti.field(ti.i32, n)
        self.case = ti.field(ti.i32, n)
        self.surface = ti.field(ti.i32, n)
        self.case_nu = ti.field(real, nc)
        self.max_speed = ti.field(real, nc)
        self.bad = ti.field(ti.i32, ())
        self._assembled = False
        self._tv = ti.Vector.field(d, real, (n, 2))  # scratch of reorder(): x, v
        self._ts = ti.field(real, (n, 2))  # ... P, n*
        self._ti = ti.field(ti.i32, (n, 2))  # ... kind, free-surface flag
        # list capacities: the lattice neighbour count within the radius, with room for compression
        K = lattice_count(self.cutoff / self.D, d)
        # a cell of side 'cutoff' holds up to (floor(cutoff/D) + 1)^d lattice particles (r_e,lap = 4 D:
        # 125 in 3D); the fixed 16 / 48 overflowed at once there
        cap = max(16 if d == 2 else 48, int(math.ceil(1.8 * (math.floor(self.cutoff / self.D) + 1) ** d)))
        self.grid = NeighbourGrid(self.x, self.kind, self.domain[0], self.domain[1], self.cutoff, K, cap)
        self.pair_w = ti.field(real, (n, K))  # w(r_ij) of each list entry at the last assemble
        KM = lattice_count(self.re_lap / self.D, d)
        self.system = PressureSystem(n, nc, KM, self.case, real)
        self.solver = make_solver(
            self.p, self.system, self.pres, self.serial, self.parallel_solves, geometry=self._solver_geometry()
        )

    def _solver_geometry(self):
        """What the multigrid preconditioner needs of the particles: positions, each case's box
        (memory coordinates: its particles' box, 2 D of margin, up to the domain's top as the tank
        is open upwards), D, the Laplacian's radius and each case's count of pressure rows."""
        lo = np.zeros((self.n_cases, self.dim))
        hi = np.zeros((self.n_cases, self.dim))
        count = np.zeros(self.n_cases)
        for c in range(self.n_cases):
            q = self.pos0[self.case0 == c]
            lo[c] = q.min(axis=0) - 2 * self.D
            hi[c] = q.max(axis=0) + 2 * self.D
            hi[c, 1] = max(hi[c, 1], self.domain[1][1])
            count[c] = ((self.case0 == c) & (self.kind0 != DUMMY)).sum()
        return {"x": self.x, "lo": lo, "hi": hi, "D": self.D, "r_lap": self.re_lap, "count": count}

    def _upload(self):
        self.x.from_numpy(self.pos0.astype(self.np_real))
        self.v.from_numpy(self.vel0.astype(self.np_real))
        self.kind.from_numpy(self.kind0)
        self.case.from_numpy(self.case0)
        self.pres.fill(0)
        self.nd.fill(0)
        # pressure_split: P_h = ρ g (y_ref − y), y_ref the highest initial fluid particle of each case,
        # + δ with surface_depth (the real surface): still water is p' ≡ 0 with either, as the dry walls'
        # p' = 0 (P = P_h) and the α term (ρα/Δt² p') need
        fl = self.kind0 == FLUID
        self.href.from_numpy(
            np.array(
                [self.pos0[fl & (self.case0 == c), 1].max() + self.surface_delta for c in range(self.n_cases)],
                self.np_real,
            )
        )
        self.case_nu.from_numpy(np.array([float(s.p.nu) for s in self.scenes]))
        self._forced = any(s.body_force is not None for s in self.scenes)
        # the body force of each case (set on the host by set_forces), passed to the explicit kernel
        # as an argument: far cheaper than a field's from_numpy every step
        self.case_force = np.zeros((self.n_cases, self.dim), self.np_real)

    # ------------------------------------------------------------------ kernels
    def explicit(self, dt):
        """The explicit step (``_explicit``); it moves the particles."""
        self._explicit(dt, self.case_force)
        self._assembled = False

    def collide(self, dt):
        """The collision correction (``_collide``); it moves the particles."""
        self._collide(dt)
        self._assembled = False

    @ti.kernel
    def _explicit(self, dt_arg: ti.f64, force: ti.types.ndarray()):
        """u* = u + Δt (ν ⟨∇²u⟩ + g + f_ext);  r* = r + Δt u*  (fluid particles); f_ext of case c is
        ``force[c, :]`` (host array, the working precision)."""
        dt = ti.cast(dt_arg, self.real)  # the host passes f64; compute in the working precision
        g = ti.Vector(self.gravity) * ti.static(0.0 if self.split else 1.0)  # split: in the correction
        if ti.static(self.hyper > 0):
            # hyperviscosity −ν₄ ⟨∇²⟩⟨∇²⟩u, ν₄ = c₄ D⁴/Δt (option ``hyperviscosity`` = c₄): the Laplacian model applied
            # twice, with ⟨∇²u⟩ = 0 taken at the walls, i.e. the square of the fluid block of the
            # (symmetric, negative semi-definite) Laplacian matrix: dissipative on any geometry. It damps
            # the lattice-scale mode that the projection with the MPS gradient amplifies (its symbol
            # N G / (n⁰L) reaches −0.004 at k ≈ (2.45, −2.51)/D on the hex lattice: 1.004 a step, σ ≈ 4 s⁻¹)
            # by c₄ (L(k)D²)² = 13.7 c₄ a step (L(k) = 3.70/D²), while a sloshing mode loses c₄ (kD)⁴ a step
            # (7.5e-10 c₄ ... at D = 0.01: nothing); explicit stability: 13.9 c₄ < 2 (L_max = 3.73/D²).
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                lv = ti.Vector.zero(self.real, self.dim)
                if self.kind[i] == FLUID:
                    lv = hyper_laplacian(self, self.v, i)
                self.dv2[i] = lv
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.kind[i] == FLUID:
                    c = self.case[i]
                    f = ti.Vector([force[c, k] for k in ti.static(range(self.dim))])
                    self.dv[i] = dt * (
                        self.case_nu[c] * viscous_laplacian(self, self.dv2, i)
                        - ti.static(self.hyper) * hyper_laplacian(self, self.dv2, i)
                        + g
                        + f
                    )
        else:
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.kind[i] == FLUID:
                    c = self.case[i]
                    f = ti.Vector([force[c, k] for k in ti.static(range(self.dim))])
                    self.dv[i] = dt * (self.case_nu[c] * self.laplacian(self.v, i) + g + f)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                self.v[i] += self.dv[i]
                self.x[i] += dt * self.v[i]

    @ti.kernel
    def _collide(self, dt_arg: ti.f64):
        """Pairs closer than collision_distance·D that approach lose (1+e)/2 of their normal
        relative velocity (equal masses; walls count as fluid of the same density, at rest):
        u_i −= (1+e)/2 ((u_i − u_j)·e_ij) e_ij  for (u_i − u_j)·e_ij > 0 (MPS-Basic)."""
        dt = ti.cast(dt_arg, self.real)  # the host passes f64; compute in the working precision
        cd = ti.static(self.collision_dist)
        k1 = ti.static(self.collision_k)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                du = ti.Vector.zero(self.real, self.dim)
                xi, vi = self.x[i], self.v[i]
                for k in range(self.grid.nnbr[i]):  # every kind (the lists hold no lost particle)
                    j = self.grid.nbr[i, k]
                    rij = self.x[j] - xi
                    d2 = rij.norm_sqr()
                    if 0 < d2 < cd * cd:
                        dist = ti.sqrt(d2)
                        vn = (vi - self.v[j]).dot(rij) / dist
                        if vn > 0:
                            du -= k1 * vn * rij / dist
                self.dv[i] = du
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                self.v[i] += self.dv[i]
                self.x[i] += dt * self.dv[i]

    @ti.func
    def p_hydro(self, i):
        """P_h_i = ρ g (y_ref − y_i) (pressure_split; y_ref: the case's highest initial fluid particle)."""
        return ti.static(self.rho * float(self.p.g)) * (self.href[self.case[i]] - self.x[i][1])

    @ti.func
    def _surface_pressure(self, i):
        """Total P of free-surface fluid particle i (option ``surface_depth``). Why: a particle stands
        for a cell, so the real surface lies δ (half a row) above its centre; P = 0 at the centres put
        the whole field half a row low (the still tank's floor carried 1.6 % less than the water's
        weight). P there is the hydrostatic pressure at depth δ, P_s = ρ g δ s, s the share of a flat
        top the particle's surface faces up: s = clamp(∇C·ĝ / (0.9 |∇C|_flat), 0, 1), ∇C the
        concentration gradient (inward normal × |∇C|, operators.py), |∇C|_flat its value at a flat top
        of the initial lattice (weight.lattice_surface_gradient; 0.52/D on the hex lattice). Flat or
        gently sloped tops (up to ~26°): ρgδ; vertical faces, undersides, ill-defined normals: 0
        (as before); drops and spray (n* < split_min_density n⁰): 0. Wall and dummy neighbours count
        only where they are not above i: the surface meets a wall at a right angle (the dry wall
        above the water line would tilt the normal of the last particle by 30°). The hydrostatic
        limit of the surface-offset treatments of MPS (Tsukamoto & Koshizuka's virtual surface
        particles; Shibata et al.'s space potential particles) and of the ghost-fluid free surface."""
        ps = ti.cast(0, self.real)
        if ti.static(self.surface_delta > 0):
            if self.nd[i] >= ti.static(self.split_min * self.n0):
                g = ti.Vector(self.gravity)
                gc = ti.Vector.zero(self.real, self.dim)
                xi = self.x[i]
                for k in range(self.grid.nnbr[i]):
                    j = self.grid.nbr[i, k]
                    rij = self.x[j] - xi
                    if self.kind[j] == FLUID or rij.dot(g) >= 0:
                        gc += rij * self.w_over_r2(i, k, rij, False)
                up = self.grad_coef * gc.dot(g) / ti.static(float(self.p.g) * self.surface_c)
                ps = ti.static(self.rho * float(self.p.g) * self.surface_delta) * ti.min(ti.max(up, 0), 1)
        return ps

    @ti.kernel
    def _assemble(self, dt_arg: ti.f64):
        """n*, free-surface flags (n* < β n⁰ → Dirichlet P = 0), and the rows of
        −⟨∇²P⟩_i + (ρα/Δt²) P_i = γ (ρ/Δt²)(n*_i − n⁰)/n⁰  on fluid + wall particles."""
        dt = ti.cast(dt_arg, self.real)  # the host passes f64; compute in the working precision
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            s = ti.cast(0, self.real)
            if self.carries_pressure(i):
                s = self.number_density_at(i, True)
            self.nd[i] = s
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            self.surface[i] = 1 if self.carries_pressure(i) and self.nd[i] < self.beta * self.n0 else 0
        if ti.static(self.surface_delta > 0):  # Dirichlet value of the total P on surface fluid
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                ps = ti.cast(0, self.real)
                if self.kind[i] == FLUID and self.surface[i] == 1:
                    ps = self._surface_pressure(i)
                self.psurf[i] = ps
        if ti.static(self.split):  # pres holds the total P between steps; the solve is for p' = P − P_h
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.carries_pressure(i):
                    self.pres[i] -= self.p_hydro(i)
        self.system.nrows[None] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.carries_pressure(i) and self.surface[i] == 0:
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
                known = ti.cast(0, self.real)  # split: Σ a_ij p'_j over surface neighbours (Dirichlet p' = −P_h)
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
                        # Dirichlet: split p' = P_s − P_h on surface fluid (0 on dry walls); unsplit P = P_s
                        if ti.static(self.split):
                            known -= a * self.p_hydro(j)
                        if ti.static(self.surface_delta > 0):
                            known += a * self.psurf[j]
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
                m = lo + up
                if over > 0:  # one atomic per row, outside the neighbour loop (lavapipe drops the row otherwise)
                    self.grid.overflow[1] += over
                self.system.ncol[i] = m
                self.system.diag[i] = diag + self.rho * self.alpha / (dt * dt)
                dens = self.rho / (dt * dt) * (self.nd[i] - self.n0) / self.n0
                if ti.static(self.mixed):
                    div = self.divergence(self.v, i)
                    self.system.b[i] = (1 - self.mixed_gamma) * (-self.rho / dt) * div + self.mixed_gamma * dens
                elif ti.static(self.source == "hs" or self.source == "ecs"):
                    # HS (Khayyer & Gotoh 2009): b = (ρ/(n⁰Δt)) Dn*/Dt, Dn/Dt from the pair velocities
                    # (operators.number_density_rate), + hs_gamma (ρ/Δt²)(n* − n⁰)/n⁰
                    rate = self.number_density_rate_stored(self.v, i) / self.n0  # (Dn*/Dt)/n⁰
                    b = self.rho / dt * rate + self.hs_gamma * dens
                    if ti.static(self.source == "ecs"):
                        # ECS (Khayyer & Gotoh 2011), with n*, Dn*/Dt of this step:
                        # + (ρ/Δt) |(n* − n⁰)/n⁰| (Dn*/Dt)/n⁰ + (ρ/Δt²) |Δt (Dn*/Dt)/n⁰| (n* − n⁰)/n⁰
                        err = (self.nd[i] - self.n0) / self.n0
                        b += self.rho / dt * ti.abs(err) * rate + ti.abs(dt * rate) * dens
                    self.system.b[i] = b
                else:
                    self.system.b[i] = self.gamma * dens
                if ti.static(self.split or self.surface_delta > 0):
                    self.system.b[i] += known
            else:
                self.system.ncol[i] = 0
                self.system.diag[i] = 1
                self.system.b[i] = 0
                self.pres[i] = 0
                if ti.static(self.surface_delta > 0):
                    if self.kind[i] == FLUID:
                        self.pres[i] = self.psurf[i]  # total P = P_s on the free surface (surface_depth)
                if ti.static(self.split):
                    if self.kind[i] == FLUID:
                        self.pres[i] -= self.p_hydro(i)  # total P = 0 (or P_s) on the free surface
                    # dry walls and dummies: p' = 0 (left out of the split gradient, gradient_wet)

    def assemble(self, dt):
        """n*, free surface and the PPE rows at the current positions (``_assemble``)."""
        self._assemble(dt)
        self._assembled = True

    def correct(self, dt):
        """The pressure-gradient correction (``_correct``), at the positions of the last
        ``assemble``, whose pair weights it reuses; it moves the particles, so it needs a new
        ``assemble`` before it runs again."""
        if not self._assembled:
            raise RuntimeError("Simulation.correct needs Simulation.assemble at the current positions first")
        self._correct(dt)
        if self.split:
            self._finish_split()
        if self.shifting > 0:
            self._shift()
        self._assembled = False

    @ti.kernel
    def _correct(self, dt_arg: ti.f64):
        """P ← max(P, 0) (option); u' = −(Δt/ρ)⟨∇P⟩; u = u* + u'; r = r* + Δt u' (fluid)."""
        dt = ti.cast(dt_arg, self.real)  # the host passes f64; compute in the working precision
        if ti.static(self.split):
            self._correct_split(dt)
        else:
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if ti.static(self.clamp):
                    if self.pres[i] < 0:
                        self.pres[i] = 0
            if ti.static(self.cmps):  # the pair terms need P̂ of both particles: one loop for P̂
                ti.loop_config(serialize=self.serial)
                for i in range(self.n):
                    pm = self.pres[i]
                    if self.carries_pressure(i):
                        pm = self.neighbourhood_min(self.pres, i)
                    self.pmin[i] = pm
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.kind[i] == FLUID:
                    if ti.static(self.cmps):
                        self.dv[i] = -dt / self.rho * self.gradient_cmps(self.pres, self.pmin, i, True)
                    elif ti.static(self.symmetric):
                        self.dv[i] = -dt / self.rho * self.gradient_symmetric(self.pres, i)
                    else:
                        pm = self.pres[i]
                        if ti.static(self.stabilized):
                            pm = self.neighbourhood_min(self.pres, i)
                        self.dv[i] = -dt / self.rho * self.gradient(self.pres, i, pm, True)
        if ti.static(self.ds):  # dynamic stabilization from u* + u' (operators.dynamic_stabilization)
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.kind[i] == FLUID:
                    self.dv2[i] = self.dv[i] + self.dynamic_stabilization(
                        i, self.dv, self.ds_distance, self.ds_restore, dt
                    )
            ti.loop_config(serialize=self.serial)
            for i in range(self.n):
                if self.kind[i] == FLUID:
                    self.dv[i] = self.dv2[i]
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                self.v[i] += self.dv[i]
                self.x[i] += dt * self.dv[i]

    @ti.func
    def _correct_split(self, dt):
        """pressure_split: P = P_h + p', P_h = ρ g (y_ref − y) (hydrostatic below the initial level
        y_ref), whose gradient −ρg cancels gravity analytically; the PPE is solved for p' (Dirichlet
        p' = −P_h on the free surface, i.e. P = 0 there). Interior fluid: u' = −(Δt/ρ)⟨∇p'⟩ (the option
        ``gradient``; gravity left out of the explicit step), surface particles too (their p' = −P_h
        is known). Fluid particles with n* < ``split_min_density`` n⁰ (spray, drops, thin jets: a flat
        surface's top row has 0.65 n⁰) keep the unsplit model — u' = Δt g − (Δt/ρ)⟨∇P⟩ with the
        stabilised gradient of the total P — so a detached drop still falls. The clamp acts on the total P; ``pres`` holds the total afterwards."""
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            pt = ti.cast(0, self.real)
            if self.carries_pressure(i) and not (self.kind[i] == WALL and self.surface[i] == 1):
                ph = self.p_hydro(i)
                pt = self.pres[i] + ph
                if ti.static(self.clamp):
                    if pt < 0:
                        pt = 0
                        self.pres[i] = -ph
            self.ptot[i] = pt
        g = ti.Vector(self.gravity)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                if self.nd[i] < ti.static(self.split_min * self.n0):  # spray, drops: unsplit
                    pm = self.neighbourhood_min(self.ptot, i)
                    self.dv[i] = dt * g - dt / self.rho * self.gradient(self.ptot, i, pm, True)
                else:
                    self.dv[i] = -dt / self.rho * self.gradient_wet(self.pres, i)

    @ti.func
    def gradient_wet(self, f, i):
        """⟨∇p'⟩_i of pressure_split: the option ``gradient`` (stabilized, plain or symmetric) over the
        neighbours that are wet — dry wall particles (free-surface flagged: above the water) are left
        out, as their p' (P = 0 there) says nothing about the fluid; dummies take p' = 0 (hydrostatic)."""
        g = ti.Vector.zero(self.real, self.dim)
        xi, fi = self.x[i], f[i]
        if ti.static(self.symmetric) and (ti.static(not self.split_surface_plain) or self.surface[i] == 0):
            for k in range(self.grid.nnbr[i]):
                j = self.grid.nbr[i, k]
                if not (self.kind[j] == WALL and self.surface[j] == 1):
                    rij = self.x[j] - xi
                    r = rij.norm()
                    rs = ti.select(r > 0, r, 1)
                    g -= (fi + f[j]) * weight_derivative(r, self.re, self.weight_code) * rij / rs
            g *= self.sym_coef
        else:
            base = fi
            if ti.static(self.stabilized and not self.symmetric) and (
                ti.static(not self.split_surface_plain) or self.surface[i] == 0
            ):
                for k in range(self.grid.npres[i]):
                    j = self.grid.nbr[i, k]
                    if not (self.kind[j] == WALL and self.surface[j] == 1):
                        if (self.x[j] - xi).norm_sqr() < self.re * self.re:
                            base = ti.min(base, f[j])
            for k in range(self.grid.npres[i]):
                j = self.grid.nbr[i, k]
                if not (self.kind[j] == WALL and self.surface[j] == 1):
                    rij = self.x[j] - xi
                    g += (f[j] - base) * rij * self.w_over_r2(i, k, rij, True)
            g *= self.grad_coef
        return g

    @ti.kernel
    def _finish_split(self):
        """pres ← the total pressure (reads, probes, the next step's warm start)."""
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            self.pres[i] = self.ptot[i]

    @ti.kernel
    def _shift(self):
        """Particle shifting (the Fickian form of Lind et al. 2012, coefficient per step):
        δr_i = −s D² ∇C_i (operators.concentration_gradient, s = ``shifting``), for fluid particles; on
        the free surface (n* < β n⁰, ``surface``) the component along ∇C (the surface normal) is
        removed, so the surface does not diffuse outward. Velocities are not re-interpolated."""
        s = ti.static(self.shifting * self.D * self.D)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                gc = self.concentration_gradient(i)
                d = -s * gc
                if self.surface[i] == 1:
                    g2 = gc.norm_sqr()
                    if g2 > 0:
                        d -= d.dot(gc) / g2 * gc
                self.dv2[i] = d
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                self.x[i] += self.dv2[i]

    @ti.kernel
    def check(self) -> ti.i32:
        """Per-case max fluid speed; returns 1 if any position, velocity or pressure is not finite."""
        self.scan_particles()
        return self.bad[None]

    @ti.func
    def scan_particles(self):
        """Per-case max fluid speed into ``max_speed``; ``bad[None]`` = 1 if any non-dummy particle has
        a non-finite position, velocity or pressure (the Runner's guard scan runs this too)."""
        ti.loop_config(serialize=self.serial)
        for c in range(self.n_cases):
            self.max_speed[c] = 0
        self.bad[None] = 0
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            kd = self.kind[i]
            if kd != DUMMY:  # lost particles too: a NaN position is dropped as lost by the grid
                s = self.v[i].norm()
                if kd == FLUID:
                    ti.atomic_max(self.max_speed[self.case[i]], s)
                q = s + self.x[i].norm() + ti.abs(self.pres[i])
                if self.not_finite(q):
                    self.bad[None] = 1

    @ti.func
    def not_finite(self, q):
        """NaN or ±inf (backend.not_finite: from the exponent bits, as fast-math folds q != q away)."""
        return not_finite(q, self.real)

    # ------------------------------------------------------------------ stepping
    def set_forces(self, t):
        """Each case's body force at time t into ``case_force`` (host; the next explicit step uses it)."""
        for c, s in enumerate(self.scenes):
            if s.body_force is not None:
                self.case_force[c] = s.body_force(t)

    def assemble_pressure_system(self):
        """Steps 1-4 of a time step: forcing, explicit move, (memory re-sort when due), neighbour
        grid, collision, n* and the PPE rows (``self.system``), ready for the solve (tests inspect
        the system at this point)."""
        dt = self.dt
        if self._forced:
            self.set_forces(self.t)
        self.explicit(dt)
        if self.reorder_interval > 0 and self.steps > 0 and self.steps % self.reorder_interval == 0:
            self.reorder(rebuild=False)  # the grid is rebuilt next, in the new slots
        self.grid.build()
        if self.p.collision:
            self.collide(dt)
        self.assemble(dt)

    def step(self, n=1):
        """Advance n time steps."""
        p = self.p
        for _ in range(n):
            self.assemble_pressure_system()
            self.last_iterations, self.last_residual = self.solver.solve(float(p.tol), int(p.max_iter))
            self.correct(self.dt)
            self.steps += 1
            self.t = self.steps * self.dt

    def settle(self, n, damping):
        """Damped settling before t = 0 (option ``settle_time``; dynamic relaxation): ``n`` steps with
        gravity only (no body force), each followed by u ← (1 − ``damping``) u on the fluid, so the
        start-up transient (the water compresses until the floor carries ρgh: P = 0 at the start)
        leaves no motion behind. Then t and the step count start from 0, positions and pressures
        (the solver's warm start) as settled."""
        forced, force = self._forced, self.case_force.copy()
        self._forced = False
        self.case_force[:] = 0
        for _ in range(n):
            self.step(1)
            self._damp(1.0 - damping)
        self._forced = forced
        self.case_force[:] = force
        self.t = 0.0
        self.steps = 0

    @ti.kernel
    def _damp(self, factor: ti.f64):
        f = ti.cast(factor, self.real)
        ti.loop_config(serialize=self.serial)
        for i in range(self.n):
            if self.kind[i] == FLUID:
                self.v[i] *= f

    def reorder(self, rebuild=True):
        """Re-sort the particles in memory by rows of small cells (``reorder_cell``, within each case),
        so that neighbours sit near each other in memory again: over a long run the particles mix,
        the neighbour loops lose their cache locality and the ssor sweeps (which follow memory
        order) their good ordering — the CG needs more iterations with every step after a sort.
        Particles stay in their case's block; lost ones go to the end of it. Reads
        (positions(), kinds(), ...) keep the particles' original order. The order is found on the
        host (one copy of x and kind), the fields are permuted on the device; ``rebuild`` rebuilds
        the neighbour lists for the new slots (the time step builds them next anyway)."""
        x = self.x.to_numpy().astype(np.float64)
        ok = np.isfinite(x).all(axis=1) & (self.kind.to_numpy() != LOST)
        # one integer key a slot: case, then the row of sort cells (y), then z, then x; lost
        # particles (and any non-finite position) go to the end of their case's block
        bits = 48 // self.dim
        top = (1 << bits) - 1
        cell = np.floor((x - self._sort_origin) / self.reorder_cell)
        cell[~ok] = top
        cell = np.clip(cell, 0, top).astype(np.int64)
        key = self.case0.astype(np.int64) << 48
        axes = (1, 2, 0) if self.dim == 3 else (1, 0)
        for n, a in enumerate(axes):
            key |= cell[:, a] << (bits * (self.dim - 1 - n))
        perm = np.argsort(key, kind="stable")  # new slot j takes the particle of slot perm[j]
        self._permute(perm.astype(np.int32))
        self._assembled = False  # the stored pair weights are by slot
        self.order = self.order[perm]
        self._slot = np.empty(self.n, np.int64)
        self._slot[self.order] = np.arange(self.n)
        if rebuild:
            self.grid.build()  # lists in the new slots

    @ti.kernel
    def _permute(self, perm: ti.types.ndarray()):
        """Slot j takes the particle of slot perm[j]: x, v, P, kind, n*, free-surface flag."""
        ti.loop_config(serialize=self.serial)
        for j in range(self.n):
            k = perm[j]
            self._tv[j, 0] = self.x[k]
            self._tv[j, 1] = self.v[k]
            self._ts[j, 0] = self.pres[k]
            self._ts[j, 1] = self.nd[k]
            self._ti[j, 0] = self.kind[k]
            self._ti[j, 1] = self.surface[k]
        ti.loop_config(serialize=self.serial)
        for j in range(self.n):
            self.x[j] = self._tv[j, 0]
            self.v[j] = self._tv[j, 1]
            self.pres[j] = self._ts[j, 0]
            self.nd[j] = self._ts[j, 1]
            self.kind[j] = self._ti[j, 0]
            self.surface[j] = self._ti[j, 1]

    # ------------------------------------------------------------------ reads
    def _sel(self, arr, case):
        """``arr`` per memory slot → per particle in the original order, one case or all."""
        if self._slot is not None:
            arr = arr[self._slot]
        return arr if case is None else arr[self.case0 == case]

    def positions(self, case=None, local=True):
        x = self.x.to_numpy().astype(float)
        if local:
            x[:, 0] -= self.case_offset[self.case0]
        return self._sel(x, case)

    def velocities(self, case=None):
        return self._sel(self.v.to_numpy().astype(float), case)

    def pressures(self, case=None):
        return self._sel(self.pres.to_numpy().astype(float), case)

    def number_density(self, case=None):
        return self._sel(self.nd.to_numpy().astype(float), case)

    def kinds(self, case=None):
        return self._sel(self.kind.to_numpy(), case)

    def free_surface(self, case=None):
        return self._sel(self.surface.to_numpy(), case)

    def lost(self):
        k = self._sel(self.kind.to_numpy(), None)
        return np.bincount(self.case0[k == LOST], minlength=self.n_cases)

    def overflows(self):
        o = self.grid.overflow.to_numpy()
        return {"cell": int(o[0]), "neighbour_list": int(o[1])}
