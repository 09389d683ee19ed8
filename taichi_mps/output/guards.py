"""Run-time guards: stop a run that has gone wrong, and say why, instead of writing silent NaNs.

Thresholds (documented in docs/cli.md, "Guards"; each can be changed with ``--set NAME=VALUE``):

* **Courant number** C = max fluid speed · Δt / D, measured after every step (``max_courant`` in
  summary.json). A warning is printed the first time C exceeds ``courant_warn`` (0.5). The run stops
  when more than 1 % of the fluid particles (and at least 3) move faster than C = ``courant_stop``
  (1.0) in one step: the *flow* outruns the particle spacing. Single particles do not stop it: MPS
  pressure spikes eject the odd splash particle far faster than the flow; they are warned about, and
  usually leave the domain (below).
* **Viscous number** Vi = ν Δt / D², against the explicit (forward Euler) stability limit of the MPS
  Laplacian on the initial lattice, Vi* = 2 / (|σ_min| D²) with σ_min the most negative Fourier
  symbol of the discrete Laplacian (Vi* = 0.514 in 2-D, 0.486 in 3-D for the standard weight and
  r_e = 2.1 D; 1.61 and 1.66 for a Laplacian radius of 4 D; on the 2-D hex lattice, the 2-D default,
  0.536 and 1.65). Checked before the run (ν and Δt do not change): a warning above ``viscous_warn`` ·
  Vi* (0.5), an error above ``viscous_stop`` · Vi* (1.0) — the run does not start.
* **Non-finite values** (NaN/inf in any position, velocity or pressure, checked after every step):
  the run stops at once, with the step, the time and the likely cause (Courant number, viscous
  number, pressure solver). Outputs written so far stay valid (the bad step is never drawn or saved).
* **Pressure solver**: a step whose solve ends above the tolerance (after ``max_iter`` iterations) is
  reported with its residual; the run stops after ``max_unconverged`` (10) consecutive such steps.
* **Particles leaving the domain** are dropped and counted (policy: drop and count, never stop):
  a warning at the first loss and each time the total doubles, and the total is ``particles_lost``
  in summary.json and the printed summary.
"""

import itertools
import math

import numpy as np
import taichi as ti

from ..backend import not_finite  # noqa: F401 - re-exported for the guard scan
from ..core.model.fixed_hyperviscosity import damping_margin
from ..core.options import GUARD_DEFAULTS
from ..core.particles import FLUID
from ..core.weight import weight_np

COURANT_STOP_FRACTION = 0.01
COURANT_STOP_MIN_PARTICLES = 3
MAX_REPEATED_WARNINGS = 5  # lines per kind of warning; the rest are counted in summary.json


class GuardStop(RuntimeError):
    """A guard stopped the run (or refused to start it); the message says why and what to change."""


def _opt(p, name):
    try:
        return float(p[name])
    except (KeyError, TypeError):
        return float(GUARD_DEFAULTS[name])


def viscous_limit(sim):
    """Explicit stability limit Vi* of ν Δt / D² for the viscous step u += Δt ν ⟨∇²u⟩ on the
    initial lattice: |1 + Δt ν σ(k)| ≤ 1 for every wave vector k, σ(k) = c Σ_j w_j (cos k·r_j − 1)."""
    D = sim.D
    re = float(getattr(sim, "re_lap", sim.re))
    m = int(math.ceil(re / D)) + 1
    if getattr(sim, "lattice", "square") == "hex":  # 2D triangular lattice, spacing a (in units of D)
        a = math.sqrt(2.0 / math.sqrt(3.0))
        pts = np.array(
            [
                ((i + 0.5 * j) * a, j * a * math.sqrt(3.0) / 2)
                for i in range(-2 * m, 2 * m + 1)
                for j in range(-m - 1, m + 2)
                if (i, j) != (0, 0)
            ],
            float,
        )
        k_max = 2 * math.pi  # covers the hexagonal Brillouin zone (|k| <= 3.9 / D)
    else:
        pts = np.array([q for q in itertools.product(range(-m, m + 1), repeat=sim.dim) if any(q)], float)
        k_max = math.pi
    w = weight_np(np.linalg.norm(pts, axis=1) * D, re, sim.weight_code)
    pts, w = pts[w > 0], w[w > 0]
    n_k = 65 if sim.dim == 2 else 25
    ks = np.linspace(0.0, k_max, 2 * n_k - 1 if k_max > math.pi else n_k)
    grid = np.stack(np.meshgrid(*([ks] * sim.dim), indexing="ij"), -1).reshape(-1, sim.dim)
    sym = (np.cos(grid @ pts.T) - 1.0) @ w  # in units of the lattice, times lap_coef below
    sigma_min = float(sim.lap_coef * sym.min())  # 1/m^2
    return 2.0 / (abs(sigma_min) * D * D)


def viscous_number(sim):
    nu = max(float(s.p.nu) for s in sim.scenes)
    return nu * sim.dt / sim.D**2


def _fluid_height(sim):
    pos, kind = sim.pos0, sim.kind0
    f = pos[kind == FLUID]
    return float(f[:, 1].max() - f[:, 1].min() + sim.D) if len(f) else 0.0


def start_check(sim):
    """Checks before the first step. Returns (warnings, errors), lists of one-line messages."""
    p = sim.p
    warnings, errors = [], []
    vi, vi_lim = viscous_number(sim), viscous_limit(sim)
    nu = max(float(s.p.nu) for s in sim.scenes)
    if nu > 0:
        dt_max = vi_lim * sim.D**2 / nu
        if vi > _opt(p, "viscous_stop") * vi_lim:
            errors.append(
                f"viscous number nu*dt/D^2 = {vi:.3g} (nu={nu:g}, dt={sim.dt:g}, D={sim.D:g}) is above "
                f"the explicit stability limit {vi_lim:.3g}: use dt <= {dt_max:.3g} s "
                f"(--set dt=...) or a smaller nu"
            )
        elif vi > _opt(p, "viscous_warn") * vi_lim:
            warnings.append(
                f"viscous number nu*dt/D^2 = {vi:.3g} is {vi / vi_lim:.0%} of the explicit "
                f"limit {vi_lim:.3g}: dt <= {0.5 * dt_max:.3g} s keeps a safety factor of 2"
            )
    speed0 = float(np.linalg.norm(sim.vel0[sim.kind0 == FLUID], axis=1).max(initial=0.0))
    u_est = max(speed0, math.sqrt(2.0 * float(p.g) * _fluid_height(sim)))
    c_est = u_est * sim.dt / sim.D
    if speed0 * sim.dt / sim.D > _opt(p, "courant_stop"):
        errors.append(
            f"Courant number of the initial velocity {speed0 * sim.dt / sim.D:.3g} is above "
            f"courant_stop={_opt(p, 'courant_stop'):g}: use dt <= {0.5 * sim.D / speed0:.3g} s"
        )
    elif c_est > _opt(p, "courant_warn"):
        warnings.append(
            f"expected Courant number {c_est:.3g} (free-fall speed {u_est:.3g} m/s over the fluid "
            f"height) is above {_opt(p, 'courant_warn'):g}: dt <= "
            f"{_opt(p, 'courant_warn') * sim.D / u_est:.3g} s keeps it below"
        )
    c4, k = float(p.hyperviscosity), float(p.hyperviscosity_time)
    if c4 > 0 and k > 0 and float(p.g) > 0 and p.source != "adjoint" and p.source != "density":
        margin = damping_margin(c4, k, sim.dt, sim.D, float(p.g))
        if margin < 2:
            warnings.append(
                f"hyperviscosity_time={k:g} at dt={sim.dt:g}: the hyperviscosity damps the lattice-scale mode "
                f"only {margin:.2g}x as fast as the {p.source} source lets it grow (2x wanted), so still water "
                f"may not stay still: use source=adjoint, a smaller hyperviscosity_time, or a larger dt"
            )
    return warnings, errors


@ti.data_oriented
class _Scan:
    """The guard scan as a kernel of its own (``Simulation.scan_speeds``), for a state that the last
    correction's scan does not hold (a stabilisation moved the particles after it, or no step ran)."""

    def __init__(self, sim):
        self.sim = sim

    def scan(self):
        """The peak fluid speed, or -1 if a value is not finite; each case's into ``sim.fluid_speeds``."""
        return self._scan(self.sim.fluid_speeds)

    @ti.kernel
    def _scan(self, speeds: ti.types.ndarray()) -> ti.f64:
        return self.sim.scan_speeds_into(speeds)


class Guards:
    """Per-step checks of one Simulation (all cases). ``after_step()`` raises GuardStop; warnings go
    to ``warn`` (a callable taking one line) and are collected in ``self.warnings``."""

    def __init__(self, sim, warn=print):
        self.sim = sim
        self.warn_fn = warn
        p = sim.p
        self.courant_warn = _opt(p, "courant_warn")
        self.courant_stop = _opt(p, "courant_stop")
        self.max_unconverged = int(_opt(p, "max_unconverged"))
        self.courant_per_speed = sim.dt / sim.D  # read once: a Simulation's attributes are slow to read
        self.tol = float(p.tol) * 1.0001
        self.viscous = viscous_number(sim)
        self.viscous_lim = viscous_limit(sim)
        self.max_courant = np.zeros(sim.n_cases)
        self.courant_now = np.zeros(sim.n_cases)
        self.unconverged_run = np.zeros(sim.n_cases, int)
        self.unconverged_total = np.zeros(sim.n_cases, int)
        self.unconverged_max_run = np.zeros(sim.n_cases, int)
        self._lost_reported = 0
        self.n_fluid = np.bincount(sim.case0[sim.kind0 == FLUID], minlength=sim.n_cases)
        self.warnings = []
        self._counts = {}
        self._courant_warned = False
        self._scan = None

    def check_step(self):
        """The per-step check of the Runner: the scan of the particles (the one the step's correction
        made, or a kernel of its own where that is out of date), then ``after_step``."""
        sim = self.sim
        scanned, steps = sim.scanned, sim.steps
        if scanned is not None and scanned[0] == steps:
            peak = scanned[1]
        else:
            if self._scan is None:
                self._scan = _Scan(sim)
            peak = self._scan.scan()
        self.after_step(peak < 0, sim.fluid_speeds, sim.last_iterations, sim.last_residual)

    def warn(self, kind, message):
        n = self._counts.get(kind, 0) + 1
        self._counts[kind] = n
        if n <= MAX_REPEATED_WARNINGS:
            self.warnings.append(message)
            self.warn_fn(
                "warning: "
                + message
                + ("" if n < MAX_REPEATED_WARNINGS else f" (further '{kind}' warnings only counted in summary.json)")
            )

    def warning_counts(self):
        return dict(self._counts)

    _STATE = ("max_courant", "unconverged_run", "unconverged_total", "unconverged_max_run")

    def state(self):
        """What the guards carry from step to step (a checkpoint's part), as json."""
        out = {name: getattr(self, name).tolist() for name in self._STATE}
        out.update(
            lost_reported=self._lost_reported,
            warnings=list(self.warnings),
            counts=dict(self._counts),
            courant_warned=self._courant_warned,
        )
        return out

    def restore(self, state):
        for name in self._STATE:
            setattr(self, name, np.asarray(state[name], dtype=getattr(self, name).dtype))
        self._lost_reported = int(state["lost_reported"])
        self.warnings = list(state["warnings"])
        self._counts = dict(state["counts"])
        self._courant_warned = bool(state["courant_warned"])

    def where(self):
        return f"step {self.sim.steps} (t = {self.sim.t:.4g} s)"

    def likely_cause(self):
        causes = []
        c = float(self.max_courant.max())
        if c > self.courant_stop:
            causes.append(f"Courant number up to {c:.3g} > {self.courant_stop:g}: reduce dt")
        if self.viscous > self.viscous_lim:
            causes.append(
                f"viscous number {self.viscous:.3g} above the explicit limit {self.viscous_lim:.3g}: reduce dt or nu"
            )
        if self.unconverged_run.max() > 0:
            causes.append(
                f"pressure solve unconverged for the last {int(self.unconverged_run.max())} steps: "
                "raise max_iter or reduce dt"
            )
        if not causes:
            causes.append(
                f"no guard threshold was crossed (Courant number up to {c:.3g}, viscous number "
                f"{self.viscous:.3g} of limit {self.viscous_lim:.3g}): try a smaller dt or f64"
            )
        return "; ".join(causes)

    def after_step(self, bad, max_speed, iterations, residuals):
        """``bad``: the simulation's non-finite flag; ``max_speed`` (n_cases,) fluid speeds;
        ``iterations``, ``residuals`` (n_cases,) of the last pressure solve."""
        res = np.asarray(residuals, float)
        if bad or not np.isfinite(res).all():
            raise GuardStop(
                f"non-finite position, velocity or pressure at {self.where()}; likely cause: {self.likely_cause()}"
            )
        cour = np.asarray(max_speed, float) * self.courant_per_speed
        self.courant_now = cour
        self.max_courant = np.maximum(self.max_courant, cour)
        top = float(cour.max())
        if top > self.courant_warn and not self._courant_warned:
            self._courant_warned = True
            self.warn(
                "courant",
                f"Courant number {top:.3g} at {self.where()} is above {self.courant_warn:g} "
                f"(dt <= {self.courant_warn * self.sim.dt / top:.3g} s keeps it below)"
                + (
                    ""
                    if top <= self.courant_stop
                    else f" (the run stops if more than {COURANT_STOP_FRACTION:.0%} of the fluid exceeds "
                    f"{self.courant_stop:g})"
                ),
            )
        if top > self.courant_stop:
            self._courant_stop_check()
        failed = res > self.tol
        if not failed.any() and self.max_unconverged > 0:  # the common step: every solve converged
            if self.unconverged_run.any():
                self.unconverged_run = np.zeros_like(self.unconverged_run)
            return
        sim = self.sim
        self.unconverged_run = np.where(failed, self.unconverged_run + 1, 0)
        self.unconverged_max_run = np.maximum(self.unconverged_max_run, self.unconverged_run)
        self.unconverged_total += failed
        for c in np.nonzero(failed)[0]:
            case = f" (case {c})" if sim.n_cases > 1 else ""
            self.warn(
                "solver",
                f"pressure solve did not converge at {self.where()}{case}: residual "
                f"{res[c]:.3g} > tol {float(sim.p.tol):g} after {int(np.asarray(iterations)[c])} iterations",
            )
        if self.unconverged_run.max() >= self.max_unconverged:
            c = int(self.unconverged_run.argmax())
            raise GuardStop(
                f"pressure solve failed to converge in {self.max_unconverged} consecutive steps up to "
                f"{self.where()} (residual {res[c]:.3g} > tol {float(sim.p.tol):g}, max_iter "
                f"{int(sim.p.max_iter)}): reduce dt, raise max_iter or loosen tol"
            )

    def _courant_stop_check(self):
        sim = self.sim
        speed = np.linalg.norm(sim.velocities(), axis=1)
        fast = (sim.kinds() == FLUID) & (speed * sim.dt / sim.D > self.courant_stop)
        n_fast = np.bincount(sim.case0[fast], minlength=sim.n_cases)
        limit = np.maximum(COURANT_STOP_MIN_PARTICLES, COURANT_STOP_FRACTION * self.n_fluid)
        over = n_fast > limit
        if over.any():
            c = int(np.argmax(n_fast - limit))
            # the Courant number the flow has (that of the fastest particle beyond the allowed few),
            # not that of the single fastest splash: the dt that brings it to courant_warn
            cour = np.sort(speed[fast & (sim.case0 == c)])[::-1] * sim.dt / sim.D
            c_flow = float(cour[min(int(limit[c]), len(cour) - 1)])
            raise GuardStop(
                f"Courant number above {self.courant_stop:g} for {int(n_fast[c])} of {int(self.n_fluid[c])} "
                f"fluid particles (max {self.courant_now[c]:.3g}) at {self.where()}: the flow moves more "
                f"than a particle spacing per step; reduce dt to "
                f"{self.courant_warn * sim.dt / c_flow:.2g} s or less"
            )

    def lost_check(self, lost):
        """Report particles that left the domain: at the first loss, then each time the total doubles."""
        lost = np.asarray(lost, int)
        gone = np.nonzero((lost >= self.n_fluid) & (self.n_fluid > 0))[0]
        if len(gone):
            c = int(gone[0])
            case = f" of case {c}" if self.sim.n_cases > 1 else ""
            raise GuardStop(
                f"every fluid particle{case} ({int(self.n_fluid[c])}) has left the domain by {self.where()}: "
                "nothing is left to simulate; hold the fluid in a tank (Scene.add_tank) or a larger domain"
            )
        total = int(lost.sum())
        if total > 0 and total >= 2 * self._lost_reported:
            first = self._lost_reported == 0
            self._lost_reported = total
            self.warn(
                "lost",
                f"{total} particle(s) {'have ' if not first else ''}left the domain by {self.where()} "
                "and were dropped (policy: drop and count; the total is particles_lost in summary.json)",
            )

    def summary(self, c):
        return {
            "viscous_number": self.viscous,
            "viscous_limit": self.viscous_lim,
            "solver_unconverged_max_run": int(self.unconverged_max_run[c]),
            "guard_warnings": self.warnings,
            "guard_warning_counts": self.warning_counts(),
        }
