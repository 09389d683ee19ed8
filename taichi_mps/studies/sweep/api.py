"""The sweep from Python, as the command and the studies built on it run it: :class:`SweepRun` (the
cases of one scene on Dask, resumable), :func:`run_grid` (a grid of a scene's parameters) and
:func:`run_calls` (runs that are not cases of a scene, :mod:`.engine`)."""

import json
import os

from .cases import build_cases, completed, make_batches, make_cases, scene_name
from .engine import Engine, resolve_workers, run_calls
from .worker import batch_job, scene_spec

__all__ = ["SweepRun", "run_grid", "run_calls"]


class SweepRun:
    """The cases of a sweep run on Dask, as the command and the studies built on it (validation,
    benchmarks/tradeoff.py) run them: ``SweepRun(scene, cases, out_dir)`` with ``cases`` built
    (:func:`taichi_mps.studies.sweep.cases.build_cases`); :meth:`resume` takes the completed ones on
    disk, :meth:`run` the rest. ``summaries``: folder -> summary.json (as a dict; an error entry for a
    task that failed), ``timings``: one per finished task, ``info``: scheduler, dashboard, slots, tasks."""

    def __init__(self, scene, cases, out_dir, arch="cpu", precision=None, batched=True):
        self.scene, self.cases, self.out_dir = scene, list(cases), os.path.abspath(out_dir)
        self.arch, self.precision, self.batched = arch, precision, batched
        self.summaries, self.timings = {}, []
        self.info = dict(scheduler="embedded", dashboard=None, slots=0, tasks=0)
        self.resumed = 0
        self.interrupted = False
        self.backend_error = None

    @property
    def mode(self):
        return "batched" if self.batched else "sequential"

    def case_dir(self, case):
        return os.path.join(self.out_dir, case.folder)

    def resume(self):
        """Take every case whose folder holds a completed run of the same parameters."""
        for c in self.cases:
            s = completed(c, self.out_dir)
            if s is not None:
                self.summaries[c.folder] = s
        self.resumed = len(self.summaries)
        return self.resumed

    def to_run(self):
        return [c for c in self.cases if c.folder not in self.summaries]

    def run(self, scheduler=None, workers=1, on_done=None, progress=None, say=None, retries=2):
        """Run the cases not yet done: on an embedded LocalCluster of ``workers`` processes, or the
        cluster at ``scheduler``; ``on_done()`` after every finished task, ``progress`` as
        :meth:`Engine.run` takes it. Ctrl-C ends it with ``interrupted`` set (completed cases stay).
        Raises EngineError when no cluster can be had."""
        to_run = self.to_run()
        if not to_run:
            return self
        os.makedirs(self.out_dir, exist_ok=True)
        engine = Engine(scheduler=scheduler, workers=workers, arch=self.arch)
        self.info["scheduler"] = scheduler or "embedded"
        try:
            batches = make_batches(to_run, engine.slots, self.batched)
            spec = scene_spec(self.scene)
            jobs = [(batch_job(spec, b, self.out_dir, self.arch, self.precision), len(b)) for b in batches]
            self.info.update(slots=engine.slots, tasks=len(jobs), dashboard=engine.dashboard)
            if say is not None:
                where = "an embedded LocalCluster" if engine.embedded else f"the cluster at {engine.address}"
                swept = ", ".join(dict.fromkeys(k for c in to_run for k in c.values)) or "no swept parameter"
                tasks = f"{len(jobs)} task{'s' if len(jobs) != 1 else ''}"
                say(
                    f"sweep: {len(to_run)} cases of {scene_name(self.scene)} ({swept}) in {tasks} ({self.mode}) "
                    f"on {where}, {engine.slots} worker{'s' if engine.slots != 1 else ''}"
                    + (f"; dashboard {engine.dashboard}" if engine.dashboard else "")
                )

            def finished(i, result, error):
                batch = batches[i]
                if result is not None:
                    self.timings.append(result["timing"])
                    for c in batch:
                        files = result["files"].get(c.folder, {})
                        _materialize(self.case_dir(c), files)
                        if "summary.json" in files:
                            self.summaries[c.folder] = json.loads(files["summary.json"])
                else:
                    if error and error.startswith("BackendError"):
                        self.backend_error = error.split(": ", 1)[-1]
                    for c in batch:
                        self.summaries[c.folder] = {"status": "error", "message": error, "sweep_error": True}
                if on_done is not None:
                    on_done()

            engine.run(jobs, finished, progress=progress, retries=retries)
        except KeyboardInterrupt:
            self.interrupted = True
        finally:
            engine.close()
        for c in to_run:  # a case that ended on its worker as the sweep was stopped
            if c.folder not in self.summaries or self.summaries[c.folder].get("sweep_error"):
                s = completed(c, self.out_dir)
                if s is not None:
                    self.summaries[c.folder] = s
        return self

    def timing(self, wall):
        """The sweep's timing dict (wall: seconds since it started)."""
        t = _merge_timings(self.timings, wall, len(self.cases), self.info["slots"], self.info["tasks"], self.mode)
        t.setdefault("arch", self.arch)
        return t

    def results(self):
        """[(case, its folder, its summary or None)] in grid order."""
        return [(c, self.case_dir(c), self.summaries.get(c.folder)) for c in self.cases]


def run_grid(scene, grid=None, sets=None, cases=None, out_dir=None, workers="auto", **kw):
    """A sweep from Python (the studies built on it): the cartesian product of ``grid`` ({name:
    [values]}) over ``sets`` ({name: value}), or the given ``cases``, of ``scene`` (a bundled name or
    a file) into ``out_dir``, on an embedded cluster of ``workers`` processes (auto: one a core, at
    most one a case); ``kw``: arch, precision, batched (SweepRun), scheduler, resume. Returns the
    SweepRun. Raises SceneError on a bad case, EngineError when no cluster can be had."""
    scheduler, resume = kw.pop("scheduler", None), kw.pop("resume", False)
    if cases is None:
        cases = make_cases(dict(grid or {}), dict(sets or {}))
    build_cases(scene, cases)
    run = SweepRun(scene, cases, out_dir, **kw)
    if resume:
        run.resume()
    n = resolve_workers(workers, run.arch, len(run.to_run()) or 1) if scheduler is None else None
    return run.run(scheduler=scheduler, workers=n)


def _merge_timings(timings, wall, cases, workers, tasks, mode):
    """The sweep's timing dict from its tasks' (:func:`.worker.run_cases`'s, one a task)."""
    t0 = dict(timings[0]) if timings else {}
    for k in ("all_threads_from_t", "worker", "pid", "malloc_trim_threshold"):
        t0.pop(k, None)
    t0.update(
        mode=mode,
        cases=cases,
        workers=workers,
        tasks=tasks,
        wall_seconds=round(wall, 3),
        loop_seconds=round(max((t["loop_seconds"] for t in timings), default=0.0), 3),
        compile_seconds=round(max((t["compile_seconds"] for t in timings), default=0.0), 3),
        worker_wall_seconds=[t["wall_seconds"] for t in timings],
        worker_all_threads_from_t=[t.get("all_threads_from_t") for t in timings],
        task_workers=[t.get("worker") for t in timings],
        task_malloc_trim_threshold=[t.get("malloc_trim_threshold") for t in timings],
    )
    return t0


def _materialize(d, files):
    """Write a finished case's files (as the task sent them) into its folder here, atomically, where
    they are not already there (a worker on another machine, or a temporary folder)."""
    os.makedirs(d, exist_ok=True)
    for name in ("probes.csv", "summary.json"):  # the summary last: it marks the case completed
        if name not in files:
            continue
        path = os.path.join(d, name)
        try:
            with open(path, encoding="utf-8") as f:
                if f.read() == files[name]:
                    continue
        except OSError:
            pass
        tmp = path + ".part"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(files[name])
        os.replace(tmp, path)
