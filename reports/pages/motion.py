"""The truth page: the trajectory of ship 0 (track, speed, course, roll, pitch, heave against time,
the motion segments marked) from the stored truth profile, as the seed paper's figure 3 shows it."""

from __future__ import annotations


import numpy as np


from fleetins.engine.physics.attitude import dcm_from_quat, euler_from_dcm
from fleetins.engine.physics.earth import earth_model

from ..draw import (
    KNOT,
    plural,
    time_axis,
    plain,
    plot_series,
    style,
)
from ..stored import scenario_of

LATLON_KM = 100.0  # tracks wider than this are drawn on a latitude/longitude grid


def profile_arrays(run) -> dict | None:
    if "t" not in run.profile:
        return None
    return {k: np.asarray(run.profile[k], dtype=np.float64) for k in run.profile}


# -- trajectory ------------------------------------------------------------------------------------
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
    bounds = [b for b, _ in segment_bounds(run)]
    if len(bounds) > 1:
        k = np.clip(np.searchsorted(t, bounds[1:]), 0, t.size - 1)
        ax.plot(x[k], y[k], "d", color="tab:purple", ms=4, label="segment change")
    ax.legend(fontsize=6.5, loc="best")
    style(ax, ax.get_ylabel())
    ax.set_title(
        f"Track of ship 0 (truth profile every {t[1] - t[0]:g} s):\n"
        + displacement_words(north, east),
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
        differ = scenario_of(run).per_ship_motion
        plain(
            fig,
            0.5,
            0.955,
            f"{plural(stats.ships, 'ship')}: "
            + (
                f"the others differ from ship 0 ({differ})"
                if differ
                else "all follow this trajectory"
            ),
            ha="center",
            fontsize=7,
            color="0.3",
        )
    return True


def displacement_words(north: np.ndarray, east: np.ndarray) -> str:
    """The track's net displacement, signed, with its bearing, and the box it spans."""
    dn, de = float(north[-1] - north[0]), float(east[-1] - east[0])
    distance = float(np.hypot(dn, de))
    unit, scale = ("km", 1e3) if max(distance, np.ptp(north), np.ptp(east)) > 1e3 else ("m", 1.0)
    bearing = np.degrees(np.arctan2(de, dn)) % 360.0
    words = (
        f"end {dn / scale:+.3g} {unit} north, {de / scale:+.3g} {unit} east of the start "
        f"({distance / scale:.3g} {unit} on bearing {bearing:03.0f} deg)"
        if distance > 0
        else "ends at its start"
    )
    return (
        words + f"; spans {np.ptp(north) / scale:.3g} x {np.ptp(east) / scale:.3g} {unit} (N x E)"
    )


def segment_bounds(run) -> list[tuple[float, str]]:
    """(start time, kind) of the scenario's motion segments inside the run (overrides may cut the
    run short)."""
    sc = scenario_of(run)
    duration = float(run.meta.get("duration", sc.duration) or 0.0)
    out, start = [], 0.0
    for seg in sc.motion.segments if sc.motion is not None else ():
        if start >= duration:
            break
        out.append((start, seg.kind))
        start += seg.duration
    if out and start < duration:
        out.append((start, "straight (after the last segment)"))
    return out


def mark_segments(ax, run, seconds_per_unit, label=False):
    for k, (start, kind) in enumerate(segment_bounds(run)):
        if k > 0:
            ax.axvline(start / seconds_per_unit, color="0.45", lw=0.6, ls=":")
        if label:
            ax.text(
                start / seconds_per_unit,
                1.0,
                f" {kind}",
                transform=ax.get_xaxis_transform(),
                fontsize=6,
                va="bottom",
                ha="left",
                color="0.35",
                parse_math=False,
            )
