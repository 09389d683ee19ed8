"""The model's parts (taichi_mps/core/model/), each against its own equation:

* ``choose``: the options pick the parts (the defaults: split, HS, stabilised gradient with the plain
  one on the surface, hyperviscosity, collision, no stabilisation);
* the PPE sources (density, hs, ecs): the assembled right-hand side of the rows away from the
  surface equals the formula of model/source.py from numpy (n*, and Dn*/Dt from the operator);
* shifting: one application moves interior fluid by −s D² ∇C and surface fluid only along the surface;
* the hydrostatic split's correction: the gradient of p' over the wet neighbours (dry walls left out),
  stabilised or plain, plain on the surface with split_surface_plain;
* collision: an approaching pair closer than c_D D loses (1+e)/2 of its normal relative velocity;
* the options' groups: NUMERICS is their merged view, the batch-shared names are derived from them,
  and a group's check rejects a bad value with one line.
"""

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps.core import model, options
from taichi_mps.core.model.shifting import Shifting

UNSPLIT = {"pressure_split": False, "hyperviscosity": 0.0}


def dam_break(extra=None):
    return tm.Simulation(tm.load_scene("dam_break", {"D": 0.02, "end_time": 1.0, **(extra or {})}))


def test_the_options_choose_the_parts():
    sim = dam_break()
    m = sim.model
    names = {k: type(v).__name__ for k, v in vars(m).items() if k != "stabilizations"}
    assert names == {
        "body_force": "BodyForce",
        "viscosity": "FixedScaleHyperviscosity",
        "collision": "Collision",
        "source": "HSSource",
        "surface_pressure": "ZeroSurfacePressure",
        "split": "PressureSplit",
        "pressure_gradient": "SurfaceCorrectedGradient",
        "wall_normals": "NoWallNormals",
    }
    assert type(m.source.rate_of).__name__ == "ExactRate"
    assert type(m.pressure_gradient.inner).__name__ == "StabilizedGradient"
    assert m.pressure_gradient.surface_plain and m.body_force.scale == 0.0 and m.stabilizations == []
    p = tm.resolve_parameters(
        {"D": 0.02, "dt": 1e-3, "end_time": 1, "nu": 1e-6},
        {"source": "ecs", "gradient": "plain", "collision": False, "ds": True, "shifting": 0.01, **UNSPLIT},
    )
    m = model.choose(sim, p)
    assert [type(s).__name__ for s in m.stabilizations] == ["DynamicStabilization", "Shifting"]
    assert type(m.source).__name__ == "ECSSource" and type(m.split).__name__ == "TotalPressure"
    assert type(m.viscosity).__name__ == "Viscosity" and type(m.collision).__name__ == "NoCollision"
    assert not m.pressure_gradient.surface_plain and m.body_force.scale == 1.0
    p = tm.resolve_parameters(
        {"D": 0.02, "dt": 1e-3, "end_time": 1, "nu": 1e-6}, {"source": "adjoint", "hyperviscosity_time": 0.03}
    )
    m = model.choose(sim, p)
    assert type(m.source).__name__ == "AdjointSource" and type(m.viscosity).__name__ == "FixedScaleHyperviscosity"
    p = tm.resolve_parameters(
        {"D": 0.02, "dt": 1e-3, "end_time": 1, "nu": 1e-6}, {"source_rate": "slip", "collision_walls": "normal"}
    )
    m = model.choose(sim, p)
    assert type(m.source.rate_of).__name__ == "SlipRate" and type(m.collision).__name__ == "NormalWallCollision"
    assert m.source.rate_of.normals is m.wall_normals is m.collision.normals  # one set of normals
    assert type(m.wall_normals).__name__ == "WallNormals"


@pytest.mark.parametrize("source", ["density", "hs", "ecs"])
def test_source_rows_follow_their_formula(source):
    sim = dam_break({"source": source, "hs_gamma": 0.1, **UNSPLIT})
    sim.step(30)
    sim.assemble_pressure_system()  # the rows at r*, u* (no Dirichlet term without the split)
    rate = ti.field(sim.real, sim.n)
    sim.apply_number_density_rate(sim.v, rate)
    nd, b = sim.nd.to_numpy(), sim.system.b.to_numpy()
    rows = (sim.surface.to_numpy() == 0) & (sim.kind.to_numpy() != tm.DUMMY)
    rho, dt, n0 = sim.rho, sim.dt, sim.n0
    err = (nd - n0) / n0
    dens = rho / dt**2 * err
    r = rate.to_numpy() / n0
    expect = {
        "density": float(sim.p.gamma) * dens,
        "hs": rho / dt * r + 0.1 * dens,
        "ecs": rho / dt * r + 0.1 * dens + rho / dt * np.abs(err) * r + np.abs(dt * r) * dens,
    }[source]
    scale = np.abs(expect[rows]).max()
    assert scale > 0
    np.testing.assert_allclose(b[rows], expect[rows], rtol=0, atol=1e-9 * scale)


def test_shifting_moves_along_minus_the_concentration_gradient():
    sim = dam_break({"shifting": 0.02})
    (shift,) = sim.model.stabilizations
    assert isinstance(shift, Shifting)
    sim.step(20)
    sim.assemble(sim.dt)  # free-surface flags at these positions
    gc = ti.Vector.field(2, sim.real, sim.n)
    sim.apply_concentration_gradient(gc)
    g = gc.to_numpy()
    x0 = sim.x.to_numpy()
    shift.after_correction()
    d = sim.x.to_numpy() - x0
    fluid = sim.kind.to_numpy() == tm.FLUID
    surface = sim.surface.to_numpy() == 1
    inner = fluid & ~surface
    np.testing.assert_allclose(d[inner], -0.02 * sim.D**2 * g[inner], rtol=1e-9, atol=1e-15)
    top = fluid & surface & ((g * g).sum(1) > 0)
    assert top.any() and np.abs((d[top] * g[top]).sum(1)).max() < 1e-12 * sim.D**2 * np.abs(g).max() ** 2
    assert np.abs(d[~fluid]).max() == 0


def test_the_groups_make_numerics_and_check_themselves():
    merged = {}
    for group in options.GROUPS:
        assert not set(group.names()) & set(merged), "a name in two groups"
        merged.update(group.defaults())
    assert merged == tm.NUMERICS
    assert options.BATCH_SHARED == ("D", "dt") + options.ModelOptions.names() + options.SolverOptions.names()
    assert "mg_scale" in options.SolverOptions.names() and "probe_interval" not in options.BATCH_SHARED
    p = tm.resolve_parameters({}, {"beta": 1.5})
    with pytest.raises(tm.SceneError, match="use 0 < beta <= 1"):
        options.ModelOptions.from_params(p).validate()
    options.SolverOptions.from_params(p).validate()  # the other groups are fine
    with pytest.raises(tm.SceneError, match="use one of cg, jacobi"):
        options.SolverOptions(solver="lu").validate()


@pytest.mark.parametrize("gradient,surface_plain", [("stabilized", True), ("stabilized", False), ("plain", True)])
def test_split_correction_is_the_gradient_of_p_prime_over_the_wet_neighbours(gradient, surface_plain):
    """PressureSplit's u' of the fluid away from spray: −(Δt/ρ)⟨∇p'⟩ over the neighbours that are not
    dry walls, P̂ the wet neighbourhood minimum (stabilized) or p'_i (plain, and on the surface with
    split_surface_plain); from numpy over the neighbour lists."""
    over = {"gradient": gradient, "split_surface_plain": surface_plain, "clamp_negative": False}
    sim = dam_break({**over, "surface_gradient": "mps"})  # the MPS gradient on the surface too
    sim.step(40)
    sim.assemble_pressure_system()
    kind, surface = sim.kind.to_numpy(), sim.surface.to_numpy()
    rng = np.random.default_rng(2)
    P = np.where(kind == tm.DUMMY, 0.0, 200.0 * rng.random(sim.n))
    sim.pres.from_numpy(P)
    x, nbr, npres, nd = sim.x.to_numpy(), sim.grid.nbr.to_numpy(), sim.grid.npres.to_numpy(), sim.nd.to_numpy()
    sim.correct(sim.dt)  # moves the particles: their positions r* are read before
    got = sim.dv.to_numpy()
    wet = ~((kind == tm.WALL) & (surface == 1))
    rows = np.nonzero((kind == tm.FLUID) & (nd >= 0.5 * sim.n0))[0]
    assert (surface[rows] == 1).any() and (~wet).any()  # surface particles and dry walls in the test
    for i in rows:
        js = nbr[i, : npres[i]]
        js = js[wet[js]]
        r = x[js] - x[i]
        d = np.linalg.norm(r, axis=1)
        w = np.where(d < sim.re, sim.re / d - 1.0, 0.0)
        base = P[i]
        if gradient == "stabilized" and not (surface_plain and surface[i] == 1):
            base = min(P[i], P[js[d < sim.re]].min(initial=P[i]))
        expect = -sim.dt / sim.rho * sim.grad_coef * (((P[js] - base) * w / d**2)[:, None] * r).sum(0)
        np.testing.assert_allclose(got[i], expect, rtol=1e-9, atol=1e-12 * np.abs(expect).max(initial=1.0))


def test_collision_of_an_approaching_pair():
    """Two fluid particles 0.5 D apart approaching at 2 v: each loses (1+e)/2 of the normal relative
    velocity (e = 0.2) and moves by Δt times the change; apart beyond c_D D, nothing."""
    D, dt = 0.01, 1e-3
    for gap, on in ((0.5, True), (0.8, False)):
        p = tm.resolve_parameters({"D": D, "dt": dt, "nu": 0.0, "end_time": 0.01}, {"restitution": 0.2})
        s = tm.Scene("pair", p)
        s.particles.add(np.array([[0.0, 0.0], [gap * D, 0.0]]), tm.FLUID, np.array([[0.01, 0.0], [-0.01, 0.0]]))
        sim = tm.Simulation(s)
        sim.grid.build()
        x0 = sim.positions()
        sim.collide(dt)
        v = sim.velocities()
        du = -0.6 * 0.02 if on else 0.0  # (1+e)/2 × the approach speed 0.02
        np.testing.assert_allclose(v[:, 0], [0.01 + du, -0.01 - du], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sim.positions()[:, 0] - x0[:, 0], [dt * du, -dt * du], atol=1e-15)
