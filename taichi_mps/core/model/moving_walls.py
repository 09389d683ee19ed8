"""A moving tank by moving its walls: the water stays in the inertial frame (option ``tank_motion=walls``).

The other way to a tank that moves (tank_frame.py, ``tank_motion=frame``, the default) keeps the walls
still and adds the frame terms to the water. Here every wall and dummy particle follows the rigid
motion of the tank (core/forcing.py, ``pose``): with the pivot O₀ moved to O(t) = O₀ + X(t) − X(0)
and the tank turned by θ(t) about the axis k,

    x_w(t) = O(t) + R(θ) (x_w,0 − O₀),   u_w(t) = Ẋ(t) + θ̇ k × (x_w − O(t))

from its place x_w,0 in the tank as built. The wall velocity is what the viscosity, the collision and
the PPE source see of the wall (they read u_j of every neighbour); gravity is the only body force, so
the hydrostatic split (hydrostatic.PressureSplit) carries it exactly as in a tank at rest. The walls
move in the explicit step, after the viscosity has read them at t, to their place at t + Δt, where
the PPE meets the fluid's r*. At t = 0 the water moves with the tank (as it rests in the tank frame).

Probes and sensors read positions in the tank's frame (``tank_position``; Simulation.positions and
velocities likewise): both implementations write the same records. The neighbour grid's domain
covers the swept walls (``swept_box``, sampled at set-up).
"""

import math

import numpy as np
import taichi as ti

from ..options import SceneError
from ..particles import DUMMY, WALL
from .body_force import BodyForce


def rotation(axis, theta, dim):
    """R(θ) about the unit ``axis`` (Rodrigues: R = cos θ I + sin θ [k]× + (1 − cos θ) k kᵀ), the upper
    dim × dim block (about z in 2D), as nested lists: plain floats, the host computes it every step."""
    c, s = math.cos(theta), math.sin(theta)
    kx, ky, kz = (float(q) for q in axis)
    cross = ((0.0, -kz, ky), (kz, 0.0, -kx), (-ky, kx, 0.0))
    k = (kx, ky, kz)
    full = [[c * (a == b) + s * cross[a][b] + (1 - c) * k[a] * k[b] for b in range(3)] for a in range(3)]
    return [row[:dim] for row in full[:dim]]


def pose_row(motion, t, pivot, dim):
    """The case's row of ``pose`` at time t (plain floats): R (dim², by rows), O(t) (dim), Ẋ (dim),
    ω (1 in 2D, 3), O₀ (dim); ``pivot`` is O₀ in the batch's coordinates."""
    X, V, theta, rate = motion.pose(t)
    X0 = motion.pose(0.0)[0]
    axis = getattr(motion, "axis", (0.0, 0.0, 1.0))
    omega = [rate * axis[2]] if dim == 2 else [rate * q for q in axis]
    pivot = [float(q) for q in pivot]
    now = [o + x - x0 for o, x, x0 in zip(pivot, X, X0)]
    R = [q for row in rotation(axis, theta, dim) for q in row]
    return R + now + [float(q) for q in V] + omega + pivot


def batch_pivot(motion, offset, dim):
    """O₀ of a case's motion in the batch's coordinates: its ``pivot`` (zeros where it gives none or
    fewer coordinates) shifted by the case's offset along x."""
    pivot = np.zeros(dim)
    given = tuple(getattr(motion, "pivot", None) or ())[:dim]
    pivot[: len(given)] = given
    pivot[0] += offset
    return pivot


def swept_box(motion, lo, hi, pivot, dim, samples=2000):
    """The box the tank's box [lo, hi] sweeps over the motion's ``horizon()`` (its corners at
    ``samples`` times): independent of the run's end, so that a restart with a later end_time builds
    the same grid."""
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(dim, -1).T
    out_lo, out_hi = np.array(lo, float), np.array(hi, float)
    knots = getattr(motion, "columns", None)
    if knots:  # a file: its samples and the midpoints between them as well
        samples = max(samples, 2 * len(next(iter(knots.values())).t))
    for t in np.linspace(0.0, float(motion.horizon()), samples):
        row = np.array(pose_row(motion, t, pivot, dim))
        R, now = row[: dim * dim].reshape(dim, dim), row[dim * dim : dim * dim + dim]
        q = now + (corners - pivot) @ R.T
        out_lo, out_hi = np.minimum(out_lo, q.min(0)), np.maximum(out_hi, q.max(0))
    return out_lo, out_hi


@ti.data_oriented
class MovingWalls(BodyForce):
    """``force[c, :]`` holds each case's pose at t + Δt (``pose_row``; identity for a case without a
    motion); the explicit kernel moves the walls to it (``move_walls``) and keeps it in ``pose`` for
    the probes."""

    moves_walls = True

    def __init__(self, sim, gravity_here=True):
        super().__init__(sim, gravity_here)
        d = sim.dim
        self.spin = 1 if d == 2 else 3
        self.width = d * d + 3 * d + self.spin
        self.force = np.zeros((sim.n_cases, self.width), sim.np_real)
        self.pivots = []
        for c, scene in enumerate(sim.scenes):
            if scene.body_force is not None and not (
                hasattr(scene.body_force, "pose") and hasattr(scene.body_force, "horizon")
            ):
                raise SceneError(
                    f"tank_motion=walls: scene '{scene.name}' has a body force that is not a tank motion "
                    "(core/forcing.py); use tank_motion=frame"
                )
            self.pivots.append(batch_pivot(scene.body_force, sim.case_offset[c], d))
        self.home = ti.Vector.field(d, sim.real, sim.n)  # each wall's and dummy's place in the tank frame
        self.pose = ti.field(sim.real, (sim.n_cases, self.width))
        self._scratch = ti.Vector.field(d, sim.real, sim.n)

    def rows(self, t):
        """Each case's pose row at time t (a case without a motion: at rest, R = 1, O = O₀)."""
        d = self.sim.dim
        out = []
        for c, scene in enumerate(self.sim.scenes):
            pivot = [float(q) for q in self.pivots[c]]
            if scene.body_force is not None:
                out.append(pose_row(scene.body_force, t, pivot, d))
            else:
                eye = [float(a == b) for a in range(d) for b in range(d)]
                out.append(eye + pivot + [0.0] * (d + self.spin) + pivot)
        return out

    def update(self, t):
        """The pose at t + Δt: where the explicit step moves the walls."""
        for c, row in enumerate(self.rows(float(t) + self.sim.dt)):
            self.force[c] = row

    def upload(self):
        """The particles as built are in the tank frame: each one placed by the pose at t = 0, moving
        with the tank; the walls' places in the tank kept in ``home``."""
        self._place(np.array(self.rows(0.0), self.sim.np_real))

    @ti.kernel
    def _place(self, row: ti.types.ndarray()):
        s = self.sim
        for i in range(s.n):
            self.home[i] = s.x[i]
        self._store(row)
        for i in range(s.n):
            x, u = self.rigid(i, self.home[i])
            s.x[i] = x
            s.v[i] = self.turn(s.case[i], s.v[i]) + u

    @ti.func
    def _store(self, row: ti.template()):
        for c, k in ti.ndrange(self.sim.n_cases, self.width):
            self.pose[c, k] = row[c, k]

    @ti.func
    def _entries(self, c, start: ti.template()):
        """dim entries of case c's pose row from ``start``: O(t), Ẋ or O₀ (layout: ``pose_row``)."""
        return ti.Vector([self.pose[c, start + k] for k in ti.static(range(self.sim.dim))])

    @ti.func
    def turn(self, c, q):
        """R q of case c's pose."""
        d = ti.static(self.sim.dim)
        out = q * 0
        for a in ti.static(range(d)):
            for b in ti.static(range(d)):
                out[a] += self.pose[c, a * d + b] * q[b]
        return out

    @ti.func
    def rigid(self, i, home):
        """(x, u) of the tank's point ``home`` (particle i's case) at the stored pose."""
        s = self.sim
        d, w = ti.static(s.dim, self.spin)
        c = s.case[i]
        base = ti.static(d * d)
        now, vel, pivot = self._entries(c, base), self._entries(c, base + d), self._entries(c, base + 2 * d + w)
        x = now + self.turn(c, home - pivot)
        r = x - now
        u = vel
        if ti.static(d == 2):
            om = self.pose[c, base + 2 * d]
            u += om * ti.Vector([-r[1], r[0]])
        else:
            om = ti.Vector([self.pose[c, base + 2 * d + k] for k in ti.static(range(3))])
            u += om.cross(r)
        return x, u

    @ti.func
    def add(self, a, i, force: ti.template()):
        """a + g: in the inertial frame the water feels gravity alone (``force`` holds the pose)."""
        return a + ti.Vector(self.gravity) * ti.static(self.scale)

    @ti.func
    def move_walls(self, force: ti.template()):
        """Walls and dummies to the pose in ``force`` (t + Δt), with the tank's velocity there."""
        s = self.sim
        self._store(force)
        ti.loop_config(serialize=s.serial)
        for i in range(s.n):
            if s.kind[i] == WALL or s.kind[i] == DUMMY:
                x, u = self.rigid(i, self.home[i])
                s.x[i] = x
                s.v[i] = u

    @ti.func
    def tank_position(self, i):
        """Rᵀ (x_i − O) + O₀: particle i in its tank's frame (the batch's coordinates)."""
        s = self.sim
        d, w = ti.static(s.dim, self.spin)
        c = s.case[i]
        base = ti.static(d * d)
        now, pivot = self._entries(c, base), self._entries(c, base + 2 * d + w)
        q = s.x[i] - now
        out = pivot
        for a in ti.static(range(d)):
            for b in ti.static(range(d)):
                out[a] += self.pose[c, b * d + a] * q[b]
        return out

    def to_tank(self, x, v, case):
        """Host reads: positions and velocities (memory slots, ``case`` of each) in the tank's frame,
        the velocity relative to the tank."""
        d = self.sim.dim
        pose = self.pose.to_numpy().astype(float)[case]
        R = pose[:, : d * d].reshape(-1, d, d)
        now, vel = pose[:, d * d : d * d + d], pose[:, d * d + d : d * d + 2 * d]
        om, pivot = pose[:, d * d + 2 * d : d * d + 2 * d + self.spin], pose[:, -d:]
        r = x - now
        if d == 2:
            rigid = vel + om * np.stack([-r[:, 1], r[:, 0]], 1)
        else:
            rigid = vel + np.cross(om, r)
        back = lambda q: np.einsum("nba,nb->na", R, q)  # noqa: E731  Rᵀ q
        return back(r) + pivot, None if v is None else back(v - rigid)

    def permute(self, perm):
        """The memory re-sort (core/memory_order.py) moved the particles: ``home`` follows."""
        self.permute_vectors(self.home, self._scratch, perm)
