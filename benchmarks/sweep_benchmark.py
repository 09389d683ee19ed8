"""Batched against sequential: wall time of the sloshing sweep run each way.

    python benchmarks/sweep_benchmark.py                      # 17 cases, 0.5 s each, batched and sequential
    python benchmarks/sweep_benchmark.py --mode all           # ... and batched over 2 worker processes
    python benchmarks/sweep_benchmark.py --end-time 20        # the full sweep
    python benchmarks/sweep_benchmark.py --mode batched --end-time 2 --arch cuda

Every mode runs the cases as the sweep does (:func:`taichi_mps.studies.sweep.run_grid`, an embedded
Dask cluster): ``batched`` (one worker, one task: one Simulation holding all cases, one launch per
step phase, the pressure solves of the cases side by side on the cpu's threads once it is the only
task), ``sequential`` (one worker, one case a task: one Simulation per case, one after another: the
baseline), ``workers`` (the cases split over ``--workers`` processes, each batched on one core).
Prints, per mode: wall seconds (cluster start + set-up + compile + time loop), the time loop alone
(the sequential mode's tasks summed), ms per step, and the extrapolation of the time loop to the
full 20 s (20,000 steps) plus the measured set-up; then the speed-ups against sequential. A short end_time starts from rest, where the pressure
solve needs fewer iterations than later in the run, so the extrapolation is a lower bound. On a
shared machine the figures move with the load: the load average is printed before and after, and
the cpu time of the process and its workers too (a sequential run uses one core, so on an idle
machine its wall time is about its cpu time).
"""

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from taichi_mps.core.scene import load_scene_module  # noqa: E402
from taichi_mps.studies.sweep import run_grid  # noqa: E402
from taichi_mps.studies.sweep.cases import DEFAULT_RATIOS, parse_grid, parse_sets  # noqa: E402

FULL_STEPS = 20000


def _cpu():
    """cpu seconds of this process and its finished children (the worker processes)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def load():
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--end-time", type=float, default=0.5, help="simulated seconds per case (default 0.5)")
    ap.add_argument("--ratios", default=",".join(f"{r:g}" for r in DEFAULT_RATIOS))
    ap.add_argument(
        "--mode",
        default="both",
        choices=("both", "all", "batched", "sequential", "workers"),
        help="both: batched and sequential; all: also 'workers' (batched, split over --workers processes)",
    )
    ap.add_argument("--workers", type=int, default=2, help="processes of the 'workers' mode (default 2)")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--precision", default=None)
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out-dir", default=None, help="where the runs write (default a temporary folder)")
    args = ap.parse_args(argv)
    module = load_scene_module("slosh")
    try:
        grid = parse_grid([f"omega_ratio={args.ratios}"], module, "slosh")
        sets = parse_sets([*args.sets, f"end_time={args.end_time:g}"], module, "slosh", grid)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    ratios = grid["omega_ratio"]
    out = args.out_dir or tempfile.mkdtemp(prefix="sweep_bench_")
    modes = {"both": ("batched", "sequential"), "all": ("batched", "workers", "sequential")}.get(
        args.mode, (args.mode,)
    )
    results = {}
    print(
        f"sweep benchmark: {len(ratios)} cases x {args.end_time:g} s on {args.arch}; "
        f"load average {load():.2f}; outputs under {out}",
        flush=True,
    )
    for mode in modes:
        t0, c0 = time.perf_counter(), _cpu()
        run = run_grid(
            "slosh",
            grid=grid,
            sets=sets,
            out_dir=os.path.join(out, mode),
            workers=args.workers if mode == "workers" else 1,
            batched=mode != "sequential",
            arch=args.arch,
            precision=args.precision,
        )
        wall = time.perf_counter() - t0
        cpu = _cpu() - c0
        if run.interrupted:
            return 130
        summaries = [s or {"status": "missing"} for _, _, s in run.results()]
        steps = int(round(args.end_time / float(run.cases[0].params["dt"])))
        # one worker runs the sequential mode's tasks one after another; the others' overlap
        loops = [t["loop_seconds"] for t in run.timings]
        loop = sum(loops) if mode == "sequential" else max(loops, default=0.0)
        per_step = loop / max(steps - 1, 1)
        overhead = wall - loop
        full = per_step * FULL_STEPS + overhead
        its = sum(s.get("solver_iterations_mean", float("nan")) for s in summaries) / len(summaries)
        bad = [s["status"] for s in summaries if s["status"] != "completed"]
        results[mode] = dict(wall=wall, loop=loop, per_step=per_step, full=full, cpu=cpu)
        label = f"workers={args.workers}" if mode == "workers" else mode
        print(
            f"  {label:10s} wall {wall:8.2f} s  (time loop {loop:8.2f} s, set-up/compile {overhead:6.2f} s)  "
            f"{per_step * 1e3:8.2f} ms/step for all cases  CG iterations {its:.0f}  "
            f"-> 20 s sweep ~ {full / 60:6.1f} min; process cpu {cpu:8.2f} s ({cpu / wall:.0%} of wall: "
            f"~ {full * min(1.0, cpu / wall) / 60:.1f} min on an idle core)"
            + (f"  [{len(bad)} cases not completed]" if bad else ""),
            flush=True,
        )
    if "sequential" in results:
        s = results["sequential"]
        for mode in ("batched", "workers"):
            if mode in results:
                b = results[mode]
                print(
                    f"  speed-up {mode} vs sequential: wall {s['wall'] / b['wall']:.2f}x, "
                    f"time loop {s['loop'] / b['loop']:.2f}x, extrapolated 20 s sweep {s['full'] / b['full']:.2f}x, "
                    f"cpu time {s['cpu'] / b['cpu']:.2f}x"
                )
    print(f"  load average after: {load():.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
