"""The modern-experiment data (Lobovsky et al. 2014, Martin & Moyce 1952 Table 6) and the scores against
them (taichi_mps.studies.validation.experiments): provenance lines and shapes of the shipped files, and
each metric on synthetic records with known answers."""

import math

import numpy as np
import pytest

from taichi_mps.studies.validation import experiments as ex

G, H, RHO = 9.81, 0.3, 1000.0
FILES = {
    "lobovsky_2014_h300_pressure.csv": (["T"] + [f"P{k}_{q}" for k in range(1, 5) for q in ("median", "q025", "q975")]),
    "lobovsky_2014_h300_pressure_event5.csv": ["T", "P1", "P2", "P3", "P4"],
    "lobovsky_2014_h300_levels.csv": ["T", "H1_ETSIN01", "H2_ETSIN01", "H2_ETSIN02", "H3_ETSIN01", "H3_ETSIN02"]
    + ["H4_ETSIN01", "H4_ETSIN02"],
    "lobovsky_2014_h300_front.csv": ["T", "X"],
    "martin_moyce_1952_column.csv": ["tau", "H"],
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_data_files_carry_provenance_and_their_columns(name):
    table = ex.load_table(name)
    prov = table.provenance
    assert prov.startswith("source:") and "commit" in prov and "variables" in prov, prov
    assert ("Lobovsky" in prov) == name.startswith("lobovsky"), prov
    assert list(table.columns) == FILES[name]
    T = table.columns[FILES[name][0]]
    assert np.all(np.diff(T) > 0) and np.all(np.isfinite(list(table.columns.values())))


def test_lobovsky_data_in_the_papers_units():
    # T = t sqrt(g/H) to about 7.15 (the paper's figures), p/(rho g H) of order one, bands around the median
    p = ex.lobovsky_pressure().columns
    assert p["T"].size > 4000 and 7.0 < p["T"][-1] < 7.2
    for k in range(1, 5):
        med, lo, hi = p[f"P{k}_median"], p[f"P{k}_q025"], p[f"P{k}_q975"]
        late = p["T"] > 4
        assert np.all(lo[late] <= med[late] + 1e-9) and np.all(med[late] <= hi[late] + 1e-9)
        assert 0.3 < np.mean(med[late]) < 1.0
    # the lowest sensor is wetted first, the highest last (P1 at 3 mm ... P4 at 80 mm)
    arrivals = [ex.first_crossing(p["T"], p[f"P{k}_median"]) for k in range(1, 5)]
    assert arrivals == sorted(arrivals) and abs(arrivals[0] - 2.448) < 0.005
    col = ex.martin_moyce_column().columns
    assert col["tau"].size == 17 and col["H"][0] == pytest.approx(0.94) and np.all(np.diff(col["H"]) < 0)
    lv = ex.lobovsky_levels().columns
    assert lv["H1_ETSIN01"][0] == pytest.approx(1.0) and lv["H4_ETSIN01"][0] == 0.0


def test_first_crossing_interpolates_and_window_mean_integrates():
    T = np.linspace(0.0, 10.0, 1001)
    assert ex.first_crossing(T, 0.1 * T, 0.3) == pytest.approx(3.0)
    assert ex.first_crossing(T, 0.25 * T + 0.001 * np.sin(50 * T), 0.3) == pytest.approx(1.2, abs=0.01)
    assert math.isnan(ex.first_crossing(T, np.zeros_like(T)))
    assert ex.window_mean(T, T, 3.0, 6.0) == pytest.approx(4.5)
    # window ends between samples: the mean of T^2 over [3.05, 5.95] is (b^3 - a^3) / (3 (b - a))
    a, b = 3.055, 5.955
    assert ex.window_mean(T, T**2, a, b) == pytest.approx((b**3 - a**3) / (3 * (b - a)), rel=1e-4)
    with pytest.raises(ValueError):
        ex.window_mean(T, T, 3.0, 11.0)


def test_moving_average_flattens_a_one_sample_spike():
    t = np.arange(0, 0.1, 0.0005)
    p = np.ones_like(t)
    p[100] = 11.0
    s = ex.moving_average(t, p, 0.002)  # 2 samples either side: 5 in all
    assert s[100] == pytest.approx(3.0) and s[50] == pytest.approx(1.0)
    assert np.array_equal(ex.moving_average(t, p, 0.0), p)


def _experiment_as_a_record(dt=0.0005):
    """The experiment's median, resampled as a run would record it, with the gauges' event mean."""
    p = ex.lobovsky_pressure().columns
    t = np.arange(0.0, 6.5 / math.sqrt(G / H), dt)
    T = t * math.sqrt(G / H)
    P = np.column_stack([np.interp(T, p["T"], p[f"P{k}_median"]) for k in range(1, 5)]) * RHO * G * H
    lv = ex.lobovsky_levels().columns
    lev = np.column_stack(
        [
            np.interp(T, lv["T"], np.mean([v for n, v in lv.items() if n.startswith(f"H{k}_")], axis=0))
            for k in range(1, 5)
        ]
    )
    f = ex.lobovsky_front().columns
    x = ex.LOBOVSKY_H300["L"] + H * np.interp(T, f["T"], f["X"])
    return t, P, lev * H, x


def test_lobovsky_scores_of_the_experiment_itself_and_of_a_late_copy():
    t, P, lev, x = _experiment_as_a_record()
    s = ex.lobovsky_scores(t, P, lev, x, rho=RHO, g=G, transducer_window=0.0)
    assert abs(s["arrival_error"]) < 1e-3
    for k in range(1, 5):
        assert s[f"mean_P{k}_in_band"] and abs(s[f"mean_P{k}_error"]) < 2e-3
        assert s[f"peak_P{k}_in_band"]
        assert s[f"level_H{k}_rms"] < 1e-3
    assert s["front_rms"] < 1e-3
    # the same flow 5 % late: arrival 5 % late, the front behind
    late = ex.lobovsky_scores(t * 1.05, P, lev, x, rho=RHO, g=G)
    assert late["arrival_error"] == pytest.approx(0.05, abs=2e-3)
    assert late["front_rms"] > 0.05
    # pressures at half the experiment's: P1's mean below the band, the error -50 %
    low = ex.lobovsky_scores(t, 0.5 * P, rho=RHO, g=G)
    assert not low["mean_P1_in_band"] and low["mean_P1_error"] == pytest.approx(-0.5, abs=2e-3)
    assert "level_H1_rms" not in low and "front_rms" not in low


def test_martin_moyce_scores_zero_on_the_tables_and_known_offsets():
    a = 0.146
    col = ex.martin_moyce_column().columns
    from taichi_mps.studies import reference

    front = reference.load_front("martin_moyce")
    t = np.linspace(0.0, 1.0, 20001)
    tau = t * math.sqrt(G / a)
    T = t * math.sqrt(2 * G / a)
    x = a * np.interp(T, np.concatenate([[0.0], front.T]), np.concatenate([[1.0], front.Z]))
    eta = 2 * a * np.interp(tau, np.concatenate([[0.0], col["tau"]]), np.concatenate([[1.0], col["H"]]))
    s = ex.martin_moyce_scores(t, x, eta, a, g=G)
    assert s["front_rms"] < 1e-4 and s["column_rms"] < 1e-4 and s["column_n"] == 17
    s = ex.martin_moyce_scores(t, x + 0.1 * a, eta - 0.02 * 2 * a, a, g=G)
    assert s["front_rms"] == pytest.approx(0.1, abs=1e-4) and s["column_rms"] == pytest.approx(0.02, abs=1e-4)
