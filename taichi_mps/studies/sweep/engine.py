"""The sweep's engine on Dask (``dask[distributed]``), the client's side: an embedded ``LocalCluster``
(one worker process a cpu core, one thread each; one worker with ``GPU=1`` on a GPU backend) or a
running cluster (``--scheduler tcp://HOST:PORT``); one task a job (:mod:`.worker`: a batch of cases,
or a call of :func:`run_calls`); progress from the workers' events.
"""

import importlib.util
import logging
import os
import sys
import time
import uuid

from .worker import TOPIC, run_batch, run_call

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


def cpu_cores():
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def resolve_workers(text, arch, n_jobs):
    """``--workers``: a whole number >= 1, or auto (cpu: one a core, at most one a job; GPU: 1): the
    worker processes of the embedded cluster."""
    if str(text).strip().lower() == "auto":
        if arch != "cpu":
            return 1
        return max(1, min(cpu_cores(), n_jobs))
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"--workers {text}: use auto or a whole number of 1 or more")
    return n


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


def run_calls(calls, workers="auto", arch="cpu", scheduler=None):
    """Independent runs that are not cases of a scene (a run that samples the fluid every step, as
    validation's still tanks do) on the sweep's engine: ``calls`` [(function, args, kwargs)], each
    function one of the installed package (the workers import it), run as a Dask task of its own on
    an embedded cluster of ``workers`` processes (auto: one a core, at most one a call) or the cluster
    at ``scheduler``. Returns the results in order; raises RuntimeError naming the first that failed,
    EngineError when no cluster can be had."""
    calls = list(calls)
    if not calls:
        return []
    n = resolve_workers(workers, arch, len(calls)) if scheduler is None else None
    results, errors = [None] * len(calls), {}

    def done(i, result, error):
        results[i] = result
        if error is not None:
            errors[i] = error

    jobs = [(dict(fn=fn, args=tuple(args), kwargs=dict(kwargs)), 1) for fn, args, kwargs in calls]
    with Engine(scheduler=scheduler, workers=n or 1, arch=arch) as engine:
        engine.run(jobs, done, task=run_call)
    if errors:
        i = min(errors)
        raise RuntimeError(f"{calls[i][0].__name__} (call {i + 1} of {len(calls)}): {errors[i]}")
    return results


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
