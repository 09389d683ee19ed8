"""The validation items: each runs its cases (runs.py), computes its numbers (metrics.py), draws its
figure (plots.py) and adds its rows and one markdown section to the Report (report.py).

Every item takes (rep, cfg, arch, precision, log): the Report, the resolution settings (runs.SETTINGS
with any --set), the Taichi arch and precision, and a one-line logger."""

import csv
import json
import os

import numpy as np

from ... import theory
from .. import reference
from ..sweep import run_calls
from ..sweep.cases import Case, format_value
from ..sweep.cli import main as sweep_main
from . import experiments as ex
from . import impulsive_start
from .metrics import (
    OFF_RESONANCE,
    REFERENCES,
    T_MAX,
    TANK_KEYS,
    convergence_order,
    front_difference,
    front_errors,
    layer_profile_difference,
    sloshing_deviations,
)
from .plots import (
    plot_convergence,
    plot_fronts,
    plot_hydrostatic,
    plot_lobovsky_pressures,
    plot_sloshing,
    plot_snapshots,
)
from .report import _fmt
from .runs import (
    DT_OVER_D,
    NU_VALUES,
    SNAPSHOT_TIMES,
    dam_break_snapshots,
    run_dam_break,
    run_still_tank,
    scaled_dt,
    sweep_dam_break,
)


def item_front(rep, cfg, arch, precision, log):
    runs = []
    lines = [
        "### Dam-break surge front (Fig. 2)",
        "",
        f"D = {cfg['front_D']:g} m, dt = {scaled_dt(cfg['front_D']):g} s; RMS and max |ΔZ| over the "
        f"reference points with T ≤ {T_MAX:g} (simulation interpolated at the reference times).",
        "",
        "| ν [m²/s] | RMS vs Martin & Moyce | max | RMS vs K&O MPS | RMS vs K&O experiment | run [s] |",
        "|---|---|---|---|---|---|",
    ]
    D = cfg["front_D"]
    sets = {"D": D, "dt": scaled_dt(D), "end_time": cfg["front_end"], "probe_interval": 0.005}
    # the ν cases share D and Δt: the sweep batches them in one Simulation per worker
    fronts = sweep_dam_break(
        os.path.join(rep.out_dir, "runs", "front"), {"nu": list(NU_VALUES)}, sets, arch=arch, precision=precision
    )
    for nu, r in zip(NU_VALUES, fronts):
        e = front_errors(r["T"], r["Z"])
        case = f"nu={nu:g}"
        for name, _ in REFERENCES:
            rep.add("front", case, f"rms_vs_{name}", e[name]["rms"])
            rep.add("front", case, f"max_vs_{name}", e[name]["max"])
        rep.add("front", case, "run_seconds", r["summary"]["run_seconds"], "s")
        lines.append(
            f"| {nu:g} | {_fmt(e['martin_moyce']['rms'])} | {_fmt(e['martin_moyce']['max'])} | "
            f"{_fmt(e['koshizuka_oka_mps']['rms'])} | {_fmt(e['koshizuka_experiment']['rms'])} | "
            f"{r['summary']['run_seconds']:.1f} |"
        )
        runs.append((f"this code, ν = {nu:g}", r))
        log(f"front nu={nu:g}: RMS vs M&M {e['martin_moyce']['rms']:.3f} ({r['wall_s']:.1f} s)")
    ko = reference.load_front("koshizuka_oka_mps")
    ko_rms = front_errors(ko.T, ko.Z)
    lines.append(
        f"| K&O (1996) MPS curve | {_fmt(ko_rms['martin_moyce']['rms'])} | "
        f"{_fmt(ko_rms['martin_moyce']['max'])} | — | {_fmt(ko_rms['koshizuka_experiment']['rms'])} | |"
    )
    rep.add("front", "koshizuka_oka_mps", "rms_vs_martin_moyce", ko_rms["martin_moyce"]["rms"])
    rep.add("front", "koshizuka_oka_mps", "rms_vs_koshizuka_experiment", ko_rms["koshizuka_experiment"]["rms"])
    plot_fronts(
        runs,
        os.path.join(rep.out_dir, "front.png"),
        f"Dam-break front, D = {cfg['front_D']:g} m (L = {runs[0][1]['L']:.3f} m)",
    )
    lines += ["", "![front](front.png)"]
    rep.section("\n".join(lines))
    return runs


def item_front3d(rep, cfg, arch, precision, log):
    """The 3D column (scenes/dam_break_3d.py: the column spans the channel, walls on all sides) next to
    the 2D one at the same D and Δt, against the experiments (issue 7)."""
    D, depth = float(cfg["front3d_D"]), float(cfg["front3d_depth"])
    dt = scaled_dt(D)
    common = {"D": D, "dt": dt, "nu": 1e-6, "end_time": cfg["front3d_end"], "probe_interval": 0.005}
    # two scenes, not a grid of one: calls on the sweep's engine, side by side
    r3, r2 = run_calls(
        [
            (
                run_dam_break,
                (dict(common, depth=depth), os.path.join(rep.out_dir, "runs", "front3d"), arch, precision),
                dict(scene_file="dam_break_3d.py"),
            ),
            (run_dam_break, (common, os.path.join(rep.out_dir, "runs", "front3d_2d"), arch, precision), {}),
        ],
        arch=arch,
    )
    log(f"front3d: 3D run, {r3['summary']['n_particles']} particles ({r3['wall_s']:.1f} s)")
    log(f"front3d: 2D run at the same D ({r2['wall_s']:.1f} s)")
    e3, e2 = front_errors(r3["T"], r3["Z"]), front_errors(r2["T"], r2["Z"])
    ko = reference.load_front("koshizuka_oka_mps")
    eko = front_errors(ko.T, ko.Z)
    d32 = front_difference(r3["T"], r3["Z"], r2["T"], r2["Z"])
    lines = [
        "### Dam-break front in 3D against 2D",
        "",
        f"`scenes/dam_break_3d.py` (the column L × 2L spanning a channel {depth:g} m deep, walls and "
        f"dummies on all sides) and `scenes/dam_break.py` at the same D = {D:g} m, Δt = {dt:g} s, "
        f"ν = 1e-6 m²/s; RMS and max |ΔZ| over the reference points with T ≤ {T_MAX:g}.",
        "",
        "| run | particles | lost | RMS vs Martin & Moyce | max | RMS vs K&O MPS | RMS vs K&O experiment | loop [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r, e in (("3D", r3, e3), ("2D", r2, e2)):
        s = r["summary"]
        case = label.lower()
        for name, _ in REFERENCES:
            rep.add("front3d", case, f"rms_vs_{name}", e[name]["rms"])
            rep.add("front3d", case, f"max_vs_{name}", e[name]["max"])
        rep.add("front3d", case, "n_particles", s["n_particles"])
        rep.add("front3d", case, "particles_lost", s.get("particles_lost", 0))
        rep.add("front3d", case, "run_seconds", s["run_seconds"], "s")
        lines.append(
            f"| {label} | {s['n_particles']:,} | {s.get('particles_lost', 0)} | "
            f"{_fmt(e['martin_moyce']['rms'])} | {_fmt(e['martin_moyce']['max'])} | "
            f"{_fmt(e['koshizuka_oka_mps']['rms'])} | {_fmt(e['koshizuka_experiment']['rms'])} | "
            f"{s['run_seconds']:.1f} |"
        )
    lines.append(
        f"| K&O (1996) MPS curve (2D) | | | {_fmt(eko['martin_moyce']['rms'])} | "
        f"{_fmt(eko['martin_moyce']['max'])} | — | {_fmt(eko['koshizuka_experiment']['rms'])} | |"
    )
    rep.add("front3d", "3d_vs_2d", "rms_difference", d32)
    lines += ["", f"RMS of Z(3D) − Z(2D) on T ∈ [0, {T_MAX:g}]: {d32:.3f}.", "", "![front 3D](front_3d.png)"]
    plot_fronts(
        [("this code, 3D", r3), ("this code, 2D", r2)],
        os.path.join(rep.out_dir, "front_3d.png"),
        f"Dam-break front, 3D (depth {depth:g} m) and 2D, D = {D:g} m",
    )
    rep.section("\n".join(lines))
    log(f"front3d: RMS vs M&M 3D {e3['martin_moyce']['rms']:.3f}, 2D {e2['martin_moyce']['rms']:.3f}")
    return r3, r2


def item_snapshots(rep, cfg, arch, precision, log):
    D = cfg["snap_D"]
    shots, info = dam_break_snapshots(
        {"D": D, "dt": scaled_dt(D), "nu": 1e-6},
        SNAPSHOT_TIMES,
        arch,
        precision,
        out_dir=os.path.join(rep.out_dir, "runs", "snapshots"),
    )
    plot_snapshots(shots, info, os.path.join(rep.out_dir, "snapshots.png"))
    times = ", ".join(f"{s['t']:g}" for s in shots)
    status = "" if info["status"] == "completed" else f" Status: {info['status']}."
    rep.section(
        "### Dam-break snapshots (Fig. 1)\n\n"
        f"ν = 1e-6 m²/s, D = {D:g} m; t = {times} s.{status}\n\n"
        "![snapshots](snapshots.png)"
    )
    log("snapshots written" + (f" ({info['status']})" if status else ""))


def item_convergence(rep, cfg, arch, precision, log):
    D0 = cfg["conv_D"]
    cases = []
    for f in (1, 2, 4):  # D, D/2, D/4 at a fixed Courant number: pairs (D, Δt), not a product
        D = D0 / f
        ov = {"D": D, "dt": scaled_dt(D), "nu": 1e-6, "end_time": cfg["conv_end"], "probe_interval": 0.005}
        cases.append(Case(len(cases), {"D": D}, ov, f"D={format_value(D)}"))
    fronts = sweep_dam_break(
        os.path.join(rep.out_dir, "runs", "convergence"), cases=cases, arch=arch, precision=precision
    )
    for r in fronts:
        r["rms_mm"] = front_errors(r["T"], r["Z"])["martin_moyce"]["rms"]
        log(f"convergence front D={r['D']:g}: {r['summary']['n_particles']} particles, {r['wall_s']:.1f} s")
    fin = fronts[-1]
    for r in fronts:
        r["err_vs_finest"] = front_difference(r["T"], r["Z"], fin["T"], fin["Z"]) if r is not fin else 0.0
        r["col_vs_finest"] = front_difference(r["T"], r["H"], fin["T"], fin["H"]) if r is not fin else 0.0
    # the tanks sample the fluid every few steps in the run itself: calls on the sweep's engine
    tank_Ds = [cfg["conv_tank_D"] / f for f in (1, 2, 4)]
    calls = [
        (
            run_still_tank,
            (D, scaled_dt(D), cfg["conv_tank_end"], cfg["conv_tank_avg"], cfg["tank_W"], cfg["tank_H"]),
            dict(arch=arch, precision=precision, out_dir=os.path.join(rep.out_dir, "runs", f"conv_tank_D{D:g}")),
        )
        for D in tank_Ds
    ]
    tanks = run_calls(calls, arch=arch)
    for D, r in zip(tank_Ds, tanks):
        log(
            f"convergence tank D={D:g}: {r['n_particles']} particles, {r['wall_s']:.1f} s, "
            f"layer error {r['layer_rms']:.4f}"
        )
    tf = tanks[-1]["_profile"] if "_profile" in tanks[-1] else None
    for r in tanks:
        if r is tanks[-1] or tf is None or "_profile" not in r:
            r["p_err_vs_finest"] = 0.0 if r is tanks[-1] else float("nan")
            continue
        r["p_err_vs_finest"] = layer_profile_difference(r["_profile"], tf)
    p_front_fin = convergence_order([r["D"] for r in fronts[:-1]], [r["err_vs_finest"] for r in fronts[:-1]])
    p_front_mm = convergence_order([r["D"] for r in fronts], [r["rms_mm"] for r in fronts])
    p_col_fin = convergence_order([r["D"] for r in fronts[:-1]], [r["col_vs_finest"] for r in fronts[:-1]])
    p_tank_fin = convergence_order([r["D"] for r in tanks[:-1]], [r["p_err_vs_finest"] for r in tanks[:-1]])
    p_tank_th = convergence_order([r["D"] for r in tanks], [r["layer_rms"] for r in tanks])
    z_end = [float(np.interp(min(T_MAX, r["T"][-1]), r["T"], r["Z"])) for r in fronts]
    p_rich = theory.richardson_order(z_end[0], z_end[1], z_end[2], 2.0)
    lines = [
        "### Convergence",
        "",
        f"Dam break (ν = 1e-6, to t = {cfg['conv_end']:g} s) and still tank ({cfg['tank_W']:g} × "
        f"{cfg['tank_H']:g} m, settled {cfg['conv_tank_end']:g} s, averaged over the last "
        f"{cfg['conv_tank_avg']:g} s) at D, D/2, D/4, Δt = {DT_OVER_D:g}·D (fixed Courant number).",
        "",
        "| D [m] (front / tank) | particles | front RMS vs finest | column height RMS vs finest | "
        "front RMS vs M&M | Z(T=3) | tank particles | tank P vs finest | tank P vs ρg(H−y) | tank P noise | "
        "run [s] (front + tank) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, tk, z in zip(fronts, tanks, z_end):
        case = f"D={r['D']:g}"
        rep.add("convergence", case, "front_rms_vs_finest", r["err_vs_finest"])
        rep.add("convergence", case, "column_height_rms_vs_finest", r["col_vs_finest"])
        rep.add("convergence", case, "front_rms_vs_martin_moyce", r["rms_mm"])
        rep.add("convergence", case, "front_Z_at_T3", z)
        rep.add("convergence", f"tank D={tk['D']:g}", "tank_p_vs_finest", tk["p_err_vs_finest"], "rho g H")
        rep.add("convergence", f"tank D={tk['D']:g}", "tank_layer_rms_vs_hydrostatic", tk["layer_rms"], "rho g H")
        rep.add("convergence", f"tank D={tk['D']:g}", "tank_noise_rms", tk["noise_rms"], "rho g H")
        lines.append(
            f"| {r['D']:g} / {tk['D']:g} | {r['summary']['n_particles']} | "
            f"{_fmt(r['err_vs_finest'], 4)} | {_fmt(r['col_vs_finest'], 4)} | {_fmt(r['rms_mm'])} | "
            f"{z:.3f} | {tk['n_particles']} | "
            f"{_fmt(tk['p_err_vs_finest'], 4)} | {_fmt(tk['layer_rms'], 4)} | {_fmt(tk['noise_rms'], 4)} | "
            f"{r['wall_s']:.0f} + {tk['wall_s']:.0f} |"
        )
    for q, v in (
        ("order_front_vs_finest", p_front_fin),
        ("order_front_vs_martin_moyce", p_front_mm),
        ("order_column_height_vs_finest", p_col_fin),
        ("order_front_Z_T3_richardson", p_rich),
        ("order_tank_vs_finest", p_tank_fin),
        ("order_tank_vs_hydrostatic", p_tank_th),
    ):
        rep.add("convergence", "all", q, v)
    lines += [
        "",
        f"Observed order (log-log slope of error against D): front vs finest **{_fmt(p_front_fin, 2)}** "
        f"(two points), column height vs finest {_fmt(p_col_fin, 2)}, front vs Martin & Moyce {_fmt(p_front_mm, 2)}, Richardson order of Z(T = 3) "
        f"{_fmt(p_rich, 2)}; tank pressure vs finest {_fmt(p_tank_fin, 2)}, tank pressure vs "
        f"ρg(H−y) {_fmt(p_tank_th, 2)}.",
        "",
        "![convergence](convergence.png)",
    ]
    plot_convergence(fronts, tanks, os.path.join(rep.out_dir, "convergence.png"))
    rep.section("\n".join(lines))
    return fronts, tanks


def item_hydrostatic(rep, cfg, arch, precision, log):
    D = cfg["tank_D"]
    r = run_still_tank(
        D,
        scaled_dt(D),
        cfg["tank_end"],
        cfg["tank_avg"],
        cfg["tank_W"],
        cfg["tank_H"],
        arch=arch,
        precision=precision,
        out_dir=os.path.join(rep.out_dir, "runs", "hydrostatic"),
    )
    for q in TANK_KEYS + ("speed_rms_max", "speed_rms_end", "iterations_mean", "wall_s"):
        rep.add(
            "hydrostatic",
            f"D={D:g}",
            q,
            r.get(q, float("nan")),
            {"H_fit": "m", "wall_s": "s", "speed_rms_max": "m/s", "speed_rms_end": "m/s"}.get(q, ""),
        )
    hist = r.get("_profile", {}).get("history")
    onset = ""
    if hist is not None and len(hist):
        quiet = hist[hist[:, 0] <= 0.5]
        if len(quiet):
            rep.add("hydrostatic", f"D={D:g}", "inst_rms_up_to_0.5s", float(quiet[:, 2].mean()))
            rep.add("hydrostatic", f"D={D:g}", "speed_rms_at_0.5s", float(quiet[-1, 1]), "m/s")
            onset = (
                f"| RMS fluid speed at t = 0.5 s / at the end / largest | {quiet[-1, 1]:.3f} / "
                f"{r['speed_rms_end']:.3f} / {r['speed_rms_max']:.3f} m/s |\n"
                f"| instantaneous P error, mean over t ≤ 0.5 s | {quiet[:, 2].mean():.4f} |"
            )
    if "_profile" in r:
        plot_hydrostatic(r, os.path.join(rep.out_dir, "hydrostatic.png"))
    rep.section(
        "\n".join(
            [
                "### Hydrostatics (still tank)",
                "",
                f"{cfg['tank_W']:g} × {cfg['tank_H']:g} m of water ({r['n_fluid']} fluid particles, D = {D:g} m, "
                f"Δt = {r['dt']:g} s, ν = 1e-6), run {cfg['tank_end']:g} s, pressure averaged over the last "
                f"{cfg['tank_avg']:g} s; errors in units of ρgH = {1000 * 9.81 * r['H']:.0f} Pa. Status: {r['status']}.",
                "",
                "| quantity | value |",
                "|---|---|",
                f"| profile RMS, time-mean P vs ρg(H−y) (per particle) | {_fmt(r['profile_rms'], 4)} |",
                f"| depth-profile RMS (layer means) | {_fmt(r['layer_rms'], 4)} |",
                f"| temporal noise RMS, P − time-mean P | {_fmt(r['noise_rms'], 4)} |",
                f"| instantaneous RMS, P vs ρg(H−y) | {_fmt(r['inst_rms'], 4)} |",
                f"| fitted slope −dP/dy / ρg | {_fmt(r['slope'], 4)} |",
                f"| fitted zero-pressure height H_fit (fill height H = {r['H']:g} m) | {_fmt(r['H_fit'], 4)} m |",
                f"| bottom layer P / ρg(H − y) | {_fmt(r['bottom'], 4)} |",
                f"| particle drift since t = 0, max / median [D] | {_fmt(r['drift_max_D'], 2)} / {_fmt(r['drift_median_D'], 2)} |",
                f"| mean solver iterations | {r['iterations_mean']:.1f} |",
            ]
            + ([onset] if onset else [])
            + [
                "",
                "The right panel follows the whole run: whether the tank stays still (RMS speed, pressure error "
                "and median particle drift, sampled every 0.04 s).",
                "",
                "![hydrostatic](hydrostatic.png)",
            ]
        )
    )
    log(f"hydrostatic D={D:g}: profile {r['profile_rms']:.4f}, noise {r['noise_rms']:.4f} ({r['wall_s']:.1f} s)")
    return r


SLOSH_QUICK_RATIOS = "0.7,0.9,1.1,1.3"


def read_sweep(sweep_dir):
    """A sweep's results (``python -m taichi_mps.sweep`` output: sweep.csv, sweep.json) as the dict
    :func:`_sloshing_report` takes."""
    with open(os.path.join(sweep_dir, "sweep.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("amplitude_over_l") not in (None, "", "None", "nan")]
    if not rows:
        raise ValueError("sweep.csv has no case with an amplitude_over_l")
    with open(os.path.join(sweep_dir, "sweep.json")) as f:
        meta = json.load(f)
    p = meta.get("parameters", {})

    def col(key):
        try:
            return np.array([float(r[key]) if r.get(key) not in (None, "", "None") else np.nan for r in rows])
        except (KeyError, ValueError):
            return None

    out = {}
    fr = col("theory_from_rest_over_l")
    if fr is not None and np.isfinite(fr).any():
        out["theory_from_rest_over_l"] = fr
    return dict(
        out,
        omega_ratio=np.array([float(r["omega_ratio"]) for r in rows]),
        amplitude_over_l=np.array([float(r["amplitude_over_l"]) for r in rows]),
        omega1=float(rows[0]["omega1"]),
        X0=float(p["X0"]),
        g=float(p.get("g", 9.81)),
        l=float(p["l"]),
        h=float(p["h"]),
        end_time=float(p.get("end_time", float("nan"))),
        D=float(p.get("D", float("nan"))),
        omega1_formula=p.get("omega1", "linear"),
        wall_seconds=meta.get("wall_seconds"),
        mode=meta.get("mode"),
        dir=sweep_dir,
    )


def item_sloshing(rep, cfg, arch, precision, log, quick, sweep_dir=None):
    """Runs ``python -m taichi_mps.sweep`` (or reads an existing sweep's folder, ``--sweep-dir``)."""
    if sweep_dir is None:
        sweep_dir = os.path.join(rep.out_dir, "runs", "sweep")
        argv = ["--out-dir", sweep_dir, "--quiet", "--arch", arch]
        if quick:
            argv += ["--ratios", SLOSH_QUICK_RATIOS]
        for key in ("D", "dt", "end_time"):
            if cfg.get("slosh_" + key):
                argv += ["--set", f"{key}={cfg['slosh_' + key]:g}"]
        if precision:
            argv += ["--precision", precision]
        log(f"sloshing: python -m taichi_mps.sweep {' '.join(argv)}")
        rc = sweep_main(argv)
        if rc not in (0, 1):
            raise RuntimeError(f"the sweep failed (exit {rc})")
    try:
        res = read_sweep(sweep_dir)
    except (OSError, KeyError, ValueError) as e:
        rep.add("sloshing", "all", "status", "pending")
        rep.section(
            f"### Sloshing amplitude response (Fig. 3)\n\n**Pending**: the sweep in `{sweep_dir}` gave "
            f"no amplitudes to compare ({type(e).__name__}: {e})."
        )
        log(f"sloshing: pending ({e})")
        return None
    log(f"sloshing: {len(res['omega_ratio'])} cases from {sweep_dir}")
    return _sloshing_report(rep, res)


def _sloshing_report(rep, res):
    """``res``: dict with omega_ratio, amplitude_over_l (arrays), X0, g, l, h, omega1 (and optional
    theory_from_rest_over_l). Tabulates the deviation from linear theory off resonance; draws sloshing.png."""
    dev = sloshing_deviations(res)
    plot_sloshing(res, dev, os.path.join(rep.out_dir, "sloshing.png"))
    w1 = float(res["omega1"])
    lines = [
        "### Sloshing amplitude response (Fig. 3)",
        "",
        f"Sweep of the shaken tank (l = {res['l']:g} m, h = {res['h']:g} m, X₀ = {res['X0']:g} m"
        + (f", D = {res['D']:g} m, {res['end_time']:g} s a case" if "D" in res else "")
        + f"; ω₁ = {w1:.4f} rad/s"
        + (f", {res['omega1_formula']} formula" if "omega1_formula" in res else "")
        + "); A* as defined by the sweep (mean crest over the last forcing periods) against the linear "
        "steady-state wall elevation |A(ω)| (`theory.wall_elevation_amplitude`). Deviation = "
        f"(A* − |A|)/|A|; 'off resonance' is |ω/ω₁ − 1| ≥ {OFF_RESONANCE:g}.",
        "",
        "| ω/ω₁ | A*/l (MPS) | \\|A\\|/l (linear, steady) | deviation | A*/l linear from rest | deviation |",
        "|---|---|---|---|---|---|",
    ]
    for ri, ai, li, fi, d, d_fr, off in zip(
        dev["ratio"],
        dev["amplitude"],
        dev["linear"],
        dev["from_rest"],
        dev["deviation"],
        dev["deviation_from_rest"],
        dev["off"],
    ):
        case = f"omega_ratio={ri:g}"
        rep.add("sloshing", case, "amplitude_over_l", float(ai))
        rep.add("sloshing", case, "linear_amplitude_over_l", float(li))
        rep.add("sloshing", case, "relative_deviation", float(d))
        if np.isfinite(fi):
            rep.add("sloshing", case, "linear_from_rest_over_l", float(fi))
            rep.add("sloshing", case, "relative_deviation_from_rest", float(d_fr))
        note = "" if off else " (near resonance)"
        lines.append(
            f"| {ri:g} | {ai:.4f} | {li:.4f} | {d:+.1%}{note} | "
            + (f"{fi:.4f} | {d_fr:+.1%}{note} |" if np.isfinite(fi) else "— | — |")
        )
    if dev["mean_abs_deviation"] is not None:
        m = dev["mean_abs_deviation"]
        rep.add("sloshing", "off_resonance", "mean_abs_relative_deviation", m)
        text = (
            f"Off resonance (|ω/ω₁ − 1| ≥ {OFF_RESONANCE:g}) the mean |deviation| from the steady linear |A| is {m:.1%}"
        )
        m_fr = dev["mean_abs_deviation_from_rest"]
        if m_fr is not None:
            rep.add("sloshing", "off_resonance", "mean_abs_relative_deviation_from_rest", m_fr)
            text += f", from the linear from-rest A* (same protocol) {m_fr:.1%}"
        lines += ["", text + "."]
    lines += ["", "![sloshing](sloshing.png)"]
    rep.section("\n".join(lines))
    return res


#: the models put side by side against the experiments
EXPERIMENT_MODELS = {"default": {}, "before": ex.MODEL_BEFORE}


def _band(r, k):
    """Mean P_k over the window, '✓' when inside the experiment's 2.5–97.5 % band."""
    return f"{_fmt(r[f'mean_P{k}'], 2)}{' ✓' if r[f'mean_P{k}_in_band'] else ''}"


def item_experiments(rep, cfg, arch, precision, log):
    """Lobovsky et al. 2014 (H = 0.3 m) and the Martin & Moyce column, each at two resolutions, for the
    default model and the model before issue 29, as calls on the sweep's engine
    (:func:`experiments.experiment_calls`); scores by :mod:`experiments`."""
    lob_D = (cfg["exp_lobovsky_D"], cfg["exp_lobovsky_D_fine"])
    mm_D = (cfg["exp_mm_D"], cfg["exp_mm_D_fine"])
    specs, calls = ex.experiment_calls(
        EXPERIMENT_MODELS,
        os.path.join(rep.out_dir, "runs", "experiments"),
        lobovsky_D=lob_D,
        martin_moyce_D=mm_D,
        arch=arch,
        lobovsky_end_T=cfg["exp_lobovsky_end_T"],
        martin_moyce_end_tau=cfg["exp_mm_end_tau"],
        precision=precision,
    )
    results = run_calls(calls, arch=arch)
    runs = {(s["variant"], s["case"], s["D"]): dict(s, **r) for s, r in zip(specs, results)}
    lines = [
        "### Against modern experiments (Lobovsky et al. 2014, Martin & Moyce 1952)",
        "",
        "The default model and the model before issue 29 ("
        + ", ".join(f"{k}={v}" for k, v in ex.MODEL_BEFORE.items())
        + f"), Δt = {ex.EXPERIMENT_DT_OVER_D:g}·D s/m. Lobovsky, H = 0.3 m: T = t√(g/H), p/(ρgH); arrival: P1 "
        f"(3 mm) first above {ex.ARRIVAL_THRESHOLD:g}; means over T ∈ [{ex.MEAN_WINDOW[0]:g}, {ex.MEAN_WINDOW[1]:g}], "
        "✓ inside the experiment's 2.5–97.5 % band. Martin & Moyce: front RMS of Z over T ≤ 3 (Table 2), column "
        "RMS of η/(2a) over Table 6.",
        "",
        "| model | D (Lob.) [m] | P1 arrival T | err % | mean P1 | mean P2 | mean P3 | mean P4 | D (M&M) [m] | "
        "M&M front RMS | M&M column RMS | status | run [s] (Lob. + M&M) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for model in EXPERIMENT_MODELS:
        for dl, dm in zip(lob_D, mm_D):
            lob, mm = runs[(model, "lobovsky", dl)], runs[(model, "martin_moyce", dm)]
            case_l, case_m = f"{model} D={dl:g}", f"{model} D={dm:g}"
            rep.add("experiments", case_l, "arrival_T", lob["arrival"], "T")
            rep.add("experiments", case_l, "arrival_error", 100 * lob["arrival_error"], "%")
            for k in range(1, 5):
                rep.add("experiments", case_l, f"mean_P{k}", lob[f"mean_P{k}"], "rho g H")
                rep.add("experiments", case_l, f"mean_P{k}_in_band", int(lob[f"mean_P{k}_in_band"]))
            rep.add("experiments", case_m, "martin_moyce_front_rms", mm["front_rms"])
            rep.add("experiments", case_m, "martin_moyce_column_rms", mm["column_rms"])
            status = (
                "completed" if lob["status"] == mm["status"] == "completed" else f"{lob['status']} / {mm['status']}"
            )
            lines.append(
                f"| {model} | {dl:g} | {_fmt(lob['arrival'])} | {_fmt(100 * lob['arrival_error'], 1)} | "
                + " | ".join(_band(lob, k) for k in range(1, 5))
                + f" | {dm:g} | {_fmt(mm['front_rms'])} | {_fmt(mm['column_rms'])} | {status} | "
                f"{lob['wall_s']:.0f} + {mm['wall_s']:.0f} |"
            )
            log(
                f"experiments {model} D={dl:g}/{dm:g}: arrival {lob['arrival']:.3f} "
                f"({100 * lob['arrival_error']:+.1f} %), M&M column RMS {mm['column_rms']:.3f}"
            )
    e = runs[("default", "lobovsky", lob_D[0])]
    rep.add("experiments", "experiment", "arrival_T", e["arrival_exp"], "T")
    for k in range(1, 5):
        rep.add("experiments", "experiment", f"mean_P{k}", e[f"mean_P{k}_median"], "rho g H")
    lines.append(
        f"| **experiment** (median; band) | – | {e['arrival_exp']:.3f} | ±2 | "
        + " | ".join(
            f"{e[f'mean_P{k}_median']:.2f} ({e[f'mean_P{k}_q025']:.2f}–{e[f'mean_P{k}_q975']:.2f})" for k in range(1, 5)
        )
        + " | – | 0 | ≤ 0.03 | | |"
    )
    fine = runs[("default", "lobovsky", min(lob_D))]
    data = np.genfromtxt(os.path.join(fine["out_dir"], "probes.csv"), delimiter=",", names=True)
    with open(os.path.join(fine["out_dir"], "summary.json")) as f:
        par = json.load(f)["parameters"]
    rho, g, H = float(par["rho"]), float(par["g"]), ex.LOBOVSKY_H300["H"]
    P = np.column_stack([data[c] for c in data.dtype.names if c.startswith("p_wall_")]) / (rho * g * H)
    plot_lobovsky_pressures(
        data["t"] * np.sqrt(g / H),
        P,
        ex.lobovsky_pressure().columns,
        os.path.join(rep.out_dir, "experiments.png"),
        f"Lobovsky et al. 2014, H = 0.3 m: the default model at D = {min(lob_D):g} m",
    )
    lines += ["", "![experiments](experiments.png)"]
    rep.section("\n".join(lines))
    return runs


def item_impulsive(rep, cfg, arch, precision, log):
    """The column's acceleration at t = 0+ against potential flow (:mod:`impulsive_start`) at two D,
    for the default model and the model before issue 29: how much of the pressure's slope the
    free-surface particles feel."""
    lines = [
        "### The column's first instant (acceleration at t = 0+ against potential flow)",
        "",
        "The dam-break column (a = 0.146 m, 2a high): each fluid particle's acceleration over t√(g/a) ∈ "
        f"[{impulsive_start.PROBE_TAU[0]:g}, {impulsive_start.PROBE_TAU[1]:g}] (the velocity's change over the window) "
        "against the exact field (impulsive_start.py). Ratios to the exact: the top row's a_y and the face "
        "column's a_x; RMS of |a − exact|/g over all fluid and over the interior (2 D inside both surfaces).",
        "",
        "| model | D [m] | top row a_y/g (exact) | ratio | face a_x/g (exact) | ratio | RMS | interior |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for model, numerics in EXPERIMENT_MODELS.items():
        for D in (cfg["impulsive_D"], cfg["impulsive_D_fine"]):
            r = impulsive_start.run(numerics, D, arch=arch, precision=precision)
            case = f"{model} D={D:g}"
            for key in ("top_ratio", "face_ratio", "corner_ay", "rms", "rms_interior"):
                rep.add("impulsive", case, key, r[key])
            lines.append(
                f"| {model} | {D:g} | {r['top_ay']:+.3f} ({r['top_ay_exact']:+.3f}) | {r['top_ratio']:.2f} | "
                f"{r['face_ax']:+.3f} ({r['face_ax_exact']:+.3f}) | {r['face_ratio']:.2f} | {r['rms']:.3f} | "
                f"{r['rms_interior']:.3f} |"
            )
            log(f"impulsive {model} D={D:g}: top {r['top_ratio']:.2f}, face {r['face_ratio']:.2f}, rms {r['rms']:.3f}")
    rep.section("\n".join(lines))


ITEMS = ("front", "front3d", "snapshots", "convergence", "hydrostatic", "sloshing", "experiments", "impulsive")
