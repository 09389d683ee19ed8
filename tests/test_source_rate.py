"""The HS source's rate Ṅ (option ``source_rate``): the weight's own slope (exact), a C¹ kernel's
(smooth: model/smooth_rate.py) and the fluid–wall pairs by their normal velocity (slip:
model/slip_rate.py). Each is checked where it differs from the exact one, and where it must not."""

import os

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps.core.model.smooth_rate import rate_scale, smooth_slope_np
from taichi_mps.core.weight import lattice_points, weight_derivative_np
from taichi_mps.studies.validation import impulsive_start

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STILL = os.path.join(ROOT, "scenes", "still_tank.py")


@ti.kernel
def _rates(sim: ti.template(), out: ti.types.ndarray()):
    for i in range(sim.n):
        out[i] = sim.model.source.rate(i)


def rates_at(sim, velocity, shift=None):
    """Ṅ of every particle for the fluid moving at ``velocity`` (n, d), the fluid moved by ``shift``."""
    v = sim.v.to_numpy()
    fl = sim.kind.to_numpy() == tm.FLUID
    v[fl] = velocity[fl]
    if shift is not None:
        x = sim.x.to_numpy()
        x[fl] += shift
        sim.x.from_numpy(x)
    sim.v.from_numpy(v.astype(sim.np_real))
    sim.grid.build()
    sim.assemble(sim.dt)  # the pair weights the rates read
    out = np.zeros(sim.n)
    _rates(sim, out)
    return out


def still_tank(rate, D=0.01):
    scene = tm.load_scene(STILL, {"D": D, "end_time": 0.01, "source_rate": rate})
    sim = tm.Simulation(scene)
    x = sim.x.to_numpy()
    return sim, x, sim.kind.to_numpy()


@pytest.mark.parametrize("code", [0, 1])
def test_smooth_slope_is_zero_at_re_and_reads_a_divergence_alike(code):
    re = 2.1
    assert abs(smooth_slope_np([re * (1 - 1e-12)], re, code)[0]) < 1e-9  # the C¹ kernel: no jump
    assert abs(weight_derivative_np([re * (1 - 1e-12)], re, code)[0]) > 0.4 / re  # the weight's own: a jump
    r = np.linalg.norm(lattice_points(1.0, re, 2, "hex"), axis=1)
    k = rate_scale(1.0, re, 2, code, "hex")
    assert (k * smooth_slope_np(r, re, code) * r).sum() == pytest.approx((weight_derivative_np(r, re, code) * r).sum())


def test_smooth_and_slip_rates_are_the_exact_one_inside_the_water():
    """A uniform dilation u = ε (r − r_c): in the tank's interior (a full lattice) the smooth rate equals
    the exact one (its scale is the lattice's), and the slip rates are their own kernels' away from the
    walls."""
    out = {}
    for rate in ("exact", "smooth", "slip", "smooth_slip"):
        sim, x, kind = still_tank(rate)
        u = 0.3 * (x - x[kind == tm.FLUID].mean(axis=0))
        out[rate] = rates_at(sim, u)
    fl = kind == tm.FLUID
    xf = x[fl]
    lo, hi = xf.min(axis=0), xf.max(axis=0)
    inside = fl & ((x - lo > 3 * sim.re) & (hi - x > 3 * sim.re)).all(axis=1)
    assert inside.sum() > 20
    np.testing.assert_allclose(out["smooth"][inside], out["exact"][inside], rtol=1e-9)
    np.testing.assert_allclose(out["slip"][inside], out["exact"][inside], rtol=1e-12)
    np.testing.assert_allclose(out["smooth_slip"][inside], out["smooth"][inside], rtol=1e-12)


def test_water_sliding_along_the_floor_reads_as_compressed_only_with_the_exact_rate():
    """All the water slides along the floor at 0.1 m/s, a fifth of D past its place on the lattice: a
    smooth floor sees no compression. With the exact rate the rows on the floor read a rate (the wall
    lattice's roughness); with the slip rate it is zero there (the floor's normal is vertical), and the
    side wall that the water runs into still reads it."""
    res = {}
    for rate in ("exact", "slip", "smooth_slip"):
        sim, x, kind = still_tank(rate)
        u = np.zeros_like(x)
        u[:, 0] = 0.1
        res[rate] = rates_at(sim, u, shift=np.array([0.2 * sim.D, 0.0]))
    fl = kind == tm.FLUID
    xf = x[fl]
    floor_rows = fl & (x[:, 1] < xf[:, 1].min() + 2 * sim.D)
    middle = floor_rows & (x[:, 0] > xf[:, 0].min() + 3 * sim.re) & (x[:, 0] < xf[:, 0].max() - 3 * sim.re)
    scale = 0.1 / sim.D  # a rate of order u/D
    assert np.abs(res["exact"][middle]).max() > 0.01 * scale
    side = fl & (x[:, 0] > xf[:, 0].max() - 0.5 * sim.D)  # against the right wall, running into it
    for rate in ("slip", "smooth_slip"):
        assert np.abs(res[rate][middle]).max() < 1e-9 * scale
        assert (res[rate][side] > 0.1 * scale).all()


@pytest.mark.parametrize("rate", ["smooth", "slip", "smooth_slip"])
def test_still_tank_stays_still(rate):
    """At rest every rate is 0, so p' ≡ 0 and the tank holds still to round-off (100 steps)."""
    scene = tm.load_scene(STILL, {"end_time": 0.1, "source_rate": rate})
    sim = tm.Simulation(scene)
    sim.step(100)
    assert np.abs(sim.velocities()[sim.kinds() == tm.FLUID]).max() < 1e-9


def test_the_back_wall_top_falls_as_potential_flow_with_the_slip_rate():
    """The column's first instants (D = 0.01 m, t √(g/a) to 0.15): with the exact rate the water at the
    top of the back wall gets a pressure pulse as it slides 0.06 D down the wall lattice and then falls
    at 0.83 g; with the slip rate it falls within 0.06 g of potential flow's 0.89 g (0.94 g here, 0.90 g
    at D = 0.004 m: docs/validation.md)."""
    exact = impulsive_start.run({}, 0.01, probe_tau=(0.02, 0.15))
    slip = impulsive_start.run({"source_rate": "slip"}, 0.01, probe_tau=(0.02, 0.15))
    target = slip["corner_ay_exact"]
    assert exact["corner_ay"] - target > 0.05  # slower than potential flow
    assert abs(slip["corner_ay"] - target) < min(0.06, abs(exact["corner_ay"] - target))


def test_a_rate_needs_a_rate_source():
    with pytest.raises(tm.SceneError, match="source_rate=slip"):
        tm.load_scene(STILL, {"source_rate": "slip", "source": "density"})


def wall_and_one_particle(velocity, collision_walls):
    """A floor (a row of wall particles on y = 0, two dummy rows under it) and one fluid particle 0.63 D
    from the wall particle at the origin, moving at ``velocity``; its velocity after the collision."""
    D, dt = 0.01, 1e-4
    p = tm.resolve_parameters(
        {"D": D, "dt": dt, "nu": 0.0, "end_time": 0.01},
        {"collision_walls": collision_walls, "pressure_split": False, "hyperviscosity": 0.0},
    )
    s = tm.Scene("floor", p)
    xs = np.arange(-6, 7) * D
    for row, kind in ((0, tm.WALL), (-1, tm.DUMMY), (-2, tm.DUMMY)):
        s.particles.add(np.stack([xs, np.full_like(xs, row * D)], axis=1), kind)
    s.particles.add(np.array([[0.3 * D, 0.55 * D]]), tm.FLUID, np.array([velocity]))
    sim = tm.Simulation(s)
    sim.grid.build()
    sim.assemble(dt)  # the walls' normals
    sim.collide(dt)
    return sim.velocities()[sim.kinds() == tm.FLUID][0]


def test_the_normal_wall_collision_lets_water_slide_and_stops_it_going_in():
    """Sliding past a wall particle 0.63 D off (inside c_D D = 0.75 D): the pair collision takes a share
    of the sliding and lifts the particle; the normal one leaves it. Moving into the floor: the normal
    one removes (1 + e)/2 of the approach, along the floor's normal."""
    k1 = 0.5 * (1 + float(tm.NUMERICS["restitution"]))
    slide = [-0.1, 0.0]  # toward the wall particle at the origin, along the floor
    pair = wall_and_one_particle(slide, "pair")
    assert pair[0] > -0.1 + 1e-3 and pair[1] > 1e-3  # slowed and lifted
    np.testing.assert_allclose(wall_and_one_particle(slide, "normal"), slide, atol=1e-12)
    down = wall_and_one_particle([0.0, -0.1], "normal")
    np.testing.assert_allclose(down, [0.0, -0.1 + k1 * 0.1], atol=1e-9)
