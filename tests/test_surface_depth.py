"""Option surface_depth: the Dirichlet value of the free-surface fluid particles is the hydrostatic
pressure half a row below the real surface (core/model/free_surface.py: SurfaceDepth), so the still tank's
pressure field is rho g (y_top + half a row - y) and the floor carries the water's weight (with P = 0 at
the centres of the top row it read 2.9 % low at D = 0.02)."""

import numpy as np

import taichi_mps as tm
from taichi_mps.output.probes import ProbeKernels


def still_tank(depth, end=1.0, D=0.02):
    scene = tm.load_scene("slosh", {"X0": 0, "D": D, "surface_depth": depth, "pressure_sensors": "0.05,0.15,0.3"})
    floor = tm.ForceProbe("floor")
    scene.add_probe(floor)
    sim = tm.Simulation(scene)
    kernels = ProbeKernels(sim)
    probes = [p for p in scene.probes if hasattr(p, "bind")]
    for pr in probes:
        pr.bind(sim, kernels)
    sensors = [p for p in probes if p.columns[0].startswith("p_wall")]
    fy, pw = [], []
    while sim.t < end - 1e-9:
        sim.step(10)
        if sim.t >= 0.5 * end - 1e-9:
            fy.append(float(floor.measure()[0, 0]))
            pw.append([float(s.measure()[0, 0]) for s in sensors])
    return scene, sim, np.mean(fy), np.mean(pw, axis=0)


def test_the_floor_carries_the_weight_of_the_still_water():
    scene, sim, fy, pw = still_tank(0.5)
    rho_g, h = 1000 * 9.81, float(scene.p.h)
    weight = rho_g * sim.counts["fluid"] * sim.D**2
    assert abs(-fy / weight - 1) < 0.01
    for p, z in zip(pw, (0.05, 0.15, 0.3)):
        assert abs(p - rho_g * (h - z)) < 0.02 * rho_g * h
    u = sim.velocities()[sim.kinds() == tm.FLUID]
    assert np.sqrt((u * u).sum(1).mean()) < 1e-6  # still an exact discrete equilibrium


def test_a_flat_top_takes_the_pressure_half_a_row_down():
    scene = tm.load_scene("slosh", {"X0": 0, "D": 0.02, "surface_depth": 0.5})
    sim = tm.Simulation(scene)
    sim.step(1)
    x, k, s = sim.positions(), sim.kinds(), sim.free_surface()
    ps = sim._sel(sim.model.surface_pressure.psurf.to_numpy(), None)
    top = (k == tm.FLUID) & (s == 1) & (x[:, 1] > x[k == tm.FLUID, 1].max() - 0.1 * sim.D)
    assert top.sum() > 10  # the whole top row, the particles at the walls too
    np.testing.assert_allclose(ps[top], 1000 * 9.81 * 0.5 * float(scene.lattice_step()[1]), rtol=1e-6)


def test_extrapolated_surface_pressure_keeps_still_water_still_and_pushes_a_face():
    """surface_pressure=extrapolated (core/model/surface_extrapolation.py): on a flat top at rest it is
    the hydrostatic value half a row down, so the still tank stays an exact equilibrium; on the vertical
    face of a collapsing column it carries the push the face's slope gives (0 with the hydrostatic value)."""
    opts = {"surface_depth": 0.5, "surface_pressure": "extrapolated", "surface_gradient": "corrected"}
    scene = tm.load_scene("slosh", {"X0": 0, "D": 0.02, **opts})
    sim = tm.Simulation(scene)
    sim.step(100)
    u = sim.velocities()[sim.kinds() == tm.FLUID]
    assert np.sqrt((u * u).sum(1).mean()) < 1e-9
    x, k, s = sim.positions(), sim.kinds(), sim.free_surface()
    ps = sim._sel(sim.model.surface_pressure.psurf.to_numpy(), None)
    top = (k == tm.FLUID) & (s == 1) & (x[:, 1] > x[k == tm.FLUID, 1].max() - 0.1 * sim.D)
    np.testing.assert_allclose(ps[top], 1000 * 9.81 * 0.5 * float(scene.lattice_step()[1]), rtol=1e-6)
    column = {"D": 0.01, "dt": 0.001, "L": 0.146, "tank_width": 0.6}
    face_ps = []
    for pressure in ("hydrostatic", "extrapolated"):
        over = dict(opts, surface_pressure=pressure)
        sim = tm.Simulation(tm.load_scene("dam_break", {**column, **over}))
        sim.step(10)
        x, k, s = sim.positions(), sim.kinds(), sim.free_surface()
        ps = sim._sel(sim.model.surface_pressure.psurf.to_numpy(), None)
        fl = k == tm.FLUID
        face = fl & (s == 1) & (x[:, 0] > x[fl, 0].max() - sim.D) & (x[:, 1] > 0.05) & (x[:, 1] < 0.2)
        face_ps.append(ps[face].mean() / (1000 * 9.81 * sim.D))
    assert face_ps[0] < 0.02 < 0.05 < face_ps[1]
