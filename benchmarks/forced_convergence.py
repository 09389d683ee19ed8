"""How the sloshing response at the forcing frequency converges with the run's length: from each
case of a finished sweep (``python -m taichi_mps.sweep --out-dir DIR``), the forced amplitude fitted
on the first 5, 10 and 15 s of its 20 s record (a shorter run's record is the same, to the bit, as
the start of a longer one) against the whole record and against linear theory.

    python benchmarks/forced_convergence.py DIR [--lengths 5,10,15]

Writes benchmarks/results/forced_convergence.{json,md}.
"""

import argparse
import glob
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--lengths", default="5,10,15")
    args = ap.parse_args(argv)
    import _results

    from taichi_mps.output.sloshing import forced_response
    from taichi_mps.theory import wall_elevation_amplitude

    lengths = [float(v) for v in args.lengths.split(",")]
    rows = []
    for summary_path in sorted(glob.glob(os.path.join(args.sweep_dir, "*", "summary.json"))):
        s = json.load(open(summary_path))
        if s.get("status") != "completed" or "omega" not in s:
            continue
        data = np.genfromtxt(os.path.join(os.path.dirname(summary_path), "probes.csv"), delimiter=",", names=True)
        t, eta = data["t"], data["eta_right"] - data["eta_mean"]
        p = s["parameters"]
        l = float(p["l"])
        theory = abs(wall_elevation_amplitude(s["omega"], float(p["X0"]), float(p["g"]), l, float(p["h"])))
        row = dict(omega_ratio=s["omega_ratio"], theory_over_l=theory / l, end=float(t[-1]))
        full = forced_response(t, eta, s["omega"], s["omega1"])["amplitude"]
        row["full_over_l"] = None if full is None else full / l
        for T in lengths:
            a = forced_response(t[t <= T + 1e-9], eta[t <= T + 1e-9], s["omega"], s["omega1"])["amplitude"]
            row[f"T{T:g}_over_l"] = None if a is None else a / l
            row[f"T{T:g}_vs_full"] = None if a is None or not full else a / full - 1
        rows.append(row)
    rows.sort(key=lambda r: r["omega_ratio"])

    def fmt(v, spec):
        return "—" if v is None else format(v, spec)

    head = (
        "| ω/ω₁ | linear \\|A\\|/l | 20 s: at ω /l | vs linear | "
        + " | ".join(f"{T:g} s: /l (vs 20 s)" for T in lengths)
        + " |"
    )
    table = [head, "|" + "---|" * (4 + len(lengths))]
    for r in rows:
        dev = None if r["full_over_l"] is None else r["full_over_l"] / r["theory_over_l"] - 1
        cells = [f"{fmt(r[f'T{T:g}_over_l'], '.4f')} ({fmt(r[f'T{T:g}_vs_full'], '+.1%')})" for T in lengths]
        table.append(
            f"| {r['omega_ratio']:g} | {r['theory_over_l']:.4f} | {fmt(r['full_over_l'], '.4f')} | "
            f"{fmt(dev, '+.1%')} | " + " | ".join(cells) + " |"
        )
    for T in lengths:
        d = [abs(r[f"T{T:g}_vs_full"]) for r in rows if r[f"T{T:g}_vs_full"] is not None]
        if d:
            table.append(f"\n{T:g} s: the largest deviation from the 20 s value {max(d):.1%} over {len(d)} cases.")
    print("\n".join(table))
    command = f"python benchmarks/forced_convergence.py {args.sweep_dir} --lengths {args.lengths}"
    for path in _results.write("forced_convergence", command, rows, "\n".join(table)):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
