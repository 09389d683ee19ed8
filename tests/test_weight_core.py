"""Option ``weight_core``: the weight and its slope taken at max(r, r_c), bounded for a pair squeezed
together; the lattice values and a flow without close pairs unchanged; the dam break's impact at 1.5×
the default Courant number runs through (docs/validation.md §7, "The impact")."""

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps import backend
from taichi_mps.core.scene import SceneError
from taichi_mps.core.weight import weight, weight_derivative
from taichi_mps.studies.validation.runs import run_dam_break


@pytest.mark.parametrize("code", [0, 1])
def test_the_core_holds_the_weight_and_its_slope_at_its_edge(code):
    backend.init("cpu", "f64")
    re, core = 2.1, 0.8
    r = np.array([0.1, 0.5, 0.79, 0.8, 0.81, 1.0, 1.5, 2.0, 2.2])
    w = ti.field(ti.f64, len(r))
    dw = ti.field(ti.f64, len(r))
    rf = ti.field(ti.f64, len(r))
    rf.from_numpy(r)
    n = len(r)

    @ti.kernel
    def fill(c: ti.template()):
        for i in range(n):
            w[i] = weight(rf[i], re, code, c)
            dw[i] = weight_derivative(rf[i], re, code, c)

    fill(0.0)
    plain, plain_slope = w.to_numpy(), dw.to_numpy()
    fill(core)
    cored, cored_slope = w.to_numpy(), dw.to_numpy()
    inside = r < core
    edge = np.searchsorted(r, core)
    np.testing.assert_array_equal(cored[~inside], plain[~inside])  # outside the core: the weight itself
    np.testing.assert_array_equal(cored_slope[~inside], plain_slope[~inside])
    np.testing.assert_array_equal(cored[inside], plain[edge])  # inside: its value at the edge
    if code == 0:  # ... and the edge's slope times r/r_c (the linear weight, bounded, takes no core)
        np.testing.assert_allclose(cored_slope[inside], plain_slope[edge] * r[inside] / core, rtol=1e-14)
    if code == 0:  # the standard weight's spike is what the core bounds
        assert plain[0] > 3 * cored[0]


def _box(core, D=0.01):
    p = tm.resolve_parameters({"D": D, "dt": 1e-3, "nu": 0.0, "end_time": 0.01}, {"weight_core": core})
    s = tm.Scene("lattice", p, dim=2)
    s.add_fluid_box([0.0, 0.0], [15 * D, 15 * D])
    return tm.Simulation(s)


def test_a_squeezed_pair_adds_a_bounded_number_density_and_the_lattice_is_unchanged():
    n, ref = {}, {}
    for core in (0.0, 0.8):  # one Simulation at a time: each starts Taichi afresh
        sim = _box(core)
        ref[core] = (sim.n0, sim.lam)
        x = sim.positions()
        i = int(np.argmin(np.linalg.norm(x - x.mean(0), axis=1)))  # a deep particle
        j = int(np.argsort(np.linalg.norm(x - x[i], axis=1))[1])  # its nearest neighbour
        rel = x[j] - x[i]
        a = float(np.linalg.norm(rel)) / sim.D  # the lattice distance (1.075 on the hex lattice)
        sim.collide_and_assemble(sim.dt)  # n* at rest (no approach: the collision does nothing)
        n[core, "lattice"] = sim.number_density()[i]
        y = sim.x.to_numpy()
        y[j] = y[i] + 0.3 * sim.D * rel / np.linalg.norm(rel)  # squeezed to 0.3 D
        sim.x.from_numpy(y)
        sim.grid.build()
        sim.collide_and_assemble(sim.dt)
        n[core, "squeezed"] = sim.number_density()[i]
    assert ref[0.8] == ref[0.0]  # the core is inside the lattice spacing: n0 and lambda stay
    assert n[0.8, "lattice"] == n[0.0, "lattice"]
    w = lambda r: 2.1 / r - 1  # noqa: E731
    # the squeezed pair moved from a to 0.3 D: the number density gains w(0.3) - w(a), or with the
    # core w(0.8) - w(a) (the rest of the neighbourhood is the same in both)
    assert n[0.0, "squeezed"] - n[0.0, "lattice"] == pytest.approx(w(0.3) - w(a), rel=0.05)
    assert n[0.8, "squeezed"] - n[0.8, "lattice"] == pytest.approx(w(0.8) - w(a), rel=0.1)


def test_a_flow_without_close_pairs_is_unchanged():
    runs = []
    for core in (0.0, 0.8):
        scene = tm.load_scene("dam_break", {"D": 0.02, "dt": 0.002, "weight_core": core})
        sim = tm.Simulation(scene)
        sim.step(15)  # the column's first slump
        x = sim.positions()
        gap = np.linalg.norm(x[:, None] - x[None], axis=2) + 9 * np.eye(len(x))
        assert gap.min() > 0.85 * sim.D  # no pair has come within the core
        runs.append((x, sim.pressures()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def _run_impact(out_dir, **model):
    """tradeoff.py's dam break at D = 0.01 m, Δt = 0.1875 D s/m (the default 0.125), tol 1e-4, to 0.4 s
    through the Runner and its guards (validation.runs.run_dam_break): the run's summary."""
    D = 0.01
    overrides = dict(D=D, dt=0.1875 * D, nu=1e-6, end_time=0.4, tol=1e-4, **model)
    return run_dam_break(overrides, str(out_dir))["summary"]


def test_the_impact_at_one_and_a_half_times_the_default_courant_number_runs_through_by_default(tmp_path):
    """The surge's impact on the far wall (t ≈ 0.27 s): without the core a pair squeezed together stops
    this run at step 152 (one of the 11 of 28 such runs that stop: benchmarks/results/impact_robustness.md);
    the default's core 0.65 D keeps every particle below Courant number 1."""
    without = _run_impact(tmp_path / "without", weight_core=0.0)
    assert without["status"] == "failed" and without["message"].startswith("Courant number above 1")
    default = _run_impact(tmp_path / "default")
    assert default["status"] == "completed" and default["max_courant"] < 1.0


def test_a_core_outside_the_lattice_spacing_is_one_line():
    with pytest.raises(SceneError, match="weight_core=1.2"):
        tm.load_scene("dam_break", {"weight_core": 1.2})
