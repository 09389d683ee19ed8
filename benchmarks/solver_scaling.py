"""How the pressure solve's cost grows with the particle count: MIC(0)-, Jacobi- and multigrid-preconditioned
CG on the dam break from 2k particles up, in 2D and 3D, back to back at every size.

    python benchmarks/solver_scaling.py [--dim 2 3] [--arch cpu] [--pre mic jacobi mg]
                                        [--D2 0.01 0.005 ...] [--D3 0.02 0.01 ...] [--steps 10]

2D: the 0.25 m column (H = 2L, tank 4L; 2,208 particles at D = 0.01, 23,709 at 0.0025, about 530,000 at
0.0005); 3D: the 0.146 m column 0.1 m deep (scenes/dam_break_3d.py). Δt = 0.1 D, from the start of the
collapse. At every size each preconditioner runs in its own process (one Taichi runtime each), one after
the other: one step to compile, then ``--steps`` steps timed with the solve synchronised on its own, so
that the solve's share of the step is measured. Prints and writes
``benchmarks/results/solver_scaling.{json,md}`` (``--no-save`` to skip): particles, particle-steps/s,
the solve's share, mean / max CG iterations a step and their ratio to the smallest size's (flat in N:
about 1). ``--max-seconds``: a preconditioner whose run at a size took longer is not run at larger sizes
(its row says so).
"""

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
D2 = [0.01, 0.005, 0.0025, 0.00125, 0.000625, 0.0005, 0.00035]
D3 = [0.02, 0.01, 0.0067, 0.005, 0.004]


def run_one(dim, D, steps, arch, precision, pre, tol):
    """One run in this process: the dam break at ``D``, 1 + ``steps`` steps; returns a dict of figures."""
    import numpy as np
    import taichi as ti

    import taichi_mps as tm

    dt = 0.1 * D
    common = {"D": D, "dt": dt, "end_time": (steps + 1) * dt, "preconditioner": pre, "tol": tol}
    if dim == 2:
        scene = tm.load_scene("dam_break", dict(common, L=0.25, tank_height=4.0))
    else:
        scene = tm.load_scene("dam_break_3d", dict(common, depth=0.1))
    t0 = time.perf_counter()
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    solve = sim.solver.solve
    spent = {"solve": 0.0}

    def timed_solve(*a):
        ti.sync()
        s0 = time.perf_counter()
        out = solve(*a)
        ti.sync()
        spent["solve"] += time.perf_counter() - s0
        return out

    sim.solver.solve = timed_solve
    sim.step()  # compiles every kernel
    ti.sync()
    setup_s = time.perf_counter() - t0
    spent["solve"] = 0.0
    its = []
    s0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
        its.append(int(np.max(sim.last_iterations)))
    ti.sync()
    loop = time.perf_counter() - s0
    finite = not sim.check()
    return dict(
        dim=dim,
        D=D,
        preconditioner=pre,
        arch=sim.arch,
        precision=sim.precision,
        n_particles=int(sim.n),
        steps=steps,
        loop_seconds=round(loop, 4),
        setup_seconds=round(setup_s, 2),
        particle_steps_per_second=sim.n * steps / loop,
        solve_share=spent["solve"] / loop,
        iterations_mean=float(np.mean(its)),
        iterations_max=int(np.max(its)),
        finite=bool(finite),
        levels=sim.solver.levels_sizes() if pre == "mg" else None,
    )


def run(dim, D, steps, arch, precision, pre, tol):
    cmd = [sys.executable, __file__, "--_one", json.dumps([dim, D, steps, arch, precision, pre, tol])]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--_one"]:
        print(json.dumps(run_one(*json.loads(argv[1]))))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dim", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--precision", default=None)
    ap.add_argument("--pre", nargs="+", default=["mic", "jacobi", "mg"])
    ap.add_argument("--D2", type=float, nargs="+", default=D2, help="2D spacings [m]")
    ap.add_argument("--D3", type=float, nargs="+", default=D3, help="3D spacings [m]")
    ap.add_argument("--steps", type=int, default=10, help="timed steps a run (after one compiling step)")
    ap.add_argument("--tol", type=float, default=1e-7)
    ap.add_argument("--max-seconds", type=float, default=300.0, help="drop a preconditioner after a run this long")
    ap.add_argument("--name", default="solver_scaling", help="results file name (benchmarks/results/NAME.*)")
    ap.add_argument("--no-save", dest="save", action="store_false")
    a = ap.parse_args(argv)
    sys.path.insert(0, HERE)
    import _results

    from taichi_mps.output.provenance import machine_line

    print(f"{machine_line()}; arch {a.arch}", flush=True)
    head = f"{'dim':>3} {'D [m]':>8} {'particles':>10} {'pre':>7} {'p-steps/s':>12} {'solve':>6} {'its':>7} {'max':>5} {'x small':>7}"
    print(head, flush=True)
    rows = []
    for dim in a.dim:
        first, dropped = {}, set()
        for D in a.D2 if dim == 2 else a.D3:
            for pre in a.pre:
                if pre in dropped:
                    rows.append(
                        dict(dim=dim, D=D, preconditioner=pre, skipped=f"over {a.max_seconds:g} s at a smaller D")
                    )
                    continue
                t0 = time.perf_counter()
                try:
                    s = run(dim, D, a.steps, a.arch, a.precision, pre, a.tol)
                except RuntimeError as e:
                    rows.append(dict(dim=dim, D=D, preconditioner=pre, skipped=f"failed: {str(e).splitlines()[-1]}"))
                    print(f"{dim:3d} {D:8.5f} {pre:>7} failed", flush=True)
                    continue
                if time.perf_counter() - t0 > a.max_seconds:
                    dropped.add(pre)
                first.setdefault(pre, s["iterations_mean"])
                s["iterations_vs_smallest"] = s["iterations_mean"] / max(first[pre], 1e-30)
                rows.append(s)
                print(
                    f"{dim:3d} {D:8.5f} {s['n_particles']:10,d} {pre:>7} {s['particle_steps_per_second']:12,.0f} "
                    f"{100 * s['solve_share']:5.0f}% {s['iterations_mean']:7.1f} {s['iterations_max']:5d} "
                    f"{s['iterations_vs_smallest']:7.2f}",
                    flush=True,
                )
    if a.save:
        table = [
            "| dim | D [m] | particles | preconditioner | particle-steps/s | solve share | CG iterations mean / max "
            "| × smallest | loop [s] |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if "skipped" in r:
                table.append(f"| {r['dim']} | {r['D']:g} | | {r['preconditioner']} | {r['skipped']} | | | | |")
                continue
            table.append(
                f"| {r['dim']} | {r['D']:g} | {r['n_particles']:,} | {r['preconditioner']} | "
                f"{r['particle_steps_per_second']:,.0f} | {100 * r['solve_share']:.0f} % | "
                f"{r['iterations_mean']:.1f} / {r['iterations_max']} | {r['iterations_vs_smallest']:.2f} | "
                f"{r['loop_seconds']:.2f} |"
            )
        command = "python benchmarks/solver_scaling.py " + " ".join(argv)
        for path in _results.write(a.name, command.strip(), rows, "\n".join(table)):
            print(f"wrote {path}")
        plot(rows, os.path.join(HERE, "results", f"{a.name}.png"))
    return 0


def plot(rows, path):
    """Particle-steps/s and CG iterations against the particle count, one line a preconditioner and dim."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    done = [r for r in rows if "skipped" not in r]
    for dim in sorted({r["dim"] for r in done}):
        for pre in dict.fromkeys(r["preconditioner"] for r in done):
            pts = sorted((r["n_particles"], r) for r in done if r["dim"] == dim and r["preconditioner"] == pre)
            if not pts:
                continue
            n = [p for p, _ in pts]
            style = "-o" if dim == 2 else "--s"
            ax1.plot(n, [r["particle_steps_per_second"] for _, r in pts], style, label=f"{pre}, {dim}D")
            ax2.plot(n, [r["iterations_mean"] for _, r in pts], style, label=f"{pre}, {dim}D")
    for ax, label in ((ax1, "particle-steps/s"), (ax2, "CG iterations a step")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=8)
    fig.suptitle("Dam break from rest: the pressure solve by preconditioner", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())
