"""What the embedded Dask cluster of a sweep costs by itself: the cpu seconds its processes (scheduler
and client in this process, the nannies and workers in theirs) burn while no task runs, at Dask's own
settings and with the sweep's (:data:`taichi_mps.studies.sweep.engine.QUIET_CLUSTER`, the workers
started without ``MALLOC_TRIM_THRESHOLD_``), alternated.

    python benchmarks/dask_background.py                    # 2 workers, 3 rounds of 30 s each way
    python benchmarks/dask_background.py --workers 4 --rounds 5 --seconds 60

On a machine whose cores the time loops fill, this is time taken from them. Writes
benchmarks/results/dask_background.{json,md}.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import _results  # noqa: E402
import psutil  # noqa: E402  (a dependency of distributed)

from taichi_mps.studies.sweep.engine import Engine  # noqa: E402

SETTINGS = {"dask": True, "sweep": False}  # name -> Engine's dask_defaults


def tree_cpu_seconds():
    """User + system cpu seconds of this process and every process under it."""
    me = psutil.Process()
    total = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:  # a process that ended between the listing and the reading
            pass
    return total


def idle_cost(workers, seconds, settle, dask_defaults):
    with Engine(workers=workers, dask_defaults=dask_defaults):
        time.sleep(settle)
        c0, t0 = tree_cpu_seconds(), time.perf_counter()
        time.sleep(seconds)
        return tree_cpu_seconds() - c0, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=30.0, help="measured idle time a round")
    ap.add_argument("--settle", type=float, default=5.0, help="seconds after the start before measuring")
    args = ap.parse_args(argv)
    rows = []
    for k in range(args.rounds):
        for name, dask_defaults in SETTINGS.items():
            cpu, wall = idle_cost(args.workers, args.seconds, args.settle, dask_defaults)
            rows.append(dict(round=k + 1, settings=name, cpu_seconds=round(cpu, 3), wall_seconds=round(wall, 2),
                             core_share=round(cpu / wall, 4)))  # fmt: skip
            print(f"round {k + 1} {name:>5}: {cpu:6.2f} cpu s in {wall:.1f} s ({100 * cpu / wall:.1f} % of a core)")
    mean = {n: sum(r["core_share"] for r in rows if r["settings"] == n) / args.rounds for n in SETTINGS}
    for n, v in mean.items():
        print(f"mean {n:>5}: {100 * v:.1f} % of a core")
    table = "\n".join(
        [
            f"Embedded cluster of {args.workers} workers, idle, {args.seconds:g} s a round, alternated.",
            "",
            "| round | settings | cpu s | wall s | share of a core |",
            "|---|---|---|---|---|",
            *(
                f"| {r['round']} | {r['settings']} | {r['cpu_seconds']:.2f} | {r['wall_seconds']:.1f} "
                f"| {100 * r['core_share']:.1f} % |"
                for r in rows
            ),
            *(f"| mean | {n} | | | {100 * v:.1f} % |" for n, v in mean.items()),
        ]
    )
    command = "python benchmarks/dask_background.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for path in _results.write("dask_background", command.strip(), dict(rows=rows, mean_core_share=mean), table):
        print("wrote", path)


if __name__ == "__main__":
    main()
