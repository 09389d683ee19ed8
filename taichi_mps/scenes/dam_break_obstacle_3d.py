"""SPHERIC Test 2, a dam break onto a box in 3D (Kleefsman, Fekken, Veldman, Iwanowski & Buchner 2005,
JCP 206): a column 1.228 m long and 0.55 m high across the whole 1 m width of a tank 3.22 m long
collapses onto a box 0.161 m long, 0.403 m wide and 0.161 m high; pressures P1-P8 on the box, levels H1-H4.

Here x runs along the tank from the wall behind the column, y up, z across. Positions from the
benchmark's files in sanguinariojoe/aquagpusph (examples/3D/spheric_testcase2_dambreak: Create.py,
Sensors.xml; the specification test_case_2_v1p1.pdf beside them), mirrored into this frame: the box's
upstream face at x = 2.3955 m, centred across; P1-P4 on that face at heights 0.021, 0.061, 0.101,
0.141 m, P5-P8 on its top 0.021, 0.061, 0.101, 0.141 m behind its upstream edge, all on the centre
line; gauges H1 at x = 2.756 m (behind the box), H2 at 2.26 m (before it), H3 at 1.764 m and H4 at
0.614 m (in the reservoir), on the centre line. The geometry is rounded to whole D (the box and the
column as built are in summary.json). The record, with H1 and H3 in their right columns:
taichi_mps/studies/data/spheric_test2_kleefsman_2005.csv.

    python -m taichi_mps dam_break_obstacle_3d --set D=0.02 --set end_time=6 --arch cuda

probes.csv: ``P1``-``P8`` [Pa] and ``H1``-``H4`` [m].
"""

import taichi_mps as tm
from taichi_mps.output.face_sensors import FaceSensor, PointGauge
from taichi_mps.output.sensors import parse_positions

PARAMETERS = {
    "D": 0.02,  # particle spacing [m] (84k fluid particles; 0.05 for a quick look)
    "dt": 0.0005,  # time step [s]
    "nu": 1e-6,  # kinematic viscosity [m^2/s]
    "end_time": 6.0,  # [s] (the record: 7.4 s)
    "tank_length": 3.22,  # [m]
    "tank_width": 1.0,  # across, along z [m]
    "tank_height": 1.0,  # [m] (open top)
    "column_length": 1.228,  # [m]
    "column_height": 0.55,  # [m]
    "box_x": 2.3955,  # upstream face of the box [m]
    "box_length": 0.161,  # along x [m]
    "box_width": 0.403,  # across [m], centred
    "box_height": 0.161,  # [m]
    "front_heights": "0.021,0.061,0.101,0.141",  # P1-P4: heights on the box's upstream face [m]
    "top_offsets": "0.021,0.061,0.101,0.141",  # P5-P8: on the box's top, behind its upstream edge [m]
    "gauges": "2.756,2.26,1.764,0.614",  # H1-H4: x positions [m], on the centre line
    "sensor_diameter": 0.0,  # pressure sensor face [m] (0: 1.5 D)
    "sensor_window": 0.0,  # time window of each pressure reading [s] (0: the record's step)
}


def build(p):
    scene = tm.Scene("dam_break_obstacle_3d", p, dim=3)
    D = p.D

    def whole(v):  # a length as built: a whole number of D, at least one
        return max(1, round(v / D)) * D

    length, width, height = whole(p.tank_length), whole(p.tank_width), whole(p.tank_height)
    bx0, bw, bl, bh = whole(p.box_x), whole(p.box_width), whole(p.box_length), whole(p.box_height)
    bz0 = round(0.5 * (width - bw) / D) * D
    if not whole(p.column_length) < bx0 and bx0 + bl < length:
        raise tm.SceneError(f"box_x={p.box_x:g}: put the box between the column and the far wall")
    scene.add_tank((0.0, 0.0, 0.0), (length, height, width))
    scene.add_solid_box((bx0, 0.0, bz0), (bx0 + bl, bh, bz0 + bw))
    scene.add_fluid_box((0.0, 0.0, 0.0), (whole(p.column_length), whole(p.column_height), width))
    mid = 0.5 * width
    diameter = float(p.sensor_diameter) or None
    front, top = parse_positions(p.front_heights, "front_heights"), parse_positions(p.top_offsets, "top_offsets")
    points = [((bx0, y, mid), (-1, 0, 0)) for y in front] + [((bx0 + d, bh, mid), (0, 1, 0)) for d in top]
    for k, (point, normal) in enumerate(points, 1):
        scene.add_probe(FaceSensor(f"P{k}", point, normal, diameter, float(p.sensor_window)))
    for k, x in enumerate(parse_positions(p.gauges, "gauges"), 1):
        scene.add_probe(PointGauge(x, mid, name=f"H{k}"))
    scene.info.update(
        tank=[length, height, width],
        column=[whole(p.column_length), whole(p.column_height), width],
        box_lo=[bx0, 0.0, bz0],
        box_hi=[bx0 + bl, bh, bz0 + bw],
    )
    return scene
