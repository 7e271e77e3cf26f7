"""[[aiding]]: the aiding sources (GNSS, log, DVL, depth, heading reference) and their outages.

Each source is truth plus its own errors (counter RNG domain 7), measured every ``every`` updates
between ``start`` and ``stop``; a [filter] takes each fix as a measurement update, a [damping] the
log / DVL and depth readings as the references of its loops."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..physics.choices import VerticalChannel
from . import keys as k
from .keys import ZERO3, Invalid, Table
from .limits import MAX_LEVER_ARM

AIDING_KINDS = ("gnss", "log", "dvl", "depth", "heading")
BODY_VELOCITY_AXES = ("forward", "xyz")
# outage windows per source that may be drawn (DOMAIN_AIDING_NOISE draws 16 + the window's index at
# step 0, 16..79; engine/physics/draws.py draw_outages)
MAX_DRAWN_OUTAGES = 64
_GNSS_BIAS_KEYS = (
    "position_bias_sigma",
    "position_bias_correlation_time",
    "position_bias_random_walk",
)
_GNSS_ONLY_KEYS = ("position_noise", "outage") + _GNSS_BIAS_KEYS
_BODY_VELOCITY_KEYS = ("axes", "scale_factor_sigma", "misalignment_sigma", "lever_arm")
_HEADING_KEYS = ("heading_noise", "heading_bias_sigma")


@dataclass(frozen=True)
class Outage:
    """A window without fixes: fixed (start, stop), or drawn per ship (start uniform in
    start_within, the duration fixed or uniform in duration_within; engine/physics/draws.py
    draw_outages). start and stop are then the envelope of every ship's window."""

    start: float
    """start of the window, s"""
    stop: float
    """end of the window (exclusive), s"""
    start_within: tuple[float, float] | None = None
    """s, drawn start: uniform in [lo, hi]"""
    duration: float = 0.0
    """s, fixed duration of a drawn window"""
    duration_within: tuple[float, float] | None = None
    """s, drawn duration: uniform in [lo, hi]"""


@dataclass(frozen=True)
class Aiding:
    """One aiding source every `every` updates: GNSS position and velocity fixes (NED); a log
    (forward) or DVL (three body axes) velocity of its own point; the depth of the IMU point; a
    heading reference."""

    kind: str
    interval: float
    """s between fixes"""
    every: int
    """updates between fixes"""
    position_noise: tuple[float, float, float]
    """GNSS: 1-sigma N, E, D, m (0: not measured)"""
    velocity_noise: tuple[float, float, float]
    """GNSS: north, east, down; log / DVL: body axes, m/s"""
    measure_position: bool
    """GNSS position / velocity measured"""
    measure_velocity: bool
    start: float
    """s, first fix at or after it"""
    stop: float
    """s, last fix at or before it"""
    outages: tuple[Outage, ...]
    axes: int = 0
    """log / DVL: 1 forward, 3 forward, starboard, down"""
    scale_factor_sigma: float = 0.0
    """log / DVL: 1-sigma of the per-ship scale-factor error"""
    misalignment_sigma: float = 0.0
    """log / DVL: 1-sigma of the per-ship misalignment per axis, rad"""
    lever_arm: tuple[float, float, float] = ZERO3
    """log / DVL / GNSS antenna from the IMU, body axes, m"""
    depth_noise: float = 0.0
    """depth: 1-sigma, m"""
    position_bias_sigma: tuple[float, float, float] = ZERO3
    """GNSS: 1-sigma of the bias at t = 0, m"""
    position_bias_correlation_time: float = 0.0
    """GNSS: s of the Gauss-Markov bias (0: a random walk, "inf")"""
    position_bias_random_walk: tuple[float, float, float] = ZERO3
    """GNSS: m/sqrt(s) (random walk)"""
    heading_noise: float = 0.0
    """heading: 1-sigma of the white noise, rad"""
    heading_bias_sigma: float = 0.0
    """heading: 1-sigma of the per-ship constant bias, rad"""

    @property
    def position_bias(self) -> bool:
        return any(self.position_bias_sigma) or any(self.position_bias_random_walk)


OUTAGE = k.tables(
    "outage",
    "windows without fixes, each within the run",
    [
        k.quantity(
            "start",
            "time",
            ("start of the outage (no fix at start <= t < start + duration); or give start_within"),
            example="1800 s",
        ),
        k.quantity(
            "duration",
            "time",
            "length of the outage; or give duration_within",
            example="300 s",
        ),
        k.pair(
            "start_within",
            "time",
            (
                "[lo, hi]: the start drawn per ship uniformly in it (counter RNG domain 7, draw"
                " 16 + the outage's index at step 0, first uniform; engine/physics/draws.py "
                "draw_outages)"
            ),
            example='["1800 s", "2400 s"]',
        ),
        k.pair(
            "duration_within",
            "time",
            (
                "[lo, hi]: the duration drawn per ship uniformly in it (the same draw's second "
                "uniform)"
            ),
            example='["200 s", "400 s"]',
        ),
    ],
)

AIDING = k.tables(
    "aiding",
    "aiding sources; with a [filter] each fix is a Kalman measurement update "
    "(kernels/estimator.py), with a [damping] the log / dvl and depth readings are the references "
    "of its loops (no gnss)",
    [
        k.string(
            "kind",
            (
                "the source (truth plus white noise, counter RNG domain 7): 'gnss' position and"
                " velocity fixes in NED (of the antenna, optional bias); 'log' (forward) or "
                "'dvl' (three body axes) velocity over ground of the sensor's own point, with a"
                " per-ship scale factor and misalignment; 'depth' of the IMU point (needs "
                "run.vertical_channel = \"free\"); 'heading' (gyrocompass or magnetic compass: "
                "heading plus a per-ship constant bias and white noise); one source of each "
                "kind at most (one log or dvl)"
            ),
            choices=AIDING_KINDS,
            required=True,
            example="gnss",
        ),
        k.quantity(
            "rate",
            "frequency",
            (
                "fix rate; its interval must be a whole multiple of run.dt and (with a "
                "[filter]) of the filter's propagation interval"
            ),
            required=True,
            example="1 Hz",
        ),
        k.triad(
            "position_noise",
            "length",
            (
                "1-sigma of the north, east, down position noise (> 0); absent: position not "
                "measured"
            ),
            minimum=0.0,
            example="2 m",
        ),
        k.triad(
            "velocity_noise",
            "speed",
            (
                "gnss: 1-sigma of the north, east, down velocity noise (> 0), absent: velocity "
                "not measured; log / dvl (required): 1-sigma of the white noise per body axis "
                "(forward, starboard, down)"
            ),
            minimum=0.0,
            example="0.05 m/s",
        ),
        k.quantity(
            "start",
            "time",
            "time of the first fix (fixes at start <= t <= stop)",
            default="0 s",
            example="0 s",
        ),
        k.quantity(
            "stop",
            "time",
            ("time of the last fix (default: the end of the run; within the run)"),
            example="3600 s",
        ),
        OUTAGE,
        k.string(
            "axes",
            ("log / dvl: the body axes measured, 'forward' or 'xyz' (a log: 'forward' only)"),
            choices=BODY_VELOCITY_AXES,
            default_text="'forward' for a log, 'xyz' for a dvl",
        ),
        k.quantity(
            "scale_factor_sigma",
            "ratio",
            (
                "log / dvl: 1-sigma of the per-ship scale-factor error (counter RNG domain 7, "
                "drawn once per ship; not a filter state)"
            ),
            default="0 ppm",
        ),
        k.quantity(
            "misalignment_sigma",
            "small_angle",
            (
                "log / dvl: 1-sigma of the per-ship misalignment of the sensor axes, each axis "
                "(small angles; not a filter state)"
            ),
            default="0 rad",
        ),
        k.triad(
            "lever_arm",
            "length",
            (
                "log / dvl: the sensor from the IMU, body axes (it measures the velocity of its"
                " own point, C_n^b v + w_eb^b x l); gnss: the antenna from the IMU, body axes "
                "(the fix is the antenna's position, IMU + C_b^n l, and velocity, v + C_b^n "
                "(w_eb^b x l))"
            ),
        ),
        k.quantity(
            "depth_noise",
            "length",
            "depth (required): 1-sigma of the depth noise (> 0)",
            required=True,
        ),
        k.triad(
            "position_bias_sigma",
            "length",
            (
                "gnss: 1-sigma of the per-ship position bias N, E, D (counter RNG domain 7, "
                "draws 8-9 at step 0): the stationary sigma of a first-order Gauss-Markov bias,"
                " or the start of a random walk; the filter is told it as white noise "
                "(filter.position_noise defaults to the rss of position_noise and this)"
            ),
            minimum=0.0,
            example="1 m",
        ),
        k.quantity(
            "position_bias_correlation_time",
            "time",
            (
                "gnss: correlation time of the Gauss-Markov bias, b(k+1) = a b(k) + sqrt(1 - "
                'a^2) sigma w, a = exp(-fix interval / tau), or "inf": a random walk (draws '
                "10-11 at each fix slot, outages included)"
            ),
            default="inf",
            example="600 s",
        ),
        k.triad(
            "position_bias_random_walk",
            "length_rw",
            (
                'gnss, with position_bias_correlation_time = "inf": the random walk\'s driving '
                "noise N, E, D (the bias grows by this times the square root of the elapsed "
                "time)"
            ),
            minimum=0.0,
            example="0.5 m/sqrt(h)",
        ),
        k.quantity(
            "heading_noise",
            "angle",
            (
                "heading (required): 1-sigma of the white noise of a gyrocompass or magnetic "
                "compass heading (draw 12 at the fix's update)"
            ),
            required=True,
            example="0.1 deg",
        ),
        k.quantity(
            "heading_bias_sigma",
            "angle",
            (
                "heading: 1-sigma of the per-ship constant heading bias (draw 13 at step 0; "
                "told to the filter as white noise, see filter.heading_noise)"
            ),
            default="0 deg",
            example="0.05 deg",
        ),
    ],
)


def rate_interval(table: Table, name: str, dt: float):
    """A rate ("1 Hz") as its interval in seconds and in updates of run.dt (a whole multiple)."""
    omega = k.positive(table.quantity(name), table.child(name))
    interval = 2.0 * math.pi / omega
    every = k.multiple(interval, dt)
    if every is None:
        raise Invalid(
            table.child(name),
            f"its interval {interval:.6g} s is not a whole multiple of run.dt ({dt:g} s)",
        )
    return every * dt, every


def read_lever_arm(table: Table) -> tuple[float, float, float]:
    lever = table.triad("lever_arm")
    if math.sqrt(sum(v * v for v in lever)) > MAX_LEVER_ARM:
        raise Invalid(table.child("lever_arm"), f"longer than {MAX_LEVER_ARM:g} m, beyond any hull")
    return lever


def read_source(table: Table, fields: dict, duration_key: str) -> Aiding:
    kind = table.string("kind")
    if kind != "gnss":
        return _body_source(table, kind, fields, duration_key)
    for name in ("axes", "scale_factor_sigma", "misalignment_sigma", "depth_noise") + _HEADING_KEYS:
        if table.has(name):
            raise Invalid(
                table.child(name),
                "not a key of kind 'gnss' (for "
                + (
                    "depth"
                    if name == "depth_noise"
                    else "heading"
                    if name in _HEADING_KEYS
                    else "log or dvl"
                )
                + ")",
            )
    interval, every = rate_interval(table, "rate", fields["dt"])
    pos = table.triad("position_noise")
    vel = table.triad("velocity_noise")
    measure_pos, measure_vel = table.has("position_noise"), table.has("velocity_noise")
    for name, sigmas, measured in (
        ("position_noise", pos, measure_pos),
        ("velocity_noise", vel, measure_vel),
    ):
        if measured and not all(v > 0.0 for v in sigmas):
            raise Invalid(
                table.child(name),
                "must be > 0 on every axis (a perfect fix is singular for the filter)",
            )
    if not (measure_pos or measure_vel):
        raise Invalid(
            table.child("position_noise"), "missing: give position_noise and/or velocity_noise"
        )
    start = k.at_least(table.quantity("start"), 0.0, table.child("start"))
    if table.has("stop"):
        stop = table.quantity("stop")
    else:
        stop = fields["duration"]
    outages = _outages(table)
    lever = read_lever_arm(table)
    bias = _position_bias(table, measure_pos)
    source = Aiding(
        kind,
        interval,
        every,
        pos,
        vel,
        measure_pos,
        measure_vel,
        start,
        stop,
        outages,
        lever_arm=lever,
        **bias,
    )
    check_window(source, fields["duration"], table.key, duration_key)
    return source


def _outages(table: Table) -> tuple[Outage, ...]:
    outages = tuple(_outage(o) for o in table.tables("outage"))
    for i, o in enumerate(outages[MAX_DRAWN_OUTAGES:], start=MAX_DRAWN_OUTAGES):
        if o.start_within is not None or o.duration_within is not None:
            raise Invalid(
                f"{table.child('outage')}[{i}]",
                f"more than {MAX_DRAWN_OUTAGES} windows with a drawn window among the later ones: "
                f"only the first {MAX_DRAWN_OUTAGES} windows of a source may be drawn (each has "
                "its own draw, 16 + its index, of the aiding noise stream)",
            )
    return outages


def _outage(o: Table) -> Outage:
    """A fixed window (start, duration) or one drawn per ship (start_within and/or
    duration_within)."""
    start = o.quantity("start")
    within = o.pair("start_within")
    length = o.quantity("duration")
    length_within = o.pair("duration_within")
    if (start is None) == (within is None):
        raise Invalid(
            o.child("start"),
            "give start or start_within (one of them)"
            if start is not None
            else "missing required key (or start_within)",
        )
    if (length is None) == (length_within is None):
        raise Invalid(
            o.child("duration"),
            "give duration or duration_within (one of them)"
            if length is not None
            else "missing required key (or duration_within)",
        )
    if start is not None:
        k.at_least(start, 0.0, o.child("start"))
    else:
        k.at_least(within[0], 0.0, o.child("start_within"))
    if length is not None:
        k.positive(length, o.child("duration"))
    elif not length_within[0] > 0.0:
        raise Invalid(o.child("duration_within"), "must be > 0")
    if within is None and length_within is None:
        return Outage(start, start + length)
    lo, hi = within if within is not None else (start, start)
    longest = length_within[1] if length_within is not None else length
    return Outage(lo, hi + longest, within, length or 0.0, length_within)


def _position_bias(table: Table, measure_pos: bool) -> dict:
    """The GNSS position bias: a first-order Gauss-Markov process per ship and axis (sigma,
    correlation time) or, with correlation time "inf", a random walk (position_bias_random_walk,
    from a start of 1-sigma sigma)."""
    sigma = table.triad("position_bias_sigma")
    tau = table.time_or_infinite("position_bias_correlation_time")
    walk = table.triad("position_bias_random_walk")
    if not tau > 0.0:
        raise Invalid(
            table.child("position_bias_correlation_time"), 'must be > 0 (or "inf": a random walk)'
        )
    if math.isfinite(tau) and table.has("position_bias_random_walk"):
        raise Invalid(
            table.child("position_bias_random_walk"),
            "only with position_bias_correlation_time = "
            '"inf" (a Gauss-Markov bias is driven by what its sigma and correlation time imply)',
        )
    if math.isfinite(tau) and not table.has("position_bias_sigma"):
        raise Invalid(
            table.child("position_bias_sigma"),
            "missing: the stationary 1-sigma of the Gauss-Markov "
            "bias (position_bias_correlation_time is given)",
        )
    given = [n for n in _GNSS_BIAS_KEYS if table.has(n)]
    if given and not measure_pos:
        raise Invalid(table.child(given[0]), "the bias is on the position fix: give position_noise")
    return {
        "position_bias_sigma": sigma,
        "position_bias_correlation_time": tau if math.isfinite(tau) else 0.0,
        "position_bias_random_walk": walk,
    }


def _aiding_stop(table: Table, fields: dict) -> tuple[float, float]:
    start = k.at_least(table.quantity("start"), 0.0, table.child("start"))
    if table.has("stop"):
        return start, table.quantity("stop")
    return start, fields["duration"]


def _body_source(table: Table, kind: str, fields: dict, duration_key: str) -> Aiding:
    """A log / DVL (velocity of its point in body axes) or a depth sensor."""
    refused = _GNSS_ONLY_KEYS + (
        (_BODY_VELOCITY_KEYS + ("velocity_noise",))
        if kind in ("depth", "heading")
        else ("depth_noise",)
    )
    refused += ("depth_noise",) if kind == "heading" else _HEADING_KEYS
    for name in refused:
        if table.has(name):
            raise Invalid(
                table.child(name),
                f"not a key of kind {kind!r}"
                + (
                    " (outages are modelled for 'gnss': use start and stop)"
                    if name == "outage"
                    else ""
                ),
            )
    interval, every = rate_interval(table, "rate", fields["dt"])
    start, stop = _aiding_stop(table, fields)
    if kind == "heading":
        noise = k.positive(table.quantity("heading_noise"), table.child("heading_noise"))
        bias = k.at_least(
            table.quantity("heading_bias_sigma"),
            0.0,
            table.child("heading_bias_sigma"),
        )
        source = Aiding(
            kind,
            interval,
            every,
            ZERO3,
            ZERO3,
            False,
            False,
            start,
            stop,
            (),
            heading_noise=noise,
            heading_bias_sigma=bias,
        )
    elif kind == "depth":
        noise = k.positive(table.quantity("depth_noise"), table.child("depth_noise"))
        if fields["vertical_channel"] != VerticalChannel.FREE.label:
            raise Invalid(
                "run.vertical_channel",
                "a depth aiding needs 'free' (the filter then keeps dv_D and dh)",
            )
        source = Aiding(
            kind, interval, every, ZERO3, ZERO3, False, False, start, stop, (), depth_noise=noise
        )
    else:
        axes_name = table.string("axes", default="forward" if kind == "log" else "xyz")
        if kind == "log" and axes_name != "forward":
            raise Invalid(
                table.child("axes"),
                "a log measures the forward axis only: 'forward' (or use kind 'dvl')",
            )
        vel = table.triad("velocity_noise")
        if not table.has("velocity_noise"):
            raise Invalid(
                table.child("velocity_noise"), f"missing: the white noise of the {kind} (> 0)"
            )
        axes = 1 if axes_name == "forward" else 3
        if not all(v > 0.0 for v in vel[:axes]):
            raise Invalid(
                table.child("velocity_noise"),
                "must be > 0 on every measured axis (a perfect fix is singular for the filter)",
            )
        scale = k.at_least(
            table.quantity("scale_factor_sigma"),
            0.0,
            table.child("scale_factor_sigma"),
        )
        mis = k.at_least(
            table.quantity("misalignment_sigma"),
            0.0,
            table.child("misalignment_sigma"),
        )
        lever = read_lever_arm(table)
        source = Aiding(
            kind,
            interval,
            every,
            ZERO3,
            vel,
            False,
            False,
            start,
            stop,
            (),
            axes,
            scale,
            mis,
            lever,
        )
    check_window(source, fields["duration"], table.key, duration_key)
    return source


def check_window(a: Aiding, duration: float, key: str, duration_key: str) -> None:
    if a.stop <= a.start:
        raise Invalid(f"{key}.stop", f"must be after start ({a.start:g} s)")
    if a.stop > duration * (1.0 + k.MULTIPLE_RTOL):
        raise Invalid(
            f"{key}.stop",
            f"{a.stop:g} s is after the end of the run ({duration:g} s, {duration_key})",
        )
    for j, o in enumerate(a.outages):
        if o.start >= duration or o.stop > duration * (1.0 + k.MULTIPLE_RTOL):
            raise Invalid(
                f"{key}.outage[{j}]",
                f"{o.start:g} s to {o.stop:g} s is outside the run "
                f"(0 to {duration:g} s, {duration_key})",
            )
