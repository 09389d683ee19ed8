"""Dam break onto an obstacle (Koshizuka, Tamako & Oka 1995): a water column L = 0.146 m wide and 2L
high collapses in a tank 4L wide onto an obstacle 0.024 m wide and 0.048 m high standing on the floor
at x = 2L, which throws the surge up into a jet that lands beyond it.

The geometry as Ubbink (1997, PhD thesis, Imperial College) reproduced the 1995 experiment, in the
case files of erdc/air-water-vv (2d/dambreak_Ubbink): tank 0.584 x 0.584 m, column 0.146 x 0.292 m,
obstacle 0.024 x 0.048 m with its upstream face at x = 0.292 m.

    python -m taichi_mps dam_break_obstacle --set D=0.004 --set end_time=0.6

probes.csv: ``front_x``, ``column_height`` (scenes/dam_break.py), the pressure sensors and wave gauges of
``pressure_sensors``/``wave_gauges`` on the right wall, and ``p_obstacle`` [Pa], the pressure at mid-height
of the obstacle's upstream face.
"""

import taichi_mps as tm
from taichi_mps.output.face_sensors import FaceSensor
from taichi_mps.output.sensors import WALL_PROBE_PARAMETERS, add_wall_probes

PARAMETERS = {
    "D": 0.004,  # particle spacing [m] (the obstacle is 6 D wide)
    "dt": 0.0005,  # time step [s]
    "nu": 1e-6,  # kinematic viscosity [m^2/s]
    "end_time": 1.0,  # [s]
    "L": 0.146,  # column width [m]; its height is 2L
    "tank_width": 0.584,  # tank inner width [m]
    "tank_height": 0.584,  # tank wall height [m] (open top)
    "obstacle_x": 0.292,  # upstream face of the obstacle [m]
    "obstacle_width": 0.024,  # [m]
    "obstacle_height": 0.048,  # [m]
    **WALL_PROBE_PARAMETERS,
}


def build(p):
    for key in ("L", "tank_width", "tank_height", "obstacle_width", "obstacle_height"):
        if not p[key] > 0:
            raise tm.SceneError(f"{key}={p[key]}: must be positive (--set {key}=...)")
    scene = tm.Scene("dam_break_obstacle", p)
    D = p.D
    L = max(2, round(p.L / D)) * D  # the column as built: a whole number of particles
    width, height = p.tank_width, max(p.tank_height, 2 * L)
    x0, x1, top = p.obstacle_x, p.obstacle_x + p.obstacle_width, p.obstacle_height
    if not L < x0 and x1 <= width:
        raise tm.SceneError(f"obstacle_x={x0:g}: put the obstacle between the column (L = {L:g} m) and the right wall")
    scene.add_tank((0.0, 0.0), (width, height))
    scene.add_solid_box((x0, 0.0), (x1, top))
    scene.add_fluid_box((0.0, 0.0), (L, 2 * L))
    scene.add_probe(tm.DamBreakProbe(wall_x=0.0, floor_y=0.0))
    scene.add_probe(FaceSensor("p_obstacle", (x0, 0.5 * top), (-1, 0)))
    add_wall_probes(scene, p, "right")
    scene.info.update(L=L, H=2 * L, tank_width=width, obstacle=[x0, x1, top])
    return scene
