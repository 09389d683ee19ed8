"""Speed-accuracy trade of the MPS solver: a grid over the knobs a user has.

    python benchmarks/tradeoff.py [--grid tiny|small|full] [--out-dir out/tradeoff] [--time cpu|wall] \
        [--set NAME=VALUE ...]   # a model option for every run: the trade of another model than the default

For every grid point (resolution D, time step dt = dt_over_D * D, solver cg/jacobi, solver tolerance,
precision f32/f64, weight function, PPE relaxation gamma and compressibility alpha; the rest of the
numerical options at their defaults) it runs, through the sweep (``taichi_mps.studies.sweep.run_grid``:
one case a task on one Dask worker, so each time loop has the machine to itself; every run kept in
``points/`` and read back, not run again, by a later call with the same parameters)

* the dam break (nu = 1e-6, to ``--end-time``, default 0.3 s, i.e. T = t sqrt(2g/L) up to 3.5) and records
  the time loop's wall and process-CPU seconds (first, compiling step excluded), particle-steps/s, mean
  and max solver iterations, unconverged steps, the largest Courant number, and the front error: RMS of
  dZ against Martin & Moyce (1952) over T <= 3 and against the finest run (a reference run at
  ``--ref-D`` with tol 1e-9, f64, cached in the output folder) on a common T grid over [0, 3];
* a still tank (0.2 x 0.2 m, ``--tank-end`` s, pressure averaged over the last ``--tank-avg`` s) with the
  same knobs: the depth-profile error of the pressure against rho g (H - y) and its temporal noise,
  both over rho g H (see ``taichi_mps.studies.validation.run_still_tank``); the tanks sample the fluid in
  the run itself, so they are calls on the sweep's engine (``taichi_mps.studies.sweep.run_calls``, one
  a Dask task, untimed: as many at once as there are cores).

* with ``--slosh``, a shorter sloshing case (scenes/slosh.py at omega/omega_1 = 0.8, ``--slosh-end`` s,
  D and dt scaled from that scene's defaults as for the dam break) for the resolution series and the
  presets: A*/l against linear theory (from rest, so the free mode beats with the forced one: this is a
  cost and consistency check, not a convergence measure).

Writes ``tradeoff.csv`` (one row a point) and ``tradeoff.png`` (error against time,
one panel per error measure, the Pareto front of each marked), plus ``tradeoff.md`` (the table, the
Pareto points). ``--time cpu`` (default) plots the process CPU time of the time loop, which on a shared
machine is far less disturbed by other jobs than wall time (the kernels run serially in one thread, so
on an idle machine the two agree); both are in the CSV.
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from taichi_mps.core.scene import NUMERICS  # noqa: E402
from taichi_mps.output import provenance  # noqa: E402
from taichi_mps.presets import BENCHMARK_KNOBS  # noqa: E402
from taichi_mps.studies import reference, validation  # noqa: E402
from taichi_mps.studies.sweep import run_calls, run_grid  # noqa: E402
from taichi_mps.studies.sweep.cases import Case  # noqa: E402
from taichi_mps.studies.validation import experiments  # noqa: E402

#: the base point: the dam break's D and dt/D, f64, every numerical knob at its default
BASE = dict(D=0.008, dt_over_D=0.125, precision="f64", **{k: NUMERICS[k] for k in BENCHMARK_KNOBS})
#: knobs passed to the scene as parameters (the rest: dt_over_D -> dt, precision -> Simulation)
SCENE_KNOBS = BENCHMARK_KNOBS
STRING_KNOBS = ("solver", "precision", "weight", "source", "gradient", "preconditioner")
KNOBS = tuple(BASE)


def _pt(**kw):
    p = dict(BASE)
    p.update(kw)
    return p


def grid(name):
    """The grid points (dicts of the KNOBS)."""
    if name == "tiny":  # the test: a few seconds
        return [
            _pt(D=0.04, dt_over_D=0.1),
            _pt(D=0.04, dt_over_D=0.1, solver="jacobi", tol=1e-3),
            _pt(D=0.04, dt_over_D=0.1, precision="f32"),
        ]
    if name == "small":  # a couple of minutes
        pts = [_pt(D=d) for d in (0.016, 0.012, 0.008)]
        pts += [
            _pt(D=0.012, tol=1e-4),
            _pt(D=0.012, precision="f32"),
            _pt(D=0.012, solver="jacobi", tol=1e-4),
            _pt(D=0.012, dt_over_D=0.25),
            _pt(D=0.012, precision="f32", tol=1e-4, dt_over_D=0.25),
        ]
        return pts
    if name != "full":
        raise ValueError(f"unknown grid {name!r}: tiny, small or full")
    pts = [_pt(D=d) for d in (0.016, 0.012, 0.008, 0.006, 0.004)]
    # one knob at a time around the default (D = 0.008)
    pts += [
        _pt(dt_over_D=0.0625),
        _pt(dt_over_D=0.25),
        _pt(solver="jacobi", tol=1e-3),
        _pt(solver="jacobi", tol=1e-5),
        _pt(preconditioner="jacobi"),
        _pt(preconditioner="jacobi", tol=1e-4),
        _pt(preconditioner="ssor"),
        _pt(tol=1e-3),
        _pt(tol=1e-4),
        _pt(tol=1e-5),
        _pt(tol=1e-9),
        _pt(precision="f32"),
        _pt(weight="linear"),
        _pt(gamma=0.05),
        _pt(gamma=0.5),
        _pt(alpha=0.0),
        _pt(alpha=5e-9),
        _pt(re_laplacian_over_D=4.0),
    ]
    # combinations that could sit on the front
    for d in (0.016, 0.012, 0.008, 0.006, 0.004):
        pts.append(_pt(D=d, precision="f32", tol=1e-4))
    for d in (0.012, 0.008, 0.006):
        pts.append(_pt(D=d, precision="f32", tol=1e-4, dt_over_D=0.25))
    pts += [
        _pt(D=0.006, tol=1e-5),
        _pt(D=0.004, tol=1e-5),
        _pt(D=0.004, precision="f32"),
        _pt(D=0.004, preconditioner="jacobi"),
        _pt(D=0.004, preconditioner="ssor"),
    ]
    # twice the default Courant number in f64, at three resolutions
    pts += [
        _pt(dt_over_D=0.25, tol=1e-4),
        _pt(D=0.012, dt_over_D=0.25, tol=1e-4),
        _pt(D=0.006, dt_over_D=0.25),
        _pt(D=0.004, dt_over_D=0.25),
    ]
    return pts


def label(p):
    """What differs from the defaults, e.g. 'D=0.004 f32 tol=1e-4'."""
    parts = [f"D={p['D']:g}"]
    for k in KNOBS[1:]:
        if p[k] != BASE[k]:
            if k == "preconditioner":
                parts.append(f"pc={p[k]}")
            else:
                parts.append(p[k] if k in STRING_KNOBS else f"{k}={p[k]:g}")
    return " ".join(str(x) for x in parts)


#: model options (``--set NAME=VALUE``) for every run of the grid: the dam breaks, the reference, the
#: still tanks, the sloshing and Lobovsky cases (empty: the default model)
MODEL = {}


def numerics(p):
    """The scene's knobs of point ``p`` and the ``--set`` model options."""
    return {**{k: p[k] for k in SCENE_KNOBS}, **MODEL}


def scene_overrides(p, end_time, nu=1e-6):
    out = {"D": p["D"], "dt": p["dt_over_D"] * p["D"], "nu": nu, "end_time": end_time}
    out.update(numerics(p))
    return out


def run_dam_breaks(pts, end_time, out_dir, arch="cpu", probe_interval=0.005, resume=True, tag=""):
    """The dam break at every point of ``pts`` through the sweep (taichi_mps.studies.sweep.run_grid),
    one case a task on one worker, so that each time loop has the machine to itself (its process CPU
    and wall seconds are the measure), into ``out_dir``/{f32,f64}/point_NN{tag}; ``resume``: points whose
    folder holds a completed run of the same parameters are read, not run again. Returns one dict a
    point (status, n_particles, steps, dt, wall_s, cpu_s, particle_steps_per_s, iterations, Courant,
    T, Z, L)."""
    out = [None] * len(pts)
    for precision in sorted({p["precision"] for p in pts}):
        idx = [i for i, p in enumerate(pts) if p["precision"] == precision]
        cases = [
            Case(k, {}, dict(scene_overrides(pts[i], end_time), probe_interval=probe_interval), f"point_{i:02d}{tag}")
            for k, i in enumerate(idx)
        ]
        run = run_grid(
            validation.dam_break_path(),
            cases=cases,
            out_dir=os.path.join(out_dir, precision),
            workers=1,
            batched=False,
            arch=arch,
            precision=precision,
            resume=resume,
        )
        if run.interrupted:
            raise KeyboardInterrupt
        for i, (_, folder, summary) in zip(idx, run.results()):
            out[i] = dam_break_row(folder, summary)
    return out


def dam_break_row(folder, summary):
    """A point's figures from its case's summary.json and probes.csv."""
    if summary is None or summary.get("sweep_error"):
        why = (summary or {}).get("message") or "did not run"
        return dict(status=f"error: {why}", T=np.zeros(0), Z=np.zeros(0), **dict.fromkeys(ROW_KEYS[1:], float("nan")))
    r = validation.read_dam_break(folder, summary)
    return dict(
        status=validation.run_status(summary),
        n_particles=int(summary["n_particles"]),
        steps=int(summary["steps"]),
        dt=float(summary["parameters"]["dt"]),
        wall_s=float(summary["run_seconds"]),
        cpu_s=float(summary["run_cpu_seconds"]),
        particle_steps_per_s=summary["particle_steps_per_second"] or float("nan"),
        iterations_mean=float(summary["solver_iterations_mean"]),
        iterations_max=int(summary["solver_iterations_max"]),
        unconverged_steps=int(summary["solver_unconverged_steps"]),
        max_courant=float(summary["max_courant"]),
        T=r["T"],
        Z=r["Z"],
        L=r["L"],
    )


ROW_KEYS = (
    "status",
    "n_particles",
    "steps",
    "dt",
    "wall_s",
    "cpu_s",
    "particle_steps_per_s",
    "iterations_mean",
    "iterations_max",
    "unconverged_steps",
    "max_courant",
)


SLOSH_DEFAULT_D = 0.01  # the slosh scene's D and dt/D; the dam break's are 0.008 and 0.125
SLOSH_DT_OVER_D = 0.1


def slosh_applies(p):
    """The sloshing case runs for the resolution series and the presets at D >= 0.008 (cost)."""
    from taichi_mps import presets as _presets

    base_like = {k: v for k, v in p.items() if k != "D"} == {k: v for k, v in BASE.items() if k != "D"}
    is_preset = any(label(p) == label(q) for q in _presets.BENCHMARK_POINTS.values())
    return (base_like or is_preset) and p["D"] >= 0.008


def run_slosh(p, out_dir, end_time=3.0, ratio=0.8, arch="cpu"):
    """The shaken tank at omega/omega_1 = ``ratio`` for ``end_time`` s with the knobs ``p`` (D and dt scaled
    from the slosh scene's defaults as the dam break's are), through the sweep as the dam breaks are;
    A*/l against linear theory."""
    D = SLOSH_DEFAULT_D * p["D"] / BASE["D"]
    ov = {
        "D": D,
        "dt": SLOSH_DT_OVER_D * D * p["dt_over_D"] / BASE["dt_over_D"],
        "end_time": end_time,
        "omega_ratio": ratio,
    }
    ov.update(numerics(p))
    run = run_grid(
        "slosh", cases=[Case(0, {}, ov, "slosh")], out_dir=out_dir, workers=1, arch=arch, precision=p["precision"]
    )
    if run.interrupted:
        raise KeyboardInterrupt
    s = run.results()[0][2] or {"status": "error"}
    a, th = s.get("amplitude_over_l"), s.get("amplitude_theory_over_l")
    err = abs(a - th) / th if a is not None and th else float("nan")
    return dict(
        slosh_status=s["status"],
        slosh_D=D,
        slosh_particles=s.get("n_particles", 0),
        slosh_wall_s=s.get("run_seconds", float("nan")),
        slosh_cpu_s=s.get("run_cpu_seconds", float("nan")),
        slosh_amp_over_l=a if a is not None else float("nan"),
        slosh_theory_over_l=th if th is not None else float("nan"),
        slosh_err_vs_linear=err,
    )


#: the Lobovsky case's spacing at the base point's D: the column is 0.3 m high against the dam break's
#: 0.146 x 0.292 m, so D scales with it (the experiments' finer of two, 0.005, is the base's D / 2)
LOBOVSKY_D_AT_BASE = 0.01
LOBOVSKY_COLUMNS = (
    "lobovsky_status",
    "lobovsky_D",
    "lobovsky_particles",
    "lobovsky_wall_s",
    "lobovsky_arrival_error",
    "lobovsky_mean_P1",
    "lobovsky_mean_P2",
    "lobovsky_mean_P3",
    "lobovsky_mean_P4",
    "lobovsky_pressures_in_band",
)


def lobovsky_applies(p):
    """Lobovsky's case runs for the resolution series at D >= 0.008 and for every preset (cost: the tank
    is 1.61 m long)."""
    from taichi_mps import presets as _presets

    is_preset = any(label(p) == label(q) for q in _presets.BENCHMARK_POINTS.values())
    return is_preset or slosh_applies(p)


def run_lobovsky(p, out_dir, arch="cpu"):
    """Lobovsky et al. (2014), H = 0.3 m, to T = 6.1 with the knobs ``p`` (D scaled from the base point's
    as the sloshing case's is, dt with D): the P1 arrival's relative error against the experiment's
    median, the four sensors' mean pressure over T in [3, 6] (p / rho g H) and how many of them lie in
    the experiment's 2.5-97.5 % band (taichi_mps.studies.validation.experiments)."""
    D = LOBOVSKY_D_AT_BASE * p["D"] / BASE["D"]
    s = experiments.lobovsky_run(numerics(p), D, p["dt_over_D"] * D, out_dir, arch=arch, precision=p["precision"])
    return dict(
        lobovsky_status=s["status"],
        lobovsky_D=D,
        lobovsky_particles=s["n_particles"],
        lobovsky_wall_s=s["run_seconds"],
        lobovsky_arrival_error=s["arrival_error"],
        **{f"lobovsky_mean_P{k}": s[f"mean_P{k}"] for k in range(1, 5)},
        lobovsky_pressures_in_band=sum(bool(s[f"mean_P{k}_in_band"]) for k in range(1, 5)),
    )


def reference_run(out_dir, ref_D, end_time, arch, log):
    """The finest run (tol 1e-9, f64, default numerics), through the sweep into ``out_dir``/reference:
    run once, read back while its parameters are the same."""
    p = _pt(D=ref_D, tol=1e-9)
    log(f"reference run D={ref_D:g}, tol 1e-9 (once; kept in {os.path.join(out_dir, 'reference')}) ...")
    (r,) = run_dam_breaks([p], end_time, os.path.join(out_dir, "reference"), arch)
    if not r["status"] == "completed":
        raise RuntimeError(f"reference run {r['status']}")
    log(f"reference run: {r['n_particles']} particles, {r['cpu_s']:.0f} s CPU")
    return r["T"], r["Z"], r


def pareto(times, errs, rtol=0.01):
    """Indices of the Pareto-optimal points, sorted by time: no other point is at least as fast and
    at least as accurate (errors within ``rtol`` of each other count as equal), and better in one."""
    t, e = np.asarray(times, float), np.asarray(errs, float)
    ok = np.isfinite(t) & np.isfinite(e)
    idx = [
        i
        for i in np.flatnonzero(ok)
        if not np.any(ok & (t <= t[i]) & (e <= e[i] * (1 + rtol)) & ((t < t[i]) | (e < e[i] * (1 - rtol))))
    ]
    return sorted(idx, key=lambda i: t[i])


COLUMNS = list(KNOBS) + [
    "dt",
    "label",
    *(k for k in ROW_KEYS if k != "dt"),
    "rms_vs_martin_moyce",
    "rms_vs_finest",
    "tank_layer_rms",
    "tank_noise_rms",
    "tank_status",
    "slosh_status",
    "slosh_D",
    "slosh_particles",
    "slosh_wall_s",
    "slosh_cpu_s",
    "slosh_amp_over_l",
    "slosh_theory_over_l",
    "slosh_err_vs_linear",
    *LOBOVSKY_COLUMNS,
]

ERRORS = (
    ("rms_vs_finest", "front RMS ΔZ vs finest run"),
    ("rms_vs_martin_moyce", "front RMS ΔZ vs Martin & Moyce"),
    ("tank_layer_rms", "still-tank P error / ρgH"),
)


def plot(rows, path, time_key, machine, presets=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "completed"]
    fig, axes = plt.subplots(1, len(ERRORS), figsize=(5.2 * len(ERRORS), 4.6))
    t = np.array([float(r[time_key]) for r in ok])
    Ds = sorted({float(r["D"]) for r in ok})
    cmap = plt.get_cmap("viridis")
    colors = {d: cmap(i / max(1, len(Ds) - 1)) for i, d in enumerate(Ds)}
    for ax, (key, title) in zip(axes, ERRORS):
        e = np.array([float(r[key]) if r[key] not in ("", None) else np.nan for r in ok])
        for r, ti, ei in zip(ok, t, e):
            pc = r.get("preconditioner")
            mk = "s" if r["solver"] == "jacobi" else {"jacobi": "v", "ssor": "D"}.get(pc, "o")
            c = colors[float(r["D"])]
            hollow = r["precision"] == "f32"
            ax.scatter(
                ti,
                ei,
                marker=mk,
                s=30,
                zorder=3,
                facecolors="none" if hollow else c,
                edgecolors=c if hollow else ("k" if r["label"] == label(BASE) else "none"),
                linewidths=1.2,
            )
        front = pareto(t, e)
        if front:
            ax.step(t[front], e[front], where="post", color="tab:red", lw=1.2, zorder=2, label="Pareto front")
            for i in front:
                ax.annotate(ok[i]["label"], (t[i], e[i]), fontsize=6, xytext=(3, 3), textcoords="offset points")
        for name, pr in (presets or {}).items():
            for i, r in enumerate(ok):
                if r["label"] == pr:
                    ax.scatter(t[i], e[i], s=160, facecolors="none", edgecolors="tab:red", lw=1.5, zorder=4)
                    ax.annotate(
                        name,
                        (t[i], e[i]),
                        fontsize=8,
                        color="tab:red",
                        xytext=(-10, -14),
                        textcoords="offset points",
                        weight="bold",
                    )
        if np.any(np.isfinite(e) & (e > 0)):
            ax.set_xscale("log")
            ax.set_yscale("log")
        else:  # a measure not taken (--no-tank)
            ax.text(0.5, 0.5, "not measured", transform=ax.transAxes, ha="center", color="0.5")
        ax.set_xlabel(("process CPU" if time_key == "cpu_s" else "wall") + " time of the time loop [s]")
        ax.set_ylabel(title)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(title, fontsize=10)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker="o", color=colors[d], label=f"D = {d:g}") for d in Ds]
    handles += [
        Line2D([], [], ls="none", marker=m, color="0.4", label=l)
        for m, l in (
            ("o", "cg (mic on cpu)"),
            ("D", "cg, ssor preconditioner"),
            ("v", "cg, jacobi preconditioner"),
            ("s", "jacobi"),
        )
    ]
    handles += [Line2D([], [], ls="none", marker="o", mfc="none", mec="0.4", label="f32 (hollow)")]
    handles += [
        Line2D([], [], color="tab:red", label="Pareto front"),
        Line2D([], [], ls="none", marker="o", mfc="none", mec="k", color="k", label="defaults"),
    ]
    axes[0].legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(f"Dam break to t = {ok[0]['end_time'] if ok else ''} s, nu = 1e-6 — {machine}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_markdown(rows, path, time_key, header):
    ok = [r for r in rows if r["status"] == "completed"]
    t = [float(r[time_key]) for r in ok]
    fronts = {key: {ok[i]["label"] for i in pareto(t, [float(r[key]) for r in ok])} for key, _ in ERRORS}
    slosh = any(_f(r.get("slosh_amp_over_l")) != "—" for r in rows)
    lob = any(_f(r.get("lobovsky_arrival_error")) != "—" for r in rows)
    extra_head = (" slosh A*/l (linear) | slosh CPU [s] |" if slosh else "") + (
        " Lobovsky D | arrival err | mean P1–P4 (p/ρgH) | in band |" if lob else ""
    )
    n_extra = 2 * slosh + 4 * lob
    lines = [
        header,
        "",
        "| point | particles | loop CPU [s] | loop wall [s] | particle-steps/s | iterations mean | "
        "max Courant | RMS vs M&M | RMS vs finest | tank P err | tank P noise | Pareto |" + extra_head,
        "|---|---|---|---|---|---|---|---|---|---|---|---|" + "---|" * n_extra,
    ]
    for r in sorted(rows, key=lambda r: (-float(r["D"]), r["label"])):
        if r["status"] != "completed":
            lines.append(f"| {r['label']} | {r['n_particles']} | | | | | | {r['status']} | | | | |" + " |" * n_extra)
            continue
        marks = "".join(s for (key, _), s in zip(ERRORS, ("F", "E", "P")) if r["label"] in fronts[key])
        extra = ""
        if slosh:
            extra += (
                f" {_f(r.get('slosh_amp_over_l'))} ({_f(r.get('slosh_theory_over_l'))}) | {_f(r.get('slosh_cpu_s'), 1)} |"
                if _f(r.get("slosh_amp_over_l")) != "—"
                else " | |"
            )
        if lob:
            extra += (
                f" {_f(r.get('lobovsky_D'), 4)} | {100 * float(r['lobovsky_arrival_error']):+.1f} % | "
                + " / ".join(_f(r.get(f"lobovsky_mean_P{k}"), 2) for k in range(1, 5))
                + f" | {int(float(r['lobovsky_pressures_in_band']))}/4 |"
                if _f(r.get("lobovsky_arrival_error")) != "—"
                else " | | | |"
            )
        lines.append(
            f"| {r['label']} | {r['n_particles']} | {float(r['cpu_s']):.2f} | {float(r['wall_s']):.2f} | "
            f"{float(r['particle_steps_per_s']):,.0f} | {float(r['iterations_mean']):.1f} | "
            f"{float(r['max_courant']):.2f} | {float(r['rms_vs_martin_moyce']):.3f} | "
            f"{float(r['rms_vs_finest']):.4f} | {_f(r['tank_layer_rms'])} | {_f(r['tank_noise_rms'])} | "
            f"{marks} |" + extra
        )
    lines += [
        "",
        "Pareto: F = on the front of (time, RMS vs finest), E = (time, RMS vs Martin & Moyce), "
        "P = (time, still-tank pressure error).",
    ]
    if lob:
        lines.append(
            "Lobovsky et al. (2014), H = 0.3 m: arrival = P1 (3 mm) first above 0.3 ρgH against the experiment's "
            "median (T = 2.446); mean pressures over T ∈ [3, 6]; in band: of the four, inside the experiment's "
            "2.5–97.5 % percentiles (medians 0.74 / 0.63 / 0.59 / 0.66)."
        )
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def _f(v, nd=4):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "—"
    return f"{v:.{nd}f}" if math.isfinite(v) else "—"


def _preset_labels():
    from taichi_mps import presets as _presets

    return {name: label(_presets.BENCHMARK_POINTS[name]) for name in _presets.PRESETS}


def replot(args):
    csv_path = os.path.join(args.out_dir, "tradeoff.csv")
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    time_key = "cpu_s" if args.time == "cpu" else "wall_s"
    md = os.path.join(args.out_dir, "tradeoff.md")
    header = open(md).readline().rstrip("\n") if os.path.isfile(md) else f"`{csv_path}` (replotted)"
    plot(
        rows,
        os.path.join(args.out_dir, "tradeoff.png"),
        time_key,
        provenance.machine_line(load=False),
        presets=_preset_labels(),
    )
    write_markdown(rows, md, time_key, header)
    print(f"redrew {args.out_dir}/tradeoff.png, tradeoff.md from {csv_path}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grid", default="small", choices=("tiny", "small", "full"))
    ap.add_argument("--out-dir", default=os.path.join("out", "tradeoff"))
    ap.add_argument("--end-time", type=float, default=0.3, help="dam-break end time [s] (default 0.3)")
    ap.add_argument(
        "--ref-D",
        type=float,
        default=None,
        help="D of the finest (reference) run (default: half the grid's smallest D)",
    )
    ap.add_argument("--tank-end", type=float, default=0.5, help="still-tank run time [s]")
    ap.add_argument("--tank-avg", type=float, default=0.2, help="still-tank averaging time [s]")
    ap.add_argument("--no-tank", action="store_true", help="skip the still-tank runs")
    ap.add_argument("--time", default="cpu", choices=("cpu", "wall"), help="time axis of the plot")
    ap.add_argument(
        "--slosh",
        action="store_true",
        help="also run a short sloshing case (scenes/slosh.py, omega/omega_1 = 0.8) for the "
        "resolution series and the presets with D >= 0.008",
    )
    ap.add_argument("--slosh-end", type=float, default=3.0, help="sloshing case run time [s] (default 3)")
    ap.add_argument(
        "--lobovsky",
        action="store_true",
        help="also run Lobovsky et al. (2014, H = 0.3 m) for the resolution series with D >= 0.008 and the "
        "presets: the P1 arrival and the four wall pressures against the experiment",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a model option for every run (repeatable), e.g. --set source_rate=slip: the trade of another model",
    )
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--limit", type=int, default=0, help="run only the first N points (0: all)")
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run each dam break N times and keep the fastest (timing noise on a shared machine)",
    )
    ap.add_argument(
        "--replot",
        action="store_true",
        help="only redraw tradeoff.png / tradeoff.md from the tradeoff.csv in --out-dir",
    )
    args = ap.parse_args(argv)

    if args.set:  # refused here in one line, not by every run
        from taichi_mps.core.scene import SceneError, load_scene, load_scene_module
        from taichi_mps.studies.sweep.cases import parse_sets

        try:
            MODEL.update(parse_sets(args.set, load_scene_module("dam_break"), "dam_break", {}))
            load_scene("dam_break", dict(MODEL))
        except (ValueError, SceneError) as e:
            print(f"tradeoff: {e}", file=sys.stderr)
            return 2
    os.makedirs(args.out_dir, exist_ok=True)
    if args.replot:
        return replot(args)
    t_all = time.perf_counter()

    def log(msg):
        print(f"[tradeoff {time.perf_counter() - t_all:6.0f} s] {msg}", flush=True)

    pts = grid(args.grid)
    if args.limit:
        pts = pts[: args.limit]
    ref_D = args.ref_D or min(p["D"] for p in pts) / 2
    T_ref, Z_ref, ref = reference_run(args.out_dir, ref_D, args.end_time, args.arch, log)
    time_key = "cpu_s" if args.time == "cpu" else "wall_s"
    rows = []
    csv_path = os.path.join(args.out_dir, "tradeoff.csv")
    with open(csv_path, "w", newline="", buffering=1) as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS + ["end_time"])
        w.writeheader()
        runs = run_dam_breaks(pts, args.end_time, os.path.join(args.out_dir, "points"), args.arch)
        for k in range(1, args.repeat):  # timing only: the runs are deterministic
            again = run_dam_breaks(pts, args.end_time, os.path.join(args.out_dir, "points"), args.arch, tag=f"_{k}")
            for r, a in zip(runs, again):
                if a["status"] == "completed" and a["cpu_s"] < r["cpu_s"]:
                    r.update({key: a[key] for key in ("cpu_s", "wall_s", "particle_steps_per_s")})
        # the still tanks sample the fluid every few steps in the run: calls on the sweep's engine,
        # untimed, so as many at once as there are cores
        tank_calls = [
            (
                validation.run_still_tank,
                (p["D"], p["dt_over_D"] * p["D"], args.tank_end, args.tank_avg),
                dict(numerics=numerics(p), arch=args.arch, precision=p["precision"]),
            )
            for p in pts
        ]
        tanks = [None] * len(pts) if args.no_tank else run_calls(tank_calls, arch=args.arch)
        for i, (p, r, tk) in enumerate(zip(pts, runs, tanks)):
            row = dict(
                p,
                dt=r["dt"],
                label=label(p),
                end_time=args.end_time,
                **{k: r[k] for k in ROW_KEYS if k != "dt"},
            )
            if r["status"] == "completed" and len(r["T"]) > 1:
                row["rms_vs_martin_moyce"] = reference.front_rms(r["T"], r["Z"], "martin_moyce")
                row["rms_vs_finest"] = validation.front_difference(r["T"], r["Z"], T_ref, Z_ref)
            else:
                row["rms_vs_martin_moyce"] = row["rms_vs_finest"] = float("nan")
            row["tank_layer_rms"] = row["tank_noise_rms"] = float("nan")
            row["tank_status"] = "skipped"
            if tk is not None:
                row.update(tank_layer_rms=tk["layer_rms"], tank_noise_rms=tk["noise_rms"], tank_status=tk["status"])
            if args.slosh and slosh_applies(p):
                row.update(
                    run_slosh(p, os.path.join(args.out_dir, "slosh", f"{i:02d}"), args.slosh_end, arch=args.arch)
                )
                log(
                    f"   slosh D={row['slosh_D']:g}: A*/l {row['slosh_amp_over_l']:.4f} (linear "
                    f"{row['slosh_theory_over_l']:.4f}), {row['slosh_cpu_s']:.1f} s CPU"
                )
            if args.lobovsky and lobovsky_applies(p):
                row.update(run_lobovsky(p, os.path.join(args.out_dir, "lobovsky", f"{i:02d}"), arch=args.arch))
                log(
                    f"   Lobovsky D={row['lobovsky_D']:g}: arrival {100 * row['lobovsky_arrival_error']:+.1f} %, "
                    f"{row['lobovsky_pressures_in_band']}/4 mean pressures in the band"
                )
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
            rows.append(row)
            log(
                f"{i + 1}/{len(pts)} {row['label']}: {r['status']}, {r['cpu_s']:.2f} s CPU "
                f"({r['wall_s']:.2f} s wall), {r['iterations_mean']:.0f} its, RMS vs M&M "
                f"{row['rms_vs_martin_moyce']:.3f}, vs finest {row['rms_vs_finest']:.4f}, tank "
                f"{row['tank_layer_rms']:.4f}"
            )
    machine = provenance.machine_line()
    plot(rows, os.path.join(args.out_dir, "tradeoff.png"), time_key, machine, presets=_preset_labels())
    header = (
        f"Dam break to t = {args.end_time:g} s (ν = 1e-6), `--grid {args.grid}`"
        + (f", the model with {' '.join(f'{k}={v}' for k, v in MODEL.items())}" if MODEL else "")
        + f", reference run D = {ref_D:g} "
        f"(tol 1e-9, {ref['n_particles']} particles); still tank {args.tank_end:g} s; timings: fastest of "
        f"{args.repeat} run{'s' if args.repeat > 1 else ''} a point. {machine}, code "
        f"{provenance.code_version()}; "
        f"{time.perf_counter() - t_all:.0f} s in all."
    )
    write_markdown(rows, os.path.join(args.out_dir, "tradeoff.md"), time_key, header)
    log(f"wrote {csv_path}, tradeoff.png, tradeoff.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
