"""The numbers of the validation items, computed from the runs' records: front errors against the
references, the still-tank pressure metrics, observed orders of convergence and the sloshing
deviations from linear theory."""

import numpy as np

from ... import theory
from .. import reference

#: the reference fronts, (name in :mod:`taichi_mps.studies.reference`, label)
REFERENCES = (
    ("martin_moyce", "Martin & Moyce (1952), experiment"),
    ("koshizuka_oka_mps", "Koshizuka & Oka (1996), MPS"),
    ("koshizuka_experiment", "Koshizuka et al. (1995), experiment"),
)
#: fronts are compared over T = t sqrt(2g/L) <= T_MAX
T_MAX = 3.0
#: |omega/omega_1 - 1| from which a sloshing case counts as off resonance
OFF_RESONANCE = 0.1


# ------------------------------------------------------------------ dam-break front


def front_errors(T, Z, T_max=T_MAX):
    """RMS and max |dZ| of a front record against each reference set over T <= T_max."""
    out = {}
    for name, _ in REFERENCES:
        try:
            out[name] = dict(
                rms=reference.front_rms(T, Z, name, T_max),
                max=reference.front_max_abs(T, Z, name, T_max),
                n=int(len(reference.front_differences(T, Z, name, T_max)[0])),
            )
        except ValueError:
            out[name] = dict(rms=float("nan"), max=float("nan"), n=0)
    return out


def front_difference(T_a, Z_a, T_b, Z_b, T_max=T_MAX, n=61):
    """RMS of Z_a - Z_b on a common grid of T in [0, min(T_max, ends)] (linear interpolation)."""
    hi = min(T_max, T_a[-1], T_b[-1])
    Tg = np.linspace(0.0, hi, n)
    d = np.interp(Tg, T_a, Z_a) - np.interp(Tg, T_b, Z_b)
    return float(np.sqrt(np.mean(d * d)))


# ------------------------------------------------------------------ still tank

TANK_KEYS = (
    "profile_rms",
    "layer_rms",
    "noise_rms",
    "inst_rms",
    "slope",
    "H_fit",
    "bottom",
    "drift_max_D",
    "drift_median_D",
)


def still_tank_metrics(ys, ps, x_end, x0, history, D, rho, g, H):
    """The still tank's metrics from its samples (pressures over rho g H).

    ``ys``, ``ps``: per sample, the fluid particles' heights and pressures; ``x_end``, ``x0``: their
    positions at the end and at t = 0; ``history``: (t, RMS speed, instantaneous RMS error, median
    drift in D) tuples over the run; H the fill height.

    * ``profile_rms``: RMS over particles of (time-mean P - rho g (H - y_mean)),
    * ``layer_rms``: the same after averaging over horizontal layers of height D (the depth profile),
    * ``noise_rms``: RMS over samples and particles of (P - time-mean P) (the temporal noise),
    * ``inst_rms``: RMS of the instantaneous P - rho g (H - y),
    * ``slope``: fitted dP/dy over -rho g, ``H_fit``: the fitted zero of P [m],
    * ``bottom``: mean P of the lowest layer over rho g (H - y_bottom),
    * ``drift_max_D`` / ``drift_median_D``: particle displacement since t = 0, in D,
    * ``speed_rms_end`` / ``speed_rms_max``: RMS fluid speed at the end / its largest, from the history;

    and ``_profile`` (the time-mean profile and the history, for the figures). All NaN without samples.
    """
    if not ps:
        return {k: float("nan") for k in TANK_KEYS}
    scale = rho * g * H
    Y, P = np.array(ys), np.array(ps)
    ym, pm = Y.mean(axis=0), P.mean(axis=0)
    ph = rho * g * np.clip(H - ym, 0, None)
    inst = P - rho * g * np.clip(H - Y, 0, None)
    drift = np.linalg.norm(x_end - x0, axis=1) / D
    # depth profile: layers of height D
    edges = np.arange(0.0, ym.max() + D, D)
    idx = np.clip(np.digitize(ym, edges) - 1, 0, len(edges) - 1)
    layers = [(ym[idx == b].mean(), pm[idx == b].mean()) for b in np.unique(idx)]
    ly, lp = np.array(layers).T
    lh = rho * g * np.clip(H - ly, 0, None)
    slope, icpt = np.polyfit(ym, pm, 1)
    out = dict(
        profile_rms=float(np.sqrt(np.mean((pm - ph) ** 2)) / scale),
        layer_rms=float(np.sqrt(np.mean((lp - lh) ** 2)) / scale),
        noise_rms=float(np.sqrt(np.mean((P - pm) ** 2)) / scale),
        inst_rms=float(np.sqrt(np.mean(inst**2)) / scale),
        slope=float(-slope / (rho * g)),
        H_fit=float(-icpt / slope) if slope != 0 else float("nan"),
        bottom=float(lp[0] / lh[0]) if lh[0] > 0 else float("nan"),
        drift_max_D=float(drift.max()),
        drift_median_D=float(np.median(drift)),
        samples=len(ps),
    )
    hist = np.array(sorted(set(history)))
    out["_profile"] = dict(y=ym, p=pm, layer_y=ly, layer_p=lp, rho_g=rho * g, H=H, history=hist)
    out["speed_rms_end"] = float(hist[-1, 1]) if len(hist) else float("nan")
    out["speed_rms_max"] = float(hist[:, 1].max()) if len(hist) else float("nan")
    return out


def layer_profile_difference(profile, finest):
    """RMS over rho g H of a tank's layer-mean pressures minus the finest run's, compared at this
    run's layer heights (the finest interpolated)."""
    pf = np.interp(profile["layer_y"], finest["layer_y"], finest["layer_p"])
    return float(np.sqrt(np.mean((profile["layer_p"] - pf) ** 2)) / (profile["rho_g"] * profile["H"]))


# ------------------------------------------------------------------ convergence


def convergence_order(Ds, errs):
    """Observed order (:func:`taichi_mps.theory.observed_order`) from the finite, positive
    errors only; NaN with fewer than two of them."""
    Ds, errs = np.asarray(Ds, float), np.asarray(errs, float)
    m = np.isfinite(errs) & (errs > 0)
    if m.sum() < 2:
        return float("nan")
    return theory.observed_order(Ds[m], errs[m])


# ------------------------------------------------------------------ sloshing


def sloshing_deviations(res):
    """A sweep's A*/l against linear theory. ``res``: omega_ratio, amplitude_over_l (arrays), X0, g, l,
    h, omega1, optional theory_from_rest_over_l.

    Returns a dict of arrays over the cases: ratio, amplitude, linear (steady |A|/l), from_rest
    (NaN where absent), deviation and deviation_from_rest ((A* - theory)/theory), off (off-resonance
    mask); and mean_abs_deviation, mean_abs_deviation_from_rest over the off-resonance cases (None
    where there are none)."""
    r = np.asarray(res["omega_ratio"], float)
    a = np.asarray(res["amplitude_over_l"], float)
    lin = (
        np.abs(theory.wall_elevation_amplitude(r * float(res["omega1"]), res["X0"], res["g"], res["l"], res["h"]))
        / res["l"]
    )
    fr = res.get("theory_from_rest_over_l")
    fr = np.full_like(a, np.nan) if fr is None else np.asarray(fr, float)
    dev = np.array([(ai - li) / li if li > 0 else float("nan") for ai, li in zip(a, lin)])
    dev_fr = np.array([(ai - fi) / fi if np.isfinite(fi) and fi > 0 else float("nan") for ai, fi in zip(a, fr)])
    off = np.abs(r - 1.0) >= OFF_RESONANCE
    out = dict(
        ratio=r,
        amplitude=a,
        linear=lin,
        from_rest=fr,
        deviation=dev,
        deviation_from_rest=dev_fr,
        off=off,
        mean_abs_deviation=None,
        mean_abs_deviation_from_rest=None,
    )
    if off.any():
        out["mean_abs_deviation"] = float(np.mean(np.abs((a[off] - lin[off]) / lin[off])))
        m = off & np.isfinite(fr)
        if m.any():
            out["mean_abs_deviation_from_rest"] = float(np.mean(np.abs((a[m] - fr[m]) / fr[m])))
    return out
