"""The pages of an aided run (aided.py's statistics): true estimation error against the filter's
sigma, the fleet NEES against its chi-square band, the error through the GNSS outages against the
free-inertial prediction, and the alignment at the mooring against the gyrocompass limit."""

from __future__ import annotations


import numpy as np


from ..aided import (
    UNITS,
    alignment_limits,
    channel_statistics,
    is_aided,
    nees_statistics,
    outage_prediction,
    outages,
)
from ..draw import ARCSEC, paragraph, plain, time_axis
from ..stored import scenario_of


DISPLAY = {
    "rad": (1.0 / ARCSEC, "arcsec"),
    "m/s": (1.0, "m/s"),
    "m": (1.0, "m"),
    "rad/s": (180.0 / np.pi * 3600.0, "deg/h"),
    "m/s^2": (1e6 / 9.80665, "ug"),
    "1": (1e6, "ppm"),
}


def consistency_page(fig, run, stats=None) -> bool:
    if not is_aided(run):
        return False
    st = channel_statistics(run)
    plain(
        fig,
        0.05,
        0.962,
        "Aided navigation: true estimation error against the filter's sigma",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.94,
        "Solid: RMS over the fleet of the true error of each filter state (navigation "
        "errors after the closed-loop feedback; bias estimate minus the ship's drawn bias). "
        "Dashed: RMS of "
        "the filter's reported 1-sigma (sqrt of diag P). A consistent filter has the two "
        "together; a "
        "mis-tuned one (the scenario's [filter] keys) shows the gap.",
    )
    t, tlabel, _ = time_axis(run.t)
    names = list(st)
    cols = 3
    rows = int(np.ceil(len(names) / cols))
    for k, ch in enumerate(names):
        ax = fig.add_axes(
            [
                0.08 + (k % cols) * 0.31,
                0.80 - (k // cols + 1) * (0.74 / rows),
                0.24,
                0.74 / rows - 0.045,
            ]
        )
        scale, label = DISPLAY[UNITS.get(ch, "rad" if ch.startswith("log_misalignment") else "1")]
        rms, sig = st[ch]
        ax.plot(t, rms * scale, lw=1.0, label="true error RMS")
        ax.plot(t, sig * scale, "--", lw=1.0, label="filter sigma")
        ax.set_title(ch, fontsize=8)
        ax.set_ylabel(label, fontsize=7)
        ax.tick_params(labelsize=6)
        if k + cols >= len(names):
            ax.set_xlabel(tlabel, fontsize=7)
        if k == 0:
            ax.legend(fontsize=6)
    return True


def nees_page(fig, run, stats=None) -> bool:
    if not is_aided(run):
        return False
    ns = nees_statistics(run)
    plain(
        fig,
        0.05,
        0.962,
        "Aided navigation: normalized estimation error squared",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.94,
        f"NEES = e^T P^-1 e per ship and epoch over the {ns['dof']} states with a variance "
        f"(e: the true error of the filter's states), averaged over {ns['ships']} ships. A "
        "consistent "
        f"filter's fleet mean lies in the chi-square 99% band [{ns['lo']:.3g}, {ns['hi']:.3g}] "
        "(dof "
        f"{ns['dof']} x ships, divided by the ships); {100 * ns['inside']:.0f}% of the epochs "
        "after t = 0 "
        f"do. Ships whose P lost positive definiteness: {ns['not_pd']}.",
    )
    ax = fig.add_axes([0.1, 0.45, 0.85, 0.4])
    t, tlabel, _ = time_axis(run.t)
    ax.plot(t, ns["mean"], lw=1.0, label="fleet-mean NEES")
    ax.axhline(ns["dof"], color="0.4", lw=0.8, label=f"dof = {ns['dof']}")
    ax.fill_between(t, ns["lo"], ns["hi"], color="0.85", label="chi-square 99% band")
    ax.set_xlabel(tlabel)
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    note = " ".join(
        n for n in (drift_mismatch(scenario_of(run)), unmodelled(scenario_of(run))) if n
    )
    if note:
        paragraph(fig, 0.05, 0.39, note, width=125, fontsize=8, color="tab:red")
    return True


def unmodelled(sc) -> str:
    """Words where the world's IMU has terms the filter has no states for (misalignment,
    g-sensitivity, scale-factor asymmetry; the same test as `fleetins check`'s warning): gravity,
    turns and sway make them errors the filter does not expect, so a NEES above the band is that
    mismatch ("" where there are none)."""
    if sc.filter is None:
        return ""
    terms = [
        f"{name} {term.replace('_', ' ')}"
        for name, triad in (("gyro", sc.gyro), ("accel", sc.accel))
        if triad is not None
        for term in ("misalignment", "g_sensitivity", "scale_factor_asymmetry")
        if (name == "gyro" or term != "g_sensitivity")
        and (
            np.any(np.asarray(getattr(triad, term)) != 0)
            or np.any(np.asarray(getattr(triad, term + "_sigma")) != 0)
        )
    ]
    if not terms:
        return ""
    return (
        f"The IMU has {', '.join(terms)}, which the filter has no states for: where gravity, "
        "turns and sway excite them its errors exceed its sigma, and a NEES above the band is "
        "that mismatch, not a fault of the run."
    )


def drift_mismatch(sc) -> str:
    """Words where the filter assumes no bias drift on a triad whose bias wanders in the world
    (Gauss-Markov bias instability or a random walk): its NEES then runs above the band by design
    of the tuning, not by a fault of the run ("" where the tuning covers it)."""
    if sc.filter is None:
        return ""
    out = []
    for name, triad, drift in (
        ("gyro", sc.gyro, sc.filter.gyro_bias_drift),
        ("accel", sc.accel, sc.filter.accel_bias_drift),
    ):
        if triad is None or any(drift):
            continue
        bi = np.asarray(triad.bias_instability)
        if np.any(bi > 0) or np.any(np.asarray(triad.random_walk) > 0):
            out.append(name)
    if not out:
        return ""
    return (
        f"Tuning: the filter assumes no {' or '.join(out)} bias drift ([filter] "
        f"{', '.join(f'{n}_bias_drift' for n in out)} = 0) while the IMU's bias wanders "
        "(bias instability or random walk in [imu]); a NEES above the band is that mismatch. To "
        "tell the filter, set the drift to the random-walk density of the configured terms: "
        "sqrt(random_walk^2 + 2 sigma_BI^2 / tau) per axis (a first-order Gauss-Markov bias of "
        "stationary sigma_BI and correlation time tau has driving noise of density "
        "sigma_BI sqrt(2 / tau))."
    )


def outage_page(fig, run, stats=None) -> bool:
    if not is_aided(run):
        return False
    results = [(w, outage_prediction(run, w)) for w in outages(run)]
    results = [(w, r) for w, r in results if r is not None]
    if not results:
        return False
    plain(
        fig,
        0.05,
        0.962,
        "Aided navigation: position error through the GNSS outages",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.94,
        "Horizontal position error against time since the outage began (each ship's own "
        "start where the outage is drawn per ship): fleet RMS and median (CEP), and the "
        "free-inertial "
        "prediction (linear_error.propagate) started from the sample covariance of the fleet's "
        "true "
        "filter-state errors at the outage start, driven by the IMU's white noise and "
        "scale-factor errors; "
        "predicted CEP ~ 0.589 (sigma_N + sigma_E).",
    )
    h = 0.78 / len(results)
    for k, (w, r) in enumerate(results):
        ax = fig.add_axes([0.1, 0.84 - (k + 1) * h, 0.85, h - 0.06])
        ax.plot(r["t"], r["rms"], lw=1.0, label="fleet RMS")
        ax.plot(r["t"], r["pred_rms"], "--", lw=1.0, label="predicted RMS")
        ax.plot(r["t"], r["cep"], lw=1.0, label="fleet CEP")
        ax.plot(r["t"], r["pred_cep"], ":", lw=1.0, label="predicted CEP")
        drawn = (
            np.ptp(w["starts"]) > 0 or np.ptp(np.asarray(w["stops"]) - np.asarray(w["starts"])) > 0
        )
        ax.set_title(
            f"outage {w['start']:g} s to {w['stop']:g} s"
            + (" (drawn per ship: each from its own start)" if drawn else ""),
            fontsize=8,
        )
        ax.set_xlabel("time since the outage began (s)", fontsize=7)
        ax.set_ylabel("m", fontsize=7)
        ax.legend(fontsize=6)
    return True


def alignment_page(fig, run, stats=None) -> bool:
    res = alignment_limits(run) if is_aided(run) else None
    if res is None:
        return False
    plain(
        fig,
        0.05,
        0.962,
        "Alignment at the mooring: attitude error against the gyrocompass limit",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.94,
        f"Each ship's true attitude error at the end of the fine alignment (t = {res['t']:g} "
        "s) against the steady state of the error model at rest with its drawn biases in NED: "
        "heading "
        "(phi_D) eps_E / (Omega cos L) - tan L nabla_E / g, the gyrocompass limit; level phi_N = "
        "nabla_E / g, "
        "phi_E = -nabla_N / g. On the diagonal: the alignment reached its limit.",
    )
    for k, ch in enumerate(("att_d", "att_n", "att_e")):
        ax = fig.add_axes([0.1 + k * 0.3, 0.55, 0.24, 0.3])
        x, y = res["limits"][ch] / ARCSEC, res["errors"][ch] / ARCSEC
        ax.plot(x, y, ".", ms=3)
        lim = [min(x.min(), y.min()), max(x.max(), y.max())]
        ax.plot(lim, lim, "-", color="0.5", lw=0.8)
        r = np.corrcoef(x, y)[0, 1] if x.size > 2 else float("nan")
        ax.set_title(
            f'{ch}: r = {r:.3f}, rms residual {np.sqrt(np.mean((y - x) ** 2)):.3g}"', fontsize=7
        )
        ax.set_xlabel("limit (arcsec)", fontsize=7)
        ax.set_ylabel("true error (arcsec)", fontsize=7)
        ax.tick_params(labelsize=6)
    return True
