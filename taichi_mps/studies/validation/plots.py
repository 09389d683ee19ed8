"""The validation figures (matplotlib, Agg backend, imported only when a figure is drawn)."""

import numpy as np

from ... import theory
from .. import reference
from .metrics import REFERENCES

ROUND_OFF = 1e-9  # an error (over rho g H) below this is round-off: not drawn on a log scale


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


REF_STYLE = {
    "martin_moyce": dict(marker="o", color="k", mfc="none", ls="none", ms=6),
    "koshizuka_oka_mps": dict(color="0.45", ls="--", lw=1.5),
    "koshizuka_experiment": dict(marker="s", color="k", ls="none", ms=4),
}


def plot_fronts(runs, path, title):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for name, label in REFERENCES:
        ref = reference.load_front(name)
        ax.plot(ref.T, ref.Z, label=label, **REF_STYLE[name])
    colors = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for (label, r), c in zip(runs, colors):
        ax.plot(r["T"], r["Z"], color=c, lw=1.6, label=label)
    ax.set_xlabel(r"$T = t\sqrt{2g/L}$")
    ax.set_ylabel(r"$Z = z/L$")
    ax.set_xlim(0, 3.5)
    ax.set_ylim(0.9, 4.2)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_snapshots(shots, info, path):
    plt = _plt()
    from ...core.particles import FLUID, WALL

    L, W, D = info["L"], info["width"], info["D"]
    pmax = info["rho"] * info["g"] * 2 * L
    xlo, xhi = -3.5 * D, W + 3.5 * D
    top = max(float(np.percentile(s["x"][s["kind"] == FLUID, 1], 99.5)) for s in shots)
    ylo, yhi = -3.5 * D, min(max(2.1 * L, top + 3 * D), info.get("tank_height", 3 * L))
    axw_in = 9.0 * 0.40
    fig, axes = plt.subplots(3, 2, figsize=(9.0, 3 * axw_in * (yhi - ylo) / (xhi - xlo) + 1.6))
    size = (axw_in * 72.0 * D / (xhi - xlo)) ** 2  # marker area: one particle ~ D wide
    sc = None
    for ax, s in zip(axes.ravel(), shots):
        k = s["kind"]
        solid = k != FLUID
        ax.scatter(
            s["x"][solid, 0],
            s["x"][solid, 1],
            s=size,
            c=np.where(k[solid] == WALL, "0.45", "0.75"),
            marker="s",
            linewidths=0,
        )
        f = k == FLUID
        sc = ax.scatter(
            s["x"][f, 0], s["x"][f, 1], s=size, c=s["p"][f], cmap="viridis", vmin=0, vmax=pmax, linewidths=0
        )
        ax.set_xlim(xlo, xhi)
        ax.set_ylim(ylo, yhi)
        ax.set_aspect("equal")
        ax.set_title(f"t = {s['t']:.1f} s" + (" (initial; no pressure solved yet)" if s["t"] == 0 else ""), fontsize=10)
        ax.tick_params(labelsize=7)
    fig.subplots_adjust(left=0.06, right=0.88, top=0.92, bottom=0.05, hspace=0.3, wspace=0.12)
    cax = fig.add_axes([0.90, 0.15, 0.02, 0.7])
    cb = fig.colorbar(sc, cax=cax)
    cb.set_label("pressure [Pa]")
    fig.suptitle(f"Dam break, L = {L:.3f} m, D = {D:g} m (fluid by pressure; wall dark, dummy light)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence(front_runs, tank_runs, path):
    plt = _plt()
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(13, 4.0))
    mm = reference.load_front("martin_moyce")
    a1.plot(mm.T, mm.Z, **REF_STYLE["martin_moyce"], label="Martin & Moyce")
    for r in front_runs:
        a1.plot(r["T"], r["Z"], lw=1.4, label=f"D = {r['D']:g} m")
    a1.set_xlim(0, 3.5)
    a1.set_ylim(0.9, 4.2)
    a1.set_xlabel("T")
    a1.set_ylabel("Z")
    a1.set_title("dam-break front", fontsize=10)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    for r in tank_runs:
        pr = r.get("_profile")
        if pr is None:
            continue
        a2.plot(pr["layer_p"] / (pr["rho_g"] * pr["H"]), pr["layer_y"] / pr["H"], ".-", ms=3, label=f"D = {r['D']:g} m")
    a2.plot([1, 0], [0, 1], "k--", lw=1, label=r"$\rho g (H-y)$")
    a2.set_xlabel(r"$\bar P / \rho g H$ (layer mean)")
    a2.set_ylabel("y / H")
    a2.set_title("still tank: pressure profile", fontsize=10)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    Ds = np.array([r["D"] for r in front_runs])
    ef = np.array([r.get("err_vs_finest", np.nan) for r in front_runs])
    em = np.array([r.get("rms_mm", np.nan) for r in front_runs])
    m = np.isfinite(ef) & (ef > 0)
    if m.any():
        a3.loglog(Ds[m], ef[m], "o-", label="front: RMS vs finest")
    a3.loglog(Ds, em, "o:", label="front: RMS vs Martin & Moyce")
    ec = np.array([r.get("col_vs_finest", np.nan) for r in front_runs])
    m = np.isfinite(ec) & (ec > 0)
    if m.any():
        a3.loglog(Ds[m], ec[m], "v-", label="column height: RMS vs finest")
    Dt = np.array([r["D"] for r in tank_runs])
    for key, lab, st in (
        ("layer_rms", "tank: layer-mean P error", "s-"),
        ("noise_rms", "tank: P noise", "s:"),
        ("p_err_vs_finest", "tank: P vs finest", "^-"),
    ):
        v = np.array([r.get(key, np.nan) for r in tank_runs])
        mm_ = np.isfinite(v) & (v > ROUND_OFF)
        if mm_.any():
            a3.loglog(Dt[mm_], v[mm_], st, label=lab)
        elif np.isfinite(v).any():  # e.g. the noise of the split pressure: at round-off, off the scale
            a3.plot([], [], st, label=f"{lab} < {ROUND_OFF:g} (round-off, not drawn)")
    a3.set_xlabel("D [m]")
    a3.set_ylabel("error (Z, or P / ρgH)")
    a3.set_title("errors against D", fontsize=10)
    a3.legend(fontsize=7)
    a3.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_hydrostatic(r, path):
    plt = _plt()
    pr = r["_profile"]
    hist = pr.get("history")
    n = 3 if hist is not None and len(hist) else 2
    fig, axes = plt.subplots(1, n, figsize=(5 * n, 4.2))
    a1, a2 = axes[0], axes[1]
    a1.plot(pr["p"], pr["y"], ".", ms=3, alpha=0.5, label="particles (time mean)")
    a1.plot(pr["layer_p"], pr["layer_y"], "o-", ms=3, label="layer mean")
    yy = np.linspace(0, pr["H"], 50)
    a1.plot(pr["rho_g"] * (pr["H"] - yy), yy, "k--", label=r"$\rho g (H - y)$")
    a1.set_xlabel("P [Pa]")
    a1.set_ylabel("y [m]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a1.set_title(f"still tank {r['n_fluid']} fluid particles, D = {r['D']:g} m", fontsize=10)
    dev = (pr["p"] - pr["rho_g"] * np.clip(pr["H"] - pr["y"], 0, None)) / (pr["rho_g"] * pr["H"])
    a2.plot(dev, pr["y"], ".", ms=3)
    a2.axvline(0, color="k", lw=0.8)
    a2.set_xlabel(r"$(\bar P - \rho g (H-y)) / \rho g H$")
    a2.set_ylabel("y [m]")
    a2.grid(alpha=0.3)
    a2.set_title(f"profile RMS {r['profile_rms']:.3f}, noise RMS {r['noise_rms']:.3f} (of ρgH)", fontsize=10)
    if n == 3:
        a3 = axes[2]
        a3.semilogy(hist[:, 0], hist[:, 1] / np.sqrt(9.81 * pr["H"]), label=r"RMS speed / $\sqrt{gH}$")
        a3.semilogy(hist[:, 0], hist[:, 2], label=r"RMS $(P - \rho g (H-y)) / \rho g H$")
        a3.semilogy(hist[:, 0], np.maximum(hist[:, 3], 1e-4), label="median drift [D]")
        a3.set_xlabel("t [s]")
        a3.grid(alpha=0.3, which="both")
        a3.legend(fontsize=8)
        a3.set_title("is it still? (instantaneous, all fluid particles)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sloshing(res, dev, path):
    """A*/l against omega/omega_1 with the linear steady-state |A(omega)| and, where the sweep has it,
    linear theory from rest; ``dev`` from :func:`metrics.sloshing_deviations`."""
    plt = _plt()
    r, a = dev["ratio"], dev["amplitude"]
    w1 = float(res["omega1"])
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    rr = np.linspace(min(r.min(), 0.6), max(r.max(), 1.35), 600)
    ll = np.abs(theory.wall_elevation_amplitude(rr * w1, res["X0"], res["g"], res["l"], res["h"])) / res["l"]
    ax.plot(rr, ll, "k-", lw=1, label="linear theory, steady state |A(ω)|")
    fr = res.get("theory_from_rest_over_l")
    if fr is not None:
        ax.plot(r, fr, "x", color="k", label="linear theory from rest (same A* rule)")
    ax.plot(r, a, "o", color="tab:blue", label="this code (MPS)")
    ax.set_ylim(0, max(0.2, 1.3 * np.nanmax(a)))
    ax.set_xlabel(r"$\omega/\omega_1$")
    ax.set_ylabel(r"$A^*/l$")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_lobovsky_pressures(T, P, exp, path, title):
    """The four wall sensors' p/(rho g H) against T = t sqrt(g/H), each in its panel over the
    experiment's median and 2.5-97.5 % band (Lobovsky et al. 2014); ``P`` shape (n, 4), ``exp`` the
    columns of :func:`experiments.lobovsky_pressure`."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.0), sharex=True)
    for k, ax in enumerate(axes.ravel()):
        s = f"P{k + 1}"
        ax.fill_between(exp["T"], exp[f"{s}_q025"], exp[f"{s}_q975"], color="0.8", label="experiment 2.5–97.5 %")
        ax.plot(exp["T"], exp[f"{s}_median"], color="k", lw=1, label="experiment median")
        ax.plot(T, P[:, k], color="tab:blue", lw=0.8, label="this code")
        ax.set_xlim(0, min(7.0, max(float(T[-1]), 3.0)))
        ax.set_ylim(-0.2, max(2.0, 1.2 * float(np.nanmax(exp[f"{s}_q975"]))))
        ax.set_title(s, fontsize=10)
        ax.grid(alpha=0.3)
        if k >= 2:
            ax.set_xlabel(r"$T = t\sqrt{g/H}$")
        if k % 2 == 0:
            ax.set_ylabel(r"$p/\rho g H$")
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
