"""The sloshing tank's own frequency (issue 29, item 3) and the volume-conserving term (item 4): the
first-mode start of linear theory, the damped-sine fit, a free oscillation at D = 0.02 m against
ω₁ of linear theory, what surface_gradient=corrected changes, and volume_relaxation's time constant."""

import math

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.core.particles import FLUID
from taichi_mps.studies.sloshing_frequency import fit_oscillation, free_oscillation
from taichi_mps.theory import centroid_shift_per_amplitude, first_mode_velocity, omega1, standing_wave_frequency_ratio


def test_first_mode_velocity_is_the_linear_mode():
    l, h, a, g = 0.6, 0.36, 0.005, 9.81
    w1 = omega1(g, l, h)
    x, y = np.meshgrid(np.linspace(0, l, 61), np.linspace(0, h, 37), indexing="ij")
    u = first_mode_velocity(x, y, a, g, l, h)
    e = 1e-6
    div = (first_mode_velocity(x + e, y, a, g, l, h)[..., 0] - first_mode_velocity(x - e, y, a, g, l, h)[..., 0]) / (
        2 * e
    ) + (first_mode_velocity(x, y + e, a, g, l, h)[..., 1] - first_mode_velocity(x, y - e, a, g, l, h)[..., 1]) / (
        2 * e
    )
    assert np.abs(div).max() < 1e-6 * a * w1 / l
    assert np.abs(u[0, :, 0]).max() < 1e-15 and np.abs(u[-1, :, 0]).max() < 1e-15  # walls
    assert np.abs(u[:, 0, 1]).max() < 1e-15  # floor
    # the surface rises at the right wall at a ω₁ (η = a sin ω₁t there)
    assert u[-1, -1, 1] == pytest.approx(a * w1, rel=1e-12) and u[0, -1, 1] == pytest.approx(-a * w1, rel=1e-12)
    # the centroid of η = −a cos(πx/l) over a depth h: 2al/(π²h)
    xs = np.linspace(0, l, 200001)
    moment = np.trapezoid(-a * np.cos(np.pi * xs / l) * (xs - l / 2), xs) / (l * h)
    assert moment == pytest.approx(a * centroid_shift_per_amplitude(l, h), rel=1e-8)


def test_fit_recovers_a_damped_sine_in_noise():
    rng = np.random.default_rng(4)
    t = np.arange(0, 4.5, 0.01)
    y = 0.3 + 2e-3 * np.exp(-0.05 * t) * np.sin(6.93 * t + 0.4) + 2e-5 * rng.standard_normal(t.size)
    f = fit_oscillation(t, y, 7.0)
    assert f["omega"] == pytest.approx(6.93, rel=2e-4)
    assert f["decay"] == pytest.approx(0.05, abs=5e-3)
    assert f["amplitude"] == pytest.approx(2e-3, rel=1e-2) and f["offset"] == pytest.approx(0.3, abs=1e-5)


def test_free_oscillation_at_D_002_against_linear_theory():
    """D = 0.02 m (18 × 30 particles), 3 periods: with the MPS gradient on the surface (the default before
    2026-12-22) the mode sits 1.5 % below ω₁ there (1 % at 0.01 m, docs/sloshing.md); the start gives the
    wall the amplitude it was asked for; the default's corrected surface gradient raises the frequency
    above ω₁ (+2 % here, +0.6 % at 0.01 m) and damps it by about 1 % a radian, its tangential part alone
    about half-way."""
    over = {"D": 0.02, "dt": 0.002}
    r = free_oscillation({**over, "surface_gradient": "mps", "hyperviscosity_time": 0}, periods=3)
    assert r["lost"] == 0 and r["rms_residual"] < 0.1
    assert r["omega1"] == pytest.approx(omega1(9.81, 0.6, r["fluid"] * 4e-4 / 0.6), rel=1e-12)
    assert 0.975 < r["omega_ratio"] < 0.995
    assert r["amplitude"] == pytest.approx(0.005, rel=0.1)
    assert abs(r["decay_ratio"]) < 0.02  # hardly damped
    c = free_oscillation(over, periods=3)
    assert c["omega_ratio"] > r["omega_ratio"] + 0.02 and 0.005 < c["decay_ratio"] < 0.03
    tg = free_oscillation({**over, "surface_gradient": "tangential"}, periods=3)  # about half-way to ω₁
    assert r["omega_ratio"] + 0.004 < tg["omega_ratio"] < 1.0


def test_bad_mode_amplitude_and_volume_relaxation_are_one_line_errors():
    with pytest.raises(tm.SceneError, match="mode_amplitude"):
        tm.load_scene("slosh", {"mode_amplitude": "-0.01"})
    with pytest.raises(tm.SceneError, match="volume_relaxation"):
        tm.load_scene("slosh", {"volume_relaxation": "-1"})
    with pytest.raises(tm.SceneError, match="surface_gradient"):
        tm.load_scene("slosh", {"surface_gradient": "bogus"})


def _interior_mean(sim, case):
    keep = (sim.kinds(case) == FLUID) & (sim.free_surface(case) == 0)
    return sim.number_density(case)[keep].mean() / sim.n0


def test_volume_relaxation_restores_the_mean_density_with_its_time_constant():
    """Two still tanks in a batch; case 0's target is moved 1 % below its start after the first step,
    as if the fluid had been compressed by 1 %: it expands back with τ, case 1 stays as it was."""
    tau = 0.1
    scenes = [tm.load_scene("slosh", {"D": 0.03, "dt": 0.002, "X0": 0, "volume_relaxation": tau}) for _ in range(2)]
    sim = tm.Simulation(scenes)
    sim.step(1)
    start = [_interior_mean(sim, c) for c in range(2)]
    term = sim.model.source
    target = term.target.to_numpy()
    target[0] -= 0.01
    term.target.from_numpy(target)
    steps = int(round(2 * tau / sim.dt))
    sim.step(steps)
    expected = 0.01 * (1 - math.exp(-2.0))
    assert start[0] - _interior_mean(sim, 0) == pytest.approx(expected, rel=0.25)
    assert abs(_interior_mean(sim, 1) - start[1]) < 1e-3


@pytest.mark.parametrize("options", [{"volume_relaxation": 0.25, "surface_gradient": "tangential"}])
def test_still_slosh_tank_calms_down_with_the_options(options):
    """As tests/test_still_water_models.py's random-velocity test (X0 = 0, D = 0.02, 5 mm/s RMS, 1.5 s)
    with the volume term and the surface gradient on: still water stays still (RMS below 1 mm/s)."""
    sim = tm.Simulation(tm.load_scene("slosh", {"X0": 0, "D": 0.02, "end_time": 1.5, **options}))
    fl = sim.kind.to_numpy() == FLUID
    v = sim.v.to_numpy()
    v[fl] += np.random.default_rng(0).normal(0, 0.005 / np.sqrt(2), (int(fl.sum()), 2))
    sim.v.from_numpy(v)
    sim.step(1500)
    u = sim.velocities()[sim.kinds() == FLUID]
    assert float(np.sqrt((u * u).sum(1).mean())) < 1e-3
    assert int(sim.lost().sum()) == 0


def test_the_mode_softens_with_its_amplitude_as_second_order_theory_says():
    """At h/l = 0.6 the first mode slows as its amplitude grows (Tadjbakhsh & Keller 1960: −0.11 (ka)²).
    Between wall elevations of 2 D and 4 D (D = 0.02 m, where the particle surface resolves the motion)
    the free oscillation's frequency falls by that theory's shift within 0.4 % of ω₁ (measured: −1.33 %
    against −1.45 %); docs/sloshing.md, "The amplitude it is measured at"."""
    runs = [free_oscillation({"D": 0.02, "dt": 0.002, "mode_amplitude": a}, periods=5) for a in (0.04, 0.08)]
    drop = runs[1]["omega_ratio"] - runs[0]["omega_ratio"]
    theory = standing_wave_frequency_ratio(runs[1]["amplitude"], 0.6, 0.36) - standing_wave_frequency_ratio(
        runs[0]["amplitude"], 0.6, 0.36
    )
    assert drop < -0.01
    assert drop == pytest.approx(theory, abs=0.004)
