"""Still water in tanks of other shapes (issue 27, with issue 17's measures): a plain box tank, the
same tank with a box obstacle on its floor, a closed polygon tank with a sloped floor, and a box tank
with a baffle polygon, at rest for ``--end-time`` seconds (default 2) at D = 0.01 m, side by side.

    python benchmarks/geometry_still_water.py [--end-time T] [--D D]

Per case: the largest displacement of any fluid particle [D], the RMS speed at the end [mm/s], the mean
|P − ρg(y_top − y)| over the fluid below the surface layer [ρgH] (y_top: the top particles' centres,
where P = 0), and the particles lost. Writes
benchmarks/results/geometry_still_water.{json,md}.
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

W, H, DEPTH = 0.6, 0.5, 0.24  # tank width, wall height, water depth [m]


def cases(D):
    import taichi_mps as tm

    def scene(name):
        p = tm.resolve_parameters({"D": D, "dt": 1e-3, "nu": 1e-6, "end_time": 1.0}, {})
        return tm.Scene(name, p)

    box = scene("box tank")
    box.add_tank((0, 0), (W, H))
    box.add_fluid_box((0, 0), (W, DEPTH))
    obstacle = scene("box tank + obstacle 0.12 x 0.1 m")
    obstacle.add_tank((0, 0), (W, H))
    obstacle.add_solid_box((0.24, 0.0), (0.36, 0.1))
    obstacle.add_fluid_box((0, 0), (W, DEPTH))
    slope = scene("polygon tank, floor sloped 1:2")
    slope.add_wall_polygon([(0, 0.12), (0.24, 0), (W, 0), (W, H), (0, H)])
    slope.add_fluid_box((0, 0), (W, DEPTH))
    baffle = scene("box tank + baffle polygon 0.04 x 0.15 m")
    baffle.add_tank((0, 0), (W, H))
    baffle.add_wall_polygon([(0.28, 0), (0.28, 0.15), (0.32, 0.15), (0.32, 0)])
    baffle.add_fluid_box((0, 0), (W, DEPTH))
    return [s.validate() for s in (box, obstacle, slope, baffle)]


def still(scene, end_time):
    import taichi_mps as tm

    sim = tm.Simulation(scene)
    fluid = sim.kinds() == tm.FLUID
    x0 = sim.positions()[fluid]
    top = x0[:, 1].max()  # P = 0 at the surface particles' centres (docs/hydrostatics.md)
    drift = 0.0
    steps = int(round(end_time / sim.dt))
    for _ in range(steps // 50):
        sim.step(50)
        drift = max(drift, float(np.linalg.norm(sim.positions()[fluid] - x0, axis=1).max()) / sim.D)
    x, u, p = sim.positions(), sim.velocities(), sim.pressures()
    rho, g = sim.rho, float(scene.p.g)
    below = fluid & (x[:, 1] < top - 2 * sim.D)
    err = float(np.abs(p[below] - rho * g * (top - x[below, 1])).mean() / (rho * g * top))
    return dict(
        case=scene.name,
        fluid=int(fluid.sum()),
        particles=len(fluid),
        drift_D=drift,
        rms_speed_mm_s=1e3 * float(np.sqrt((u[fluid] ** 2).sum(1).mean())),
        pressure_error=err,
        lost=int((sim.kinds() == tm.LOST).sum()),
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--end-time", type=float, default=2.0)
    ap.add_argument("--D", type=float, default=0.01)
    args = ap.parse_args(argv)
    import _results

    rows = []
    for scene in cases(args.D):
        rows.append(still(scene, args.end_time))
        print(rows[-1], flush=True)
    lines = [
        "| case | fluid | drift [D] | RMS speed [mm/s] | mean pressure error [ρgH] | lost |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['fluid']:,} | {r['drift_D']:.3f} | {r['rms_speed_mm_s']:.3f} | "
            f"{r['pressure_error']:.4f} | {r['lost']} |"
        )
    note = f"\nD = {args.D:g} m, dt = 1 ms, {args.end_time:g} s at rest, default model (hex lattice).\n"
    command = f"python benchmarks/geometry_still_water.py --end-time {args.end_time:g} --D {args.D:g}"
    print(_results.write("geometry_still_water", command, rows, "\n".join(lines) + note))


if __name__ == "__main__":
    main()
