"""The obstacle scenes (issue 27): listed, runnable by name for a few steps with their probes, and the
SPHERIC Test 2 record shipped with its gauges in the right columns."""

import csv
import os

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps import cli
from taichi_mps.output.face_sensors import FaceSensor
from taichi_mps.studies import spheric

QUICK = ["--movie", "none", "--quiet"]


def _probes(out):
    with open(os.path.join(out, "probes.csv")) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_listed(capsys):
    assert cli.main(["--list"]) == 0
    out = capsys.readouterr().out
    assert "dam_break_obstacle " in out and "dam_break_obstacle_3d " in out


def test_dam_break_obstacle_runs_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # from any folder
    out = str(tmp_path / "o")
    argv = ["dam_break_obstacle", "--set", "D=0.008", "--set", "dt=0.001", "--set", "end_time=0.02"]
    assert cli.main(argv + QUICK + ["--out-dir", out]) == 0
    p = _probes(out)
    assert {"front_x", "column_height", "p_obstacle"} <= set(p)
    assert p["p_obstacle"][0] == 0.0  # dry until the surge arrives
    assert p["column_height"][0] == pytest.approx(0.292, abs=0.008)


def test_spheric_test2_runs_by_name(tmp_path):
    """At D = 0.1 m (a smoke run; the comparison is benchmarks/spheric_test2.py): P1-P8 dry at first,
    H4 the column's height as built, H1-H3 dry."""
    out = str(tmp_path / "o")
    argv = ["dam_break_obstacle_3d", "--set", "D=0.1", "--set", "dt=0.004", "--set", "end_time=0.04"]
    assert cli.main(argv + QUICK + ["--out-dir", out]) == 0
    p = _probes(out)
    assert list(p)[1:] == list(spheric.PRESSURES + spheric.LEVELS)
    assert (p["P1"][0], p["P8"][0]) == (0.0, 0.0)
    assert p["H4"][0] == pytest.approx(0.6, abs=1e-9)  # 0.55 m as built at D = 0.1: six rows
    assert np.isnan([p["H1"][0], p["H2"][0], p["H3"][0]]).all()


def test_face_sensor_must_sit_on_a_face():
    p = tm.resolve_parameters({"D": 0.02, "dt": 1e-3, "nu": 1e-6, "end_time": 0.1}, {})
    s = tm.Scene("s", p)
    s.add_tank((0, 0), (0.6, 0.4))
    s.add_solid_box((0.3, 0), (0.36, 0.1))
    s.add_fluid_box((0, 0), (0.2, 0.2))
    FaceSensor("ok", (0.3, 0.05), (-1, 0)).check(s)
    FaceSensor("top", (0.33, 0.1), (0, 1)).check(s)
    with pytest.raises(tm.SceneError, match="not on a solid's face"):
        FaceSensor("bad", (0.25, 0.05), (-1, 0)).check(s)
    with pytest.raises(tm.SceneError, match="not on a solid's face"):
        FaceSensor("inside", (0.33, 0.05), (0, 1)).check(s)


def test_spheric_record():
    record, provenance = spheric.load_record()
    assert "aquagpusph" in provenance and len(record["t"]) > 7000
    assert list(record) == ["t", *spheric.PRESSURES, *spheric.LEVELS]
    wet = {h: record["t"][np.argmax(record[h] > 0.02)] for h in ("H1", "H2", "H3")}
    assert wet["H3"] < wet["H2"] < wet["H1"]  # the surge passes the gauges in order, column to far wall
    assert record["H4"][0] == pytest.approx(0.55, abs=0.01)
    assert 0.38 < record["t"][np.argmax(record["P1"] > 1000)] < 0.45  # the impact on the box
