"""The sweep's task body, run in a Dask worker process: one task a batch of cases (:func:`run_batch`)
or one call (:func:`run_call`).

Tasks of one process never overlap (Taichi has one runtime a process): a worker should have one
thread (``dask worker ADDRESS --nthreads 1 --nworkers N``); one with more threads runs its tasks one
after another and solves each batch's cases on all its threads. On the embedded cluster, the task
left running last solves its batch's cases on every cpu thread (the other workers' cores are idle by
then): an ``Event`` that the client sets when one task is left, read by the task every second
(:class:`Poll`). A task reports its simulated time to the client as worker events on :data:`TOPIC`.
"""

import hashlib
import os
import tempfile
import threading
import time

from ... import scenes
from ...core.scene import load_scene, scene_path
from ...core.simulation import Simulation
from ...output.runner import Runner

TOPIC = "taichi-mps-sweep"  # the workers' progress events
POLL_SECONDS = 1.0  # how often a task reports its simulated time and reads the idle-cores event
_PROCESS_LOCK = threading.Lock()  # one Taichi runtime a process: one task at a time


def scene_spec(scene):
    """How a task finds the scene on a worker: ("bundled", name) for a bundled scene, else ("file",
    absolute path, the file's text), the text written to a temporary file on a worker that lacks
    that file (another machine)."""
    path = os.path.abspath(scene_path(scene))
    for name, p in scenes.bundled().items():
        if os.path.abspath(p) == path:
            return ("bundled", name, None)
    with open(path, encoding="utf-8") as f:
        return ("file", path, f.read())


def batch_job(spec, batch, out_dir, arch, precision):
    """The job of one :func:`run_batch` task: the cases of ``batch`` of the scene ``spec``."""
    return dict(
        scene=spec,
        cases=[(c.folder, c.overrides) for c in batch],
        out_dir=out_dir,
        arch=arch,
        precision=precision,
        end_time=max(float(c.params["end_time"]) for c in batch),
    )


def _scene_file(spec):
    kind, ref, text = spec
    if kind == "bundled":
        return ref
    try:
        with open(ref, encoding="utf-8") as f:
            if f.read() == text:
                return ref
    except OSError:
        pass
    d = os.path.join(tempfile.gettempdir(), "taichi_mps_scenes", hashlib.sha1(text.encode()).hexdigest()[:16])
    os.makedirs(d, exist_ok=True)
    path = os.path.join(d, os.path.basename(ref))
    if not os.path.isfile(path):
        tmp = f"{path}.{os.getpid()}.part"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    return path


def _case_dirs(out_dir, folders):
    """The case folders on this worker: under ``out_dir`` where it can be written (the same or a
    shared file system), else under a temporary folder (the client writes the files it gets back).
    A stale summary.json is removed first, so a run cut short never looks completed."""
    try:
        dirs = [os.path.join(out_dir, f) for f in folders]
        for d in dirs:
            os.makedirs(d, exist_ok=True)
    except OSError:
        root = tempfile.mkdtemp(prefix="taichi_mps_sweep_")
        dirs = [os.path.join(root, f) for f in folders]
        for d in dirs:
            os.makedirs(d, exist_ok=True)
    for d in dirs:
        try:
            os.remove(os.path.join(d, "summary.json"))
        except FileNotFoundError:
            pass
    return dirs


class Poll:
    """The Runner's poll of a task (every probe interval; acts every ``interval`` wall seconds):
    reports the simulated time to the client (a worker event), and once ``is_last()`` says this task is
    the only one left, switches the batch's pressure solves to every cpu thread (the same arithmetic
    a case, so the same results). ``is_last``: a callable, or None (never)."""

    def __init__(self, report=None, is_last=None, interval=POLL_SECONDS):
        self.report, self.is_last, self.interval = report, is_last, float(interval)
        self.last = -float("inf")
        self.all_threads_from = None  # simulated time of the switch (None: no switch)

    def __call__(self, sim):
        now = time.perf_counter()
        if now - self.last < self.interval:
            return
        self.last = now
        if self.report is not None:
            self.report(sim.t)
        solver = sim.solver  # the batched Eisenstat solve (mic, ssor) is the one with threads
        if (
            self.is_last is not None
            and self.all_threads_from is None
            and sim.n_cases > 1
            and getattr(solver, "variant", None) == "eisenstat"
            and solver.parallel_cases is False
            and self.is_last()
        ):
            solver.parallel_cases = True
            self.all_threads_from = sim.t


def run_cases(case_scenes, dirs, arch="cpu", precision=None, poll=None, parallel_solves=True):
    """The cases ``case_scenes`` batched in one Simulation in this process, each writing its folder of
    ``dirs``; returns (summaries, timing dict). Timing: wall seconds of the whole batch (set-up,
    compile and time loop) and of the time loop alone. ``poll``: the Runner's hook, called with the
    Simulation every probe interval."""
    t0 = time.perf_counter()
    sim = Simulation(case_scenes, arch=arch, precision=precision, parallel_solves=parallel_solves)
    runner = Runner(sim, dirs, quiet=True)
    runner.poll = poll
    summaries = runner.run()
    end_time = float(case_scenes[0].p.end_time)
    timing = {
        "mode": "batched",
        "cases": len(case_scenes),
        "workers": 1,
        "arch": sim.arch,
        "precision": sim.precision,
        "wall_seconds": round(time.perf_counter() - t0, 3),
        "loop_seconds": round(summaries[0]["run_seconds"], 3),
        "compile_seconds": round(summaries[0]["compile_seconds"], 3),
        "end_time": end_time,
        "steps": int(round(end_time / float(case_scenes[0].p.dt))),
    }
    return summaries, timing


def run_batch(job):
    """One Dask task: the batch ``job["cases"]`` ([(folder, overrides)]) of the scene ``job["scene"]``
    (:func:`scene_spec`) run in this process (:func:`run_cases`). Returns the folders' files
    (summary.json, probes.csv as text), the timing and this worker's address."""
    try:
        from distributed import Event, get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        worker = None
    report = is_last = None
    nthreads = 1
    if worker is not None:
        key, end = job["key"], job["end_time"]

        def report(t):
            worker.log_event(TOPIC, {"key": key, "t": float(t), "end": end})

        nthreads = int(getattr(getattr(worker, "state", worker), "nthreads", 1) or 1)
        if job.get("idle_event"):
            event = Event(job["idle_event"])
            is_last = event.is_set
    folders = [f for f, _ in job["cases"]]
    with _PROCESS_LOCK:
        scene = _scene_file(job["scene"])
        dirs = _case_dirs(job["out_dir"], folders)
        batch = [load_scene(scene, ov) for _, ov in job["cases"]]
        poll = Poll(report, is_last)
        _, timing = run_cases(
            batch, dirs, arch=job["arch"], precision=job["precision"], poll=poll, parallel_solves=nthreads > 1
        )
    files = {}
    for folder, d in zip(folders, dirs):
        files[folder] = {}
        for name in ("summary.json", "probes.csv"):
            try:
                with open(os.path.join(d, name), encoding="utf-8") as f:
                    files[folder][name] = f.read()
            except OSError:
                pass
    timing["all_threads_from_t"] = poll.all_threads_from
    timing["worker"] = getattr(worker, "address", None)
    timing["pid"] = os.getpid()
    timing["malloc_trim_threshold"] = os.environ.get("MALLOC_TRIM_THRESHOLD_")  # see engine.worker_environ()
    return {"files": files, "timing": timing}


def run_call(job):
    """One Dask task of :func:`taichi_mps.studies.sweep.engine.run_calls`: ``job["fn"](*job["args"],
    **job["kwargs"])`` in this process (a run that samples every step itself, e.g. the still tank)."""
    with _PROCESS_LOCK:
        return job["fn"](*job["args"], **job["kwargs"])
