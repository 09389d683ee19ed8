"""Motions of the whole tank (issue 27): the tank-frame body force (core/model/tank_frame.py) against
the rigid-body formula, a slow roll that leaves the surface level in the inertial frame, a roll against
the sway that linear theory says forces its first mode alike, heave below the parametric threshold,
motion files against the formulas they were sampled from. Bad files: tests/test_bad_input.py."""

import math
import os

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps.core.forcing import Heave, MotionFile, Pitch, Roll, Sway, turn_back
from taichi_mps.output.sloshing import forced_response
from taichi_mps.theory import roll_wall_elevation_amplitude, wall_elevation_amplitude

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLOSH = os.path.join(ROOT, "scenes", "slosh.py")
G = 9.81


def _rotation(axis, theta):
    """The rotation matrix about the unit ``axis`` by θ (numpy, for the checks)."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(theta) * K + (1 - math.cos(theta)) * K @ K


def test_turn_back_is_the_transposed_rotation():
    v = np.array([0.3, -1.2, 0.7])
    for axis in ((0, 0, 1), (1, 0, 0), (0.6, 0.0, 0.8)):
        assert np.allclose(turn_back(v, axis, 0.4), _rotation(axis, 0.4).T @ v, atol=1e-14)
    # 2D: gravity in a tank turned by θ about z is (−g sin θ, −g cos θ)
    assert np.allclose(turn_back((0.0, -G), (0, 0, 1), 0.3), (-G * math.sin(0.3), -G * math.cos(0.3)))


def _frame_force(sim, force):
    """The body force of every particle at the sim's x and v, from the part's ti.func."""
    out = np.zeros((sim.n, sim.dim))

    @ti.kernel
    def evaluate(out: ti.types.ndarray(), force: ti.types.ndarray()):
        for i in range(sim.n):
            a = sim.model.body_force.add(ti.Vector.zero(sim.real, sim.dim), i, force)
            for k in ti.static(range(sim.dim)):
                out[i, k] = a[k]

    evaluate(out, force)
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_frame_terms_match_the_rigid_body_formula(dim):
    """f = Rᵀg − Rᵀa_O − ω̇ × r − 2 ω × u − ω × (ω × r) for random r, u at one instant of a motion."""
    if dim == 2:
        scene = tm.load_scene(SLOSH, {"D": "0.05", "motion": "roll", "theta0": "5"})
    else:
        scene = tm.load_scene("dam_break_3d", {"D": str(0.146 / 4), "depth": str(3 * 0.146 / 4)})
        scene.body_force = Roll(7.0, 3.0, (0.1, 0.2, 0.05), dim=3, phase0=0.3)
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (sim.n, dim))
    u = rng.uniform(-1, 1, (sim.n, dim))
    sim.x.from_numpy(x)
    sim.v.from_numpy(u)
    t = 0.37
    part = sim.model.body_force
    part.update(t)
    got = _frame_force(sim, part.force)
    motion = scene.body_force
    _, theta, rate, accel = motion.frame(t)
    k = np.array(motion.axis)
    pad = lambda q: np.concatenate([q, np.zeros((len(q), 3 - dim))], 1)  # noqa: E731
    shift = np.zeros(dim)
    shift[0] = sim.case_offset[0]  # the case's place in the batch
    r = pad(x - np.array(motion.pivot) - shift)
    w, wd = rate * k, accel * k
    g3 = np.array([0.0, -G, 0.0])
    expected = (
        _rotation(k, theta).T @ g3
        - np.cross(wd, r)
        - 2 * np.cross(w, pad(u))
        - np.cross(w, np.cross(w, r))
        - (0 if part.scale else g3)  # the split carries g along −y of the tank frame
    )
    assert np.allclose(got, expected[:, :dim], rtol=1e-12, atol=1e-12)


def _surface_slope(sim, scene, case=0):
    """Least-squares slope of the fluid's top across the tank (columns D wide, 2 D off the walls)."""
    D, l = sim.D, scene.info["tank_width"]
    x = sim.positions(case)
    f = x[sim.kinds(case) == tm.FLUID]
    xs, top = [], []
    for b in np.arange(2 * D, l - 2 * D + 1e-9, D):
        m = (f[:, 0] >= b) & (f[:, 0] < b + D)
        if m.any():
            xs.append(b + 0.5 * D)
            top.append(f[m, 1].max())
    return np.polyfit(xs, top, 1)[0]


def test_slow_roll_keeps_the_surface_level_in_the_inertial_frame():
    """θ = θ₀ sin ωt at ω = 0.15 ω₁: in the tank frame the surface tilts by −θ (slope −tan θ) times linear
    theory's small dynamic gain; a free first mode at ω₁ is fitted beside it (the start from rest)."""
    theta0, ratio = 4.0, 0.15
    # the hyperviscosity's dirichlet wall mode: with the default neumann mode the particle surface beside the
    # walls reads steeper at this coarse D (gain 1.34 at D = 0.03, 1.21 at 0.02; dirichlet 1.12, 1.16)
    scene = tm.load_scene(SLOSH, {"D": "0.03", "dt": "0.002", "motion": "roll", "theta0": str(theta0),
                                  "omega_ratio": str(ratio), "hyperviscosity_walls": "dirichlet"})  # fmt: skip
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    w, w1, l, h = scene.info["omega"], scene.info["omega1"], scene.info["tank_width"], scene.p.h
    ts, slopes = [], []
    while sim.t < math.pi / w:  # half a period: θ from 0 through θ₀ back to 0
        sim.step(20)
        ts.append(sim.t)
        slopes.append(_surface_slope(sim, scene))
    ts = np.array(ts)
    th = math.radians(theta0) * np.sin(w * ts)
    fits = []  # the free mode's frequency searched near ω₁ (MPS's sits a little off linear theory's)
    for wf in np.linspace(0.85, 1.1, 26) * w1:
        basis = np.stack([-np.tan(th), np.cos(wf * ts), np.sin(wf * ts), np.ones_like(ts)], 1)
        coef, res = np.linalg.lstsq(basis, np.array(slopes), rcond=None)[:2]
        fits.append((float(res[0]), coef[0]))
    gain = min(fits)[1]
    expected = roll_wall_elevation_amplitude(w, 1.0, G, l, h, scene.p.pivot_y - h) / (-0.5 * l)
    assert 0.95 < expected < 1.05  # at the wall; the mean slope's gain is alike
    print(f"slow roll: gain {gain:.3f}, linear theory {expected:.3f}")
    # the same reading of a sway that forces mode 1 alike gives 1.15 at this D (docs/sloshing.md): the
    # excess is the particle surface's, not the frame's
    assert abs(gain / expected - 1) < 0.2, (gain, expected)


def test_roll_forces_the_first_mode_as_its_equivalent_sway():
    """Linear theory (theory.roll_wall_elevation_amplitude): a roll θ₀ cos ωt about a pivot S₁ − (2/k₁)
    tanh(k₁h/2) above the surface forces mode 1 as a sway X₀ cos ωt with X₀ ω² = −θ₀ (g − ω² S₁). With the
    pivot 0.3 m above the surface at ω = 0.8 ω₁ the Euler term outweighs gravity's turn (the sign of X₀
    flips): both cases in one batch, the wall records agree."""
    ov = {"D": "0.03", "dt": "0.002"}
    roll, sway = tm.load_scene(SLOSH, ov), tm.load_scene(SLOSH, ov)
    l, h = roll.info["tank_width"], roll.p.h
    w, zp, theta0 = 0.8 * roll.info["omega1"], 0.3, math.radians(1.0)
    k1 = math.pi / l
    S1 = zp + 2 / k1 * math.tanh(0.5 * k1 * h)
    X0 = -theta0 * (G - w * w * S1) / (w * w)
    assert X0 > 0  # the Euler term wins: without it (or with its sign wrong) the roll would lead the other way
    roll.body_force = Roll(1.0, w, (0.5 * l, h + zp))
    sway.body_force = Sway(X0, w)
    sim = tm.Simulation([roll, sway], arch="cpu", precision="f64")

    def eta(c):  # right minus left wall elevation
        f = sim.positions(c)[sim.kinds(c) == tm.FLUID]
        return f[f[:, 0] > l - 2 * sim.D, 1].max() - f[f[:, 0] < 2 * sim.D, 1].max()

    rec = []
    while sim.t < 2.0:
        sim.step(10)
        rec.append((eta(0), eta(1)))
    rec = np.array(rec)
    rms = np.sqrt(np.mean(rec**2, axis=0))
    assert rms[1] > 0.5 * sim.D  # it sloshed
    assert np.sqrt(np.mean((rec[:, 0] - rec[:, 1]) ** 2)) < 0.15 * rms[1]
    # the higher modes differ a little (S_m): theory's steady ratio of the two is near 1 too
    ratio = roll_wall_elevation_amplitude(w, theta0, G, l, h, zp) / wall_elevation_amplitude(w, X0, G, l, h)
    assert 0.85 < ratio < 1.0
    assert abs(rms[0] / rms[1] - 1) < 0.15


def test_heave_below_the_parametric_threshold_keeps_the_surface_flat():
    """Heave at ω₁ (far from 2ω₁, the parametric resonance of mode 1) changes the apparent gravity,
    g + Y'': the floor pressure follows it, the surface stays flat."""
    scene = tm.load_scene(SLOSH, {"D": "0.03", "dt": "0.002", "motion": "heave", "X0": "0.01"})
    assert isinstance(scene.body_force, Heave)
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    w, h = scene.info["omega"], scene.p.h
    bottom = None
    floor, tilt = [], []
    while sim.t < 1.5:
        sim.step(10)
        x, pres, k = sim.positions(), sim.pressures(), sim.kinds()
        fl = k == tm.FLUID
        if bottom is None:
            bottom = fl & (x[:, 1] < 1.5 * sim.D)
        floor.append((sim.t, pres[bottom].mean(), x[bottom, 1].mean()))
        tilt.append(abs(_surface_slope(sim, scene)))
    assert max(tilt) < 0.02  # flat: under 0.6 D over the tank's width
    t, pb, yb = np.array(floor).T
    g_apparent = G - 0.01 * w * w * np.cos(w * t)  # g + Y'', Y = X₀ cos ωt
    fit = np.polyfit(g_apparent, pb, 1)[0]  # dP_floor/dg_apparent = ρ (h − y_floor)
    assert abs(fit / (1000 * (h - yb.mean())) - 1) < 0.3, fit


def _write(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(f"{v:.12g}" for v in r) + "\n")


def test_motion_file_gives_the_formula_it_was_sampled_from(tmp_path):
    """A CSV sampled at 100 Hz from the sway and roll formulas: the spline's accelerations, angles and
    rates agree with the formulas' to interpolation error, and a sway run from it matches the formula's."""
    w, X0, theta0 = 6.5, 0.006, 3.0
    ts = np.arange(0.0, 1.0 + 1e-9, 0.01)
    sway, roll = Sway(X0, w), Roll(theta0, w, (0.3, 0.36), phase0=-0.5 * math.pi)
    x = [sway.signal(t)[0] for t in ts]
    theta = [math.degrees(roll.signal(t)[0]) for t in ts]
    _write(tmp_path / "sway.csv", ["t", "x"], zip(ts, x))
    _write(tmp_path / "roll.csv", ["t", "theta", "y"], zip(ts, theta, np.zeros_like(ts)))
    from_file = MotionFile(tmp_path / "sway.csv", t_end=1.0)
    rolled = MotionFile(tmp_path / "roll.csv", pivot=(0.3, 0.36), t_end=1.0)
    assert not from_file.rotates and rolled.rotates
    for t in np.linspace(0.0, 1.0, 37):
        assert abs(from_file(t)[0] - sway(t)[0]) < 5e-3 * X0 * w * w
        got, want = rolled.frame(t)[1:], roll.frame(t)[1:]
        assert np.allclose(got, want, atol=5e-3 * math.radians(theta0) * np.array([1, w, w * w]))
    ov = {"D": "0.03", "end_time": "0.3", "omega_ratio": str(w / 7.0)}
    a = tm.load_scene(SLOSH, ov)
    b = tm.load_scene(SLOSH, {**ov, "motion": "file", "motion_file": str(tmp_path / "sway.csv")})
    a.body_force = Sway(X0, w)
    sim = tm.Simulation([a, b], arch="cpu", precision="f64")  # one batch: each case its own body force
    sim.step(300)
    assert np.abs(sim.positions(0) - sim.positions(1)).max() < 1e-3 * a.p.D


def test_pitch_is_roll_in_2d_and_about_z_in_3d():
    assert Pitch(1.0, 2.0, (0, 0)).axis == Roll(1.0, 2.0, (0, 0)).axis == (0.0, 0.0, 1.0)
    assert Roll(1.0, 2.0, (0, 0, 0), dim=3).axis == (1.0, 0.0, 0.0)
    assert Pitch(1.0, 2.0, (0, 0, 0), dim=3).axis == (0.0, 0.0, 1.0)


def test_runs_without_rotation_keep_the_plain_body_force():
    from taichi_mps.core.model.body_force import BodyForce

    for motion in ("sway", "heave"):
        sim = tm.Simulation(tm.load_scene(SLOSH, {"D": "0.05", "motion": motion}), arch="cpu", precision="f64")
        assert type(sim.model.body_force) is BodyForce


def test_small_roll_against_linear_theory():
    """θ₀ = 1° about the floor's centre at ω = 0.8 ω₁: the wall's response at the forcing frequency (the
    free mode of the start from rest fitted beside it, output/sloshing.forced_response) against
    theory.roll_wall_elevation_amplitude (docs/sloshing.md: −3 % at D = 0.02 over 12 s)."""
    scene = tm.load_scene(SLOSH, {"D": "0.03", "dt": "0.002", "motion": "roll", "theta0": "1", "pivot_y": "0",
                                  "omega_ratio": "0.8"})  # fmt: skip
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    w, w1, l, h = scene.info["omega"], scene.info["omega1"], scene.info["tank_width"], scene.p.h
    ts, eta = [], []
    while sim.t < 6.0:  # a beat of the forced and the free mode, for the fit to tell them apart
        sim.step(10)
        f = sim.positions()[sim.kinds() == tm.FLUID]
        ts.append(sim.t)
        eta.append(0.5 * (f[f[:, 0] > l - 2 * sim.D, 1].max() - f[f[:, 0] < 2 * sim.D, 1].max()))
    fit = forced_response(np.array(ts), np.array(eta), w, w1)
    theory = abs(roll_wall_elevation_amplitude(w, math.radians(1.0), G, l, h, -h))
    assert theory > sim.D / 3
    assert abs(fit["amplitude"] / theory - 1) < 0.2, (fit["amplitude"], theory)
