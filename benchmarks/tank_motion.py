"""The two implementations of a moving tank measured side by side (issue 27): ``tank_motion=frame`` (the
water in the tank's frame, the inertial, Euler, Coriolis and centrifugal terms added;
core/model/tank_frame.py) and ``tank_motion=walls`` (the walls and dummies moved, the water in the
inertial frame; core/model/moving_walls.py).

    python benchmarks/tank_motion.py [--D 0.02,0.01] [--end-time 8] [--spin-time 4]

1. Against linear theory, the slosh scene (0.6 m tank, h = 0.36 m) at ω = 0.8 ω₁: a roll θ₀ = 1° about
   the floor's centre (theory.roll_wall_elevation_amplitude) and a sway X₀ = 3 mm
   (theory.wall_elevation_amplitude), the wall elevation's response at the forcing frequency with the
   free mode of the start from rest fitted beside it (output/sloshing.forced_response).
2. The frame terms against a rigid-body rotation: a closed square tank 0.4 m wide turning at Ω = π rad/s
   about its centre, no gravity, water filling it outside a circle of radius 0.12 m; at rest in the
   tank (in the inertial frame a solid-body rotation) the pressure is P = ½ρΩ²(r² − r_s²). Over
   ``--spin-time`` seconds: the water's RMS speed relative to the tank [ΩR, R the half-diagonal], its
   largest displacement in the tank [D], the RMS error of the mean P over the second half (each
   particle away from the free surface) against the paraboloid (its r_s fitted) [½ρΩ²R²].
3. The cost of a step: the slosh roll case at the finest D, 300 steps of each, alternated three times.

Writes benchmarks/results/tank_motion.{json,md}.
"""

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
ROOT = os.path.dirname(HERE)
SLOSH = os.path.join(ROOT, "scenes", "slosh.py")
IMPLEMENTATIONS = ("frame", "walls")
RATIO, THETA0, X0 = 0.8, 1.0, 0.003
SPIN_L, SPIN_RI, SPIN_RATE = 0.4, 0.12, math.pi


def slosh_cases(D, tank_motion, end_time):
    """The roll and the sway case, batched."""
    import taichi_mps as tm

    ov = {"D": str(D), "dt": str(0.1 * D), "omega_ratio": str(RATIO), "end_time": str(end_time),
          "tank_motion": tank_motion}  # fmt: skip
    roll = tm.load_scene(SLOSH, {**ov, "motion": "roll", "theta0": str(THETA0), "pivot_y": "0"})
    sway = tm.load_scene(SLOSH, {**ov, "motion": "sway", "X0": str(X0)})
    return roll, sway


def against_theory(D, tank_motion, end_time):
    import taichi_mps as tm
    from taichi_mps.output.sloshing import forced_response
    from taichi_mps.theory import roll_wall_elevation_amplitude, wall_elevation_amplitude

    roll, sway = slosh_cases(D, tank_motion, end_time)
    sim = tm.Simulation([roll, sway], arch="cpu", precision="f64")
    w, w1, l, h, g = roll.info["omega"], roll.info["omega1"], roll.info["tank_width"], roll.p.h, float(roll.p.g)
    every = max(1, round(0.02 / sim.dt))
    ts, eta = [], []
    t0 = time.perf_counter()
    while sim.t < end_time - 1e-9:
        sim.step(every)
        x, k = sim.positions(), sim.kinds()
        row = []
        for c in range(2):
            f = x[(sim.case0 == c) & (k == tm.FLUID)]
            row.append(0.5 * (f[f[:, 0] > l - 2 * D, 1].max() - f[f[:, 0] < 2 * D, 1].max()))
        ts.append(sim.t)
        eta.append(row)
    seconds = time.perf_counter() - t0
    ts, eta = np.array(ts), np.array(eta)
    theory = {
        "roll": abs(roll_wall_elevation_amplitude(w, math.radians(THETA0), g, l, h, -h)),
        "sway": abs(wall_elevation_amplitude(w, X0, g, l, h)),
    }
    rows = []
    for c, motion in enumerate(("roll", "sway")):
        fit = forced_response(ts, eta[:, c], w, w1)
        rows.append(dict(motion=motion, tank_motion=tank_motion, D=D, end_time=end_time, theory=theory[motion],
                         amplitude=fit["amplitude"], ratio=fit["amplitude"] / theory[motion],
                         free_amplitude=fit["free_amplitude"], lost=int(sim.lost().sum()), seconds=seconds))  # fmt: skip
    return rows


def spin_scene(D, tank_motion, end_time, options=None):
    import taichi_mps as tm
    from taichi_mps.core.forcing import Spin

    p = tm.resolve_parameters({"D": D, "dt": 0.1 * D, "nu": 1e-6, "end_time": end_time, "g": 0.0},
                              {"tank_motion": tank_motion, **(options or {})})  # fmt: skip
    s = tm.Scene("spin", p)
    a = 0.5 * SPIN_L
    s.add_wall_polygon([(-a, -a), (a, -a), (a, a), (-a, a)])  # counter-clockwise: the water inside
    s.add_fluid_region(lambda x: np.hypot(x[:, 0], x[:, 1]) > SPIN_RI, (-a, -a), (a, a))
    s.body_force = Spin(SPIN_RATE, (0.0, 0.0))
    return s.validate()


def rigid_rotation(D, tank_motion, end_time, options=None):
    import taichi_mps as tm

    scene = spin_scene(D, tank_motion, end_time, options)
    sim = tm.Simulation(scene, arch="cpu", precision="f64")
    k = sim.kinds()
    fluid = k == tm.FLUID
    x0 = sim.positions()[fluid]
    R = math.sqrt(2) * 0.5 * SPIN_L
    drift, speed, pres, surface, n_mean = 0.0, [], 0.0, 0, 0
    t0 = time.perf_counter()
    while sim.t < end_time - 1e-9:
        sim.step(max(1, round(0.05 / sim.dt)))
        x, u = sim.positions()[fluid], sim.velocities()[fluid]
        drift = max(drift, float(np.linalg.norm(x - x0, axis=1).max()))
        speed.append(float(np.sqrt((u**2).sum(1).mean())))
        if sim.t > 0.5 * end_time:  # the mean over the second half: the start's surface waves averaged out
            pres, surface = pres + sim.pressures()[fluid], surface + sim.free_surface()[fluid]
            n_mean += 1
    seconds = time.perf_counter() - t0
    inner = surface == 0  # never on the free surface
    pres = pres / n_mean
    half = 0.5 * float(scene.p.rho) * SPIN_RATE**2
    r2 = (x0**2).sum(1)[inner]
    c = float(np.mean(pres[inner] - half * r2))  # P = ½ρΩ²(r² − r_s²): r_s² = −c / (½ρΩ²)
    err = float(np.sqrt(np.mean((pres[inner] - half * r2 - c) ** 2)))
    return dict(tank_motion=tank_motion, D=D, end_time=end_time, particles=sim.n,
                rms_speed_over_omega_R=float(np.mean(speed[len(speed) // 2 :])) / (SPIN_RATE * R),
                drift_over_D=drift / D, surface_radius=math.sqrt(max(-c / half, 0.0)),
                pressure_rms_error_over_scale=err / (half * R * R), lost=int(sim.lost().sum()), seconds=seconds)  # fmt: skip


def step_cost(D, repeats=3, steps=300):
    import taichi_mps as tm

    sims = {}
    for tank_motion in IMPLEMENTATIONS:
        roll, _ = slosh_cases(D, tank_motion, 60.0)
        # one Taichi runtime for both (a second init would free the first's fields)
        sims[tank_motion] = tm.Simulation(roll, arch="cpu", precision="f64", init=not sims)
        sims[tank_motion].step(20)  # compiled, warm
    cost = {name: [] for name in IMPLEMENTATIONS}
    for _ in range(repeats):
        for name, sim in sims.items():
            t0 = time.perf_counter()
            sim.step(steps)
            cost[name].append((time.perf_counter() - t0) / steps)
    return {name: dict(ms_per_step=1e3 * min(v), all_ms=[1e3 * q for q in v], particles=sims[name].n)
            for name, v in cost.items()}  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--D", default="0.02,0.01")
    ap.add_argument("--end-time", type=float, default=8.0)
    ap.add_argument("--spin-time", type=float, default=4.0)
    args = ap.parse_args(argv)
    import _results

    Ds = [float(q) for q in args.D.split(",")]
    theory, spin = [], []
    for D in Ds:
        for name in IMPLEMENTATIONS:
            theory += against_theory(D, name, args.end_time)
            print(theory[-2], theory[-1], flush=True)
            spin.append(rigid_rotation(D, name, args.spin_time))
            print(spin[-1], flush=True)
    cost = step_cost(min(Ds))
    print(cost, flush=True)
    lines = [
        f"Linear theory, ω = {RATIO} ω₁, {args.end_time:g} s: the forced amplitude (fit) / theory",
        "",
        "| motion | D [m] | theory [mm] | frame | walls |",
        "|---|---|---|---|---|",
    ]
    for motion in ("roll", "sway"):
        for D in Ds:
            r = {q["tank_motion"]: q for q in theory if q["motion"] == motion and q["D"] == D}
            lines.append(f"| {motion} | {D:g} | {1e3 * r['frame']['theory']:.2f} | {r['frame']['ratio']:.3f} | "
                         f"{r['walls']['ratio']:.3f} |")  # fmt: skip
    lines += [
        "",
        f"Rigid-body rotation, Ω = π rad/s, {args.spin_time:g} s, no gravity (speed relative to the tank "
        "[ΩR], drift [D], P error against ½ρΩ²(r² − r_s²) [½ρΩ²R²], r_s fitted [m])",
        "",
        "| implementation | D [m] | RMS speed | drift | P error | r_s | lost |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in spin:
        lines.append(f"| {r['tank_motion']} | {r['D']:g} | {r['rms_speed_over_omega_R']:.2e} | {r['drift_over_D']:.3f} | "
                     f"{r['pressure_rms_error_over_scale']:.4f} | {r['surface_radius']:.4f} | {r['lost']} |")  # fmt: skip
    lines += ["", f"Cost of a step, slosh roll at D = {min(Ds):g} m (f64, cpu; best of 3 × 300 steps, alternated)", ""]
    lines += ["| implementation | particles | ms/step |", "|---|---|---|"]
    for name, c in cost.items():
        lines.append(f"| {name} | {c['particles']} | {c['ms_per_step']:.2f} |")
    cmd = "python benchmarks/tank_motion.py " + " ".join(argv if argv is not None else sys.argv[1:])
    paths = _results.write("tank_motion", cmd.strip(), dict(theory=theory, rigid_rotation=spin, cost=cost),
                           "\n".join(lines))  # fmt: skip
    print("\n".join(lines))
    print("wrote", *paths)


if __name__ == "__main__":
    main()
