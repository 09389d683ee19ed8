"""The solver in three dimensions: n⁰ and λ of the cubic lattice, the MPS operators of simulation.py
against analytic fields, a still tank, and a short dam break against Martin & Moyce (1952).

The operators are checked through the Simulation's own kernels (the coefficients 2d/(λn⁰) and d/n⁰
and the weight are the ones a run uses): ``explicit`` gives ν⟨∇²u⟩ in ``dv``, ``correct`` gives
−(Δt/ρ)⟨∇P⟩ in ``dv`` and ``assemble`` the rows of the pressure Laplacian. On a full lattice
neighbourhood the MPS gradient of a linear field and the Laplacian of a quadratic one are exact (the
odd moments vanish by symmetry, Σ w r_k² = λn⁰/d by definition of λ), so the tolerances are round-off.
"""

import json
import math
import os

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.core.scene import resolve_parameters
from taichi_mps.core.weight import lattice_reference
from taichi_mps.studies.reference import front_differences, front_rms, load_front

SCENE_3D = os.path.join(os.path.dirname(__file__), "..", "scenes", "dam_break_3d.py")
G = 9.81


# ---------------------------------------------------------------- n0 and lambda of the cubic lattice


def _shells_3d(re):
    """The cubic-lattice neighbours within r_e = 2.1 D by hand: 6 at D, 12 at √2 D, 8 at √3 D, 6 at 2D
    (√5 D = 2.236 D lies outside)."""
    assert 2.0 < re < math.sqrt(5.0)
    return [(6, 1.0), (12, math.sqrt(2.0)), (8, math.sqrt(3.0)), (6, 2.0)]


@pytest.mark.parametrize("kind,w", [(0, lambda r, re: re / r - 1.0), (1, lambda r, re: (re - r) / re)])
def test_lattice_reference_3d_by_hand(kind, w):
    re = 2.1
    shells = _shells_3d(re)
    n0 = sum(m * w(r, re) for m, r in shells)
    lam = sum(m * w(r, re) * r * r for m, r in shells) / n0
    got_n0, got_lam = lattice_reference(1.0, re, 3, kind)
    assert got_n0 == pytest.approx(n0, rel=1e-13)
    assert got_lam == pytest.approx(lam, rel=1e-13)
    # D scaling: n0 is dimensionless, lambda scales with D^2
    n0_b, lam_b = lattice_reference(0.02, 0.042, 3, kind)
    assert n0_b == pytest.approx(n0, rel=1e-12) and lam_b == pytest.approx(lam * 0.02**2, rel=1e-12)


def test_lattice_reference_3d_values():
    # standard weight, r_e = 2.1 D: n0 = 14.4186, lambda = 1.7017 D^2 (2D: 6.5397, 1.3884 D^2)
    n0, lam = lattice_reference(1.0, 2.1, 3, 0)
    assert n0 == pytest.approx(14.418575, abs=1e-6) and lam == pytest.approx(1.701738, abs=1e-6)
    n0_2, lam_2 = lattice_reference(1.0, 2.1, 2, 0)
    assert n0_2 == pytest.approx(6.539697, abs=1e-6) and lam_2 == pytest.approx(1.388351, abs=1e-6)


# ---------------------------------------------------------------- operators on a 3D lattice block

N_BLOCK = 10
D_OPS = 0.01


def _block_sim(**extra):
    # the operators themselves: the unsplit correction (the gradient of P), no hyperviscosity in 'explicit'
    extra = {"pressure_split": False, "hyperviscosity": 0.0, "source": "density", **extra}
    p = resolve_parameters({"D": D_OPS, "dt": 1e-3, "end_time": 1.0, "nu": 1.0, "g": 0.0}, extra)
    scene = tm.Scene("block", p, dim=3)
    scene.add_fluid_box((0.0, 0.0, 0.0), (N_BLOCK * D_OPS,) * 3)
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    return sim


def _interior(x, layers):
    """Particles at least ``layers`` lattice cells inside the block on every side."""
    idx = np.floor(x / D_OPS).astype(int)
    return np.all((idx >= layers) & (idx <= N_BLOCK - 1 - layers), axis=1)


def test_operators_3d_against_analytic_fields():
    sim = _block_sim(gradient="plain", clamp_negative=False)
    assert sim.dim == 3
    n0, lam = lattice_reference(D_OPS, 2.1 * D_OPS, 3, 0)
    assert sim.n0 == pytest.approx(n0, rel=1e-14) and sim.lam == pytest.approx(lam, rel=1e-14)
    assert sim.lap_coef == pytest.approx(6.0 / (lam * n0)) and sim.grad_coef == pytest.approx(3.0 / n0)
    x = sim.positions()
    full = _interior(x, 2)  # every neighbour within r_e = 2.1 D exists
    assert full.sum() == (N_BLOCK - 4) ** 3
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    dt = sim.dt

    # Laplacian (the viscous term of 'explicit'): u = quadratic fields, Laplacian = trace of the Hessian
    u = np.stack(
        [
            3 * X * X - Y * Y + 2 * X * Z + 0.1,  # 6 - 2 = 4
            X * Y + 5 * Z * Z - 2 * Y,  # 10
            -4 * Y * Y - 4 * Z * Z + X,
        ],
        axis=1,
    )  # -16
    sim.v.from_numpy(u)
    sim.explicit(dt)
    lap = sim.dv.to_numpy() / (dt * 1.0)
    np.testing.assert_allclose(lap[full], np.tile([4.0, 10.0, -16.0], (full.sum(), 1)), atol=1e-7)
    # a boundary particle misses neighbours: the model is not exact there (the test can tell)
    assert np.abs(lap[~_interior(x, 1)] - [4.0, 10.0, -16.0]).max() > 1.0

    # Gradient (the correction): P linear, against the exact gradient
    a = np.array([1200.0, -3000.0, 450.0])
    P = 5000.0 + x @ a
    sim.x.from_numpy(x)  # 'explicit' moved the particles; the lists are built at x
    sim.grid.build()
    sim.assemble(dt)  # the correction reuses the pair weights of the assemble
    sim.pres.from_numpy(P)
    sim.correct(dt)
    grad = -sim.dv.to_numpy() * sim.rho / dt
    np.testing.assert_allclose(grad[full], np.tile(a, (full.sum(), 1)), rtol=0, atol=1e-6 * np.abs(a).max())


def test_stabilized_gradient_3d_linear_field():
    """The stabilised form (P̂_i = min of P over the neighbourhood) is exact too on a full
    neighbourhood, since Σ r w / r² = 0 there; at the block's edge it differs from the plain form."""
    sim = _block_sim(gradient="stabilized", clamp_negative=False, surface_gradient="mps")  # the MPS form at the edge
    x = sim.positions()
    a = np.array([-800.0, 2500.0, 1500.0])
    P = 5000.0 + x @ a
    sim.assemble(sim.dt)  # the correction reuses the pair weights of the assemble
    sim.pres.from_numpy(P)
    sim.correct(sim.dt)
    grad = -sim.dv.to_numpy() * sim.rho / sim.dt
    full = _interior(x, 2)
    np.testing.assert_allclose(grad[full], np.tile(a, (full.sum(), 1)), rtol=0, atol=1e-6 * np.abs(a).max())
    # plain form at the edge: sum of (P_j - P_i) r w / r^2 over the neighbours present
    edge = np.nonzero(~_interior(x, 1))[0][:20]
    nbr, nn = sim.grid.nbr.to_numpy(), sim.grid.nnbr.to_numpy()
    for i in edge:
        js = nbr[i, : nn[i]]
        r = x[js] - x[i]
        d = np.linalg.norm(r, axis=1)
        w = np.where(d < sim.re, sim.re / d - 1.0, 0.0)
        plain = sim.grad_coef * ((P[js] - P[i])[:, None] * r * (w / d**2)[:, None]).sum(0)
        pmin = min(P[i], P[js][d < sim.re].min())
        stab = sim.grad_coef * ((P[js] - pmin)[:, None] * r * (w / d**2)[:, None]).sum(0)
        np.testing.assert_allclose(grad[i], stab, rtol=1e-10, atol=1e-6)
        assert np.abs(stab - plain).max() > 1.0


def test_pressure_laplacian_rows_and_number_density_3d():
    sim = _block_sim()
    x = sim.positions()
    dt = sim.dt
    sim.assemble(dt)
    nd = sim.number_density()
    full = _interior(x, 2)
    np.testing.assert_allclose(nd[full], sim.n0, rtol=1e-12)
    # free surface: only the outermost layer of the block (the next one misses just w(2D) = 0.05)
    surf = sim.free_surface().astype(bool)
    assert np.array_equal(surf, ~_interior(x, 1))
    # rows of -<lap P> + rho alpha/dt^2 P = A P for particles whose neighbours are all inside the system
    sys_ = sim.system
    diag, col, coef, ncol = (f.to_numpy() for f in (sys_.diag, sys_.col, sys_.coef, sys_.ncol))
    deep = _interior(x, 3)
    assert deep.sum() > 0 and np.all(ncol[deep] == 32)  # 32 lattice neighbours within 2.1 D
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    P = 2 * X * X + 3 * Y * Y - Z * Z + X * Y - 4 * Z + 7.0  # Laplacian 2(2 + 3 - 1) = 8
    shift = sim.rho * sim.alpha / dt**2
    rows = np.nonzero(deep)[0]
    lapP = np.array([(coef[i, : ncol[i]] * P[col[i, : ncol[i]]]).sum() - (diag[i] - shift) * P[i] for i in rows])
    np.testing.assert_allclose(lapP, 8.0, atol=1e-6)


# ---------------------------------------------------------------- a still tank


def test_still_tank_3d_stays_still():
    """Water at rest, 0.08 m deep, in a 0.1 x 0.1 m tank (D = 0.01 m, 800 fluid particles): 100 steps
    (0.1 s). Measured: max speed 0.019 m/s (against sqrt(gH) = 0.89 m/s), largest displacement
    0.10 D, bottom pressure within 1 % of rho g (H - y). (Left longer, the free-surface corner particles
    start to jiggle, in 2D as in 3D: 0.1 m/s by t = 0.4 s in 2D, 0.16 m/s in 3D.)"""
    p = resolve_parameters({"D": 0.01, "dt": 1e-3, "end_time": 0.1, "nu": 1e-6}, {})
    scene = tm.Scene("still_3d", p, dim=3)
    H = 0.08
    scene.add_fluid_box((0, 0, 0), (0.1, H, 0.1))
    scene.add_tank((0, 0, 0), (0.1, 0.12, 0.1))
    sim = tm.Simulation(scene.validate(), arch="cpu")
    fluid = sim.kinds() == tm.FLUID
    x0 = sim.positions()[fluid]
    sim.step(100)
    x = sim.positions()[fluid]
    v = sim.velocities()[fluid]
    assert sim.lost().sum() == 0 and not any(sim.overflows().values())
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() < 0.05, speed.max()
    assert np.abs(x - x0).max() < 0.3 * sim.D
    assert abs(x[:, 1].max() - x0[:, 1].max()) < 0.2 * sim.D  # the surface stays where it was
    # pressure in the first fluid layer, away from the side walls, against rho g (y_top - y): zero at
    # the centres of the surface particles (their Dirichlet P = 0), so half a layer below rho g (H - y)
    pr = sim.pressures()[fluid]
    bottom = (x0[:, 1] < sim.D) & np.all((x0[:, [0, 2]] > 0.02) & (x0[:, [0, 2]] < 0.08), axis=1)
    hydro = 1000.0 * G * (x0[:, 1].max() - x0[bottom, 1])
    assert np.median(pr[bottom]) == pytest.approx(hydro.mean(), rel=0.01)
    # the floor's wall layer (its dummies below) carries pressure: none of it is flagged free surface
    xa, ka, sa = sim.positions(), sim.kinds(), sim.free_surface()
    floor = (ka == tm.WALL) & (xa[:, 1] < 0) & np.all((xa[:, [0, 2]] > 0) & (xa[:, [0, 2]] < 0.1), axis=1)
    assert floor.sum() == 100 and sa[floor].sum() == 0


# ---------------------------------------------------------------- a short dam break


def test_dam_break_3d_front_against_martin_moyce(tmp_path):
    """scenes/dam_break_3d.py at D = L/8 (L = 0.146 m), 4 particles deep, to T = t sqrt(2g/L) = 3
    (before the surge meets the right wall), through the Runner and the DamBreakProbe.

    Tolerance: RMS of Z_sim - Z_MM over the Martin & Moyce points with T <= 3 at most 0.27, and the front
    within 0.45 of the experiment from T = 0.8 on (Koshizuka & Oka 1996: RMS 0.29). Measured with the
    default model: dZ −0.16 ... 0.11; at the scene's default D = 0.01 m, 10 deep: RMS 0.176 (the model
    before it, which led the experiment everywhere: 0.26)."""
    from taichi_mps.output.runner import Runner

    L = 0.146
    D = L / 8
    scene = tm.load_scene(SCENE_3D, {"D": D, "depth": 4 * D, "tank_height": 2.2, "dt": 1e-3})
    assert scene.dim == 3
    sim = tm.Simulation(scene, arch="cpu")
    assert sim.counts["fluid"] == 8 * 16 * 4
    t_end = 3.0 / math.sqrt(2 * G / scene.info["L"])
    summary = Runner(sim, str(tmp_path), quiet=True).run(end_time=t_end)[0]
    assert summary["status"] == "completed" and summary["dim"] == 3
    assert summary["particles_lost"] == 0 and not any(summary["overflows"].values())
    assert summary["n0"] == pytest.approx(lattice_reference(D, 2.1 * D, 3, 0)[0])
    rec = np.genfromtxt(tmp_path / "probes.csv", delimiter=",", names=True)
    Lb = scene.info["L"]
    T = rec["t"] * math.sqrt(2 * G / Lb)
    Z = rec["front_x"] / Lb
    assert Z[0] == pytest.approx(1.0)  # the column face at T = 0
    # the column height at the left wall falls from 2L
    assert rec["column_height"][0] == pytest.approx(2 * Lb) and rec["column_height"][-1] < 1.6 * Lb
    mm = load_front("martin_moyce")
    Tu, dZ = front_differences(T, Z, mm, T_max=3.0)
    assert len(Tu) >= 12
    rms = front_rms(T, Z, mm, T_max=3.0)
    assert rms <= 0.27, (rms, dZ)
    late = Tu >= 0.8
    assert np.all(np.abs(dZ[late]) < 0.45), dZ  # within the experiment's spread of the front


def test_cells_hold_a_wide_laplacian_neighbourhood_3d():
    """r_e,lap = 4 D makes the grid cells 4.3 D wide: up to 5³ = 125 lattice particles a cell (the old
    fixed capacity of 48 dropped 3,644 particles from the cells of the 3D dam break at D = 0.02)."""
    sim = _block_sim(re_laplacian_over_D=4.0)
    assert not any(sim.overflows().values())
    x = sim.positions()
    nn = sim.grid.nnbr.to_numpy()
    centre = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
    d = np.linalg.norm(x - x[centre], axis=1)
    assert nn[centre] == int(((d < sim.grid.cutoff) & (d > 0)).sum())


def test_cli_3d_movie_and_vtu(tmp_path):
    """python -m taichi_mps scenes/dam_break_3d.py ... --vtu: a movie of the projected 3D view and a VTU
    series with 3D points."""
    import imageio
    import meshio

    from taichi_mps.cli import main

    out = tmp_path / "run"
    movie = str(tmp_path / "dam3d.mp4")
    rc = main(
        [
            SCENE_3D,
            "--set",
            "D=0.0365",
            "--set",
            "depth=0.073",
            "--set",
            "tank_height=2.2",
            "--set",
            "dt=0.002",
            "--set",
            "end_time=0.04",
            "--frame-interval",
            "0.02",
            "--vtu",
            "--movie",
            movie,
            "--out-dir",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    frames = [f for f in imageio.get_reader(movie, "ffmpeg")]  # list() would ask len(): "unknown"
    assert len(frames) == 3 and frames[0].ndim == 3
    assert frames[0].std() > 10  # something is drawn
    pvd = (out / "vtu" / "dam_break_3d.pvd").read_text()
    assert pvd.count("<DataSet") == 3
    mesh = meshio.read(out / "vtu" / "dam_break_3d_00002.vtu")
    assert mesh.points.shape[1] == 3 and np.ptp(mesh.points[:, 2]) > 0.07
    assert {"velocity", "pressure", "type"} <= set(mesh.point_data)
    assert mesh.point_data["velocity"].shape[1] == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dim"] == 3 and summary["status"] == "completed" and summary["frames"] == 3
