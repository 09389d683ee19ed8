"""The time loop: step, advance time, probe, render and save when due (separate from the physics).

``Runner(sim, out_dirs, ...)`` runs every case of a Simulation to ``end_time`` and writes, per case,
``probes.csv`` and ``summary.json`` into its output folder (and, for case 0, the movie and the optional
particle snapshots). Outputs are always left valid: probes are written a complete line at a time, the
summary and snapshots atomically, and the movie is closed on any exit (error or Ctrl-C included).

After every step the guards (guards.py) check for non-finite values, the Courant number and the
pressure solve, and raise GuardStop (status "failed", message naming step, time and likely cause);
``preview=True`` shows the frames in a window (preview.py; quitting there gives status "stopped").
"""

import csv
import json
import os
import signal
import sys
import threading
import time

import numpy as np

from ..core.particles import DUMMY, FLUID, WALL
from ..core.simulation import SimulationError
from .averaging import PressureAverage
from .guards import Guards, GuardStop, start_check
from .probes import ProbeKernels
from .provenance import code_version


def write_json_atomic(path, data):
    tmp = path + ".part"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=_json_default)
        f.write("\n")
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


class Runner:
    def __init__(
        self,
        sim,
        out_dirs,
        quiet=False,
        movie=None,
        fps=30,
        frame_interval=None,
        resolution=None,
        color="pressure",
        vtu_every=0,
        npz_every=0,
        progress=None,
        preview=False,
        checkpoint_interval=None,
        resume=None,
        preview_size=None,
        region="water",
        view3d="auto",
    ):
        self.sim = sim
        self.out_dirs = [out_dirs] if isinstance(out_dirs, str) else list(out_dirs)
        if len(self.out_dirs) != sim.n_cases:
            raise ValueError("one output folder per case is needed")
        self.quiet = quiet
        self.movie_path = movie
        self.fps = fps
        self.frame_interval = float(frame_interval or sim.p.frame_interval)
        self.resolution = resolution
        self.color = color
        self.vtu_every, self.npz_every = int(vtu_every), int(npz_every)
        self.progress = (not quiet) if progress is None else progress
        self.kernels = ProbeKernels(sim)
        self.probes = [list(s.probes) for s in sim.scenes]
        for plist in self.probes:
            for pr in plist:
                pr.bind(sim, self.kernels)
        self.iterations = []  # per step: array (n_cases,)
        self.residuals = []
        self.preview = preview  # True: open a ti.GUI window (or pass a preview.Preview)
        # frames.py: preview window size (W, H) or None (fit the screen), region drawn, 3D renderer
        self.preview_size, self.region, self.view3d = preview_size, region, view3d
        self.bar = None
        self.guards = Guards(sim, warn=self._say_err)
        self.status = "running"
        self.message = ""
        self.poll = None  # called with the Simulation every probe interval (a sweep worker's hook)
        # simulated seconds between checkpoints (0: only at the end of the run, or where it stops;
        # None: no checkpoint at all)
        self.checkpoint_interval = -1.0 if checkpoint_interval is None else float(checkpoint_interval)
        self.resume = resume  # (path, meta, arrays) of checkpoint.latest: go on from there
        self.checkpoints = []  # paths written by this run

    @property
    def max_courant(self):
        return self.guards.max_courant

    def _say(self, line, stream=None):
        stream = stream or sys.stdout
        if self.bar is not None and self.bar.tty:
            self.bar.write(line)
        else:
            print(line, file=stream, flush=True)

    def _say_err(self, line):
        self._say(line, sys.stderr)

    def _say_view(self, line):
        """Which renderer draws the frames, and notes on what they leave out (not with quiet)."""
        if not self.quiet:
            self._say(line)

    # ---------------------------------------------------------------- outputs
    def _open_probe_files(self, resumed=False):
        """probes.csv of each case: new, or on a restart cut back to the rows the checkpoint had
        written (a run that went on past its last checkpoint wrote more) and continued."""
        self._csv_files, self._csv = [], []
        for c, d in enumerate(self.out_dirs):
            path = os.path.join(d, "probes.csv")
            if resumed:
                with open(path, "r+b") as f:
                    f.truncate(int(self._probe_rows[c]))
                f = open(path, "a", newline="", buffering=1)
                w = csv.writer(f)
            else:
                f = open(path, "w", newline="", buffering=1)
                w = csv.writer(f)
                w.writerow(["t"] + [name for pr in self.probes[c] for name in pr.columns])
            self._csv_files.append(f)
            self._csv.append(w)

    def record_probes(self):
        values = [[] for _ in range(self.sim.n_cases)]
        done = {}
        for c in range(self.sim.n_cases):
            for pr in self.probes[c]:
                key = id(pr) if not hasattr(pr, "shared_key") else pr.shared_key
                if key not in done:
                    done[key] = pr.measure()
                values[c].extend(done[key][c].tolist())
        for c, w in enumerate(self._csv):
            w.writerow([f"{self.sim.t:.6g}"] + [f"{v:.6g}" for v in values[c]])
        return values

    def _check(self):
        """Guards after every step (guards.py): non-finite values, Courant number, solver."""
        self.guards.check_step()

    # ---------------------------------------------------------------- the loop
    def run(self, end_time=None):
        sim = self.sim
        end_time = float(end_time if end_time is not None else max(float(s.p.end_time) for s in sim.scenes))
        n_steps = int(round(end_time / sim.dt))
        probe_every = max(1, int(round(float(sim.p.probe_interval) / sim.dt)))
        frame_every = max(1, int(round(self.frame_interval / sim.dt)))
        for d in self.out_dirs:
            os.makedirs(d, exist_ok=True)
        self._windowed = []
        for plist in self.probes:
            for pr in plist:
                steps = pr.steps_before_record(sim.dt) if hasattr(pr, "steps_before_record") else 0
                if steps > 0:
                    pr.window_steps = steps
                    self._windowed.append(pr)
        k_avg = int(sim.p.get("pressure_average", 0) or 0)
        drawn = self.movie_path or self.preview or self.vtu_every or self.npz_every
        self.pressure_average = PressureAverage(sim, min(k_avg, frame_every)) if k_avg > 0 and drawn else None
        self._earlier = dict(compile_seconds=0.0, run_seconds=0.0, steps_timed=0, frame_seconds=0.0, restarts=0)
        self.frame_seconds = 0.0
        self.frames = 0
        k0 = 0
        if self.resume is not None:
            k0 = self._restore(self.resume[1], self.resume[2])
        self._open_probe_files(resumed=self.resume is not None)
        checkpoint_every = 0
        if self.checkpoint_interval > 0:  # at probe records, where the sensors' windows are empty
            checkpoint_every = probe_every * max(1, int(round(self.checkpoint_interval / sim.dt / probe_every)))
        movie = renderer = preview = None
        self.bar = bar = None
        t_start = time.perf_counter()
        compile_s = 0.0
        t_loop = None
        error = None
        from .preview import PreviewQuit

        restore = self._defer_sigint()
        try:
            from .frames import movie_renderer, preview_window
            from .preview import Preview

            # the preview first: in 3D it takes GGUI's one window (view3d.py), the movie the projection
            view = dict(region=self.region, color=self.color, view3d=self.view3d, say=self._say_view)
            if self.preview:
                preview = (
                    self.preview
                    if isinstance(self.preview, Preview)
                    else preview_window(sim, self.preview_size, **view)
                )
            # a Preview passed in without a renderer of its own shows the movie's frames
            if self.movie_path or (preview is not None and preview.renderer is None):
                renderer = movie_renderer(sim, self.resolution, **view)
            if self.movie_path:
                from .movie import MovieWriter

                movie = MovieWriter(self.movie_path, fps=self.fps)
                movie.__enter__()
            warnings, errors = start_check(sim)
            for w in warnings:
                self.guards.warn("start", w)
            if errors:
                raise GuardStop(errors[0])
            if k0 == 0:
                self.record_probes()
                self._frame(renderer, movie, preview)
                self._snapshots(0)
            compile_s = time.perf_counter() - t_start
            if self.progress:
                self.bar = bar = _Progress(n_steps, sim.dt)
                bar.restart(k0)
            for k in range(k0 + 1, n_steps + 1):
                t0 = time.perf_counter()
                sim.step()
                if k == k0 + 1:
                    compile_s += time.perf_counter() - t0
                    t_loop = time.perf_counter()
                    self._cpu_loop = time.process_time()  # the process's CPU time: less disturbed by other jobs
                    if bar:
                        bar.restart(k)
                self.iterations.append(sim.last_iterations)
                self.residuals.append(sim.last_residual)
                self._check()
                self._sample_windows(k, probe_every, frame_every, n_steps)
                if k % probe_every == 0 or k == n_steps:
                    self.guards.lost_check(sim.lost())
                    self.record_probes()
                    if self.poll is not None:
                        self.poll(sim)
                if k % frame_every == 0:
                    self._frame(renderer, movie, preview)
                    self._snapshots(k // frame_every)
                if checkpoint_every and k % checkpoint_every == 0 and k < n_steps:
                    self.write_checkpoint(t_start, t_loop, compile_s)
                if bar:
                    bar.update(k, sim.t)
                if self._interrupted:
                    raise KeyboardInterrupt
            self.status = "completed"
            if self.checkpoint_interval >= 0:  # the end too: a run that ended too early can go on
                self._final_checkpoint(t_start, t_loop, compile_s)
        except (SimulationError, GuardStop) as e:
            self.status, self.message = "failed", str(e)
            if self.checkpoint_interval >= 0:
                self._final_checkpoint(t_start, t_loop, compile_s)
        except PreviewQuit:
            self.status, self.message = "stopped", f"quit from the preview window at t = {sim.t:.4g} s"
        except KeyboardInterrupt:
            self.status, self.message = "interrupted", "stopped by the user (Ctrl-C)"
            if self.checkpoint_interval >= 0:
                self._final_checkpoint(t_start, t_loop, compile_s)
        except Exception as e:  # a bug: record it in the summary, then let it propagate
            self.status, self.message = "error", f"{type(e).__name__}: {e}"
            error = e
        finally:
            t_end = time.perf_counter()
            cpu_s = (time.process_time() - self._cpu_loop) if t_loop else 0.0
            restore()
            if bar:
                bar.close()
            self.bar = None
            for f in getattr(self, "_csv_files", []):
                f.close()
            if movie:
                movie.__exit__(None, None, None)
            if self.vtu_writer is not None:
                self.vtu_writer.close()
            if preview is not None:
                preview.close()
            if renderer is not None:
                renderer.close()
        loop_s = (t_end - t_loop) if t_loop else 0.0
        if preview is not None:
            loop_s = max(loop_s - preview.paused_seconds, 0.0)
        self.summaries = self._summaries(compile_s, loop_s, n_steps, cpu_s)
        for c, d in enumerate(self.out_dirs):
            self._finalize(sim.scenes[c], self.summaries[c], os.path.join(d, "probes.csv"), self.probes[c])
            write_json_atomic(os.path.join(d, "summary.json"), self.summaries[c])
        if error is not None:
            raise error
        return self.summaries

    vtu_writer = None
    _interrupted = False

    # ---------------------------------------------------------------- checkpoints
    def _runner_meta(self, t_start, t_loop, compile_s):
        now = time.perf_counter()
        loop_s = (now - t_loop) if t_loop else 0.0
        e = self._earlier
        return dict(
            cases=[getattr(s, "source", None) for s in self.sim.scenes],
            case_dirs=[os.path.abspath(d) for d in self.out_dirs],
            code=code_version(),
            probe_rows=[os.path.getsize(f.name) if f.closed else f.tell() for f in self._csv_files],
            frames=self.frames,
            movie=os.path.abspath(self.movie_path) if self.movie_path else None,
            vtu_entries=self.vtu_writer.entries if self.vtu_writer is not None else [],
            guards=self.guards.state(),
            timings=dict(
                compile_seconds=e["compile_seconds"] + compile_s,
                run_seconds=e["run_seconds"] + loop_s,
                run_cpu_seconds=e.get("run_cpu_seconds", 0.0)
                + ((time.process_time() - self._cpu_loop) if t_loop else 0.0),
                steps_timed=e["steps_timed"] + max(len(self.iterations) - e.get("steps_before", 0) - 1, 0),
                frame_seconds=e["frame_seconds"] + self.frame_seconds,
                restarts=e["restarts"],
            ),
        )

    def write_checkpoint(self, t_start=None, t_loop=None, compile_s=0.0):
        """Write a checkpoint of the run now (``checkpoint.write``) into the first case's folder."""
        from . import checkpoint

        for f in self._csv_files:
            if not f.closed:
                f.flush()
        extra = dict(
            iterations=np.array(self.iterations).reshape(-1, self.sim.n_cases),
            residuals=np.array(self.residuals).reshape(-1, self.sim.n_cases),
        )
        bands = getattr(self.kernels, "_wall_bands", None)
        if bands is not None:  # the sensors' time windows reach back over the checkpoint
            extra.update(wb_history=bands.history.to_numpy(), wb_pushed=np.array(bands.pushed))
        if self.pressure_average is not None and self.pressure_average.count:
            extra.update(
                pa_total=self.pressure_average.total.to_numpy(), pa_count=np.array(self.pressure_average.count)
            )
        path = checkpoint.write(self.out_dirs[0], self.sim, self._runner_meta(t_start, t_loop, compile_s), extra)
        self.checkpoints.append(path)
        return path

    def _final_checkpoint(self, t_start, t_loop, compile_s):
        """Ctrl-C or a guard stop: the state at the stop (the run can be looked at or gone on with)."""
        if t_loop is None or not self.sim.steps:
            return
        try:
            self.write_checkpoint(t_start, t_loop, compile_s)
        except OSError as e:  # never hide the reason the run stopped behind a failed write
            self._say_err(f"warning: the final checkpoint could not be written ({e})")

    def _restore(self, meta, arrays):
        """Runner state from a checkpoint (the Simulation's was restored by checkpoint.resume)."""
        self.iterations = [row for row in arrays["iterations"]]
        self.residuals = [row for row in arrays["residuals"]]
        self.guards.restore(meta["guards"])
        self.frames = int(meta["frames"])
        tm = meta["timings"]
        self._earlier = dict(tm, restarts=int(tm.get("restarts", 0)) + 1, steps_before=len(self.iterations))
        self._probe_rows = meta["probe_rows"]
        if meta.get("vtu_entries") and self.vtu_every:
            from .export import VTUSeriesWriter

            self.vtu_writer = VTUSeriesWriter(os.path.join(self.out_dirs[0], "vtu"), self.sim.scenes[0].name)
            self.vtu_writer.entries = [tuple(e) for e in meta["vtu_entries"]]
        if "wb_history" in arrays:
            plist = [pr for probes in self.probes for pr in probes if hasattr(pr, "bands")]
            if plist:
                bands = plist[0].bands()
                bands.history.from_numpy(arrays["wb_history"])
                bands.pushed = int(arrays["wb_pushed"])
        if self.pressure_average is not None and "pa_total" in arrays:
            self.pressure_average.total.from_numpy(arrays["pa_total"])
            self.pressure_average.count = int(arrays["pa_count"])
            self.pressure_average._order = self.sim.order
        return int(meta["steps"])

    def _sample_windows(self, k, probe_every, frame_every, n_steps):
        """Time windows: a sensor with a window samples each of the steps of its window before a record;
        with ``pressure_average`` = K the pressure of the K steps before each frame is summed."""
        to_record = min(-k % probe_every, n_steps - k)
        for pr in self._windowed:  # only the steps a record's window reaches back over
            if pr.window_steps > probe_every or to_record < pr.window_steps:
                pr.sample()
        if self.pressure_average is not None and -k % frame_every < self.pressure_average.steps:
            self.pressure_average.add()

    def _defer_sigint(self):
        """Ctrl-C during the loop ends it after the current step (never inside a movie or file
        write, which would leave it unreadable); a second Ctrl-C interrupts at once. Returns the
        function that restores the previous handler."""
        if threading.current_thread() is not threading.main_thread():
            return lambda: None
        previous = signal.getsignal(signal.SIGINT)

        def handler(signum, frame):
            if self._interrupted:
                raise KeyboardInterrupt
            self._interrupted = True

        signal.signal(signal.SIGINT, handler)
        return lambda: signal.signal(signal.SIGINT, previous)

    @staticmethod
    def _finalize(scene, summary, probes_csv, probes=()):
        """Post-run hooks: each probe's ``summarize(table)`` (a dict merged into the summary: the
        sensors' peaks and impulses) and the scene's ``finalize(summary, table)``, called with its
        summary dict (to update) and probes.csv as {column: numpy array}. An error there is recorded in
        the summary (``finalize_error``), never lost with the outputs."""
        fin = getattr(scene, "finalize", None)
        hooks = [pr for pr in probes if callable(getattr(pr, "summarize", None))]
        if not callable(fin) and not hooks:
            return
        try:
            data = np.genfromtxt(probes_csv, delimiter=",", names=True, ndmin=1, deletechars="")
            table = {name: np.atleast_1d(data[name]).astype(float) for name in data.dtype.names}
            for pr in hooks:
                for key, value in pr.summarize(table).items():
                    if isinstance(value, dict):
                        summary.setdefault(key, {}).update(value)
                    else:
                        summary[key] = value
            if callable(fin):
                fin(summary, table)
        except Exception as e:  # noqa: BLE001 - a scene's analysis may raise anything
            summary["finalize_error"] = f"{type(e).__name__}: {e}"

    def _frame(self, renderer, movie, preview=None):
        if movie is None and preview is None:
            return
        t0 = time.perf_counter()
        sim = self.sim
        pos = sim.positions(case=0)
        v = sim.velocities(case=0)
        snapshot = (pos, sim.kinds(case=0), {"pressure": self._frame_pressure(), "speed": np.linalg.norm(v, axis=1)})
        img = renderer.render(*snapshot, sim.t) if renderer is not None else None
        if movie is not None:
            movie.add(img)
            self.frames += 1
        self.frame_seconds += time.perf_counter() - t0
        if preview is not None and preview.renderer is None:
            preview.show(img, sim.t)
        elif preview is not None:
            preview.draw(*snapshot, sim.t)

    _frame_p = None

    def _frame_pressure(self):
        """Case 0's pressure for this frame and its snapshots: the mean of the last K steps with
        ``pressure_average`` = K (read once a frame, shared by the movie and the snapshots)."""
        if self.pressure_average is None:
            return self.sim.pressures(case=0)
        if self._frame_p is None or self._frame_p[0] != self.sim.steps:
            self._frame_p = (self.sim.steps, self.pressure_average.read(case=0))
        return self._frame_p[1]

    def _snapshots(self, index):
        if not (self.vtu_every or self.npz_every):
            return
        sim = self.sim
        fields = dict(
            position=sim.positions(case=0),
            velocity=sim.velocities(case=0),
            pressure=self._frame_pressure(),
            number_density=sim.number_density(case=0),
            type=sim.kinds(case=0),
            free_surface=sim.free_surface(case=0),
        )
        d = self.out_dirs[0]
        if self.vtu_every and index % self.vtu_every == 0:
            from .export import VTUSeriesWriter

            if self.vtu_writer is None:
                self.vtu_writer = VTUSeriesWriter(os.path.join(d, "vtu"), sim.scenes[0].name)
            self.vtu_writer.write(sim.t, fields.pop("position"), fields) if False else self.vtu_writer.write(
                sim.t, fields["position"], {k: v for k, v in fields.items() if k != "position"}
            )
        if self.npz_every and index % self.npz_every == 0:
            from .export import write_npz

            os.makedirs(os.path.join(d, "npz"), exist_ok=True)
            write_npz(os.path.join(d, "npz", f"{sim.scenes[0].name}_{index:05d}.npz"), sim.t, **fields)

    def _summaries(self, compile_s, loop_s, n_steps, cpu_s=0.0):
        sim = self.sim
        its = np.array(self.iterations) if self.iterations else np.zeros((0, sim.n_cases), int)
        res = np.array(self.residuals) if self.residuals else np.zeros((0, sim.n_cases))
        e = getattr(self, "_earlier", None) or dict(compile_seconds=0.0, run_seconds=0.0, steps_timed=0, restarts=0)
        steps_timed = e["steps_timed"] + max(len(self.iterations) - e.get("steps_before", 0) - 1, 0)
        compile_s += e["compile_seconds"]
        loop_s += e["run_seconds"]
        cpu_s += e.get("run_cpu_seconds", 0.0)
        frame_s = self.frame_seconds + e.get("frame_seconds", 0.0)
        lost = sim.lost()
        out = []
        for c, s in enumerate(sim.scenes):
            n_c = int((sim.case0 == c).sum())
            kinds = sim.kind0[sim.case0 == c]
            summary = {
                "scene": s.name,
                "status": self.status,
                "message": self.message,
                "arch": sim.arch,
                "precision": sim.precision,
                "dim": sim.dim,
                "n_fluid": int((kinds == FLUID).sum()),
                "n_wall": int((kinds == WALL).sum()),
                "n_dummy": int((kinds == DUMMY).sum()),
                "n_particles": n_c,
                "n_cases_batched": sim.n_cases,
                "steps": len(self.iterations),
                "steps_planned": n_steps,
                "t_end": sim.t,
                "compile_seconds": round(compile_s, 4),
                "run_seconds": round(loop_s, 4),
                "run_seconds_note": "time loop after the first step (the first step compiles kernels)",
                "run_cpu_seconds": round(cpu_s, 4),
                "particle_steps_per_second": (sim.n * steps_timed / loop_s) if loop_s > 0 else None,
                "solver": sim.p.solver,
                "preconditioner": getattr(sim.solver, "preconditioner", None),  # what auto chose
                "solver_tol": sim.p.tol,
                "solver_iterations_mean": float(its[:, c].mean()) if len(its) else 0.0,
                "solver_iterations_max": int(its[:, c].max()) if len(its) else 0,
                "solver_residual_max": float(res[:, c].max()) if len(res) else 0.0,
                "solver_unconverged_steps": int((res[:, c] > sim.p.tol * 1.0001).sum()) if len(res) else 0,
                "max_courant": float(self.max_courant[c]),
                **self.guards.summary(c),
                "particles_lost": int(lost[c]),
                "overflows": sim.overflows(),
                "n0": sim.n0,
                "lambda": sim.lam,
                "frames": self.frames if c == 0 else 0,
                "frame_seconds": round(frame_s, 4) if c == 0 else 0.0,
                "restarts": int(e["restarts"]),
                "checkpoints": [os.path.relpath(p, self.out_dirs[0]) for p in self.checkpoints] if c == 0 else [],
                "parameters": dict(s.p),
            }
            summary.update(s.info)
            out.append(summary)
        return out


class _Progress:
    """tqdm bar on a terminal; a few plain lines otherwise."""

    def __init__(self, n_steps, dt, tty=None):
        self.n, self.dt = n_steps, dt
        self.tty = sys.stderr.isatty() if tty is None else tty
        self.t0 = time.perf_counter()
        self.k0 = 0
        self.next_line = 0.1
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=n_steps, unit="step", file=sys.stderr, dynamic_ncols=True)

    def restart(self, k):
        """Rates from step k on (the first step compiles the kernels)."""
        self.t0, self.k0 = time.perf_counter(), k
        if self.tty:
            self.bar.reset(total=self.n)
            self.bar.update(k)

    def write(self, line):
        from tqdm import tqdm

        tqdm.write(line, file=sys.stderr)

    def update(self, k, t):
        if self.tty:
            self.bar.n = k
            if k % 20 == 0 or k == self.n:
                self.bar.set_postfix_str(f"t={t:.3f}s", refresh=False)
                self.bar.refresh()
        elif k >= self.next_line * self.n:
            el = time.perf_counter() - self.t0
            rate = (k - self.k0) / el if el > 0 else 0
            eta = (self.n - k) / rate if rate > 0 else 0
            print(
                f"  t = {t:.3f} s  step {k}/{self.n}  {rate:.0f} steps/s  ETA {eta:.0f} s", file=sys.stderr, flush=True
            )
            self.next_line += 0.1

    def close(self):
        if self.tty:
            self.bar.close()
