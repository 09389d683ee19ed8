"""Sloshing (issue 4): forcing, the wall-elevation probe on surfaces built as particles, the amplitude
A*, the post-run summary, batched = alone, and the sweep command end to end (short, coarse runs)."""

import csv
import json
import math
import os

import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.core.forcing import Sway
from taichi_mps.core.scene import resolve_parameters
from taichi_mps.output.probes import ProbeKernels, WallElevationProbe, wall_elevation_numpy
from taichi_mps.output.sloshing import crest_amplitude, ramp_response
from taichi_mps.theory import linear_from_rest, omega1, omega_m, wall_elevation_amplitude

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLOSH = os.path.join(ROOT, "scenes", "slosh.py")


# ---------------------------------------------------------------- forcing and ω


def test_forcing_is_X0_omega2_cos_and_ramp_is_minus_Xdd():
    f = Sway(0.006, 7.0)
    for t in (0.0, 0.1, 1.234, 19.9):
        assert f(t) == pytest.approx((0.006 * 49.0 * math.cos(7.0 * t), 0.0), abs=1e-15)
    # ramp: f = -X'' of X = X0 cos(phase(t)), checked by central differences
    r = Sway(0.006, 5.0, 9.0, 10.0)
    h = 1e-4
    for t in (0.5, 3.0, 7.7):
        X = [0.006 * math.cos(r.phase(s)) for s in (t - h, t, t + h)]
        assert r(t)[0] == pytest.approx(-(X[0] - 2 * X[1] + X[2]) / h**2, rel=1e-5, abs=1e-7)
    assert r.omega_at(0.0) == 5.0 and r.omega_at(10.0) == 9.0 and r.omega_at(15.0) == 9.0
    assert r.phase(12.0) == pytest.approx(5.0 * 10 + 0.5 * 0.4 * 100 + 9.0 * 2, rel=1e-12)


def test_scene_omega_and_parameters():
    s = tm.load_scene(SLOSH, {"omega_ratio": "0.9", "end_time": "1"})
    n = s.particles.count(tm.FLUID)  # 60 x 36 on the square lattice; hex: within half a row
    assert abs(n * 1e-4 - 0.6 * 0.36) <= 0.6 * 0.01 * 0.5 + 1e-12
    h = s.info["depth"]  # the depth as built, by volume
    assert h == pytest.approx(n * 1e-4 / 0.6, rel=1e-12) and s.p.h == h
    assert abs(s.info["still_level"] - 0.36) <= 0.01
    w1 = omega1(9.81, 0.6, h)
    assert w1 == pytest.approx(omega1(9.81, 0.6, 0.36), rel=2e-3)
    assert s.info["omega1"] == pytest.approx(w1, rel=1e-12)
    assert s.info["omega"] == pytest.approx(0.9 * w1, rel=1e-12)
    assert s.body_force(0.0) == pytest.approx((0.006 * (0.9 * w1) ** 2, 0.0), rel=1e-12)
    assert s.body_force(0.3) == pytest.approx((0.006 * (0.9 * w1) ** 2 * math.cos(0.9 * w1 * 0.3), 0.0), rel=1e-12)
    seed = tm.load_scene(SLOSH, {"omega1": "seed"})
    assert seed.info["omega1"] == pytest.approx(omega1(9.81, 0.6, h, formula="seed"), rel=1e-12)
    assert seed.info["omega1"] / w1 == pytest.approx(1.022782, abs=1e-3)
    with pytest.raises(tm.SceneError):
        tm.load_scene(SLOSH, {"omega1": "bogus"})


# ---------------------------------------------------------------- the probe on built surfaces


def _surface_scene(D, l, h, surface, stray=None):
    """A tank holding fluid whose free surface is y = surface(x): a column of cells at x_i = (i+1/2)D
    holds the cells whose centres lie below surface(x_i)."""
    p = resolve_parameters({"D": D, "dt": 0.001, "nu": 1e-6, "end_time": 1.0, "lattice": "square"}, {})
    s = tm.Scene("surface", p)
    pts = []
    for i in range(int(round(l / D))):
        x = (i + 0.5) * D
        top = surface(x)
        pts += [(x, (j + 0.5) * D) for j in range(int(round(1.5 * h / D))) if (j + 0.5) * D < top]
    s.particles.add(np.array(pts), tm.FLUID)
    if stray is not None:
        s.particles.add(np.array([stray]), tm.FLUID)
    s.add_tank((0.0, 0.0), (l, 2 * h))
    return s


def _probe_readings(scenes, l, h, strips=(None,)):
    """The wall-elevation probe's readings of each scene, one batch for them all (one set of kernels):
    per strip, per scene; and each scene's fluid positions."""
    sim = tm.Simulation(scenes)
    kernels = ProbeKernels(sim)
    probes = [WallElevationProbe(l, h, strip=strip) for strip in strips]
    for probe in probes:
        probe.bind(sim, kernels)
    pos = [sim.positions(case=c)[sim.kinds(case=c) == tm.FLUID] for c in range(len(scenes))]
    return [probe.measure() for probe in probes], pos


def test_wall_elevation_probe_still_and_tilted_surfaces():
    D, l, h = 0.02, 0.6, 0.36
    s = 0.15
    surf = lambda x: h + s * (x - l / 2)  # noqa: E731
    sink = lambda x: h - s * (x - l / 2)  # noqa: E731   mirror image: left high, right low
    scenes = [
        _surface_scene(D, l, h, lambda x: h),
        # a stray particle above the right-hand strip (no fluid neighbour) must not count
        _surface_scene(D, l, h, surf, stray=(l - 0.5 * D, h + 0.2)),
        _surface_scene(D, l, h, surf),
        _surface_scene(D, l, h, sink),
    ]
    (narrow, wide), pos = _probe_readings(scenes, l, h, strips=(None, 6 * D))
    # still surface: exactly zero at both walls and on average
    assert np.allclose(narrow[0], 0.0, atol=1e-12)
    # tilted surface, slope s: the walls stand at -+ s l/2 = -+0.045 m
    eta = narrow[1]
    left, right, mean = eta
    expected = s * l / 2
    # the reading is the top of the column nearest the wall: within slope x strip plus D of the
    # elevation at the wall face
    assert right == pytest.approx(expected, abs=s * 2 * D + D)
    assert left == pytest.approx(-expected, abs=s * 2 * D + D)
    assert right > 0.02 and left < -0.02
    assert abs(mean) < D
    # and exactly what the documented rule gives on these positions (stray particle removed)
    ref = wall_elevation_numpy(pos[1][pos[1][:, 1] < h + 0.1], D, l, h)
    assert eta == pytest.approx(ref, abs=1e-12)
    assert narrow[2] == pytest.approx(ref, abs=1e-12)  # the same surface without the stray particle
    # a wider strip reaches columns further from the walls: lower readings on this surface
    assert wide[2][1] == pytest.approx(right, abs=1e-12)  # the highest column is still the wall's
    assert narrow[3][0] == pytest.approx(right, abs=1e-12) and narrow[3][1] == pytest.approx(left, abs=1e-12)


# ---------------------------------------------------------------- the amplitude A*


def test_crest_amplitude_on_synthetic_records():
    w = 5.0
    T = 2 * math.pi / w
    t = np.arange(0, 20.0 + 1e-9, 0.01)
    # steady sine with an offset: mean crest = A + offset, half height = A
    eta = 0.012 * np.cos(w * t + 0.3) + 0.002
    r = crest_amplitude(t, eta, T, n_periods=10)
    assert r["periods"] == 10
    assert r["amplitude"] == pytest.approx(0.014, abs=2e-5)
    assert r["half_height"] == pytest.approx(0.012, abs=2e-5)
    assert r["t_from"] == pytest.approx(20.0 - 10 * T)
    # only the last N periods count: a large transient before them is ignored ...
    eta2 = eta + np.where(t < 20.0 - 10.5 * T, 0.05, 0.0)
    assert crest_amplitude(t, eta2, T, 10)["amplitude"] == pytest.approx(r["amplitude"], abs=1e-12)
    # ... and the crests are the per-period maxima: a growing record gives their mean
    eta3 = (t / 20.0) * np.cos(w * t)
    r3 = crest_amplitude(t, eta3, T, 4)
    assert r3["periods"] == 4
    assert r3["amplitude"] == pytest.approx(np.mean(r3["crests"]))
    assert r3["crests"] == sorted(r3["crests"])
    assert 1 - 4 * T / 20 < r3["amplitude"] < 1.0
    # a record shorter than N periods uses the periods that fit; none: NaN
    assert crest_amplitude(t[t < 3 * T], eta[t < 3 * T], T, 10)["periods"] == 2
    assert math.isnan(crest_amplitude(t[t < 0.5 * T], eta[t < 0.5 * T], T, 10)["amplitude"])


def test_ramp_response_reads_crest_per_cycle():
    f = Sway(0.006, 4.0, 8.0, 20.0)
    t = np.arange(0, 20.0, 0.005)
    amp = lambda w: 0.01 + 0.002 * w / 4.0  # noqa: E731   response depending on the frequency
    eta = amp(f.omega_at(t)) * np.cos(f.phase(t))
    rows = ramp_response(t, eta, f, 4.0)
    assert len(rows) > 15
    assert np.all(np.diff(rows[:, 0]) > 0) and rows[0, 0] == pytest.approx(1.0, abs=0.15)
    assert rows[-1, 0] == pytest.approx(2.0, abs=0.1)
    # each cycle's crest is the response at that cycle's frequency (to its change within a cycle)
    assert np.allclose(rows[:, 1], amp(rows[:, 0] * 4.0), atol=2e-4)
    assert np.allclose(rows[:, 2], amp(rows[:, 0] * 4.0), atol=2e-4)


def test_linear_from_rest_starts_at_rest_sums_to_theory_and_grows_at_resonance():
    g, l, h, X0 = 9.81, 0.6, 0.36, 0.006
    w1 = omega1(g, l, h)
    t = np.arange(0, 20.0 + 1e-9, 0.01)
    w = 0.8 * w1
    e = linear_from_rest(t, w, X0, g, l, h)
    assert abs(e[0]) < 1e-15
    A = wall_elevation_amplitude(w, X0, g, l, h)
    # least squares on cos(wt) and the first free modes cos(w_m t): the forced part is A(w) of theory
    wm = [omega_m(k, g, l, h) for k in range(1, 7)]
    basis = np.stack([np.cos(w * t)] + [np.cos(v * t) for v in wm], axis=1)
    coef = np.linalg.lstsq(basis, e, rcond=None)[0]
    assert coef[0] == pytest.approx(A, rel=2e-3)
    assert coef[1] == pytest.approx(-0.9108 * A, rel=2e-3)  # mode 1: 91 % of A at w = 0.8 w1
    eps = 1e-6  # starts at rest: eta'(0) = 0
    assert abs(linear_from_rest(np.array([eps]), w, X0, g, l, h)[0] / eps) < 1e-3 * A * w
    # beating between the forced and free mode 1: the crests reach about 2A, never much more
    assert 1.85 * A < e.max() < 2.05 * A
    # at resonance the mode-1 term grows like C1 t sin(wt) / (2w): finite, secular
    r = linear_from_rest(t, w1, X0, g, l, h)
    k1 = math.pi / l
    C1 = X0 * w1**2 * 4 * math.tanh(k1 * h) / (l * k1)
    late = t > 18.0
    assert np.isfinite(r).all()
    assert np.abs(r[late]).max() == pytest.approx(C1 * 20.0 / (2 * w1), rel=0.05)


# ---------------------------------------------------------------- runs (coarse, short)

SHORT = {"D": "0.02", "tank_height": "0.6", "end_time": "0.25", "X0": "0.02"}


def test_batched_case_equals_the_same_case_alone():
    """Case 1 of a batch of three (different ω, so different forcing, surfaces and CG iterations)
    against the same scene run by itself: positions and probe values agree to solver tolerance,
    while the cases differ from each other by far more."""
    ratios = (0.8, 1.0, 1.3)
    scenes = [tm.load_scene(SLOSH, {**SHORT, "omega_ratio": r}) for r in ratios]
    sim = tm.Simulation(scenes)
    n_steps = 250
    kb = ProbeKernels(sim)
    probes = [
        WallElevationProbe(s.info["tank_width"], s.info["still_level"], half_row=s.info["probe_half_row"])
        for s in scenes
    ]
    for pr in probes:
        pr.bind(sim, kb)
    iters = []
    for _ in range(n_steps):
        sim.step()
        iters.append(sim.last_iterations.copy())
    iters = np.array(iters)
    eta_batched = probes[0].measure()
    pos_b = [sim.positions(case=c) for c in range(3)]
    vel_b = sim.velocities(case=1)
    assert iters[:, 0].sum() != iters[:, 2].sum()  # the cases really converge on their own

    alone_scene = tm.load_scene(SLOSH, {**SHORT, "omega_ratio": ratios[1]})
    alone = tm.Simulation(alone_scene)
    ka = ProbeKernels(alone)
    pa = WallElevationProbe(
        alone_scene.info["tank_width"], alone_scene.info["still_level"], half_row=alone_scene.info["probe_half_row"]
    )
    pa.bind(alone, ka)
    its_alone = []
    for _ in range(n_steps):
        alone.step()
        its_alone.append(alone.last_iterations[0])
    pos_a = alone.positions(case=0)
    D = alone.D
    assert np.abs(pos_b[1] - pos_a).max() < 1e-6 * D
    assert np.abs(vel_b - alone.velocities(case=0)).max() < 1e-5
    assert np.abs(eta_batched[1] - pa.measure()[0]).max() < 1e-6 * D
    assert np.abs(np.array(its_alone) - iters[:, 1]).max() <= 4  # same convergence (unroll block)
    # the neighbours in the batch are different flows: far more than the tolerance used above
    fluid = alone.kinds(case=0) == tm.FLUID
    assert np.abs(pos_b[0] - pos_a)[fluid].max() > 1e-3 * D
    assert np.abs(pos_b[2] - pos_a)[fluid].max() > 1e-3 * D


def test_slosh_cli_run_writes_probes_and_amplitude(tmp_path):
    from taichi_mps.cli import main

    out = tmp_path / "run"
    rc = main(
        [
            "scenes/slosh.py" if os.path.exists("scenes/slosh.py") else SLOSH,
            "--quiet",
            "--movie",
            "none",
            "--out-dir",
            str(out),
            "--set",
            "D=0.03",
            "--set",
            "tank_height=0.6",
            "--set",
            "end_time=0.75",
            "--set",
            "omega_ratio=1.3",
            "--set",
            "amp_periods=1",
            "--set",
            "X0=0.02",
        ]
    )
    assert rc == 0
    with open(out / "probes.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "eta_left", "eta_right", "eta_mean"]
    assert len(rows) == 1 + 76
    s = json.loads((out / "summary.json").read_text())
    assert "finalize_error" not in s
    h = s["parameters"]["h"]
    w1 = omega1(9.81, 0.6, h)
    assert s["omega1"] == pytest.approx(w1) and s["omega"] == pytest.approx(1.3 * w1)
    assert s["omega_ratio"] == 1.3
    data = np.array(rows[1:], float)
    T = 2 * math.pi / (1.3 * w1)
    last = data[:, 0] >= 0.75 - T - 1e-9
    assert s["amplitude_periods"] == 1
    assert s["amplitude"] == pytest.approx((data[last, 2] - data[last, 3]).max(), abs=2e-6)
    assert s["amplitude_above_h"] == pytest.approx(data[last, 2].max(), abs=2e-6)
    assert s["amplitude_over_l"] == pytest.approx(s["amplitude"] / 0.6)
    assert s["amplitude_theory"] == pytest.approx(abs(wall_elevation_amplitude(1.3 * w1, 0.02, 9.81, 0.6, h)))
    assert 0 < s["amplitude"] < 0.2


def test_sweep_command_writes_csv_and_plot(tmp_path):
    from taichi_mps.studies.sweep.cli import main

    out = tmp_path / "sw"
    rc = main(
        [
            "--ratios",
            "1.2,1.3",
            "--quiet",
            "--out-dir",
            str(out),
            "--set",
            "D=0.03",
            "--workers",
            "1",
            "--set",
            "tank_height=0.6",
            "--set",
            "end_time=0.75",
            "--set",
            "amp_periods=1",
        ]
    )
    assert rc == 0
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["omega_ratio"]) for r in rows] == [1.2, 1.3]
    assert all(r["status"] == "completed" for r in rows)
    h = json.loads((out / "sweep.json").read_text())["parameters"]["h"]
    for r in rows:
        assert float(r["amplitude_over_l"]) > 0
        th = abs(wall_elevation_amplitude(float(r["omega"]), 0.006, 9.81, 0.6, h)) / 0.6
        assert float(r["theory_over_l"]) == pytest.approx(th, rel=1e-5)
    assert (out / "sweep.png").stat().st_size > 10000
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["mode"] == "batched" and meta["workers"] == 1
    # the same sweep over 2 worker processes (one case each): the same answers
    out2 = tmp_path / "sw2"
    rc = main(
        [
            "--ratios",
            "1.2,1.3",
            "--quiet",
            "--out-dir",
            str(out2),
            "--set",
            "D=0.03",
            "--workers",
            "2",
            "--set",
            "tank_height=0.6",
            "--set",
            "end_time=0.75",
            "--set",
            "amp_periods=1",
            "--no-plot",
        ]
    )
    assert rc == 0 and json.loads((out2 / "sweep.json").read_text())["workers"] == 2
    with open(out2 / "sweep.csv") as f:
        rows2 = list(csv.DictReader(f))
    for a, b in zip(rows, rows2):
        assert float(b["amplitude_over_l"]) == pytest.approx(float(a["amplitude_over_l"]), rel=1e-6, abs=1e-9)
    assert main(["--workers", "0", "--out-dir", str(out)]) == 2
    assert main(["--ratios", "0.9,x", "--out-dir", str(out)]) == 2
    assert main(["--set", "omega_ratio=1", "--out-dir", str(out)]) == 2


def test_forced_response_recovers_the_steady_amplitude_from_a_record_that_beats():
    """On linear theory started from rest (forced + free modes, undamped) the fit at ω returns the
    steady |A(ω)| while A* does not; near resonance, where 20 s hold no beat, it says so (None)."""
    from taichi_mps.output.sloshing import forced_response

    g, l, h, X0 = 9.81, 0.6, 0.36, 0.006
    w1 = omega1(g, l, h)
    t = np.arange(0, 20.0 + 1e-9, 0.01)
    for r in (0.7, 0.8, 0.9, 1.1, 1.3):
        w = r * w1
        eta = linear_from_rest(t, w, X0, g, l, h)
        fit = forced_response(t, eta + 0.008, w, w1)  # a constant bias (the probe's) is fitted apart
        steady = abs(wall_elevation_amplitude(w, X0, g, l, h))
        assert fit["resolved"] and abs(fit["amplitude"] / steady - 1) < 3e-3, (r, fit["amplitude"], steady)
        assert abs(fit["free_omega"] / w1 - 1) < 0.01 and abs(fit["mean"] - 0.008) < 1e-4
        a_star = crest_amplitude(t, eta, 2 * np.pi / w)["amplitude"]
        assert a_star / steady > 1.1  # the mean crest of the beating record is not the steady amplitude
    miss = forced_response(t, linear_from_rest(t, 0.98 * w1, X0, g, l, h), 0.98 * w1, w1)
    assert not miss["resolved"] and miss["amplitude"] is None
    # the free mode off its theoretical frequency (a discrete tank's ω₁ is a few % off) is still found
    w, wf = 0.8 * w1, 1.04 * w1
    eta = 0.01 * np.cos(w * t) + 0.02 * np.cos(wf * t + 0.3)
    fit = forced_response(t, eta, w, w1)
    assert abs(fit["amplitude"] - 0.01) < 2e-4 and abs(fit["free_omega"] / wf - 1) < 3e-3
