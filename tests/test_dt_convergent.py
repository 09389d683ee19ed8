"""Issue 29 item 5, the options of a stabilisation that does not grow as Δt shrinks:

* ``source=adjoint`` (model/adjoint_source.py): its rate is −⟨∇·u⟩ with the gradient's kernel, exact
  for a linear field on a full lattice (−tr A for u = A r; 0 for a translation), where the HS rate of
  the number density reads 1.42 tr A on the hex lattice;
* ``hyperviscosity_time`` (model/fixed_hyperviscosity.py): ν₄ = c₄ D⁴/(k √(D/g)) — the same
  acceleration −24 ν₄ on u_x = x⁴ at Δt and at Δt/2 (with ν₄ = c₄ D⁴/Δt it doubles);
* an unstable pair (c₄, k) at the scene's Δt is refused with one line.
"""

import math
import os

import numpy as np
import pytest
import taichi as ti

import taichi_mps as tm
from taichi_mps import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def lattice(n, D, dt, extra):
    p = tm.resolve_parameters({"D": D, "dt": dt, "nu": 0.0, "end_time": 0.01}, {"g": 9.81, **extra})
    s = tm.Scene("lattice", p)
    s.add_fluid_box([0.0, 0.0], [n * D, n * D])
    sim = tm.Simulation(s)
    x = sim.positions()
    lo, hi = x.min(axis=0), x.max(axis=0)
    return sim, x, lo, hi


def rates(sim):
    """The source's rate Ṅ_i of every particle, after an assemble (the stored pair weights)."""
    out = ti.field(sim.real, sim.n)
    source = sim.model.source

    @ti.kernel
    def fill():
        for i in range(sim.n):
            out[i] = source.rate(i)

    fill()
    return out.to_numpy()


@pytest.mark.parametrize("source", ["adjoint", "hs"])
def test_adjoint_rate_is_the_divergence_on_a_lattice(source):
    sim, x, lo, hi = lattice(15, 0.01, 1e-3, {"source": source, "g": 0.0})
    interior = ((x - lo > 1.2 * sim.re) & (hi - x > 1.2 * sim.re)).all(axis=1)
    A = np.array([[0.3, 0.1], [-0.2, 0.5]])
    sim.v.from_numpy((x - x.mean(axis=0)) @ A.T)
    sim.assemble(sim.dt)
    r = rates(sim)[interior]
    if source == "adjoint":
        np.testing.assert_allclose(r, -np.trace(A), rtol=1e-9)
    else:  # the number density's rate: 1.42 times as much on the hex lattice at r_e = 2.1 D
        np.testing.assert_allclose(r, -1.4237 * np.trace(A), rtol=1e-3)
    sim.v.from_numpy(np.tile([0.7, -0.2], (sim.n, 1)))
    sim.assemble(sim.dt)
    assert np.abs(rates(sim)[interior]).max() < 1e-9


def quartic_acceleration(dt, extra):
    D, c4 = 0.01, 0.01
    sim, x, lo, hi = lattice(21, D, dt, {"hyperviscosity": c4, "collision": False, **extra})
    deep = ((x - lo > 2.3 * sim.re) & (hi - x > 2.3 * sim.re)).all(axis=1)
    v = np.zeros_like(x)
    v[:, 0] = (x[:, 0] - x[:, 0].mean()) ** 4 / D**3
    sim.v.from_numpy(v)
    sim.grid.build()
    sim.explicit(dt)
    return (sim.velocities()[:, 0] - v[:, 0])[deep] / dt


def test_fixed_scale_hyperviscosity_does_not_grow_as_dt_shrinks():
    D, c4, k = 0.01, 0.01, 0.03
    nu4 = c4 * D**4 / (k * math.sqrt(D / 9.81))
    for dt in (1e-3, 5e-4):
        np.testing.assert_allclose(quartic_acceleration(dt, {"hyperviscosity_time": k}), -24 * nu4 / D**3, rtol=1e-6)
    on_dt = [quartic_acceleration(dt, {"hyperviscosity_time": 0}).mean() for dt in (1e-3, 5e-4)]
    assert on_dt[1] == pytest.approx(2 * on_dt[0], rel=1e-6)  # ν₄ = c₄ D⁴/Δt: twice the term at Δt/2


def test_unstable_fixed_scale_is_refused(tmp_path, capfd):
    out = tmp_path / "out"
    argv = ["dam_break", "--set", "D=0.02", "--set", "end_time=0.01", "--movie", "none", "--quiet"]
    rc = cli.main(argv + ["--set", "hyperviscosity_time=0.0005", "--out-dir", str(out)])
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert rc == 2 and len(err) == 1 and "hyperviscosity_time" in err[0], err
    assert not out.exists()


def worst_mode(offsets, re):
    """k of the smallest symbol κ(k) = (N·a)/(n⁰ L) of the HS projection over the neighbour offsets of
    a deep particle (the standard weight), and the gradient's direction a(k) there."""
    r = np.linalg.norm(offsets, axis=1)
    w, wp = re / r - 1, -re / r**2
    n0 = w.sum()
    lam = (w * r * r).sum() / n0
    g = np.linspace(-4.0, 4.0, 321) / np.min(r)
    K = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    K = K[np.linalg.norm(K, axis=1) > 1e-6]
    ph = K @ offsets.T
    a = (2 / n0) * np.sin(ph) @ (offsets * (w / r**2)[:, None])
    nv = np.sin(ph) @ (offsets / r[:, None] * wp[:, None])
    L = (4 / (lam * n0)) * ((np.cos(ph) - 1) * w).sum(1)
    kappa = (nv * a).sum(1) / (n0 * L)
    best = int(np.argmin(kappa))
    return K[best], a[best] / np.linalg.norm(a[best]), float(kappa[best])


@pytest.mark.parametrize("source", ["hs", "adjoint"])
def test_one_projection_of_the_lattice_mode(source):
    """The lattice-scale mode the HS projection amplifies (symbol κ ≈ −0.004 on the hex lattice), set on
    a 30 D box of fluid and projected once (plain gradient, no hyperviscosity, g = 0): in the deep
    interior u ← (1 − κ)u with κ < 0 for the HS source (measured −0.0016), κ > 0 for the adjoint one (+0.0026)."""
    D = 0.01
    extra = dict(source=source, gradient="plain", hyperviscosity=0, collision=False, g=0.0)
    sim, x, lo, hi = lattice(30, D, 1e-3, extra)
    centre = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
    d = x - x[centre]
    near = (np.linalg.norm(d, axis=1) < sim.re) & (np.linalg.norm(d, axis=1) > 0)
    k, a, kappa_hs = worst_mode(d[near], sim.re)
    assert -0.006 < kappa_hs < -0.002  # the hex lattice's dip
    u0 = 1e-6 * np.cos(x @ k)[:, None] * a[None, :]
    sim.v.from_numpy(u0)
    sim.step(1)
    deep = np.linalg.norm(x - x[centre], axis=1) < 6 * D
    u0d, du = u0[deep], sim.velocities()[deep] - u0[deep]
    kappa = -float((du * u0d).sum() / (u0d * u0d).sum())
    if source == "hs":  # amplified (the finite box's surface makes the dip shallower than the symbol's)
        assert kappa < -0.001, kappa
    else:
        assert kappa > 0, kappa
