"""Monte Carlo against linear theory: chi-square bands for the fleet sample sigma, and the report
pages.

If the n ships' errors in a channel are N(mu, sigma^2) at an epoch, the sample std s (ddof=1) obeys
s^2 (n-1)/sigma^2 ~ chi2(n-1); the band [lo, hi] holds s with probability `level` when the theory is
right."""

from __future__ import annotations

import textwrap

import numpy as np

from fleetins.engine.physics.constants import G0
from fleetins.engine.physics.linear_error import CHANNELS

__all__ = ["chi2_band", "compare", "draw_theory_page", "draw_allan_page", "CHANNEL_DISPLAY"]

ARCSEC = np.pi / (180.0 * 3600.0)
DEG_PER_RAD = 180.0 / np.pi
# channel -> (factor from SI, unit label)
CHANNEL_DISPLAY = {
    **{
        ch: (1.0 / ARCSEC, "arcsec")
        for ch in ("att_n", "att_e", "att_d", "roll", "pitch", "heading")
    },
    **{ch: (1.0, "m/s") for ch in ("vel_n", "vel_e", "vel_d")},
    **{ch: (1.0, "m") for ch in ("pos_n", "pos_e", "pos_d")},
}


def chi2_band(n_ships: int, sigma_pred: np.ndarray, level: float = 0.99):
    """(lo, hi): central `level` interval of the sample std of n_ships draws with true std
    sigma_pred."""
    from scipy.special import (
        chdtri,
    )  # inverse survival function of chi-square (scipy.stats is slow to import)

    if n_ships < 2:
        raise ValueError("a sample std needs at least 2 ships")
    dof = n_ships - 1
    tail = 0.5 * (1.0 - level)
    sigma = np.asarray(sigma_pred, float)
    lo = sigma * np.sqrt(chdtri(dof, 1.0 - tail) / dof)
    hi = sigma * np.sqrt(chdtri(dof, tail) / dof)
    return lo, hi


def compare(
    sample_sigma: dict, sigma_pred: dict, n_ships: int, level: float = 0.99, *, t=None
) -> dict:
    """Per channel in both dicts: fraction of epochs (pred > 0, and t > 0 if t is given) whose
    sample sigma lies in the band, the number of such epochs, the final-epoch ratio sample/pred and
    whether the final epoch is inside. A channel predicted exactly 0 (e.g. vel_d with the truth
    vertical channel) is inside only where the sample is 0."""
    out = {}
    for ch in (c for c in sample_sigma if c in sigma_pred):
        s, p = np.asarray(sample_sigma[ch], float), np.asarray(sigma_pred[ch], float)
        lo, hi = chi2_band(n_ships, p, level)
        inside = (s >= lo) & (s <= hi)
        valid = p > 0
        if t is not None:
            valid &= np.asarray(t, float) > 0
        count = int(valid.sum())
        out[ch] = {
            "fraction_inside": float(inside[valid].mean()) if count else float("nan"),
            "epochs": count,
            "final_ratio": float(s[-1] / p[-1]) if p[-1] > 0 else float("nan"),
            "inside_at_final": bool(inside[-1]),
        }
    return out


def draw_theory_page(
    fig, t, sample_sigma, sigma_pred, n_ships, channels=CHANNELS, level: float = 0.99
):
    """Grid of MC sample sigma vs predicted sigma with the chi-square band, one panel per
    channel."""
    channels = [ch for ch in channels if ch in sample_sigma and ch in sigma_pred]
    t = np.asarray(t, float)
    summary = compare(sample_sigma, sigma_pred, n_ships, level, t=t)
    ncols = 3 if len(channels) > 4 else max(len(channels), 1)
    nrows = int(np.ceil(len(channels) / ncols)) or 1
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True)
    for ax, ch in zip(axes.flat, channels):
        _draw_channel(ax, t, ch, sample_sigma[ch], sigma_pred[ch], n_ships, level, summary[ch])
    if channels:
        axes.flat[0].legend(fontsize=7, loc="upper left")
    for ax in list(axes.flat)[len(channels) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(
        f"Monte Carlo sample sigma ({n_ships} ships) vs linear covariance, {100 * level:g}% "
        "chi-square band",
        fontsize=11,
    )
    fig.text(
        0.5,
        0.945,
        "If the fleet's errors are normal with the predicted sigma, the sample std lies in the "
        "band "
        f"with probability {level:g} at each epoch; 'inside' counts the epochs (t > 0) where it "
        "does",
        ha="center",
        fontsize=7,
        color="0.3",
    )
    fig.subplots_adjust(left=0.09, right=0.98, top=0.91, bottom=0.06, hspace=0.3, wspace=0.35)
    return fig


def _draw_channel(ax, t, ch, sample, pred, n_ships, level, summary):
    scale, unit = CHANNEL_DISPLAY.get(ch, (1.0, ""))
    lo, hi = chi2_band(n_ships, np.asarray(pred, float), level)
    ax.fill_between(t, lo * scale, hi * scale, color="tab:blue", alpha=0.2, lw=0, label="band")
    ax.plot(t, np.asarray(pred, float) * scale, color="tab:blue", lw=1.2, label="predicted")
    ax.plot(t, np.asarray(sample, float) * scale, color="tab:red", lw=0.9, label="MC sample")
    frac = summary["fraction_inside"]
    ax.set_title(f"{ch}: {'n/a' if np.isnan(frac) else f'{100 * frac:.1f}%'} inside", fontsize=9)
    ax.set_ylabel(f"sigma [{unit}]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.locator_params(nbins=5)


# -- Allan page
# ------------------------------------------------------------------------------------------------------
UG = G0 * 1e-6
# stream key, configured prefix, label, rate unit (factor, label), density (factor, unit), bias
# (factor, unit)
_SENSORS = (
    (
        "dtheta",
        "gyro",
        "gyro",
        (DEG_PER_RAD * 3600.0, "deg/h"),
        (DEG_PER_RAD * 60.0, "deg/sqrt(h)"),
        (DEG_PER_RAD * 3600.0, "deg/h"),
    ),
    ("dv", "accel", "accel", (1.0 / UG, "ug"), (1.0 / UG, "ug/sqrt(Hz)"), (1.0 / UG, "ug")),
)
FLAG_SIGMA = 3.0


def triad_inputs(streams: dict, configured: dict, key: str, prefix: str):
    inc = np.asarray(streams[key], float)
    true = streams.get(key + "_true")
    bias = np.asarray(configured.get(prefix + "_bias", np.zeros(3)), float)
    scale = np.asarray(configured.get(prefix + "_scale", np.zeros(3)), float)
    return inc, (None if true is None else np.asarray(true, float)), bias, scale


def analyse_streams(streams: dict, configured: dict) -> dict:
    """triad_analysis of each sensor in the streams (see allan.triad_analysis)."""
    from .allan import triad_analysis

    interval = float(streams["interval"])
    out = {}
    for key, prefix, *_ in _SENSORS:
        if key in streams:
            inc, true, bias, scale = triad_inputs(streams, configured, key, prefix)
            out[prefix] = triad_analysis(inc, true, interval, bias, scale)
    return out


def draw_allan_page(
    fig, streams: dict, configured: dict, *, ship=None, analysis=None, truncated=None
):
    """Allan deviation of one ship's sensor errors, the white-noise check and the motion-correlated
    terms.

    streams: "dtheta" (N,3) rad and "dv" (N,3) m/s measured increments over equal sub-intervals
    "interval" (s), optionally "dtheta_true"/"dv_true". configured: the SI values of that ship
    (gyro_noise, accel_noise and the stored gyro_bias, gyro_scale, accel_bias, accel_scale). On a
    moving ship, measured - true holds scale factor x motion besides the noise; the white-noise
    check is therefore made on the noise stream alone (the stored constants removed exactly,
    allan.noise_stream), and the bias and scale factor are estimated separately by regressing
    measured - true on the true rate (allan.motion_regression)."""
    from matplotlib.ticker import NullLocator

    interval = float(streams["interval"])
    analysis = analysis if analysis is not None else analyse_streams(streams, configured)
    grid = fig.add_gridspec(
        2,
        2,
        height_ratios=(2.3, 2.0),
        left=0.08,
        right=0.97,
        top=0.88,
        bottom=0.05,
        hspace=0.28,
        wspace=0.25,
    )
    rows, flags = [], []
    for col, (key, prefix, label, rate_unit, dens_unit, bias_unit) in enumerate(_SENSORS):
        if key not in streams:
            continue
        ax = fig.add_subplot(grid[0, col])
        curves = analysis[prefix]["curves"]
        tau, adev_noise, adev_raw = curves["tau"], curves["noise"], curves["raw"]
        true = streams.get(key + "_true")
        density = configured.get(prefix + "_noise")
        for axis, color in enumerate(("tab:blue", "tab:orange", "tab:green")):
            ax.loglog(
                tau,
                adev_noise[:, axis] * rate_unit[0],
                color=color,
                lw=1.1,
                label=f"{'xyz'[axis]}: noise",
            )
            ax.loglog(
                tau,
                adev_raw[:, axis] * rate_unit[0],
                color=color,
                lw=0.7,
                ls=":",
                label=f"{'xyz'[axis]}: measured - true" if true is not None else None,
            )
            if density is not None and np.asarray(density)[axis] > 0:
                ax.loglog(
                    tau,
                    np.asarray(density, float)[axis] / np.sqrt(tau) * rate_unit[0],
                    color=color,
                    ls="--",
                    lw=0.6,
                )
        ax.set_xlabel("tau (s)", fontsize=8)
        ax.set_ylabel(f"Allan deviation ({rate_unit[1]})", fontsize=8)
        ax.set_title(f"{label}", fontsize=9)
        ax.grid(alpha=0.3, which="major")
        ax.tick_params(labelsize=7)
        ax.xaxis.set_minor_locator(NullLocator())
        ax.yaxis.set_minor_locator(NullLocator())
        ax.legend(fontsize=6, ncol=2, loc="lower left")
        a = analysis[prefix]
        r, f = _allan_rows(label, a, density, dens_unit, bias_unit)
        rows.append((label, dens_unit[1], bias_unit[1], r))
        flags += f
    _draw_allan_table(fig, rows)
    who = f"ship {ship}" if ship is not None else "the recorded ship"
    span = len(streams.get("dtheta", streams.get("dv", []))) * interval
    fig.suptitle(
        f"Sensor errors of {who}: Allan deviation and white-noise check ({span:g} s at "
        f"{interval * 1e3:g} ms sub-intervals{', ' + truncated if truncated else ''})",
        fontsize=11,
    )
    verdict = (
        "white-noise check: every axis within 3 sigma of the configured density"
        if not flags
        else "white-noise check flags: " + "; ".join(flags)
    )
    fig.text(
        0.08, 0.945, verdict, fontsize=8, color="tab:red" if flags else "0.2", parse_math=False
    )
    fig.text(
        0.08,
        0.932,
        "solid: the noise stream (stored bias and scale factor removed); dotted: measured - true "
        "(scale factor x motion included);\ndashed: the configured density N/sqrt(tau)",
        fontsize=7,
        color="0.3",
        parse_math=False,
        va="top",
    )
    return fig


def _fmt_pm(value, sigma, factor, digits=4):
    if not np.isfinite(value):
        return "-"
    return (
        f"{value * factor:.{digits}g} +- {sigma * factor:.2g}"
        if np.isfinite(sigma)
        else f"{value * factor:.4g}"
    )


def _dev(value, expected, sigma):
    if expected is None or not (np.isfinite(value) and np.isfinite(sigma)) or sigma <= 0:
        return "-", 0.0
    d = (value - expected) / sigma
    return f"{d:+.1f}", d


def _allan_rows(label, a, density, dens_unit, bias_unit):
    """One row per axis: white noise (estimate, configured, deviation), bias and scale factor
    (estimate, stored, deviation), and the density of measured - true with its deviation."""
    rows, flags = [], []
    name = "ARW" if label == "gyro" else "VRW"
    noise, raw, reg = a["noise"], a["raw"], a["regression"]
    for axis in range(3):
        conf = None if density is None else float(np.asarray(density, float)[axis])
        dev, d = _dev(noise["noise_density"][axis], conf, noise["noise_density_sigma"][axis])
        raw_dev, _ = _dev(raw["noise_density"][axis], conf, raw["noise_density_sigma"][axis])
        if abs(d) > FLAG_SIGMA:
            flags.append(f"{label} {'xyz'[axis]} {name} {dev} sigma")
        exp_b = float(a["expected_bias"][axis])
        bdev, _ = _dev(reg["bias"][axis], exp_b, reg["bias_sigma"][axis])
        if reg["separable"][axis]:
            scale = _fmt_pm(reg["scale"][axis], reg["scale_sigma"][axis], 1e6, 3)
            sdev, _ = _dev(
                reg["scale"][axis], float(a["expected_scale"][axis]), reg["scale_sigma"][axis]
            )
        else:
            scale, sdev = "not separable", "-"
        rows.append(
            [
                f"{label} {'xyz'[axis]}",
                _fmt_pm(
                    noise["noise_density"][axis],
                    noise["noise_density_sigma"][axis],
                    dens_unit[0],
                    4,
                ),
                "-" if conf is None else f"{conf * dens_unit[0]:.4g}",
                dev,
                _fmt_pm(reg["bias"][axis], reg["bias_sigma"][axis], bias_unit[0], 4),
                f"{exp_b * bias_unit[0]:.4g}",
                bdev,
                scale,
                f"{a['expected_scale'][axis] * 1e6:.4g}",
                sdev,
                f"{raw['noise_density'][axis] * dens_unit[0]:.4g} ({raw_dev})",
            ]
        )
    return rows, flags


def _draw_allan_table(fig, tables):
    from .figures import text_table

    y = 0.42
    for label, dens_unit, bias_unit, rows in tables:
        name = "ARW" if label == "gyro" else "VRW"
        header = [
            "axis",
            f"{name}\n({dens_unit})",
            "configured",
            "dev.\n(sigma)",
            f"bias\n({bias_unit})",
            "stored",
            "dev.\n(sigma)",
            "scale factor\n(ppm)",
            "stored",
            "dev.\n(sigma)",
            f"measured - true\n{name} (dev.)",
        ]
        y = (
            text_table(
                fig,
                0.03,
                y,
                header,
                rows,
                [0.06, 0.13, 0.07, 0.05, 0.12, 0.07, 0.05, 0.11, 0.06, 0.05, 0.14],
                fontsize=6.5,
                aligns="lrrrrrrrrrr",
            )
            - 0.012
        )
    fig.text(
        0.04,
        y - 0.008,
        textwrap.fill(
            "White-noise density from the noise stream (stored bias and scale factor removed: "
            "allan.noise_stream) at "
            "tau = 1 s, its 1 sigma from the number of clusters; bias and scale factor by least "
            "squares of "
            "(measured - true)/h on the true rate, 1 sigma from the residual; stored: the ship's "
            "drawn constants, bias "
            "as (1 + scale) x bias. The last column is the density of measured - true, where "
            "scale factor x motion "
            "leaks in: it is shown, not used for the check.",
            150,
        ),
        fontsize=6.3,
        va="top",
        parse_math=False,
        color="0.25",
    )
