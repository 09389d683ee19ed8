"""Tests of taichi_mps.theory (sloshing, hydrostatics, scaling, convergence orders) and
taichi_mps.reference (shipped dam-break front data).  Pure numpy, no Taichi."""

import math

import numpy as np
import pytest

from taichi_mps import theory
from taichi_mps.studies import reference
from taichi_mps.studies.reference import front_differences, front_max_abs, front_rms, load_front
from taichi_mps.theory import (
    hydrostatic_pressure,
    martin_moyce_scaling,
    martin_moyce_unscale,
    observed_order,
    omega1,
    omega_m,
    richardson_extrapolate,
    richardson_order,
    wall_elevation_amplitude,
)

G, L_TANK, H_TANK, X0 = 9.81, 0.6, 0.36, 0.01


def _tanh_by_hand(x):
    e = math.exp(2.0 * x)
    return (e - 1.0) / (e + 1.0)


def _amplitude_independent(omega, X0, g, l, h, N=20000):
    """Independent summation: N explicit modes + midpoint-rule integral of the tail
    (tanh = 1): sum_{m>N} 4/(l k (g k - w^2)) ~ -(2/(pi w^2)) ln(1 - w^2/(g k_a)),
    k_a = 2 N pi / l (the wavenumber at m = N + 1/2); error O(1/N^2) relative."""
    m = np.arange(1, N + 1, dtype=float)
    k = (2 * m - 1) * np.pi / l
    t = np.tanh(k * h)
    s = np.sum(4 * t / (l * k * (g * k * t - omega**2)))
    ka = 2 * N * np.pi / l
    tail = -(2.0 / (np.pi * omega**2)) * math.log1p(-(omega**2) / (g * ka))
    return X0 * omega**2 * (s + tail)


# ---------------------------------------------------------------- natural frequencies


def test_omega1_slosh_tank_against_hand_calculation():
    # hand calculation: k = pi/l (wavelength 2l); w^2 = g k tanh(k h)
    k = math.pi / L_TANK
    w_lin = math.sqrt(G * k * _tanh_by_hand(k * H_TANK))
    w_seed = math.sqrt(G * k * _tanh_by_hand(2 * k * H_TANK))
    assert omega1(G, L_TANK, H_TANK) == pytest.approx(w_lin, rel=1e-13)
    assert omega1(G, L_TANK, H_TANK, formula="seed") == pytest.approx(w_seed, rel=1e-13)
    # the numbers quoted in the docstring
    assert omega1(G, L_TANK, H_TANK) == pytest.approx(7.003575, abs=2e-6)
    assert omega1(G, L_TANK, H_TANK) ** 2 == pytest.approx(49.0501, abs=1e-4)
    assert 2 * math.pi / omega1(G, L_TANK, H_TANK) == pytest.approx(0.89714, abs=1e-5)
    assert omega1(G, L_TANK, H_TANK, formula="seed") == pytest.approx(7.163133, abs=2e-6)
    # omega_m(1) is omega_1; higher modes are k_m = (2m-1) pi / l
    assert omega_m(1, G, L_TANK, H_TANK) == pytest.approx(w_lin, rel=1e-14)
    k3 = 5 * math.pi / L_TANK
    assert omega_m(3, G, L_TANK, H_TANK) == pytest.approx(math.sqrt(G * k3 * _tanh_by_hand(k3 * H_TANK)), rel=1e-13)
    assert np.all(np.diff(omega_m(np.arange(1, 6), G, L_TANK, H_TANK)) > 0)


def test_seed_formula_ratio_for_h_over_l_0p6():
    r2 = (omega1(G, L_TANK, H_TANK, "seed") / omega1(G, L_TANK, H_TANK)) ** 2
    assert r2 == pytest.approx(math.tanh(1.2 * math.pi) / math.tanh(0.6 * math.pi), rel=1e-13)
    assert r2 == pytest.approx(1.046084, abs=1e-6)  # 4.61 % high in omega_1^2 ...
    assert math.sqrt(r2) == pytest.approx(1.022782, abs=1e-6)  # ... 2.28 % high in omega_1
    # depends on h/l only
    assert (omega1(3.0, 2.0, 1.2, "seed") / omega1(3.0, 2.0, 1.2)) ** 2 == pytest.approx(r2, rel=1e-13)
    doc = omega1.__doc__
    assert "4.61 %" in doc and "2.28 %" in doc


def test_omega1_rejects_unknown_formula_and_bad_input():
    with pytest.raises(ValueError) as exc:
        omega1(G, L_TANK, H_TANK, formula="nonlinear")
    assert "'linear'" in str(exc.value) and "'seed'" in str(exc.value)
    with pytest.raises(ValueError):
        omega1(G, -1.0, H_TANK)
    with pytest.raises(ValueError):
        omega_m(0, G, L_TANK, H_TANK)


# ---------------------------------------------------------------- forced sloshing


@pytest.mark.parametrize("frac", [1e-4, 1e-3])
def test_wall_amplitude_quasi_static_limit(frac):
    w = frac * omega1(G, L_TANK, H_TANK)
    A = wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK)
    assert isinstance(A, float)
    assert A == pytest.approx(X0 * w**2 * L_TANK / (2 * G), rel=1e-6)


def test_wall_amplitude_static_series_identity():
    # sum 4/(l g k_m^2) = l/(2g): the ratio A / (X0 w^2 l / 2g) -> 1 at w -> 0 for any depth
    for h in (0.05, 0.36, 3.0):
        w = 1e-5 * omega1(G, L_TANK, h)
        ratio = wall_elevation_amplitude(w, X0, G, L_TANK, h) / (X0 * w**2 * L_TANK / (2 * G))
        assert abs(ratio - 1) < 1e-8


@pytest.mark.parametrize("frac", [0.3, 0.9, 0.999, 1.001, 1.5, 2.1, 5.0, 20.0])
def test_wall_amplitude_auto_sum_matches_independent_summation(frac):
    w = frac * omega1(G, L_TANK, H_TANK)
    A = wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK)
    assert A == pytest.approx(_amplitude_independent(w, X0, G, L_TANK, H_TANK), rel=1e-9)


def test_wall_amplitude_converges_in_modes():
    w = 0.5 * omega1(G, L_TANK, H_TANK)
    A = wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK)
    Ns = np.array([10, 20, 40, 80, 160, 320])
    errs = np.array([abs(wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK, n_modes=n) - A) for n in Ns])
    assert np.all(np.diff(errs) < 0)
    # terms decay like 1/m^2, so the truncation error decays like 1/N
    assert observed_order(1.0 / Ns, errs) == pytest.approx(1.0, abs=0.05)
    # and tol is honoured: a loose tol is close, but not identical
    A_loose = wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK, tol=1e-4)
    assert A_loose == pytest.approx(A, rel=1e-4)
    # all terms share a sign below omega_1, so partial sums increase monotonically towards A
    partial = [wall_elevation_amplitude(w, X0, G, L_TANK, H_TANK, n_modes=n) for n in Ns]
    assert np.all(np.diff(partial) > 0) and partial[-1] < A


def test_wall_amplitude_diverges_and_changes_sign_at_omega1():
    w1 = omega1(G, L_TANK, H_TANK)
    k1 = math.pi / L_TANK
    residue = X0 * w1**2 * 4 * math.tanh(k1 * H_TANK) / (L_TANK * k1)
    prev = 0.0
    for eps in (1e-2, 1e-3, 1e-4, 1e-5):
        below = wall_elevation_amplitude(w1 * (1 - eps), X0, G, L_TANK, H_TANK)
        above = wall_elevation_amplitude(w1 * (1 + eps), X0, G, L_TANK, H_TANK)
        assert below > 0 > above
        assert abs(below) > 10 * X0 and abs(below) > prev
        prev = abs(below)
        # near resonance A ~ residue / (w1^2 - w^2)
        for w, a in ((w1 * (1 - eps), below), (w1 * (1 + eps), above)):
            assert a * (w1**2 - w**2) == pytest.approx(residue, rel=5 * eps + 1e-6)
    # every resonance goes +inf -> -inf (all modal weights are positive), so between
    # omega_1 and omega_2 A climbs back through zero (the wall becomes a node)
    w2 = omega_m(2, G, L_TANK, H_TANK)
    assert wall_elevation_amplitude(w2 * 0.999, X0, G, L_TANK, H_TANK) > 0
    assert wall_elevation_amplitude(w2 * 1.001, X0, G, L_TANK, H_TANK) < 0
    between = wall_elevation_amplitude(np.linspace(w1 * 1.001, w2 * 0.999, 2001), X0, G, L_TANK, H_TANK)
    assert np.all(np.diff(between) > 0) and between[0] < 0 < between[-1]
    # sign follows X0
    assert wall_elevation_amplitude(0.5 * w1, -X0, G, L_TANK, H_TANK) == pytest.approx(
        -wall_elevation_amplitude(0.5 * w1, X0, G, L_TANK, H_TANK), rel=1e-15
    )


def test_hurwitz_zeta_helper_used_for_the_mode_tail():
    hz = theory._hurwitz_zeta
    assert hz(2, 0.5) == pytest.approx(math.pi**2 / 2, rel=1e-14)  # 4 sum 1/(2m-1)^2
    assert hz(4, 1.0) == pytest.approx(math.pi**4 / 90, rel=1e-14)
    assert hz(3, 1.0) == pytest.approx(1.2020569031595942, rel=1e-14)  # Apery
    n = np.arange(200000, dtype=float)
    assert hz(7, 20.5) == pytest.approx(np.sum((20.5 + n) ** -7.0), rel=1e-13)


def test_wall_amplitude_vectorised():
    w1 = omega1(G, L_TANK, H_TANK)
    ws = np.array([[0.2, 0.7], [1.3, 3.0]]) * w1
    A = wall_elevation_amplitude(ws, X0, G, L_TANK, H_TANK)
    assert isinstance(A, np.ndarray) and A.shape == ws.shape
    scalars = np.array([[wall_elevation_amplitude(float(w), X0, G, L_TANK, H_TANK) for w in row] for row in ws])
    np.testing.assert_allclose(A, scalars, rtol=1e-12)
    A_n = wall_elevation_amplitude(ws, X0, G, L_TANK, H_TANK, n_modes=7)
    assert A_n.shape == ws.shape
    with pytest.raises(ValueError):
        wall_elevation_amplitude(ws, X0, G, L_TANK, H_TANK, n_modes=0)


# ---------------------------------------------------------------- hydrostatics, scaling


def test_hydrostatic_pressure():
    rho, H = 1000.0, 0.5
    assert hydrostatic_pressure(0.0, H, rho, G) == pytest.approx(1000 * 9.81 * 0.5)
    assert hydrostatic_pressure(0.2, H, rho, G) == pytest.approx(1000 * 9.81 * 0.3)
    assert hydrostatic_pressure(H, H, rho, G) == 0.0
    assert hydrostatic_pressure(0.7, H, rho, G) == 0.0
    y = np.linspace(-0.1, 1.0, 12)
    p = hydrostatic_pressure(y, H, rho, G)
    assert p.shape == y.shape and np.all(p >= 0) and np.all(np.diff(p) <= 0)
    np.testing.assert_allclose(p, np.where(y < H, rho * G * (H - y), 0.0), rtol=1e-14)


def test_martin_moyce_scaling():
    L, g = 0.146, 9.81
    T, Z = martin_moyce_scaling(0.1, 0.292, L, g)
    assert T == pytest.approx(0.1 * math.sqrt(2 * 9.81 / 0.146))
    assert Z == pytest.approx(2.0)
    t = np.linspace(0, 0.5, 6)
    x = np.linspace(L, 4 * L, 6)
    T, Z = martin_moyce_scaling(t, x, L, g)
    t2, x2 = martin_moyce_unscale(T, Z, L, g)
    np.testing.assert_allclose(t2, t, rtol=1e-14)
    np.testing.assert_allclose(x2, x, rtol=1e-14)
    assert Z[0] == pytest.approx(1.0)


# ---------------------------------------------------------------- reference data


@pytest.mark.parametrize(
    "name, first_word, n",
    [
        ("martin_moyce", "Martin & Moyce", 15),
        ("koshizuka_oka_mps", "openmps", 70),
        ("koshizuka_experiment", "openmps", 9),
    ],
)
def test_load_front(name, first_word, n):
    d = load_front(name)
    assert d.name == name and d.file == reference.FRONT_FILES[name]
    assert d.provenance.startswith(first_word) and not d.provenance.startswith("#")
    assert d.T.dtype == float and d.Z.dtype == float and d.T.shape == d.Z.shape == (n,)
    assert np.all(np.diff(d.T) > 0) and np.all(np.diff(d.Z) > 0)  # the front only advances
    assert d.T[0] < 0.5 and 2.9 < d.T[-1] < 3.5
    assert abs(d.Z[0] - 1.0) < 0.15 and 3.5 < d.Z[-1] < 4.2  # starts at the column face, Z = 1


def test_load_front_unknown_name():
    with pytest.raises(ValueError) as exc:
        load_front("ritter")
    for valid in reference.FRONT_FILES:
        assert valid in str(exc.value)


def test_original_mps_runs_ahead_of_martin_moyce():
    ko, mm = load_front("koshizuka_oka_mps"), load_front("martin_moyce")
    rms = front_rms(ko.T, ko.Z, mm)
    assert rms == pytest.approx(0.29, abs=0.03)
    assert rms == pytest.approx(0.2904, abs=1e-4)
    T_used, dZ = front_differences(ko.T, ko.Z, mm)
    # 13 M&M points with T <= 3; the one at T = 2.98 is beyond the last MPS point (2.946)
    assert T_used.size == 12 and T_used[-1] == 2.83
    assert np.all(dZ[(T_used >= 1) & (T_used <= 3)] > 0.2)
    assert front_max_abs(ko.T, ko.Z, mm) == pytest.approx(np.max(np.abs(dZ)))


def test_front_rms_definition():
    Tr = np.array([0.5, 1.0, 2.0, 3.0, 4.0])
    Zr = np.array([1.0, 1.5, 2.0, 3.0, 4.0])
    Ts = np.array([0.0, 1.0, 2.0, 2.5])  # covers 0.5..2.0 only; 3.0 and 4.0 skipped
    Zs = np.array([1.0, 1.7, 2.4, 2.5])
    # interp at 0.5 -> 1.35 (dZ 0.35), 1.0 -> 1.7 (0.2), 2.0 -> 2.4 (0.4)
    expected = math.sqrt((0.35**2 + 0.2**2 + 0.4**2) / 3)
    assert front_rms(Ts, Zs, (Tr, Zr)) == pytest.approx(expected, rel=1e-12)
    assert front_max_abs(Ts, Zs, (Tr, Zr)) == pytest.approx(0.4)
    # T_max drops the T = 2.0 point
    assert front_rms(Ts, Zs, (Tr, Zr), T_max=1.5) == pytest.approx(math.sqrt((0.35**2 + 0.2**2) / 2))
    # a reference against itself: zero; shifted by c: c
    mm = load_front("martin_moyce")
    assert front_rms(mm.T, mm.Z, mm) == 0.0
    assert front_rms(mm.T, mm.Z + 0.1, "martin_moyce") == pytest.approx(0.1, rel=1e-12)
    with pytest.raises(ValueError):
        front_rms(np.array([5.0, 6.0]), np.array([1.0, 2.0]), mm)  # no overlap
    with pytest.raises(ValueError):
        front_rms(np.array([1.0, 0.5]), np.array([1.0, 2.0]), mm)  # not increasing


# ---------------------------------------------------------------- convergence orders


def test_observed_order():
    h = np.array([0.04, 0.02, 0.01, 0.005])
    assert observed_order(h, 3.7 * h**2) == pytest.approx(2.0, abs=1e-12)
    assert observed_order(h, -0.2 * h) == pytest.approx(1.0, abs=1e-12)
    noisy = 3.7 * h**2 * np.array([1.05, 0.97, 1.02, 0.99])
    assert observed_order(h, noisy) == pytest.approx(2.0, abs=0.1)
    with pytest.raises(ValueError):
        observed_order([0.1], [0.01])
    with pytest.raises(ValueError):
        observed_order([0.1, 0.05], [0.01, 0.0])


def test_richardson():
    f0, C, r, h = 2.5, 0.8, 2.0, 0.01
    f = [f0 + C * (hh) ** 2 for hh in (r * r * h, r * h, h)]
    assert richardson_order(*f, ratio=r) == pytest.approx(2.0, abs=1e-9)
    assert richardson_extrapolate(f[1], f[2], r, 2.0) == pytest.approx(f0, rel=1e-12)
    g3 = [f0 + C * hh for hh in (9 * h, 3 * h, h)]
    assert richardson_order(*g3, ratio=3.0) == pytest.approx(1.0, abs=1e-9)
    # oscillatory convergence: undefined
    assert math.isnan(richardson_order(1.0, 0.5, 0.7, 2.0))
    # elementwise: a second-order and a first-order quantity side by side
    hs = (r * r * h, r * h, h)
    arr = richardson_order(*[np.array([f0 + C * hh**2, f0 + C * hh]) for hh in hs], ratio=r)
    np.testing.assert_allclose(arr, [2.0, 1.0], atol=1e-9)
    with pytest.raises(ValueError):
        richardson_order(*f, ratio=1.0)


def test_standing_wave_frequency_shift_deep_critical_and_the_study_tank():
    """Tadjbakhsh & Keller's second-order shift: −(ka)²/8 in deep water, none at kh = 1.058 (h/l = 0.337),
    −0.112 (ka)² in the study's tank (h/l = 0.6), and softening with amplitude there."""
    l = 0.6
    k = math.pi / l
    a = 0.01
    deep = theory.standing_wave_frequency_ratio(a, l, 100.0)
    assert deep - 1 == pytest.approx(-((k * a) ** 2) / 8, rel=1e-6)
    critical = (theory.standing_wave_frequency_ratio(a, l, 1.058 / k) - 1) / (k * a) ** 2
    assert abs(critical) < 2e-3  # the coefficient, against −0.125 in deep water
    study = theory.standing_wave_frequency_ratio(np.array([0.02, 0.04]), l, 0.36)
    assert (study - 1) / (k * np.array([0.02, 0.04])) ** 2 == pytest.approx(-0.1118, abs=5e-4)
    assert theory.standing_wave_frequency_ratio(a, l, 0.1) > 1  # shallow: a hard spring
