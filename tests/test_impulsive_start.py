"""The column's acceleration at t = 0+ (studies/validation/impulsive_start.py): the exact field meets
its boundary conditions, and the models' free surfaces are read as docs/validation.md says."""

import numpy as np
import pytest

from taichi_mps.studies import validation
from taichi_mps.studies.validation import impulsive_start

A, H, G = 0.146, 0.292, 9.81


def test_exact_field_meets_the_boundary_conditions():
    s = np.linspace(0.02, 0.98, 25)
    ax, _ = impulsive_start.exact_acceleration(np.zeros_like(s), s * H, A, H)
    assert np.abs(ax).max() < 1e-9  # back wall: no flow through it
    _, ay = impulsive_start.exact_acceleration(s * A, np.zeros_like(s), A, H)
    assert np.abs(ay).max() < 1e-9  # floor
    ax, _ = impulsive_start.exact_acceleration(s * A, np.full_like(s, H), A, H)
    assert np.abs(ax).max() < 1e-6 * G  # top: P = 0 along it
    _, ay = impulsive_start.exact_acceleration(np.full_like(s, A), s * H, A, H, terms=20000)
    assert np.abs(ay / G + 1).max() < 0.02  # face: P = 0 along it, so free fall (slow series there)
    # incompressible: ∇·a = 0 inside (central differences)
    x, y, e = np.array([0.3, 0.5, 0.7]) * A, np.array([0.3, 0.5, 0.8]) * H, 1e-5
    div = (
        impulsive_start.exact_acceleration(x + e, y, A, H)[0]
        - impulsive_start.exact_acceleration(x - e, y, A, H)[0]
        + impulsive_start.exact_acceleration(x, y + e, A, H)[1]
        - impulsive_start.exact_acceleration(x, y - e, A, H)[1]
    ) / (2 * e)
    assert np.abs(div).max() < 1e-4 * G / A
    _, corner = impulsive_start.exact_acceleration([0.0], [H], A, H)
    assert corner[0] / G == pytest.approx(-0.89, abs=0.003)  # the top of the back wall


def test_a_model_that_holds_water_still_reads_near_zero_error():
    """Scores of the exact field itself: ratios 1, errors 0."""
    x, y = np.meshgrid(np.linspace(0.005, A - 0.005, 20), np.linspace(0.005, H - 0.005, 40))
    ax, ay = impulsive_start.exact_acceleration(x.ravel(), y.ravel(), A, H)
    s = impulsive_start.scores(x.ravel(), y.ravel(), ax, ay, 0.01, A, H)
    assert s["top_ratio"] == pytest.approx(1) and s["face_ratio"] == pytest.approx(1)
    assert s["rms"] < 1e-12


def test_the_mps_surface_gradient_feels_half_the_slope_the_corrected_one_all(tmp_path):
    """With the MPS gradient on free-surface particles (the default before 2026-12-22) the top row falls
    at about half the exact acceleration (~58 % of the pressure's slope); the default's corrected surface
    gradient reads the whole of it."""
    mps = impulsive_start.run({"surface_gradient": "mps"}, 0.02)
    corrected = impulsive_start.run({}, 0.02)
    assert 0.45 < mps["top_ratio"] < 0.7
    assert abs(corrected["top_ratio"] - 1) < 0.1
    assert corrected["rms"] < mps["rms"]


def test_validate_item_runs(tmp_path):
    out = str(tmp_path / "v")
    assert validation.main(["--out-dir", out, "--only", "impulsive", "--quick"]) == 0
    md = open(f"{out}/validation.md").read()
    assert "first instant" in md and "| before | 0.01 |" in md
