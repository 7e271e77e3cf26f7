"""[oscillation]: the sway on top of the mean motion (seed eq. 2).

Each angular channel is ``mean + sum A cos(omega t + phase)`` (at most ``MAX_TERMS`` terms); the
linear channels (surge, sway, heave) are displacements in m, in body axes for ``velocity_model =
"body"`` and in the level track frame (along-course, starboard, down) for ``"course"``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from . import keys as k
from .keys import Invalid, Table
from .limits import MAX_ACCELERATION, MAX_HEIGHT, MAX_RATE, MAX_SPEED, MIN_UPDATES_PER_PERIOD

MAX_TERMS = 4
ANGULAR = ("roll", "pitch", "yaw")
LINEAR = ("surge", "sway", "heave")
_CHANNEL = {
    "roll": "roll (about the bow axis)",
    "pitch": "pitch",
    "yaw": "yaw, added to the course",
    "surge": 'surge displacement (along the bow, or along the track for velocity_model = "course")',
    "sway": "sway displacement (starboard)",
    "heave": "heave displacement (down)",
}


@dataclass(frozen=True)
class Sinusoid:
    """One term A cos(omega t + phase) of an oscillation channel."""

    amplitude: float
    """A, rad (angular channels) or m (linear channels)"""
    omega: float
    """angular frequency, rad/s"""
    phase: float
    """phase at t = 0, rad"""


def _channel(name: str) -> k.Key:
    angular = name in ANGULAR
    return k.tables(
        name,
        f"sinusoids of the {_CHANNEL[name]}",
        [
            k.quantity(
                "amplitude",
                "angle" if angular else "length",
                "amplitude of the sinusoid (A in mean + sum A cos(omega t + phase))",
                required=True,
                example="5 deg" if angular else "1 m",
            ),
            k.quantity("period", "time", "its period (give period or frequency)", example="8 s"),
            k.quantity(
                "frequency",
                "frequency",
                "its frequency (give period or frequency)",
                example="0.125 Hz",
            ),
            k.quantity("phase", "angle", "its phase at t = 0", default="0 rad", example="pi/3 rad"),
        ],
    )


OSCILLATION = k.table(
    "oscillation",
    "angular and linear sway on top of the mean motion (seed eq. 2), at most "
    f"{MAX_TERMS} terms per channel",
    [
        k.quantity("roll_mean", "angle", "mean roll", default="0 rad", example="0 deg"),
        k.quantity("pitch_mean", "angle", "mean pitch", default="0 rad", example="0 deg"),
        k.quantity(
            "yaw_mean", "angle", "mean yaw offset from the course", default="0 rad", example="0 deg"
        ),
        *(_channel(name) for name in ANGULAR + LINEAR),
    ],
)


def read_oscillation(osc: Table, dt: float, height: float) -> dict[str, Any]:
    fields = {f"{axis}_mean": osc.quantity(f"{axis}_mean") for axis in ("roll", "pitch", "yaw")}
    for channel in ANGULAR:
        fields[channel] = _terms(osc, channel, dt)
        rate = sum(term.amplitude * term.omega for term in fields[channel])
        if rate > MAX_RATE:
            raise Invalid(
                osc.child(channel),
                f"peak angular rate {rate:.6g} rad/s (sum of amplitude x 2 pi / period) "
                f"is beyond any vessel (<= {MAX_RATE:g} rad/s)",
            )
    for channel in LINEAR:
        fields[channel] = _terms(osc, channel, dt)
        speed = sum(term.amplitude * term.omega for term in fields[channel])
        accel = sum(term.amplitude * term.omega**2 for term in fields[channel])
        if speed > MAX_SPEED:
            raise Invalid(
                osc.child(channel),
                f"peak velocity {speed:.6g} m/s is beyond any vessel (<= {MAX_SPEED:g} m/s)",
            )
        if accel > MAX_ACCELERATION:
            raise Invalid(
                osc.child(channel),
                f"peak acceleration {accel:.6g} m/s^2 (sum of amplitude x (2 pi / "
                f"period)^2) is beyond any vessel (<= {MAX_ACCELERATION:g} m/s^2)",
            )
    heave = sum(term.amplitude for term in fields["heave"])
    if abs(height) + heave > MAX_HEIGHT:
        raise Invalid(
            osc.child("heave"),
            f"initial.height plus the heave amplitudes reaches {abs(height) + heave:g} m,"
            f" beyond the validated |height| <= {MAX_HEIGHT:g} m",
        )
    peak_pitch = abs(fields["pitch_mean"]) + sum(term.amplitude for term in fields["pitch"])
    if peak_pitch >= math.pi / 2:
        raise Invalid(
            osc.child("pitch"),
            "pitch_mean plus the amplitudes reaches 90 deg (Euler-angle singularity)",
        )
    return fields


def _terms(osc: Table, channel: str, dt: float) -> tuple[Sinusoid, ...]:
    tables = osc.tables(channel)
    if len(tables) > MAX_TERMS:
        raise Invalid(osc.child(channel), f"at most {MAX_TERMS} terms, got {len(tables)}")
    return tuple(_term(table, dt) for table in tables)


def _term(table: Table, dt: float) -> Sinusoid:
    amplitude = k.at_least(table.quantity("amplitude"), 0.0, table.child("amplitude"))
    if table.has("period") and table.has("frequency"):
        raise Invalid(table.child("frequency"), "give period or frequency, not both")
    if table.has("frequency"):
        key = table.child("frequency")
        omega = k.positive(table.quantity("frequency"), key)
    elif table.has("period"):
        key = table.child("period")
        omega = 2.0 * math.pi / k.positive(table.quantity("period"), key)
    else:
        raise Invalid(table.child("period"), "missing required key (or give frequency)")
    period = 2.0 * math.pi / omega
    if period < MIN_UPDATES_PER_PERIOD * dt * (1.0 - k.MULTIPLE_RTOL):
        raise Invalid(
            key,
            f"a period of {period:.6g} s is shorter than {MIN_UPDATES_PER_PERIOD} updates of "
            "run.dt "
            f"({dt:g} s): the update cannot represent this motion (at 2 dt it aliases to none); "
            "lengthen the period or shorten run.dt",
        )
    return Sinusoid(amplitude, omega, table.quantity("phase"))
