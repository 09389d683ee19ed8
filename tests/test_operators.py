"""MPS models on a regular lattice against analytic fields; n⁰, λ; neighbour grid vs brute force."""

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps.core.grid import brute_force_neighbours
from taichi_mps.core.weight import lattice_reference


def lattice_scene(n=15, D=0.01, weight="standard", dim=2):
    p = tm.resolve_parameters({"D": D, "dt": 1e-3, "nu": 0.0, "end_time": 0.01}, {"weight": weight})
    s = tm.Scene("lattice", p, dim=dim)
    s.add_fluid_box([0.0] * dim, [n * D] * dim)
    return s


def test_n0_lambda_standard_2d():
    D = 0.01
    n0, lam = lattice_reference(D, 2.1 * D, 2, 0)
    # 4 neighbours at D (w = 1.1), 4 at sqrt(2) D, 4 at 2D (w = 0.05)
    w2 = 2.1 / np.sqrt(2) - 1
    expect_n0 = 4 * 1.1 + 4 * w2 + 4 * 0.05
    assert n0 == pytest.approx(expect_n0, rel=1e-12)
    assert lam == pytest.approx((4 * 1.1 + 4 * w2 * 2 + 4 * 0.05 * 4) * D * D / expect_n0, rel=1e-12)


def test_n0_lambda_linear_2d():
    D = 1.0
    n0, lam = lattice_reference(D, 2.1, 2, 1)
    w = lambda r: (2.1 - r) / 2.1  # noqa: E731
    expect_n0 = 4 * w(1) + 4 * w(np.sqrt(2)) + 4 * w(2)
    assert n0 == pytest.approx(expect_n0, rel=1e-12)
    assert lam == pytest.approx((4 * w(1) + 8 * w(np.sqrt(2)) + 16 * w(2)) / expect_n0, rel=1e-12)


@pytest.mark.parametrize("weight", ["standard", "linear"])
def test_gradient_and_laplacian_exact_on_lattice(weight):
    sim = tm.Simulation(lattice_scene(weight=weight))
    x = sim.positions()
    re = sim.re
    lo, hi = x.min(axis=0), x.max(axis=0)
    interior = ((x - lo > re) & (hi - x > re)).all(axis=1)
    assert interior.sum() > 50
    f = ti.field(sim.real, sim.n)
    g = ti.Vector.field(2, sim.real, sim.n)
    lap = ti.field(sim.real, sim.n)
    # gradient of a linear field is exact (plain and stabilised forms)
    a = np.array([3.0, -2.0])
    f.from_numpy(x @ a + 5.0)
    for stabilized in (False, True):
        sim.apply_gradient(f, g, stabilized)
        np.testing.assert_allclose(
            g.to_numpy()[interior], np.broadcast_to(a, (interior.sum(), 2)), rtol=1e-9, atol=1e-9
        )
    # Laplacian of a quadratic: ∇²(x² + 3y²) = 8
    f.from_numpy(x[:, 0] ** 2 + 3 * x[:, 1] ** 2)
    sim.apply_laplacian(f, lap)
    np.testing.assert_allclose(lap.to_numpy()[interior], 8.0, rtol=1e-9)
    # and of a linear field: 0 (relative to the field's scale)
    f.from_numpy(x @ a)
    sim.apply_laplacian(f, lap)
    assert np.abs(lap.to_numpy()[interior]).max() < 1e-8 * np.abs(a).sum() / sim.D**2
    # a particle at the edge lacks neighbours: the model is not exact there (the test can fail)
    f.from_numpy(x[:, 0] ** 2 + 3 * x[:, 1] ** 2)
    sim.apply_laplacian(f, lap)
    assert np.abs(lap.to_numpy()[~interior] - 8.0).max() > 0.5


def test_number_density_full_neighbourhood_is_n0():
    sim = tm.Simulation(lattice_scene())
    sim.assemble(sim.dt)
    x = sim.positions()
    lo, hi = x.min(axis=0), x.max(axis=0)
    interior = ((x - lo > sim.re) & (hi - x > sim.re)).all(axis=1)
    nd = sim.number_density()
    np.testing.assert_allclose(nd[interior], sim.n0, rtol=1e-12)
    edge = ((x - lo < 0.5 * sim.D) | (hi - x < 0.5 * sim.D)).any(axis=1)
    assert (nd[edge] < 0.97 * sim.n0).all()  # the outer row is free surface
    np.testing.assert_array_equal(sim.free_surface()[edge], 1)
    assert (sim.free_surface()[interior] == 0).all()


def test_neighbour_grid_matches_brute_force():
    rng = np.random.default_rng(1)
    p = tm.resolve_parameters({"D": 0.01, "dt": 1e-3, "nu": 0.0, "end_time": 0.01}, {})
    s = tm.Scene("random", p)
    pos = rng.uniform(0, 0.3, size=(700, 2))
    s.particles.add(pos, tm.FLUID)
    s.particles.add(rng.uniform(0, 0.3, size=(100, 2)), tm.DUMMY)
    sim = tm.Simulation(s)
    sim.grid.build()
    got = sim.grid.neighbour_sets()
    allpos = sim.positions()
    kinds = sim.kinds()
    want = brute_force_neighbours(allpos, sim.grid.cutoff, skip=(kinds == tm.DUMMY))
    assert got == want
    assert sim.overflows() == {"cell": 0, "neighbour_list": 0}
    # moving the particles and rebuilding gives the new lists
    new = rng.uniform(0, 0.3, size=(800, 2))
    new[700:] = allpos[700:]
    sim.x.from_numpy(new)
    sim.grid.build()
    assert sim.grid.neighbour_sets() == brute_force_neighbours(new, sim.grid.cutoff, skip=(kinds == tm.DUMMY))


@pytest.mark.parametrize("gradient", ["stabilized", "plain"])
def test_correction_with_stored_weights_equals_the_gradient_model(scene_path, gradient):
    """The correction reuses the pair weights stored by assemble(); on a disordered flow (walls,
    dummies, free surface) its velocity change equals −(Δt/ρ) times the gradient model evaluated
    from the positions (apply_gradient), bit for bit; and it refuses to run on stale weights."""
    unsplit = {"pressure_split": False, "source": "density", "hyperviscosity": 0.0, "surface_gradient": "mps"}
    sim = tm.Simulation(
        tm.load_scene(scene_path("dam_break.py"), {"D": 0.02, "end_time": 1.0, "gradient": gradient, **unsplit})
    )
    sim.step(60)
    sim.explicit(sim.dt)
    sim.grid.build()
    sim.assemble(sim.dt)
    rng = np.random.default_rng(1)
    P = np.where(sim.kind.to_numpy() == tm.DUMMY, 0.0, 1000.0 + 500.0 * rng.random(sim.n))
    sim.pres.from_numpy(P)
    g = ti.Vector.field(2, sim.real, sim.n)
    fluid = sim.kind.to_numpy() == tm.FLUID
    sim.apply_gradient(sim.pres, g, gradient == "stabilized")
    expect = -sim.dt / sim.rho * g.to_numpy()
    sim.correct(sim.dt)
    got = sim.dv.to_numpy()
    np.testing.assert_array_equal(got[fluid], expect[fluid])
    with pytest.raises(RuntimeError, match="assemble"):
        sim.correct(sim.dt)  # the particles moved: the stored weights are stale
    for move in (lambda: sim.explicit(sim.dt), lambda: sim.collide(sim.dt), sim.reorder):
        sim.assemble(sim.dt)
        move()  # moves the particles (or their slots) after the assemble
        with pytest.raises(RuntimeError, match="assemble"):
            sim.correct(sim.dt)
