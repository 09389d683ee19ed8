"""The Laplacian the hyperviscosity −ν₄⟨∇²⟩⟨∇²⟩u is built from (simulation.py ``_explicit``).

``hyperviscosity_walls = "dirichlet"`` (the default): the Laplacian model over fluid and wall neighbours,
the walls' velocity entering the first ⟨∇²⟩ and zero in the second: the square of the fluid block of the
Laplacian matrix. Next to a wall it reads the shear of the boundary layer as lattice-scale noise and acts
there as an extra viscosity of order ν₄/D² = c₄D²/Δt (at D = 0.005 m, Δt = 0.0005 s, c₄ = 0.005:
2.5e-4 m²/s, 250 times water's), which slows a surge running along the floor.

``"neumann"``: the same sum over fluid neighbours only — the Laplacian of the graph of fluid particles,
symmetric and negative semi-definite like the other, so the term stays dissipative, but blind to walls
(zero normal derivative there): the interior lattice-scale mode it is there for is damped as before,
the wall shear is left to the viscosity.
"""

import taichi as ti

from .particles import FLUID

#: the option's values: which neighbours the hyperviscosity's Laplacian sums over
WALL_MODES = ("dirichlet", "neumann")


@ti.func
def hyper_laplacian(sim: ti.template(), f: ti.template(), i):
    """⟨∇²f⟩_i as the hyperviscosity takes it: over fluid and wall neighbours (dirichlet), or over
    fluid neighbours alone (neumann), with the Laplacian's weight and coefficient."""
    s = f[i] * 0
    if ti.static(sim.hyper_walls == "neumann"):
        fi, xi = f[i], sim.x[i]
        for k in range(sim.grid.npres[i]):
            j = sim.grid.nbr[i, k]
            if sim.kind[j] == FLUID:
                s += (f[j] - fi) * sim.w_lap((sim.x[j] - xi).norm())
        s *= sim.lap_coef
    else:
        s = sim.laplacian(f, i)
    return s


@ti.func
def viscous_laplacian(sim: ti.template(), lap_v: ti.template(), i):
    """⟨∇²u⟩_i of the viscous term: the hyperviscosity's first Laplacian where that is the same
    (dirichlet, stored in ``lap_v``), else computed here."""
    s = lap_v[i]
    if ti.static(sim.hyper_walls == "neumann"):
        s = sim.laplacian(sim.v, i)
    return s


def _register_option():
    """The option ``hyperviscosity_walls`` among the numerical options (to be moved into scene.py's
    NUMERICS and CHOICES tables)."""
    from .scene import CHOICES, NUMERICS

    NUMERICS.setdefault("hyperviscosity_walls", "dirichlet")
    CHOICES.setdefault("hyperviscosity_walls", WALL_MODES)


_register_option()
