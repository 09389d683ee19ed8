"""Validation against experiment and theory: ``python -m taichi_mps.validate [--out-dir DIR] [--quick]``.

Writes PNG figures, ``validation.md`` (the tables in markdown), ``validation.csv`` (the same numbers,
one per row: item, case, quantity, value, unit) and ``validation.json`` into the output folder
(default ``out/validation/``); each run's own ``probes.csv`` / ``summary.json`` go under ``runs/``.

Items (``--only`` picks some, comma-separated):

``front``
    Dam-break surge front Z = x/L against T = t sqrt(2g/L) for nu = 0, 1e-6, 1e-5, 1e-4 m^2/s
    (Koshizuka & Oka 1996, Fig. 2) with the Martin & Moyce (1952) experiment, Koshizuka & Oka's MPS
    curve and their experiment points; RMS and max |dZ| against each over T in [0, 3].
``front3d``
    The 3D column (scenes/dam_break_3d.py, spanning a channel ``front3d_depth`` deep) and the 2D one
    at the same D and dt, against the same references, in one figure (front_3d.png).
``snapshots``
    The dam break (nu = 1e-6) at t = 0, 0.2, 0.4, 0.6, 0.8, 1.0 s in one figure, coloured by pressure.
``convergence``
    Dam-break front and still-tank pressure at D, D/2, D/4 (dt scaled with D, same Courant number):
    error of each against the finest run (and, for the tank, against rho g (H - y)) and the observed
    order (least-squares log-log slope, :func:`taichi_mps.theory.observed_order`). The fronts
    run through the sweep (batched where they can share a Simulation), the tanks as calls on its
    engine (:func:`taichi_mps.studies.sweep.run_calls`: they sample the fluid in the run itself).
``hydrostatic``
    A still tank (W x H fluid box) left to settle; time-averaged pressure against rho g (H - y)
    (profile error), its slope, the bottom pressure, the temporal noise and the particle drift.
``sloshing``
    The amplitude-response curve A*/l against omega/omega_1 with linear theory, from
    ``python -m taichi_mps.sweep`` (:mod:`taichi_mps.studies.sweep`), or a finished sweep's folder
    (``--sweep-dir``); marked *pending* if the sweep gave no amplitudes.
``experiments``
    Lobovsky et al. (2014, H = 0.3 m: P1 arrival, mean P1..P4 against the experiment's band) and the
    Martin & Moyce column (front, Table 2; residual column, Table 6), each at two resolutions, for the
    default model and the model before issue 29 (:mod:`.experiments`); experiments.png: P1..P4 of the
    finer default run over the experiment's band.

``--quick`` runs every item at a coarse resolution, for tests and development; its numbers are not
validation results.

The modules: ``runs`` (settings; the dam-break and still-tank runs, all through the Runner),
``metrics`` (the numbers from the runs' records), ``plots`` (the figures), ``report`` (the tables
and files), ``items`` (one function an item: runs, metrics, figure, markdown section) and ``cli``
(:func:`main`).
"""

from .cli import main
from .items import (
    ITEMS,
    _sloshing_report,
    item_convergence,
    item_experiments,
    item_front,
    item_front3d,
    item_hydrostatic,
    item_sloshing,
    item_snapshots,
    read_sweep,
)
from .metrics import REFERENCES, T_MAX, front_difference, front_errors, still_tank_metrics
from .report import Report
from .runs import (
    DT_OVER_D,
    NU_VALUES,
    SETTINGS,
    SNAPSHOT_TIMES,
    dam_break_path,
    dam_break_snapshots,
    read_dam_break,
    run_dam_break,
    run_status,
    run_still_tank,
    scaled_dt,
    still_tank_scene,
    sweep_dam_break,
)

__all__ = [
    "main",
    "ITEMS",
    "_sloshing_report",
    "item_convergence",
    "item_experiments",
    "item_front",
    "item_front3d",
    "item_hydrostatic",
    "item_sloshing",
    "item_snapshots",
    "read_sweep",
    "REFERENCES",
    "T_MAX",
    "front_difference",
    "front_errors",
    "still_tank_metrics",
    "Report",
    "DT_OVER_D",
    "NU_VALUES",
    "SETTINGS",
    "SNAPSHOT_TIMES",
    "dam_break_path",
    "dam_break_snapshots",
    "read_dam_break",
    "run_dam_break",
    "run_status",
    "sweep_dam_break",
    "run_still_tank",
    "scaled_dt",
    "still_tank_scene",
]
