"""The validation harness, the speed-accuracy benchmark and the presets, at a tiny size.

These check that the harness runs and writes its outputs; they are not validation results
(see docs/validation.md for those)."""

import csv
import importlib.util
import json
import os

import numpy as np
import pytest

from taichi_mps import presets
from taichi_mps.core.scene import SceneError
from taichi_mps.studies import validation
from taichi_mps.studies.validation import items as validation_items

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = [
    "--quick",
    "--set",
    "slosh_end_time=0.6",
    "--set",
    "front_D=0.04",
    "--set",
    "front_end=0.15",
    "--set",
    "snap_D=0.04",
    "--set",
    "conv_D=0.04",
    "--set",
    "conv_end=0.1",
    "--set",
    "tank_D=0.04",
    "--set",
    "tank_end=0.2",
    "--set",
    "tank_avg=0.1",
    "--set",
    "conv_tank_D=0.04",
    "--set",
    "conv_tank_end=0.15",
    "--set",
    "conv_tank_avg=0.05",
]


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_validate_runs_all_items_tiny(tmp_path):
    out = str(tmp_path / "v")
    # sloshing: the sweep has its own tests; here the report from a sweep folder (below)
    assert validation.main(["--out-dir", out, "--only", "front,snapshots,convergence,hydrostatic"] + TINY) == 0
    for name in (
        "front.png",
        "snapshots.png",
        "convergence.png",
        "hydrostatic.png",
        "validation.md",
        "validation.csv",
        "validation.json",
    ):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    rows = _rows(os.path.join(out, "validation.csv"))
    items = {r["item"] for r in rows}
    assert {"front", "convergence", "hydrostatic"} <= items
    rms = [
        float(r["value"])
        for r in rows
        if r["item"] == "front" and r["quantity"] == "rms_vs_martin_moyce" and r["case"].startswith("nu=")
    ]
    assert len(rms) == len(validation.NU_VALUES) and all(np.isfinite(rms))
    ko = [
        float(r["value"]) for r in rows if r["case"] == "koshizuka_oka_mps" and r["quantity"] == "rms_vs_martin_moyce"
    ]
    assert ko and abs(ko[0] - 0.2904) < 1e-3
    md = open(os.path.join(out, "validation.md")).read()
    assert "Observed order" in md and "Hydrostatics" in md
    # the ν cases ran through the sweep: each its folder, batched over the embedded cluster's workers
    from taichi_mps.studies.sweep.cases import format_value
    from taichi_mps.studies.sweep.engine import cpu_cores

    batched = []
    for nu in validation.NU_VALUES:
        with open(os.path.join(out, "runs", "front", f"nu={format_value(nu)}", "summary.json")) as f:
            batched.append(json.load(f)["n_cases_batched"])
    n = len(validation.NU_VALUES)
    assert max(batched) == -(-n // min(cpu_cores(), n))


def test_validate_rejects_unknown_item(tmp_path, capsys):
    assert validation.main(["--out-dir", str(tmp_path), "--only", "front,nonsense"]) == 2
    assert "nonsense" in capsys.readouterr().err


def test_still_tank_metrics_tiny():
    r = validation.run_still_tank(0.04, 0.005, 0.2, 0.1)
    assert r["status"] == "completed"
    # even at 5 x 5 particles the pressure grows with depth roughly as rho g
    assert 0.7 < r["slope"] < 1.3
    assert r["layer_rms"] < 0.2 and r["noise_rms"] >= 0


def test_sloshing_report_against_linear_theory(tmp_path):
    from taichi_mps import theory

    rep = validation.Report(str(tmp_path))
    g, l, h, X0 = 9.81, 0.6, 0.36, 0.006
    w1 = theory.omega1(g, l, h)
    ratios = np.array([0.7, 0.8, 0.95, 1.2])
    lin = np.abs(theory.wall_elevation_amplitude(ratios * w1, X0, g, l, h)) / l
    res = dict(omega_ratio=ratios, amplitude_over_l=lin * 1.1, X0=X0, g=g, l=l, h=h, omega1=w1)
    validation._sloshing_report(rep, res)
    dev = [r["value"] for r in rep.rows if r["quantity"] == "relative_deviation"]
    assert np.allclose(dev, 0.1)
    off = [r["value"] for r in rep.rows if r["case"] == "off_resonance"]
    assert off and abs(off[0] - 0.1) < 1e-9
    assert os.path.getsize(tmp_path / "sloshing.png") > 0


def test_sloshing_from_a_sweep_folder(tmp_path):
    """validate --sweep-dir reads a finished sweep's sweep.csv / sweep.json."""
    from taichi_mps import theory

    g, l, h, X0 = 9.81, 0.6, 0.36, 0.006
    w1 = theory.omega1(g, l, h)
    d = tmp_path / "sweep"
    d.mkdir()
    with open(d / "sweep.csv", "w") as f:
        f.write("omega_ratio,omega,omega1,amplitude,amplitude_over_l,status\n")
        for r in (0.7, 0.8, 1.2, 1.3):
            a = abs(theory.wall_elevation_amplitude(r * w1, X0, g, l, h)) / l
            f.write(f"{r},{r * w1},{w1},{a * l},{a},completed\n")
        f.write(f"1.0,{w1},{w1},,,failed\n")
    (d / "sweep.json").write_text(
        json.dumps({"parameters": {"X0": X0, "g": g, "l": l, "h": h, "D": 0.01, "end_time": 20.0, "omega1": "linear"}})
    )
    out = str(tmp_path / "v")
    assert validation.main(["--out-dir", out, "--only", "sloshing", "--sweep-dir", str(d)]) == 0
    rows = _rows(os.path.join(out, "validation.csv"))
    dev = [float(r["value"]) for r in rows if r["quantity"] == "relative_deviation"]
    assert len(dev) == 4 and np.allclose(dev, 0, atol=1e-5)
    assert os.path.getsize(os.path.join(out, "sloshing.png")) > 0
    # a sweep without amplitudes leaves the item marked pending
    (d / "sweep.csv").write_text("omega_ratio,omega,omega1,amplitude,amplitude_over_l,status\n0.7,1,7,,,completed\n")
    assert validation.main(["--out-dir", out, "--only", "sloshing", "--sweep-dir", str(d)]) == 0
    assert "Pending" in open(os.path.join(out, "validation.md")).read()


def _tradeoff():
    spec = importlib.util.spec_from_file_location("tradeoff", os.path.join(ROOT, "benchmarks", "tradeoff.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pareto_front():
    tr = _tradeoff()
    t = [1.0, 2.0, 3.0, 4.0, 2.5]
    e = [0.5, 0.2, 0.3, 0.1, 0.2]
    assert tr.pareto(t, e) == [0, 1, 3]


def test_tradeoff_harness_tiny(tmp_path):
    tr = _tradeoff()
    out = str(tmp_path / "b")
    args = ["--grid", "tiny", "--out-dir", out, "--end-time", "0.08", "--tank-end", "0.1", "--tank-avg", "0.05"]
    args += ["--limit", "2"]
    assert tr.main(args) == 0
    rows = _rows(os.path.join(out, "tradeoff.csv"))
    assert len(rows) == 2 and {r["solver"] for r in rows} == {"cg", "jacobi"}
    for r in rows:
        assert r["status"] == "completed"
        for k in (
            "cpu_s",
            "wall_s",
            "particle_steps_per_s",
            "iterations_mean",
            "rms_vs_martin_moyce",
            "rms_vs_finest",
            "tank_layer_rms",
        ):
            assert np.isfinite(float(r[k])), k
    assert os.path.getsize(os.path.join(out, "tradeoff.png")) > 0
    assert "Pareto" in open(os.path.join(out, "tradeoff.md")).read()
    # the reference and the points ran through the sweep, one case a task, each in its folder; a second
    # run reads them back instead of running them again
    done = [os.path.join(out, "reference", "f64", "point_00", "summary.json")]
    done += [os.path.join(out, "points", "f64", f"point_{i:02d}", "summary.json") for i in (0, 1)]
    mtimes = [os.path.getmtime(p) for p in done]
    assert all(json.load(open(p))["n_cases_batched"] == 1 for p in done)
    assert tr.main(args + ["--no-tank"]) == 0
    assert [os.path.getmtime(p) for p in done] == mtimes


def test_tradeoff_set_runs_another_model_and_refuses_a_bad_one(tmp_path, capsys):
    tr = _tradeoff()
    out = str(tmp_path / "m")
    args = ["--grid", "tiny", "--out-dir", out, "--end-time", "0.05", "--no-tank", "--limit", "1"]
    try:
        assert tr.main(args + ["--set", "source_rate=slip"]) == 0
        for folder in ("reference", "points"):
            summary = json.load(open(os.path.join(out, folder, "f64", "point_00", "summary.json")))
            assert summary["parameters"]["source_rate"] == "slip"
        assert "source_rate=slip" in open(os.path.join(out, "tradeoff.md")).read()
        assert tr.main(args + ["--set", "source_rate=nope"]) == 2
        assert "source_rate" in capsys.readouterr().err
    finally:
        tr.MODEL.clear()


def test_tradeoff_lobovsky_columns(tmp_path):
    tr = _tradeoff()
    point = tr._pt(D=0.04)
    got = tr.run_lobovsky(point, str(tmp_path / "lob"))
    assert got["lobovsky_status"] == "completed" and got["lobovsky_D"] == 0.05
    assert set(got) == set(tr.LOBOVSKY_COLUMNS) and 0 <= got["lobovsky_pressures_in_band"] <= 4
    assert all(np.isfinite(got[k]) for k in ("lobovsky_arrival_error", "lobovsky_mean_P1", "lobovsky_mean_P4"))
    assert got["lobovsky_mean_P1"] > got["lobovsky_mean_P4"] > 0  # the deeper sensor reads more
    row = dict(point, label=tr.label(point), status="completed", n_particles=1, cpu_s=1.0, wall_s=1.0)
    row.update(particle_steps_per_s=1.0, iterations_mean=1.0, max_courant=0.1, rms_vs_martin_moyce=0.2)
    row.update(rms_vs_finest=0.1, tank_layer_rms=0.01, tank_noise_rms=0.0, **got)
    tr.write_markdown([row], str(tmp_path / "t.md"), "cpu_s", "header")
    text = open(tmp_path / "t.md").read()
    assert "arrival err" in text and f"{100 * got['lobovsky_arrival_error']:+.1f} %" in text


# ------------------------------------------------------------------ presets


def test_preset_overrides_scale_with_the_scene_and_set_wins():
    defaults = {"D": 0.01, "dt": 0.001, "nu": 1e-6, "end_time": 1.0}
    for name, pr in presets.PRESETS.items():
        ov, prec = presets.preset_overrides(name, defaults)
        assert ov["D"] == pytest.approx(0.01 * pr["D_scale"])
        assert ov["dt"] == pytest.approx(0.001 * pr["D_scale"] * pr["dt_scale"])
        for k, v in pr["numerics"].items():
            assert ov[k] == v
        assert prec == pr["precision"]
    # the user's --set wins; dt follows the user's D unless dt is set too
    ov, _ = presets.preset_overrides("fast", defaults, {"D": "0.02", "tol": "1e-8"})
    assert ov["D"] == "0.02" and ov["tol"] == "1e-8"
    assert ov["dt"] == pytest.approx(0.001 * 2.0 * presets.PRESETS["fast"]["dt_scale"])
    ov, _ = presets.preset_overrides("accurate", defaults, {"dt": 0.0004})
    assert ov["dt"] == 0.0004
    with pytest.raises(SceneError):
        presets.preset_overrides("turbo", defaults)


def test_cli_preset_applies(tmp_path):
    from taichi_mps import cli

    out = str(tmp_path / "c")
    scene = os.path.join(ROOT, "scenes", "dam_break.py")
    rc = cli.main(
        [
            scene,
            "--preset",
            "fast",
            "--set",
            "D=0.03",
            "--set",
            "end_time=0.02",
            "--movie",
            "none",
            "--quiet",
            "--out-dir",
            out,
        ]
    )
    assert rc == 0
    s = json.load(open(os.path.join(out, "summary.json")))
    pr = presets.PRESETS["fast"]
    assert s["parameters"]["D"] == pytest.approx(0.03)
    assert s["parameters"]["dt"] == pytest.approx(0.001 * 0.03 / 0.008 * pr["dt_scale"])
    for k, v in pr["numerics"].items():
        assert s["parameters"][k] == v
    if pr["precision"]:
        assert s["precision"] == pr["precision"]
    assert cli.main([scene, "--preset", "nope"]) == 2


def test_presets_are_points_of_the_benchmark_grid():
    """Each preset, applied to the dam break, is a point of the full trade-off grid (so the benchmark
    measures it and its plot marks it)."""
    tr = _tradeoff()
    labels = {tr.label(p) for p in tr.grid("full")}
    for name, point in presets.BENCHMARK_POINTS.items():
        assert set(point) == set(tr.BASE), name
        assert tr.label(point) in labels, (name, tr.label(point))


def test_front3d_item_tables_both_runs_against_the_references(tmp_path, monkeypatch):
    """item_front3d runs the 3D scene and the 2D one at the same D and Δt and tables each against
    the references. The runs are stood in for by records with known errors (the 3D scene itself is
    run against Martin & Moyce in tests/test_3d.py): the 3D 'front' is Martin & Moyce + 0.2, the 2D
    one Martin & Moyce − 0.1."""
    from taichi_mps.studies import reference

    mm = reference.load_front("martin_moyce")
    calls = []

    def fake_run(overrides, out_dir, arch="cpu", precision=None, quiet=True, scene_file="dam_break.py"):
        calls.append((scene_file, dict(overrides)))
        shift = 0.2 if scene_file == "dam_break_3d.py" else -0.1
        T = np.concatenate([[0.0], mm.T, [3.5]])
        Z = np.concatenate([[1.0], mm.Z, [mm.Z[-1] + 0.5]]) + shift
        n = 27108 if scene_file == "dam_break_3d.py" else 1208
        return dict(T=T, Z=Z, L=0.15, wall_s=1.0, summary=dict(n_particles=n, particles_lost=0, run_seconds=1.0))

    monkeypatch.setattr(validation_items, "run_dam_break", fake_run)
    # the item's two runs are calls on the sweep's engine: here in this process, so the stand-in runs
    monkeypatch.setattr(validation_items, "run_calls", lambda calls, **kw: [fn(*a, **k) for fn, a, k in calls])
    rep = validation.Report(str(tmp_path))
    rep.item = "front3d"
    cfg = dict(validation.SETTINGS["full"])
    validation.item_front3d(rep, cfg, "cpu", None, lambda m: None)
    # the 3D scene with the depth, the 2D scene at the same D and dt
    assert [c[0] for c in calls] == ["dam_break_3d.py", "dam_break.py"]
    assert calls[0][1]["depth"] == cfg["front3d_depth"] and "depth" not in calls[1][1]
    assert calls[0][1]["D"] == calls[1][1]["D"] == cfg["front3d_D"]
    assert calls[0][1]["dt"] == calls[1][1]["dt"]
    val = {(r["case"], r["quantity"]): r["value"] for r in rep.rows if r["item"] == "front3d"}
    assert val[("3d", "rms_vs_martin_moyce")] == pytest.approx(0.2)
    assert val[("2d", "rms_vs_martin_moyce")] == pytest.approx(0.1)
    assert val[("3d_vs_2d", "rms_difference")] == pytest.approx(0.3, abs=1e-6)
    assert os.path.getsize(tmp_path / "front_3d.png") > 0
    assert "| 3D | 27,108 |" in rep.sections["front3d"][-1]


def test_experiments_item_tables_both_models_at_two_resolutions(tmp_path, monkeypatch):
    """item_experiments runs Lobovsky and Martin & Moyce at two D for the default and the model before,
    as calls on the sweep's engine, and writes rows, a section and experiments.png. The runs (8 of them,
    too dear for the suite even at a tiny size) are stood in for: each writes the probes.csv and
    summary.json a run leaves and is scored by the real scores; the default's record is the experiment's
    median (arrival error 0, every mean in the band), the model before's the same 10 % late."""
    from taichi_mps.studies import reference
    from taichi_mps.studies.validation import experiments as ex

    rho, g, H = 1000.0, 9.81, ex.LOBOVSKY_H300["H"]
    med = ex.lobovsky_pressure().columns
    calls = []

    def fake_lobovsky(numerics, D, dt, out_dir, arch="cpu", end_T=6.1, precision=None):
        calls.append(("lobovsky", dict(numerics), D, dt, end_T))
        late = 1.1 if numerics else 1.0
        T = np.linspace(0, end_T, 1500)
        P = np.column_stack([np.interp(T / late, med["T"], med[f"P{k}_median"]) for k in range(1, 5)])
        t = T / np.sqrt(g / H)
        os.makedirs(out_dir)
        header = "t," + ",".join(f"p_wall_{k}" for k in range(4))
        np.savetxt(
            os.path.join(out_dir, "probes.csv"),
            np.column_stack([t, rho * g * H * P]),
            delimiter=",",
            header=header,
            comments="",
        )
        with open(os.path.join(out_dir, "summary.json"), "w") as f:
            json.dump(dict(parameters=dict(rho=rho, g=g)), f)
        return dict(ex.lobovsky_scores(t, rho * g * H * P, rho=rho, g=g), status="completed", wall_s=1.0)

    def fake_martin_moyce(numerics, D, dt, out_dir, arch="cpu", end_tau=7.6, precision=None):
        calls.append(("martin_moyce", dict(numerics), D, dt, end_tau))
        a = 0.146
        front, col = reference.load_front("martin_moyce"), ex.martin_moyce_column().columns
        t = np.linspace(0, end_tau / np.sqrt(g / a), 400)
        x = a * np.interp(t * np.sqrt(2 * g / a), front.T, front.Z)
        h = 2 * a * np.interp(t * np.sqrt(g / a), col["tau"], col["H"]) * (1.0 + 10 * D)
        return dict(ex.martin_moyce_scores(t, x, h, a, g=g), status="completed", wall_s=1.0)

    monkeypatch.setattr(ex, "lobovsky_run", fake_lobovsky)
    monkeypatch.setattr(ex, "martin_moyce_run", fake_martin_moyce)
    monkeypatch.setattr(validation_items, "run_calls", lambda calls, **kw: [fn(*a, **k) for fn, a, k in calls])
    out = str(tmp_path / "v")
    sets = ["--set", "exp_lobovsky_D=0.06", "--set", "exp_lobovsky_D_fine=0.05", "--set", "exp_lobovsky_end_T=6.1"]
    sets += ["--set", "exp_mm_D=0.0487", "--set", "exp_mm_D_fine=0.0365"]
    assert validation.main(["--out-dir", out, "--only", "experiments", "--quick"] + sets) == 0
    # both models, both cases, both resolutions, Δt from D
    assert len(calls) == 8 and {(c[0], c[2]) for c in calls} == {
        ("lobovsky", 0.06),
        ("lobovsky", 0.05),
        ("martin_moyce", 0.0487),
        ("martin_moyce", 0.0365),
    }
    assert all(c[3] == pytest.approx(ex.EXPERIMENT_DT_OVER_D * c[2]) for c in calls)
    assert {tuple(sorted(c[1].items())) for c in calls} == {(), tuple(sorted(ex.MODEL_BEFORE.items()))}
    rows = [r for r in _rows(os.path.join(out, "validation.csv")) if r["item"] == "experiments"]
    val = {(r["case"], r["quantity"]): float(r["value"]) for r in rows}
    assert all(np.isfinite(list(val.values())))
    for D in (0.06, 0.05):
        assert val[(f"default D={D:g}", "arrival_error")] == pytest.approx(0, abs=0.1)
        assert val[(f"before D={D:g}", "arrival_error")] == pytest.approx(10, abs=0.3)
        assert all(val[(f"default D={D:g}", f"mean_P{k}_in_band")] == 1 for k in range(1, 5))
    for model in ("default", "before"):
        assert (
            val[(f"{model} D=0.0365", "martin_moyce_column_rms")]
            < val[(f"{model} D=0.0487", "martin_moyce_column_rms")]
        )
        assert val[(f"{model} D=0.0487", "martin_moyce_front_rms")] < 0.01
    assert val[("experiment", "arrival_T")] == pytest.approx(2.446, abs=0.01)
    md = open(os.path.join(out, "validation.md")).read()
    assert "Against modern experiments" in md and "| before | 0.05 |" in md and "experiments.png" in md
    assert os.path.getsize(os.path.join(out, "experiments.png")) > 0
