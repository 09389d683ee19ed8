"""Sweeps of any scene over any of its parameters, on Dask: ``python -m taichi_mps.sweep``.

    python -m taichi_mps.sweep                                     # the study's Fig. 3: slosh, 17 ω/ω₁, 20 s
    python -m taichi_mps.sweep dam_break --grid nu=0,1e-6,1e-5,1e-4  # the study's Fig. 2
    python -m taichi_mps.sweep slosh --grid omega_ratio=0.8,1.2 --grid X0=0.003,0.006 --set end_time=5
    python -m taichi_mps.sweep ... --scheduler tcp://HOST:8786     # on a running Dask cluster
    python -m taichi_mps.sweep ... --resume                        # only the cases not yet completed

``SCENE`` (a bundled scene's name or a scene file; default slosh), ``--grid NAME=V1,V2,...``
(repeatable: the cartesian product, the last name varying fastest), ``--set NAME=VALUE`` for every
case; every name is checked against the scene's parameters and the numerical options before anything
runs (one line and exit code 2 on bad input). Without ``--grid`` the slosh scene sweeps the study's 17
ratios ω/ω₁ (``--ratios R1,R2,...`` is ``--grid omega_ratio=R1,R2,...``).

Cases that can share one Simulation (the same D, Δt, r_e, numerical options and end time:
:data:`taichi_mps.studies.sweep_cases.BATCH_KEYS`) are batched: one set of Taichi fields, one kernel
launch per step phase for all of them, per-case forcing, free-surface flags, solver scalars and
convergence; each batch is one Dask task, a group's cases dealt over as many tasks as there are
workers. ``--sequential``: one case a task. By default the command starts an embedded Dask
``LocalCluster``: one worker process a cpu core (``--workers``), one thread each (one worker holding
the GPU on a GPU backend); the task left last solves its cases on every core. ``--scheduler ADDRESS``
runs on a running cluster instead (docs/sweeps.md: ``dask scheduler``, ``dask worker``, GPUs,
dask-jobqueue).

Nothing is lost: each case writes its folder (``probes.csv``, ``summary.json``) when it ends;
``sweep.csv`` and ``sweep.json`` are rewritten after every finished task; a task whose worker dies is
run again (Dask); Ctrl-C leaves every completed case on disk, and ``--resume`` runs only the cases
without a completed summary.json of the same parameters. Writes into ``--out-dir`` (default
out/sweep):

* ``NAME=VALUE[_NAME=VALUE...]/probes.csv``, ``summary.json`` per case (``ramp_up``, ``ramp_down``:
  the slosh ramps of ``--ramp``),
* ``sweep.csv`` — one row a case: the swept parameters, then the scene's keys
  (:mod:`taichi_mps.studies.sweep_results`): for the slosh scene omega_ratio, omega, omega1,
  amplitude (A*, m), amplitude_over_l, the half crest-to-trough height and the crest above the nominal
  level h (both /l), the mean surface level, linear steady theory |A(ω)|/l, linear theory from rest
  under the same A* rule /l, the response at ω, the free mode, the highest right-wall reading /l,
  status, solver iterations, seconds; for the dam break the front's RMS (and largest) difference
  from Martin & Moyce (1952) and from Koshizuka & Oka (1996) over T ≤ 3,
* ``sweep.png`` — for one swept parameter: slosh, A*/l against ω/ω₁ with the linear-theory curve
  |A(ω)|/l and the from-rest linear A*; dam break, every case's front over the experiment,
* ``sweep.json`` — mode, backend, wall-clock seconds, tasks, the grid, per case rows, parameters.

``--ramp`` adds two slosh cases that sweep ω/ω₁ slowly up and down across the ratio range within one
run each (the experiment's protocol); their per-cycle crests are drawn on the plot.
"""

import argparse
import csv
import json
import math
import os
import sys
import time

DEFAULT_RATIOS = (0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.96, 0.97, 0.98, 0.99, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25, 1.3)

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


def default_scene_path():
    """The bundled slosh scene."""
    from .. import scenes

    return scenes.bundled()["slosh"]


def parse_ratios(text):
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise ValueError(f"--ratios {text}: give a comma-separated list of numbers, e.g. 0.8,0.9,1.0") from None
    if not vals or any(not v > 0 for v in vals):
        raise ValueError(f"--ratios {text}: give one or more positive ω/ω₁ values")
    return vals


def parser():
    ap = argparse.ArgumentParser(
        prog="python -m taichi_mps.sweep",
        description="A sweep of a scene over its parameters, on Dask (default: the slosh scene's 17 ω/ω₁, "
        "the study's Fig. 3).",
    )
    ap.add_argument(
        "scene_arg", nargs="?", default=None, metavar="SCENE", help="bundled scene name or scene file (default slosh)"
    )
    ap.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a swept parameter and its values (repeatable: every combination)",
    )
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a scene parameter for every case (repeatable), e.g. end_time=5",
    )
    ap.add_argument(
        "--ratios",
        default=None,
        help="= --grid omega_ratio=...: comma-separated ω/ω₁ list (slosh; default: the study's 17 values, 0.7 ... 1.3)",
    )
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a running Dask scheduler, tcp://HOST:PORT")
    ap.add_argument(
        "--resume", action="store_true", help="run only the cases without a completed summary of the same parameters"
    )
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument(
        "--batched",
        dest="batched",
        action="store_true",
        default=True,
        help="cases that can share one Simulation run batched in it (default)",
    )
    mode.add_argument("--sequential", dest="batched", action="store_false", help="one case a task (for comparison)")
    ap.add_argument("--arch", default="cpu", help="cpu | cuda | vulkan | gpu (default cpu)")
    ap.add_argument("--precision", default=None, help="f32 | f64 (default f64 on cpu, f32 on GPUs)")
    ap.add_argument("--out-dir", default=os.path.join("out", "sweep"), help="output folder (default out/sweep)")
    ap.add_argument("--scene", default=None, help=argparse.SUPPRESS)  # the former spelling of SCENE
    ap.add_argument(
        "--workers",
        default=None,
        help="worker processes of the embedded cluster: a whole number, or auto (default): one a cpu core "
        "(at most one a case) on the cpu backend, 1 on a GPU",
    )
    ap.add_argument(
        "--ramp", action="store_true", help="also run two ramped cases (ω/ω₁ slowly up and down across the ratio range)"
    )
    ap.add_argument("--no-plot", dest="plot", action="store_false", help="skip sweep.png")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    return ap


def case_dir(out_dir, index, ratio):
    return os.path.join(out_dir, f"case_{index:02d}_r{ratio:.3f}")


def case_specs(ratios, sets, ramp=False):
    """(folder name, parameter overrides) of each case of the sweep (plus the two ramped ones)."""
    specs = []
    for i, r in enumerate(ratios):
        specs.append((f"case_{i:02d}_r{r:.3f}", {**sets, "omega_ratio": r}))
    if ramp:
        lo, hi = min(ratios), max(ratios)
        for tag, a, b in (("up", lo, hi), ("down", hi, lo)):
            specs.append((f"ramp_{tag}", {**sets, "omega_ratio": a, "ramp_to": b}))
    return specs


def build_scenes(scene_path, ratios, sets, ramp=False):
    """The scenes of the sweep (plus the two ramped ones), and their output folder names."""
    from ..core.scene import load_scene

    specs = case_specs(ratios, sets, ramp)
    return [load_scene(scene_path, ov) for _, ov in specs], [n for n, _ in specs]


def run_sweep(
    scenes, out_dirs, batched=True, arch="cpu", precision=None, quiet=False, say=print, poll=None, parallel_solves=True
):
    """Run the cases in this process; returns (summaries, timing dict). Timing: wall seconds of the
    whole sweep (set-up, compile and time loop) and of the time loops alone. ``poll``: the Runner's
    hook, called with the Simulation every probe interval."""
    from ..core.simulation import Simulation
    from ..output.runner import Runner

    t0 = time.perf_counter()
    loop = compile_s = 0.0
    if batched:
        sim = Simulation(scenes, arch=arch, precision=precision, parallel_solves=parallel_solves)
        if not quiet:
            say(
                f"sweep: {len(scenes)} cases batched on {sim.arch} ({sim.precision}), {sim.n} particles, "
                f"{int(round(float(scenes[0].p.end_time) / sim.dt))} steps"
            )
        runner = Runner(sim, out_dirs, quiet=quiet)
        runner.poll = poll
        summaries = runner.run()
        loop = summaries[0]["run_seconds"]
        compile_s = summaries[0]["compile_seconds"]
        backend = (sim.arch, sim.precision)
    else:
        summaries = []
        for k, (s, d) in enumerate(zip(scenes, out_dirs)):
            sim = Simulation(s, arch=arch, precision=precision)
            if not quiet:
                say(
                    f"sweep: case {k + 1}/{len(scenes)} (omega_ratio {s.p.omega_ratio:g}) on {sim.arch} "
                    f"({sim.precision}), {sim.n} particles"
                )
            summaries += Runner(sim, [d], quiet=quiet).run()
            loop += summaries[-1]["run_seconds"]
            compile_s += summaries[-1]["compile_seconds"]
            backend = (sim.arch, sim.precision)
    wall = time.perf_counter() - t0
    timing = {
        "mode": "batched" if batched else "sequential",
        "cases": len(scenes),
        "workers": 1,
        "arch": backend[0],
        "precision": backend[1],
        "wall_seconds": round(wall, 3),
        "loop_seconds": round(loop, 3),
        "compile_seconds": round(compile_s, 3),
        "end_time": float(scenes[0].p.end_time),
        "steps": int(round(float(scenes[0].p.end_time) / float(scenes[0].p.dt))),
    }
    return summaries, timing


def resolve_workers(text, arch, n_cases):
    """``--workers``: a whole number >= 1, or auto (cpu: one a core, at most one a case; GPU: 1): the
    worker processes of the embedded cluster."""
    from .sweep_dask import cpu_cores

    if str(text).strip().lower() == "auto":
        if arch != "cpu":
            return 1
        return max(1, min(cpu_cores(), n_cases))
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"--workers {text}: use auto or a whole number of 1 or more")
    return n


def _merge_timings(timings, wall, cases, workers, tasks, mode):
    """The sweep's timing dict from its tasks' (:func:`run_sweep`'s, one a task)."""
    t0 = dict(timings[0]) if timings else {}
    for k in ("all_threads_from_t", "worker", "pid", "malloc_trim_threshold"):
        t0.pop(k, None)
    t0.update(
        mode=mode,
        cases=cases,
        workers=workers,
        tasks=tasks,
        wall_seconds=round(wall, 3),
        loop_seconds=round(max((t["loop_seconds"] for t in timings), default=0.0), 3),
        compile_seconds=round(max((t["compile_seconds"] for t in timings), default=0.0), 3),
        worker_wall_seconds=[t["wall_seconds"] for t in timings],
        worker_all_threads_from_t=[t.get("all_threads_from_t") for t in timings],
        task_workers=[t.get("worker") for t in timings],
        task_malloc_trim_threshold=[t.get("malloc_trim_threshold") for t in timings],
    )
    return t0


class SweepRun:
    """The cases of a sweep run on Dask, as the command and the studies built on it (validation,
    benchmarks/tradeoff.py) run them: ``SweepRun(scene, cases, out_dir)`` with ``cases`` built
    (:func:`taichi_mps.studies.sweep_cases.build_cases`); :meth:`resume` takes the completed ones on
    disk, :meth:`run` the rest. ``summaries``: folder -> summary.json (as a dict; an error entry for a
    task that failed), ``timings``: one per finished task, ``info``: scheduler, dashboard, slots, tasks."""

    def __init__(self, scene, cases, out_dir, arch="cpu", precision=None, batched=True):
        self.scene, self.cases, self.out_dir = scene, list(cases), os.path.abspath(out_dir)
        self.arch, self.precision, self.batched = arch, precision, batched
        self.summaries, self.timings = {}, []
        self.info = dict(scheduler="embedded", dashboard=None, slots=0, tasks=0)
        self.resumed = 0
        self.interrupted = False
        self.backend_error = None

    @property
    def mode(self):
        return "batched" if self.batched else "sequential"

    def case_dir(self, case):
        return os.path.join(self.out_dir, case.folder)

    def resume(self):
        """Take every case whose folder holds a completed run of the same parameters."""
        from .sweep_cases import completed

        for c in self.cases:
            s = completed(c, self.out_dir)
            if s is not None:
                self.summaries[c.folder] = s
        self.resumed = len(self.summaries)
        return self.resumed

    def to_run(self):
        return [c for c in self.cases if c.folder not in self.summaries]

    def run(self, scheduler=None, workers=1, on_done=None, progress=None, say=None, retries=2):
        """Run the cases not yet done: on an embedded LocalCluster of ``workers`` processes, or the
        cluster at ``scheduler``; ``on_done()`` after every finished task, ``progress`` as
        :meth:`Engine.run` takes it. Ctrl-C ends it with ``interrupted`` set (completed cases stay).
        Raises EngineError when no cluster can be had."""
        from .sweep_cases import completed, make_batches
        from .sweep_dask import Engine, scene_spec

        to_run = self.to_run()
        if not to_run:
            return self
        os.makedirs(self.out_dir, exist_ok=True)
        engine = Engine(scheduler=scheduler, workers=workers, arch=self.arch)
        self.info["scheduler"] = scheduler or "embedded"
        try:
            batches = make_batches(to_run, engine.slots, self.batched)
            spec = scene_spec(self.scene)
            jobs = [(_job(spec, b, self.out_dir, self.arch, self.precision), len(b)) for b in batches]
            self.info.update(slots=engine.slots, tasks=len(jobs), dashboard=engine.dashboard)
            if say is not None:
                where = "an embedded LocalCluster" if engine.embedded else f"the cluster at {engine.address}"
                swept = ", ".join(dict.fromkeys(k for c in to_run for k in c.values)) or "no swept parameter"
                tasks = f"{len(jobs)} task{'s' if len(jobs) != 1 else ''}"
                say(
                    f"sweep: {len(to_run)} cases of {_scene_name(self.scene)} ({swept}) in {tasks} ({self.mode}) "
                    f"on {where}, {engine.slots} worker{'s' if engine.slots != 1 else ''}"
                    + (f"; dashboard {engine.dashboard}" if engine.dashboard else "")
                )

            def finished(i, result, error):
                batch = batches[i]
                if result is not None:
                    self.timings.append(result["timing"])
                    for c in batch:
                        files = result["files"].get(c.folder, {})
                        _materialize(self.case_dir(c), files)
                        if "summary.json" in files:
                            self.summaries[c.folder] = json.loads(files["summary.json"])
                else:
                    if error and error.startswith("BackendError"):
                        self.backend_error = error.split(": ", 1)[-1]
                    for c in batch:
                        self.summaries[c.folder] = {"status": "error", "message": error, "sweep_error": True}
                if on_done is not None:
                    on_done()

            engine.run(jobs, finished, progress=progress, retries=retries)
        except KeyboardInterrupt:
            self.interrupted = True
        finally:
            engine.close()
        for c in to_run:  # a case that ended on its worker as the sweep was stopped
            if c.folder not in self.summaries or self.summaries[c.folder].get("sweep_error"):
                s = completed(c, self.out_dir)
                if s is not None:
                    self.summaries[c.folder] = s
        return self

    def timing(self, wall):
        """The sweep's timing dict (wall: seconds since it started)."""
        t = _merge_timings(self.timings, wall, len(self.cases), self.info["slots"], self.info["tasks"], self.mode)
        t.setdefault("arch", self.arch)
        return t

    def results(self):
        """[(case, its folder, its summary or None)] in grid order."""
        return [(c, self.case_dir(c), self.summaries.get(c.folder)) for c in self.cases]


def run_grid(scene, grid=None, sets=None, cases=None, out_dir=None, workers="auto", **kw):
    """A sweep from Python (the studies built on it): the cartesian product of ``grid`` ({name:
    [values]}) over ``sets`` ({name: value}), or the given ``cases``, of ``scene`` (a bundled name or
    a file) into ``out_dir``, on an embedded cluster of ``workers`` processes (auto: one a core, at
    most one a case); ``kw``: arch, precision, batched (SweepRun), scheduler, resume. Returns the
    SweepRun. Raises SceneError on a bad case, EngineError when no cluster can be had."""
    from .sweep_cases import build_cases, make_cases

    scheduler, resume = kw.pop("scheduler", None), kw.pop("resume", False)
    if cases is None:
        cases = make_cases(dict(grid or {}), dict(sets or {}))
    build_cases(scene, cases)
    run = SweepRun(scene, cases, out_dir, **kw)
    if resume:
        run.resume()
    n = resolve_workers(workers, run.arch, len(run.to_run()) or 1) if scheduler is None else None
    return run.run(scheduler=scheduler, workers=n)


def run_calls(calls, workers="auto", arch="cpu", scheduler=None):
    """Independent runs that are not cases of a scene (a run that samples the fluid every step, as
    validation's still tanks do) on the sweep's engine: ``calls`` [(function, args, kwargs)], each
    function one of the installed package (the workers import it), run as a Dask task of its own on
    an embedded cluster of ``workers`` processes (auto: one a core, at most one a call) or the cluster
    at ``scheduler``. Returns the results in order; raises RuntimeError naming the first that failed,
    EngineError when no cluster can be had."""
    from .sweep_dask import Engine, run_call

    calls = list(calls)
    if not calls:
        return []
    n = resolve_workers(workers, arch, len(calls)) if scheduler is None else None
    results, errors = [None] * len(calls), {}

    def done(i, result, error):
        results[i] = result
        if error is not None:
            errors[i] = error

    jobs = [(dict(fn=fn, args=tuple(args), kwargs=dict(kwargs)), 1) for fn, args, kwargs in calls]
    with Engine(scheduler=scheduler, workers=n or 1, arch=arch) as engine:
        engine.run(jobs, done, task=run_call)
    if errors:
        i = min(errors)
        raise RuntimeError(f"{calls[i][0].__name__} (call {i + 1} of {len(calls)}): {errors[i]}")
    return results


def run_parallel(scene_path, specs, out_dirs, workers, batched=True, arch="cpu", precision=None, quiet=False):
    """The cases ``specs`` ([(name, overrides)]) in the folders ``out_dirs`` on an embedded Dask cluster
    of ``workers`` processes (:class:`SweepRun`); returns (summaries in order, timing dict). For
    benchmarks (the command is :func:`main`)."""
    from .sweep_cases import Case, build_cases

    t0 = time.perf_counter()
    root = (
        os.path.commonpath([os.path.abspath(d) for d in out_dirs])
        if len(out_dirs) > 1
        else os.path.dirname(os.path.abspath(out_dirs[0]))
    )
    cases = [
        Case(i, {}, ov, os.path.relpath(os.path.abspath(d), root))
        for i, ((_, ov), d) in enumerate(zip(specs, out_dirs))
    ]
    build_cases(scene_path, cases)
    run = SweepRun(scene_path, cases, root, arch=arch, precision=precision, batched=batched).run(workers=workers)
    return [run.summaries[c.folder] for c in cases], run.timing(time.perf_counter() - t0)


def _job(spec, batch, out_dir, arch, precision):
    return dict(
        scene=spec,
        cases=[(c.folder, c.overrides) for c in batch],
        out_dir=out_dir,
        arch=arch,
        precision=precision,
        end_time=max(float(c.params["end_time"]) for c in batch),
    )


CSV_COLUMNS = (
    "omega_ratio",
    "omega",
    "omega1",
    "amplitude",
    "amplitude_over_l",
    "half_height_over_l",
    "crest_above_h_over_l",
    "mean_level",
    "theory_over_l",
    "theory_from_rest_over_l",
    "forced_over_l",
    "free_mode_over_l",
    "free_mode_omega_ratio",
    "eta_right_max_over_l",
    "status",
    "solver_iterations_mean",
    "particles_lost",
    "run_seconds",
)


def sweep_rows(summaries):
    rows = []
    for s in summaries:
        if "ramp_response" in s:
            continue
        l = float(s["parameters"]["l"])

        def f(key, s=s, l=l):
            return (s[key] / l) if s.get(key) is not None else float("nan")

        rows.append(
            {
                "omega_ratio": s.get("omega_ratio"),
                "omega": s.get("omega"),
                "omega1": s.get("omega1"),
                "amplitude": s.get("amplitude"),
                "amplitude_over_l": s.get("amplitude_over_l"),
                "half_height_over_l": f("amplitude_half_height"),
                "crest_above_h_over_l": f("amplitude_above_h"),
                "mean_level": s.get("mean_level"),
                "theory_over_l": s.get("amplitude_theory_over_l"),
                "theory_from_rest_over_l": s.get("amplitude_theory_from_rest_over_l"),
                "forced_over_l": f("forced_amplitude"),
                "free_mode_over_l": f("free_mode_amplitude"),
                "free_mode_omega_ratio": (s["free_mode_omega"] / s["omega1"])
                if s.get("free_mode_omega") and s.get("omega1")
                else float("nan"),
                "eta_right_max_over_l": f("eta_right_max"),
                "status": s["status"],
                "solver_iterations_mean": s["solver_iterations_mean"],
                "particles_lost": s["particles_lost"],
                "run_seconds": s["run_seconds"],
            }
        )
    return rows


def write_csv(path, rows):
    tmp = path + ".part"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    os.replace(tmp, path)


def plot(path, rows, summaries, p):
    """A*/l (and the half crest-to-trough height) against ω/ω₁, linear theory overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .theory import wall_elevation_amplitude

    w1 = float(rows[0]["omega1"]) if rows else float(summaries[0]["omega1"])
    ratios = [r["omega_ratio"] for r in rows]
    lo = min(ratios + [0.7]) - 0.05
    hi = max(ratios + [1.3]) + 0.05
    x = np.linspace(lo, hi, 1200)
    th = np.abs(wall_elevation_amplitude(x * w1, float(p.X0), float(p.g), float(p.l), float(p.h))) / float(p.l)
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    ax.plot(x, th, "k-", lw=1.2, label="linear theory |A(ω)|/l")
    num = lambda v: float("nan") if v is None else float(v)  # noqa: E731
    if rows:
        ax.plot(
            ratios,
            [num(r["amplitude_over_l"]) for r in rows],
            "o",
            color="tab:blue",
            label="MPS: A*/l (mean crest above mean level)",
        )
        ax.plot(
            ratios,
            [num(r["half_height_over_l"]) for r in rows],
            "s",
            mfc="none",
            color="tab:orange",
            label="MPS: half crest-to-trough /l",
        )
        ax.plot(
            ratios,
            [num(r["theory_from_rest_over_l"]) for r in rows],
            "x",
            color="k",
            label="linear theory from rest, same A* rule",
        )
        ax.plot(
            ratios,
            [num(r.get("forced_over_l")) for r in rows],
            "D",
            ms=4,
            color="tab:purple",
            label="MPS: response at ω (free mode fitted apart)",
        )
    for s in summaries:
        rr = s.get("ramp_response")
        if rr:
            up = s["parameters"]["ramp_to"] > s["parameters"]["omega_ratio"]
            ax.plot(
                rr["omega_ratio"],
                rr["crest_over_l"],
                "-",
                lw=0.8,
                alpha=0.7,
                color="tab:green" if up else "tab:red",
                label=f"MPS ramp {'up' if up else 'down'}: crest/l",
            )
    data = [r["amplitude_over_l"] for r in rows if r["amplitude_over_l"] is not None]
    top = max([0.05] + [v for v in data if math.isfinite(v)]) * 1.25
    ax.set_ylim(0, top)
    ax.set_xlim(lo, hi)
    formula = summaries[0].get("omega1_formula", "linear") if summaries else "linear"
    ax.set_xlabel(f"ω/ω₁  (ω₁ = {w1:.4f} rad/s, {formula} formula)")
    ax.set_ylabel("wall amplitude / l")
    ax.set_title(
        f"Sloshing response: l = {float(p.l):g} m, h = {float(p.h):g} m, X₀ = {float(p.X0):g} m, "
        f"t = {float(p.end_time):g} s"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path + ".part.png"
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


EXIT_INTERRUPTED = 130


def _error(text):
    print(f"error: {text}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _scene_name(scene):
    return os.path.splitext(os.path.basename(scene))[0]


def _cases_of(args, module, scene_name):
    """(grid, sets, cases) from the command line; ValueError with one line on bad input."""
    from .sweep_cases import make_cases, parse_grid, parse_sets

    items = list(args.grid)
    names = {**getattr(module, "PARAMETERS", {})}
    if args.ratios is not None:
        if any(i.split("=", 1)[0].strip() == "omega_ratio" for i in items):
            raise ValueError("--ratios is --grid omega_ratio=...: give one of the two")
        if "omega_ratio" not in names:
            raise ValueError(f"--ratios: scene {scene_name} has no omega_ratio; use --grid NAME=V1,V2,...")
        items.insert(0, "omega_ratio=" + ",".join(f"{r:g}" for r in parse_ratios(args.ratios)))
    elif not items and "omega_ratio" in names:  # the slosh scene: the study's 17 ratios
        items = ["omega_ratio=" + ",".join(f"{r:g}" for r in DEFAULT_RATIOS)]
    grid = parse_grid(items, module, scene_name)
    sets = parse_sets(args.sets, module, scene_name, grid)
    extra = []
    if "ramp_to" in names:
        for k in ("ramp_to",):
            if k in grid or k in sets:
                raise ValueError(f"--set {k}: the sweep's ramps are --ramp (ω/ω₁ across the --grid omega_ratio range)")
    if args.ramp:
        if "ramp_to" not in names or list(grid) != ["omega_ratio"]:
            raise ValueError("--ramp: for the slosh scene with --grid omega_ratio=... (or --ratios) alone")
        lo, hi = min(grid["omega_ratio"]), max(grid["omega_ratio"])
        for tag, a, b in (("up", lo, hi), ("down", hi, lo)):
            extra.append((f"ramp_{tag}", {**sets, "omega_ratio": a, "ramp_to": b}, "ramp"))
    return grid, sets, make_cases(grid, sets, extra)


def main(argv=None):
    args = parser().parse_args(argv)
    from ..backend import ARCHS
    from ..core.scene import SceneError, load_scene_module
    from ..output.runner import write_json_atomic
    from . import sweep_results
    from .sweep_cases import build_cases

    t_start = time.perf_counter()
    if args.scene and args.scene_arg:
        return _error("give the scene once: SCENE or --scene SCENE")
    scene = args.scene_arg or args.scene or default_scene_path()
    try:
        module = load_scene_module(scene)
    except SceneError as e:
        return _error(e)
    scene_name = _scene_name(scene)
    try:
        grid, sets, cases = _cases_of(args, module, scene_name)
    except ValueError as e:
        return _error(e)
    if args.arch not in ARCHS:
        return _error(f"--arch {args.arch}: use one of {', '.join(ARCHS)}")
    if args.precision not in (None, "f32", "f64"):
        return _error(f"--precision {args.precision}: use f32 or f64")
    if args.scheduler and args.workers is not None:
        return _error("--workers sizes the embedded cluster; with --scheduler the cluster's own workers run the cases")
    try:
        workers = resolve_workers(args.workers or "auto", args.arch, len(cases))
    except ValueError as e:
        return _error(e)
    try:
        build_cases(scene, cases)
    except SceneError as e:
        return _error(e)
    out_dir = os.path.abspath(args.out_dir)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as e:
        return _error(f"output folder '{args.out_dir}' cannot be written ({e.strerror})")

    run = SweepRun(scene, cases, out_dir, arch=args.arch, precision=args.precision, batched=args.batched)
    if args.resume:
        run.resume()
    to_run = run.to_run()
    swept = list(grid)
    say = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, **k, flush=True))

    def write_results():
        rows = sweep_results.rows(cases, run.summaries, out_dir)
        sweep_results.write_csv(os.path.join(out_dir, "sweep.csv"), rows)
        timing = run.timing(time.perf_counter() - t_start)
        end_time = float(cases[0].params["end_time"])
        timing.update(
            cases_run=len(to_run),
            cases_resumed=run.resumed,
            cases_done=sum(1 for c in cases if c.folder in run.summaries),
            scene=scene_name,
            grid=grid,
            sets=sets,
            scheduler=run.info["scheduler"] if to_run else (args.scheduler or "embedded"),
            dashboard=run.info["dashboard"],
            end_time=end_time,
            steps=int(round(end_time / float(cases[0].params["dt"]))),
        )
        write_json_atomic(
            os.path.join(out_dir, "sweep.json"),
            {**timing, "rows": rows, "folders": {c.folder: c.values for c in cases}, "parameters": cases[0].params},
        )
        return rows, timing

    write_results()
    if run.resumed:
        say(f"sweep: --resume: {run.resumed} of {len(cases)} cases already completed in {args.out_dir}")
    if to_run:
        from .sweep_dask import EngineError, say_progress

        try:
            run.run(
                scheduler=args.scheduler,
                workers=workers,
                on_done=write_results,
                progress=None if args.quiet else say_progress(len(to_run)),
                say=say,
            )
        except EngineError as e:
            return _error(e)
    summaries, interrupted = run.summaries, run.interrupted
    if run.backend_error and all(summaries.get(c.folder, {}).get("sweep_error") for c in to_run):
        return _error(run.backend_error)
    rows, timing = write_results()
    if args.plot and len(swept) == 1:
        try:
            sweep_results.plot(os.path.join(out_dir, "sweep.png"), cases, summaries, rows, swept[0], out_dir)
        except Exception as e:  # noqa: BLE001 - a figure must not lose the results
            print(f"warning: sweep.png not drawn ({type(e).__name__}: {e})", file=sys.stderr)
    done = sum(1 for c in cases if summaries.get(c.folder, {}).get("status") == "completed")
    if interrupted:
        print(
            f"sweep: interrupted; {done} of {len(cases)} cases completed in {args.out_dir} "
            "(run the same command with --resume for the rest)",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if not args.quiet:
        _report(rows, timing, swept, args, run.resumed)
    from .sweep_dask import trim_note

    note = trim_note(timing)
    if note:
        print(note, file=sys.stderr)
    bad = [r for r in rows if r.get("status") != "completed"]
    return EXIT_FAILED if bad or len(rows) < len([c for c in cases if c.tag != "ramp"]) else 0


def _materialize(d, files):
    """Write a finished case's files (as the task sent them) into its folder here, atomically, where
    they are not already there (a worker on another machine, or a temporary folder)."""
    os.makedirs(d, exist_ok=True)
    for name in ("probes.csv", "summary.json"):  # the summary last: it marks the case completed
        if name not in files:
            continue
        path = os.path.join(d, name)
        try:
            with open(path, encoding="utf-8") as f:
                if f.read() == files[name]:
                    continue
        except OSError:
            pass
        tmp = path + ".part"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(files[name])
        os.replace(tmp, path)


def _report(rows, timing, swept, args, resumed):
    ran = timing.get("tasks", 0)
    print(
        f"sweep: {timing['cases']} cases {timing['mode']} on {timing.get('arch', args.arch)}"
        + (f" ({timing['workers']} workers, {ran} tasks)" if ran else "")
        + (f", {resumed} resumed" if resumed else "")
        + f": {timing['wall_seconds']:.1f} s wall ({timing['loop_seconds']:.1f} s longest time loop)"
    )
    if timing.get("worker_wall_seconds") and len(timing["worker_wall_seconds"]) > 1:
        took = [f"t = {t:.2f} s" for t in timing["worker_all_threads_from_t"] if t is not None]
        print(
            f"  tasks: {' / '.join(f'{w:.1f}' for w in timing['worker_wall_seconds'])} s wall; the last one's "
            f"solves on every thread from: {', '.join(took) or 'none'}"
        )
    num = lambda v: float("nan") if v is None or v == "" else float(v)  # noqa: E731
    lead = [k for k in swept if k != "omega_ratio"]
    head = "".join(f"{k:>12}" for k in lead)
    if rows and "amplitude_over_l" in rows[0]:
        print(f"  {head}{'ω/ω₁':>6} {'A*/l':>8} {'(c-t)/2l':>8} {'at ω':>8} {'linear':>8} {'lin.rest':>8}  status")
        for r in rows:
            print(
                "  "
                + "".join(f"{_fmt(r[k]):>12}" for k in lead)
                + f"{num(r['omega_ratio']):6.3f} {num(r['amplitude_over_l']):8.4f} {num(r['half_height_over_l']):8.4f} "
                f"{num(r['forced_over_l']):8.4f} {num(r['theory_over_l']):8.4f} "
                f"{num(r['theory_from_rest_over_l']):8.4f}  {r['status']}"
            )
    elif rows and "front_rms_martin_moyce" in rows[0]:
        head = "".join(f"{k:>12}" for k in swept)
        print(f"  {head} {'RMS M&M':>8} {'RMS K&O':>8} {'T end':>6}  status")
        for r in rows:
            print(
                "  "
                + "".join(f"{_fmt(r[k]):>12}" for k in swept)
                + f" {num(r['front_rms_martin_moyce']):8.4f} {num(r['front_rms_koshizuka_oka']):8.4f} "
                f"{num(r['front_T_end']):6.2f}  {r['status']}"
            )
    else:
        head = "".join(f"{k:>12}" for k in swept)
        print(f"  {head} {'iterations':>10} {'Courant':>8}  status")
        for r in rows:
            print(
                "  "
                + "".join(f"{_fmt(r.get(k)):>12}" for k in swept)
                + f" {num(r.get('solver_iterations_mean')):10.1f} {num(r.get('max_courant')):8.3f}  {r.get('status')}"
            )
    plot = args.plot and len(swept) == 1 and os.path.isfile(os.path.join(args.out_dir, "sweep.png"))
    print(f"  outputs: {args.out_dir}/sweep.csv, sweep.json" + (", sweep.png" if plot else ""))


def _fmt(v):
    from .sweep_cases import format_value

    return format_value(v) if v is not None else ""


if __name__ == "__main__":
    raise SystemExit(main())
