"""Run-time guards (taichi_mps/guards.py) and short versions of the extremes of docs/extremes.md.

* NaN/inf: the run stops at the step it appears, the message names step, time and likely cause,
  exit code 1, and the outputs written so far are valid (probes finite, movie decodes, summary).
* Courant number: warned about above courant_warn, the run stops when the flow exceeds courant_stop.
* Viscous number: the explicit limit Vi* is the true stability limit of the MPS viscous step
  (a perturbation on the lattice grows just above it and decays just below), and runs above it are
  refused before they start.
* Pressure solver: unconverged steps are reported with the residual; max_unconverged in a row stop.
* Particles leaving the domain: dropped, counted in particles_lost, warned about; the run goes on.
"""

import json
import math
import os
import subprocess
import sys
import textwrap
import types

import imageio.v3 as iio
import numpy as np
import pytest

import taichi_mps as tm
from taichi_mps.core.weight import lattice_reference, weight_np
from taichi_mps.output import guards
from taichi_mps.output.runner import Runner

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DAM = os.path.join(ROOT, "scenes", "dam_break.py")


def _run(overrides, tmp_path, name="run", precision=None, **kw):
    sim = tm.Simulation(tm.load_scene(DAM, dict({"D": 0.02}, **overrides)), arch="cpu", precision=precision)
    said = []
    runner = Runner(sim, str(tmp_path / name), quiet=True, **kw)
    runner.guards.warn_fn = said.append
    return runner.run()[0], said


# ------------------------------------------------------------------ viscous limit


def _fake_sim(dim, re_over_D=2.1, kind=0, D=0.01):
    n0, lam = lattice_reference(D, re_over_D * D, dim, kind)
    return types.SimpleNamespace(
        D=D, re=re_over_D * D, re_lap=re_over_D * D, dim=dim, weight_code=kind, lap_coef=2 * dim / (lam * n0)
    )


def _viscous_growth(sim, vi, steps=400, n=24):
    """Explicit viscous steps u += dt nu <lap u> on a periodic n x n lattice; returns |u_end|/|u_0|."""
    D = sim.D
    m = int(math.ceil(sim.re_lap / D))
    offs = [(i, j) for i in range(-m, m + 1) for j in range(-m, m + 1) if (i, j) != (0, 0)]
    w = {o: float(weight_np(np.hypot(*o) * D, sim.re_lap, sim.weight_code)) for o in offs}
    rng = np.random.default_rng(1)
    u0 = rng.standard_normal((n, n))
    u = u0.copy()
    nu_dt = vi * D * D
    for _ in range(steps):
        lap = sum(wo * (np.roll(u, o, axis=(0, 1)) - u) for o, wo in w.items() if wo > 0)
        u = u + nu_dt * sim.lap_coef * lap
    return np.linalg.norm(u) / np.linalg.norm(u0)


@pytest.mark.parametrize("re_over_D", [2.1, 4.0])
def test_viscous_limit_is_the_stability_limit(re_over_D):
    sim = _fake_sim(2, re_over_D)
    lim = guards.viscous_limit(sim)
    assert _viscous_growth(sim, 0.97 * lim) < 1.0
    assert _viscous_growth(sim, 1.03 * lim) > 1e3


def test_viscous_limit_values():
    assert guards.viscous_limit(_fake_sim(2)) == pytest.approx(0.5145, abs=5e-4)
    assert guards.viscous_limit(_fake_sim(3)) == pytest.approx(0.4861, abs=5e-4)


def test_viscous_warning_and_refusal():
    sc = tm.load_scene(DAM, {"D": 0.02, "nu": 0.16, "lattice": "square"})  # nu dt / D^2 = 0.4: 78 % of 0.514
    sim = tm.Simulation(sc, arch="cpu")
    warns, errors = guards.start_check(sim)
    assert not errors and any("viscous number nu*dt/D^2 = 0.4 is 78%" in w for w in warns)
    sc = tm.load_scene(DAM, {"D": 0.02, "nu": 0.24, "lattice": "square"})  # 0.6 > 0.514
    sim = tm.Simulation(sc, arch="cpu")
    warns, errors = guards.start_check(sim)
    assert len(errors) == 1 and "above the explicit stability limit 0.514" in errors[0]
    assert "use dt <= 0.000857" in errors[0]


def test_fixed_scale_hyperviscosity_warns_where_dt_is_too_small_to_hold_the_lattice_mode():
    """hyperviscosity_time: its damping a step shrinks with dt while the HS source's lattice mode grows a
    fixed 0.4 % a step (model/fixed_hyperviscosity.py); below twice that the start warns, not with the
    adjoint source (no growing mode) nor at the scene's own dt."""
    fixed = {"D": 0.02, "hyperviscosity_time": 0.03}
    for over, warned in (({"dt": 1e-4}, True), ({"dt": 1e-4, "source": "adjoint"}, False), ({}, False)):
        sim = tm.Simulation(tm.load_scene(DAM, {**fixed, **over}), arch="cpu")
        warns, errors = guards.start_check(sim)
        assert not errors
        assert any("lattice-scale mode" in w for w in warns) == warned, (over, warns)


# ------------------------------------------------------------------ NaN / inf, through the command line

NAN_SCENE = """
    import math
    import taichi_mps as tm
    PARAMETERS = {"D": 0.02, "dt": 0.001, "nu": 1e-6, "end_time": 0.2}
    def build(p):
        s = tm.Scene("nan_case", p)
        s.add_fluid_box((0, 0), (0.1, 0.2))
        s.add_tank((0, 0), (0.4, 0.4))
        s.add_probe(tm.DamBreakProbe())
        # a broken body force: NaN from t = 0.05 s on
        s.body_force = lambda t: (math.nan, 0.0) if t >= 0.05 else (0.0, 0.0)
        return s
"""


def test_nan_stops_with_step_time_and_cause_and_valid_outputs(tmp_path):
    scene = tmp_path / "nan_case.py"
    scene.write_text(textwrap.dedent(NAN_SCENE))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "taichi_mps",
            str(scene),
            "--out-dir",
            str(out),
            "--quiet",
            "--frame-interval",
            "0.01",
            "--vtu",
            "--npz",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
    )
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1
    assert "non-finite" in err[0] and "step 51 " in err[0] and "t = 0.051 s" in err[0] and "likely cause" in err[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["steps"] == 51 and s["message"] in err[0]
    rows = np.genfromtxt(out / "probes.csv", delimiter=",", names=True)
    assert np.isfinite(rows["front_x"]).all() and rows["t"][-1] == pytest.approx(0.05)
    frames = list(iio.imiter(out / "nan_case.mp4"))
    assert len(frames) == 6 == s["frames"]  # t = 0 ... 0.05: the bad step is not drawn
    assert len(list((out / "npz").iterdir())) == 6
    for f in (out / "npz").iterdir():
        with np.load(f) as z:
            assert np.isfinite(z["position"]).all()
    assert not [f for f in os.listdir(out) if f.startswith(".") or f.endswith(".part")]


# ------------------------------------------------------------------ Courant number


def test_courant_stop_on_a_too_large_time_step(tmp_path):
    s, said = _run({"dt": 0.015, "end_time": 0.5}, tmp_path)
    assert s["status"] == "failed"
    assert "Courant number above 1 for" in s["message"] and "reduce dt to" in s["message"]
    assert s["steps"] < 33
    assert any("expected Courant number" in w for w in said)  # the start check warned first


def test_courant_warning_without_stop(tmp_path):
    s, said = _run({"dt": 0.005, "end_time": 0.4}, tmp_path)  # C up to 1.4 for a few splash particles
    assert s["status"] == "completed"
    assert s["max_courant"] > 0.5 and any("Courant number" in w for w in said)
    assert s["guard_warning_counts"]["courant"] == 1


def test_single_fast_particle_does_not_stop_the_run():
    sim = tm.Simulation(tm.load_scene(DAM, {"D": 0.02}), arch="cpu")
    g = guards.Guards(sim, warn=lambda s: None)
    v = np.zeros((sim.n, 2))
    v[np.nonzero(sim.kind0 == tm.FLUID)[0][:3], 0] = 50.0  # 3 of 98 fluid particles at C = 2.5
    sim.v.from_numpy(v)
    g.after_step(0, np.array([50.0]), np.array([10]), np.array([1e-8]))
    v[np.nonzero(sim.kind0 == tm.FLUID)[0][:4], 0] = 50.0  # 4 > max(3, 1 %): the flow
    sim.v.from_numpy(v)
    with pytest.raises(guards.GuardStop, match="for 4 of 98 fluid particles"):
        g.after_step(0, np.array([50.0]), np.array([10]), np.array([1e-8]))


# ------------------------------------------------------------------ the scan in the correction's kernel


def _fluid_speeds(sim):
    """Each case's max fluid speed from the host copies (the guard scan's reference)."""
    speed = np.linalg.norm(sim.velocities(), axis=1)
    fluid = sim.kinds() == tm.FLUID
    return np.array([speed[fluid & (sim.case0 == c)].max() for c in range(sim.n_cases)])


def test_the_step_scans_for_the_guards():
    """The correction's kernel scans the end state: its peak and per-case speeds are those of the
    particles (and of the guards' own scan kernel); a batch reads each case's; the guards take them."""
    sim = tm.Simulation([tm.load_scene("slosh", {"D": 0.03, "omega_ratio": r}) for r in (0.9, 1.1)], arch="cpu")
    g = guards.Guards(sim, warn=lambda s: None)
    sim.step(5)
    steps, peak = sim.scanned
    ref = _fluid_speeds(sim)
    assert steps == sim.steps and peak == pytest.approx(ref.max(), rel=1e-12)
    np.testing.assert_allclose(sim.fluid_speeds, ref, rtol=1e-12)
    assert guards._Scan(sim).scan() == pytest.approx(peak, rel=1e-12)
    g.check_step()
    np.testing.assert_allclose(g.courant_now, ref * sim.dt / sim.D, rtol=1e-12)


def test_a_stabilisation_that_moves_particles_after_the_correction_scans_on_its_own():
    sim = tm.Simulation(tm.load_scene(DAM, {"D": 0.02, "shifting": 0.01}), arch="cpu")
    g = guards.Guards(sim, warn=lambda s: None)
    sim.step(3)
    assert sim.scanned is None  # shifting moved the particles after the correction's scan
    g.check_step()  # the guards' own scan kernel
    assert g.courant_now[0] == pytest.approx(_fluid_speeds(sim)[0] * sim.dt / sim.D, rel=1e-12)


# ------------------------------------------------------------------ pressure solver


def test_unconverged_solver_stops_after_max_unconverged(tmp_path):
    s, said = _run({"end_time": 0.1, "max_iter": 1, "tol": 1e-12, "max_unconverged": 6}, tmp_path)
    assert s["status"] == "failed" and s["steps"] == 6
    assert "6 consecutive steps" in s["message"] and "residual" in s["message"]
    assert s["solver_unconverged_steps"] == 6 and s["solver_unconverged_max_run"] == 6
    assert any("did not converge at step 1 " in w and "residual" in w for w in said)


# ------------------------------------------------------------------ particles leaving the domain

JET = """
    import taichi_mps as tm
    PARAMETERS = {"D": 0.02, "dt": 0.001, "nu": 1e-6, "end_time": 0.5, "lattice": "square"}
    def build(p):
        s = tm.Scene("jet", p)
        s.add_tank((0, 0), (0.6, 0.2))
        s.add_fluid_box((0, 0), (0.2, 0.1))
        s.add_fluid_box((0.4, 0.1), (0.5, 0.16), velocity=(VX, VY))   # thrown up (and out if VX > 0)
        return s
"""


def test_particles_leaving_the_domain_are_dropped_and_counted(tmp_path):
    """A block thrown over the right wall leaves the domain sideways: dropped and counted."""
    path = tmp_path / "jet.py"
    path.write_text(textwrap.dedent(JET).replace("VX", "6.0").replace("VY", "6.0"))
    sim = tm.Simulation(tm.load_scene(str(path)), arch="cpu")
    said = []
    runner = Runner(sim, str(tmp_path / "out"), quiet=True)
    runner.guards.warn_fn = said.append
    s = runner.run()[0]
    assert s["status"] == "completed"
    assert s["particles_lost"] == 15  # the 5 x 3 thrown block, all of it
    assert any("left the domain" in w and "particles_lost" in w for w in said)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["particles_lost"] == 15


def test_splash_above_the_domain_falls_back(tmp_path):
    """The domain is open upwards: a block thrown straight up well above the domain's top (3.5 m/s:
    0.62 m up, the top is 0.47 m above the block) is kept and falls back into the tank."""
    path = tmp_path / "jet.py"
    path.write_text(
        textwrap.dedent(JET).replace("VX", "0.0").replace("VY", "3.5").replace('"end_time": 0.5', '"end_time": 0.8')
    )
    sim = tm.Simulation(tm.load_scene(str(path)), arch="cpu")
    top = sim.grid.hi[1]
    block = np.nonzero((sim.pos0[:, 0] > 0.39) & (sim.pos0[:, 1] > 0.09) & (sim.kind0 == 0))[0]
    assert len(block) == 15 and top - sim.pos0[block, 1].max() < 0.62
    highest = -1.0
    for _ in range(16):
        sim.step(50)
        highest = max(highest, sim.positions()[block, 1].max())
    assert highest > top  # it did rise above the domain
    assert sim.lost().sum() == 0 and sim.overflows()["cell"] == 0
    assert (sim.positions()[block, 1] < top).all()  # and came back down into the domain


# ------------------------------------------------------------------ short extremes (docs/extremes.md)


@pytest.mark.parametrize(
    "name,overrides,precision",
    [
        ("inviscid", {"nu": 0.0}, None),
        ("viscous 1e-2", {"nu": 1e-2}, None),
        ("coarse D", {"D": 0.04, "dt": 0.002}, None),
        ("f32", {}, "f32"),
    ],
)
def test_extremes_short_stay_stable(tmp_path, name, overrides, precision):
    s, said = _run(dict({"end_time": 0.3}, **overrides), tmp_path, precision=precision)
    assert s["status"] == "completed", s["message"]
    assert s["particles_lost"] == 0 and s["solver_unconverged_steps"] == 0
    assert s["max_courant"] < 1.0
    front = np.genfromtxt(tmp_path / "run" / "probes.csv", delimiter=",", names=True)["front_x"]
    assert front[-1] > 0.3  # the surge crossed most of the tank
