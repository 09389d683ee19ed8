"""Iterative solvers of the pressure Poisson system A P = b (``system.py``), in Taichi kernels.

``make_solver`` picks one from the numerical options: CG with the mic or ssor preconditioner in
Eisenstat's form on the cpu (``eisenstat_cg.py``), CG with the Jacobi preconditioner on GPUs
(``block_cg.py``), CG with an aggregation-multigrid V-cycle on every backend (``multigrid.py``), or
plain Jacobi iteration (``jacobi.py``).
"""

from .block_cg import BlockCG
from .eisenstat_cg import EisenstatCG
from .jacobi import JacobiSolver
from .multigrid import MultigridCG
from .system import PressureSystem

__all__ = ["PressureSystem", "EisenstatCG", "BlockCG", "JacobiSolver", "MultigridCG", "cg_solver", "make_solver"]


def cg_solver(system, pressure, preconditioner="jacobi", omega=1.5, tau=0.97, variant="eisenstat", parallel_cases=True):
    """A CG solver with ``preconditioner`` jacobi, ssor or mic. The triangular sweeps of ssor and mic
    are sequential: where the loops are not serial (GPUs) they fall back to jacobi. ssor runs in
    Eisenstat's form (``variant="eisenstat"``) or the classic one (``"classic"``, about twice the work
    an iteration, for comparison); mic exists in Eisenstat's form only."""
    if preconditioner not in ("jacobi", "ssor", "mic"):
        raise ValueError(f"preconditioner {preconditioner}: use jacobi, ssor or mic")
    if variant not in ("eisenstat", "classic"):
        raise ValueError(f"ssor variant {variant}: use eisenstat or classic")
    from .. import backend

    if preconditioner != "jacobi" and not backend.serial_loops():
        preconditioner = "jacobi"
    if preconditioner == "mic" or (preconditioner == "ssor" and variant == "eisenstat"):
        return EisenstatCG(system, pressure, preconditioner, omega, tau, parallel_cases)
    return BlockCG(system, pressure, preconditioner, omega)


#: ``preconditioner=auto`` on the cpu takes mg for 2D cases of at least this many pressure rows (fluid and
#: wall particles) and MIC(0) below and in 3D: where each was the faster (benchmarks/results/bench_solvers.md,
#: solver_scaling.md; docs/solvers.md)
MG_AUTO_ROWS_2D = 50_000

MG_KNOBS = ("mg_cell", "mg_levels", "mg_coarse", "mg_nu", "mg_coarse_sweeps", "mg_smoother", "mg_omega", "mg_scale")


def mg_solver(system, pressure, geometry, params=None, **kw):
    """The multigrid-preconditioned CG; its knobs from ``params`` (the NUMERICS ``mg_*``), then ``kw``."""
    opts = {}
    if params is not None:
        for name in MG_KNOBS:
            if name in params:
                opts[name[3:]] = params[name]
    opts.update(kw)
    conv = dict(cell=float, levels=int, coarse=int, nu=int, coarse_sweeps=int, smoother=str, omega=float, scale=float)
    opts = {k: conv[k](v) for k, v in opts.items()}
    return MultigridCG(system, pressure, geometry, **opts)


def make_solver(params, system, pressure, serial, parallel_cases=True, geometry=None):
    """The solver the numerical options name (``solver``, ``preconditioner``: auto = on the serial cpu
    loops mg for 2D cases of ``MG_AUTO_ROWS_2D`` rows or more and mic otherwise, jacobi elsewhere; mg: the
    multigrid V-cycle, which needs the particles' ``geometry``; ``ssor_omega``, ``mic_tau``, ``mg_*``)."""
    if params.solver == "jacobi":
        return JacobiSolver(system, pressure)
    pre = params.preconditioner
    if pre == "auto":
        pre = "mic" if serial else "jacobi"
        if serial and geometry is not None and geometry["x"].n == 2 and max(geometry["count"]) >= MG_AUTO_ROWS_2D:
            pre = "mg"
    if pre == "mg":
        if geometry is None:
            raise ValueError("preconditioner mg needs the particles' geometry (make_solver(..., geometry=...))")
        return mg_solver(system, pressure, geometry, params)
    return cg_solver(
        system, pressure, pre, float(params.ssor_omega), float(params.mic_tau), parallel_cases=parallel_cases
    )
