"""The output channel table: one row per channel of a fleet kernel's epoch buffer, in buffer order.

The kernels take their buffer rows from it (`block`), the store its group and array names, units and
long names, the reports their units. Error channels are solution minus truth (docs/CONVENTIONS.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Channel(NamedTuple):
    group: str  # store group: error, truth or nav
    name: str  # array name in the group
    units: str  # SI
    long_name: str


def _state(group: str, whose: str) -> tuple[Channel, ...]:
    return (
        Channel(group, "lat", "rad", f"{whose} latitude"),
        Channel(group, "lon", "rad", f"{whose} longitude"),
        Channel(group, "h", "m", f"{whose} height above the ellipsoid"),
        Channel(group, "vel_n", "m/s", f"{whose} north velocity"),
        Channel(group, "vel_e", "m/s", f"{whose} east velocity"),
        Channel(group, "vel_d", "m/s", f"{whose} down velocity"),
        Channel(group, "roll", "rad", f"{whose} roll"),
        Channel(group, "pitch", "rad", f"{whose} pitch"),
        Channel(group, "heading", "rad", f"{whose} heading"),
    )


OUTPUT_CHANNELS = (
    Channel("error", "att_n", "rad", "attitude error phi about north"),
    Channel("error", "att_e", "rad", "attitude error phi about east"),
    Channel("error", "att_d", "rad", "attitude error phi about down"),
    Channel("error", "roll", "rad", "roll error"),
    Channel("error", "pitch", "rad", "pitch error"),
    Channel("error", "heading", "rad", "heading error"),
    Channel("error", "vel_n", "m/s", "north velocity error"),
    Channel("error", "vel_e", "m/s", "east velocity error"),
    Channel("error", "vel_d", "m/s", "down velocity error"),
    Channel("error", "pos_n", "m", "north position error"),
    Channel("error", "pos_e", "m", "east position error"),
    Channel("error", "pos_d", "m", "down position error"),
    *_state("truth", "true"),
    *_state("nav", "navigated"),
)
N_OUTPUT_CHANNELS = len(OUTPUT_CHANNELS)
GROUP_CHANNELS = {
    g: tuple(c.name for c in OUTPUT_CHANNELS if c.group == g) for g in ("error", "truth", "nav")
}
ERROR_CHANNELS = GROUP_CHANNELS["error"]
STATE_CHANNELS = GROUP_CHANNELS["truth"]
CHANNEL_UNITS = {c.name: c.units for c in OUTPUT_CHANNELS}
# a ship whose error passes one of these has diverged (engine summary and report alike): no
# navigation is left
DIVERGED_HORIZ_M = 1e7  # horizontal position error, m
DIVERGED_VERTICAL_M = 10e3  # vertical position error, m: the validated height range
DIVERGED_ATTITUDE_RAD = 0.1  # attitude error (phi, roll, pitch, heading), rad
DISPLAY_UNITS = {
    "rad": (180 / math.pi * 3600, "arcsec"),
    "m/s": (1.0, "m/s"),
    "m": (1.0, "m"),
}  # factor, label


# The aided kernels (kernels/estimator.py) write these rows after the free-inertial ones: the
# filter's bias estimates, the square roots of the diagonal of its P (position in metres N, E, D)
# and its NEES against the true errors.
_AXES = ("x", "y", "z")
_FILTER_STATES = (
    ("att_n", "rad", "phi about north"),
    ("att_e", "rad", "phi about east"),
    ("att_d", "rad", "phi about down"),
    ("vel_n", "m/s", "north velocity error"),
    ("vel_e", "m/s", "east velocity error"),
    ("vel_d", "m/s", "down velocity error"),
    ("pos_n", "m", "north position error"),
    ("pos_e", "m", "east position error"),
    ("pos_d", "m", "down position error"),
    *((f"gyro_bias_{a}", "rad/s", f"gyro bias {a}") for a in _AXES),
    *((f"accel_bias_{a}", "m/s^2", f"accelerometer bias {a}") for a in _AXES),
)
AIDED_CHANNELS = (
    *(
        Channel("estimate", f"gyro_bias_{a}", "rad/s", f"filter's gyro bias estimate, {a} axis")
        for a in _AXES
    ),
    *(
        Channel(
            "estimate",
            f"accel_bias_{a}",
            "m/s^2",
            f"filter's accelerometer bias estimate, {a} axis",
        )
        for a in _AXES
    ),
    *(
        Channel("sigma", name, units, f"filter's 1-sigma of the {what}")
        for name, units, what in _FILTER_STATES
    ),
    Channel(
        "consistency", "nees", "1", "normalized estimation error squared over the filter's states"
    ),
)
N_AIDED_CHANNELS = len(AIDED_CHANNELS)
AIDED_GROUP_CHANNELS = {
    g: tuple(c.name for c in AIDED_CHANNELS if c.group == g)
    for g in ("estimate", "sigma", "consistency")
}
AIDED_UNITS = {(c.group, c.name): c.units for c in AIDED_CHANNELS}


# Optional scale-factor states of the filter ([filter] scale_factor_states), in their state order
# after the 15: each block's estimate rows, then their sigma rows, appended after AIDED_CHANNELS
# only when the block is a state.
SCALE_FACTOR_BLOCKS = {
    "gyro": tuple((f"gyro_scale_{a}", f"gyro scale-factor error, {a} axis") for a in _AXES),
    "accel": tuple(
        (f"accel_scale_{a}", f"accelerometer scale-factor error, {a} axis") for a in _AXES
    ),
    "log": (("log_scale", "log / DVL scale-factor error"),),
    "log_misalignment": tuple(
        (f"log_misalignment_{a}", f"log / DVL misalignment about the {a} axis") for a in _AXES
    ),
}
SCALE_FACTOR_UNITS = {"log_misalignment": "rad"}  # the others are ratios ("1")


def scale_factor_channels(states) -> tuple[Channel, ...]:
    """The estimate and sigma channels of the enabled blocks (state order: gyro, accel, log,
    log_misalignment)."""
    names = [
        (c, SCALE_FACTOR_UNITS.get(b, "1"))
        for b in SCALE_FACTOR_BLOCKS
        if b in tuple(states)
        for c in SCALE_FACTOR_BLOCKS[b]
    ]
    return (
        *(Channel("estimate", n, u, f"filter's {what} estimate") for (n, what), u in names),
        *(Channel("sigma", n, u, f"filter's 1-sigma of the {what}") for (n, what), u in names),
    )


def aided_channels(scale_factor_states=()) -> tuple[Channel, ...]:
    """Every filter channel of an aided run, in buffer order after the free-inertial rows."""
    return AIDED_CHANNELS + scale_factor_channels(scale_factor_states)


def aided_group_channels(scale_factor_states=()) -> dict[str, tuple[str, ...]]:
    chans = aided_channels(scale_factor_states)
    return {
        g: tuple(c.name for c in chans if c.group == g)
        for g in ("estimate", "sigma", "consistency")
    }


def aided_block(group: str, names: tuple[str, ...]) -> int:
    """First buffer row (after the N_OUTPUT_CHANNELS free-inertial rows) of contiguous aided
    channels."""
    rows = [
        N_OUTPUT_CHANNELS + k
        for n in names
        for k, c in enumerate(AIDED_CHANNELS)
        if c.group == group and c.name == n
    ]
    if rows != list(range(rows[0], rows[0] + len(names))):
        raise AssertionError(f"aided channels {group}/{names} are not contiguous")
    return rows[0]


def row(group: str, name: str) -> int:
    """Buffer row of one channel."""
    for k, c in enumerate(OUTPUT_CHANNELS):
        if c.group == group and c.name == name:
            return k
    raise KeyError(f"{group}/{name}")


def block(group: str, names: tuple[str, ...]) -> int:
    """First buffer row of channels that the kernels write as one contiguous block, checked to be
    contiguous."""
    first = row(group, names[0])
    if tuple(row(group, n) for n in names) != tuple(range(first, first + len(names))):
        raise AssertionError(f"channels {group}/{names} are not contiguous in the output table")
    return first


# Transfer alignment (kernels/transfer.py): each slave's block of rows after the master's, in this
# order; stored as transfer/<slave>/<group>/<name>. The flexure rows follow only when the filter
# models the flexure.
_NED = ("n", "e", "d")


def _triple(group, name, units, what, axes=_AXES):
    return tuple(Channel(group, f"{name}_{a}", units, f"{what}, {a}") for a in axes)


TRANSFER_CHANNELS = (
    *_triple("estimate", "mis", "rad", "filter's constant misalignment estimate (rotation vector)"),
    *_triple("estimate", "gyro_bias", "rad/s", "filter's slave gyro bias estimate"),
    *_triple("estimate", "accel_bias", "m/s^2", "filter's slave accelerometer bias estimate"),
    *_triple("truth", "mis", "rad", "true constant misalignment (mounting, then static flexure)"),
    *_triple("truth", "flex", "rad", "true dynamic flexure angle"),
    *_triple("truth", "flex_rate", "rad/s", "true dynamic flexure rate"),
    *_triple("error", "mis", "rad", "misalignment left after the estimate"),
    *_triple("error", "att", "rad", "slave INS attitude error phi", _NED),
    *_triple("error", "vel", "m/s", "slave INS velocity error", _NED),
    *_triple("sigma", "att", "rad", "filter's 1-sigma of the slave attitude error", _NED),
    *_triple("sigma", "vel", "m/s", "filter's 1-sigma of the slave velocity error", _NED),
    *_triple("sigma", "gyro_bias", "rad/s", "filter's 1-sigma of the slave gyro bias"),
    *_triple("sigma", "accel_bias", "m/s^2", "filter's 1-sigma of the slave accelerometer bias"),
    *_triple("sigma", "mis", "rad", "filter's 1-sigma of the misalignment"),
    Channel("consistency", "nees", "1", "NEES over the filter's states"),
    Channel("consistency", "nees_mis", "1", "NEES of the 3 misalignment states"),
)
TRANSFER_FLEXURE_CHANNELS = (
    *_triple("estimate", "flex", "rad", "filter's flexure angle estimate"),
    *_triple("estimate", "flex_rate", "rad/s", "filter's flexure rate estimate"),
    *_triple("sigma", "flex", "rad", "filter's 1-sigma of the flexure angle"),
    *_triple("sigma", "flex_rate", "rad/s", "filter's 1-sigma of the flexure rate"),
)
TRANSFER_MASTER_CHANNELS = (
    *_triple("estimate", "master_vel", "m/s", "filter's master velocity error estimate", _NED),
    *_triple("sigma", "master_vel", "m/s", "filter's 1-sigma of the master velocity error", _NED),
)
TRANSFER_ROWS = {
    f"{c.group}/{c.name}": k
    for k, c in enumerate(TRANSFER_CHANNELS + TRANSFER_FLEXURE_CHANNELS + TRANSFER_MASTER_CHANNELS)
}


def transfer_channels(flexure_states: bool, master_states: bool = False) -> tuple[Channel, ...]:
    """One slave's rows, in buffer order (the master-error rows directly after the flexure's, or
    after the base rows without them)."""
    return (
        TRANSFER_CHANNELS
        + (TRANSFER_FLEXURE_CHANNELS if flexure_states else ())
        + (TRANSFER_MASTER_CHANNELS if master_states else ())
    )


def _check_transfer_rows() -> None:
    rows = TRANSFER_ROWS
    # the kernel writes these as contiguous blocks
    sigma = [rows[f"sigma/{n}"] for n in ("att_n", "vel_n", "gyro_bias_x", "accel_bias_x", "mis_x")]
    assert sigma == list(range(sigma[0], sigma[0] + 15, 3))
    assert rows["sigma/flex_rate_x"] == rows["sigma/flex_x"] + 3


_check_transfer_rows()


def epoch_channels(meta: dict) -> list[tuple[str, Channel]]:
    """(store path, channel) of every row of a run's epoch buffer, in buffer order: the
    free-inertial rows, an aided run's filter rows, then each slave's block (run.json "transfer":
    [{"name", "flexure_states"}, ...])."""
    rows = [(f"{c.group}/{c.name}", c) for c in OUTPUT_CHANNELS]
    if meta.get("aided"):
        rows += [
            (f"{c.group}/{c.name}", c) for c in aided_channels(meta.get("scale_factor_states", ()))
        ]
    for slave in meta.get("transfer") or ():
        rows += [
            (f"transfer/{slave['name']}/{c.group}/{c.name}", c)
            for c in transfer_channels(
                bool(slave["flexure_states"]), bool(slave.get("master_states", False))
            )
        ]
    return rows
