"""Closed-form and series results used to validate the MPS solver.

Pure numpy; no Taichi.  Contents:

* linear sloshing theory for a 2D rectangular tank (:func:`omega1`, :func:`omega_m`,
  :func:`wall_elevation_amplitude`, and from rest under the runs' protocol :func:`linear_from_rest`);
* the first mode's frequency at a finite amplitude (:func:`standing_wave_frequency_ratio`);
* hydrostatics (:func:`hydrostatic_pressure`);
* the Martin & Moyce (1952) dam-break scaling (:func:`martin_moyce_scaling`,
  :func:`martin_moyce_unscale`);
* convergence-order estimators (:func:`observed_order`, :func:`richardson_order`,
  :func:`richardson_extrapolate`).

Sloshing geometry and conventions
---------------------------------
The tank has width ``l`` (walls at x = -l/2 and x = +l/2) and still-water depth ``h``
(bed at y = -h, still surface at y = 0).  Only the modes that are antisymmetric in x
are excited by horizontal motion; their wavenumbers are k_m = (2m - 1) pi / l, m = 1, 2, ...
Mode 1 (half a wavelength across the tank) is the fundamental sloshing mode.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "OMEGA1_FORMULAS",
    "omega1",
    "omega_m",
    "first_mode_velocity",
    "centroid_shift_per_amplitude",
    "standing_wave_frequency_ratio",
    "wavenumber_m",
    "wall_elevation_amplitude",
    "linear_from_rest",
    "hydrostatic_pressure",
    "martin_moyce_scaling",
    "martin_moyce_unscale",
    "observed_order",
    "richardson_order",
    "richardson_extrapolate",
]

#: Valid values of ``formula`` in :func:`omega1`.
OMEGA1_FORMULAS = ("linear", "seed")


def _check_positive(**kw):
    for name, v in kw.items():
        if not np.all(np.asarray(v, dtype=float) > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")


def _as_output(x, like):
    """Return a Python float if ``like`` was a scalar, else an ndarray."""
    if np.ndim(like) == 0:
        return float(np.asarray(x).reshape(()))
    return np.asarray(x)


# ---------------------------------------------------------------------------
# Sloshing
# ---------------------------------------------------------------------------


def wavenumber_m(m, l):
    """Wavenumber of the m-th antisymmetric sloshing mode: k_m = (2m - 1) pi / l."""
    m = np.asarray(m)
    if np.any(m < 1):
        raise ValueError("mode number m must be >= 1")
    _check_positive(l=l)
    return (2 * m - 1) * np.pi / l


def omega1(g, l, h, formula="linear"):
    """First natural sloshing frequency [rad/s] of a 2D rectangular tank.

    ``formula="linear"`` (default), linear potential-flow theory::

        omega_1^2 = (pi g / l) tanh(pi h / l)

    i.e. the dispersion relation omega^2 = g k tanh(k h) with k = pi / l (wavelength 2 l).

    ``formula="seed"`` returns the value from the misprinted formula of the original
    study this project reproduces::

        omega_1^2 = (pi g / l) tanh(2 pi h / l)        (WRONG: 2 pi h / l, not pi h / l)

    The misprint always overestimates.  For the slosh tank h / l = 0.6 the ratio is
    tanh(1.2 pi) / tanh(0.6 pi) = 1.046084, i.e. the seed formula is **4.61 % high in
    omega_1^2** and **2.28 % high in omega_1** (sqrt(1.046084) = 1.022782).  With
    g = 9.81 m/s^2, l = 0.6 m, h = 0.36 m: linear omega_1 = 7.00357 rad/s
    (omega_1^2 = 49.0501 s^-2, period 0.89714 s), seed omega_1 = 7.16313 rad/s
    (omega_1^2 = 51.3105 s^-2).

    Parameters
    ----------
    g, l, h : float or array_like
        Gravity, tank width, still-water depth (all > 0).  Broadcast together.
    formula : {"linear", "seed"}

    Returns
    -------
    float or ndarray
        omega_1 in rad/s (not squared).

    Raises
    ------
    ValueError
        If ``formula`` is not one of :data:`OMEGA1_FORMULAS`, or an argument is <= 0.
    """
    if formula not in OMEGA1_FORMULAS:
        raise ValueError(f"unknown formula {formula!r}; valid formulas are {', '.join(map(repr, OMEGA1_FORMULAS))}")
    _check_positive(g=g, l=l, h=h)
    g_, l_, h_ = (np.asarray(v, dtype=float) for v in (g, l, h))
    depth_factor = 1.0 if formula == "linear" else 2.0
    w2 = np.pi * g_ / l_ * np.tanh(depth_factor * np.pi * h_ / l_)
    out = np.sqrt(w2)
    scalar = np.ndim(g) == 0 and np.ndim(l) == 0 and np.ndim(h) == 0
    return float(out) if scalar else out


def omega_m(m, g, l, h):
    """Natural frequency [rad/s] of the m-th antisymmetric sloshing mode (m >= 1)::

        omega_m^2 = g k_m tanh(k_m h),     k_m = (2m - 1) pi / l

    ``omega_m(1, g, l, h) == omega1(g, l, h)``.  ``m`` may be an integer array.
    """
    _check_positive(g=g, h=h)
    k = wavenumber_m(m, l)
    out = np.sqrt(g * k * np.tanh(k * h))
    scalar = all(np.ndim(v) == 0 for v in (m, g, l, h))
    return float(out) if scalar else out


def first_mode_velocity(x, y, amplitude, g, l, h):
    """The velocity (u, v) of the first sloshing mode at the instant its surface is flat, in the scene's
    coordinates (floor from x = 0 to l at y = 0, still surface at y = h). With it the right wall's
    elevation is η(l, t) = a sin ω₁t, η(x, t) = −a cos(kx) sin ω₁t (k = π/l, a = ``amplitude``), from the
    potential φ = −(aω₁/(k sinh kh)) cos(kx) cosh(ky) cos ω₁t (Faltinsen & Timokha, *Sloshing*, 2009, §4.3)::

        u = (aω₁/sinh kh) sin(kx) cosh(ky),   v = −(aω₁/sinh kh) cos(kx) sinh(ky)

    Divergence-free, u = 0 on the walls, v = 0 on the floor: a pure linear mode started from rest shape.
    Returns an (N, 2) array for arrays ``x``, ``y``."""
    _check_positive(g=g, l=l, h=h)
    k = np.pi / l
    c = amplitude * omega1(g, l, h) / np.sinh(k * h)
    x, y = np.asarray(x, float), np.asarray(y, float)
    return np.stack([c * np.sin(k * x) * np.cosh(k * y), -c * np.cos(k * x) * np.sinh(k * y)], axis=-1)


def centroid_shift_per_amplitude(l, h):
    """The fluid's horizontal centroid shift per unit right-wall elevation of the first mode: for
    η = −a cos(πx/l), Δx_c = (1/(lh)) ∫₀ˡ η (x − l/2) dx = 2 a l / (π² h). The centroid is the mean
    of every fluid particle's x, so it reads the mode's amplitude without the surface's roughness."""
    _check_positive(l=l, h=h)
    return 2.0 * l / (np.pi**2 * h)


def standing_wave_frequency_ratio(amplitude, l, h):
    """ω/ω₁ of the first standing wave of wall elevation ``amplitude`` a, to second order in ka
    (Tadjbakhsh & Keller 1960, J. Fluid Mech. 8, 442; k = π/l, T = tanh kh)::

        ω/ω₁ = 1 + (ka)² (9 T⁻⁴ − 12 T⁻² − 3 − 2 T²) / 64

    The coefficient is −1/8 in deep water and changes sign at kh = 1.058 (h/l = 0.337): deeper tanks
    slosh slower as the amplitude grows (a soft spring), shallower ones faster. A model's free
    oscillation at amplitude a reads this shift on top of its own frequency error."""
    _check_positive(l=l, h=h)
    k = np.pi / l
    T2 = np.tanh(k * h) ** 2
    coef = (9.0 / T2**2 - 12.0 / T2 - 3.0 - 2.0 * T2) / 64.0
    out = 1.0 + (k * np.asarray(amplitude, float)) ** 2 * coef
    return float(out) if np.ndim(amplitude) == 0 else out


# Bernoulli numbers B_2, B_4, ..., B_16 for the Euler-Maclaurin tail of the Hurwitz zeta.
_BERNOULLI_2K = (
    1.0 / 6.0,
    -1.0 / 30.0,
    1.0 / 42.0,
    -1.0 / 30.0,
    5.0 / 66.0,
    -691.0 / 2730.0,
    7.0 / 6.0,
    -3617.0 / 510.0,
)


def _hurwitz_zeta(s, a):
    """Hurwitz zeta  zeta(s, a) = sum_{n>=0} (a + n)^-s  for real s > 1, a > 0.

    Euler-Maclaurin with 16 explicit terms and 8 Bernoulli corrections; accurate to
    ~1e-15 relative for the s <= 60, a >= 0.5 used here.
    """
    s = float(s)
    N = 16 + int(2 * s)  # shift so that (s + 2K) / (2 pi (a + N)) is small
    n = np.arange(N, dtype=float)
    head = np.sum((a + n) ** (-s))
    b = a + N
    tail = b ** (1.0 - s) / (s - 1.0) + 0.5 * b ** (-s)
    rising = s  # s (s+1) ... (s + 2k - 2)
    fact = 2.0  # (2k)!
    for k, B in enumerate(_BERNOULLI_2K, start=1):
        if k > 1:
            rising *= (s + 2 * k - 3) * (s + 2 * k - 2)
            fact *= (2 * k - 1) * (2 * k)
        tail += B / fact * rising * b ** (-s - 2 * k + 1)
    return head + tail


def wall_elevation_amplitude(omega, X0, g, l, h, n_modes=None, tol=1e-12):
    """Steady-state linear free-surface elevation amplitude at the wall x = +l/2.

    The tank is displaced horizontally, X(t) = X0 cos(omega t).  In the tank frame the
    fluid feels the body force f(t) = -X''(t) = X0 omega^2 cos(omega t) along +x, and
    the linear steady state is eta(+l/2, t) = A(omega) cos(omega t) with::

        A(omega) = X0 omega^2 sum_{m>=1} 4 tanh(k_m h) / (l k_m (omega_m^2 - omega^2)),

        k_m = (2m - 1) pi / l,   omega_m^2 = g k_m tanh(k_m h).

    Derivation (linear potential flow in the tank frame, phi = velocity potential):
    the free-surface conditions g eta = -phi_t + f x and eta_t = phi_y (y = 0) give
    phi_tt + g phi_y = f'(t) x.  Expanding x = sum_m b_m sin(k_m x) on [-l/2, l/2],
    b_m = 4 (-1)^(m+1) / (l k_m^2), and phi = sum_m a_m(t) sin(k_m x)
    cosh(k_m (y+h)) / cosh(k_m h) gives a_m'' + omega_m^2 a_m = b_m f'(t).  The periodic
    solution gives eta = (f / g) sum_m b_m sin(k_m x) omega_m^2 / (omega_m^2 - omega^2);
    at x = l/2, sin(k_m l/2) = (-1)^(m+1) and omega_m^2 / g = k_m tanh(k_m h), which
    is the series above.

    Sign convention: A > 0 means the wall at +l/2 is high while the tank is at its
    +x extreme (X = +X0, where the tank is decelerating, so the water piles up at
    +l/2).  Below omega_1 the response is in phase (A > 0).  All modal weights
    4 tanh(k_m h) / (l k_m) are positive, so at every omega_m A jumps from +inf (just
    below) to -inf (just above): anti-phase just above omega_1.  Between consecutive
    resonances A rises monotonically through zero (a frequency at which the wall is a
    node of the forced response).
    For a physical amplitude use ``abs(wall_elevation_amplitude(...))``, e.g.
    ``np.abs(wall_elevation_amplitude(w, X0, g, l, h))`` for a response curve.

    Quasi-static limit: since sum_m 4 / (l g k_m^2) = (4 l / (g pi^2)) sum_m 1/(2m-1)^2
    = l / (2 g), A(omega) -> X0 omega^2 l / (2 g) as omega -> 0, which is the tilted
    surface of slope f / g evaluated at x = l/2.

    Parameters
    ----------
    omega : float or array_like
        Forcing angular frequency [rad/s]; array in -> array out (same shape).
    X0 : float
        Displacement amplitude of the tank [m] (sign carries through).
    g, l, h : float
        Gravity, tank width, still-water depth (> 0).
    n_modes : int, optional
        If given, return the plain partial sum over m = 1..n_modes (no tail correction;
        its truncation error decays only like 1/n_modes, so this is for convergence
        studies).  If None (default), the series is summed to relative accuracy
        ``tol``: an explicit sum over the first M modes, with M large enough that
        tanh(k_m h) = 1 to double precision (k_M h >= 20) and omega^2 <= 0.1 g k_m for
        m > M, plus the tail m > M summed analytically by expanding
        1 / (g k_m - omega^2) in powers of omega^2 / (g k_m) and using Hurwitz zeta
        sums of (2m - 1)^-s.  (Summing terms "until they are < tol |sum|" would need
        ~1e6 modes per frequency because the terms decay only like 1/m^2.)
    tol : float
        Relative accuracy of the auto summation (ignored if ``n_modes`` is given).

    Returns
    -------
    float or ndarray
        Signed amplitude A(omega) [m].  At omega exactly equal to some omega_m the
        result is +-inf or nan (resonance of the inviscid linear model).
    """
    _check_positive(g=g, l=l, h=h)
    if not (tol > 0):
        raise ValueError("tol must be > 0")
    w = np.asarray(omega, dtype=float)
    w2 = (w * w).reshape(-1)
    g = float(g)
    l = float(l)
    h = float(h)

    if n_modes is not None:
        n_modes = int(n_modes)
        if n_modes < 1:
            raise ValueError("n_modes must be >= 1")
        M = n_modes
    else:
        w2max = float(np.max(w2)) if w2.size else 0.0
        k_needed = max(20.0 / h, 10.0 * w2max / g)
        # k_{M+1} = (2M + 1) pi / l >= k_needed
        M = max(16, int(math.ceil((k_needed * l / math.pi - 1.0) / 2.0)) + 1)

    total = np.zeros_like(w2)
    # explicit modes, in blocks to bound memory for long omega arrays
    block = max(1, 2_000_000 // max(1, w2.size))
    with np.errstate(divide="ignore", invalid="ignore"):
        for m0 in range(1, M + 1, block):
            m = np.arange(m0, min(M, m0 + block - 1) + 1, dtype=float)
            k = (2.0 * m - 1.0) * np.pi / l
            th = np.tanh(k * h)
            wm2 = g * k * th
            terms = 4.0 * th / (l * k) / (wm2[None, :] - w2[:, None])
            total += terms.sum(axis=1)

    if n_modes is None:
        # tail m > M with tanh = 1:  term = 4/(l g k^2) * sum_j q^j,  q = omega^2/(g k)
        # sum_{m>M} k_m^-s = (l/pi)^s sum_{m>M} (2m-1)^-s = (l/(2 pi))^s zeta(s, M + 1/2)
        qmax = (float(np.max(w2)) if w2.size else 0.0) / (g * (2 * M + 1) * math.pi / l)
        if qmax > 0:
            J = int(math.ceil(math.log(tol * (1 - qmax)) / math.log(qmax)))
            J = min(max(J, 0), 200)
        else:
            J = 0
        tail = np.zeros_like(w2)
        c = l / (2.0 * math.pi)
        for j in range(J + 1):
            s = 2 + j
            zs = c**s * _hurwitz_zeta(s, M + 0.5)
            tail += (w2 / g) ** j * zs
        total += 4.0 / (l * g) * tail

    with np.errstate(invalid="ignore"):  # X0 = 0 at resonance: 0 x inf is no response, not NaN
        A = np.where(float(X0) == 0, 0.0, float(X0) * w2 * total)
    A = A.reshape(w.shape)
    return float(A) if np.ndim(omega) == 0 else A


# ---------------------------------------------------------------------------
# Hydrostatics
# ---------------------------------------------------------------------------


def roll_wall_elevation_amplitude(omega, theta0, g, l, h, pivot_height, n_modes=2000):
    """Steady-state linear elevation amplitude at the wall x = +l/2 (tank frame) of a tank rolled as
    θ(t) = θ₀ cos ωt [rad] about a pivot ``pivot_height`` above the still surface, on the tank's
    centre line (a pivot off the centre line adds a heave, which does not force the odd modes)::

        A(ω) = −θ₀ Σ_m (g − ω² S_m) 4 tanh(k_m h) / (l k_m (ω_m² − ω²)),
        S_m = pivot_height + (2/k_m) tanh(k_m h/2),   k_m = (2m − 1) π / l.

    Derivation (linear potential flow in the inertial frame, tank-fixed coordinates, z = 0 the still
    surface; Faltinsen & Timokha, *Sloshing*, 2009, ch. 5, for the method): φ = θ̇ Ψ + Σ R_m ψ_m with Ψ
    the rigid tank's Stokes–Joukowski potential, Ψ = pivot_height·x − xz + Σ_m c_m cos_m(x)
    sinh(k_m(z + h/2))/(k_m cosh(k_m h/2)), c_m the coefficients of 2x; the surface, tilted by θx in the
    inertial frame, gives the modal equation β_m'' + ω_m² β_m = −(4/(l k_m²))(ω_m²/g)(g θ + S_m θ''):
    a sway of acceleration −(gθ + S_m θ'') per mode. Quasi-static (ω → 0): A = −θ₀ l/2, the surface level
    in the inertial frame. Sign as :func:`wall_elevation_amplitude` (A > 0: the wall at +l/2 is high
    while θ = +θ₀, the tank turned anticlockwise)."""
    _check_positive(l=l, h=h, g=g)
    m = np.arange(1, int(n_modes) + 1, dtype=float)
    k = (2 * m - 1) * np.pi / l
    th = np.tanh(k * h)
    wm2 = g * k * th
    w2 = np.asarray(omega, float)[..., None] ** 2
    S = pivot_height + 2 * np.tanh(0.5 * k * h) / k
    A = -theta0 * np.sum((g - w2 * S) * 4 * th / (l * k * (wm2 - w2)), axis=-1)
    return float(A) if np.ndim(omega) == 0 else A


def linear_from_rest(t, omega, X0, g, l, h, n_modes=256):
    """Linear wall elevation η(+l/2, t) of the tank shaken as X = X₀ cos ωt from rest (η = 0, u = 0 at
    t = 0), without damping:  η = Σ_m A_m (cos ωt − cos ω_m t),  A_m the m-th term of the steady
    series of :func:`wall_elevation_amplitude` (Σ_m A_m = A(ω)). Evaluated as
    C_m · 2 sin((ω+ω_m)t/2)/(ω_m+ω) · sin((ω_m−ω)t/2)/(ω_m−ω), finite at resonance (where it grows
    like t/2); the first ``n_modes`` modes (the rest is below 1e-3 X₀ω²l/(2g)).

    This is linear theory under the protocol of the runs (and of the study), which start from rest:
    the free modes never decay and the record beats, so its mean crest differs from A(ω) (off
    resonance it is some 1.2–1.5 times larger over 20 s). Apply :func:`taichi_mps.output.sloshing.crest_amplitude` to it for
    the like-for-like A*."""
    t = np.asarray(t, float)
    m = np.arange(1, int(n_modes) + 1, dtype=float)
    k = (2 * m - 1) * np.pi / l
    th = np.tanh(k * h)
    wm = np.sqrt(g * k * th)
    cm = X0 * omega**2 * 4 * th / (l * k)
    tt = t[:, None]
    fast = 2 * np.sin(0.5 * (omega + wm) * tt) / (wm + omega)
    slow = 0.5 * tt * np.sinc((wm - omega) * tt / (2 * np.pi))  # sin((wm−ω)t/2)/(wm−ω)
    return (fast * slow) @ cm


def hydrostatic_pressure(y, H, rho, g):
    """Hydrostatic pressure at height ``y`` below a free surface at height ``H``::

        p(y) = rho g (H - y)   for y <= H,      p(y) = 0   for y > H

    (gauge pressure, zero at and above the free surface).  ``y`` may be an array;
    scalar in -> float out.
    """
    y_ = np.asarray(y, dtype=float)
    p = rho * g * np.clip(H - y_, 0.0, None)
    return _as_output(p, y)


# ---------------------------------------------------------------------------
# Dam-break scaling
# ---------------------------------------------------------------------------


def martin_moyce_scaling(t, x, L, g):
    """Martin & Moyce (1952) dimensionless dam-break variables for a column of width L::

        T = t sqrt(2 g / L),      Z = x / L

    (for a column of height 2L, n^2 = 2, T = n t sqrt(g/L)).  ``x`` is the front
    position measured from the wall behind the column, so Z = 1 at T = 0.

    Returns
    -------
    (T, Z) : tuple of float or ndarray
    """
    _check_positive(L=L, g=g)
    T = np.asarray(t, dtype=float) * math.sqrt(2.0 * g / L)
    Z = np.asarray(x, dtype=float) / L
    return _as_output(T, t), _as_output(Z, x)


def martin_moyce_unscale(T, Z, L, g):
    """Inverse of :func:`martin_moyce_scaling`:  t = T / sqrt(2 g / L),  x = Z L."""
    _check_positive(L=L, g=g)
    t = np.asarray(T, dtype=float) / math.sqrt(2.0 * g / L)
    x = np.asarray(Z, dtype=float) * L
    return _as_output(t, T), _as_output(x, Z)


# ---------------------------------------------------------------------------
# Convergence orders
# ---------------------------------------------------------------------------


def observed_order(h, err):
    """Observed convergence order p from errors ``err`` at spacings ``h``.

    Least-squares fit of  log|err| = p log h + log C  (err ~ C h^p); returns p, the
    log-log slope.  Needs at least two distinct spacings; all h must be > 0 and all
    err non-zero (the absolute value of err is used).

    Returns
    -------
    float
    """
    h = np.asarray(h, dtype=float).ravel()
    e = np.abs(np.asarray(err, dtype=float).ravel())
    if h.size != e.size:
        raise ValueError(f"h and err differ in length ({h.size} vs {e.size})")
    if h.size < 2 or np.unique(h).size < 2:
        raise ValueError("need at least two distinct spacings h")
    if np.any(h <= 0) or not np.all(np.isfinite(h)):
        raise ValueError("spacings h must be finite and > 0")
    if np.any(e == 0) or not np.all(np.isfinite(e)):
        raise ValueError("errors must be finite and non-zero")
    slope, _ = np.polyfit(np.log(h), np.log(e), 1)
    return float(slope)


def richardson_order(f_coarse, f_mid, f_fine, ratio):
    """Observed order from three solutions at spacings r^2 h, r h, h (``ratio`` = r > 1)::

        p = ln( (f_coarse - f_mid) / (f_mid - f_fine) ) / ln r

    Elementwise for arrays.  Where the two differences have opposite signs
    (oscillatory convergence) or either is zero, p is undefined and nan is returned.
    """
    if not ratio > 1:
        raise ValueError("ratio must be > 1 (spacing of coarse / spacing of finer)")
    fc, fm, ff = (np.asarray(v, dtype=float) for v in (f_coarse, f_mid, f_fine))
    d1 = fc - fm
    d2 = fm - ff
    with np.errstate(divide="ignore", invalid="ignore"):
        q = d1 / d2
        p = np.where((q > 0) & np.isfinite(q), np.log(np.where(q > 0, q, 1.0)), np.nan) / math.log(ratio)
    scalar = all(np.ndim(v) == 0 for v in (f_coarse, f_mid, f_fine))
    return float(p) if scalar else p


def richardson_extrapolate(f_mid, f_fine, ratio, p):
    """Richardson extrapolation to zero spacing::

        f_0 = f_fine + (f_fine - f_mid) / (r^p - 1)

    from solutions at spacings r h (``f_mid``) and h (``f_fine``) of order ``p``.
    """
    if not ratio > 1:
        raise ValueError("ratio must be > 1")
    fm, ff = np.asarray(f_mid, dtype=float), np.asarray(f_fine, dtype=float)
    out = ff + (ff - fm) / (ratio**p - 1.0)
    scalar = np.ndim(f_mid) == 0 and np.ndim(f_fine) == 0
    return float(out) if scalar else out
