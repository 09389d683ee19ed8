"""SPHERIC Test 2 (Kleefsman et al. 2005) at coarse resolutions: scenes/dam_break_obstacle_3d.py run at
two D (a factor 1.25 apart), P1-P8 and H1-H4 against the experiment's record: the time of the impact on
the box (P1 first above 1 kPa), P1's peak, and the RMS difference of each level over the run.

    python benchmarks/spheric_test2.py [--quick] [--end-time T] [--arch cuda]

Writes benchmarks/results/spheric_test2.{json,md} (``--quick``: spheric_test2_quick) and
docs/img/spheric_test2.png (P1, P5, H1-H4 against the record).
"""

import argparse
import json
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
DOCS_IMG = os.path.join(os.path.dirname(HERE), "docs", "img")


def run(out, D, dt, end_time, arch):
    from taichi_mps import cli

    argv = ["dam_break_obstacle_3d", "--quiet", "--movie", "none", "--checkpoint-interval", "0", "--out-dir", out]
    argv += ["--arch", arch]
    for s in (f"D={D}", f"dt={dt}", f"end_time={end_time}", "probe_interval=0.005"):
        argv += ["--set", s]
    rc = cli.main(argv)
    if rc != 0:
        raise RuntimeError(f"SPHERIC Test 2 at D = {D} exited {rc}")
    data = np.genfromtxt(os.path.join(out, "probes.csv"), delimiter=",", names=True)
    summary = json.load(open(os.path.join(out, "summary.json")))
    return {n: data[n] for n in data.dtype.names}, summary


def impact_time(t, p, threshold=1000.0):
    wet = np.asarray(p) > threshold
    return float(t[np.argmax(wet)]) if wet.any() else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse and short (a smoke test, not results)")
    ap.add_argument("--end-time", type=float, default=None, help="simulated seconds (default 3; quick 0.6)")
    ap.add_argument("--arch", default="cpu")
    args = ap.parse_args(argv)
    import _results

    from taichi_mps.studies import spheric

    record, provenance = spheric.load_record()
    end = args.end_time or (0.6 if args.quick else 3.0)
    cases = [(0.1, 0.004)] if args.quick else [(0.05, 0.002), (0.04, 0.0016)]
    rows, runs = [], {}
    for D, dt in cases:
        with tempfile.TemporaryDirectory() as tmp:
            table, summary = run(tmp, D, dt, end, args.arch)
        cmp = spheric.compare(table, spheric.PRESSURES[:1] + spheric.LEVELS, t_max=end)
        row = dict(
            D=D,
            dt=dt,
            particles=summary["n_particles"],
            run_seconds=summary["run_seconds"],
            P1_impact=impact_time(table["t"], table["P1"]),
            P1_impact_record=impact_time(record["t"], record["P1"]),
            P1_peak=cmp["P1"]["peak"],
            P1_peak_record=cmp["P1"]["peak_record"],
            **{f"{h}_rms": cmp[h]["rms"] for h in spheric.LEVELS},
        )
        rows.append(row)
        runs[D] = table
        print(row, flush=True)
    head = (
        "| D [m] | particles | run [s] | P1 impact [s] (record) | P1 peak [Pa] (record) | RMS H1 | H2 | H3 | H4 [m] |"
    )
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        impact = "dry" if r["P1_impact"] is None else f"{r['P1_impact']:.3f}"
        lines.append(
            f"| {r['D']:g} | {r['particles']:,} | {r['run_seconds']:.0f} | {impact} ({r['P1_impact_record']:.3f}) "
            f"| {r['P1_peak']:.0f} ({r['P1_peak_record']:.0f}) | "
            + " | ".join(f"{r[h + '_rms']:.3f}" for h in spheric.LEVELS)
            + " |"
        )
    note = f"\nRecord: {provenance}\nOver t <= {end:g} s; levels NaN (dry) read 0.\n"
    name = "spheric_test2_quick" if args.quick else "spheric_test2"
    command = "python benchmarks/spheric_test2.py" + (" --quick" if args.quick else "") + f" --end-time {end:g}"
    print(_results.write(name, command, rows, "\n".join(lines) + note))
    if not args.quick:
        plot(runs, record, end)


def plot(runs, record, end):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("P1", "P5", "H1", "H2", "H3", "H4")
    fig, axes = plt.subplots(3, 2, figsize=(10, 9), sharex=True)
    keep = record["t"] <= end
    for ax, n in zip(axes.flat, names):
        ax.plot(record["t"][keep], record[n][keep], "k-", lw=0.8, label="experiment")
        for D, table in runs.items():
            ax.plot(table["t"], np.nan_to_num(table[n]), lw=1.0, label=f"MPS D = {D:g} m")
        ax.set_title(n)
        ax.set_ylabel("Pa" if n.startswith("P") else "m")
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    os.makedirs(DOCS_IMG, exist_ok=True)
    fig.savefig(os.path.join(DOCS_IMG, "spheric_test2.png"), dpi=90)


if __name__ == "__main__":
    main()
