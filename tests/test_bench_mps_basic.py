"""benchmarks/bench_dam_break.py --mps-basic: the case written as MPS-Basic's input, and the run that
says so when MPS-Basic is absent."""

import importlib.util
import os

import numpy as np
from conftest import ROOT

import taichi_mps as tm


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_dam_break", os.path.join(ROOT, "benchmarks", "bench_dam_break.py")
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_case_as_mps_basic_input(tmp_path):
    b = _bench()
    D = 0.02
    settings, n, n_fluid = b.write_mps_basic_case(str(tmp_path), D, 0.04 * D, 0.01)
    scene = tm.load_scene("dam_break", {"D": D, "L": 0.25, "tank_height": 4.0})
    pos, _, kind = scene.particles.arrays()
    lines = (tmp_path / "input.prof").read_text().split("\n")
    assert lines[0] == "0" and int(lines[1]) == n == len(pos) and n_fluid == int((kind == 0).sum())
    rows = np.array([[float(v) for v in line.split()] for line in lines[2 : 2 + n]])
    assert np.array_equal(rows[:, 0].astype(int), [b.KIND_TO_MPS_BASIC[int(k)] for k in kind])
    assert np.array_equal(rows[:, 1:3], pos)  # positions written exactly (repr)
    text = open(settings).read()
    assert f"particleDistance: {D!r}" in text and f"dt: {0.04 * D!r}" in text and "particlesPath: ./input.prof" in text


def test_says_when_mps_basic_is_absent(tmp_path, monkeypatch, capsys):
    b = _bench()
    monkeypatch.setenv("MPS_BASIC", str(tmp_path / "no-such-mps"))
    assert b.main(["--mps-basic", "--D", "0.04", "--end-time", "0.01", "--passes", "1", "--no-save"]) == 0
    out = capsys.readouterr().out
    assert "MPS-Basic not found" in out and "(absent)" in out
