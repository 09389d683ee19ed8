"""The time loop: a clock over the outputs of a run (separate from the physics).

``Runner(sim, out_dirs, ...)`` runs every case of a Simulation to ``end_time``: after each step it
writes every output that is due (outputs.py: guards, sensor windows, probes.csv, movie frames and
the preview, VTU/NPZ snapshots, checkpoints, progress), and at the end ``summary.json`` per case.
Outputs are always left valid: probes are written a complete line at a time, the summary and
snapshots atomically, and the movie is closed on any exit (error or Ctrl-C included).

How a run ends sets its status: "completed"; "failed" when a guard (guards.py) or the Simulation
stopped it (the message names step, time and likely cause); "stopped" when quit from the preview
window; "interrupted" by Ctrl-C; "error" for a bug (recorded, then raised). Where the run can go on
(completed, failed, interrupted) a final checkpoint is written.
"""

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
from .jsonio import write_json_atomic
from .outputs import (
    Checkpoints,
    FrameFields,
    Frames,
    GuardCheck,
    PressureSamples,
    ProbeTable,
    SensorWindows,
    Snapshots,
)
from .preview import PreviewQuit
from .probes import ProbeKernels
from .progress import Progress
from .provenance import code_version
from .volume import VolumeMeasure


class _Timing:
    """Wall and CPU time of a run: set-up and compilation (to the end of the first step), then the
    loop (the process's CPU time too: less disturbed by other jobs)."""

    def __init__(self):
        self.t_start = time.perf_counter()
        self.compile_s = 0.0
        self.t_loop = self.cpu_loop = None
        self.t_end = self.cpu_end = None

    def set_up_done(self):
        self.compile_s = time.perf_counter() - self.t_start

    def first_step_done(self, step_s):
        self.compile_s += step_s
        self.t_loop, self.cpu_loop = time.perf_counter(), time.process_time()

    def stop(self):
        self.t_end, self.cpu_end = time.perf_counter(), time.process_time()

    def loop_seconds(self):
        if self.t_loop is None:
            return 0.0
        return (self.t_end or time.perf_counter()) - self.t_loop

    def cpu_seconds(self):
        if self.t_loop is None:
            return 0.0
        return (self.cpu_end or time.process_time()) - self.cpu_loop


#: how an exception ends a run: (status, does the run get a final checkpoint)
_ENDINGS = (
    ((SimulationError, GuardStop), "failed", True),
    (PreviewQuit, "stopped", False),
    (KeyboardInterrupt, "interrupted", True),
)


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
        self.outputs = []  # what the loop writes when due (outputs.py), in order
        self.pressure_average = None
        self.timing = _Timing()
        self.volume = VolumeMeasure(sim)  # the interior fluid's mean n*/n⁰ at the first and last step
        self._earlier = dict(compile_seconds=0.0, run_seconds=0.0, steps_timed=0, frame_seconds=0.0, restarts=0)
        self._resumed = {}  # frames and the VTU series of the run a restart goes on with

    @property
    def max_courant(self):
        return self.guards.max_courant

    def _output(self, kind):
        return next((o for o in self.outputs if isinstance(o, kind)), None)

    @property
    def frames(self):
        """Movie frames written (over restarts too)."""
        out = self._output(Frames)
        return out.count if out is not None else int(self._resumed.get("frames", 0))

    @property
    def frame_seconds(self):
        out = self._output(Frames)
        return out.seconds if out is not None else 0.0

    def _say(self, line, stream=None):
        stream = stream or sys.stdout
        if self.bar is not None and self.bar.tty:
            self.bar.say(line)
        else:
            print(line, file=stream, flush=True)

    def _say_err(self, line):
        self._say(line, sys.stderr)

    def _say_view(self, line):
        """Which renderer draws the frames, and notes on what they leave out (not with quiet)."""
        if not self.quiet:
            self._say(line)

    def record_probes(self):
        """A row of probes.csv per case now; returns the values (per case, a list)."""
        return self.probe_table.write_row()

    # ---------------------------------------------------------------- the loop
    def run(self, end_time=None):
        """Run every case to ``end_time`` (default: the scenes' own); returns the summaries."""
        sim = self.sim
        end_time = float(end_time if end_time is not None else max(float(s.p.end_time) for s in sim.scenes))
        n_steps = int(round(end_time / sim.dt))
        k0 = self._set_up(n_steps)
        error = None
        restore_sigint = self._defer_sigint()
        try:
            self._add_outputs(n_steps)
            self._begin(k0, n_steps)
            for k in range(k0 + 1, n_steps + 1):
                self._step(k, first=k == k0 + 1)
                for out in self.outputs:
                    if out.due(k):
                        out.write(k)
                if self._interrupted:
                    raise KeyboardInterrupt
            self.status = "completed"
            self._final_checkpoint()  # a run that ended too early can go on
        except (Exception, KeyboardInterrupt) as e:
            error = self._ended_by(e)
        finally:
            self.timing.stop()
            restore_sigint()
            for out in self.outputs:
                out.close()
            self.bar = None
        self._write_summaries(n_steps)
        if error is not None:
            raise error
        return self.summaries

    _interrupted = False

    def _probe_every(self):
        return max(1, int(round(float(self.sim.p.probe_interval) / self.sim.dt)))

    def _frame_every(self):
        return max(1, int(round(self.frame_interval / self.sim.dt)))

    def _averages(self):
        """The sensors with a time window, and the pressure average of the frames (``pressure_average``)."""
        sim, frame_every = self.sim, self._frame_every()
        windowed = []
        for plist in self.probes:
            for pr in plist:
                steps = pr.steps_before_record(sim.dt) if hasattr(pr, "steps_before_record") else 0
                if steps > 0:
                    pr.window_steps = steps
                    windowed.append(pr)
        k_avg = int(sim.p.get("pressure_average", 0) or 0)
        drawn = self.movie_path or self.preview or self.vtu_every or self.npz_every
        self.pressure_average = PressureAverage(sim, min(k_avg, frame_every)) if k_avg > 0 and drawn else None
        return windowed

    def _set_up(self, n_steps):
        """Output folders, the averages, the state of a restarted run, probes.csv and the outputs
        before it (guards, sensor windows, pressure average); returns the step to go on from."""
        sim = self.sim
        for d in self.out_dirs:
            os.makedirs(d, exist_ok=True)
        self.timing = _Timing()
        self._windowed = self._averages()
        k0 = self._restore(self.resume[1], self.resume[2]) if self.resume is not None else 0
        self.probe_table = ProbeTable(
            sim, self.probes, self.out_dirs, self._probe_every(), n_steps, self.guards, self._resumed.get("probe_rows")
        )
        self.probe_table.record, self.probe_table.poll = self.record_probes, self.poll
        self.outputs = [GuardCheck(self.guards), SensorWindows(self._windowed, self._probe_every(), n_steps)]
        if self.pressure_average is not None:
            self.outputs.append(PressureSamples(self.pressure_average, self._frame_every()))
        self.outputs.append(self.probe_table)
        return k0

    def _add_outputs(self, n_steps):
        """The outputs after probes.csv, in the order the loop writes them (each appended as it is
        made, so that whatever was opened is closed however the set-up ends): frames, snapshots, the
        frame's pressure read, the volume at the first step, checkpoints."""
        sim, probe_every, frame_every = self.sim, self._probe_every(), self._frame_every()
        outs = self.outputs
        fields = FrameFields(sim, frame_every, self.pressure_average)
        if self.movie_path or self.preview:
            outs.append(
                Frames(
                    sim,
                    fields,
                    frame_every,
                    movie_path=self.movie_path,
                    fps=self.fps,
                    resolution=self.resolution,
                    color=self.color,
                    preview=self.preview,
                    preview_size=self.preview_size,
                    region=self.region,
                    view3d=self.view3d,
                    say=self._say_view,
                    frames=self._resumed.get("frames", 0),
                )
            )
        if self.vtu_every or self.npz_every:
            outs.append(
                Snapshots(
                    sim,
                    fields,
                    self.out_dirs[0],
                    frame_every,
                    self.vtu_every,
                    self.npz_every,
                    vtu_entries=self._resumed.get("vtu_entries"),
                )
            )
        outs.append(fields)
        outs.append(self.volume)
        if self.checkpoint_interval > 0:  # at probe records, where the sensors' windows are empty
            every = probe_every * max(1, int(round(self.checkpoint_interval / sim.dt / probe_every)))
            outs.append(Checkpoints(every, n_steps, self.write_checkpoint))

    def _begin(self, k0, n_steps):
        """The checks before the first step, the outputs' records at t = 0 (not on a restart), the
        progress bar."""
        warnings, errors = start_check(self.sim)
        for w in warnings:
            self.guards.warn("start", w)
        if errors:
            raise GuardStop(errors[0])
        if k0 == 0:
            for out in self.outputs:
                out.start()
        self.timing.set_up_done()
        if self.progress:
            self.bar = Progress(self.sim, n_steps)
            self.bar.restart(k0)
            self.outputs.append(self.bar)

    def _write_summaries(self, n_steps):
        """summary.json of each case, with its probes' and scene's analyses (``_finalize``)."""
        self.volume_at_end = self.volume.measure() if self.sim.steps else None
        frames = self._output(Frames)
        loop_s = max(self.timing.loop_seconds() - (frames.paused_seconds if frames else 0.0), 0.0)
        self.summaries = self._summaries(self.timing.compile_s, loop_s, n_steps, self.timing.cpu_seconds())
        for c, d in enumerate(self.out_dirs):
            self._finalize(self.sim.scenes[c], self.summaries[c], os.path.join(d, "probes.csv"), self.probes[c])
            write_json_atomic(os.path.join(d, "summary.json"), self.summaries[c])

    def _step(self, k, first=False):
        """One time step and its solver record; the first one compiles the kernels (timed apart)."""
        t0 = time.perf_counter()
        self.sim.step()
        if first:
            self.timing.first_step_done(time.perf_counter() - t0)
            if self.bar:
                self.bar.restart(k)
        self.iterations.append(self.sim.last_iterations)
        self.residuals.append(self.sim.last_residual)

    def _ended_by(self, e):
        """Status and message of a run that an exception ended, and its final checkpoint where it can
        go on; returns the exception to raise again (a bug's), else None."""
        ending = next(((status, goes_on) for kinds, status, goes_on in _ENDINGS if isinstance(e, kinds)), None)
        if ending is None:
            self.status, self.message = "error", f"{type(e).__name__}: {e}"
            return e
        status, goes_on = ending
        self.status = status
        self.message = {
            "stopped": f"quit from the preview window at t = {self.sim.t:.4g} s",
            "interrupted": "stopped by the user (Ctrl-C)",
        }.get(status, str(e))
        if goes_on:
            self._final_checkpoint()
        return None

    # ---------------------------------------------------------------- checkpoints
    def _runner_meta(self):
        t, e = self.timing, self._earlier
        snapshots = self._output(Snapshots)
        return dict(
            cases=[getattr(s, "source", None) for s in self.sim.scenes],
            case_dirs=[os.path.abspath(d) for d in self.out_dirs],
            code=code_version(),
            probe_rows=self.probe_table.rows(),
            frames=self.frames,
            movie=os.path.abspath(self.movie_path) if self.movie_path else None,
            vtu_entries=snapshots.vtu_entries() if snapshots is not None else [],
            guards=self.guards.state(),
            outputs=self.output_options(),
            volume_start=self.volume.at_start,
            timings=dict(
                compile_seconds=e["compile_seconds"] + t.compile_s,
                run_seconds=e["run_seconds"] + t.loop_seconds(),
                run_cpu_seconds=e.get("run_cpu_seconds", 0.0) + t.cpu_seconds(),
                steps_timed=e["steps_timed"] + max(len(self.iterations) - e.get("steps_before", 0) - 1, 0),
                frame_seconds=e["frame_seconds"] + self.frame_seconds,
                restarts=e["restarts"],
            ),
        )

    def output_options(self):
        """The run's output options, in the command line's names (a restart takes them up: cli.py)."""
        return dict(
            fps=self.fps,
            frame_interval=self.frame_interval,
            movie_size=list(self.resolution) if self.resolution else None,
            color=self.color,
            view_region=self.region,
            view3d=self.view3d,
            vtu=self.vtu_every,
            npz=self.npz_every,
            checkpoint_interval=self.checkpoint_interval if self.checkpoint_interval >= 0 else None,
        )

    def write_checkpoint(self):
        """Write a checkpoint of the run now (``checkpoint.write``) into the first case's folder."""
        from . import checkpoint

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
        path = checkpoint.write(self.out_dirs[0], self.sim, self._runner_meta(), extra)
        self.checkpoints.append(path)
        return path

    def _final_checkpoint(self):
        """The state where the run ended or stopped (the run can be looked at or gone on with)."""
        if self.checkpoint_interval < 0 or self.timing.t_loop is None or not self.sim.steps:
            return
        try:
            self.write_checkpoint()
        except OSError as e:  # never hide the reason the run stopped behind a failed write
            self._say_err(f"warning: the final checkpoint could not be written ({e})")

    def _restore(self, meta, arrays):
        """Runner state from a checkpoint (the Simulation's was restored by checkpoint.resume)."""
        self.iterations = [row for row in arrays["iterations"]]
        self.residuals = [row for row in arrays["residuals"]]
        self.guards.restore(meta["guards"])
        tm = meta["timings"]
        self._earlier = dict(tm, restarts=int(tm.get("restarts", 0)) + 1, steps_before=len(self.iterations))
        if meta.get("volume_start") is not None:
            self.volume.at_start = np.asarray(meta["volume_start"], float)
        self._resumed = dict(
            frames=int(meta["frames"]), probe_rows=meta["probe_rows"], vtu_entries=meta.get("vtu_entries")
        )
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
                **self.volume.summary(self.volume_at_end, c),
                "frames": self.frames if c == 0 else 0,
                "frame_seconds": round(frame_s, 4) if c == 0 else 0.0,
                "restarts": int(e["restarts"]),
                "checkpoints": [os.path.relpath(p, self.out_dirs[0]) for p in self.checkpoints] if c == 0 else [],
                "parameters": dict(s.p),
            }
            summary.update(s.info)
            out.append(summary)
        return out
