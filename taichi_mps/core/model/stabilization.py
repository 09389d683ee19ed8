"""The base of the stabilisations (dynamic_stabilization.py, shifting.py): terms that keep the
particles apart or evenly spread without entering the pressure equation. Each has two hooks in the
step, both empty by default: ``correct_velocity(dt)``, loops inside the correction kernel on the
velocity correction u' (``sim.dv``) before the particles move by it, and ``after_correction()``, host
work once the step's positions and pressures are final."""

import taichi as ti

from .part import Part


@ti.data_oriented
class Stabilization(Part):
    @staticmethod
    def wanted(p):
        """Whether the options ``p`` switch this stabilisation on."""
        return False

    @ti.func
    def correct_velocity(self, dt):
        """Change u' (``sim.dv``) of the fluid before the move."""

    def after_correction(self):
        """Host: after the move."""
