"""The dam-break column's first instant against potential flow: the acceleration field at t = 0+.

At the instant the gate goes, the water is at rest and incompressible, so its pressure solves
Laplace's equation with P = 0 on the free surfaces (top y = h, face x = a) and the rigid-wall
conditions ∂P/∂x = 0 at the back wall (x = 0) and ∂P/∂y = −ρg on the floor (y = 0) (Penney & Thornhill
1952; the t = 0 field of the dam-break problem). With P = ρg(h − y) + Q and k_n = (n + ½)π/h,

    Q = −(2ρg/h) Σ_n cosh(k_n x) cos(k_n y) / (k_n² cosh(k_n a)),

so the acceleration a = −∇P/ρ − g ŷ is

    a_x =  (2g/h) Σ_n sinh(k_n x) cos(k_n y) / (k_n cosh(k_n a)),
    a_y = −(2g/h) Σ_n cosh(k_n x) sin(k_n y) / (k_n cosh(k_n a)).

The top of the column at the back wall falls at 0.89 g (a = h/2), the face is pushed out at up to
several g near the floor. A model's first steps give its own field (the velocity over the elapsed
time over the first instants): how well a free-surface particle feels the pressure's slope is read off directly — the
residual column of Martin & Moyce (Table 6) is this acceleration, integrated. Pure numpy but
:func:`run`.
"""

from __future__ import annotations

import math

import numpy as np

#: the window over which the model's acceleration is read, as t sqrt(g/a): after the first steps' start-up
#: (the velocity's change over the window over its length), before the column has moved (< 0.4 % of a)
PROBE_TAU = (0.02, 0.08)
#: the series' terms: the face particles (half a spacing inside) need ~h/D of them; more converge
TERMS = 4000


def exact_acceleration(x, y, a, h, g=9.81, terms=TERMS):
    """(a_x, a_y) [m/s²] of the potential-flow field at t = 0+ at points (x, y) inside the column
    0 ≤ x ≤ a, 0 ≤ y ≤ h (back wall at x = 0, floor at y = 0)."""
    x = np.asarray(x, float)[:, None]
    y = np.asarray(y, float)[:, None]
    k = ((np.arange(terms) + 0.5) * math.pi / h)[None, :]
    # cosh(kx)/cosh(ka) and sinh(kx)/cosh(ka) without overflow
    e = np.exp(k * (x - a)) / (1.0 + np.exp(-2.0 * k * a))
    ch, sh = e * (1.0 + np.exp(-2.0 * k * x)), e * (1.0 - np.exp(-2.0 * k * x))
    ax = (2.0 * g / h) * np.sum(sh * np.cos(k * y) / k, axis=1)
    ay = -(2.0 * g / h) * np.sum(ch * np.sin(k * y) / k, axis=1)
    return ax, ay


def scores(x, y, ax, ay, D, a, h, g=9.81):
    """The model's acceleration (ax, ay at the fluid particles' initial centres x, y; column a wide and
    h high, spacing D) against the exact field, as fractions of g and as ratios to the exact:

    * ``top_ratio``: mean a_y of the top row (centres within D of the top) over the exact mean there;
    * ``face_ratio``: mean a_x of the face column (within D of the face, above 2 D from the floor:
      the floor corner is singular) over the exact mean there;
    * ``corner_ay``: a_y/g of the top row within 2 D of the back wall (exact −0.89 at the corner for h = 2a);
    * ``rms``, ``rms_interior``: RMS of |a − exact|/g over all fluid, and over the fluid more than 2 D
      inside both free surfaces.
    """
    x, y, ax, ay = (np.asarray(v, float) for v in (x, y, ax, ay))
    ex, ey = exact_acceleration(x, y, a, h, g)
    top = y > h - D
    face = (x > a - D) & (y > 2 * D)
    corner = top & (x < 2 * D)
    inner = (y < h - 2 * D) & (x < a - 2 * D)
    err2 = ((ax - ex) ** 2 + (ay - ey) ** 2) / g**2
    return dict(
        top_ay=float(ay[top].mean() / g),
        top_ay_exact=float(ey[top].mean() / g),
        top_ratio=float(ay[top].mean() / ey[top].mean()),
        face_ax=float(ax[face].mean() / g),
        face_ax_exact=float(ex[face].mean() / g),
        face_ratio=float(ax[face].mean() / ex[face].mean()),
        corner_ay=float(ay[corner].mean() / g),
        corner_ay_exact=float(ey[corner].mean() / g),
        rms=float(np.sqrt(err2.mean())),
        rms_interior=float(np.sqrt(err2[inner].mean())),
    )


def run(numerics, D, a=0.146, dt_over_D=0.1, arch="cpu", precision=None, probe_tau=PROBE_TAU):
    """The dam-break scene's column (a wide, 2a high, in a tank 4a long and 2.5a high) with ``numerics``
    ({name: value}); the acceleration (u(t₂) − u(t₁))/(t₂ − t₁), t = ``probe_tau`` √(a/g) rounded to
    steps, scored by :func:`scores` at the initial centres; returns the scores with the run's D, a, h,
    steps and times."""
    import taichi_mps as tm

    dt = dt_over_D * D
    scene = tm.load_scene("dam_break", dict(D=D, dt=dt, L=a, tank_width=4 * a, tank_height=2.5, **numerics))
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    g = float(scene.p.g)
    fluid = sim.kinds() == tm.FLUID
    x0 = sim.positions()[fluid]
    n1, n2 = (max(1, round(tau * math.sqrt(a / g) / dt)) for tau in probe_tau)
    n2 = max(n2, n1 + 1)
    sim.step(n1)
    u1 = sim.velocities()[fluid]
    sim.step(n2 - n1)
    acc = (sim.velocities()[fluid] - u1) / ((n2 - n1) * dt)
    width, height = float(scene.info["L"]), float(scene.info["H"])  # the column as built
    out = scores(x0[:, 0], x0[:, 1], acc[:, 0], acc[:, 1], D, width, height, g)
    out.update(D=D, a=width, h=height, steps=[n1, n2], t=[n1 * dt, n2 * dt], n_fluid=int(fluid.sum()))
    return out
