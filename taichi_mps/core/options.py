"""The numerical options every scene accepts, in four groups, each a typed record that checks itself:

* :class:`ModelOptions` — the physics and the model's parts (core/model/): what is computed;
* :class:`SolverOptions` — the pressure solve and its preconditioners (solvers/), the memory order:
  how it is computed;
* :class:`RunOptions` — what a run records (probes, frames, snapshots) and its size limit;
* :class:`GuardOptions` — the run-time guards' thresholds (output/guards.py).

A field's default is the option's default; ``--set NAME=VALUE`` parses the text into the field's type
(scene.coerce). :data:`NUMERICS` is the merged view (name → default) the scenes, the command line and
the sweeps read; batched cases share every model and solver option (:data:`BATCH_SHARED`), as the
fields and kernels of a Simulation hold them as constants.
"""

import math
from dataclasses import dataclass, fields
from typing import ClassVar


class SceneError(ValueError):
    """A problem with a scene or its parameters; the message says what to change."""


@dataclass(frozen=True)
class OptionGroup:
    """A group of options: ``from_params(p)`` reads them from resolved parameters, ``validate()``
    raises SceneError with one line naming what to change."""

    CHOICES: ClassVar[dict] = {}

    @classmethod
    def names(cls):
        return tuple(f.name for f in fields(cls))

    @classmethod
    def defaults(cls):
        return {f.name: f.default for f in fields(cls)}

    @classmethod
    def from_params(cls, p):
        return cls(**{name: p[name] for name in cls.names()})

    def validate(self):
        for key, choices in self.CHOICES.items():
            if getattr(self, key) not in choices:
                raise SceneError(f"{key}={getattr(self, key)}: use one of {', '.join(choices)}")
        return self


@dataclass(frozen=True)
class ModelOptions(OptionGroup):
    """The physics and the model (core/model/; docs/method.md, the defaults from docs/hydrostatics.md)."""

    re_over_D: float = 2.1  # influence radius r_e / D (number density, gradient)
    re_laplacian_over_D: float = 2.1  # influence radius of the Laplacian (viscosity, PPE); the study: 4.0
    weight: str = "standard"  # standard: r_e/r - 1, linear: (r_e - r)/r_e
    weight_core: float = 0.65  # the standard weight taken at max(r, this x D): bounded for pairs squeezed
    # together at an impact (0: none, MPS-Basic's; below 1, the lattice spacing, so that n0 and lambda stay; above
    # 0.54, the distance at which water slides past a hex wall's particles; core/weight.py; docs/validation.md §7)
    lattice: str = "auto"  # initial lattice, one particle per D^d: hex (2D triangular; the square lattice is
    # unstable in still water, docs/hydrostatics.md), square (cubic); auto = hex in 2D, square in 3D
    rho: float = 1000.0  # density [kg/m^3]
    g: float = 9.81  # gravity [m/s^2], along -y
    beta: float = 0.97  # free surface where n* < beta n0
    beta_wall: float = 0.0  # wall particles count as dry (above the water) where n* < beta_wall n0 (0: beta)
    source: str = "hs"  # PPE source (model/source.py): hs (Khayyer & Gotoh 2009), ecs (+ their 2011
    # error-compensating terms), density (gamma (n* - n0)/n0, MPS-Basic's) or adjoint (hs with the rate as the
    # divergence of the gradient's kernel: the projection never amplifies; model/adjoint_source.py)
    gamma: float = 0.2  # relaxation of the density source (MPS-Basic: 0.2)
    hs_gamma: float = 0.0  # weight of the density term (rho/dt^2)(n* - n0)/n0 added to the hs / ecs source
    source_rate: str = "exact"  # the hs / ecs source's rate Dn*/Dt: exact (the weight's own slope, which jumps
    # where a pair crosses r_e), smooth (a C1 kernel's slope, scaled alike; model/smooth_rate.py) or slip
    # (fluid-wall pairs by their velocity along the wall normal; model/slip_rate.py) or smooth_slip (both)
    volume_relaxation: float = 0.0  # > 0: time constant [s] of a term restoring each case's mean interior
    # n*/n0 to its first-step value, a uniform divergence (model/volume_source.py; 0: off)
    wall_relaxation: float = 0.0  # > 0: time constant [s] of a term expanding compressed fluid particles
    # that have a wall neighbour, (rho/dt) max(n*/n0 - 1, 0)/tau (model/wall_relaxation.py; 0: off)
    wall_relaxation_scope: str = "particle"  # ... on each particle's own n*/n0 - 1 (particle) or on the
    # mean of the case's wall layer (layer: blind to the sliding's per-particle compressions)
    alpha: float = 0.45e-9  # compressibility [1/Pa] added to the PPE diagonal as rho*alpha/dt^2
    pressure_split: bool = True  # P = P_h + p', P_h = rho g (y_ref - y) from the highest initial fluid
    # particle, its gradient cancelling gravity exactly; the PPE solves for p' (model/hydrostatic.py)
    split_min_density: float = 0.5  # ... fluid particles with n* below this x n0 (drops, spray) keep the unsplit model
    split_surface_plain: bool = True  # ... free-surface particles take the plain gradient of p'
    gradient: str = "stabilized"  # stabilized (P_hat = neighbourhood min of P) or plain (P_hat = P_i)
    surface_gradient: str = "corrected"  # free-surface particles' pressure gradient: corrected (the corrective
    # matrix of their half neighbourhood, Khayyer & Gotoh 2011), mps (as inside: they feel ~58 % of the slope) or
    # tangential (the correction's component along the surface alone; model/surface_gradient.py)
    clamp_negative: bool = True  # negative pressures set to 0 after the solve
    surface_depth: float = 0.0  # Dirichlet value on free-surface fluid: the hydrostatic pressure at the depth of
    # surface_depth rows of the initial lattice below the real surface (model/free_surface.py; 0: P = 0)
    surface_pressure: str = "hydrostatic"  # ... that value: hydrostatic (rho g delta on tops facing up) or
    # extrapolated (delta times the last pressure's slope along the normal; model/surface_extrapolation.py)
    hyperviscosity: float = 0.005  # c4 of a -nu4 lap(lap u) term in the explicit step, nu4 = c4 D^4/dt (0: off;
    # model/viscosity.py): damps lattice-scale modes only
    hyperviscosity_walls: str = "neumann"  # ... its Laplacians over fluid and wall neighbours (dirichlet) or
    # over fluid neighbours alone (neumann: blind to the wall's shear)
    hyperviscosity_time: float = 0.03  # ... on a fixed time scale: nu4 = c4 D^4 / (k sqrt(D/g)), k this value,
    # so that it does not grow as dt shrinks (0: nu4 = c4 D^4/dt; model/fixed_hyperviscosity.py)
    collision: bool = True  # particle-collision correction (MPS-Basic; model/collision.py)
    collision_distance: float = 0.75  # ... for pairs closer than this fraction of D (MPS-Basic: 0.5, made for
    # the square lattice; on the triangular one wall particles are 1.075 D apart: docs/extremes.md)
    restitution: float = 0.2  # ... coefficient of restitution e; impulse factor (1 + e)
    collision_walls: str = "pair"  # ... fluid-wall pairs along the pair (pair) or along the wall's normal alone
    # (normal: water slides along a wall freely; model/collision.py)
    ds: bool = False  # dynamic stabilization (after Tsuruta, Khayyer & Gotoh 2013; model/dynamic_stabilization.py)
    ds_distance: float = 0.9  # ... pairs closer than this (in D) are pushed back
    ds_restore: float = 0.5  # ... share of the distance deficit restored per step (0: only stop the approach)
    shifting: float = 0.0  # particle shifting dr = -shifting D^2 grad C each step (0: off; Lind et al. 2012;
    # model/shifting.py)
    tank_motion: str = "frame"  # a scene's tank motion: frame (water in the tank's frame, the frame terms added;
    # model/tank_frame.py) or walls (the walls moved, the water in the inertial frame; model/moving_walls.py)

    CHOICES: ClassVar[dict] = {
        "weight": ("standard", "linear"),
        "lattice": ("auto", "square", "hex"),
        "source": ("density", "hs", "ecs", "adjoint"),
        "source_rate": ("exact", "smooth", "slip", "smooth_slip"),
        "collision_walls": ("pair", "normal"),
        "wall_relaxation_scope": ("particle", "layer"),
        "gradient": ("stabilized", "plain"),
        "surface_gradient": ("mps", "corrected", "tangential"),
        "hyperviscosity_walls": ("dirichlet", "neumann"),
        "surface_pressure": ("hydrostatic", "extrapolated"),
        "tank_motion": ("frame", "walls"),
    }

    def validate(self):
        if not (isinstance(self.rho, (int, float)) and self.rho > 0):
            raise SceneError(f"rho={self.rho}: must be positive (--set rho=...)")
        if self.re_laplacian_over_D <= 1.0:
            raise SceneError(
                f"re_laplacian_over_D={self.re_laplacian_over_D}: the Laplacian radius must exceed D "
                "(use e.g. 2.1 or 4.0)"
            )
        if not 0.0 <= self.weight_core < 1.0:
            raise SceneError(f"weight_core={self.weight_core}: give a fraction of D in [0, 1) (e.g. 0.8; 0: no core)")
        if self.re_over_D <= 1.0:
            raise SceneError(f"re_over_D={self.re_over_D}: the influence radius must exceed D (use e.g. 2.1)")
        if not 0 < self.beta <= 1:
            raise SceneError(f"beta={self.beta}: use 0 < beta <= 1 (default 0.97)")
        if not 0 <= self.beta_wall <= 1:
            raise SceneError(f"beta_wall={self.beta_wall}: use 0 < beta_wall <= 1, or 0 (the same as beta)")
        if not 0 < self.ds_distance < 1.5:
            raise SceneError(f"ds_distance={self.ds_distance}: use 0 < ds_distance < 1.5 (in D; default 0.9)")
        if not 0 <= self.ds_restore <= 1:
            raise SceneError(f"ds_restore={self.ds_restore}: use 0 <= ds_restore <= 1 (default 0.5)")
        if not 0 <= self.shifting <= 0.5:
            raise SceneError(f"shifting={self.shifting}: use 0 <= shifting <= 0.5 (0: off)")
        if not 0 <= self.hyperviscosity <= 0.1:
            raise SceneError(
                f"hyperviscosity={self.hyperviscosity}: use 0 <= hyperviscosity <= 0.1 (nu4 = c4 D^4/dt; "
                "explicit stability needs c4 < 0.14)"
            )
        if not 0 <= self.hyperviscosity_time <= 10:
            raise SceneError(
                f"hyperviscosity_time={self.hyperviscosity_time}: use 0 <= hyperviscosity_time <= 10 "
                "(k of nu4 = c4 D^4 / (k sqrt(D/g)); 0: nu4 = c4 D^4/dt)"
            )
        if not 0 <= self.split_min_density <= 1:
            raise SceneError(
                f"split_min_density={self.split_min_density}: use 0 <= split_min_density <= 1 (default 0.5)"
            )
        if self.volume_relaxation < 0:
            raise SceneError(
                f"volume_relaxation={self.volume_relaxation}: give a time constant in seconds > 0, or 0 (off)"
            )
        if self.wall_relaxation < 0:
            raise SceneError(f"wall_relaxation={self.wall_relaxation}: give a time constant in seconds > 0, or 0 (off)")
        if self.surface_pressure == "extrapolated" and not self.surface_depth > 0:
            raise SceneError(
                "surface_pressure=extrapolated: give the depth it extrapolates over, e.g. --set surface_depth=0.5"
            )
        if self.hs_gamma < 0:
            raise SceneError(f"hs_gamma={self.hs_gamma}: must be >= 0")
        if self.source_rate != "exact" and self.source not in ("hs", "ecs"):
            raise SceneError(
                f"source_rate={self.source_rate}: the rate of the hs and ecs sources; "
                f"source={self.source} has none (use source=hs, or leave source_rate out)"
            )
        return super().validate()


@dataclass(frozen=True)
class SolverOptions(OptionGroup):
    """The pressure solve (solvers/; docs/solvers.md) and the particles' memory order."""

    solver: str = "cg"  # cg (preconditioned conjugate gradient) or jacobi (Jacobi iteration)
    preconditioner: str = "auto"  # of cg: jacobi, ssor or mic (sequential sweeps: cpu only), mg (multigrid),
    # auto = mic on cpu (mg for 2D cases of 50,000 particles or more: solvers.MG_AUTO_ROWS_2D), jacobi on GPUs
    ssor_omega: float = 1.7  # relaxation factor of the ssor preconditioner (0 < omega < 2)
    mic_tau: float = 0.97  # mic: modified incomplete Cholesky, share of the dropped fill moved to the diagonal (0..1)
    # mg: aggregation-multigrid V-cycle (solvers/multigrid.py), rebuilt from the PPE rows every step
    mg_cell: float = 2.0  # width of the level-1 aggregates (cells) in D; each coarser level doubles it
    mg_levels: int = 0  # coarse levels (0: auto, until the largest case has about mg_coarse rows)
    mg_coarse: int = 16  # auto levels: rows of the coarsest level of the largest case
    mg_nu: int = 1  # smoothing sweeps before and after the coarse correction on each level
    mg_coarse_sweeps: int = 4  # symmetric sweeps on the coarsest level
    mg_smoother: str = "auto"  # gs (symmetric Gauss-Seidel, serial cpu loops), jacobi (damped), auto = gs on cpu
    mg_omega: float = 0.7  # damping of the Jacobi smoother (0 < omega <= 1)
    mg_scale: float = 1.7  # factor of the coarse correction: over-correction, which unsmoothed aggregation needs
    tol: float = 1e-7  # relative residual |b - A p| / |b| of the pressure solve
    max_iter: int = 2000  # iteration cap of the pressure solve
    reorder_interval: int = 20  # steps between re-sorting the particles in memory by rows of cells (0: never):
    # fewer CG iterations and faster neighbour loops; reads keep the original order (core/memory_order.py)

    CHOICES: ClassVar[dict] = {
        "solver": ("cg", "jacobi"),
        "preconditioner": ("auto", "jacobi", "ssor", "mic", "mg"),
        "mg_smoother": ("auto", "gs", "jacobi"),
    }

    def validate(self):
        if self.tol <= 0 or self.max_iter < 1:
            raise SceneError("tol must be > 0 and max_iter >= 1")
        if not 0 < self.ssor_omega < 2:
            raise SceneError(f"ssor_omega={self.ssor_omega}: use 0 < ssor_omega < 2 (default 1.7)")
        if self.mg_cell <= 0 or self.mg_levels < 0 or self.mg_coarse < 1 or self.mg_nu < 1 or self.mg_coarse_sweeps < 1:
            raise SceneError("mg_cell must be > 0, mg_levels >= 0, mg_coarse, mg_nu and mg_coarse_sweeps >= 1")
        if not 0 < self.mg_omega <= 1 or not 0 < self.mg_scale < 2:
            raise SceneError(
                f"mg_omega={self.mg_omega}, mg_scale={self.mg_scale}: use 0 < mg_omega <= 1, 0 < mg_scale < 2"
            )
        if not 0 <= self.mic_tau <= 1:
            raise SceneError(f"mic_tau={self.mic_tau}: use 0 <= mic_tau <= 1 (default 0.97)")
        return super().validate()


@dataclass(frozen=True)
class RunOptions(OptionGroup):
    """What a run records (output/runner.py) and how large a scene may be."""

    probe_interval: float = 0.01  # simulated seconds between probe records
    frame_interval: float = 0.02  # simulated seconds between movie frames
    pressure_average: int = 0  # steps whose mean pressure the movie frames and snapshots show (0: the step's own)
    max_particles: int = 0  # refuse a scene with more particles than this before allocating (0: the memory decides)

    def validate(self):
        if not self.probe_interval > 0 or not self.frame_interval > 0:
            raise SceneError("probe_interval and frame_interval must be > 0 (simulated seconds)")
        if self.pressure_average < 0:
            raise SceneError(f"pressure_average={self.pressure_average}: give a number of steps >= 0 (0: off)")
        return super().validate()


@dataclass(frozen=True)
class GuardOptions(OptionGroup):
    """The run-time guards' thresholds (output/guards.py: Courant, viscous, solver)."""

    courant_warn: float = 0.5  # warn when max |u| dt / D exceeds this
    courant_stop: float = 1.0  # stop when >1 % of the fluid (and >= 3 particles) exceed this
    viscous_warn: float = 0.5  # warn when nu dt / D^2 exceeds this fraction of the explicit limit
    viscous_stop: float = 1.0  # refuse to run above this fraction of the explicit limit
    max_unconverged: int = 10  # stop after this many consecutive unconverged pressure solves

    #: thresholds that may be infinite (a guard switched off); every other number must be finite
    MAY_BE_INFINITE: ClassVar[tuple] = ("courant_warn", "courant_stop", "viscous_warn", "viscous_stop")


GROUPS = (ModelOptions, SolverOptions, RunOptions, GuardOptions)

#: the guards' defaults (output/guards.py reads them where a parameter set lacks one)
GUARD_DEFAULTS = GuardOptions.defaults()
#: numerical options every scene accepts, with their defaults: the merged view of the groups
NUMERICS = {name: value for group in GROUPS for name, value in group.defaults().items()}
#: the options with a fixed set of values
CHOICES = {name: values for group in GROUPS for name, values in group.CHOICES.items()}
MAY_BE_INFINITE = GuardOptions.MAY_BE_INFINITE
#: what batched cases must share: the scene's D and Δt, every model and solver option
BATCH_SHARED = ("D", "dt") + ModelOptions.names() + SolverOptions.names()


def validate(p):
    """Check every group's options in the resolved parameters ``p`` (SceneError on the first problem)."""
    for group in GROUPS:
        group.from_params(p).validate()
    fixed_hyperviscosity_stable(p)


def fixed_hyperviscosity_stable(p):
    """The hyperviscosity on a fixed time scale is explicit: 13.9 c4 dt / (k sqrt(D/g)) < 2
    (model/fixed_hyperviscosity.py); needs the scene's D, dt and g."""
    c4, k = float(p["hyperviscosity"]), float(p["hyperviscosity_time"])
    if c4 > 0 and k > 0 and all(name in p for name in ("D", "dt", "g")) and float(p["g"]) > 0:
        ratio = 13.9 * c4 * float(p["dt"]) / (k * math.sqrt(float(p["D"]) / float(p["g"])))
        if not ratio < 2:
            raise SceneError(
                f"hyperviscosity={c4:g}, hyperviscosity_time={k:g}: unstable at dt={float(p['dt']):g} "
                f"(13.9 c4 dt / (k sqrt(D/g)) = {ratio:.2f} must stay below 2): raise hyperviscosity_time or lower dt"
            )
