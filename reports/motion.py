"""Truth and sensor pages: the trajectory of ship 0 (track, speed, course, roll, pitch, heave
against time, the motion segments marked) from the stored truth profile, and the IMU of one ship
(true and measured body rate and specific force, a zoom of a few seconds at the full sub-sample rate
and the measured-minus-true errors), as the seed paper's figures 3-5 show them."""

from __future__ import annotations

import numpy as np

from fleetins.engine.physics.attitude import dcm_from_quat, euler_from_dcm
from fleetins.engine.physics.earth import earth_model
from .figures import KNOT, UG, lean_axes, mark_segments, plain, plural, time_axis

ENVELOPE_BINS = (
    700  # an oscillating channel longer than 2 x this many samples is drawn as its min/max band
)
ZOOM_S = 5.0  # seconds of full-rate increments on the sensor page
LATLON_KM = 100.0  # tracks wider than this are drawn on a latitude/longitude grid
AXIS_COLORS = ("tab:blue", "tab:orange", "tab:green")
DEG_PER_H = 180.0 / np.pi * 3600.0


def profile_arrays(run) -> dict | None:
    if "t" not in run.profile:
        return None
    return {k: np.asarray(run.profile[k], dtype=np.float64) for k in run.profile}


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS):
    """(t, low, high, mean) per bin of a long series, or (t, y, y, y) for a short one."""
    if t.size <= 2 * bins:
        return t, y, y, y
    edges = np.linspace(0, t.size, bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    mean = np.add.reduceat(y, edges[:-1]) / np.diff(edges)
    mid = t[(edges[:-1] + edges[1:] - 1) // 2]
    return mid, lo, hi, mean


def plot_series(ax, t, y, color, label=None, lw=0.8):
    tt, lo, hi, mean = envelope(t, y)
    if tt.size == t.size:
        ax.plot(tt, y, color=color, lw=lw, label=label)
    else:
        ax.fill_between(tt, lo, hi, color=color, alpha=0.35, lw=0, label=label)
        ax.plot(tt, mean, color=color, lw=0.5)


def style(ax, ylabel, nbins: int = 5):
    ax.set_ylabel(ylabel, fontsize=7.5)
    lean_axes(ax, nbins)


# -- trajectory
# ------------------------------------------------------------------------------------------------
def trajectory_page(fig, run, stats) -> bool:
    prof = profile_arrays(run)
    if prof is None:
        return False
    t = prof["t"]
    th, tlabel, per_unit = time_axis(t)
    lat, lon, h, vel = prof["lat"], prof["lon"], prof["h"], prof["vel_ned"]
    rpy = euler_from_dcm(dcm_from_quat(prof["quat"]))
    grid = fig.add_gridspec(
        6,
        1,
        height_ratios=(2.6, 1, 1, 1, 1, 1),
        left=0.1,
        right=0.97,
        top=0.915,
        bottom=0.05,
        hspace=0.35,
    )
    ax = fig.add_subplot(grid[0])
    earth = earth_model(lat[0], h[0])
    north = (lat - lat[0]) * (earth["R_M"] + h[0])
    east = (lon - lon[0]) * (earth["R_N"] + h[0]) * np.cos(lat[0])
    extent = max(float(np.ptp(north)), float(np.ptp(east)))
    if extent > LATLON_KM * 1e3:
        x, y = np.degrees(lon), np.degrees(lat)
        ax.set_aspect(1.0 / np.cos(lat[0]), adjustable="datalim")
        ax.set_xlabel("longitude (deg)", fontsize=7.5)
        ax.set_ylabel("latitude (deg)", fontsize=7.5)
    else:
        scale, unit = (1e3, "km") if extent > 10e3 else (1.0, "m")
        x, y = east / scale, north / scale
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"east of the start ({unit})", fontsize=7.5)
        ax.set_ylabel(f"north of the start ({unit})", fontsize=7.5)
    stride = max(1, t.size // 4000)
    ax.plot(x[::stride], y[::stride], color="k", lw=1.0)
    ax.plot(x[0], y[0], "o", color="tab:green", ms=5, label="start")
    ax.plot(x[-1], y[-1], "s", color="tab:red", ms=5, label="end")
    bounds = [b for b, _ in segment_starts(run)]
    if len(bounds) > 1:
        k = np.clip(np.searchsorted(t, bounds[1:]), 0, t.size - 1)
        ax.plot(x[k], y[k], "d", color="tab:purple", ms=4, label="segment change")
    ax.legend(fontsize=6.5, loc="best")
    style(ax, ax.get_ylabel())
    ax.set_title(
        f"Track of ship 0 (truth profile every {t[1] - t[0]:g} s): {np.ptp(north) / 1e3:.3g} km "
        "north, "
        f"{np.ptp(east) / 1e3:.3g} km east",
        fontsize=8,
    )
    speed = np.hypot(vel[:, 0], vel[:, 1])
    course = np.degrees(np.arctan2(vel[:, 1], vel[:, 0])) % 360.0
    course = np.where(speed > 0.05, course, np.nan)  # undefined for a ship at rest
    panels = [
        ("speed (kn)", [(speed / KNOT, "k", None)]),
        ("course over ground (deg)", [(course, "k", None)]),
        (
            "roll, pitch (deg)",
            [
                (np.degrees(rpy[:, 0]), "tab:blue", "roll"),
                (np.degrees(rpy[:, 1]), "tab:orange", "pitch"),
            ],
        ),
        ("heading (deg)", [(np.degrees(rpy[:, 2]) % 360.0, "k", None)]),
        ("height h - h(0) (m, up)", [(h - h[0], "tab:green", None)]),
    ]
    axes = []
    for k, (label, series) in enumerate(panels):
        a = fig.add_subplot(grid[1 + k], sharex=axes[0] if axes else None)
        for values, color, name in series:
            plot_series(a, th, values, color, name)
        if any(name for _, _, name in series):
            a.legend(fontsize=6.5, loc="upper right", ncol=2)
        if all(np.isnan(values).all() for values, _, _ in series):
            plain(
                a,
                0.5,
                0.5,
                "ship at rest: no course over ground",
                transform=a.transAxes,
                ha="center",
                va="center",
                fontsize=7,
                color="0.4",
            )
        mark_segments(a, run, per_unit, label=k == 0)
        style(a, label)
        axes.append(a)
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    axes[-1].set_xlabel(tlabel, fontsize=8)
    fig.suptitle(f"Truth: trajectory and ship motion of ship 0 over {t[-1]:g} s", fontsize=12)
    if stats.ships > 1:
        sc = run.meta.get("scenario", {})
        same = not (
            sc.get("sway_phase") == "random" or sc.get("course_sigma") or sc.get("position_sigma")
        )
        plain(
            fig,
            0.5,
            0.955,
            f"{plural(stats.ships, 'ship')}: "
            + (
                "all follow this trajectory"
                if same
                else "the others differ in oscillation phases or start"
            ),
            ha="center",
            fontsize=7,
            color="0.3",
        )
    return True


def segment_starts(run):
    from .figures import segment_bounds

    return segment_bounds(run)


# -- IMU
# -------------------------------------------------------------------------------------------------------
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
            "Measured increments were not recorded for this run: run with --record-imu 0 to see "
            "the measured IMU output and the Allan page.",
            ha="center",
            fontsize=9,
            transform=a.transAxes,
        )
        fig.suptitle("Sensors: true IMU output of ship 0", fontsize=12)
    return True
