"""The navigation tables: [initial_error], [alignment], and how [[aiding]], [filter] and [damping]
go together (a filter or a damping uses the aiding sources; an alignment runs the filter at the
mooring and replaces the initial error)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..physics.choices import VerticalChannel
from . import keys as k
from .aiding import read_source
from .damping import read_damping
from .estimator import InitialError, read_filter
from .keys import Invalid, Table

INITIAL_ERROR = k.table(
    "initial_error",
    "each ship's INS initialisation error, drawn per ship and axis from N(0, sigma^2) (counter "
    "RNG domain 9); without the table the INS starts exactly at the truth",
    [
        k.triad(
            "attitude",
            "small_angle",
            (
                "1-sigma of the attitude error phi about north, east, down (C_nav = (I - [phi "
                "x]) C_true)"
            ),
            minimum=0.0,
            example="20 arcsec",
        ),
        k.triad(
            "velocity",
            "speed",
            (
                "1-sigma of the north, east, down velocity error (down: kept only with "
                'run.vertical_channel = "free")'
            ),
            minimum=0.0,
            example="0.05 m/s",
        ),
        k.triad(
            "position",
            "length",
            (
                "1-sigma of the north, east, down position error (down: kept only with "
                'run.vertical_channel = "free")'
            ),
            minimum=0.0,
            example="5 m",
        ),
    ],
)


@dataclass(frozen=True)
class Alignment:
    """Coarse (analytic, from the first `coarse` seconds of increments) then fine alignment by the
    filter at the mooring (zero velocity, known position) until `duration`; navigation goes on from
    its result."""

    duration: float
    """s, end of the fine alignment"""
    coarse: float
    """s, end of the coarse alignment"""
    velocity_noise: tuple[float, float, float]
    """assumed 1-sigma of the zero-velocity fix, m/s"""
    position_noise: tuple[float, float, float]
    """assumed 1-sigma of the known-position fix, m"""
    level_sigma: float
    """assumed 1-sigma of the coarse level error, rad"""
    heading_sigma: float
    """assumed 1-sigma of the coarse heading error, rad"""


ALIGNMENT = k.table(
    "alignment",
    "alignment at the mooring before navigation (needs a [filter] and a first moored segment at "
    "least as long; replaces [initial_error]): coarse alignment in the inertial frame from the "
    "increments of the first `coarse` seconds (the specific force integrated in the body-inertial "
    "frame at half and all of it against its analytic value, TRIAD), then fine alignment by the "
    "filter with zero-velocity and known-position measurements at its propagation rate until "
    "`duration`",
    [
        k.quantity(
            "duration",
            "time",
            ("end of the fine alignment (the navigation goes on from its result)"),
            required=True,
            example="900 s",
        ),
        k.quantity(
            "coarse",
            "time",
            "length of the coarse alignment (shorter than duration)",
            default="60 s",
            example="60 s",
        ),
        k.triad(
            "velocity_noise",
            "speed",
            (
                "assumed 1-sigma of the zero-velocity measurement (the sway it leaves out); "
                "default 0.01 m/s"
            ),
            minimum=0.0,
            example="0.01 m/s",
        ),
        k.triad(
            "position_noise",
            "length",
            ("assumed 1-sigma of the known-position measurement; default 0.1 m"),
            minimum=0.0,
            example="0.1 m",
        ),
        k.quantity(
            "level_sigma",
            "angle",
            ("assumed 1-sigma of the coarse level error (the filter's P after the coarse step)"),
            default="0.1 deg",
            example="0.1 deg",
        ),
        k.quantity(
            "heading_sigma",
            "angle",
            "assumed 1-sigma of the coarse heading error",
            default="2 deg",
            example="2 deg",
        ),
    ],
)


def read_navigation(root: Table, fields: dict, duration_key: str = "run.duration") -> dict:
    """[initial_error], [[aiding]], [filter], [alignment] and [damping]: a filter or a damping with
    aiding sources, or none of them (free inertial)."""
    out: dict[str, Any] = {}
    warnings: list[tuple[str, str]] = []
    err = root.table("initial_error")
    if root.has("initial_error"):
        out["initial_error"] = InitialError(
            err.triad("attitude"), err.triad("velocity"), err.triad("position")
        )
        vertical = fields["vertical_channel"] != VerticalChannel.FREE.label
        if vertical and (out["initial_error"].velocity[2] or out["initial_error"].position[2]):
            warnings.append(
                (
                    err.child("position" if out["initial_error"].position[2] else "velocity"),
                    f"the down component is overwritten by run.vertical_channel = "
                    f"{fields['vertical_channel']!r} (only 'free' keeps a vertical error)",
                )
            )
    aiding = tuple(read_source(t, fields, duration_key) for t in root.tables("aiding"))
    filt = root.table("filter")
    align = read_alignment(root.table("alignment"), fields) if root.has("alignment") else None
    if root.has("damping") and root.has("filter"):
        raise Invalid(
            "damping",
            "give [damping] or [filter], not both: classical damping is the alternative to "
            "the Kalman filter",
        )
    damping = root.table("damping")
    if root.has("damping"):
        out["damping"] = read_damping(damping, fields, aiding, warnings, duration_key)
        out["aiding"] = aiding
    if aiding and not root.has("filter") and not root.has("damping"):
        raise Invalid(
            "filter", "missing table: [[aiding]] needs a [filter] (or a [damping]) to use its fixes"
        )
    if align is not None and not root.has("filter"):
        raise Invalid("filter", "missing table: [alignment] runs the [filter] at the mooring")
    if align is not None and root.has("initial_error"):
        raise Invalid(
            "initial_error",
            "give [initial_error] or [alignment]: the alignment's result is the initial error",
        )
    out["alignment"] = align
    if root.has("filter"):
        if not aiding and align is None:
            raise Invalid(
                "aiding", "missing: a [filter] needs an [[aiding]] source or an [alignment]"
            )
        if fields["vertical_channel"] == VerticalChannel.HOLD.label:
            raise Invalid(
                "run.vertical_channel",
                "'hold' is not modelled by the filter: use 'truth' or 'free'",
            )
        out["filter"] = read_filter(
            filt, fields, aiding, out.get("initial_error"), warnings, align is not None
        )
        out["aiding"] = aiding
    out["warnings"] = tuple(warnings)
    return out


def read_alignment(table: Table, fields: dict) -> Alignment:
    dt = fields["dt"]
    duration = table.quantity("duration")
    coarse = table.quantity("coarse")
    vel = table.triad("velocity_noise")
    pos = table.triad("position_noise")
    out = Alignment(
        duration,
        coarse,
        vel if table.has("velocity_noise") else (0.01,) * 3,
        pos if table.has("position_noise") else (0.1,) * 3,
        k.at_least(table.quantity("level_sigma"), 0.0, table.child("level_sigma")),
        k.at_least(table.quantity("heading_sigma"), 0.0, table.child("heading_sigma")),
    )
    for name, value in (("coarse", coarse), ("duration", duration)):
        if k.multiple(value, dt) is None:
            raise Invalid(table.child(name), f"must be a whole multiple of run.dt ({dt:g} s)")
    if not coarse < duration:
        raise Invalid(
            table.child("coarse"), f"must be shorter than alignment.duration ({duration:g} s)"
        )
    for name in ("velocity_noise", "position_noise"):
        if not all(v > 0.0 for v in getattr(out, name)):
            raise Invalid(table.child(name), "must be > 0 on every axis")
    segs = fields["segments"]
    if (
        not segs
        or segs[0].kind != "moored"
        or segs[0].duration < duration * (1.0 - k.MULTIPLE_RTOL)
    ):
        raise Invalid(
            table.child("duration"),
            "the ship must be moored (a first [[motion.segment]] of kind "
            "'moored' at least this long) while it aligns",
        )
    if duration > fields["duration"]:
        raise Invalid(table.child("duration"), f"longer than the run ({fields['duration']:g} s)")
    return out
