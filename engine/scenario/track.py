"""A track as the motion: ``motion.track`` (a CSV log of time, latitude, longitude, optionally speed
and heading) or ``[[motion.waypoint]]`` entries, made a C2 spline in time
(engine/physics/track.py); the start position, course and speed are then the track's."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..physics import track as tracks
from ..physics.choices import VelocityModel
from . import keys as k
from .keys import Invalid, ScenarioError, Table
from .limits import MAX_ACCELERATION, MAX_RATE, MAX_SPEED, POLE_LIMIT_DEG


@dataclass(frozen=True)
class Track:
    """A track's points: time from the first point (s, whole multiples of dt), latitude and
    longitude (rad, longitude unwrapped), heading (rad, unwrapped; empty for the course over
    ground), and where they came from."""

    source: str
    t: tuple[float, ...]
    lat: tuple[float, ...]
    lon: tuple[float, ...]
    heading: tuple[float, ...] = ()


WAYPOINT = k.tables(
    "waypoint",
    "waypoints of a track, in order (the first is the start): straight rhumb-line legs at the "
    "legs' speeds, each corner rounded by a circular arc at waypoint_turn_rate, made a C2 cubic "
    "spline in time like motion.track (knots every "
    f"{tracks.WAYPOINT_KNOT_INTERVAL:g} s along the legs, at most 5 s on the arcs)",
    [
        k.quantity(
            "latitude",
            "angle",
            "waypoint latitude",
            required=True,
            example="54.4 deg",
        ),
        k.quantity(
            "longitude",
            "angle",
            "waypoint longitude",
            required=True,
            example="10.2 deg",
        ),
        k.quantity(
            "speed",
            "speed",
            ("speed of the leg arriving at this waypoint (not on the first)"),
            required=True,
            example="12 kn",
        ),
    ],
)


def read_track(motion: Table, path: str, fields: dict, fleet: Table) -> Track | None:
    """The track of motion.track (a CSV file) or of [[motion.waypoint]]; sets the start fields from
    it."""
    waypoints = motion.tables("waypoint")
    file = motion.string("track")
    if file is None and not waypoints:
        return None
    if file is not None and waypoints:
        raise Invalid(motion.child("waypoint"), "give motion.track or motion.waypoint, not both")
    for name, why in (
        ("segment", "the track is the motion"),
        ("transition", "a track is smooth already"),
    ):
        if motion.has(name):
            raise Invalid(motion.child(name), f"not allowed with a track ({why})")
    if fields["velocity_model"] != VelocityModel.COURSE.label:
        raise Invalid(
            motion.child("velocity_model"), 'a track moves along the course over ground: "course"'
        )
    for name in ("course_sigma", "position_sigma"):
        if fields[name] != 0.0:
            raise Invalid(
                fleet.child(name),
                "not allowed with a track (the track fixes the start and the course)",
            )
    dt = fields["dt"]
    if file is not None:
        source = Path(path).parent / file
        try:
            data = k.read_regular_file(source, tracks.MAX_TRACK_BYTES)
            if len(data) > tracks.MAX_TRACK_BYTES:
                raise ScenarioError(
                    str(source), "", f"larger than {tracks.MAX_TRACK_BYTES >> 20} MiB"
                )
            points = tracks.read_track_csv(data.decode("utf-8"), MAX_SPEED)
        except OSError as err:
            raise Invalid(
                motion.child("track"), f"cannot read {str(source)!r}: {err.strerror or err}"
            ) from None
        except UnicodeDecodeError as err:
            raise ScenarioError(
                str(source), "", f"not UTF-8 text ({err.reason} at byte {err.start})"
            ) from None
        except tracks.TrackError as err:
            raise ScenarioError(str(source), err.where, err.message) from None
        where = lambda i: (str(source), f"line {points['line'][i]}")  # noqa: E731
    else:
        source = motion.child("waypoint")
        if len(waypoints) < 2:
            raise Invalid(source, "at least 2 waypoints")
        lat, lon, speed = [], [], []
        for i, w in enumerate(waypoints):
            lat.append(w.quantity("latitude"))
            lon.append(w.quantity("longitude"))
            if abs(math.degrees(lat[-1])) > POLE_LIMIT_DEG:
                raise Invalid(w.child("latitude"), f"beyond +-{POLE_LIMIT_DEG:g} deg")
            if i == 0:
                if w.has("speed"):
                    raise Invalid(
                        w.child("speed"),
                        "not allowed on the first waypoint (speed[i] is the speed of "
                        "the leg arriving at waypoint i)",
                    )
                speed.append(0.0)
                continue
            v = k.positive(w.quantity("speed"), w.child("speed"))
            speed.append(k.at_most(v, MAX_SPEED, w.child("speed"), "m/s", "beyond any vessel"))
            if tracks.rhumb_distance(lat[-2], lon[-2], lat[-1], lon[-1]) == 0.0:
                raise Invalid(w.child("latitude"), "the same point as the previous waypoint")
        rate = k.positive(
            motion.quantity("waypoint_turn_rate"),
            motion.child("waypoint_turn_rate"),
        )
        k.at_most(
            rate,
            MAX_RATE,
            motion.child("waypoint_turn_rate"),
            "rad/s",
            "a turn rate beyond any vessel",
        )
        try:
            points = tracks.waypoint_points(
                np.asarray(lat), np.unwrap(np.asarray(lon)), np.asarray(speed), rate
            )
        except tracks.TrackError as err:
            raise Invalid(f"{source}[{err.where}]", err.message) from None
        where = lambda i: (path, f"{source}")  # noqa: E731
    t = tracks.snap_times(points["t"], dt)
    close = np.flatnonzero(np.diff(t) <= 0.0)
    if close.size:
        raise ScenarioError(
            *where(close[0] + 1), f"less than run.dt ({dt:g} s) after the previous point"
        )
    if np.abs(np.degrees(points["lat"])).max() > POLE_LIMIT_DEG:
        raise ScenarioError(
            *where(int(np.argmax(np.abs(points["lat"])))),
            f"beyond +-{POLE_LIMIT_DEG:g} deg latitude",
        )
    if fields["duration"] > t[-1] + 1e-9 * dt:
        raise Invalid(
            "run.duration", f"{fields['duration']:g} s is longer than the track ({t[-1]:g} s)"
        )
    heading = points.get("heading")
    s_lat, s_lon, s_heading = tracks.splines(t, points["lat"], points["lon"], heading)
    if isinstance(s_heading, int):
        raise ScenarioError(
            *where(s_heading),
            f"the track's speed is below {tracks.MIN_COURSE_SPEED:g} m/s here, "
            "so its course over ground is undefined: give a heading_deg column",
        )
    # peak speed and acceleration of the spline (its ringing included) on a fine grid
    grid = np.linspace(0.0, t[-1], min(200_000, 20 * len(t)))
    vn, ve = tracks.ned_velocity(s_lat, s_lon, points["lat"][0], grid, fields["height"])
    for value, limit, unit in (
        (np.hypot(vn, ve), MAX_SPEED, "m/s"),
        (np.hypot(np.gradient(vn, grid), np.gradient(ve, grid)), MAX_ACCELERATION, "m/s^2"),
    ):
        worst = int(np.argmax(value))
        if value[worst] > limit:
            i = min(int(np.searchsorted(t, grid[worst])), len(t) - 1)
            raise ScenarioError(
                *where(i),
                f"the spline through the points reaches {value[worst]:.4g} {unit} near "
                f"here, beyond any vessel (<= {limit:g} {unit})",
            )
    fields.update(
        latitude=float(points["lat"][0]),
        longitude=float(points["lon"][0]),
        course=float(s_heading(0.0)),
        speed=float(np.hypot(vn[0], ve[0])),
    )
    return Track(
        str(source),
        tuple(float(v) for v in t),
        tuple(float(v) for v in points["lat"]),
        tuple(float(v) for v in points["lon"]),
        tuple(float(v) for v in heading) if heading is not None else (),
    )
