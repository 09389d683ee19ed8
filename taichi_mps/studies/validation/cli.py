"""``python -m taichi_mps.validate``: the command line of the validation (see the package docstring)."""

import argparse
import os
import sys
import time

from ...output.provenance import code_version, machine_line
from .items import (
    ITEMS,
    item_convergence,
    item_experiments,
    item_front,
    item_front3d,
    item_hydrostatic,
    item_impulsive,
    item_sloshing,
    item_snapshots,
)
from .report import Report
from .runs import SETTINGS


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="python -m taichi_mps.validate",
        description="Validation figures and tables (dam break, convergence, hydrostatics, sloshing, experiments, the first instant).",
    )
    ap.add_argument("--out-dir", default=os.path.join("out", "validation"), help="output folder")
    ap.add_argument("--quick", action="store_true", help="coarse resolutions (tests, development)")
    ap.add_argument("--only", default=",".join(ITEMS), help=f"comma-separated subset of {','.join(ITEMS)}")
    ap.add_argument("--arch", default="cpu", help="cpu | cuda | vulkan | gpu")
    ap.add_argument("--precision", default=None, help="f32 | f64 (default f64 on cpu)")
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a resolution setting, e.g. --set front_D=0.01 (keys: " + ", ".join(SETTINGS["full"]) + ")",
    )
    ap.add_argument(
        "--sweep-dir",
        default=None,
        help="use the results of an earlier `python -m taichi_mps.sweep --out-dir DIR` instead of running the sweep",
    )
    args = ap.parse_args(argv)
    items = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in items if s not in ITEMS]
    if bad:
        print(f"error: --only {','.join(bad)}: use some of {','.join(ITEMS)}", file=sys.stderr)
        return 2
    cfg = dict(SETTINGS["quick" if args.quick else "full"])
    for item in args.sets:
        k, _, v = item.partition("=")
        if k not in cfg:
            print(f"error: --set {item}: keys are {', '.join(cfg)}", file=sys.stderr)
            return 2
        cfg[k] = float(v)
    os.makedirs(args.out_dir, exist_ok=True)
    rep = Report(args.out_dir, order=ITEMS)
    t_all = time.perf_counter()

    def log(msg):
        print(f"[validate {time.perf_counter() - t_all:6.1f} s] {msg}", flush=True)

    funcs = dict(
        front=item_front,
        front3d=item_front3d,
        snapshots=item_snapshots,
        convergence=item_convergence,
        hydrostatic=item_hydrostatic,
        experiments=item_experiments,
        impulsive=item_impulsive,
    )
    command = "python -m taichi_mps.validate " + " ".join(argv if argv is not None else sys.argv[1:])
    for item in items:
        t0 = time.perf_counter()
        rep.item = item
        if item == "sloshing":
            item_sloshing(rep, cfg, args.arch, args.precision, log, args.quick, args.sweep_dir)
        else:
            funcs[item](rep, cfg, args.arch, args.precision, log)
        rep.timings[item] = time.perf_counter() - t0
        total = time.perf_counter() - t_all
        header = (
            ("**--quick: coarse, not validation numbers.** " if args.quick else "")
            + f"`{command.strip()}` on {machine_line()}, arch {args.arch}, code {code_version()}; "
            + ", ".join(f"{k} {v:.0f} s" for k, v in rep.timings.items())
            + f" ({total:.0f} s in all)."
        )
        rep.write(header)
    log(f"wrote {args.out_dir}/validation.md, validation.csv and the figures")
    return 0
