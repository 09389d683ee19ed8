"""benchmarks/step_phases.py: the phase timings account for the whole step, and the target arithmetic."""

import importlib.util
import os

import pytest
from conftest import ROOT


def _bench():
    spec = importlib.util.spec_from_file_location("step_phases", os.path.join(ROOT, "benchmarks", "step_phases.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_phases_cover_the_step(capsys):
    sp = _bench()
    r = sp.measure(
        ["--ratios", "0.9,1.1", "--set", "D=0.02", "--spin-up", "0.01", "--steps", "8", "--blocks", "2", "--cores", "2"]
    )
    out = capsys.readouterr().out
    assert r["cases"] == 2 and r["iterations"] >= 1
    assert set(r["phase_ms"]) == set(sp.PHASES)
    for k in ("explicit", "grid", "collision+assembly", "solve", "correction", "guards"):
        assert r["phase_ms"][k] > 0, k
        assert f"  {k} " in out
    # the wrapped phases are the step: what is left is the host's loop between them
    total = sum(r["phase_ms"].values())
    assert 0.75 * r["wrapped_ms"] <= total <= r["wrapped_ms"]
    # 17 cases on 2 cores: 9 on the busiest, 20,000 steps each in 10 minutes
    assert r["budget_ms"] == pytest.approx(600e3 / (9 * 20000))


def test_bad_arguments():
    assert _bench().main(["--steps", "0"]) == 2
