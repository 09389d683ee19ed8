"""Two versions of the package side by side: the dam break run by each in turn, alternating.

    python benchmarks/ab_speed.py --before /path/to/other/checkout [--rounds 3] [--D 0.008 0.01 0.005 0.0025]

``--before`` is a directory holding another version's ``taichi_mps`` (e.g. ``git worktree add`` or
``git archive`` of an earlier commit); "after" is this checkout. Each run is a process of its own
(its Taichi starts warm: the offline cache holds both versions' kernels after the first round, which
is dropped). Per run: the set-up and first step (``compile_seconds``: the warm start), the loop's
particle-steps/s by the wall clock and by the process's cpu time (the loops run on one core, so the cpu
time is the less disturbed by other jobs on a shared machine). The cases: the study's main job at
D = 0.008 (the bundled dam break, 1,239 particles) and the benchmark's column 0.25 x 0.5 m at
D = 0.01, 0.005, 0.0025 (2k, 7k, 24k particles; Δt = 0.1 D); ``--batch-steps N``: also the sweep's batch of
one worker (every other one of the study's 17 slosh cases, batched, solves on one thread). Results:
``benchmarks/results/ab_speed.{json,md}`` (``--name``: another name) with the medians of the rounds.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

ONE = r"""
import json, sys, tempfile, time
t0 = time.perf_counter()
import taichi_mps as tm
from taichi_mps.output.runner import Runner
D, steps, main_job = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1"
over = {"D": D} if main_job else {"D": D, "dt": 0.1 * D, "L": 0.25, "tank_height": 4.0}
scene = tm.load_scene("dam_break", over)
scene.p["end_time"] = steps * float(scene.p.dt)
sim = tm.Simulation(scene, arch="cpu")
with tempfile.TemporaryDirectory() as d:
    s = Runner(sim, d, quiet=True, movie=None).run()[0]
keep = ("n_particles", "steps", "particle_steps_per_second", "compile_seconds", "run_seconds", "run_cpu_seconds",
        "solver_iterations_mean")
out = {k: s.get(k) for k in keep}
out["process_seconds"] = time.perf_counter() - t0
print(json.dumps(out))
"""


BATCH = r"""
import json, os, sys, tempfile
import taichi_mps as tm
from taichi_mps.studies.sweep.cases import DEFAULT_RATIOS
from taichi_mps.studies.sweep.worker import run_cases
steps = int(sys.argv[1])
scenes = [tm.load_scene("slosh", {"omega_ratio": r}) for r in DEFAULT_RATIOS[0::2]]
for s in scenes:
    s.p["end_time"] = steps * float(s.p.dt)
with tempfile.TemporaryDirectory() as d:
    dirs = [os.path.join(d, str(c)) for c in range(len(scenes))]
    summaries, timing = run_cases(scenes, dirs, parallel_solves=False)
s = summaries[0]
n = sum(x["n_particles"] for x in summaries)
print(json.dumps({"n_particles": n, "steps": s["steps"], "run_cpu_seconds": s["run_cpu_seconds"],
                  "run_seconds": s["run_seconds"], "compile_seconds": s["compile_seconds"], "cases": len(scenes)}))
"""


def run_batch(tree, steps):
    """The sweep's batch on one worker (9 slosh cases, one thread), ``steps`` steps from rest."""
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run([sys.executable, "-c", BATCH, str(steps)], capture_output=True, text=True, env=env, cwd=tree)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    r = json.loads(out.stdout.strip().splitlines()[-1])
    cpu, wall = r["run_cpu_seconds"], r["run_seconds"]
    r["cpu_particle_steps_per_second"] = r["n_particles"] * (r["steps"] - 1) / cpu
    r["particle_steps_per_second"] = r["n_particles"] * (r["steps"] - 1) / wall
    r["cpu_ms_a_case_step"] = cpu / (r["steps"] - 1) / r["cases"] * 1e3
    return r


def run(tree, D, steps, main_job):
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run(
        [sys.executable, "-c", ONE, str(D), str(steps), "1" if main_job else "0"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
    )
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    r = json.loads(out.stdout.strip().splitlines()[-1])
    cpu = r.get("run_cpu_seconds") or 0.0
    r["cpu_particle_steps_per_second"] = r["n_particles"] * (r["steps"] - 1) / cpu if cpu > 0 else None
    return r


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", required=True, help="a directory holding the other version's taichi_mps")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds after a first, dropped one")
    ap.add_argument("--D", type=float, nargs="+", default=[0.008, 0.01, 0.005, 0.0025])
    ap.add_argument("--steps", type=int, nargs="+", default=[400, 300, 150, 60], help="steps for each D")
    ap.add_argument(
        "--batch-steps",
        type=int,
        default=0,
        help="also the sweep's batch (9 slosh cases on one thread, as a sweep worker) for this many steps",
    )
    ap.add_argument("--no-save", dest="save", action="store_false")
    ap.add_argument("--name", default="ab_speed", help="the results' file name under benchmarks/results/")
    a = ap.parse_args(argv)
    if not os.path.isdir(os.path.join(a.before, "taichi_mps")):
        print(f"error: --before {a.before} holds no taichi_mps folder", file=sys.stderr)
        return 2
    if len(a.steps) != len(a.D):
        print("error: give one --steps for each --D", file=sys.stderr)
        return 2
    trees = {"before": os.path.abspath(a.before), "after": ROOT}
    load0 = os.getloadavg()[0]
    print(f"{os.cpu_count()} cores, load average {load0:.1f} at the start")
    runs = []
    for rnd in range(a.rounds + 1):
        for D, steps in zip(a.D, a.steps):
            for name in ("before", "after") if rnd % 2 == 0 else ("after", "before"):
                r = run(trees[name], D, steps, main_job=D == 0.008)
                r.update(version=name, D=D, round=rnd)
                print(
                    f"round {rnd} D={D:g} {name:6s} {r['n_particles']:6d} particles: "
                    f"{r['particle_steps_per_second']:10,.0f} p-steps/s (wall), "
                    f"{r['cpu_particle_steps_per_second'] or 0:10,.0f} (cpu), compile {r['compile_seconds']:.2f} s",
                    flush=True,
                )
                if rnd > 0:
                    runs.append(r)
        for name in ("before", "after") if rnd % 2 == 0 else ("after", "before"):
            if a.batch_steps > 0:
                r = run_batch(trees[name], a.batch_steps)
                r.update(version=name, D="batch", round=rnd)
                print(
                    f"round {rnd} sweep batch {name:6s} {r['n_particles']:6d} particles: "
                    f"{r['cpu_ms_a_case_step']:.3f} ms cpu a case-step, compile {r['compile_seconds']:.2f} s",
                    flush=True,
                )
                if rnd > 0:
                    runs.append(r)
    load1 = os.getloadavg()[0]
    rows = []
    for D in a.D + (["batch"] if a.batch_steps > 0 else []):
        row = {"D": D}
        for name in ("before", "after"):
            rs = [r for r in runs if r["D"] == D and r["version"] == name]
            row["particles"] = rs[0]["n_particles"]
            for key in ("particle_steps_per_second", "cpu_particle_steps_per_second", "compile_seconds"):
                row[f"{name}_{key}"] = statistics.median(r[key] for r in rs)
        rows.append(row)
    print(f"load average {load1:.1f} at the end; medians of {a.rounds} rounds:")
    table = [
        "| D [m] | particles | p-steps/s before (wall / cpu) | after (wall / cpu) | cpu ratio | "
        "warm start before [s] | after [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        line = (
            f"| {r['D'] if r['D'] == 'batch' else format(r['D'], 'g')} | {r['particles']:,} | {r['before_particle_steps_per_second']:,.0f} / "
            f"{r['before_cpu_particle_steps_per_second']:,.0f} | {r['after_particle_steps_per_second']:,.0f} / "
            f"{r['after_cpu_particle_steps_per_second']:,.0f} | "
            f"{r['after_cpu_particle_steps_per_second'] / r['before_cpu_particle_steps_per_second']:.2f} | "
            f"{r['before_compile_seconds']:.2f} | {r['after_compile_seconds']:.2f} |"
        )
        table.append(line)
        print(line)
    if a.batch_steps > 0:
        table += [
            "",
            "batch: the sweep's batch on one worker (9 slosh cases, one thread; its cpu ms a case-step "
            + ", ".join(
                f"{n} {statistics.median(r['cpu_ms_a_case_step'] for r in runs if r['D'] == 'batch' and r['version'] == n):.3f}"
                for n in ("before", "after")
            )
            + f"), {a.batch_steps} steps from rest.",
        ]
    table += ["", f"Load average {load0:.1f} at the start, {load1:.1f} at the end ({os.cpu_count()} cores)."]
    if a.save:
        sys.path.insert(0, HERE)
        import _results

        data = {"before": trees["before"], "rows": rows, "runs": runs, "load_average": [load0, load1]}
        _results.save(a.name, "ab_speed.py", argv, data, "\n".join(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
