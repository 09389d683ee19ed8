"""Sloshing: a tank l = 0.6 m wide with water h = 0.36 m deep (h/l = 0.6) is shaken horizontally,
X(t) = X0 cos ωt with X0 = 6 mm. In the tank's frame the water feels f_x = X0 ω² cos ωt (computed on the
host each step, taichi_mps/core/forcing.py) on top of gravity. ``omega_ratio`` = ω/ω₁ with ω₁ from
linear theory, ω₁² = (πg/l) tanh(πh/l) (``omega1=seed``: the study's printed tanh(2πh/l), 2.3 % higher).

    python -m taichi_mps scenes/slosh.py --set omega_ratio=0.9
    python -m taichi_mps.sweep                      # the amplitude-response sweep, 17 cases batched

probes.csv: eta_left, eta_right, eta_mean (wall elevations above h, m; taichi_mps/output/probes.py);
summary.json: amplitude (A*, mean crest of eta_right over the last amp_periods forcing periods),
amplitude_over_l, omega, omega1, omega_ratio, linear theory (taichi_mps/output/sloshing.py).

``ramp_to`` > 0 sweeps ω/ω₁ linearly from omega_ratio to ramp_to over ``ramp_time`` (default: the whole
run) within one run, as an experiment does; summary.json then holds the crest of each cycle against ω/ω₁.
"""

import numpy as np

import taichi_mps as tm
from taichi_mps.core.forcing import Sway
from taichi_mps.output.probes import WallElevationProbe
from taichi_mps.output.sensors import WALL_PROBE_PARAMETERS, add_wall_probes
from taichi_mps.output.sloshing import make_finalize
from taichi_mps.theory import omega1

PARAMETERS = {
    "D": 0.01,  # particle spacing [m] (60 x 36 = 2,160 fluid particles)
    "dt": 0.001,  # time step [s]
    "nu": 1e-6,  # kinematic viscosity [m^2/s]
    "end_time": 20.0,  # [s]
    "l": 0.6,  # tank inner width [m]
    "h": 0.36,  # still water depth [m]
    "tank_height": 1.0,  # inner height of the (open) tank [m]
    "X0": 0.006,  # displacement amplitude of the tank [m]
    "omega_ratio": 1.0,  # ω / ω₁
    "omega1": "linear",  # linear: ω₁² = (πg/l) tanh(πh/l); seed: the study's tanh(2πh/l)
    "amp_periods": 10,  # A*: mean crest over the last amp_periods forcing periods
    "probe_strip": 2.0,  # wall-elevation strip width, in D
    "ramp_to": 0.0,  # > 0: ω/ω₁ goes linearly from omega_ratio to ramp_to ...
    "ramp_time": 0.0,  # ... over this time [s] (0: end_time)
    "baffle_height": 0.0,  # > 0: a baffle [m high] stands on the floor at mid-tank (Scene.add_solid_box) ...
    "baffle_thickness": 0.02,  # ... this thick [m] (at least 2 D)
    **WALL_PROBE_PARAMETERS,  # pressure sensors on the right wall, wave gauges (taichi_mps/output/sensors.py)
}


def build(p):
    if p.omega1 not in ("linear", "seed"):
        raise tm.SceneError(f"omega1={p.omega1}: use linear or seed")
    for key in ("l", "h", "tank_height", "omega_ratio", "probe_strip"):
        if not p[key] > 0:
            raise tm.SceneError(f"{key}={p[key]}: must be positive (--set {key}=...)")
    if p.tank_height <= p.h:
        raise tm.SceneError(f"tank_height={p.tank_height} must exceed the water depth h={p.h}")
    if p.amp_periods < 1:
        raise tm.SceneError("amp_periods must be >= 1")
    scene = tm.Scene("slosh", p)
    D = p.D
    l = round(p.l / D) * D  # the tank as built: whole numbers of particles
    h = round(p.h / D) * D
    H = round(p.tank_height / D) * D
    n_fluid = scene.add_fluid_box((0.0, 0.0), (l, h))
    scene.add_tank((0.0, 0.0), (l, H))
    if p.baffle_height > 0:  # the water it displaces is taken out; h below (from n_fluid) is the depth without it
        if p.baffle_height >= H:
            raise tm.SceneError(f"baffle_height={p.baffle_height}: keep it below the tank's height {H:g} m")
        half = 0.5 * max(float(p.baffle_thickness), 2 * D)
        scene.add_solid_box((0.5 * l - half, 0.0), (0.5 * l + half, float(p.baffle_height)))
    # the water as built: its depth by volume (one particle per D^2) for the theory, and the top edge
    # of its top row (centre + half the row spacing: D/2 square, 0.465 D hex) as the still level
    pos, _, kind = scene.particles.arrays()
    ys = np.unique(np.round(pos[kind == tm.FLUID, 1], 9))
    half_row = 0.5 * float(np.min(np.diff(ys))) if len(ys) > 1 else 0.5 * D
    still = float(ys.max()) + half_row
    p["l"], p["h"] = l, n_fluid * D * D / l
    w1 = omega1(float(p.g), float(p.l), float(p.h), formula=p.omega1)
    w = float(p.omega_ratio) * w1
    if p.ramp_to > 0:
        t_ramp = float(p.ramp_time) if p.ramp_time > 0 else float(p.end_time)
        forcing = Sway(p.X0, w, float(p.ramp_to) * w1, t_ramp)
    else:
        forcing = Sway(p.X0, w)
    scene.body_force = forcing
    scene.add_probe(WallElevationProbe(l, still, strip=float(p.probe_strip) * D, half_row=half_row))
    add_wall_probes(scene, p, "right")
    scene.finalize = make_finalize(p, forcing, w, w1)
    scene.info.update(
        omega=w,
        omega1=w1,
        omega_ratio=float(p.omega_ratio),
        tank_width=l,
        depth=p.h,
        still_level=still,
        probe_half_row=half_row,
        tank_height=H,
        probe_strip=float(p.probe_strip) * D,
    )
    return scene
