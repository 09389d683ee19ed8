"""Command line: ``python -m taichi_mps SCENE [options]`` (a scene .py file or a bundled scene's name;
``--list`` lists the bundled ones).

Bad input (missing or broken scene file, unknown or ill-typed parameter, unavailable backend,
unwritable output folder, ``--preview`` without a display, a time step above the viscous stability
limit …) gives one line on stderr and exit code 2, before any output is written (a folder created
for the check is removed again).

Exit codes: 0 the run completed (or was quit from the preview window), 1 a guard stopped it
(the message names step, time and likely cause; outputs so far are valid), 2 bad input,
130 interrupted with Ctrl-C (outputs so far are valid).
"""

import argparse
import os
import sys

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def parser():
    ap = argparse.ArgumentParser(
        prog="python -m taichi_mps", description="Run an MPS scene file and write probes, a summary and a movie."
    )
    ap.add_argument(
        "scene",
        nargs="?",
        default=None,
        help="a scene file (Python), e.g. my_scene.py, or a bundled scene's name, e.g. dam_break",
    )
    ap.add_argument("--list", action="store_true", help="list the bundled scenes and exit")
    ap.add_argument(
        "--checkpoint-interval",
        default=None,
        metavar="S|auto|0",
        help="simulated seconds between checkpoints in <out-dir>/checkpoint (auto, the default: a tenth of "
        "the run when it is expected to take over 5 minutes; with auto or S, one at the end or wherever the "
        "run stops too; 0: none at all)",
    )
    ap.add_argument(
        "--restart",
        default=None,
        metavar="OUT_DIR",
        help="go on with the run of OUT_DIR from its newest checkpoint, with its outputs (snapshots, movie, "
        "frame interval, ...) unless given again (--set end_time=... to run longer)",
    )
    ap.add_argument("--arch", default="cpu", help="cpu | cuda | vulkan | gpu (default cpu)")
    ap.add_argument("--precision", default=None, help="f32 | f64 (default f64 on cpu, f32 on GPUs)")
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a scene parameter (repeatable); see README for the names",
    )
    ap.add_argument(
        "--preset",
        default=None,
        choices=("fast", "balanced", "accurate"),
        help="speed-accuracy preset (resolution, time step, solver options; --set wins); see docs/validation.md",
    )
    ap.add_argument("--out-dir", default=None, help="output folder (default out/<scene name>/)")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    ap.add_argument("--movie", default=None, help="movie file (.mp4 or .gif; default <out-dir>/<scene>.mp4), or 'none'")
    ap.add_argument("--fps", type=int, default=None, help="movie frames per second (default 30)")
    ap.add_argument(
        "--frame-interval",
        type=float,
        default=None,
        help="simulated seconds between frames (default: the scene's frame_interval)",
    )
    ap.add_argument(
        "--movie-size",
        "--resolution",
        dest="movie_size",
        default=None,
        metavar="WxH",
        help="movie frame size in pixels (default: the drawn region at most 640 x 720)",
    )
    ap.add_argument(
        "--preview-size",
        default=None,
        metavar="WxH",
        help="preview window size in pixels (default: the drawn region at most 90%% of the screen)",
    )
    ap.add_argument(
        "--view-region",
        default=None,
        choices=("water", "tank"),
        help="what the movie and preview show: water (default), up to twice the water's height; tank: the walls' "
        "full height",
    )
    ap.add_argument(
        "--view3d",
        default=None,
        choices=("auto", "projection"),
        help="3D movie and preview: auto (default) draws with GGUI where Vulkan runs, else the orthographic "
        "side view; projection: always the side view",
    )
    ap.add_argument(
        "--color",
        choices=("pressure", "speed", "type"),
        default=None,
        help="field that colours the fluid (default pressure)",
    )
    ap.add_argument(
        "--vtu",
        type=int,
        nargs="?",
        const=1,
        default=None,
        metavar="K",
        help="write VTU + .pvd particle data every K frames",
    )
    ap.add_argument(
        "--npz",
        type=int,
        nargs="?",
        const=1,
        default=None,
        metavar="K",
        help="write a compressed .npz snapshot every K frames",
    )
    ap.add_argument(
        "--preview",
        action="store_true",
        help="show the run in a window (space: pause/resume, q or Esc: quit and write outputs)",
    )
    return ap


class _BadInput(Exception):
    pass


class _ArgParser(argparse.ArgumentParser):
    def error(self, message):
        raise _BadInput(message)


def _parse_sets(items):
    out = {}
    for item in items:
        if "=" not in item:
            raise _BadInput(f"--set {item}: write NAME=VALUE, e.g. --set D=0.01")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _parse_size(text, option):
    if text is None:
        return None
    from .output.frames import parse_size

    try:
        return parse_size(text, option)
    except ValueError as e:
        raise _BadInput(str(e)) from None


def _parse_interval(text):
    """--checkpoint-interval: auto (None), 0 (none) or a positive number of simulated seconds."""
    if str(text).strip().lower() == "auto":
        return None
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (v >= 0 and v < float("inf")):
        raise _BadInput(f"--checkpoint-interval {text}: give simulated seconds >= 0 (0: none) or auto")
    return v


def _next_part(movie):
    """The movie file of a restarted run: the next free ``<name>_partN<ext>`` beside the first part."""
    if not movie:
        return None
    stem, ext = os.path.splitext(movie)
    base = stem.rsplit("_part", 1)[0] if "_part" in os.path.basename(stem) else stem
    n = 2
    while os.path.exists(f"{base}_part{n}{ext}"):
        n += 1
    return f"{base}_part{n}{ext}"


#: the output options of the command line and their defaults; a restart takes those not given from
#: its run (the checkpoint's "outputs", written by the Runner)
OUTPUT_DEFAULTS = dict(
    fps=30,
    frame_interval=None,
    movie_size=None,
    color="pressure",
    view_region="water",
    view3d="auto",
    vtu=0,
    npz=0,
    checkpoint_interval="auto",
)


def _restart_outputs(args, meta, scene):
    """Fill the output options a restart was not given from the run's checkpoint; returns those that
    differ from the defaults, as options (for the log)."""
    run = meta.get("outputs") or {}
    taken = []
    for name, default in OUTPUT_DEFAULTS.items():
        value = run.get(name)
        if getattr(args, name) is not None or value is None:
            continue
        if name == "movie_size":
            value = "x".join(str(int(v)) for v in value)
        elif name == "checkpoint_interval":  # 0: only the final one, as auto gives for a short run
            value = f"{float(value):g}" if float(value) > 0 else None
        elif name == "frame_interval" and float(value) == float(scene.p.frame_interval):
            value = None  # the scene's own: nothing to say
        if value is None:
            continue
        setattr(args, name, value)
        if value != default:
            taken.append(f"--{name.replace('_', '-')} {value}")
    return taken


def _warn(line):
    print(line, file=sys.stderr)


def bad(message):
    print(f"error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _check_writable(folder):
    """Raise OSError if files cannot be created in ``folder``; leaves nothing behind (folders it had
    to create for the test are removed again)."""
    folder = os.path.abspath(folder)
    missing = []
    d = folder
    while not os.path.isdir(d):
        if os.path.exists(d):
            raise NotADirectoryError(20, "Not a directory", d)
        missing.append(d)
        parent = os.path.dirname(d)
        if parent == d:
            break
        d = parent
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, ".taichi_mps_write_test")
        with open(probe, "w"):
            pass
        os.remove(probe)
    finally:
        for m in missing:  # deepest first
            try:
                os.rmdir(m)
            except OSError:
                pass


def main(argv=None):
    try:
        return _main(argv)
    except KeyboardInterrupt:  # during start-up or compilation (the run itself handles its own)
        print("error: interrupted (Ctrl-C) before the run started; nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv):
    ap = parser()
    ap.__class__ = _ArgParser
    try:
        args = ap.parse_args(argv)
        sets = _parse_sets(args.sets)
        _parse_size(args.movie_size, "--movie-size")  # refused before anything runs; parsed again below
        preview_size = _parse_size(args.preview_size, "--preview-size")
    except _BadInput as e:
        return bad(str(e))
    if args.list:
        return list_scenes()
    if args.restart is not None and args.scene is not None:
        return bad("--restart OUT_DIR goes on with that run's own scene: give no SCENE with it")
    if args.scene is None and args.restart is None:
        return bad("give a scene: a scene .py file or a bundled scene's name (python -m taichi_mps --list)")
    try:
        interval = _parse_interval(args.checkpoint_interval or "auto")
    except _BadInput as e:
        return bad(str(e))

    if args.fps is not None and args.fps < 1:
        return bad(f"--fps {args.fps}: use a whole number of frames per second >= 1")
    if args.frame_interval is not None and not args.frame_interval > 0:
        return bad(f"--frame-interval {args.frame_interval}: use a positive number of simulated seconds")
    if (args.vtu or 0) < 0 or (args.npz or 0) < 0:
        return bad("--vtu K / --npz K: K is a number of frames >= 1")
    if args.precision not in (None, "f32", "f64"):
        return bad(f"--precision {args.precision}: use f32 or f64")
    if (
        args.movie is not None
        and args.movie.lower() != "none"
        and os.path.splitext(args.movie)[1].lower() not in (".mp4", ".gif")
    ):
        return bad(f"--movie {args.movie}: the file must end in .mp4 or .gif (or use --movie none)")

    from .backend import ARCHS, BackendError
    from .core.scene import SceneError, load_scene

    if args.arch not in ARCHS:
        return bad(f"--arch {args.arch}: use one of {', '.join(ARCHS)}")
    if args.preview:
        from .output.preview import display_problem

        problem = display_problem()
        if problem:
            return bad(
                f"--preview cannot open a window ({problem}): run without --preview (the movie "
                "is still written) or on a display, e.g. under xvfb-run"
            )
    resumed = None
    taken = []
    try:
        if args.restart is not None:
            if args.preset or args.precision:
                return bad("--restart goes on with the run's own preset and precision: leave them out")
            from .output.checkpoint import resume

            scenes, sim, resumed = resume(args.restart, sets, None if args.arch == "cpu" else args.arch, say=_warn)
            if len(scenes) > 1:
                return bad(f"--restart {args.restart}: a batched run goes on through the API (checkpoint.resume)")
            scene = scenes[0]
            if args.out_dir and os.path.abspath(args.out_dir) != os.path.abspath(args.restart):
                return bad("--restart writes into the run's own folder: leave out --out-dir")
            args.out_dir = args.restart
            taken = _restart_outputs(args, resumed[1], scene)
        else:
            if args.preset:
                from .presets import apply_preset

                sets, preset_precision = apply_preset(args.preset, args.scene, sets)
                args.precision = args.precision or preset_precision
            scene = load_scene(args.scene, sets)
    except SceneError as e:
        return bad(str(e))
    except BackendError as e:
        return bad(str(e))

    for name, default in OUTPUT_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)
    resolution = _parse_size(args.movie_size, "--movie-size")
    interval = _parse_interval(args.checkpoint_interval)
    out_dir = args.out_dir or os.path.join("out", scene.name)
    if args.movie is None and resumed is not None:
        movie = _next_part(resumed[1].get("movie"))
        if movie:
            taken.append(f"--movie {movie}")
    elif args.movie is None:
        movie = os.path.join(out_dir, scene.name + ".mp4")
    elif args.movie.lower() == "none":
        movie = None
    else:
        movie = args.movie
    for folder, what in ((out_dir, "output folder"), (os.path.dirname(movie or "") or ".", "movie folder")):
        try:
            _check_writable(folder)
        except OSError as e:
            fix = "choose another with --out-dir" if what == "output folder" else "choose another --movie path"
            return bad(f"{what} '{folder}' cannot be written ({e.strerror or e}): {fix}")

    from .core.simulation import Simulation
    from .output import guards
    from .output.runner import Runner

    if resumed is None:
        try:
            sim = Simulation(scene, arch=args.arch, precision=args.precision)
        except BackendError as e:
            return bad(str(e))
    if interval is None:  # auto: periodic for long runs, and always one at the end (or where it stops)
        from .output.checkpoint import default_interval

        interval = default_interval(sim.n, float(scene.p.end_time), sim.dt)
    elif interval == 0:  # --checkpoint-interval 0: none at all
        interval = None
    errors = guards.start_check(sim)[1]
    if errors:
        return bad(errors[0])
    if not args.quiet:
        print(
            f"taichi_mps: scene '{scene.name}' on {sim.arch} ({sim.precision}): "
            f"{sim.counts['fluid']} fluid, {sim.counts['wall']} wall, {sim.counts['dummy']} dummy particles; "
            f"dt = {sim.dt:g} s, {int(round(float(scene.p.end_time) / sim.dt))} steps"
            + (f", from step {sim.steps} (restart)" if resumed else "")
            + (f"; a checkpoint every {interval:g} s" if interval else ""),
            flush=True,
        )
        if taken:
            print("restart: the run's outputs go on: " + " ".join(taken), flush=True)
    runner = Runner(
        sim,
        out_dir,
        quiet=args.quiet,
        movie=movie,
        fps=args.fps,
        frame_interval=args.frame_interval,
        resolution=resolution,
        color=args.color,
        vtu_every=args.vtu,
        npz_every=args.npz,
        preview=args.preview,
        preview_size=preview_size,
        region=args.view_region,
        view3d=args.view3d,
        checkpoint_interval=interval,
        resume=resumed,
    )
    summary = runner.run()[0]
    if not args.quiet:
        print_summary(summary, out_dir, movie)
    if summary["status"] == "completed":
        return EXIT_OK
    if summary["status"] == "stopped":  # quit from the preview: outputs written, as asked
        if not args.quiet:
            print(f"note: {summary['message']}")
        return EXIT_OK
    print(f"error: {summary['message']}", file=sys.stderr)
    return EXIT_INTERRUPTED if summary["status"] == "interrupted" else EXIT_FAILED


def list_scenes():
    """``--list``: each bundled scene with the first line of its docstring."""
    from . import scenes

    names = scenes.bundled()
    width = max(map(len, names))
    for name, path in names.items():
        print(f"{name:{width}s}  {scenes.summary(path)}")
    return EXIT_OK


def print_summary(s, out_dir, movie):
    pss = s["particle_steps_per_second"]
    lines = [
        f"scene {s['scene']}: {s['status']} at t = {s['t_end']:.4g} s after {s['steps']} steps",
        f"  backend        {s['arch']} ({s['precision']})",
        f"  particles      {s['n_particles']} ({s['n_fluid']} fluid, {s['n_wall']} wall, {s['n_dummy']} dummy), "
        f"lost {s['particles_lost']}",
        f"  time           compile {s['compile_seconds']:.2f} s, loop {s['run_seconds']:.2f} s"
        + (f", {pss:,.0f} particle-steps/s" if pss else ""),
        f"  pressure solve {s['solver']}: {s['solver_iterations_mean']:.1f} iterations mean, "
        f"{s['solver_iterations_max']} max, residual <= {s['solver_residual_max']:.2g}",
        f"  max Courant    {s['max_courant']:.3f}; viscous number {s.get('viscous_number', 0):.3g} "
        f"(limit {s.get('viscous_limit', float('nan')):.3g})",
    ]
    if s.get("guard_warning_counts"):
        lines.append("  warnings       " + ", ".join(f"{k} {v}" for k, v in s["guard_warning_counts"].items()))
    for key in ("front_x_final", "amplitude", "amplitude_over_l"):
        if s.get(key) is not None:  # None: e.g. a sloshing run shorter than one forcing period
            lines.append(f"  {key:14s} {s[key]:.4g}")
    lines.append(
        f"  outputs        {out_dir}/probes.csv, summary.json" + (f", {movie}" if movie and s.get("frames") else "")
    )
    print("\n".join(lines))
