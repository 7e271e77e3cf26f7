"""[damping]: classical marine damping of the INS instead of a [filter] (kernels/damping.py): a
velocity-damped Schuler loop with a log or DVL [[aiding]] velocity and a damped vertical channel
with a depth [[aiding]], their gains from a damping ratio and the Schuler frequency."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..physics.choices import VerticalChannel
from ..physics.earth import earth_model
from . import keys as k
from .aiding import Aiding, Outage
from .keys import Invalid, Table

DAMPING_ORDERS = (2, 3)
MAX_DAMPING_STEP = 0.1  # largest gain x reference interval of a damping loop (its rectangle rule)
SWITCH = ("on", "off")


@dataclass(frozen=True)
class DampingSpec:
    """Classical marine damping (kernels/damping.py): a velocity-damped Schuler loop with the log /
    DVL velocity and a damped vertical channel with the depth sensor, instead of a Kalman filter."""

    horizontal: bool
    """Schuler damping on (outside the `off` windows)"""
    damping_ratio: float
    """zeta of the damped Schuler loop"""
    frequency_ratio: float
    """its natural frequency over the Schuler frequency"""
    off: tuple[Outage, ...]
    """windows with the horizontal damping off"""
    vertical: bool
    """vertical channel damping on"""
    vertical_time_constant: float
    """s, tau of the vertical loop's multiple root"""
    vertical_order: int
    """2 or 3"""


WINDOW = k.tables(
    "horizontal_off",
    "windows with the Schuler damping off (free-inertial), e.g. manoeuvres, each within the run",
    [
        k.quantity(
            "start",
            "time",
            ("start of the window (damping off at start <= t < start + duration)"),
            required=True,
            example="1800 s",
        ),
        k.quantity(
            "duration",
            "time",
            "length of the window",
            required=True,
            example="180 s",
        ),
    ],
)

DAMPING = k.table(
    "damping",
    "classical marine damping of the INS instead of a [filter] (exclusive with it; "
    "kernels/damping.py): a velocity-damped Schuler loop with the log or dvl [[aiding]] velocity "
    "as reference and/or a damped vertical channel with the depth [[aiding]] as height reference, "
    "each applied at its source's readings (the same sensor errors a filter would see); the store "
    "holds the error, truth and nav groups only",
    [
        k.string(
            "horizontal",
            (
                "'on': Schuler damping, the difference INS minus log / dvl velocity (north, "
                "east) fed back into the velocity rate (gain k_v = 2 zeta r sqrt(g/R)) and the "
                "platform rate (k_p = r^2 - 1); needs a log or dvl source. A log's reference is"
                " its reading along the forward axis and zero starboard velocity"
            ),
            default="on",
            choices=SWITCH,
        ),
        k.number(
            "damping_ratio",
            "zeta of the damped Schuler loop s^2 + k_v s + r^2 g/R (> 0)",
            default=0.5,
            example=0.5,
        ),
        k.number(
            "frequency_ratio",
            (
                "r, the damped loop's natural frequency over the Schuler frequency (> 0; 1 "
                "keeps the 84 min period and feeds the velocity rate only; the steady velocity "
                "error under a constant reference error dv_r is (1 - 1/r^2) dv_r)"
            ),
            default=1.0,
            example=1.0,
        ),
        k.string(
            "vertical",
            (
                "'on': vertical channel damping on h_ins - h_ref with the depth sensor (needs a"
                " depth source and run.vertical_channel = 'free')"
            ),
            default="off",
            choices=SWITCH,
        ),
        k.quantity(
            "vertical_time_constant",
            "time",
            (
                "tau: the vertical loop's multiple root at -1/tau (third order k1 = 3/tau, k2 ="
                " 3/tau^2 + the gravity gradient, k3 = 1/tau^3; second order 2/tau, 1/tau^2 + "
                "the gradient); at least 30 (third order) or 20 (second order) depth intervals,"
                " so that k1 T <= 0.1"
            ),
            default="100 s",
            example="100 s",
        ),
        k.integer(
            "vertical_order",
            (
                "3: with an integral (a constant accelerometer bias leaves no height error), or"
                " 2 (height error nabla_U tau^2)"
            ),
            default=3,
            example=3,
        ),
        WINDOW,
    ],
)


def read_damping(
    table: Table, fields: dict, aiding: tuple[Aiding, ...], warnings: list, duration_key: str
) -> DampingSpec:
    """[damping]: the loops, their gains, and the reference sources they need among the [[aiding]]
    tables."""
    horizontal = table.string("horizontal") == "on"
    zeta = table.number("damping_ratio")
    ratio = table.number("frequency_ratio")
    vertical = table.string("vertical") == "on"
    tau = k.positive(
        table.quantity("vertical_time_constant"),
        table.child("vertical_time_constant"),
    )
    order = table.integer("vertical_order")
    off = []
    for o in table.tables("horizontal_off"):
        o_start = k.at_least(o.quantity("start"), 0.0, o.child("start"))
        off.append(
            Outage(
                o_start,
                o_start + k.positive(o.quantity("duration"), o.child("duration")),
            )
        )
    if not zeta > 0.0:
        raise Invalid(
            table.child("damping_ratio"),
            f"{zeta:g}: must be > 0 (0 is the undamped Schuler loop: set horizontal = 'off')",
        )
    k.positive(ratio, table.child("frequency_ratio"))
    if order not in DAMPING_ORDERS:
        raise Invalid(
            table.child("vertical_order"), f"{order} is not one of 2, 3 (the loop's order)"
        )
    for i, a in enumerate(aiding):
        if a.kind == "gnss":
            raise Invalid(
                f"aiding[{i}].kind",
                "'gnss' is not a [damping] reference (its loops take a log or dvl "
                "velocity and a depth): use a [filter]",
            )
    for kinds, label in ((("log", "dvl"), "log or dvl"), (("depth",), "depth")):
        same = [i for i, a in enumerate(aiding) if a.kind in kinds]
        if len(same) > 1:
            raise Invalid(
                f"aiding[{same[1]}].kind",
                f"one {label} source at most (the first is aiding[{same[0]}])",
            )
    body = next((i for i, a in enumerate(aiding) if a.kind in ("log", "dvl")), None)
    depth = next((i for i, a in enumerate(aiding) if a.kind == "depth"), None)
    if not (horizontal or vertical):
        raise Invalid(
            table.child("horizontal"),
            "both loops are off: remove [damping] for a free-inertial run",
        )
    if horizontal and body is None:
        raise Invalid(
            table.child("horizontal"),
            "'on' needs an [[aiding]] of kind 'log' or 'dvl' (the reference velocity)",
        )
    if vertical and depth is None:
        raise Invalid(
            table.child("vertical"),
            "'on' needs an [[aiding]] of kind 'depth' (the height reference)",
        )
    if vertical and fields["vertical_channel"] != VerticalChannel.FREE.label:
        raise Invalid(
            "run.vertical_channel",
            "vertical damping needs 'free' (the loop damps the free channel)",
        )
    if horizontal:
        a = aiding[body]
        e = earth_model(fields["latitude"], fields["height"])
        omega_s = math.sqrt(float(e["gamma"]) / float(min(e["R_M"], e["R_N"])))
        step = 2.0 * zeta * ratio * omega_s * a.interval
        # name a gain written above its default (the largest such), else the reference's rate
        raised = [
            (table.number(n) / table.decl.key(n).default, n)
            for n in ("frequency_ratio", "damping_ratio")
            if table.has(n) and table.number(n) > table.decl.key(n).default
        ]
        gain = max(raised)[1] if raised else None
        if step > MAX_DAMPING_STEP and gain is not None:
            raise Invalid(
                table.child(gain),
                f"{table.number(gain):g} makes the damped Schuler loop too fast for the "
                f"{a.kind} readings every {a.interval:g} s (aiding[{body}].rate): k_v T = "
                f"{step:.3g} > {MAX_DAMPING_STEP:g} (lower the gains or raise the rate)",
            )
        if step > MAX_DAMPING_STEP:
            raise Invalid(
                f"aiding[{body}].rate",
                f"too slow for the damped Schuler loop: k_v T = {step:.3g} > "
                f"{MAX_DAMPING_STEP:g} (raise the rate or lower the gains)",
            )
    elif body is not None:
        warnings.append((f"aiding[{body}]", "not used: damping.horizontal is 'off'"))
    if vertical:
        a = aiding[depth]
        step = (order / tau) * a.interval
        if step > MAX_DAMPING_STEP:
            raise Invalid(
                table.child("vertical_time_constant"),
                f"{tau:g} s is too short for depth readings every {a.interval:g} s: k1 T = "
                f"{step:.3g} > "
                f"{MAX_DAMPING_STEP:g}",
            )
    elif depth is not None:
        warnings.append((f"aiding[{depth}]", "not used: damping.vertical is 'off'"))
    if off and not horizontal:
        raise Invalid(
            table.child("horizontal_off"), "windows of a horizontal damping that is 'off'"
        )
    check_windows(tuple(off), fields["duration"], table.child("horizontal_off"), duration_key)
    return DampingSpec(horizontal, zeta, ratio, tuple(off), vertical, tau, order)


def check_windows(
    windows: tuple[Outage, ...], duration: float, key: str, duration_key: str
) -> None:
    for j, o in enumerate(windows):
        if o.start >= duration or o.stop > duration * (1.0 + k.MULTIPLE_RTOL):
            raise Invalid(
                f"{key}[{j}]",
                f"{o.start:g} s to {o.stop:g} s is outside the run (0 to {duration:g} s, "
                f"{duration_key})",
            )
