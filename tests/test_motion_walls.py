"""The moving-walls implementation of a tank's motion (``tank_motion=walls``, core/model/moving_walls.py)
against the tank frame (``tank_motion=frame``): the walls follow the motion's pose exactly (through the
memory re-sort), water at rest in a spinning tank keeps the rigid-body rotation and its paraboloid
pressure in both, a roll and a sway give the same wall records in both, and the probes and sensors
read the tank's frame in both (probes.csv alike). Measurements: benchmarks/tank_motion.py."""

import csv
import importlib.util
import math
import os

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps import cli
from taichi_mps.core.forcing import Roll, Spin, Sway
from taichi_mps.core.model.moving_walls import MovingWalls, rotation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLOSH = os.path.join(ROOT, "scenes", "slosh.py")


def _benchmark():
    """benchmarks/tank_motion.py, whose cases the tests run small."""
    spec = importlib.util.spec_from_file_location("tank_motion", os.path.join(ROOT, "benchmarks", "tank_motion.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_walls_follow_the_pose_through_the_memory_resort():
    """After 60 steps (two re-sorts) every wall and dummy sits at O(t) + R(θ)(x₀ − O₀) with the rigid
    velocity; in the tank's frame (positions(), velocities()) it is where it was built, at rest."""
    scene = tm.load_scene(SLOSH, {"D": "0.05", "dt": "0.002", "motion": "roll", "theta0": "5",
                                  "tank_motion": "walls", "reorder_interval": "20"})  # fmt: skip
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    assert isinstance(sim.model.body_force, MovingWalls)
    k = sim.kinds()
    solid = (k == tm.WALL) | (k == tm.DUMMY)
    built = sim.positions()[solid]
    sim.step(60)
    assert not np.array_equal(sim.order, np.arange(sim.n))  # re-sorted
    assert np.abs(sim.positions()[solid] - built).max() < 1e-12
    assert np.abs(sim.velocities()[solid]).max() < 1e-12
    motion = scene.body_force
    _, _, theta, rate = motion.pose(sim.t)
    pivot = np.array(motion.pivot)
    want = pivot + (built - pivot) @ np.array(rotation(motion.axis, theta, 2)).T
    got = sim.positions(local=False)[solid] - [sim.case_offset[0], 0]
    assert np.abs(got - want).max() < 1e-12
    r = got - pivot
    u = sim._sel(sim.v.to_numpy(), None)[solid]
    assert np.abs(u - rate * np.stack([-r[:, 1], r[:, 0]], 1)).max() < 1e-12
    assert abs(theta) > math.radians(1.0)  # it turned


@pytest.mark.parametrize("tank_motion", ["frame", "walls"])
def test_water_at_rest_in_a_spinning_tank_is_a_rigid_rotation(tank_motion):
    """A closed square tank turning at π rad/s without gravity, water outside a circle: in the tank it
    stays at rest (in the inertial frame a solid-body rotation), its mean pressure the paraboloid
    ½ρΩ²(r² − r_s²) (benchmarks/tank_motion.py: 2-4 % at D = 0.02 over 4 s). With the MPS surface gradient
    (the default's corrected one lets the inner surface drift about twice as far: 0.89 / 1.8 D in 1 s,
    frame / walls, against 0.48 / 0.66; docs/geometry.md)."""
    out = _benchmark().rigid_rotation(0.02, tank_motion, 1.0, {"surface_gradient": "mps", "hyperviscosity_time": 0})
    assert out["lost"] == 0
    assert out["rms_speed_over_omega_R"] < 0.03, out
    assert out["drift_over_D"] < 1.0, out
    assert out["pressure_rms_error_over_scale"] < 0.08, out
    assert abs(out["surface_radius"] - 0.12) < 0.02, out


def test_spin_turns_gravity_free_water_in_the_frame_as_the_formula():
    """The spinning tank in the tank frame: the body force is the centrifugal Ω² r (at rest, no Euler)."""
    spin = Spin(2.0, (0.1, 0.2))
    assert spin.frame(0.5) == ((0.0, 0.0), 1.0, 2.0, 0.0)
    assert spin.pose(0.5) == ((0.0, 0.0), (0.0, 0.0), 1.0, 2.0)


def test_roll_and_sway_give_the_frame_records():
    """A roll (pivot 0.3 m above the surface, where the Euler term outweighs gravity's turn) and a sway,
    each run both ways over 1.5 s at D = 0.03: the wall elevations agree to a fraction of their size."""
    runs = {}
    for tank_motion in ("frame", "walls"):
        ov = {"D": "0.03", "dt": "0.002", "tank_motion": tank_motion}
        roll, sway = tm.load_scene(SLOSH, ov), tm.load_scene(SLOSH, ov)
        l, h = roll.info["tank_width"], roll.p.h
        w = 0.8 * roll.info["omega1"]
        roll.body_force = Roll(1.0, w, (0.5 * l, h + 0.3))
        sway.body_force = Sway(0.004, w)
        sim = tm.Simulation([roll, sway], arch="cpu", precision="f64")
        rec = []
        while sim.t < 1.5:
            sim.step(10)
            row = []
            for c in range(2):
                f = sim.positions(c)[sim.kinds(c) == tm.FLUID]
                row.append(f[f[:, 0] > l - 2 * sim.D, 1].max() - f[f[:, 0] < 2 * sim.D, 1].max())
            rec.append(row)
        runs[tank_motion] = np.array(rec)
    a, b = runs["frame"], runs["walls"]
    rms = np.sqrt(np.mean(a**2, axis=0))
    assert (rms > 0.3 * 0.03).all(), rms  # both sloshed
    assert (np.sqrt(np.mean((a - b) ** 2, axis=0)) < 0.2 * rms).all(), (np.sqrt(np.mean((a - b) ** 2, axis=0)), rms)


def _probes(path):
    with open(path) as f:
        rows = list(csv.DictReader(row for row in f if not row.startswith("#")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_probes_and_sensors_move_with_the_tank(tmp_path):
    """The slosh scene rolled by 4° with a pressure sensor on the right wall and a wave gauge: its
    probes.csv from both implementations alike (probes and sensors read the tank's frame in both; in the
    inertial frame of the walls' run the gauge and the sensor would miss the water by the tank's turn)."""
    common = ["--set", "D=0.03", "--set", "dt=0.002", "--set", "end_time=0.6", "--set", "motion=roll",
              "--set", "theta0=4", "--set", "omega_ratio=0.5", "--set", "pressure_sensors=0.05",
              "--set", "wave_gauges=0.45", "--movie", "none", "--quiet"]  # fmt: skip
    tables = {}
    for tank_motion in ("frame", "walls"):
        out = tmp_path / tank_motion
        assert cli.main([SLOSH, *common, "--set", f"tank_motion={tank_motion}", "--out-dir", str(out)]) == 0
        tables[tank_motion] = _probes(out / "probes.csv")
    a, b = tables["frame"], tables["walls"]
    assert set(a) == set(b)
    columns = [k for k in a if k != "t"]
    assert any(k.startswith("p_") or k.startswith("P") for k in columns), columns
    for k in columns:  # elevations [m] within 0.1 D (1 mm of 15-25 mm); pressures and forces within 15 %
        tol = 0.1 * 0.03 if k.startswith(("eta_", "h_gauge")) else 0.15 * np.nanmax(np.abs(a[k]))
        assert np.nanmax(np.abs(a[k] - b[k])) < tol, (k, np.nanmax(np.abs(a[k] - b[k])), tol)


def test_walls_need_a_tank_motion(tmp_path, capfd):
    """A scene's own body force (no pose) cannot move walls: one line, exit 2."""
    path = tmp_path / "forced.py"
    path.write_text(
        "import taichi_mps as tm\n"
        'PARAMETERS = {"D": 0.05, "dt": 0.002, "nu": 1e-6, "end_time": 0.01}\n'
        "def build(p):\n"
        '    s = tm.Scene("forced", p)\n'
        "    s.add_tank((0, 0), (0.4, 0.4))\n"
        "    s.add_fluid_box((0, 0), (0.4, 0.2))\n"
        "    s.body_force = lambda t: (0.1, 0.0)\n"
        "    return s\n"
    )
    out = tmp_path / "out"
    rc = cli.main([str(path), "--set", "tank_motion=walls", "--movie", "none", "--quiet", "--out-dir", str(out)])
    err = capfd.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "tank_motion=walls" in lines[0] and "Traceback" not in err, err
    assert not out.exists()


def test_motion_file_turns_about_a_given_axis_in_3d(tmp_path):
    """A 3D file with t, x, y, z, theta about x (axis=(1, 0, 0)): its frame and pose are the roll's, and
    a 3D tank rolled from it by moving the walls keeps its walls where they were built (tank frame)."""
    from taichi_mps.core.forcing import MotionFile

    w, theta0 = 4.0, 3.0
    roll = Roll(theta0, w, (0.1, 0.2, 0.05), dim=3, phase0=-0.5 * math.pi)
    ts = np.arange(0.0, 0.6 + 1e-9, 0.005)
    path = tmp_path / "roll3d.csv"
    with open(path, "w") as f:
        f.write("t,x,y,z,theta\n")
        for t in ts:
            f.write(f"{t:.6f},0,0,0,{math.degrees(roll.signal(t)[0]):.12g}\n")
    motion = MotionFile(path, pivot=(0.1, 0.2, 0.05), dim=3, t_end=0.5, axis=(1.0, 0.0, 0.0))
    for t in (0.05, 0.2, 0.41):
        assert np.allclose(motion.frame(t)[1:], roll.frame(t)[1:], atol=1e-3 * math.radians(theta0) * w * w)
        assert np.allclose(motion.pose(t)[2:], roll.pose(t)[2:], atol=1e-4)
    with pytest.raises(tm.SceneError, match="axis"):
        MotionFile(path, dim=3, axis=(1.0, 1.0, 0.0))
    scene = tm.load_scene("dam_break_3d", {"D": str(0.146 / 4), "depth": str(3 * 0.146 / 4), "tank_motion": "walls"})
    scene.body_force = motion
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    k = sim.kinds()
    solid = k != tm.FLUID
    built = sim.positions()[solid]
    sim.step(40)
    assert np.abs(sim.positions()[solid] - built).max() < 1e-12
    inertial = sim.positions(local=False)[solid] - [sim.case_offset[0], 0, 0]
    pivot = np.array(motion.pivot)
    want = pivot + (built - pivot) @ np.array(rotation((1.0, 0.0, 0.0), motion.pose(sim.t)[2], 3)).T
    assert np.abs(inertial - want).max() < 1e-9
    assert np.abs(inertial - built).max() > 1e-3  # they moved


def test_moving_walls_restarted_is_bit_identical(tmp_path):
    """A rolled tank with moving walls stopped at a checkpoint after two memory re-sorts and restarted
    ends bit-identical to the run that never stopped (the walls' places in the tank follow the slots)."""
    from test_checkpoint import assert_same, straight_and_restarted

    ov = {"D": 0.03, "motion": "roll", "theta0": 3.0, "tank_motion": "walls"}
    straight, restarted, a, b, _ = straight_and_restarted(tmp_path, [("slosh", ov)], stop=0.06, end=0.1, interval=0.03)
    assert_same(straight, restarted)
    assert open(os.path.join(a[0], "probes.csv")).read() == open(os.path.join(b[0], "probes.csv")).read()
