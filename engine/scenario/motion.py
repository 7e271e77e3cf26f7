"""[motion]: the mean motion, a chain of ``[[motion.segment]]`` entries (or a track: track.py).

The ship starts at ``initial.speed`` on ``initial.course`` and flies the segments in order. If the
segments end before the run does, the ship continues straight at its final speed; segments that run
past the end of the run are truncated. ``motion.transition`` > 0 joins the segments smoothly
(engine/physics/mean_motion.py); 0, the default, keeps the step changes of acceleration and turn
rate, so files without the key keep their meaning and numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics import mean_motion
from ..physics.choices import VelocityModel
from . import keys as k
from .keys import Invalid, Table
from .limits import MAX_ACCELERATION, MAX_RATE, MAX_SPEED
from .track import WAYPOINT

MAX_SEGMENTS = 32
MAX_PIECES = 4096  # pieces of a segment chain (zig-zag legs and transitions included)
SEGMENT_KINDS = ("straight", "accelerate", "turn", "moored", "speed", "zigzag")
TURN_DIRECTIONS = ("shortest", "starboard", "port")
SIDES = ("starboard", "port")
_SEGMENT_EXTRAS = {  # optional keys allowed beside kind and duration
    "straight": (),
    "accelerate": ("acceleration",),
    "turn": ("acceleration", "turn_rate", "turn", "to_course", "direction"),
    "moored": (),
    "speed": ("speed", "acceleration"),
    "zigzag": ("angle", "turn_rate", "legs", "first"),
}


@dataclass(frozen=True)
class Segment:
    """One piece of the mean motion: constant along-track acceleration and turn rate."""

    kind: str
    """one of SEGMENT_KINDS (a zig-zag is several "zigzag" segments)"""
    duration: float
    """length of the segment, s"""
    acceleration: float
    """m/s^2, along the track"""
    turn_rate: float
    """rad/s, course change rate"""


SEGMENT = k.tables(
    "segment",
    f"segments flown in order (at most {MAX_SEGMENTS}); after the last one the ship goes "
    "straight on",
    [
        k.string(
            "kind",
            (
                "moored (speed 0), straight (hold course and speed), accelerate (along the "
                "track), speed (change speed to a value), turn (by an angle or to a course), or"
                " zigzag"
            ),
            choices=SEGMENT_KINDS,
            required=True,
            example="turn",
        ),
        k.quantity(
            "duration",
            "time",
            (
                "segment length (a whole multiple of dt); a speed or turn segment may give the "
                "change and its rate instead (its duration is then rounded to whole updates and"
                " the rate adjusted so the change is exact)"
            ),
            required=True,
            example="180 s",
        ),
        k.quantity(
            "acceleration",
            "accel",
            (
                "along-track acceleration (accelerate and turn segments); for a speed segment "
                "the rate of the speed change (or give duration)"
            ),
            default="0 m/s^2",
            example="1.5 m/s^2",
        ),
        k.quantity(
            "turn_rate",
            "rate",
            (
                "course rate of a turn segment (with duration: signed; with turn or to_course: "
                "its magnitude); for a zigzag the rate of every leg"
            ),
            example="0.5 deg/s",
        ),
        k.quantity(
            "turn",
            "angle",
            (
                "total course change of a turn segment (with duration or turn_rate; its sign is"
                " the side, + to starboard)"
            ),
            example="90 deg",
        ),
        k.quantity(
            "to_course",
            "angle",
            (
                "course a turn segment turns to (from the nominal course: initial.course and "
                "the turns before it)"
            ),
            example="180 deg",
        ),
        k.string(
            "direction",
            "which way a to_course turn goes",
            default="shortest",
            choices=TURN_DIRECTIONS,
        ),
        k.quantity(
            "speed",
            "speed",
            "speed a speed segment changes to",
            required=True,
            example="10 kn",
        ),
        k.quantity(
            "angle",
            "angle",
            (
                "zigzag: heading switch angle about the base course (IMO MSC.137(76) zig-zag "
                "pattern, kinematic: no overshoot)"
            ),
            required=True,
            example="10 deg",
        ),
        k.integer(
            "legs",
            (
                "zigzag: number of heading switches at +-angle; a last leg returns to the base "
                "course"
            ),
            default=4,
            example=4,
        ),
        k.string(
            "first",
            "zigzag: side of the first swing",
            default="starboard",
            choices=SIDES,
        ),
    ],
)

MOTION = k.table(
    "motion",
    "the mean motion: a chain of segments, or a track (motion.track or [[motion.waypoint]])",
    [
        k.string(
            "velocity_model",
            (
                "ground velocity: along the course over ground, or the seed's eq. 4 V^n = C_b^n"
                " V^b (the track swings with the attitude)"
            ),
            default=VelocityModel.COURSE.label,
            choices=VelocityModel.labels(),
        ),
        SEGMENT,
        k.quantity(
            "transition",
            "time",
            (
                "smooth joins of the segments: each change of acceleration and turn rate "
                "blended by a quintic smoothstep over this time centred on the segment boundary"
                " (over [0, T] at t = 0), so specific force and body rate stay continuous, the "
                "speed and course after it those of the steps; 0 keeps the steps (a whole "
                "multiple of dt, at most each segment's length)"
            ),
            default="0 s",
            example="10 s",
        ),
        k.string(
            "track",
            (
                "CSV file of a voyage (path relative to the scenario file): a header naming the"
                " columns time_s, latitude_deg, longitude_deg, optionally speed_m_s (read, not "
                "used) and heading_deg (the hull heading; else the course over ground), '#' "
                "comment lines; the ship follows a C2 cubic spline through the points in time "
                "(engine/physics/track.py), starting at the first point; times rounded to whole"
                " multiples of dt; no segments, initial position, course or speed with it"
            ),
            example="logged-voyage.csv",
        ),
        WAYPOINT,
        k.quantity(
            "waypoint_turn_rate",
            "rate",
            (
                "turn rate of the arcs that round a waypoint track's corners (radius = the mean"
                " speed of the two legs / this rate)"
            ),
            default="1 deg/s",
            example="1 deg/s",
        ),
    ],
)


def read_velocity_model(motion: Table) -> str:
    velocity_model = motion.string("velocity_model")
    # read before the segment tables, so that a malformed value among them is reported first
    motion.quantity("transition")
    motion.string("track")
    motion.quantity("waypoint_turn_rate")
    return velocity_model


def read_segments(motion: Table, dt: float, speed: float, course: float = 0.0):
    """The segments, and the duration key of the table each came from (a zig-zag makes several)."""
    tables = motion.tables("segment")
    if len(tables) > MAX_SEGMENTS:
        raise Invalid(
            motion.child("segment"), f"at most {MAX_SEGMENTS} segments, got {len(tables)}"
        )
    segments, keys = [], []
    for table in tables:
        for segment in _segment(table, dt, speed, course):
            speed = _speed_after(segment, speed, table)
            course += segment.turn_rate * segment.duration
            segments.append(segment)
            keys.append(table.child("duration"))
    return tuple(segments), keys


def _whole_updates(value: float, dt: float) -> float:
    """A duration rounded to whole updates (at least one)."""
    return max(1, round(value / dt)) * dt


def _segment(table: Table, dt: float, speed: float, course: float) -> list[Segment]:
    kind = table.string("kind")
    for name in SEGMENT.allowed()[2:]:
        if table.has(name) and name not in _SEGMENT_EXTRAS[kind]:
            raise Invalid(table.child(name), f"not allowed in a {kind!r} segment")
    if kind == "zigzag":
        return _zigzag(table, dt)
    derived = (
        kind == "speed"
        and table.has("acceleration")
        or kind == "turn"
        and table.has("turn_rate")
        and (table.has("turn") or table.has("to_course"))
    )
    if derived and table.has("duration"):
        change = "speed" if kind == "speed" else "to_course" if table.has("to_course") else "turn"
        raise Invalid(
            table.child(change), f"give two of duration, {change} and its rate, not all three"
        )
    duration = None if derived else k.positive(table.quantity("duration"), table.child("duration"))
    if duration is not None and k.multiple(duration, dt) is None:
        raise Invalid(table.child("duration"), f"must be a whole multiple of run.dt ({dt:g} s)")
    if kind == "speed":
        return [_speed_change(table, dt, speed, duration)]
    acceleration = table.quantity("acceleration", required=kind == "accelerate")
    k.at_most(
        acceleration, MAX_ACCELERATION, table.child("acceleration"), "m/s^2", "beyond any vessel"
    )
    turn_rate = 0.0
    if kind == "turn":
        duration, turn_rate = _turn(table, duration, dt, course)
    k.at_most(
        turn_rate,
        MAX_RATE,
        table.child("turn" if table.has("turn") else "turn_rate"),
        "rad/s",
        "a turn rate beyond any vessel",
    )
    return [Segment(kind, duration, acceleration, turn_rate)]


def _speed_change(table: Table, dt: float, speed: float, duration: float | None) -> Segment:
    """Change speed to a value: at a given acceleration (the duration is rounded to whole updates
    and the acceleration adjusted so the speed is exact) or over a given duration."""
    target = k.at_least(table.quantity("speed"), 0.0, table.child("speed"))
    k.at_most(target, MAX_SPEED, table.child("speed"), "m/s", "beyond any vessel")
    change = target - speed
    if duration is None:
        rate = k.positive(
            abs(table.quantity("acceleration", default=None)), table.child("acceleration")
        )
        k.at_most(rate, MAX_ACCELERATION, table.child("acceleration"), "m/s^2", "beyond any vessel")
        if change == 0.0:
            raise Invalid(
                table.child("speed"),
                f"the ship is already at {target:g} m/s: give a duration to hold it",
            )
        duration = _whole_updates(abs(change) / rate, dt)
    return Segment("speed", duration, change / duration, 0.0)


def _turn(table: Table, duration: float | None, dt: float, course: float) -> tuple[float, float]:
    """(duration, turn rate) of a turn: two of duration, turn (or to_course) and turn_rate."""
    if table.has("to_course"):
        if table.has("turn"):
            raise Invalid(table.child("to_course"), "give turn or to_course, not both")
        turn = _course_change(
            course,
            table.quantity("to_course"),
            table.string("direction"),
        )
        if duration is not None and table.has("turn_rate"):
            raise Invalid(
                table.child("turn_rate"),
                "give two of duration, to_course and turn_rate, not all three",
            )
    elif table.has("direction"):
        raise Invalid(table.child("direction"), "only with to_course")
    elif duration is not None:
        return duration, _turn_rate(table, duration)
    else:
        turn = table.quantity("turn")
    if duration is None:
        rate = k.positive(abs(table.quantity("turn_rate")), table.child("turn_rate"))
        k.at_most(
            rate, MAX_RATE, table.child("turn_rate"), "rad/s", "a turn rate beyond any vessel"
        )
        if turn == 0.0:
            raise Invalid(
                table.child("to_course" if table.has("to_course") else "turn"),
                "no course change: give a duration to hold the course",
            )
        duration = _whole_updates(abs(turn) / rate, dt)
    return duration, turn / duration


def _course_change(course: float, target: float, direction: str) -> float:
    """Course change from the (nominal) course to a target course, the shortest way or to a side."""
    change = math.remainder(target - course, 2.0 * math.pi)
    if direction == "starboard" and change < 0.0:
        change += 2.0 * math.pi
    elif direction == "port" and change > 0.0:
        change -= 2.0 * math.pi
    return change


def _zigzag(table: Table, dt: float) -> list[Segment]:
    """The heading pattern of a zig-zag manoeuvre (IMO Resolution MSC.137(76), Standards for ship
    manoeuvrability, 2002, and MSC/Circ.1053: the heading is swung to +-angle about the base course
    and reversed there): a turn to the first side by angle, then legs - 1 turns of 2 angle
    alternating, then a turn back to the base course, all at turn_rate (rounded so that every leg is
    whole updates and the angle exact). Kinematic: no rudder or hull dynamics, so no overshoot."""
    angle = k.positive(table.quantity("angle"), table.child("angle"))
    if angle >= math.pi / 2:
        raise Invalid(table.child("angle"), "must be < 90 deg")
    rate = k.positive(abs(table.quantity("turn_rate", required=True)), table.child("turn_rate"))
    k.at_most(rate, MAX_RATE, table.child("turn_rate"), "rad/s", "a turn rate beyond any vessel")
    legs = table.integer("legs")
    if not 1 <= legs <= MAX_PIECES // 4:
        raise Invalid(table.child("legs"), f"must be between 1 and {MAX_PIECES // 4}")
    sign = 1.0 if table.string("first") == "starboard" else -1.0
    half = _whole_updates(angle / rate, dt)
    rate = sign * angle / half
    out = [Segment("zigzag", half, 0.0, rate)]
    for leg in range(1, legs):
        out.append(Segment("zigzag", 2.0 * half, 0.0, -rate if leg % 2 else rate))
    out.append(Segment("zigzag", half, 0.0, rate if legs % 2 == 0 else -rate))
    return out


def read_transition(motion: Table, fields: dict, keys: list[str]) -> float:
    """Smooth joins of the segments (engine/physics/mean_motion.py); 0 keeps the steps."""
    T = k.at_least(motion.quantity("transition"), 0.0, motion.child("transition"))
    if T == 0.0:
        return 0.0
    dt = fields["dt"]
    if k.multiple(T, dt) is None:
        raise Invalid(motion.child("transition"), f"must be a whole multiple of run.dt ({dt:g} s)")
    T = k.multiple(T, dt) * dt
    segments, duration = fields["segments"], fields["duration"]
    keys = keys + [motion.child("transition")]  # the straight continuation after the last segment
    profile = mean_motion.step_profile(segments, duration)
    if len(profile) * 2 > MAX_PIECES:
        raise Invalid(
            motion.child("segment"), f"more than {MAX_PIECES} pieces with the transitions"
        )
    # each change needs T/2 on either side of its boundary (T after t = 0) inside its two segments
    prev, reach = (0.0, 0.0), 0.0
    for i, (t0, length, a, r) in enumerate(profile):
        if (a, r) == prev:
            continue
        start = 0.0 if t0 == 0.0 else t0 - 0.5 * T
        if start < reach - 1e-9 * T:
            raise Invalid(
                keys[i - 1],
                f"too short for the transitions at its ends (motion.transition = {T:g} s)",
            )
        if start + T > t0 + length + 1e-9 * T and t0 + length < duration:
            raise Invalid(keys[i], f"too short for its transition (motion.transition = {T:g} s)")
        reach, prev = start + T, (a, r)
    pieces = mean_motion.smooth_pieces(segments, fields["speed"], T, duration)
    ends = np.append(pieces["t0"][1:], duration)
    for t0, t1, speed in zip(pieces["t0"], ends, pieces["speed"]):
        v = mean_motion.evaluate(speed, np.linspace(0.0, max(t1 - t0, 0.0), 65))
        i = max(j for j, p in enumerate(profile) if p[0] <= t0 + 1e-9)
        if v.min() < -1e-9 * max(1.0, abs(v).max()):
            raise Invalid(
                keys[i],
                f"the speed would go negative in the transition from {t0:g} s "
                f"({v.min():.3g} m/s); lengthen the segment or shorten motion.transition",
            )
        if v.max() > MAX_SPEED:
            raise Invalid(
                keys[i],
                f"the speed would reach {v.max():.6g} m/s in the transition from {t0:g} s, "
                f"beyond any vessel (<= {MAX_SPEED:g} m/s)",
            )
    return T


def _turn_rate(table: Table, duration: float) -> float:
    if table.has("turn_rate") and table.has("turn"):
        raise Invalid(table.child("turn"), "give turn_rate or turn, not both")
    if table.has("turn"):
        return table.quantity("turn") / duration
    if not table.has("turn_rate"):
        raise Invalid(
            table.child("turn_rate"), "missing required key (or give turn, the total course change)"
        )
    return table.quantity("turn_rate")


def _speed_after(segment: Segment, speed: float, table: Table) -> float:
    """Speed at the end of ``segment``; speed is linear within a segment, so checking the end
    suffices."""
    tolerance = 1e-9 * max(1.0, speed)
    if segment.kind == "moored":
        if speed > tolerance:
            raise Invalid(
                table.child("kind"),
                f"a moored segment needs speed 0 at its start (it is {speed:g} m/s)",
            )
        return 0.0
    end = speed + segment.acceleration * segment.duration
    if end < -tolerance:
        raise Invalid(
            table.child("acceleration"),
            f"speed would go negative in this segment ({end:g} m/s at its end)",
        )
    if end > MAX_SPEED:
        raise Invalid(
            table.child("acceleration" if segment.acceleration else "kind"),
            f"the speed would reach {end:.6g} m/s in this segment, beyond any vessel "
            f"(<= {MAX_SPEED:g} m/s)",
        )
    centripetal = max(speed, end) * abs(segment.turn_rate)
    if centripetal > MAX_ACCELERATION:
        raise Invalid(
            table.child("turn" if table.has("turn") else "turn_rate"),
            f"{centripetal:.6g} m/s^2 of centripetal acceleration at {max(speed, end):g} m/s, "
            "beyond any "
            f"vessel (<= {MAX_ACCELERATION:g} m/s^2)",
        )
    return max(end, 0.0)
