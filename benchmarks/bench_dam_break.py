"""Speed benchmark: the dam break at three resolutions (column 0.25 x 0.5 m in a 1.0 m tank).

    python benchmarks/bench_dam_break.py [--arch cpu] [--steps 300] [--D 0.01 0.005 0.0025]

For each D it runs ``--steps`` time steps (Δt = 0.1 D / (1 m/s), i.e. 1 ms at D = 0.01, Courant
number ≈ 0.3 at the surge front speed of ~3 m/s) from the start of the collapse, and prints the
particle count, particle-steps per second (time loop after the first, compiling step), mean/max
pressure-solver iterations and the compile time, and writes them to
``benchmarks/results/bench_dam_break.{json,md}`` (``--no-save`` to skip).

    python benchmarks/bench_dam_break.py --mps-basic [--passes 2] [--end-time 0.1] [--D ...]

runs the case of issue 28 (the column 0.25 x 0.5 m of the runs above) side by side with MPS-Basic (the lab's C++ code, github MPS-Basic/MPS-Basic,
built Release with OpenMP; docs/speed.md says how): the same particles (this package's scene, written
as MPS-Basic's .prof), from rest to ``--end-time`` at Δt = 0.04 D, each code with its own default model,
the two runs alternating, ``--passes`` times at each D. The executable is ``$MPS_BASIC`` (default
``/tmp/mps-basic/build/mps``); when it is absent the script says so and runs taichi_mps alone. Results:
``benchmarks/results/bench_mps_basic.{json,md}``.
"""

import argparse
import json
import os
import platform
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = "dam_break"  # the bundled scene


MPS_BASIC_DEFAULT = "/tmp/mps-basic/build/mps"
KIND_TO_MPS_BASIC = {0: 1, 1: 2, 2: 3}  # fluid, wall, dummy -> MPS-Basic's ParticleType


def run_one(D, steps, arch, precision, solver, tol, extra, dt_over_D=0.1):
    import taichi_mps as tm
    from taichi_mps.output.runner import Runner

    dt = dt_over_D * D
    scene = tm.load_scene(
        SCENE,
        {
            "D": D,
            "dt": dt,
            "end_time": steps * dt,
            "L": 0.25,
            "tank_height": 4.0,
            "solver": solver,
            "tol": tol,
            **extra,
        },
    )
    sim = tm.Simulation(scene, arch=arch, precision=precision)
    with tempfile.TemporaryDirectory() as d:
        s = Runner(sim, d, quiet=True, movie=None).run()[0]
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--precision", default=None)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--D", type=float, nargs="+", default=[0.01, 0.005, 0.0025])
    ap.add_argument("--solver", default="cg")
    ap.add_argument("--tol", type=float, default=1e-7)
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="any other scene parameter (repeatable), e.g. --set preconditioner=jacobi",
    )
    ap.add_argument("--mps-basic", action="store_true", help="side by side with MPS-Basic ($MPS_BASIC)")
    ap.add_argument("--name", default="bench_mps_basic", help="--mps-basic: the results' file name")
    ap.add_argument("--passes", type=int, default=2, help="--mps-basic: alternating passes at each D")
    ap.add_argument(
        "--end-time",
        type=float,
        nargs="+",
        default=[0.1],
        help="--mps-basic: simulated seconds from rest (one for every D, or one for each)",
    )
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--no-save", dest="save", action="store_false", help="do not write benchmarks/results/")
    a = ap.parse_args(argv)
    if a.mps_basic:
        return compare_mps_basic(a, argv)
    import subprocess

    rows = []
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; arch {a.arch}")
    print(
        f"{'D [m]':>8} {'particles':>10} {'steps':>6} {'p-steps/s':>12} {'iter mean':>10} {'iter max':>9} "
        f"{'loop s':>7} {'compile s':>9}"
    )
    for D in a.D:
        # one process per resolution: Taichi keeps one runtime per process
        cmd = [
            sys.executable,
            __file__,
            "--_one",
            str(D),
            str(a.steps),
            a.arch,
            str(a.precision),
            a.solver,
            str(a.tol),
            json.dumps(dict(s.split("=", 1) for s in a.sets)),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr[-2000:], file=sys.stderr)
            return 1
        s = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(s)
        print(
            f"{D:8.4f} {s['n_particles']:10d} {s['steps']:6d} {s['particle_steps_per_second']:12,.0f} "
            f"{s['solver_iterations_mean']:10.1f} {s['solver_iterations_max']:9d} {s['run_seconds']:7.2f} "
            f"{s['compile_seconds']:9.2f}"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    if a.save:
        sys.path.insert(0, HERE)
        import _results

        table = [
            "| D [m] | particles | steps | particle-steps/s | CG iterations mean / max | loop [s] |",
            "|---|---|---|---|---|---|",
        ]
        table += [
            f"| {r['D']:g} | {r['n_particles']:,} | {r['steps']} | {r['particle_steps_per_second']:,.0f} | "
            f"{r['solver_iterations_mean']:.1f} / {r['solver_iterations_max']} | {r['run_seconds']:.2f} |"
            for r in rows
        ]
        command = "python benchmarks/bench_dam_break.py " + " ".join(argv if argv is not None else sys.argv[1:])
        for path in _results.write("bench_dam_break", command.strip(), rows, "\n".join(table)):
            print(f"wrote {path}")
    return 0


def taichi_mps_once(D, steps, a, dt_over_D):
    """One taichi_mps run in a process of its own: its summary's figures (dict)."""
    import subprocess

    cmd = [sys.executable, __file__, "--_one", str(D), str(steps), a.arch, str(a.precision), a.solver, str(a.tol)]
    cmd += [json.dumps(dict(s.split("=", 1) for s in a.sets)), str(dt_over_D)]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def write_mps_basic_case(folder, D, dt, end_time):
    """The dam break's particles (this package's scene) as MPS-Basic's input.prof, and its settings.yml
    (MPS-Basic's own dambreak settings but D, Δt, the end and the domain); returns the settings' path."""

    import taichi_mps as tm

    scene = tm.load_scene(SCENE, {"D": D, "dt": dt, "L": 0.25, "tank_height": 4.0})
    pos, vel, kind = scene.particles.arrays()
    with open(os.path.join(folder, "input.prof"), "w") as f:
        f.write(f"0\n{len(pos)}\n")
        for (x, y), (u, v), k in zip(pos, vel, kind):
            f.write(f"{KIND_TO_MPS_BASIC[int(k)]} {float(x)!r} {float(y)!r} 0 {float(u)!r} {float(v)!r} 0\n")
    lo, hi = pos.min(axis=0) - 4 * D, pos.max(axis=0) + 4 * D
    hi[1] += hi[1] - lo[1]  # room above the open tank, as taichi_mps's domain
    settings = f"""dim: 2
particleDistance: {D!r}
dt: {dt!r}
endTime: {end_time!r}
outputPeriod: 1.0e+9
cflCondition: 0.3
numPhysicalCores: {os.cpu_count()}
domainMin: [{float(lo[0])!r}, {float(lo[1])!r}, 0.0]
domainMax: [{float(hi[0])!r}, {float(hi[1])!r}, 0.0]
defaultDensity: 1000.0
kinematicViscosity: 1.0e-06
xyz-input: true
gravity: [0.0, -9.81, 0.0]
surfaceDetection-numberDensity-threshold: 0.97
surfaceDetection-particleDistribution: true
surfaceDetection-particleDistribution-threshold: 1.0
pressureCalculationMethod: Implicit
compressibility: 0.45e-09
relaxationCoefficientForPressure: 0.2
soundSpeed: 17.1
collisionDistanceRatio: 0.5
coefficientOfRestitution: 0.2
radiusRatioForNumberDensity: 3.1
radiusRatioForGradient: 2.1
radiusRatioForLaplacian: 3.1
particlesPath: ./input.prof
outputVtkInBinary: true
"""
    path = os.path.join(folder, "settings.yml")
    with open(path, "w") as f:
        f.write(settings)
    return path, len(pos), int((kind == 0).sum())


def mps_basic_once(exe, settings, steps, n):
    """One MPS-Basic run: the wall time of its process (start-up included: it reads a few thousand
    lines) and the particle-steps/s that gives."""
    import subprocess
    import time

    with tempfile.TemporaryDirectory() as out_dir:
        t = time.perf_counter()
        out = subprocess.run([exe, "-s", settings, "-o", out_dir], capture_output=True, text=True)
        wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(f"MPS-Basic failed: {out.stdout[-500:]} {out.stderr[-500:]}")
    return {"run_seconds": wall, "particle_steps_per_second": n * steps / wall}


def compare_mps_basic(a, argv):
    exe = os.environ.get("MPS_BASIC", MPS_BASIC_DEFAULT)
    have = os.access(exe, os.X_OK)
    load = os.getloadavg()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
        f"{load[0]:.1f} at the start; taichi_mps on {a.arch}"
        + (f"; MPS-Basic: {exe} (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'all cores')})" if have else "")
    )
    if not have:
        print(f"MPS-Basic not found at {exe} (set MPS_BASIC to its executable): taichi_mps alone")
    rows = []
    print(
        f"{'D [m]':>8} {'particles':>10} {'steps':>6} {'pass':>4} {'taichi_mps p-steps/s':>21} {'MPS-Basic':>12} {'ratio':>6}"
    )
    if len(a.end_time) not in (1, len(a.D)):
        print("error: give one --end-time or one for each --D", file=sys.stderr)
        return 2
    for D, end_time in zip(a.D, a.end_time * len(a.D) if len(a.end_time) == 1 else a.end_time):
        dt = 0.04 * D
        steps = int(round(end_time / dt))
        with tempfile.TemporaryDirectory() as case_dir:
            settings, n, n_fluid = write_mps_basic_case(case_dir, D, dt, steps * dt)
            for k in range(a.passes):
                ours = taichi_mps_once(D, steps, a, 0.04)
                theirs = mps_basic_once(exe, settings, steps, n) if have else None
                ratio = theirs and ours["particle_steps_per_second"] / theirs["particle_steps_per_second"]
                rows.append(
                    {
                        "D": D,
                        "pass": k + 1,
                        "particles": ours["n_particles"],
                        "particles_mps_basic": n,
                        "steps": steps,
                        "taichi_mps": ours,
                        "mps_basic": theirs,
                        "ratio": ratio,
                    }
                )
                print(
                    f"{D:8.4f} {ours['n_particles']:10d} {steps:6d} {k + 1:4d} "
                    f"{ours['particle_steps_per_second']:21,.0f} "
                    + (f"{theirs['particle_steps_per_second']:12,.0f} {ratio:6.2f}" if have else "   (absent)"),
                    flush=True,
                )
    load_end = os.getloadavg()
    print(f"load average at the end {load_end[0]:.1f}")
    if a.save:
        sys.path.insert(0, HERE)
        import _results

        table = [
            "| D [m] | particles | steps | pass | taichi_mps particle-steps/s | CG iterations mean | "
            "MPS-Basic particle-steps/s | taichi_mps / MPS-Basic |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            mb = r["mps_basic"]
            table.append(
                f"| {r['D']:g} | {r['particles']:,} | {r['steps']} | {r['pass']} | "
                f"{r['taichi_mps']['particle_steps_per_second']:,.0f} | "
                f"{r['taichi_mps']['solver_iterations_mean']:.1f} | "
                + (f"{mb['particle_steps_per_second']:,.0f} | {r['ratio']:.2f} |" if mb else "absent | |")
            )
        table += [
            "",
            f"Load average {load[0]:.1f} at the start, {load_end[0]:.1f} at the end; taichi_mps on one core "
            f"(serial loops), MPS-Basic with OpenMP on "
            f"{os.environ.get('OMP_NUM_THREADS', str(os.cpu_count()))} thread(s), its time the wall time of "
            "its process (start-up included), taichi_mps's its time loop (compile apart).",
        ]
        command = "python benchmarks/bench_dam_break.py " + " ".join(argv if argv is not None else sys.argv[1:])
        data = {"mps_basic": exe if have else None, "load_average": [load[0], load_end[0]], "rows": rows}
        for path in _results.write(a.name, command.strip(), data, "\n".join(table)):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--_one":
        D, steps, arch, prec, solver, tol, extra = sys.argv[2:9]
        dt_over_D = float(sys.argv[9]) if len(sys.argv) > 9 else 0.1
        s = run_one(
            float(D),
            int(steps),
            arch,
            None if prec == "None" else prec,
            solver,
            float(tol),
            json.loads(extra),
            dt_over_D,
        )
        keep = (
            "n_particles",
            "n_fluid",
            "steps",
            "particle_steps_per_second",
            "solver_iterations_mean",
            "solver_iterations_max",
            "run_seconds",
            "compile_seconds",
            "arch",
            "precision",
            "max_courant",
        )
        print(json.dumps({k: s[k] for k in keep} | {"D": float(D)}))
    else:
        raise SystemExit(main())
