"""The runs behind the validation items: the resolution settings and the dam-break and still-tank
runs, each through the :class:`~taichi_mps.output.runner.Runner` (its guards, probes.csv and
summary.json), with what an item needs collected in the Runner's ``poll`` hook."""

import math
import os
import tempfile
import time

import numpy as np

from ... import theory
from . import metrics

NU_VALUES = (0.0, 1e-6, 1e-5, 1e-4)
SNAPSHOT_TIMES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: the dam-break scene's defaults: D = 0.008 m with dt = 0.001 s; dt is scaled with D from this ratio
DT_OVER_D = 0.001 / 0.008

# resolution of each item: full validation and --quick
SETTINGS = {
    "full": dict(
        front_D=0.008,
        front_end=0.4,
        snap_D=0.008,
        conv_D=0.008,
        conv_end=0.35,
        tank_D=0.008,
        tank_W=0.2,
        tank_H=0.2,
        tank_end=1.0,
        tank_avg=0.4,
        conv_tank_D=0.01,
        conv_tank_end=0.6,
        conv_tank_avg=0.2,
        slosh_D=0.0,
        slosh_dt=0.0,
        slosh_end_time=0.0,  # 0: the sweep's defaults (D = 0.01 m, 20 s)
        front3d_D=0.01,
        front3d_depth=0.1,
        front3d_end=0.4,
        # experiments: Lobovsky 2014 and Martin & Moyce 1952, each at two D (experiments.py's)
        exp_lobovsky_D=0.01,
        exp_lobovsky_D_fine=0.005,
        exp_lobovsky_end_T=6.1,
        exp_mm_D=0.008,
        exp_mm_D_fine=0.004,
        exp_mm_end_tau=7.6,
        # the column's acceleration at t = 0+ against potential flow, at two D (impulsive_start.py)
        impulsive_D=0.008,
        impulsive_D_fine=0.004,
    ),
    "quick": dict(
        front_D=0.02,
        front_end=0.35,
        snap_D=0.02,
        conv_D=0.04,
        conv_end=0.3,
        tank_D=0.02,
        tank_W=0.2,
        tank_H=0.2,
        tank_end=0.5,
        tank_avg=0.2,
        conv_tank_D=0.04,
        conv_tank_end=0.4,
        conv_tank_avg=0.15,
        slosh_D=0.03,
        slosh_dt=0.0,
        slosh_end_time=3.0,
        front3d_D=0.146 / 8,
        front3d_depth=4 * 0.146 / 8,
        front3d_end=0.35,
        exp_lobovsky_D=0.04,
        exp_lobovsky_D_fine=0.02,
        exp_lobovsky_end_T=6.1,
        exp_mm_D=0.032,
        exp_mm_D_fine=0.016,
        exp_mm_end_tau=7.6,
        impulsive_D=0.02,
        impulsive_D_fine=0.01,
    ),
}


def dam_break_path(name="dam_break.py"):
    """The bundled scene file ``name`` (dam_break.py, dam_break_3d.py)."""
    from ... import scenes

    return scenes.bundled()[name[:-3] if name.endswith(".py") else name]


def scaled_dt(D, dt_over_D=DT_OVER_D):
    return float(dt_over_D) * float(D)


def run_status(summary):
    """The Runner's outcome as one string: 'completed', or e.g. 'failed: <the guard's message>'."""
    if summary["status"] == "completed":
        return "completed"
    return f"{summary['status']}: {summary['message']}" if summary.get("message") else summary["status"]


def _out_dir(out_dir):
    """(folder, cleanup): ``out_dir`` itself, or a temporary folder removed by ``cleanup()``."""
    if out_dir is not None:
        return out_dir, lambda: None
    tmp = tempfile.TemporaryDirectory(prefix="taichi_mps_validation_")
    return tmp.name, tmp.cleanup


def run_dam_break(overrides, out_dir, arch="cpu", precision=None, quiet=True, scene_file="dam_break.py"):
    """One dam-break run through the Runner, in this process (probes.csv, summary.json in ``out_dir``);
    ``scene_file="dam_break_3d.py"`` for the 3D column. Returns :func:`read_dam_break`'s dict, its
    wall_s the set-up, compile and loop here."""
    import taichi_mps as tm

    from ...output.runner import Runner

    t0 = time.perf_counter()
    scene = tm.load_scene(dam_break_path(scene_file), overrides)
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    summary = Runner(sim, out_dir, quiet=quiet, movie=None).run()[0]
    del sim
    return dict(read_dam_break(out_dir, summary), wall_s=time.perf_counter() - t0)


def sweep_dam_break(out_dir, grid=None, sets=None, cases=None, arch="cpu", precision=None, scene_file="dam_break.py"):
    """Dam-break cases through the sweep (:func:`taichi_mps.studies.sweep.run_grid`: batched where they
    can share a Simulation, on an embedded Dask cluster of one worker a core), each in its folder under
    ``out_dir``. Returns one :func:`read_dam_break` dict a case in grid order, its wall_s the case's
    compile and loop (a batch's, shared by its cases)."""
    from ..sweep import run_grid

    run = run_grid(
        dam_break_path(scene_file), grid=grid, sets=sets, cases=cases, out_dir=out_dir, arch=arch, precision=precision
    )
    if run.interrupted:
        raise KeyboardInterrupt
    out = []
    for case, folder, summary in run.results():
        if summary is None or summary.get("sweep_error"):
            why = (summary or {}).get("message") or "no summary"
            raise RuntimeError(f"dam-break case {case.label()} did not run ({why})")
        r = read_dam_break(folder, summary)
        r["wall_s"] = float(summary["compile_seconds"]) + float(summary["run_seconds"])
        out.append(r)
    return out


def read_dam_break(out_dir, summary):
    """A dam-break run's record from its folder: a dict of T, Z (Martin & Moyce variables, Z from the
    probe's front_x over the column width L as built), H (column height / L), t, x, L, summary, D, dt."""
    data = np.genfromtxt(os.path.join(out_dir, "probes.csv"), delimiter=",", names=True)
    t, x = np.atleast_1d(data["t"]), np.atleast_1d(data["front_x"])
    h = np.atleast_1d(data["column_height"])
    ok = np.isfinite(x) & np.isfinite(h)
    t, x, h = t[ok], x[ok], h[ok]
    p = summary["parameters"]
    L = float(summary["L"])
    T, Z = theory.martin_moyce_scaling(t, x, L, float(p["g"]))
    return dict(
        T=np.asarray(T),
        Z=np.asarray(Z),
        H=h / L,
        t=t,
        x=x,
        L=L,
        summary=summary,
        D=float(p["D"]),
        dt=float(p["dt"]),
    )


def still_tank_scene(D, dt, end_time, W=0.2, H=0.2, nu=1e-6, numerics=None, name="still_tank"):
    """A W x H fluid box at rest in a tank 1.5 H tall (open top)."""
    import taichi_mps as tm

    from ...core.scene import resolve_parameters

    defaults = {
        "D": float(D),
        "dt": float(dt),
        "end_time": float(end_time),
        "nu": float(nu),
        "W": float(W),
        "H": float(H),
    }
    p = resolve_parameters(defaults, numerics or {})
    scene = tm.Scene(name, p)
    W = round(p.W / p.D) * p.D
    H = round(p.H / p.D) * p.D
    scene.add_fluid_box((0.0, 0.0), (W, H))
    scene.add_tank((0.0, 0.0), (W, 1.5 * H))
    scene.info.update(W=W, H=H)
    scene.validate()
    return scene


def run_still_tank(
    D,
    dt,
    end_time,
    average=0.3,
    W=0.2,
    H=0.2,
    nu=1e-6,
    numerics=None,
    arch="cpu",
    precision=None,
    sample_every=None,
    n_bins=None,
    out_dir=None,
):
    """Let a still tank settle (through the Runner); compare its fluid pressure with rho g (H - y).

    Samples the fluid every ``sample_every`` steps (default: ~every 0.01 s) during the last
    ``average`` seconds, and every 4 ``sample_every`` steps over the whole run for the history;
    the metrics are :func:`metrics.still_tank_metrics` (pressures over rho g H). ``out_dir``: where
    the run's probes.csv and summary.json go (default: a temporary folder, removed afterwards).
    ``status`` is 'completed' or the Runner's status and message (e.g. 'failed: non-finite ...').
    """
    import taichi_mps as tm

    from ...output.runner import Runner

    t0 = time.perf_counter()
    scene = still_tank_scene(D, dt, end_time, W, H, nu, numerics)
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    rho, g = float(scene.p.rho), float(scene.p.g)
    Hb = float(scene.info["H"])
    n_steps = int(round(end_time / sim.dt))
    start = n_steps - int(round(average / sim.dt))
    every = sample_every or max(1, int(round(0.01 / sim.dt)))
    # the Runner polls every probe interval: one that divides both the sampling steps
    # (start + j * every) and the history steps (multiples of 4 * every)
    sim.p["probe_interval"] = (math.gcd(every, start) or every) * sim.dt
    fl = sim.kinds() == tm.FLUID
    x0 = sim.positions()[fl]
    ys, ps = [], []
    hist = []  # (t, rms fluid speed, RMS of P - rho g (H - y) over rho g H, median drift in D)

    def poll(sim):
        k = sim.steps
        sample = k >= start and (k - start) % every == 0
        if not (sample or k % (4 * every) == 0):
            return
        x, pr = sim.positions()[fl], sim.pressures()[fl]
        u = np.linalg.norm(sim.velocities()[fl], axis=1)
        dev = (pr - rho * g * np.clip(Hb - x[:, 1], 0, None)) / (rho * g * Hb)
        hist.append(
            (
                sim.t,
                float(np.sqrt(np.mean(u * u))),
                float(np.sqrt(np.mean(dev * dev))),
                float(np.median(np.linalg.norm(x - x0, axis=1)) / D),
            )
        )
        if sample:
            ys.append(x[:, 1])
            ps.append(pr)

    folder, cleanup = _out_dir(out_dir)
    try:
        runner = Runner(sim, folder, quiet=True, movie=None)
        runner.poll = poll
        c_run = time.process_time()
        summary = runner.run()[0]
        run_cpu_s = time.process_time() - c_run
    finally:
        cleanup()
    its = [int(i[0]) for i in runner.iterations]
    out = dict(
        D=float(D),
        dt=float(sim.dt),
        n_fluid=int(fl.sum()),
        n_particles=int(sim.n),
        steps=len(its),
        H=Hb,
        status=run_status(summary),
        summary=summary,
        wall_s=time.perf_counter() - t0,
        loop_s=float(summary["run_seconds"]),
        loop_cpu_s=run_cpu_s,
        iterations_mean=float(np.mean(its)) if its else 0.0,
    )
    out.update(metrics.still_tank_metrics(ys, ps, sim.positions()[fl], x0, hist, D, rho, g, Hb))
    del runner, sim
    return out


def dam_break_snapshots(overrides, times=SNAPSHOT_TIMES, arch="cpu", precision=None, out_dir=None):
    """Positions, kinds and pressures of the dam break at the given times (a run through the Runner
    to the last of them, captured in its poll hook; ``out_dir`` as for :func:`run_still_tank`).

    Returns (shots, info); a run that stopped early has fewer shots and its status in info."""
    import taichi_mps as tm

    from ...output.runner import Runner

    overrides = dict(overrides, end_time=max(times))
    scene = tm.load_scene(dam_break_path(), overrides)
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    wanted = [int(round(t / sim.dt)) for t in times]
    # poll at a step interval that hits every wanted step
    sim.p["probe_interval"] = (math.gcd(*wanted) or 1) * sim.dt
    captured = {}

    def capture(sim):
        if sim.steps in wanted and sim.steps not in captured:
            captured[sim.steps] = dict(t=sim.t, x=sim.positions(), kind=sim.kinds(), p=sim.pressures())

    capture(sim)  # t = 0: before the first step
    folder, cleanup = _out_dir(out_dir)
    try:
        runner = Runner(sim, folder, quiet=True, movie=None)
        runner.poll = capture
        summary = runner.run()[0]
    finally:
        cleanup()
    shots = [captured[k] for k in wanted if k in captured]
    info = dict(
        L=float(scene.info["L"]),
        width=float(scene.info["tank_width"]),
        D=float(scene.p.D),
        rho=float(scene.p.rho),
        g=float(scene.p.g),
        dt=float(scene.p.dt),
        tank_height=float(scene.p.tank_height) * float(scene.info["L"]),
        status=run_status(summary),
    )
    del runner, sim
    return shots, info
