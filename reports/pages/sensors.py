"""The sensor pages: the IMU of one ship (true and measured body rate and specific force, a zoom of
a few seconds at the full sub-sample rate and the measured-minus-true errors, as the seed paper's
figures 4-5 show them) and the Allan deviation of its recorded errors with the noise check."""

from __future__ import annotations

import textwrap

import numpy as np


from matplotlib.ticker import NullLocator

from ..allan import analyse_streams, model_allan_variance, model_expectation
from ..draw import (
    UG,
    text_table,
    time_axis,
    plain,
    AXIS_COLORS,
    envelope,
    plot_series,
    style,
)
from .motion import mark_segments, profile_arrays

ZOOM_S = 5.0  # seconds of full-rate increments on the sensor page


DEG_PER_H = 180.0 / np.pi * 3600.0


# -- IMU -------------------------------------------------------------------------------------------
def sensor_page(fig, run, stats) -> bool:
    prof = profile_arrays(run)
    imu = getattr(stats, "imu", None)
    if prof is None and imu is None:
        return False
    grid = fig.add_gridspec(
        5, 2, left=0.09, right=0.97, top=0.91, bottom=0.05, hspace=0.55, wspace=0.25
    )
    if prof is not None:
        t = prof["t"]
        th, tlabel, per_unit = time_axis(t)
        for row, (key, factor, label) in enumerate(
            (
                ("omega_ib_b", np.degrees(1.0), "body rate w_ib^b (deg/s)"),
                ("f_b", 1.0, "specific force f^b (m/s²)"),
            )
        ):
            a = fig.add_subplot(grid[row, :])
            for axis in range(3):
                plot_series(a, th, prof[key][:, axis] * factor, AXIS_COLORS[axis], "xyz"[axis])
            mark_segments(a, run, per_unit)
            style(a, label)
            a.set_xlabel(tlabel, fontsize=7)
            a.legend(fontsize=6.5, ncol=3, loc="upper right")
            a.set_title(
                f"true {label.split(' (')[0]} of ship 0 over the run (FRD body axes)", fontsize=8
            )
    if imu is not None:
        n = int(round(ZOOM_S / imu.interval))
        s = imu.streams
        tz = (np.arange(min(n, s["dtheta"].shape[0])) + 0.5) * imu.interval
        n = tz.size
        for col, (key, factor, unit, name) in enumerate(
            (
                ("dtheta", np.degrees(1.0), "deg/s", "body rate"),
                ("dv", 1.0, "m/s²", "specific force"),
            )
        ):
            a = fig.add_subplot(grid[2:4, col])
            line, dots = max(1, n // 1000), max(1, n // 100)
            for axis in range(3):
                a.plot(
                    tz[::line],
                    s[key + "_true"][:n:line, axis] / imu.interval * factor,
                    color=AXIS_COLORS[axis],
                    lw=0.9,
                    label=f"{'xyz'[axis]} true",
                )
                a.plot(
                    tz[::dots],
                    s[key][:n:dots, axis] / imu.interval * factor,
                    ".",
                    color="k",
                    ms=1.3,
                    label="measured" if axis == 0 else None,
                )
            style(a, f"{name} ({unit})")
            a.set_title(
                f"ship {imu.ship}: true (lines) and measured (dots: every {dots}th "
                f"{imu.interval * 1e3:g} ms "
                "increment)",
                fontsize=7.5,
            )
            a.legend(fontsize=6, ncol=2, loc="upper right")
            err = fig.add_subplot(grid[4, col], sharex=a)
            to = DEG_PER_H if key == "dtheta" else 1.0 / UG
            for axis in range(3):
                diff = (s[key][:n, axis] - s[key + "_true"][:n, axis]) / imu.interval * to
                tt, lo, hi, _ = envelope(tz, diff, bins=250)
                err.fill_between(tt, lo, hi, color=AXIS_COLORS[axis], alpha=0.4, lw=0)
            style(err, f"measured - true ({'deg/h' if key == 'dtheta' else 'ug'})")
            err.set_title(
                "every increment's error (band: min..max of each "
                f"{n // 250 * imu.interval * 1e3:g} ms)",
                fontsize=7,
            )
            err.set_xlabel("time (s)", fontsize=7)
            a.tick_params(labelbottom=False)
        fig.suptitle(
            f"Sensors: true and measured IMU output (ship {imu.ship}, first "
            f"{tz[-1] + 0.5 * imu.interval:g} "
            f"s at full rate)",
            fontsize=12,
        )
        plain(
            fig,
            0.5,
            0.945,
            "Rates and specific forces are the recorded increments divided by their "
            f"{imu.interval * 1e3:g} ms sub-interval; the errors are bias, scale factor x motion "
            "and white noise",
            ha="center",
            fontsize=6.8,
            color="0.3",
        )
    else:
        a = fig.add_subplot(grid[2:, :])
        a.axis("off")
        plain(
            a,
            0.5,
            0.6,
            "Measured increments were not recorded for this run: run with --record-imu 0\nto see "
            "the measured IMU output and the Allan page.",
            ha="center",
            fontsize=9,
            transform=a.transAxes,
        )
        fig.suptitle("Sensors: true IMU output of ship 0", fontsize=12)
    return True


DEG_PER_RAD = 180.0 / np.pi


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
        model = configured.get(prefix + "_model")
        expect = None
        if model is not None:
            true_inc = streams.get(key + "_true")
            force = streams.get("dv_true")
            mean_rate = lambda inc: (  # noqa: E731
                np.zeros(3) if inc is None else np.asarray(inc, float).mean(axis=0) / interval
            )
            expect = model_expectation(
                model,
                len(streams[key]) * interval,
                mean_rate(true_inc),
                mean_rate(force),
                float(analysis[prefix]["noise"]["tau"]),
            )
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
            if model is not None:
                curve = model_allan_variance(
                    tau,
                    float(model.noise_density[axis]),
                    float(model.random_walk[axis]),
                    float(model.bias_instability[axis]),
                    float(model.bias_correlation_time[axis]),
                    float(model.resolution[axis]),
                )
                ax.loglog(tau, np.sqrt(curve) * rate_unit[0], color=color, ls="--", lw=0.6)
            elif density is not None and np.asarray(density)[axis] > 0:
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
        r, f = _allan_rows(label, a, density, dens_unit, bias_unit, expect)
        rows.append((label, dens_unit[1], bias_unit[1], r))
        flags += f
    _draw_allan_table(fig, rows)
    who = f"ship {ship}" if ship is not None else "the recorded ship"
    span = len(streams.get("dtheta", streams.get("dv", []))) * interval
    fig.suptitle(
        f"Sensor errors of {who}: Allan deviation and noise check\n({span:g} s at "
        f"{interval * 1e3:g} ms sub-intervals{', ' + truncated if truncated else ''})",
        fontsize=11,
        y=0.99,
        va="top",
    )
    verdict = (
        "noise check: every axis within 3 sigma of what the configured model predicts"
        if not flags
        else "noise check flags: " + "; ".join(flags)
    )
    fig.text(
        0.08, 0.945, verdict, fontsize=8, color="tab:red" if flags else "0.2", parse_math=False
    )
    fig.text(
        0.08,
        0.932,
        "solid: the noise stream (stored bias and scale factor removed); dotted: measured - true "
        "(scale factor x motion included);\ndashed: the configured model (white noise, bias "
        "instability, random walk, quantization: allan.model_allan_variance)",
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


def _allan_rows(label, a, density, dens_unit, bias_unit, expect=None):
    """One row per axis: white noise (estimate, what the configured model predicts at the check's
    tau, deviation), bias and scale factor (estimate, stored, deviation), and the density of
    measured - true with its deviation. `expect` (allan.model_expectation) brings the coloured
    terms in: the density they add at that tau, and the bias offset and spread they cause; without
    it the white density alone is the reference."""
    rows, flags = [], []
    name = "ARW" if label == "gyro" else "VRW"
    noise, raw, reg = a["noise"], a["raw"], a["regression"]
    for axis in range(3):
        conf = None if density is None else float(np.asarray(density, float)[axis])
        if expect is not None:
            conf = float(expect["density"][axis])
        dev, d = _dev(noise["noise_density"][axis], conf, noise["noise_density_sigma"][axis])
        raw_dev, _ = _dev(raw["noise_density"][axis], conf, raw["noise_density_sigma"][axis])
        if abs(d) > FLAG_SIGMA:
            flags.append(f"{label} {'xyz'[axis]} {name} {dev} sigma")
        exp_b = float(a["expected_bias"][axis])
        b_sigma = reg["bias_sigma"][axis]
        if expect is not None:
            exp_b += float(expect["bias_offset"][axis])
            b_sigma = float(np.hypot(b_sigma, expect["bias_spread"][axis]))
        bdev, _ = _dev(reg["bias"][axis], exp_b, b_sigma)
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
                _fmt_pm(reg["bias"][axis], reg["bias_sigma"][axis], bias_unit[0], 3),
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
    y = 0.42
    for label, dens_unit, bias_unit, rows in tables:
        name = "ARW" if label == "gyro" else "VRW"
        header = [
            "axis",
            f"{name}\n({dens_unit})",
            "model",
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
                [0.06, 0.12, 0.07, 0.05, 0.14, 0.07, 0.05, 0.11, 0.06, 0.05, 0.13],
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
            "as (1 + scale) x bias, plus the fixed misalignment and g-sensitivity times the mean "
            "input; its deviation counts the spread a wandering bias (bias instability, random "
            "walk) and the per-ship misalignment, asymmetry and g-sensitivity give the record. "
            "Model: sqrt(AVAR(tau) tau) of every configured term at the check's tau, so that "
            "coloured noise is expected, not flagged. The last column is the density of measured "
            "- true, where scale factor x motion leaks in: it is shown, not used for the check.",
            150,
        ),
        fontsize=6.3,
        va="top",
        parse_math=False,
        color="0.25",
    )


def allan_page(fig, run, stats=None) -> bool:
    """Allan deviation and white-noise check of the first recorded ship (see
    draw_allan_page)."""
    imu = getattr(stats, "imu", None) if stats is not None else None
    if imu is None or imu.analysis is None:
        return False
    draw_allan_page(
        fig,
        imu.streams,
        imu.configured,
        ship=imu.ship,
        analysis=imu.analysis,
        truncated=imu.truncated,
    )
    return True
