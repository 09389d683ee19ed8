"""The volume measure of summary.json (issue 29, item 4): the interior fluid's mean n*/n⁰ at the first
and the last step, and its drift. Still water keeps it; a dam break's surge changes it; the kernel's
reduction equals the same mean taken from the particles' arrays."""

import taichi_mps as tm
from taichi_mps.core.particles import FLUID
from taichi_mps.output.runner import Runner


def run(tmp_path, scene, overrides):
    sim = tm.Simulation(tm.load_scene(scene, overrides))
    summary = Runner(sim, str(tmp_path / scene), quiet=True, movie=None).run()[0]
    assert summary["status"] == "completed"
    interior = (sim.kinds(0) == FLUID) & (sim.free_surface(0) == 0)
    return summary, sim.number_density(0)[interior].mean() / sim.n0


def test_still_water_keeps_its_volume(tmp_path):
    s, _ = run(tmp_path, "still_tank", {"D": 0.03, "end_time": 0.1})
    assert 0.99 < s["volume_start"] < 1.01  # the lattice's own n⁰, but for the walls' rows
    assert abs(s["volume_drift"]) < 1e-5
    assert s["volume_drift"] == (s["volume_end"] - s["volume_start"]) / s["volume_start"]


def test_a_dam_break_changes_the_volume_measure_and_the_kernel_sums_right(tmp_path):
    s, mean_now = run(tmp_path, "dam_break", {"D": 0.03, "end_time": 0.3})
    assert abs(s["volume_drift"]) > 1e-3  # the surge hits the wall: the interior's spacing changes
    assert abs(s["volume_end"] - mean_now) < 1e-12
