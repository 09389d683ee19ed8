"""The sloshing sweep's response at the forcing frequency and its volume, per case, from a finished
sweep (issue 29, items 3 and 4): the forced amplitude (the free mode fitted beside it) against linear
steady theory |A(ω)|, the fitted free mode's ω/ω₁, and the interior fluid's volume drift.

    python -m taichi_mps.sweep --set volume_relaxation=1 --out-dir out/sweep_best     # the 20 s sweep
    python benchmarks/sweep_response.py out/sweep_best --name sweep_response_best [--label "..."]

Writes benchmarks/results/NAME.{json,md}; the md also says which cases miss the issue's bounds (the
response within 5 % for every ω/ω₁ ≤ 0.9 and ≥ 1.1; |drift| ≤ 0.1 % over 20 s in every case).
"""

import argparse
import glob
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def rows_of(sweep_dir):
    rows = []
    for path in sorted(glob.glob(os.path.join(sweep_dir, "*", "summary.json"))):
        s = json.load(open(path))
        if "omega_ratio" not in s:
            continue
        forced, theory = s.get("forced_amplitude"), s.get("amplitude_theory")
        rows.append(
            dict(
                omega_ratio=s["omega_ratio"],
                X0=s["parameters"].get("X0"),
                status=s["status"],
                end_time=s["parameters"]["end_time"],
                forced_over_l=forced / s["parameters"]["l"] if forced else None,
                theory_over_l=theory / s["parameters"]["l"] if theory else None,
                forced_error=(forced / theory - 1) if forced and theory else None,
                free_mode_omega_ratio=(s["free_mode_omega"] / s["omega1"]) if s.get("free_mode_omega") else None,
                volume_drift=s.get("volume_drift"),
                particles_lost=s.get("particles_lost"),
                options={
                    k: s["parameters"][k] for k in ("surface_gradient", "volume_relaxation") if k in s["parameters"]
                },
            )
        )
    return sorted(rows, key=lambda r: (r["omega_ratio"], -(r["X0"] or 0)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("--name", default="sweep_response")
    ap.add_argument("--label", default="")
    a = ap.parse_args(argv)
    import _results

    rows = rows_of(a.sweep_dir)
    amplitudes = len({r["X0"] for r in rows}) > 1  # a sweep over the forcing's amplitude too: an X0 column
    pct = lambda v, f="{:+.1f} %": "—" if v is None else f.format(100 * v)  # noqa: E731
    lines = [
        f"{a.label}".strip(),
        "",
        "| ω/ω₁ |"
        + (" X0 [m] |" if amplitudes else "")
        + " response at ω / l | linear / l | error | free mode ω/ω₁ | volume drift | lost |",
        "|---|" + ("---|" if amplitudes else "") + "---|---|---|---|---|---|",
    ]
    for r in rows:
        num = lambda v: "—" if v is None else f"{v:.4f}"  # noqa: E731
        fm = "—" if r["free_mode_omega_ratio"] is None else f"{r['free_mode_omega_ratio']:.4f}"
        lines.append(
            f"| {r['omega_ratio']:g} |"
            + (f" {r['X0']:g} |" if amplitudes else "")
            + f" {num(r['forced_over_l'])} | {num(r['theory_over_l'])} | {pct(r['forced_error'])} "
            f"| {fm} | {pct(r['volume_drift'], '{:+.3f} %')} | {r['particles_lost']} |"
        )
    off = [r for r in rows if (r["omega_ratio"] <= 0.9 or r["omega_ratio"] >= 1.1) and r["forced_error"] is not None]
    miss = [r["omega_ratio"] for r in off if abs(r["forced_error"]) > 0.05]
    drifts = [abs(r["volume_drift"]) for r in rows if r["volume_drift"] is not None]
    lines += [
        "",
        f"Response within 5 % at ω/ω₁ ≤ 0.9 and ≥ 1.1: {len(off) - len(miss)} of {len(off)}"
        + (f" (missed at {', '.join(f'{m:g}' for m in miss)})" if miss else ""),
        f"Largest |volume drift|: {100 * max(drifts):.3f} %" if drifts else "No volume drift recorded",
    ]
    command = "python benchmarks/sweep_response.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for p in _results.write(a.name, command.strip(), rows, "\n".join(lines)):
        print(p)


if __name__ == "__main__":
    main()
