"""Where a batched sloshing step's time goes, and what the 10-minute sweep target leaves each phase.

    python benchmarks/step_phases.py                   # a 2-worker sweep's larger share: 9 cases, one core
    python benchmarks/step_phases.py --spin-up 1.5 --steps 200
    python benchmarks/step_phases.py --ratios 0.7,0.8,0.9 --set D=0.02 --spin-up 0.1
    python benchmarks/step_phases.py --scene dam_break --set D=0.005 --spin-up 0.1 --name step_phases_dam_7k

The cases (default: every other ratio of the study's 17, the share of the first of 2 sweep workers)
run batched in one Simulation with the pressure solves on one thread, as in a sweep worker
(``--parallel-solves``: on every thread). After ``--spin-up`` simulated seconds (the solve needs fewer
iterations from rest than later in a run), ``--steps`` steps are timed twice: as they run (no
synchronisation) and phase by phase, each phase wrapped and synchronised, through the real
``Simulation.step`` and the Runner's guard scan, in ``--blocks`` alternating blocks (the speed of a
shared VM drifts by tens of percent within minutes; the spread of the blocks is printed). Prints ms a step and ms a case and step per phase,
the CG iterations, and the sweep that these figures give: the larger worker's share of the 17 cases
(``--sweep-cases``) on each of ``--cores`` cores, 20 s each, against the budget of ``--target``
minutes. ``--scene NAME`` times one case of another bundled scene instead (``--set`` its parameters;
no sweep extrapolation), ``--name`` the results' file name.
"""

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from taichi_mps.studies.sweep.cases import DEFAULT_RATIOS, make_cases, parse_grid, parse_sets  # noqa: E402

# the collision and the PPE rows are one kernel launch (Simulation.collide_and_assemble): one phase
PHASES = ("forces", "explicit", "reorder", "grid", "collision+assembly", "solve", "correction", "guards")


def wrap_phases(sim, guards, sync):
    """Replace the phase methods of ``sim`` (and the guard scan) on the instance by ones that, while
    ``spent["on"]`` is true, synchronise after the call and add its seconds to ``spent[phase]``;
    returns that dict."""
    spent = dict.fromkeys(PHASES, 0.0)
    spent["on"] = False

    def timed(name, f):
        def call(*a, **k):
            if not spent["on"]:
                return f(*a, **k)
            t = time.perf_counter()
            r = f(*a, **k)
            sync()
            spent[name] += time.perf_counter() - t
            return r

        return call

    for name, owner, attr in (
        ("forces", sim, "set_forces"),
        ("explicit", sim, "explicit"),
        ("reorder", sim, "reorder"),
        ("grid", sim.grid, "build"),
        ("collision+assembly", sim, "collide_and_assemble"),
        ("solve", sim.solver, "solve"),
        ("correction", sim, "correct"),
        ("guards", guards, "check_step"),
    ):
        setattr(owner, attr, timed(name, getattr(owner, attr)))
    return spent


def measure(argv=None):
    """Parse ``argv``, run and print; returns the figures (dict) or 2 on bad input."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--ratios",
        default=",".join(f"{r:g}" for r in DEFAULT_RATIOS[0::2]),
        help="the cases' ω/ω₁ (default: every other one of the study's 17, 9 cases)",
    )
    ap.add_argument("--spin-up", type=float, default=1.0, help="simulated seconds before timing (default 1)")
    ap.add_argument("--steps", type=int, default=100, help="steps timed, each way (default 100)")
    ap.add_argument("--blocks", type=int, default=4, help="alternating blocks of each way (default 4)")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--precision", default=None)
    ap.add_argument(
        "--parallel-solves",
        action="store_true",
        help="solve the cases on every cpu thread (default: one, as a sweep worker)",
    )
    ap.add_argument("--scene", default="slosh", help="the bundled scene (default slosh: the sweep's cases)")
    ap.add_argument("--name", default="step_phases", help="results file name (default step_phases)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--sweep-cases", type=int, default=len(DEFAULT_RATIOS))
    ap.add_argument(
        "--cores",
        type=int,
        default=None,
        help="sweep workers of the extrapolation (default: this machine's cores; 1 on a GPU)",
    )
    ap.add_argument("--target", type=float, default=10.0, help="sweep target in minutes (default 10)")
    args = ap.parse_args(argv)
    if args.cores is None:
        args.cores = (os.cpu_count() or 1) if args.arch == "cpu" else 1
    if args.steps < 1 or args.blocks < 1 or args.spin_up < 0:
        print("error: --steps and --blocks must be >= 1, --spin-up >= 0", file=sys.stderr)
        return 2
    import taichi as ti

    from taichi_mps.core.scene import load_scene, load_scene_module
    from taichi_mps.core.simulation import Simulation
    from taichi_mps.output.guards import Guards

    sweep = args.scene == "slosh"
    try:
        module = load_scene_module(args.scene)
        grid = parse_grid([f"omega_ratio={args.ratios}"], module, "slosh") if sweep else {}
        sets = parse_sets(args.sets, module, args.scene, grid)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    scenes = [load_scene(args.scene, c.overrides) for c in make_cases(grid, sets)]  # the sweep's cases, in one batch
    sim = Simulation(scenes, arch=args.arch, precision=args.precision, parallel_solves=args.parallel_solves)
    guards = Guards(sim, warn=lambda line: None)
    nc = sim.n_cases
    sweep_steps = int(round(float(scenes[0].p.end_time) / sim.dt))
    print(
        f"step phases: {nc} cases batched on {sim.arch} ({sim.precision}), {sim.n} particles, "
        f"solves on {'every thread' if args.parallel_solves else 'one thread'}; spin-up {args.spin_up:g} s, "
        f"{args.steps} steps timed each way",
        flush=True,
    )
    t = time.perf_counter()
    for _ in range(int(round(args.spin_up / sim.dt)) + 1):  # + 1: every kernel compiled
        sim.step()
        guards.check_step()
    print(f"  spin-up to t = {sim.t:.3f} s: {time.perf_counter() - t:.1f} s", flush=True)

    spent = wrap_phases(sim, guards, ti.sync)
    iters, plain, wrapped = [], [], []
    per_block = max(1, args.steps // args.blocks)
    for _ in range(args.blocks):
        for on, times in ((False, plain), (True, wrapped)):
            spent["on"] = on
            ti.sync()
            t = time.perf_counter()
            for _ in range(per_block):
                sim.step()
                guards.check_step()
                iters.append(sim.last_iterations.mean())
            ti.sync()
            times.append((time.perf_counter() - t) / per_block * 1e3)
    step_ms = sum(plain) / len(plain)
    wrapped_ms = sum(wrapped) / len(wrapped)
    phase_ms = {k: spent[k] / (per_block * args.blocks) * 1e3 for k in PHASES}
    total = sum(phase_ms.values())
    print(f"  {'phase':18s} {'ms a step':>10s} {'ms a case-step':>15s} {'share':>7s}")
    for k in PHASES:
        print(f"  {k:18s} {phase_ms[k]:10.2f} {phase_ms[k] / nc:15.3f} {phase_ms[k] / total:7.1%}")
    print(
        f"  {'sum':18s} {total:10.2f} {total / nc:15.3f}   (the wrapped step: {wrapped_ms:.2f} ms; "
        f"unwrapped, as it runs: {step_ms:.2f} ms, {step_ms / nc:.3f} a case-step; its blocks "
        f"{min(plain):.2f}-{max(plain):.2f} ms)"
    )
    print(f"  CG iterations a step: {sum(iters) / len(iters):.1f} (mean of the cases)")
    share = math.ceil(args.sweep_cases / max(args.cores, 1))
    sweep_min = step_ms / nc * share * sweep_steps / 6e4
    budget = args.target * 6e4 / (share * sweep_steps)
    print(f"  {sim.n / step_ms * 1e3:,.0f} particle-steps/s as it runs ({sim.n} particles)")
    if sweep:
        print(
            f"  sweep of {args.sweep_cases} cases x {sweep_steps} steps on {args.cores} core(s), {share} cases on "
            f"the busiest: ~{sweep_min:.1f} min of time loop at this step; the {args.target:g}-min target leaves "
            f"{budget:.3f} ms a case-step, the solve alone takes {phase_ms['solve'] / nc:.3f}"
        )
    return dict(
        scene=args.scene,
        name=args.name,
        particles=sim.n,
        particle_steps_per_second=sim.n / step_ms * 1e3,
        phase_ms=phase_ms,
        wrapped_ms=wrapped_ms,
        step_ms=step_ms,
        cases=nc,
        budget_ms=budget,
        iterations=sum(iters) / len(iters),
    )


def main(argv=None, save=True):
    figures = measure(argv)
    if not isinstance(figures, dict):
        return 2
    if save:
        import _results

        nc = figures["cases"]
        table = ["| phase | ms a step | ms a case-step |", "|---|---|---|"]
        table += [f"| {k} | {v:.2f} | {v / nc:.3f} |" for k, v in figures["phase_ms"].items()]
        table += [
            f"| the step as it runs | {figures['step_ms']:.2f} | {figures['step_ms'] / nc:.3f} |",
            "",
            f"{figures['particles']} particles ({figures['scene']}), "
            f"{figures['particle_steps_per_second']:,.0f} particle-steps/s as it runs; "
            f"CG iterations a step {figures['iterations']:.1f}"
            + (
                f"; the 10-minute sweep leaves {figures['budget_ms']:.3f} ms a case-step."
                if figures["scene"] == "slosh"
                else "."
            ),
        ]
        command = "python benchmarks/step_phases.py " + " ".join(argv if argv is not None else sys.argv[1:])
        for path in _results.write(figures["name"], command.strip(), figures, "\n".join(table)):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
