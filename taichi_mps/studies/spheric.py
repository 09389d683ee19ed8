"""SPHERIC Test 2 (Kleefsman et al. 2005): the experiment's record shipped in
``taichi_mps/studies/data/spheric_test2_kleefsman_2005.csv`` (its provenance on the first line) and the
comparison of a run's probes.csv (scenes/dam_break_obstacle_3d.py) with it."""

import io

import numpy as np

from .reference import _read_text

RECORD = "spheric_test2_kleefsman_2005.csv"
PRESSURES = tuple(f"P{k}" for k in range(1, 9))
LEVELS = tuple(f"H{k}" for k in range(1, 5))


def load_record():
    """The record as {column: array} (``t`` [s], ``P1``-``P8`` [Pa], ``H1``-``H4`` [m]) and its provenance."""
    text = _read_text(RECORD)
    provenance, rest = text.split("\n", 1)
    names = rest.split("\n", 1)[0].strip().split(",")
    data = np.loadtxt(io.StringIO(rest), delimiter=",", skiprows=1)
    return {n: data[:, k] for k, n in enumerate(names)}, provenance.lstrip("# ").strip()


def compare(table, columns, t_max=None):
    """RMS difference and peak ratio of the run's ``table`` ({column: array}, probes.csv) against the
    record, per column over the run's times up to ``t_max`` (the record interpolated onto them)."""
    record, _ = load_record()
    t = np.asarray(table["t"], float)
    keep = t <= (t_max if t_max is not None else min(t[-1], record["t"][-1]))
    out = {}
    for name in columns:
        sim = np.asarray(table[name], float)[keep]
        ref = np.interp(t[keep], record["t"], record[name])
        ok = np.isfinite(sim)
        sim = np.where(ok, sim, 0.0)  # a dry gauge reads 0
        out[name] = dict(
            rms=float(np.sqrt(np.mean((sim - ref) ** 2))),
            peak=float(sim.max()),
            peak_record=float(ref.max()),
            peak_ratio=float(sim.max() / ref.max()) if ref.max() > 0 else None,
        )
    return out
