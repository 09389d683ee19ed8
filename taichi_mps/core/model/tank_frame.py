"""The body force of a tank that turns: gravity and the frame terms of a rotating tank frame.

In the frame of a tank turned by θ(t) about the axis k through its pivot O (core/forcing.py):

    a_body,i = Rᵀg + f_c − ω̇ × r_i − 2 ω × u_i − ω × (ω × r_i),   r_i = x_i − x_O,  ω = θ̇ k

(Greenwood, *Principles of Dynamics*, §7.2: Euler, Coriolis and centrifugal terms), f_c = −Rᵀ a_O the
pivot's acceleration. The host turns gravity and computes f_c, ω, ω̇ each step (``update``); the terms in
r and u are evaluated here, per particle, from u at the start of the step (explicit, as viscosity).

The hydrostatic split (hydrostatic.PressureSplit) keeps P_h = ρ g (y_ref − y) with g along −y of the
tank frame: its gradient cancels g₀ = (0, −g), so the explicit step adds Rᵀg − g₀ instead of Rᵀg. The
momentum equation is the same (P = P_h + p' is exact for any p'); only p' is no longer 0 in a tilted
tank at rest (tests/test_motion.py checks the tilted surface). Chosen (model.choose) only where a scene
has a motion that turns: other runs keep BodyForce and stay bit-identical.
"""

import numpy as np
import taichi as ti

from ..forcing import turn_back
from .body_force import BodyForce


@ti.data_oriented
class TankFrameForce(BodyForce):
    """``force[c, :]`` holds, per case: f (dim: Rᵀg − g₀ + f_c), ω, ω̇ (1 each in 2D, about z; 3 in 3D)
    and the pivot (dim, the batch's coordinates)."""

    def __init__(self, sim, gravity_here=True):
        super().__init__(sim, gravity_here)
        d = sim.dim
        self.spin = 1 if d == 2 else 3  # components of ω
        self.force = np.zeros((sim.n_cases, d + 2 * self.spin + d), sim.np_real)
        self.forced = True

    def update(self, t):
        s, d, w = self.sim, self.sim.dim, self.spin
        for c, scene in enumerate(s.scenes):
            motion = scene.body_force
            row = np.zeros(self.force.shape[1])
            if motion is not None and getattr(motion, "rotates", False):
                f, theta, rate, accel = motion.frame(t)
                axis = np.array(motion.axis)
                g_turned = turn_back(self.gravity, motion.axis, theta)
                row[:d] = np.array(f) + np.array(g_turned) - np.array(self.gravity)
                row[d : d + w] = rate * axis[2:] if d == 2 else rate * axis
                row[d + w : d + 2 * w] = accel * axis[2:] if d == 2 else accel * axis
                row[d + 2 * w :] = motion.pivot
                row[d + 2 * w] += s.case_offset[c]
            elif motion is not None:
                row[:d] = motion(t)
            self.force[c] = row

    @ti.func
    def add(self, a, i, force: ti.template()):
        """a + g₀ + f − ω̇ × r − 2 ω × u − ω × (ω × r) for fluid particle i of case c."""
        s = self.sim
        c = s.case[i]
        d, w = ti.static(s.dim, self.spin)
        g = ti.Vector(self.gravity) * ti.static(self.scale)
        f = ti.Vector([force[c, k] for k in ti.static(range(d))])
        pivot = ti.Vector([force[c, d + 2 * w + k] for k in ti.static(range(d))])
        r = s.x[i] - pivot
        u = s.v[i]
        frame = ti.Vector.zero(s.real, d)
        if ti.static(d == 2):  # ω = ω k: ω × v = ω (−v_y, v_x), ω × (ω × r) = −ω² r
            om, om_dot = force[c, d], force[c, d + 1]
            frame = -om_dot * ti.Vector([-r[1], r[0]]) - 2 * om * ti.Vector([-u[1], u[0]]) + om * om * r
        else:
            om = ti.Vector([force[c, d + k] for k in ti.static(range(3))])
            om_dot = ti.Vector([force[c, d + 3 + k] for k in ti.static(range(3))])
            frame = -om_dot.cross(r) - 2 * om.cross(u) - om.cross(om.cross(r))
        return a + g + f + frame
