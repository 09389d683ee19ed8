"""The sloshing tank's own frequency in free oscillation, against linear theory, at three resolutions
(issue 29, item 3): taichi_mps/studies/sloshing_frequency.py on scenes/slosh.py started in its first
mode (``mode_amplitude``, X0 = 0), one row per option set and D, Δt = 0.1 D/(1 m/s) as the scene's.

    PYTHONPATH=. python benchmarks/sloshing_frequency.py [--D 0.02,0.01,0.005] [--periods 5] \
        [--row "default" --row "corrected:surface_gradient=corrected"]

A row is ``label:name=value,...`` (--set style; a bare label: the defaults). Writes
benchmarks/results/sloshing_frequency.{json,md} (merged by label and D): ω/ω₁ measured, its error,
the decay rate δ/ω₁ (> 0: damped), the fit's rms residual, and the observed order of the error over
the resolutions (theory.observed_order). A row may set ``mode_amplitude`` (the start's wall elevation a,
5 mm unless given): the table then also gives the error less the amplitude's own second-order shift
(theory.standing_wave_frequency_ratio, Tadjbakhsh & Keller 1960) at the fitted amplitude. ``--name``: the
results' file name (default sloshing_frequency)."""

import argparse
import json
import os
import sys
import time

import numpy as np
from _results import RESULTS, parse_row, write

from taichi_mps.core.scene import load_scene, load_scene_module
from taichi_mps.studies.sloshing_frequency import START, built_width, free_oscillation
from taichi_mps.theory import observed_order, omega1, standing_wave_frequency_ratio

NAME = "sloshing_frequency"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--D", default="0.02,0.01,0.005")
    ap.add_argument("--periods", type=float, default=5.0)
    ap.add_argument("--row", action="append", default=[])
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--name", default=NAME, help="the results' file name under benchmarks/results/")
    ap.add_argument(
        "--table", action="store_true", help="no runs: the stored results' table again (and their built width)"
    )
    a = ap.parse_args(argv)
    rows = [parse_row(r) for r in (a.row or ["default"])]
    path = os.path.join(RESULTS, a.name + ".json")
    old = json.load(open(path))["results"] if os.path.exists(path) else []
    results = {(r["label"], r["D"]): r for r in old}
    if a.table:
        for r in results.values():
            if "width_built" not in r:  # geometry only: the scene as the run built it
                over = {**START, **r["options"], "D": r["D"], "dt": r["dt"]}
                sc = load_scene("slosh", over)
                r["width_built"] = built_width(sc)
                w1 = omega1(float(sc.p.g), r["width_built"], float(sc.p.h) * float(sc.p.l) / r["width_built"])
                r.update(omega1_built=w1, omega_ratio_built=r["omega"] / w1)
        save(results, argv, a.name)
        return
    for label, opts in rows:
        for D in (float(d) for d in a.D.split(",")):
            t0 = time.perf_counter()
            r = free_oscillation({"D": D, "dt": 0.1 * D, **opts}, periods=a.periods, arch=a.arch)
            keep = {k: v for k, v in r.items() if k not in ("t", "centroid")}
            keep.update(label=label, options=opts, periods=a.periods, wall_seconds=time.perf_counter() - t0)
            results[(label, D)] = keep
            print(f"{label} D={D:g}: omega/omega1 = {r['omega_ratio']:.5f}, decay {r['decay_ratio']:+.2e}", flush=True)
            save(results, argv, a.name)  # after each run: a crash loses none of those before it


def amplitude_shift(r):
    """The fitted amplitude's own ω/ω₁ − 1 (second order, theory.standing_wave_frequency_ratio) in the
    scene's tank (its l and h unless the row's options set them)."""
    tank = {**load_scene_module("slosh").PARAMETERS, **r.get("options", {})}
    return standing_wave_frequency_ratio(r["amplitude"], float(tank["l"]), float(tank["h"])) - 1


def save(results, argv, name=NAME):
    out = sorted(results.values(), key=lambda r: (r["label"], -r["D"]))
    lines = [
        "| option set | D [m] | fluid | ω/ω₁ | error | order | width as built [m] | error against the tank as built "
        "| δ/ω₁ | fit residual | amplitude a [m] (a/D) | error less the amplitude's shift |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label in dict.fromkeys(r["label"] for r in out):
        mine = [r for r in out if r["label"] == label]
        errs = [abs(r["omega_ratio"] - 1) for r in mine]
        order = f"{observed_order([r['D'] for r in mine], errs):.2f}" if len(mine) >= 2 else ""
        for r in mine:
            built = r.get("omega_ratio_built")
            lines.append(
                f"| {label} | {r['D']:g} | {r['fluid']} | {r['omega_ratio']:.5f} | {100 * (r['omega_ratio'] - 1):+.2f} % "
                f"| {order if r is mine[-1] else ''} | {r.get('width_built', float('nan')):.5f} "
                f"| {'—' if built is None else f'{100 * (built - 1):+.2f} %'} "
                f"| {r['decay_ratio']:+.1e} | {r['rms_residual']:.3f} "
                f"| {r['amplitude']:.4f} ({r['amplitude'] / r['D']:.1f}) "
                f"| {100 * (r['omega_ratio'] - 1 - amplitude_shift(r)):+.2f} % |"
            )
    cmd = "python benchmarks/sloshing_frequency.py " + " ".join(argv if argv is not None else sys.argv[1:])
    write(name, cmd.strip(), out, "\n".join(lines))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
