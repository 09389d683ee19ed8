"""The multigrid-preconditioned CG (``preconditioner=mg``, solvers/multigrid.py) on real PPE systems:
the V-cycle is a symmetric positive definite operator (CG needs it), it reduces the error of a smooth
and of a rough mode, the solve reaches the direct solution within the tolerance with the Dirichlet
(free-surface) particles kept at P = 0, and a batched solve equals the cases solved alone."""

import os

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.solvers import MultigridCG, mg_solver


def dam(scene_path, **kw):
    return tm.load_scene(scene_path("dam_break.py"), {"D": 0.01, "preconditioner": "mg", **kw})


def assembled(scenes):
    sim = tm.Simulation(scenes)
    sim.step(3)
    sim.assemble_pressure_system()
    return sim


def operator(solver, sim):
    """The dense V-cycle B (z = B r) and A on the system rows, by applying it to unit vectors."""
    A, b = sim.system.to_dense()
    rows = np.sort(sim.system.rows.to_numpy()[: sim.system.nrows[None]])
    solver.setup()
    B = np.zeros((len(rows), len(rows)))
    for k, i in enumerate(rows):
        e = np.zeros(sim.n)
        e[i] = 1.0
        B[:, k] = solver.apply(e)[rows]
    return rows, A[np.ix_(rows, rows)], b[rows], B


@pytest.fixture(scope="module")
def one_case():
    here = os.path.dirname(os.path.abspath(__file__))
    return assembled(
        tm.load_scene(os.path.join(here, "..", "scenes", "dam_break.py"), {"D": 0.01, "preconditioner": "mg"})
    )


@pytest.fixture(scope="module")
def gs_operator(one_case):
    """The module case's dense V-cycle (Gauss–Seidel), built once: a V-cycle a row."""
    return operator(one_case.solver, one_case)


def test_hierarchy(one_case):
    s = one_case.solver
    assert isinstance(s, MultigridCG) and s.preconditioner == "mg" and s.smoother == "gs"
    s.setup()
    sizes = s.levels_sizes()
    assert s.L >= 3 and all(a > b for a, b in zip(sizes, sizes[1:]))
    assert sizes[0] < one_case.system.nrows[None] / 2
    assert s.slot_over[None] == 0


@pytest.mark.parametrize("smoother", ["gs", "jacobi"])
def test_vcycle_symmetric_positive_definite(one_case, gs_operator, smoother):
    sim = one_case
    if smoother == "gs":
        rows, A, b, B = gs_operator
    else:
        rows, A, b, B = operator(mg_solver(sim.system, sim.pres, sim._solver_geometry(), smoother=smoother), sim)
    assert np.abs(B - B.T).max() <= 1e-10 * np.abs(B).max()
    assert np.linalg.eigvalsh(0.5 * (B + B.T)).min() > 0
    # B A well conditioned; with Gauss–Seidel its spectrum lies in (0, 2) (the over-corrected cycle
    # converges on its own; with the damped Jacobi smoother it slightly exceeds 2, which CG does not mind)
    w = np.linalg.eigvals(B @ A).real
    assert 0 < w.min() and w.max() < (2 if smoother == "gs" else 2.5)
    assert w.max() / w.min() < 20


def test_vcycle_reduces_smooth_and_rough_error(one_case, gs_operator):
    sim = one_case
    rows, A, b, B = gs_operator
    x = sim.x.to_numpy()[rows]
    span = x.max(axis=0) - x.min(axis=0)
    u = (x - x.min(axis=0)) / span
    smooth = np.sin(np.pi * (u[:, 0] + 0.3)) * np.sin(0.5 * np.pi * u[:, 1] + 0.2)
    ev, V = np.linalg.eigh(A)
    modes = {
        "smooth": smooth,
        "lowest": V[:, 0],
        "rough": np.where(np.arange(len(rows)) % 2 == 0, 1.0, -1.0) * (1 + u[:, 0]),
        "highest": V[:, -1],
    }

    def anorm(e):
        return np.sqrt(e @ A @ e)

    # one cycle contracts every error in the A-norm by at most max |1 − λ(BA)| (0.83 here, the
    # over-correction 1.7 trading a little of the smooth modes' reduction for the others')
    for name, e in modes.items():
        e1 = e - B @ (A @ e)  # the error after one V-cycle, from z = 0
        assert anorm(e1) < 0.85 * anorm(e), name


def test_solution_equals_direct_solve(one_case, gs_operator):
    sim = one_case
    tol = 1e-9
    rows, A, b, _ = gs_operator
    sim.pres.fill(0)
    it, res = sim.solver.solve(tol, 500)
    p = sim.pres.to_numpy().astype(float)
    exact = np.linalg.solve(A, b)
    assert res[0] <= tol and 0 < it[0] < 60
    assert np.linalg.norm(b - A @ p[rows]) <= tol * np.linalg.norm(b) * 1.01
    assert np.abs(p[rows] - exact).max() <= 1e-6 * np.abs(exact).max()
    others = np.setdiff1d(np.arange(sim.n), rows)
    assert np.all(p[others] == 0)  # Dirichlet (free surface) and dummy particles stay at P = 0
    # fewer iterations than the Jacobi preconditioner on the same system
    from taichi_mps.solvers import cg_solver

    sim.pres.fill(0)
    it_j, _ = cg_solver(sim.system, sim.pres, "jacobi").solve(tol, 2000)
    assert it[0] < it_j[0] / 2


def test_batched_equals_alone(scene_path, one_case):
    """Each case has its own lattice of cells and so its own hierarchy: the batch's levels are the
    cases' levels side by side, and the batched solve gives each case's pressure alone (the first
    case alone is the module's one_case, whose automatic hierarchy has the 3 levels asked for here)."""
    kws = [{"mg_levels": 3}, {"L": 0.12, "mg_levels": 3}]
    alone = []
    for make in (lambda: one_case, lambda: assembled(dam(scene_path, **kws[1]))):  # one runtime at a time
        sim = make()
        sim.solver.setup()
        sizes = sim.solver.levels_sizes()
        sim.pres.fill(0)
        it, _ = sim.solver.solve(1e-9, 500)
        alone.append((sizes, int(it[0]), sim.pressures(), sim.solver.L))
    sim = assembled([dam(scene_path, **kw) for kw in kws])
    sim.solver.setup()
    sizes = sim.solver.levels_sizes()
    sim.pres.fill(0)
    it, _ = sim.solver.solve(1e-9, 500)
    for lvl in range(3):
        assert sizes[lvl] == sum(a[0][lvl] for a in alone)
    for c, (_, it_c, p_c, L_c) in enumerate(alone):
        p = sim.pressures(c)
        assert L_c == sim.solver.L == 3
        assert np.abs(p - p_c).max() <= 1e-6 * np.abs(p_c).max()
        assert abs(int(it[c]) - it_c) <= 1


def test_dam_break_positions_agree_with_mic(scene_path):
    """100 steps of the dam break with mg and with MIC(0) (f64): every fluid particle within the bound
    the backends are held to (tests/test_backends.py: 64 f32 ulps of the tank size, 2.6e-4 D), with
    fewer CG iterations a step."""
    from taichi_mps.core.particles import FLUID

    out = {}
    for pre in ("mic", "mg"):
        sim = tm.Simulation(tm.load_scene(scene_path("dam_break.py"), {"D": 0.02, "preconditioner": pre}))
        its = []
        for _ in range(100):
            sim.step()
            its.append(int(sim.last_iterations[0]))
        out[pre] = (sim.positions()[sim.kinds() == FLUID], float(np.mean(its)), float(np.ptp(sim.pos0[:, 0])))
    (x_mic, it_mic, tank), (x_mg, it_mg, _) = out["mic"], out["mg"]
    assert x_mic[:, 0].max() > 0.16  # the column did collapse
    assert np.abs(x_mg - x_mic).max() < 64 * np.finfo(np.float32).eps * tank
    assert it_mg < it_mic


def test_auto_takes_mg_for_large_2d_cases_on_the_cpu(scene_path):
    """preconditioner=auto: mg for 2D cases of MG_AUTO_ROWS_2D pressure rows or more, where it was the
    faster on the cpu; MIC(0) below, and in 3D; the choice recorded for summary.json."""
    from taichi_mps.solvers import MG_AUTO_ROWS_2D

    def chosen(path, **kw):
        sim = tm.Simulation(tm.load_scene(scene_path(path), kw))
        rows = int((sim.kind0 != tm.DUMMY).sum())
        return sim.solver.preconditioner, rows

    pre, rows = chosen("dam_break.py", D=0.00125, L=0.25)
    assert rows >= MG_AUTO_ROWS_2D and pre == "mg"
    pre, rows = chosen("dam_break.py", D=0.0025, L=0.25)
    assert rows < MG_AUTO_ROWS_2D and pre == "mic"
    pre, rows = chosen("dam_break_3d.py", D=0.005)
    assert rows >= MG_AUTO_ROWS_2D and pre == "mic"
