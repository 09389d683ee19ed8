"""The sweep's engine on Dask (``dask[distributed]``): an embedded ``LocalCluster`` (one worker process a
cpu core, one thread each; one worker with ``GPU=1`` on a GPU backend) or a running cluster
(``--scheduler tcp://HOST:PORT``); one task a batch of cases (:func:`run_batch`); every finished
task's case folders written on the client's side too; progress from the workers' events.

A task runs its batch with :func:`taichi_mps.studies.sweep.run_sweep` in the worker process. Tasks of
one process never overlap (Taichi has one runtime a process): a worker should have one thread
(``dask worker ADDRESS --nthreads 1 --nworkers N``); one with more threads runs its tasks one after
another and solves each batch's cases on all its threads. On the embedded cluster, the task left
running last solves its batch's cases on every cpu thread (the other workers' cores are idle by
then): an ``Event`` that the client sets when one task is left, read by the task every second.
"""

import hashlib
import importlib.util
import logging
import os
import sys
import tempfile
import threading
import time
import uuid

TOPIC = "taichi-mps-sweep"  # the workers' progress events
POLL_SECONDS = 1.0  # how often a task reports its simulated time and reads the idle-cores event
_PROCESS_LOCK = threading.Lock()  # one Taichi runtime a process: one task at a time
# The embedded cluster's own periodic work, slowed: the workers' statistical profiler (a stack sample
# every 10 ms), every process's event-loop tick (20 ms) and system monitor (0.5 s). Whatever it burns
# is taken from time loops that fill every core (benchmarks/dask_background.py); given up are the
# dashboard's profile and its finer system plots (docs/sweeps.md).
QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


class EngineError(RuntimeError):
    """The cluster cannot run the sweep (no scheduler, no worker, no GPU worker); one line."""


# ------------------------------------------------------------------ the worker's side


def scene_spec(scene):
    """How a task finds the scene on a worker: ("bundled", name) for a bundled scene, else ("file",
    absolute path, the file's text), the text written to a temporary file on a worker that lacks
    that file (another machine)."""
    from .. import scenes
    from ..core.scene import scene_path

    path = os.path.abspath(scene_path(scene))
    for name, p in scenes.bundled().items():
        if os.path.abspath(p) == path:
            return ("bundled", name, None)
    with open(path, encoding="utf-8") as f:
        return ("file", path, f.read())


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


def run_batch(job):
    """One Dask task: the batch ``job["cases"]`` ([(folder, overrides)]) of the scene ``job["scene"]``
    (:func:`scene_spec`) run in this process. Returns the folders' files (summary.json, probes.csv as
    text), the timing of :func:`taichi_mps.studies.sweep.run_sweep` and this worker's address."""
    from ..core.scene import load_scene
    from .sweep import run_sweep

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
        scenes = [load_scene(scene, ov) for _, ov in job["cases"]]
        poll = Poll(report, is_last)
        _, timing = run_sweep(
            scenes,
            dirs,
            batched=True,
            arch=job["arch"],
            precision=job["precision"],
            quiet=True,
            poll=poll,
            parallel_solves=nthreads > 1,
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
    timing["malloc_trim_threshold"] = os.environ.get("MALLOC_TRIM_THRESHOLD_")  # see worker_environ()
    return {"files": files, "timing": timing}


def run_call(job):
    """One Dask task of :func:`taichi_mps.studies.sweep.run_calls`: ``job["fn"](*job["args"],
    **job["kwargs"])`` in this process (a run that samples every step itself, e.g. the still tank)."""
    with _PROCESS_LOCK:
        return job["fn"](*job["args"], **job["kwargs"])


# ------------------------------------------------------------------ the client's side


def cpu_cores():
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_environ():
    """The environment Dask's nannies set before they start a worker, with ``MALLOC_TRIM_THRESHOLD_``
    unset (None: Dask's way). Dask sets it to 64 KiB so that workers hand freed memory back at once;
    glibc then trims the heap on the time loop's frees (docs/sweeps.md), and a sweep's memory is steady."""
    import dask

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    env["MALLOC_TRIM_THRESHOLD_"] = None
    return env


def trim_note(timing):
    """One line for a sweep whose tasks ran on workers with ``MALLOC_TRIM_THRESHOLD_`` set (a cluster's
    nannies at Dask's defaults), saying how to start them without it; None when none did."""
    values = sorted({v for v in timing.get("task_malloc_trim_threshold") or [] if v is not None})
    if not values:
        return None
    return (
        f"note: tasks ran on workers with MALLOC_TRIM_THRESHOLD_={', '.join(values)} (Dask's nanny default), "
        "which slows the time loops; start the workers with "
        "DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON=\"{'MALLOC_TRIM_THRESHOLD_': None}\" (docs/sweeps.md)"
    )


def has_dashboard():
    return importlib.util.find_spec("bokeh") is not None


class Engine:
    """A Dask client: ``Engine(scheduler=None, workers=N, arch=...)`` starts an embedded LocalCluster
    of N worker processes (one thread each; one GPU worker on a GPU backend), ``scheduler=ADDRESS``
    connects to a running cluster. ``slots``: how many tasks run at once (worker processes; on a GPU
    backend those that offer the GPU resource). ``dask_defaults``: the embedded cluster at Dask's own
    settings, not :data:`QUIET_CLUSTER` and :func:`worker_environ` (for benchmarks/dask_background.py).
    Use as a context manager (closes the cluster)."""

    def __init__(self, scheduler=None, workers=1, arch="cpu", connect_timeout=30, dask_defaults=False):
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise EngineError("the sweep runs on Dask: pip install 'dask[distributed]'") from None
        self.gpu = arch != "cpu"
        self.cluster = None
        self.embedded = scheduler is None
        if scheduler is None:
            tuned = {} if dask_defaults else {**QUIET_CLUSTER, "distributed.nanny.pre-spawn-environ": worker_environ()}
            with dask.config.set(tuned):
                self.cluster = LocalCluster(
                    n_workers=1 if self.gpu else max(1, int(workers)),
                    threads_per_worker=1,
                    processes=True,
                    memory_limit=0,
                    silence_logs=logging.ERROR,
                    dashboard_address=":8787" if has_dashboard() else None,
                    resources={"GPU": 1} if self.gpu else None,
                )
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as e:
                raise EngineError(f"--scheduler {scheduler}: cannot connect ({type(e).__name__}: {e})") from None
            try:
                self.client.wait_for_workers(1, timeout=connect_timeout)
            except (OSError, TimeoutError):
                self.close()
                raise EngineError(
                    f"--scheduler {scheduler}: no worker joined within {connect_timeout} s "
                    "(start them with: dask worker ADDRESS --nthreads 1 --nworkers N)"
                ) from None
        info = self.client.scheduler_info(n_workers=-1) if _takes_n_workers(self.client) else None
        info = info or self.client.scheduler_info()
        workers_info = info.get("workers", {})
        if self.gpu:
            self.slots = sum(1 for w in workers_info.values() if (w.get("resources") or {}).get("GPU", 0) >= 1)
            if self.slots == 0:
                self.close()
                raise EngineError(
                    f"--scheduler {scheduler}: no worker offers the GPU resource for --arch {arch}; "
                    "start them with: dask worker ADDRESS --nthreads 1 --resources GPU=1"
                )
        else:
            self.slots = max(1, len(workers_info))
        self.address = self.client.scheduler.address
        services = info.get("services", {})
        # the dashboard needs bokeh (its address answers without it, with no pages); the same
        # environment on every node is assumed
        shown = "dashboard" in services and has_dashboard()
        self.dashboard = self.client.dashboard_link if shown else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        try:
            self.client.close()
        except Exception:  # noqa: BLE001 - closing a client of a dead cluster may raise anything
            pass
        if self.cluster is not None:
            try:
                self.cluster.close()
            except Exception:  # noqa: BLE001
                pass
            self.cluster = None

    def run(self, jobs, on_done, progress=None, retries=2, task=run_batch):
        """Submit one task a job (``jobs``: [(job dict, n_cases)]; ``task(job)`` runs it, by default
        :func:`run_batch`), call ``on_done(index, result or None, error text or None)`` as each ends
        (in the order they end) and ``progress(done_cases, fraction, elapsed)`` about every second.
        Ctrl-C cancels what is left and re-raises."""
        from distributed import Event

        sweep_id = uuid.uuid4().hex[:8]
        # only run_batch reads the idle-cores event (Poll)
        idle = task is run_batch and self.embedded and not self.gpu
        idle_event = f"taichi-mps-sweep-{sweep_id}-last" if idle else None
        state = {}  # task key -> fraction of its simulated time done

        def on_event(event):
            _, msg = event
            if isinstance(msg, dict) and msg.get("key") in state and msg.get("end"):
                state[msg["key"]] = max(state[msg["key"]], min(1.0, float(msg["t"]) / float(msg["end"])))

        self.client.subscribe_topic(TOPIC, on_event)
        event = Event(idle_event, client=self.client) if idle_event else None
        if event is not None and len(jobs) <= 1:
            event.set()
        futures = {}
        sizes = {}
        t0 = time.perf_counter()
        try:
            for i, (job, n) in enumerate(jobs):
                key = f"taichi-mps-sweep-{sweep_id}-{i:03d}"
                job = dict(job, key=key, idle_event=idle_event)
                state[key] = 0.0
                sizes[key] = n
                fut = self.client.submit(
                    task, job, key=key, pure=False, retries=retries, resources={"GPU": 1} if self.gpu else None
                )
                futures[fut] = i
            pending = set(futures)
            total = sum(sizes.values())
            done_cases = 0
            last_progress = -float("inf")
            while pending:
                finished = [f for f in pending if f.done()]
                for f in finished:
                    pending.discard(f)
                    state[f.key] = 1.0
                    done_cases += sizes[f.key]
                    result, error = None, f.status
                    try:
                        if f.status == "finished":
                            result, error = f.result(), None
                        elif f.status == "error":
                            exc = f.exception()
                            error = f"{type(exc).__name__}: {exc}"
                    except Exception as e:  # noqa: BLE001 - the result or the error may fail to arrive
                        error = f"{f.status}: {type(e).__name__}: {e}"
                    on_done(futures[f], result, error)
                if event is not None and len(pending) == 1 and finished:
                    event.set()
                now = time.perf_counter()
                if progress is not None and (finished or now - last_progress >= 1.0):
                    frac = sum(sizes[k] * v for k, v in state.items()) / max(total, 1)
                    progress(done_cases, frac, now - t0)
                    last_progress = now
                if pending:
                    time.sleep(0.1)
        except KeyboardInterrupt:
            self.client.cancel(list(futures), force=True)
            raise
        finally:
            try:
                self.client.unsubscribe_topic(TOPIC)
            except Exception:  # noqa: BLE001
                pass


def _takes_n_workers(client):
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False


def say_progress(total, stream=None):
    """A progress callback: one line, rewritten in place on a terminal (else a line when a case ends
    and every 30 s): cases done / total, share of the simulated time, ETA."""
    stream = stream or sys.stderr
    tty = stream.isatty()
    last = {"done": -1, "t": -float("inf"), "width": 0}

    def progress(done, frac, elapsed):
        eta = elapsed * (1 - frac) / frac if frac > 0.01 else None
        line = f"sweep: {done}/{total} cases done, {100 * frac:3.0f} % of the simulated time, " + (
            f"ETA {format_seconds(eta)}" if eta is not None else "ETA --"
        )
        if tty:
            stream.write("\r" + line.ljust(last["width"]))
            last["width"] = len(line)
            if done == total:
                stream.write("\n")
            stream.flush()
        elif done != last["done"] or elapsed - last["t"] >= 30:
            print(line, file=stream, flush=True)
            last["t"] = elapsed
        last["done"] = done

    return progress


def format_seconds(s):
    s = max(0, int(round(s)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"
