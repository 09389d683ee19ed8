"""The dam-break column's acceleration at t = 0+ against potential flow (issue 29: how a free-surface
particle feels the pressure's slope), one row per option set and D:
taichi_mps/studies/validation/impulsive_start.py.

    PYTHONPATH=. python benchmarks/impulsive_start.py [--D 0.008,0.004] \
        [--row default --row "corrected:surface_gradient=corrected"]

A row is ``label:name=value,...`` (a bare label: the defaults). Writes
benchmarks/results/impulsive_start.{json,md} (merged by label and D)."""

import argparse
import json
import os

from _results import RESULTS, parse_row, save

from taichi_mps.studies.validation import impulsive_start

NAME = "impulsive_start"


def table(rows):
    lines = [
        "| option set | D [m] | top row a_y/g (exact) | ratio | face a_x/g (exact) | ratio | corner a_y/g (exact) "
        "| RMS \\|a − exact\\|/g | interior |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['D']:g} | {r['top_ay']:+.3f} ({r['top_ay_exact']:+.3f}) | {r['top_ratio']:.2f} "
            f"| {r['face_ax']:+.3f} ({r['face_ax_exact']:+.3f}) | {r['face_ratio']:.2f} "
            f"| {r['corner_ay']:+.3f} ({r['corner_ay_exact']:+.3f}) | {r['rms']:.3f} | {r['rms_interior']:.3f} |"
        )
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--D", default="0.008,0.004")
    ap.add_argument("--row", action="append", default=[])
    ap.add_argument("--arch", default="cpu")
    a = ap.parse_args(argv)
    path = os.path.join(RESULTS, NAME + ".json")
    old = json.load(open(path))["results"] if os.path.exists(path) else []
    results = {(r["label"], r["D"]): r for r in old}
    for label, opts in [parse_row(r) for r in (a.row or ["default"])]:
        for D in (float(d) for d in a.D.split(",")):
            r = impulsive_start.run(opts, D, arch=a.arch)
            r.update(label=label, options=opts)
            results[(label, D)] = r
            print(
                f"{label} D={D:g}: top {r['top_ratio']:.2f}, face {r['face_ratio']:.2f}, rms {r['rms']:.3f}", flush=True
            )
    rows = sorted(results.values(), key=lambda r: (r["label"], -r["D"]))
    save(NAME, "impulsive_start.py", argv, rows, table(rows))


if __name__ == "__main__":
    main()
