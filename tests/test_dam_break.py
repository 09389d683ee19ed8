"""The dam-break surge front against the Martin & Moyce (1952) experiment, at a CI-sized resolution."""

import numpy as np

import taichi_mps as tm
from taichi_mps.core.weight import hex_spacing
from taichi_mps.output.runner import Runner
from taichi_mps.studies.reference import front_rms, load_front

G = 9.81


def test_front_follows_martin_moyce(scene_path, tmp_path):
    # column 10 particles wide (D = L/10); T = t sqrt(2g/L) up to 3 needs t <= 0.26 s
    scene = tm.load_scene(scene_path("dam_break.py"), {"D": 0.0146, "end_time": 0.3})
    L = scene.info["L"]
    sim = tm.Simulation(scene)
    s = Runner(sim, str(tmp_path), quiet=True, movie=None).run()[0]
    assert s["status"] == "completed" and s["particles_lost"] == 0
    data = np.genfromtxt(tmp_path / "probes.csv", delimiter=",", names=True)
    T = data["t"] * np.sqrt(2 * G / L)
    Z = data["front_x"] / L
    # the front starts at the column's edge: on the hex lattice (the 2D default) the outermost centre
    # of a row lies within one spacing a of it, so edge = centre + D/2 is within a - D/2
    assert abs(Z[0] - 1.0) < (hex_spacing(scene.D) - scene.D / 2) / L
    assert np.all(np.diff(Z) > -0.05)  # and only advances (up to a particle's jitter)
    rms_mm = front_rms(T, Z, load_front("martin_moyce"))
    rms_ko = front_rms(T, Z, load_front("koshizuka_oka_mps"))
    # stated tolerance: closer to the experiment than the original MPS calculation (0.29) and within 0.3
    # of that MPS curve, which leads the experiment (Martin & Moyce's front lags the modern experiments:
    # docs/validation.md §7). Measured with the default model since 2026-12-22: 0.236 from the
    # experiment, 0.097 from the MPS curve (the default before, the MPS surface gradient: 0.087 and
    # 0.223; the model before issue 17: 0.146 and 0.178)
    assert rms_mm < 0.29, rms_mm
    assert rms_ko < 0.3, rms_ko
    # the column height at the wall falls
    assert data["column_height"][-1] < 0.8 * data["column_height"][0]
