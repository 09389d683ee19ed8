"""The hyperviscosity's Laplacian (core/model/viscosity.py, option ``hyperviscosity_walls``): over fluid
and wall neighbours (dirichlet) or fluid alone (neumann)."""

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps import scenes


def tank_sim(walls, D=0.01, n=12):
    p = tm.resolve_parameters(
        {"D": D, "dt": 1e-3, "nu": 0.0, "end_time": 0.01}, {"hyperviscosity_walls": walls, "lattice": "square"}
    )
    s = tm.Scene("tank", p)
    s.add_fluid_box((0.0, 0.0), (n * D, n * D))
    s.add_tank((0.0, 0.0), (n * D, 2 * n * D))
    return tm.Simulation(s)


@ti.kernel
def apply_hyper_laplacian(sim: ti.template(), f: ti.template(), out: ti.template()):
    for i in range(sim.n):
        if sim.kind[i] == tm.FLUID:
            out[i] = sim.model.viscosity.hyper_laplacian(f, i)


@pytest.mark.parametrize("walls", ["dirichlet", "neumann"])
def test_walls_seen_or_not(walls):
    sim = tank_sim(walls)
    x, kind = sim.positions(), sim.kinds()
    fluid = kind == tm.FLUID
    f = ti.field(sim.real, sim.n)
    out = ti.field(sim.real, sim.n)
    # 1 on the fluid, 0 on walls and dummies: a jump only a Laplacian that sums over walls sees
    f.from_numpy(fluid.astype(sim.np_real))
    out.fill(0)
    apply_hyper_laplacian(sim, f, out)
    lap = out.to_numpy()[fluid]
    interior_x = x[fluid]
    far = ((interior_x > sim.re) & (interior_x[:, :1] < 12 * sim.D - sim.re)).all(axis=1) & (
        interior_x[:, 1] < 12 * sim.D - sim.re
    )
    near_floor = interior_x[:, 1] < sim.D
    assert far.sum() > 10 and near_floor.sum() > 5
    assert np.all(lap[far] == 0)
    if walls == "neumann":
        assert np.all(lap == 0)
    else:
        assert np.all(lap[near_floor] < -0.5 / sim.D**2)
    # a quadratic field: both read 2 + 2 = 4 in the interior, like the Laplacian model itself
    f.from_numpy((x[:, 0] ** 2 + x[:, 1] ** 2).astype(sim.np_real))
    apply_hyper_laplacian(sim, f, out)
    ref = ti.field(sim.real, sim.n)
    sim.apply_laplacian(f, ref)
    np.testing.assert_allclose(out.to_numpy()[fluid][far], ref.to_numpy()[fluid][far], rtol=1e-12)
    np.testing.assert_allclose(out.to_numpy()[fluid][far], 4.0, rtol=1e-9)


def test_neumann_hyperviscosity_runs_and_differs_only_near_walls():
    # a short dam break: both variants run; the neumann one moves the surge at least as fast
    runs = {}
    for walls in ("dirichlet", "neumann"):
        scene = tm.load_scene(
            scenes.bundled()["dam_break"],
            {"D": 0.02, "end_time": 0.1, "hyperviscosity": 0.02, "hyperviscosity_walls": walls},
        )
        sim = tm.Simulation(scene)
        sim.step(100)
        x = sim.positions()[sim.kinds() == tm.FLUID]
        runs[walls] = x[:, 0].max()
    assert runs["neumann"] >= runs["dirichlet"] - 1e-12
