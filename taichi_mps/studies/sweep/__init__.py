"""Sweeps of any scene over any of its parameters, on Dask: ``python -m taichi_mps.sweep`` (:mod:`.cli`)
and, from Python, :func:`run_grid`, :class:`SweepRun` and :func:`run_calls` (docs/sweeps.md).

One job a file, each importing only those below it: :mod:`.cases` (the grid, its folders and batches;
no Dask) ← :mod:`.worker` (a task's body, in a worker process) ← :mod:`.engine` (Dask clusters and
tasks, ``run_calls``) ← :mod:`.api` (``SweepRun``, ``run_grid``) ← :mod:`.cli` (the command), with
:mod:`.results` (sweep.csv and sweep.png, scene by scene).
"""

from .api import SweepRun, run_calls, run_grid

__all__ = ["SweepRun", "run_grid", "run_calls"]
