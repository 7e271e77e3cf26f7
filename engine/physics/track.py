"""Tracks: a logged voyage (CSV of time, latitude, longitude, optionally speed and heading) or a
list of waypoints, made into a smooth analytic track.

The truth follows a C2 cubic spline in time (not-a-knot) of the latitude and of the longitude
(radians, as offsets from the first point), through every point at its time. The kernel's velocity
is its exact time derivative on the WGS-84 ellipsoid at the scenario's height, v_N = (R_M + h) L',
v_E = (R_N + h) cos L l' (kernels/trajectory.py `track_velocity`), so the integrated truth position
is the spline itself to quadrature accuracy and passes through the file's points
(tests/test_track.py measures how closely). The hull heading is a second cubic spline through the
file's heading column where there is one, else through the course over ground of the position spline
at the points (so the hull points along the track, without the spline's small crab between them).

Times are shifted so that the first point is t = 0 and rounded to whole multiples of run.dt (at most
dt / 2 moved, 1 cm at 20 m/s for the default 2 ms), so that the spline's knots, where the jerk
jumps, fall on the truth quadrature's sub-interval boundaries. A speed column is read and checked
for numbers, and not used: the velocity is the position spline's derivative and cannot be imposed as
well."""

from __future__ import annotations

import math

import numpy as np

from .constants import WGS84_A, WGS84_E2

TIME, LAT, LON, SPEED, HEADING = (
    "time_s",
    "latitude_deg",
    "longitude_deg",
    "speed_m_s",
    "heading_deg",
)
REQUIRED_COLUMNS = (TIME, LAT, LON)
OPTIONAL_COLUMNS = (SPEED, HEADING)
MAX_TRACK_BYTES = 64 << 20
MAX_TRACK_POINTS = (
    200_000  # the points are kept in the run's metadata (run.json): 2 days of 1 s fixes
)
MIN_COURSE_SPEED = 0.05  # m/s: below it the course over ground is undefined (give a heading column)
WAYPOINT_KNOT_INTERVAL = (
    30.0  # s: knots along a waypoint leg, so the track is straight between the corners
)


class TrackError(Exception):
    """A problem of the track itself; ``where`` is "line N", a column name or a waypoint key."""

    def __init__(self, where: str, message: str):
        super().__init__(where, message)
        self.where = where
        self.message = message


def read_track_csv(text: str, max_speed: float) -> dict[str, np.ndarray]:
    """Columns of a track file (header line, then one row per point; '#' starts a comment line).
    A leading UTF-8 byte-order mark (what spreadsheet programs write) is not part of the header;
    lines may end in CRLF."""
    text = text.removeprefix("\ufeff")
    lines = [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1)]
    lines = [(n, line) for n, line in lines if line and not line.startswith("#")]
    if not lines:
        raise TrackError("line 1", f"no header: expected the columns {', '.join(REQUIRED_COLUMNS)}")
    header_line, header = lines[0]
    names = [c.strip() for c in header.split(",")]
    for name in names:
        if name not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            raise TrackError(
                f"line {header_line}",
                f"unknown column {name!r}; columns: "
                f"{', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}",
            )
    for name in REQUIRED_COLUMNS:
        if name not in names:
            raise TrackError(
                f"line {header_line}",
                f"missing column {name!r} (required: {', '.join(REQUIRED_COLUMNS)})",
            )
    if len(set(names)) != len(names):
        raise TrackError(f"line {header_line}", "a column is named twice")
    rows = lines[1:]
    if len(rows) < 4:
        raise TrackError(
            f"line {header_line}", f"{len(rows)} points: a track needs at least 4 (a cubic spline)"
        )
    if len(rows) > MAX_TRACK_POINTS:
        raise TrackError(
            f"line {rows[MAX_TRACK_POINTS][0]}", f"more than {MAX_TRACK_POINTS} points"
        )
    values = np.empty((len(rows), len(names)))
    for i, (n, line) in enumerate(rows):
        cells = line.split(",")
        if len(cells) != len(names):
            raise TrackError(
                f"line {n}", f"{len(cells)} values, the header has {len(names)} columns"
            )
        for j, cell in enumerate(cells):
            try:
                v = float(cell)
            except ValueError:
                raise TrackError(
                    f"line {n}", f"{names[j]}: {cell.strip()!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise TrackError(f"line {n}", f"{names[j]}: {cell.strip()} is not a finite number")
            values[i, j] = v
    col = {name: values[:, j] for j, name in enumerate(names)}
    line_of = [n for n, _ in rows]
    for i in range(len(rows)):
        if abs(col[LAT][i]) > 90.0 or not -180.0 <= col[LON][i] <= 360.0:
            raise TrackError(
                f"line {line_of[i]}", "latitude beyond +-90 deg or longitude beyond [-180, 360] deg"
            )
        if i and not col[TIME][i] > col[TIME][i - 1]:
            raise TrackError(
                f"line {line_of[i]}",
                f"time {col[TIME][i]:g} s does not increase (previous row {col[TIME][i - 1]:g} s)",
            )
        if SPEED in col and col[SPEED][i] < 0.0:
            raise TrackError(f"line {line_of[i]}", "speed_m_s must be >= 0")
    lat, lon = np.radians(col[LAT]), np.unwrap(np.radians(col[LON]))
    for i in range(1, len(rows)):
        dist = rhumb_distance(lat[i - 1], lon[i - 1], lat[i], lon[i])
        dt = col[TIME][i] - col[TIME][i - 1]
        if dist > max_speed * dt:
            raise TrackError(
                f"line {line_of[i]}",
                f"a jump of {dist / 1e3:.4g} km in {dt:g} s from the previous row "
                f"({dist / dt:.4g} m/s, beyond any vessel: <= {max_speed:g} m/s)",
            )
    out = {"t": col[TIME], "lat": lat, "lon": lon, "line": np.asarray(line_of)}
    if HEADING in col:
        out["heading"] = np.unwrap(np.radians(col[HEADING]))
    return out


def rhumb_distance(lat0, lon0, lat1, lon1) -> float:
    """Distance (m) along the rhumb line on a sphere of the WGS-84 semi-major axis: a plausibility
    measure."""
    dlat = lat1 - lat0
    mean_cos = math.cos(0.5 * (lat0 + lat1))
    return WGS84_A * math.hypot(dlat, mean_cos * (lon1 - lon0))


def waypoint_points(lat, lon, speed, turn_rate: float) -> dict[str, np.ndarray]:
    """Points of a waypoint track: straight (rhumb) legs at the legs' speeds (speed[i] is the speed
    of the leg arriving at waypoint i), each corner rounded by a circular arc tangent to both legs,
    of radius (mean speed of the two legs) / turn_rate, flown with the speed changing linearly from
    one leg's to the next's; knots every WAYPOINT_KNOT_INTERVAL along the legs and at least 8 per
    arc (at most 5 s apart). The track passes the first and the last waypoint, and each corner at r
    (1 / cos(theta / 2) - 1) inside it (theta the course change). Raises TrackError(waypoint index,
    ...) where a corner's arc needs more than half of a leg."""
    n = len(lat)
    corners = {}
    for i in range(1, n - 1):
        rm, rn = _radii(lat[i])
        local = lambda j: np.array(
            [(lat[j] - lat[i]) * rm, (lon[j] - lon[i]) * rn * math.cos(lat[i])]
        )  # noqa: E731
        back, ahead = -local(i - 1), local(i + 1)
        d_in, d_out = back / np.linalg.norm(back), ahead / np.linalg.norm(ahead)
        theta = math.atan2(d_in[0] * d_out[1] - d_in[1] * d_out[0], float(d_in @ d_out))
        if abs(theta) < 1e-9:
            continue
        r = 0.5 * (speed[i] + speed[i + 1]) / turn_rate
        tangent = r * math.tan(0.5 * abs(theta))
        if tangent > 0.5 * min(np.linalg.norm(back), np.linalg.norm(ahead)):
            raise TrackError(
                str(i),
                f"the {math.degrees(abs(theta)):.3g} deg corner needs {tangent:.4g} m of each "
                f"leg at this speed and turn rate (radius {r:.4g} m), more than half a leg",
            )
        corners[i] = (d_in, d_out, theta, r, tangent, rm, rn)

    def geo(i, x):
        rm, rn = corners[i][5], corners[i][6]
        return lat[i] + x[0] / rm, lon[i] + x[1] / (rn * math.cos(lat[i]))

    t, la, lo = [0.0], [lat[0]], [lon[0]]
    for i in range(1, n):
        start = (la[-1], lo[-1])
        stop = geo(i, -corners[i][0] * corners[i][4]) if i in corners else (lat[i], lon[i])
        leg = rhumb_distance(*start, *stop) / speed[i]
        steps = max(1, int(math.ceil(leg / WAYPOINT_KNOT_INTERVAL)))
        t0 = t[-1]
        for k in range(1, steps + 1):
            f = k / steps
            t.append(t0 + f * leg)
            la.append(start[0] + f * (stop[0] - start[0]))
            lo.append(start[1] + f * (stop[1] - start[1]))
        if i not in corners:
            continue
        d_in, _, theta, r, tangent, _, _ = corners[i]
        side = 1.0 if theta > 0.0 else -1.0
        psi0 = math.atan2(d_in[1], d_in[0])
        centre = -d_in * tangent - side * r * np.array([math.sin(psi0), -math.cos(psi0)])
        v0, v1 = speed[i], speed[i + 1]
        duration = 2.0 * r * abs(theta) / (v0 + v1)
        steps = max(8, int(math.ceil(duration / 5.0)))
        t0 = t[-1]
        for k in range(1, steps + 1):
            tau = duration * k / steps
            psi = psi0 + side * (v0 * tau + 0.5 * (v1 - v0) * tau * tau / duration) / r
            p = geo(i, centre + side * r * np.array([math.sin(psi), -math.cos(psi)]))
            t.append(t0 + tau)
            la.append(p[0])
            lo.append(p[1])
    return {"t": np.asarray(t), "lat": np.asarray(la), "lon": np.asarray(lo)}


def _radii(lat: float) -> tuple[float, float]:
    w = 1.0 - WGS84_E2 * math.sin(lat) ** 2
    rn = WGS84_A / math.sqrt(w)
    return rn * (1.0 - WGS84_E2) / w, rn


def snap_times(t: np.ndarray, dt: float) -> np.ndarray:
    """Times from the first point, rounded to whole multiples of dt."""
    return np.round((t - t[0]) / dt) * dt


def splines(t, lat, lon, heading=None):
    """The track's cubic splines (scipy CubicSpline, not-a-knot): latitude and longitude offsets
    from the first point, and the heading (the given one, or the course over ground of the position
    spline at the points)."""
    from scipy.interpolate import CubicSpline

    s_lat = CubicSpline(t, lat - lat[0])
    s_lon = CubicSpline(t, lon - lon[0])
    if heading is None:
        vn, ve = ned_velocity(s_lat, s_lon, lat[0], t)
        slow = np.hypot(vn, ve) < MIN_COURSE_SPEED
        if slow.any():
            return s_lat, s_lon, int(np.argmax(slow))
        heading = np.unwrap(np.arctan2(ve, vn))
    return s_lat, s_lon, CubicSpline(t, heading)


def ned_velocity(s_lat, s_lon, lat0: float, t, h: float = 0.0):
    """North and east velocity of the spline track (the kernel's track_velocity, numpy)."""
    lat = lat0 + s_lat(t)
    w = 1.0 - WGS84_E2 * np.sin(lat) ** 2
    rn = WGS84_A / np.sqrt(w)
    rm = rn * (1.0 - WGS84_E2) / w
    return (rm + h) * s_lat(t, 1), (rn + h) * np.cos(lat) * s_lon(t, 1)


def piece_coefficients(spline) -> np.ndarray:
    """(pieces, 7) ascending coefficients in t - t_knot of a scipy cubic spline (zero-padded to
    degree 6)."""
    c = np.zeros((spline.c.shape[1], 7))
    c[:, :4] = spline.c[::-1].T
    return c
