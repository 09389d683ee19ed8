"""The sloshing record of a shaken tank (its wall elevations, :class:`~.probes.WallElevationProbe`):
the amplitude A*, the response at the forcing frequency, the crest of each cycle of a ramp, and the
slosh scene's summary.json entries (:func:`make_finalize`).

Amplitude A* (:func:`crest_amplitude`): "steady" is the last N forcing periods of the record
(N = ``amp_periods``, default 10, fewer if the run is shorter). The record is cut into N windows of one
period T = 2π/ω each, counted back from the end; the crest of a window is the largest value of
``eta_right − eta_mean`` in it (the right-wall elevation above the mean surface level, which removes
the estimator's bias); A* (``amplitude``) is the mean of the N crest heights. Also in summary.json: the
troughs' mean depth, the half crest-to-trough height, the crest above the nominal level h
(``amplitude_above_h``, biased high by the rough surface) and the mean level itself. Starting from
rest, the free sloshing modes are excited too and, with ν = 1e-6, hardly decay: the record beats, so A*
is the mean crest of a beating record, as in the study (which also started from rest).
:func:`taichi_mps.theory.linear_from_rest` gives linear theory under that same protocol
(``amplitude_theory_from_rest``), beside the steady amplitude |A(ω)| (``amplitude_theory``).

The response at the forcing frequency (:func:`forced_response`, ``forced_amplitude`` in summary.json):
a least-squares fit of the forced and the free oscillation over the record after its first forcing
period, the free mode's frequency searched near ω₁; it is the amplitude to compare with the steady
linear |A(ω)|, and is None near resonance, where the record is too short to tell the two apart.
"""

import math

import numpy as np

from ..theory import linear_from_rest, wall_elevation_amplitude

AMPLITUDE_DEFINITION = (
    "mean over the last N forcing periods (windows of T = 2 pi / omega counted back "
    "from the end) of the crest height max(eta_right - eta_mean) in each window: "
    "the right-wall elevation above the tank's mean surface level read by the same "
    "estimator"
)


def crest_amplitude(t, eta, period, n_periods=10, t_end=None):
    """A* of a record: mean crest height over the last ``n_periods`` periods (see module docstring).

    Returns a dict: ``amplitude`` (mean crest), ``trough`` (mean of −min), ``half_height`` (mean of
    (max − min)/2), ``crests`` (the crest heights, oldest first), ``periods`` (windows used),
    ``t_from``/``t_to`` (the steady part). Windows with fewer than 3 finite samples are skipped.
    """
    t = np.asarray(t, float)
    eta = np.asarray(eta, float)
    if t.size == 0:
        raise ValueError("empty record")
    if not period > 0:
        raise ValueError("period must be > 0")
    t_end = float(t[-1] if t_end is None else t_end)
    n_fit = int(math.floor((t_end - t[0]) / period + 1e-9))
    n = max(0, min(int(n_periods), n_fit))
    crests, troughs = [], []
    for k in range(n, 0, -1):
        a, b = t_end - k * period, t_end - (k - 1) * period
        m = (t >= a - 1e-12) & (t <= b + 1e-12) if k == 1 else (t >= a - 1e-12) & (t < b - 1e-12)
        e = eta[m]
        e = e[np.isfinite(e)]
        if e.size < 3:
            continue
        crests.append(float(e.max()))
        troughs.append(float(e.min()))
    if not crests:
        return {
            "amplitude": float("nan"),
            "trough": float("nan"),
            "half_height": float("nan"),
            "crests": [],
            "periods": 0,
            "t_from": t_end,
            "t_to": t_end,
        }
    c, tr = np.array(crests), np.array(troughs)
    return {
        "amplitude": float(c.mean()),
        "trough": float(-tr.mean()),
        "half_height": float(((c - tr) / 2).mean()),
        "crests": crests,
        "periods": len(crests),
        "t_from": t_end - n * period,
        "t_to": t_end,
    }


def ramp_response(t, eta, forcing, omega1_value):
    """Crest height in each forcing cycle of a ramped run: rows (omega_ratio at the crest window's
    middle, crest height, trough depth). The cycles are the windows between phase multiples of 2π."""
    t = np.asarray(t, float)
    eta = np.asarray(eta, float)
    cyc = np.floor(forcing.phase(t) / (2 * math.pi)).astype(int)
    rows = []
    for k in np.unique(cyc):
        m = (cyc == k) & np.isfinite(eta)
        if m.sum() < 3 or k == cyc[-1]:
            continue  # the last, incomplete cycle is left out
        tm = 0.5 * (t[m][0] + t[m][-1])
        rows.append((forcing.omega_at(tm) / omega1_value, float(eta[m].max()), float(-eta[m].min())))
    return np.array(rows).reshape(-1, 3)


def forced_response(t, eta, omega, omega_free, t_from=None, search=0.15, n_search=121):
    """The wall elevation at the forcing frequency, separated from the free sloshing mode.

    A record started from rest is, to first order, η = a₀ + A cos(ωt − φ) + B cos(ω_f t − ψ) + … (the
    forced response and the free mode, which hardly decays): a least-squares fit of
    {1, cos ωt, sin ωt, cos ω_f t, sin ω_f t} over [t_from, end] gives A, the amplitude to compare with
    the steady linear |A(ω)|, free of the beating that the mean crest A* carries. The discrete free
    mode need not sit at linear theory's ω₁: ω_f is searched over (1 ± ``search``)·``omega_free`` for
    the smallest residual, on ω₁'s side of ω. The two are told apart only if the record holds a beat,
    |ω − ω₁|·(end − t_from) ≥ 2π; otherwise ``resolved`` is False and ``amplitude`` None.
    ``t_from`` defaults to one forcing period (the start-up left out).

    Returns a dict: amplitude, phase, free_amplitude, free_omega, mean, rms_residual, resolved,
    t_from, t_to."""
    t = np.asarray(t, float)
    eta = np.asarray(eta, float)
    t_from = 2 * math.pi / omega if t_from is None else float(t_from)
    m = (t >= t_from) & np.isfinite(eta)
    out = dict(
        amplitude=None,
        phase=None,
        free_amplitude=None,
        free_omega=None,
        mean=None,
        rms_residual=None,
        resolved=False,
        t_from=t_from,
        t_to=float(t[-1]) if t.size else t_from,
    )
    if m.sum() < 12:
        return out
    tt, ee = t[m], eta[m]
    span = tt[-1] - tt[0]
    if abs(omega_free - omega) * span < 2 * math.pi:
        return out  # no beat in the record: the forced and the free oscillation are not separable
    best = None
    for wf in np.linspace(1 - search, 1 + search, n_search) * omega_free:
        if abs(wf - omega) < 0.5 * abs(omega_free - omega):
            continue  # the free mode stays on its side of the forcing
        basis = np.stack(
            [np.ones_like(tt), np.cos(omega * tt), np.sin(omega * tt), np.cos(wf * tt), np.sin(wf * tt)], axis=1
        )
        coef, *_ = np.linalg.lstsq(basis, ee, rcond=None)
        res = float(np.sqrt(np.mean((basis @ coef - ee) ** 2)))
        if best is None or res < best[0]:
            best = (res, wf, coef)
    if best is None:
        return out
    res, wf, c = best
    out.update(
        amplitude=float(math.hypot(c[1], c[2])),
        phase=float(math.atan2(c[2], c[1])),
        free_amplitude=float(math.hypot(c[3], c[4])),
        free_omega=float(wf),
        mean=float(c[0]),
        rms_residual=res,
        resolved=True,
    )
    return out


def make_finalize(p, forcing, omega, omega1_value):
    """The slosh scene's post-run hook (``scene.finalize``): adds A*, the frequencies and linear theory
    to summary.json (see Runner); ``forcing``: the scene's :class:`~taichi_mps.core.forcing.Sway`."""

    def finalize(summary, table):
        summary.update(
            omega=omega,
            omega1=omega1_value,
            omega1_formula=p.omega1,
            omega_ratio=float(p.omega_ratio),
            X0=float(p.X0),
            amplitude_definition=AMPLITUDE_DEFINITION.replace("N ", f"N = {int(p.amp_periods)} ", 1),
        )
        if "eta_right" not in table or len(table["t"]) == 0:
            summary.update(amplitude=None, amplitude_over_l=None)
            return
        t, eta = table["t"], table["eta_right"]
        if forcing.ramped:
            rows = ramp_response(t, eta, forcing, omega1_value)
            summary.update(
                ramp_to=float(p.ramp_to),
                ramp_time=float(forcing.t_ramp),
                ramp_response={"omega_ratio": rows[:, 0].tolist(), "crest_over_l": (rows[:, 1] / float(p.l)).tolist()},
            )
            period = 2 * math.pi / forcing.omega_at(t[-1])
        else:
            period = 2 * math.pi / omega
        nan_none = lambda v: None if v is None or not math.isfinite(v) else v  # noqa: E731  strict JSON
        n = int(p.amp_periods)
        ref = table["eta_mean"] if "eta_mean" in table else np.zeros_like(eta)
        r = crest_amplitude(t, eta - ref, period, n)  # A*: crest above the mean level
        raw = crest_amplitude(t, eta, period, n)  # crest above the nominal level h
        lth = float(
            abs(wall_elevation_amplitude(forcing.omega_at(t[-1]), float(p.X0), float(p.g), float(p.l), float(p.h)))
        )
        summary.update(
            amplitude=nan_none(r["amplitude"]),
            amplitude_over_l=nan_none(r["amplitude"] / float(p.l)),
            amplitude_trough=nan_none(r["trough"]),
            amplitude_half_height=nan_none(r["half_height"]),
            amplitude_above_h=nan_none(raw["amplitude"]),
            mean_level=nan_none(float(np.nanmean(ref[t >= r["t_from"]])) if r["periods"] else None),
            amplitude_periods=r["periods"],
            amplitude_crests=r["crests"],
            steady_from=r["t_from"],
            amplitude_theory=nan_none(lth),  # None at resonance (inf)
            amplitude_theory_over_l=nan_none(lth / float(p.l)),
            eta_left_max=(float(np.nanmax(table["eta_left"])) if np.isfinite(table["eta_left"]).any() else None),
            eta_right_max=nan_none(float(np.nanmax(eta))) if np.isfinite(eta).any() else None,
        )
        if not forcing.ramped:
            lin = crest_amplitude(
                t, linear_from_rest(t, omega, float(p.X0), float(p.g), float(p.l), float(p.h)), period, n
            )
            summary.update(
                amplitude_theory_from_rest=nan_none(lin["amplitude"]),
                amplitude_theory_from_rest_over_l=nan_none(lin["amplitude"] / float(p.l)),
            )
            # the response at the forcing frequency, the free mode fitted beside it
            fit = forced_response(t, eta - ref, omega, omega1_value)
            amp = fit["amplitude"]
            summary.update(
                forced_amplitude=amp,
                forced_amplitude_over_l=None if amp is None else amp / float(p.l),
                forced_phase=fit["phase"],
                free_mode_amplitude=fit["free_amplitude"],
                free_mode_omega=fit["free_omega"],
                forced_fit_from=fit["t_from"],
                forced_fit_rms_residual=fit["rms_residual"],
            )

    return finalize
