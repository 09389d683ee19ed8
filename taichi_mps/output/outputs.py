"""The outputs of a run, each on its own clock.

Every output answers ``due(k)`` (is step k one of its steps?), ``write(k)`` (write it now),
``start()`` (what it writes at t = 0, before the first step; not on a restart) and ``close()``
(finish its files: also after an error, a guard stop or Ctrl-C). The Runner steps the Simulation
and then writes each output that is due, in the order of its list: guards, sensor windows, the
pressure average, probes.csv, frames (movie and preview), snapshots (VTU/NPZ), the frame's pressure
read, the volume measure (volume.py), checkpoints, progress.
"""

import csv
import os
import time

import numpy as np


class Output:
    """Nothing at the start, due every step, nothing to close."""

    def start(self):
        pass

    def due(self, k):
        return True

    def write(self, k):
        pass

    def close(self):
        pass


class Every(Output):
    """Due every ``every`` steps."""

    every = 1

    def due(self, k):
        return k % self.every == 0


class GuardCheck(Output):
    """The guards after every step (guards.py): non-finite values, Courant number, solver."""

    def __init__(self, guards):
        self.guards = guards

    def write(self, k):
        self.guards.check_step()


class SensorWindows(Output):
    """A sensor with a time window samples each of the steps its window reaches back over before a
    record of probes.csv."""

    def __init__(self, windowed, probe_every, n_steps):
        self.windowed, self.probe_every, self.n_steps = windowed, probe_every, n_steps

    def due(self, k):
        return bool(self.windowed)

    def write(self, k):
        to_record = min(-k % self.probe_every, self.n_steps - k)
        for pr in self.windowed:
            if pr.window_steps > self.probe_every or to_record < pr.window_steps:
                pr.sample()


class PressureSamples(Output):
    """``pressure_average`` = K: the pressure of the K steps before each frame is summed
    (averaging.py)."""

    def __init__(self, average, frame_every):
        self.average, self.frame_every = average, frame_every

    def due(self, k):
        return -k % self.frame_every < self.average.steps

    def write(self, k):
        self.average.add()


class ProbeTable(Output):
    """probes.csv of each case: a row every probe interval and at the last step, a complete line at a
    time. On a restart each file is cut back to the rows the checkpoint had written (a run that went
    on past its last checkpoint wrote more) and continued. At each row the guards count the particles
    lost, and ``poll(sim)`` (a sweep worker's hook) is called."""

    def __init__(self, sim, probes, out_dirs, every, n_steps, guards, rows=None):
        self.sim, self.probes, self.every, self.n_steps, self.guards = sim, probes, every, n_steps, guards
        self.record = self.write_row  # the Runner puts its own record_probes here (tests wrap it)
        self.poll = None
        self.files, self.writers = [], []
        for c, d in enumerate(out_dirs):
            path = os.path.join(d, "probes.csv")
            if rows is not None:
                with open(path, "r+b") as f:
                    f.truncate(int(rows[c]))
            f = open(path, "a" if rows is not None else "w", newline="", buffering=1)
            w = csv.writer(f)
            if rows is None:
                w.writerow(["t"] + [name for pr in probes[c] for name in pr.columns])
            self.files.append(f)
            self.writers.append(w)

    def write_row(self):
        """Measure every probe (a probe shared by several cases once) and write a row per case."""
        values = [[] for _ in range(self.sim.n_cases)]
        done = {}
        for c in range(self.sim.n_cases):
            for pr in self.probes[c]:
                key = getattr(pr, "shared_key", id(pr))
                if key not in done:
                    done[key] = pr.measure()
                values[c].extend(done[key][c].tolist())
        for c, w in enumerate(self.writers):
            w.writerow([f"{self.sim.t:.6g}"] + [f"{v:.6g}" for v in values[c]])
        return values

    def start(self):
        self.record()

    def due(self, k):
        return k % self.every == 0 or k == self.n_steps

    def write(self, k):
        self.guards.lost_check(self.sim.lost())
        self.record()
        if self.poll is not None:
            self.poll(self.sim)

    def rows(self):
        """Bytes written to each file (a checkpoint's place to cut back to)."""
        for f in self.files:
            if not f.closed:
                f.flush()
        return [os.path.getsize(f.name) if f.closed else f.tell() for f in self.files]

    def close(self):
        for f in self.files:
            f.close()


class FrameFields(Every):
    """Case 0's fields for a frame and its snapshots, each read from the device once a step and shared
    by the movie and the snapshots; the pressure is the mean of the last K steps with
    ``pressure_average`` = K. As an output (after those two) it reads the mean at every frame, drawn
    or not, so each frame's mean starts afresh."""

    READS = dict(
        position=lambda sim: sim.positions(case=0),
        velocity=lambda sim: sim.velocities(case=0),
        number_density=lambda sim: sim.number_density(case=0),
        type=lambda sim: sim.kinds(case=0),
        free_surface=lambda sim: sim.free_surface(case=0),
    )

    def __init__(self, sim, every, average=None):
        self.sim, self.every, self.average = sim, every, average
        self._step, self._read = None, {}

    def due(self, k):
        return self.average is not None and k % self.every == 0

    def write(self, k):
        self.pressure()

    def get(self, name):
        """The field ``name`` (a key of READS, or "pressure") of case 0 at the current step."""
        if self._step != self.sim.steps:
            self._step, self._read = self.sim.steps, {}
        if name not in self._read:
            if name != "pressure":
                self._read[name] = self.READS[name](self.sim)
            elif self.average is None:
                self._read[name] = self.sim.pressures(case=0)
            else:
                self._read[name] = self.average.read(case=0)
        return self._read[name]

    def pressure(self):
        return self.get("pressure")


class Frames(Every):
    """Movie frames and the preview window: case 0 drawn every frame interval and added to the movie
    (movie.py) and shown in the preview (preview.py); which renderer draws them, and how large, is
    frames.py's choice (the preview first: in 3D it takes GGUI's one window, the movie the projection)."""

    def __init__(self, sim, fields, every, movie_path=None, fps=30, resolution=None, color="pressure", preview=None,
                 preview_size=None, region="water", view3d="auto", say=print, frames=0):  # fmt: skip
        from .frames import movie_renderer, preview_window
        from .preview import Preview

        self.sim, self.fields, self.every = sim, fields, every
        self.count = int(frames)  # movie frames written, over restarts too
        self.seconds = 0.0  # wall time spent drawing and encoding
        self.movie = self.preview = self.renderer = None
        view = dict(region=region, color=color, view3d=view3d, say=say)
        if preview:
            self.preview = preview if isinstance(preview, Preview) else preview_window(sim, preview_size, **view)
        # a Preview passed in without a renderer of its own shows the movie's frames
        if movie_path or (self.preview is not None and self.preview.renderer is None):
            self.renderer = movie_renderer(sim, resolution, **view)
        if movie_path:
            from .movie import MovieWriter

            self.movie = MovieWriter(movie_path, fps=fps)

    def start(self):
        self.write(0)

    def write(self, k):
        t0 = time.perf_counter()
        sim = self.sim
        get = self.fields.get
        snapshot = (
            get("position"),
            get("type"),
            {"pressure": get("pressure"), "speed": np.linalg.norm(get("velocity"), axis=1)},
        )
        img = self.renderer.render(*snapshot, sim.t) if self.renderer is not None else None
        if self.movie is not None:
            self.movie.add(img)
            self.count += 1
        self.seconds += time.perf_counter() - t0
        if self.preview is not None and self.preview.renderer is None:
            self.preview.show(img, sim.t)
        elif self.preview is not None:
            self.preview.draw(*snapshot, sim.t)

    @property
    def paused_seconds(self):
        return self.preview.paused_seconds if self.preview is not None else 0.0

    def close(self):
        if self.movie is not None:
            self.movie.close()
        if self.preview is not None:
            self.preview.close()
        if self.renderer is not None:
            self.renderer.close()


class Snapshots(Output):
    """Case 0's particles every ``vtu_every`` frames as VTU with a ParaView .pvd index, every
    ``npz_every`` frames as .npz (export.py); a restart goes on with the series (``vtu_entries``)."""

    def __init__(self, sim, fields, out_dir, frame_every, vtu_every=0, npz_every=0, vtu_entries=None):
        self.sim, self.fields, self.out_dir, self.frame_every = sim, fields, out_dir, frame_every
        self.vtu_every, self.npz_every = int(vtu_every), int(npz_every)
        self.vtu = None
        if vtu_entries and self.vtu_every:
            self._open_vtu().entries = [tuple(e) for e in vtu_entries]

    def _open_vtu(self):
        from .export import VTUSeriesWriter

        if self.vtu is None:
            self.vtu = VTUSeriesWriter(os.path.join(self.out_dir, "vtu"), self.sim.scenes[0].name)
        return self.vtu

    def _wanted(self, index):
        return (self.vtu_every and index % self.vtu_every == 0, self.npz_every and index % self.npz_every == 0)

    def start(self):
        self.write(0)

    def due(self, k):
        return k % self.frame_every == 0 and any(self._wanted(k // self.frame_every))

    def write(self, k):
        index = k // self.frame_every
        vtu, npz = self._wanted(index)
        sim = self.sim
        names = ("position", "velocity", "pressure", "number_density", "type", "free_surface")
        fields = {name: self.fields.get(name) for name in names}
        if vtu:
            self._open_vtu().write(sim.t, fields["position"], {k: v for k, v in fields.items() if k != "position"})
        if npz:
            from .export import write_npz

            os.makedirs(os.path.join(self.out_dir, "npz"), exist_ok=True)
            write_npz(os.path.join(self.out_dir, "npz", f"{sim.scenes[0].name}_{index:05d}.npz"), sim.t, **fields)

    def vtu_entries(self):
        return self.vtu.entries if self.vtu is not None else []

    def close(self):
        if self.vtu is not None:
            self.vtu.close()


class Checkpoints(Every):
    """A checkpoint every ``every`` steps (checkpoint.py), never at the last step (the Runner writes
    the final one where the run ends or stops)."""

    def __init__(self, every, n_steps, write):
        self.every, self.n_steps, self._write = every, n_steps, write

    def due(self, k):
        return k % self.every == 0 and k < self.n_steps

    def write(self, k):
        self._write()
