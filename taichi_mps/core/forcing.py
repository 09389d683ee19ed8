"""Body forces of a moving tank, felt in the tank's own frame.

A scene's water is simulated in the frame of its tank; a tank displaced as X(t) adds the inertial
body force f = −X''(t) to gravity. A motion is a host callable ``t -> (f_x, f_y[, f_z])``, set as
``scene.body_force`` and evaluated once a step on the host (:meth:`Simulation.set_forces`); one class
a motion, with the phase and frequency its study reads back.
"""

import math

import numpy as np


class Sway:
    """A tank swayed horizontally, X(t) = X₀ cos φ(t): f_x(t) = −X''(t).

    Fixed frequency (``omega_end`` None): φ = ωt and f_x = X₀ω² cos ωt.
    Ramp: ω(t) goes linearly from ``omega`` at t = 0 to ``omega_end`` at t = ``t_ramp``, then stays;
    φ = ∫ω dt and f_x = X₀ (φ'² cos φ + φ'' sin φ), the exact −X'' of that motion (φ'' is small).
    """

    def __init__(self, X0, omega, omega_end=None, t_ramp=None):
        self.X0, self.omega = float(X0), float(omega)
        self.omega_end = None if omega_end is None else float(omega_end)
        self.t_ramp = None if t_ramp is None else float(t_ramp)
        if self.omega_end is not None and not (self.t_ramp and self.t_ramp > 0):
            raise ValueError("a ramp needs t_ramp > 0")

    @property
    def ramped(self):
        return self.omega_end is not None

    def omega_at(self, t):
        """Instantaneous ω = φ'(t) (float or array)."""
        t = np.asarray(t, float)
        if not self.ramped:
            w = np.full_like(t, self.omega)
        else:
            s = np.clip(t / self.t_ramp, 0.0, 1.0)
            w = self.omega + (self.omega_end - self.omega) * s
        return float(w) if w.ndim == 0 else w

    def phase(self, t):
        """φ(t) = ∫₀ᵗ ω dt (float or array)."""
        t = np.asarray(t, float)
        if not self.ramped:
            ph = self.omega * t
        else:
            a = (self.omega_end - self.omega) / self.t_ramp
            tr = np.minimum(t, self.t_ramp)
            ph = self.omega * tr + 0.5 * a * tr * tr + self.omega_end * np.maximum(t - self.t_ramp, 0.0)
        return float(ph) if ph.ndim == 0 else ph

    def __call__(self, t):
        """(f_x, 0) at time t (plain floats: called on the host every step)."""
        t = float(t)
        if not self.ramped:
            w = self.omega
            return (self.X0 * w * w * math.cos(w * t), 0.0)
        a = (self.omega_end - self.omega) / self.t_ramp
        if t < self.t_ramp:
            w = self.omega + a * t
            ph = self.omega * t + 0.5 * a * t * t
            return (self.X0 * (w * w * math.cos(ph) + a * math.sin(ph)), 0.0)
        w = self.omega_end
        ph = self.omega * self.t_ramp + 0.5 * a * self.t_ramp**2 + w * (t - self.t_ramp)
        return (self.X0 * w * w * math.cos(ph), 0.0)
