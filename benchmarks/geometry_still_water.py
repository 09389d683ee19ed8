"""Still water in tanks of other shapes (issue 27, with issue 17's measures): a plain box tank, the
same tank with a box obstacle on its floor, a closed polygon tank with a sloped floor, and a box tank
with a baffle polygon, at rest for ``--end-time`` seconds (default 2) at D = 0.01 m, batched side by
side, in the default model and with pressure_split=False.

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
# the default model (the hydrostatic part exact) and the PPE carrying the whole pressure, where the
# walls' number density matters
MODELS = {"default": {}, "unsplit": {"pressure_split": False}}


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


def still(scenes, end_time, model):
    """The cases batched in one Simulation, at rest for ``end_time``; the pressure averaged over the
    last quarter of the run (the unsplit model's pressure oscillates from step to step)."""
    import taichi_mps as tm

    sim = tm.Simulation(scenes)
    cases = range(len(scenes))
    fluid = [sim.kinds(c) == tm.FLUID for c in cases]
    x0 = [sim.positions(c)[f] for c, f in zip(cases, fluid)]
    drift = np.zeros(len(scenes))
    pressures = [[] for _ in cases]
    blocks = int(round(end_time / sim.dt)) // 50
    for b in range(blocks):
        sim.step(50)
        for c in cases:
            x = sim.positions(c)[fluid[c]]
            drift[c] = max(drift[c], float(np.linalg.norm(x - x0[c], axis=1).max()) / sim.D)
            if b >= min(blocks - 1, int(0.75 * blocks)):
                pressures[c].append(sim.pressures(c)[fluid[c]])
    rows = []
    for c, scene in enumerate(scenes):
        top = x0[c][:, 1].max()  # P = 0 at the surface particles' centres (docs/hydrostatics.md)
        deep = x0[c][:, 1] < top - 2 * sim.D
        rho_g = sim.rho * float(scene.p.g)
        p = np.mean(pressures[c], axis=0)[deep]
        u = sim.velocities(c)[fluid[c]]
        rows.append(
            dict(
                case=scene.name,
                model=model,
                fluid=int(fluid[c].sum()),
                drift_D=float(drift[c]),
                rms_speed_mm_s=1e3 * float(np.sqrt((u**2).sum(1).mean())),
                pressure_error=float(np.abs(p - rho_g * (top - x0[c][deep, 1])).mean() / (rho_g * top)),
                lost=int((sim.kinds(c) == tm.LOST).sum()),
            )
        )
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--end-time", type=float, default=2.0)
    ap.add_argument("--D", type=float, default=0.01)
    args = ap.parse_args(argv)
    import _results

    rows = []
    for model, options in MODELS.items():
        scenes = cases(args.D)
        for s in scenes:
            s.p.update(options)
        rows += still(scenes, args.end_time, model)
        print(rows[-len(scenes) :], flush=True)
    lines = ["| case | model | fluid | drift [D] | RMS speed [mm/s] | pressure error [ρgH] | lost |"]
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['model']} | {r['fluid']:,} | {r['drift_D']:.3f} | {r['rms_speed_mm_s']:.3g} | "
            f"{r['pressure_error']:.4f} | {r['lost']} |"
        )
    note = (
        f"\nD = {args.D:g} m, dt = 1 ms, {args.end_time:g} s at rest (hex lattice). Pressure error: the mean over the "
        "fluid below the top two rows of |P - rho g (y_top - y)|, P averaged over the last quarter of the run, "
        "y_top the top particles' centres.\n"
    )
    command = f"python benchmarks/geometry_still_water.py --end-time {args.end_time:g} --D {args.D:g}"
    print(_results.write("geometry_still_water", command, rows, "\n".join(lines) + note))


if __name__ == "__main__":
    main()
