"""Scenario files: TOML -> validated, frozen dataclasses in SI units.

A scenario file has the tables ``[run]``, ``[fleet]``, ``[initial]``, ``[motion]`` (with
``[[motion.segment]]`` entries), ``[oscillation]`` and ``[imu]`` with ``[imu.gyro]`` /
``[imu.accel]``, and optionally ``[sea]``. Every physical value is a quantity string with a unit ("2
ms", "0.01 deg/h", see ``engine/units.py``); a bare number is an error. Unknown keys anywhere are
errors. Only ``run.duration``, ``initial.latitude`` and ``initial.longitude`` are required;
``scenarios/seed-paper.toml`` shows every key.

Motion: the ship starts at ``initial.speed`` on ``initial.course`` and flies
the ``[[motion.segment]]`` entries in order. If the segments end before the
run does, the ship continues straight at its final speed; segments that run
past the end of the run are truncated. ``motion.transition`` > 0 joins the
segments smoothly (engine/physics/mean_motion.py); 0, the default, keeps the
step changes of acceleration and turn rate, so files without the key keep
their meaning and numbers. Or the ship follows a track: ``motion.track`` (a CSV
file of time, latitude, longitude, optionally speed and heading) or
``[[motion.waypoint]]`` entries (engine/physics/track.py).

Oscillation: each angular channel is ``mean + sum A cos(omega t + phase)``
(at most ``MAX_TERMS`` terms); the linear channels (surge, sway, heave) are
displacements in m, in body axes for ``velocity_model = "body"`` and in the
level track frame (along-course, starboard, down) for ``"course"``.

Limits: a scenario file is at most ``MAX_SCENARIO_BYTES``; ``run.name`` (by
default the file's stem) names the run's directory, so it is one plain
directory name; values that no vessel reaches are refused (speeds beyond
``MAX_SPEED``, accelerations beyond ``MAX_ACCELERATION``, angular rates beyond
``MAX_RATE``, oscillations shorter than ``MIN_UPDATES_PER_PERIOD`` updates,
sensor errors beyond ``SENSOR_LIMITS``), and so are dispersed starts that could
reach past ``POLE_LIMIT_DEG`` (``DISPERSION_SIGMAS`` sigma).

Sea: ``[sea]`` realises an irregular sea (engine/physics/sea.py: spectrum, sea-state code, response
operators) as a sum of sinusoids with per-ship random phases; its motion adds to ``[oscillation]``'s
(means and explicit sinusoids, which may be given too).

Sensors: each triad takes the datasheet terms of kernels/imu.py under canonical snake_case keys
or the names of MATLAB's gyroparams/accelparams (``NoiseDensity``, ``BiasInstability``...; one
spelling per term), and a ``grade`` preset (engine/grades.py) fills the terms a table leaves out.

Sweeps: a ``[sweep]`` table (``key`` a dotted scenario key such as ``imu.gyro.bias_instability`` or
``oscillation.roll[0].amplitude``, or an array of keys swept together; ``values``; optional
``ships_per_value``) splits the fleet into contiguous ship blocks, one per value. Each block is the
file with that value written in at the key (in place of any other spelling of the same sensor term),
parsed and validated as the file itself is, so a bad value is reported as ``sweep.values[i]`` and a
key the parser does not know as ``sweep.key``. The ``Scenario`` then has the first value's fields
and ``sweep`` (a ``Sweep``) with every value's ``Scenario``; ``Scenario.for_ships`` gives the one a
range of ships runs. What all ships of a run share (``SWEEP_FIXED``: the timing, the fleet's size
and seed, the run's name) cannot be swept.

Every problem raises ``ScenarioError(path, key, message)`` where ``key`` is the
dotted name of the offending key (``oscillation.roll[0].period``,
``imu.gyro.bias[2]``), or ``--ships`` / ``--seed`` / ``--duration`` for
command-line overrides.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
import re
import threading
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import units
from .grades import GRADES, PRESETS
from .physics.choices import Algorithm, VelocityModel, VerticalChannel
from .physics import mean_motion, track as tracks
from .physics.earth import earth_model
from .units import UnitError

__all__ = [
    "MAX_SEGMENTS",
    "MAX_TERMS",
    "Scenario",
    "ScenarioError",
    "Segment",
    "SensorSpec",
    "Sinusoid",
    "Sweep",
    "load_scenario",
    "parse_scenario",
]

MAX_TERMS = 4
MAX_SEGMENTS = 32

SWAY_PHASES = ("fixed", "random")
SEGMENT_KINDS = ("straight", "accelerate", "turn", "moored", "speed", "zigzag")
TURN_DIRECTIONS = ("shortest", "starboard", "port")
SIDES = ("starboard", "port")
MAX_LEVER_ARM = 500.0  # m, beyond any hull
MAX_PIECES = 4096  # pieces of a segment chain (zig-zag legs and transitions included)

MAX_SHIPS = 2**31 - 1
SEED_LIMIT = 2**64  # exclusive
STEP_LIMIT = 2**32  # exclusive
MAX_DT = 0.1  # s
MAX_HEIGHT = 10e3  # m
POLE_LIMIT_DEG = 89.0  # NED mechanization (tan L, 1/cos L) breaks down near the poles
MULTIPLE_RTOL = 1e-9
MAX_SCENARIO_BYTES = (
    1 << 20
)  # a scenario is a page of text; this refuses /dev/zero and other non-scenarios
MAX_NAME_LENGTH = 128  # run.name is a directory name
# Beyond any vessel the models describe (the seed paper's accelerating case reaches 2185 m/s at 1.5
# m/s^2):
MAX_SPEED = (
    3000.0  # m/s, over ground, at any segment end, and the peak velocity of the linear oscillations
)
MAX_ACCELERATION = (
    100.0  # m/s^2 (about 10 g): along track, a turn's centripetal, the linear oscillations' peak
)
MAX_RATE = (
    10.0  # rad/s (573 deg/s): a turn's rate and the peak rate of an angular oscillation channel
)
MIN_UPDATES_PER_PERIOD = (
    10  # an oscillation sampled fewer times a period is not represented by the update
)
DISPERSION_SIGMAS = 6.0  # dispersed starts: |latitude| + 6 sigma must stay within POLE_LIMIT_DEG
# (bias dimension) -> |bias| + bias_sigma, |scale| + scale_sigma, noise density bounds
SENSOR_LIMITS = {
    "rate": 1.0,  # rad/s of gyro bias
    "accel": 10.0 * units.G0,  # m/s^2 of accelerometer bias
    "ratio": 0.1,  # 10 % scale-factor error
    "arw": 0.1,  # rad/sqrt(s)
    "vrw": 10.0,  # m/s/sqrt(s)
}
MAX_MISALIGNMENT = (
    0.05  # |entry| of the small-angle misalignment matrix (rad, 2.9 deg): first-order model
)
BIAS_STARTS = ("stationary", "zero")

_ROOT_KEYS = (
    "run",
    "fleet",
    "initial",
    "motion",
    "oscillation",
    "sea",
    "imu",
    "sweep",
    "initial_error",
    "aiding",
    "filter",
    "alignment",
    "damping",
)
_SWEEP_KEYS = ("key", "values", "ships_per_value")
MAX_SWEEP_VALUES = 1000
# what every ship of one run shares: the store's epochs (timing), the fleet's size and seed, the
# run's name
SWEEP_FIXED = (
    "run.dt",
    "run.duration",
    "run.output_interval",
    "run.name",
    "run.description",
    "fleet.ships",
    "fleet.seed",
)
_SWEEP_KEY_SYNTAX = re.compile(
    r"[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?)*"
)
_ALIGNMENT_KEYS = (
    "duration",
    "coarse",
    "velocity_noise",
    "position_noise",
    "level_sigma",
    "heading_sigma",
)
_INITIAL_ERROR_KEYS = ("attitude", "velocity", "position")
AIDING_KINDS = ("gnss", "log", "dvl", "depth", "heading")
BODY_VELOCITY_AXES = ("forward", "xyz")
_AIDING_KEYS = (
    "kind",
    "rate",
    "position_noise",
    "velocity_noise",
    "start",
    "stop",
    "outage",
    "axes",
    "scale_factor_sigma",
    "misalignment_sigma",
    "lever_arm",
    "depth_noise",
    "position_bias_sigma",
    "position_bias_correlation_time",
    "position_bias_random_walk",
    "heading_noise",
    "heading_bias_sigma",
)
_GNSS_BIAS_KEYS = (
    "position_bias_sigma",
    "position_bias_correlation_time",
    "position_bias_random_walk",
)
_GNSS_ONLY_KEYS = ("position_noise", "outage") + _GNSS_BIAS_KEYS
_BODY_VELOCITY_KEYS = ("axes", "scale_factor_sigma", "misalignment_sigma", "lever_arm")
_HEADING_KEYS = ("heading_noise", "heading_bias_sigma")
_OUTAGE_KEYS = ("start", "duration", "start_within", "duration_within")
MAX_DRAWN_OUTAGES = (
    64  # outage windows per source (DOMAIN_AIDING_NOISE draws 16.. at step 0, one each)
)
_WINDOW_KEYS = ("start", "duration")  # a fixed window (damping.horizontal_off)
_DAMPING_KEYS = (
    "horizontal",
    "damping_ratio",
    "frequency_ratio",
    "vertical",
    "vertical_time_constant",
    "vertical_order",
    "horizontal_off",
)
DAMPING_ORDERS = (2, 3)
MAX_DAMPING_STEP = (
    0.1  # largest gain x reference interval of a damping loop (its rectangle-rule step)
)
FILTER_STATES = (15,)
_FILTER_KEYS = (
    "states",
    "rate",
    "gyro_noise",
    "accel_noise",
    "gyro_bias_sigma",
    "accel_bias_sigma",
    "gyro_bias_drift",
    "accel_bias_drift",
    "attitude_sigma",
    "velocity_sigma",
    "position_sigma",
    "position_noise",
    "velocity_noise",
    "body_velocity_noise",
    "depth_noise",
    "gnss_lever_arm",
    "heading_noise",
    "scale_factor_states",
    "gyro_scale_factor_sigma",
    "accel_scale_factor_sigma",
    "log_scale_factor_sigma",
    "log_misalignment_sigma",
)
# optional filter states, in their state order after the 15
SCALE_FACTOR_STATES = ("gyro", "accel", "log", "log_misalignment")
_RUN_KEYS = (
    "name",
    "description",
    "duration",
    "dt",
    "output_interval",
    "algorithm",
    "vertical_channel",
)
_FLEET_KEYS = ("ships", "seed", "sway_phase", "course_sigma", "position_sigma")
_INITIAL_KEYS = ("latitude", "longitude", "height", "course", "speed")
_MOTION_KEYS = (
    "velocity_model",
    "segment",
    "transition",
    "track",
    "waypoint",
    "waypoint_turn_rate",
)
_WAYPOINT_KEYS = ("latitude", "longitude", "speed")
_OSCILLATION_KEYS = (
    "roll_mean",
    "pitch_mean",
    "yaw_mean",
    "roll",
    "pitch",
    "yaw",
    "surge",
    "sway",
    "heave",
)
# canonical sensor key -> accepted aliases (MATLAB gyroparams/accelparams names and snake_case
# variants)
_SENSOR_TERMS = {
    "grade": (),
    "bias": ("ConstantBias", "constant_bias"),
    "bias_sigma": (),
    "scale_factor": (),
    "scale_factor_sigma": (),
    "noise": ("NoiseDensity", "noise_density"),
    "bias_instability": ("BiasInstability",),
    "bias_correlation_time": (),
    "bias_instability_start": (),
    "random_walk": ("RandomWalk",),
    "scale_factor_asymmetry": (),
    "scale_factor_asymmetry_sigma": (),
    "misalignment": ("AxesMisalignment",),
    "misalignment_sigma": (),
    "resolution": ("Resolution",),
    "g_sensitivity": ("AccelerationBias",),
    "g_sensitivity_sigma": (),
}
_GYRO_ONLY = ("g_sensitivity", "g_sensitivity_sigma")
_SENSOR_KEYS = {
    kind: tuple(
        name
        for term, aliases in _SENSOR_TERMS.items()
        if kind == "gyro" or term not in _GYRO_ONLY
        for name in (term, *aliases)
    )
    for kind in ("gyro", "accel")
}
# the dimensions of each sensor kind: bias, noise (white), random walk, resolution (increment LSB or
# rate LSB)
_SENSOR_DIMENSIONS = {
    "gyro": {"bias": "rate", "noise": "arw", "random_walk": "rrw", "resolution": ("angle", "rate")},
    "accel": {
        "bias": "accel",
        "noise": "vrw",
        "random_walk": "accel_rw",
        "resolution": ("velocity_increment", "accel"),
    },
}
_SEA_KEYS = (
    "spectrum",
    "sea_state",
    "significant_wave_height",
    "peak_period",
    "gamma",
    "relative_heading",
    "spreading",
    "spreading_exponent",
    "components",
    "phases",
    "knot_interval",
    "ship",
    "length",
    "beam",
    "draft",
    "metacentric_height",
    "roll_period",
    "roll_damping",
)
MAX_SEA_COMPONENTS = 1024
SEA_PHASES = ("per-ship", "fleet")
MAX_KNOT_INTERVAL = (
    0.1  # s: the default knot interval of the sea's spline truth (the largest multiple of dt <= it)
)
_TERM_KEYS = ("amplitude", "period", "frequency", "phase")
_SEGMENT_KEYS = (
    "kind",
    "duration",
    "acceleration",
    "turn_rate",
    "turn",
    "to_course",
    "direction",
    "speed",
    "angle",
    "legs",
    "first",
)
_SEGMENT_EXTRAS = {  # optional keys allowed beside kind and duration
    "straight": (),
    "accelerate": ("acceleration",),
    "turn": ("acceleration", "turn_rate", "turn", "to_course", "direction"),
    "moored": (),
    "speed": ("speed", "acceleration"),
    "zigzag": ("angle", "turn_rate", "legs", "first"),
}


class ScenarioError(Exception):
    """An unreadable or invalid scenario; ``key`` is "" for file-level problems."""

    def __init__(self, path: str, key: str, message: str):
        # args carry the parts so the exception pickles (e.g. across dask workers).
        super().__init__(str(path), key, message)
        self.path = str(path)
        self.key = key
        self.message = message

    def __str__(self) -> str:
        return (
            f"{self.path}: {self.key}: {self.message}"
            if self.key
            else f"{self.path}: {self.message}"
        )


@dataclass(frozen=True)
class Sinusoid:
    amplitude: float  # rad or m
    omega: float  # rad/s
    phase: float  # rad


@dataclass(frozen=True)
class Segment:
    kind: str
    duration: float  # s
    acceleration: float  # m/s^2, along the track
    turn_rate: float  # rad/s, course change rate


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


_ZERO3 = (0.0, 0.0, 0.0)
_ZERO33 = (_ZERO3, _ZERO3, _ZERO3)


@dataclass(frozen=True)
class SensorSpec:
    """One sensor triad (x, y, z body axes); see the error model in kernels/imu.py and
    docs/CONVENTIONS.md.

    Triads are per axis; matrices are 3x3 (row: sensor axis, column: body axis). ``*_sigma`` fields
    are the 1-sigma of each ship's random constant, added to the fixed part."""

    bias: tuple[float, float, float]  # rad/s or m/s^2
    bias_sigma: tuple[float, float, float]  # per-ship random constant, added to bias
    scale_factor: tuple[float, float, float]  # dimensionless
    scale_factor_sigma: tuple[float, float, float]
    noise_density: tuple[float, float, float]  # rad/sqrt(s) or m/s/sqrt(s)
    bias_instability: tuple[float, float, float] = (
        _ZERO3  # stationary sigma of the Gauss-Markov bias, rad/s, m/s^2
    )
    bias_correlation_time: tuple[float, float, float] = _ZERO3  # s (0 where bias_instability is 0)
    bias_instability_start: str = "stationary"  # Gauss-Markov state at t = 0: N(0, sigma^2) or 0
    random_walk: tuple[float, float, float] = (
        _ZERO3  # rate / acceleration random walk, rad/s/sqrt(s), m/s^2/sqrt(s)
    )
    scale_factor_asymmetry: tuple[float, float, float] = _ZERO3  # (K+ - K-) / K, dimensionless
    scale_factor_asymmetry_sigma: tuple[float, float, float] = _ZERO3
    misalignment: tuple = _ZERO33  # small-angle matrix M: sensed = (I + M) true, rad
    misalignment_sigma: tuple = _ZERO33
    resolution: tuple[float, float, float] = (
        _ZERO3  # LSB of an output increment, rad or m/s (0: not quantized)
    )
    g_sensitivity: tuple = _ZERO33  # gyro rate bias per specific force, rad/s per m/s^2 (gyro only)
    g_sensitivity_sigma: tuple = _ZERO33
    grade: str = ""  # the preset that filled the terms not written in the table ("" for none)

    @classmethod
    def zero(cls) -> SensorSpec:
        zeros = (0.0, 0.0, 0.0)
        return cls(zeros, zeros, zeros, zeros, zeros)


@dataclass(frozen=True)
class InitialError:
    """1-sigma per axis of each ship's INS initialisation error, drawn from DOMAIN_INITIAL_ERROR."""

    attitude: tuple[float, float, float]  # phi about north, east, down, rad
    velocity: tuple[float, float, float]  # north, east, down, m/s
    position: tuple[float, float, float]  # north, east, down, m


@dataclass(frozen=True)
class Alignment:
    """Coarse (analytic, from the first `coarse` seconds of increments) then fine alignment by the
    filter at the mooring (zero velocity, known position) until `duration`; navigation goes on from
    its result."""

    duration: float  # s, end of the fine alignment
    coarse: float  # s, end of the coarse alignment
    velocity_noise: tuple[
        float, float, float
    ]  # assumed 1-sigma of the zero-velocity measurement, m/s
    position_noise: tuple[
        float, float, float
    ]  # assumed 1-sigma of the known-position measurement, m
    level_sigma: float  # assumed 1-sigma of the coarse level error, rad
    heading_sigma: float  # assumed 1-sigma of the coarse heading error, rad


@dataclass(frozen=True)
class Outage:
    """A window without fixes: fixed (start, stop), or drawn per ship (start uniform in
    start_within, the duration fixed or uniform in duration_within; engine/parameters.py
    draw_outages). start and stop are then the envelope of every ship's window."""

    start: float  # s
    stop: float  # s (exclusive)
    start_within: tuple[float, float] | None = None  # s, drawn start: uniform in [lo, hi]
    duration: float = 0.0  # s, fixed duration of a drawn window
    duration_within: tuple[float, float] | None = None  # s, drawn duration: uniform in [lo, hi]


@dataclass(frozen=True)
class Aiding:
    """One aiding source every `every` updates: GNSS position and velocity fixes (NED); a log
    (forward) or DVL (three body axes) velocity of its own point; the depth of the IMU point."""

    kind: str
    interval: float  # s between fixes
    every: int  # updates between fixes
    position_noise: tuple[
        float, float, float
    ]  # GNSS: 1-sigma north, east, down, m (0: not measured)
    velocity_noise: tuple[float, float, float]  # GNSS: north, east, down; log / DVL: body axes, m/s
    measure_position: bool  # GNSS position / velocity measured
    measure_velocity: bool
    start: float  # s, first fix at or after it
    stop: float  # s, last fix at or before it
    outages: tuple[Outage, ...]
    axes: int = 0  # log / DVL: 1 forward, 3 forward, starboard, down
    scale_factor_sigma: float = 0.0  # log / DVL: 1-sigma of the per-ship scale-factor error
    misalignment_sigma: float = 0.0  # log / DVL: 1-sigma of the per-ship misalignment per axis, rad
    lever_arm: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # log / DVL / GNSS antenna from the IMU, body axes, m
    depth_noise: float = 0.0  # depth: 1-sigma, m
    position_bias_sigma: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # GNSS: 1-sigma of the bias at t = 0, m
    position_bias_correlation_time: float = (
        0.0  # GNSS: s of the Gauss-Markov bias (0: a random walk, "inf")
    )
    position_bias_random_walk: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # GNSS: m/sqrt(s) (random walk)
    heading_noise: float = 0.0  # heading: 1-sigma of the white noise, rad
    heading_bias_sigma: float = 0.0  # heading: 1-sigma of the per-ship constant bias, rad

    @property
    def position_bias(self) -> bool:
        return any(self.position_bias_sigma) or any(self.position_bias_random_walk)


@dataclass(frozen=True)
class FilterSpec:
    """The error-state Kalman filter of kernels/filter.py and the models it assumes (which may be
    mis-tuned)."""

    states: int
    interval: float  # s between covariance propagations
    every: int  # updates between covariance propagations
    gyro_noise: tuple[float, float, float]  # assumed angle random walk, rad/sqrt(s)
    accel_noise: tuple[float, float, float]  # assumed velocity random walk, m/s/sqrt(s)
    gyro_bias_sigma: tuple[float, float, float]  # initial 1-sigma of the gyro bias, rad/s
    accel_bias_sigma: tuple[float, float, float]  # initial 1-sigma of the accelerometer bias, m/s^2
    gyro_bias_drift: tuple[
        float, float, float
    ]  # assumed rate random walk of the gyro bias, rad/s/sqrt(s)
    accel_bias_drift: tuple[
        float, float, float
    ]  # assumed random walk of the accelerometer bias, m/s^2/sqrt(s)
    attitude_sigma: tuple[float, float, float]  # initial 1-sigma of phi (N, E, D), rad
    velocity_sigma: tuple[float, float, float]  # initial 1-sigma of the velocity error, m/s
    position_sigma: tuple[float, float, float]  # initial 1-sigma of the position error (N, E, D), m
    position_noise: tuple[float, float, float]  # assumed GNSS position noise, m
    velocity_noise: tuple[float, float, float]  # assumed GNSS velocity noise, m/s
    body_velocity_noise: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # assumed log / DVL noise, body axes, m/s
    depth_noise: float = 0.0  # assumed depth noise, m
    gnss_lever_arm: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # assumed GNSS antenna lever arm, body axes, m
    heading_noise: float = 0.0  # assumed heading-reference noise, rad
    scale_factor_states: tuple[
        str, ...
    ] = ()  # optional states (SCALE_FACTOR_STATES order): gyro, accel, log
    gyro_scale_factor_sigma: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # their initial 1-sigma (ratio)
    accel_scale_factor_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    log_scale_factor_sigma: float = 0.0
    log_misalignment_sigma: float = 0.0  # rad, per axis

    @property
    def n_states(self) -> int:
        """The filter's state count: the 15 and the scale-factor states."""
        return self.states + sum(
            {"gyro": 3, "accel": 3, "log": 1, "log_misalignment": 3}[s]
            for s in self.scale_factor_states
        )


@dataclass(frozen=True)
class DampingSpec:
    """Classical marine damping (kernels/damping.py): a velocity-damped Schuler loop with the log /
    DVL velocity and a damped vertical channel with the depth sensor, instead of a Kalman filter."""

    horizontal: bool  # Schuler damping on (outside the `off` windows)
    damping_ratio: float  # zeta of the damped Schuler loop
    frequency_ratio: float  # its natural frequency over the Schuler frequency
    off: tuple[Outage, ...]  # windows with the horizontal damping off
    vertical: bool  # vertical channel damping on
    vertical_time_constant: float  # s, tau of the vertical loop's multiple root
    vertical_order: int  # 2 or 3


@dataclass(frozen=True)
class Scenario:
    path: str
    name: str
    description: str
    text: str = dataclasses.field(repr=False)
    dt: float
    duration: float
    output_interval: float
    steps: int
    output_every: int
    epochs: int
    algorithm: str
    vertical_channel: str
    ships: int
    seed: int
    sway_phase: str
    course_sigma: float
    position_sigma: float
    latitude: float
    longitude: float
    height: float
    course: float
    speed: float
    velocity_model: str
    roll_mean: float
    pitch_mean: float
    yaw_mean: float
    roll: tuple[Sinusoid, ...]
    pitch: tuple[Sinusoid, ...]
    yaw: tuple[Sinusoid, ...]
    surge: tuple[Sinusoid, ...]
    sway: tuple[Sinusoid, ...]
    heave: tuple[Sinusoid, ...]
    segments: tuple[Segment, ...]
    gyro: SensorSpec
    accel: SensorSpec
    # a [sweep]: the fields above are then those of its first value, and `sweep.scenarios` holds
    # every value's
    sweep: Sweep | None = None
    transition: float = 0.0  # s, smooth joins of the segments (0: steps)
    track: Track | None = None
    lever_arm: tuple[float, float, float] = (
        0.0,
        0.0,
        0.0,
    )  # m, IMU from the centre of rotation, body axes
    sea: Any = None  # engine.physics.sea.SeaSpec of the [sea] table, or None
    initial_error: InitialError | None = None
    aiding: tuple[Aiding, ...] = ()
    filter: FilterSpec | None = None
    alignment: Alignment | None = None
    damping: DampingSpec | None = None
    warnings: tuple[
        tuple[str, str], ...
    ] = ()  # (key, message): legal but questionable (one stderr line each)

    def with_overrides(self, *, ships=None, seed=None, duration=None) -> Scenario:
        """Copy with command-line style overrides, validated like the file values."""
        changes: dict[str, Any] = {}
        try:
            if ships is not None:
                changes["ships"] = _override_ships(ships)
            if seed is not None:
                changes["seed"] = _override_seed(seed)
            if duration is not None:
                changes["duration"] = _override_duration(duration)
                changes.update(
                    _timing(self.dt, self.output_interval, changes["duration"], "--duration")
                )
                for i, a in enumerate(self.aiding):
                    _check_aiding_window(a, changes["duration"], f"aiding[{i}]", "--duration")
                if self.damping is not None:
                    _check_windows(
                        self.damping.off,
                        changes["duration"],
                        "damping.horizontal_off",
                        "--duration",
                    )
                if (
                    self.track is not None
                    and changes["duration"] > self.track.t[-1] + 1e-9 * self.dt
                ):
                    raise _Invalid(
                        "--duration",
                        f"{changes['duration']:g} s is longer than the track "
                        f"({self.track.t[-1]:g} s)",
                    )
            if self.sweep is not None:
                per_value = (
                    _ships_per_value(changes["ships"], len(self.sweep.labels), "--ships")
                    if "ships" in changes
                    else self.sweep.ships_per_value
                )
                changes["sweep"] = dataclasses.replace(
                    self.sweep,
                    ships_per_value=per_value,
                    scenarios=tuple(
                        dataclasses.replace(block, **changes) for block in self.sweep.scenarios
                    ),
                )
        except _Invalid as err:
            raise ScenarioError(self.path, err.key, err.message) from None
        return dataclasses.replace(self, **changes)

    @property
    def aided(self) -> bool:
        """True when a Kalman filter runs (kernels/filter.py): the aided kernels instead of the
        free-inertial ones."""
        return self.filter is not None

    def perfect(self) -> Scenario:
        """Copy with error-free sensors (no bias, scale factor or noise, fixed or random)."""
        sweep = self.sweep and dataclasses.replace(
            self.sweep, scenarios=tuple(block.perfect() for block in self.sweep.scenarios)
        )
        return dataclasses.replace(
            self, gyro=SensorSpec.zero(), accel=SensorSpec.zero(), sweep=sweep
        )

    def for_ships(self, ship0: int, ship1: int) -> Scenario:
        """The scenario that ships [ship0, ship1) run: this one, or for a sweep the one value's
        block holding them all (ValueError where the range spans blocks: `Sweep.pieces` splits
        it)."""
        if self.sweep is None:
            return self
        pieces = self.sweep.pieces(ship0, ship1)
        if len(pieces) != 1:
            raise ValueError(f"ships {ship0}..{ship1 - 1} span {len(pieces)} values of the sweep")
        return pieces[0][2]

    def to_dict(self) -> dict:
        """JSON-serialisable SI summary: every field except the TOML source text (a sweep as
        `Sweep.summary`)."""
        out = {
            f.name: _plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in ("text", "sweep")
        }
        if self.sweep is not None:
            out["sweep"] = self.sweep.summary()
        return out


@dataclass(frozen=True)
class Sweep:
    """A parameter swept across the fleet: value i is run by the contiguous ship block [i n, (i + 1)
    n) of n = ships_per_value ships, each block the scenario with ``keys`` set to ``values[i]``
    (parsed and validated like the file itself). Per-ship randomness stays keyed by the global ship
    id, so a ship's results are those of a run of its value alone that holds the same ship id."""

    keys: tuple[str, ...]  # dotted scenario keys, zipped (one value of each per sweep value)
    values: tuple[tuple, ...]  # per sweep value, the TOML value of each key as written
    labels: tuple[
        str, ...
    ]  # per sweep value, as the report shows it ("0.01 deg/h"; "a, b" for zipped keys)
    numeric: (
        tuple[float, ...] | None
    )  # SI value per sweep value (one quantity key of one dimension), else None
    dimension: str | None  # the dimension of `numeric`
    ships_per_value: int
    scenarios: tuple[Scenario, ...] = dataclasses.field(repr=False, compare=False)

    def ranges(self) -> list[tuple[int, int]]:
        n = self.ships_per_value
        return [(i * n, (i + 1) * n) for i in range(len(self.labels))]

    def value_of(self, ship: int) -> int:
        return int(ship) // self.ships_per_value

    def pieces(self, ship0: int, ship1: int) -> list[tuple[int, int, Scenario]]:
        """[ship0, ship1) cut at the block boundaries: (first ship, end, that block's scenario)."""
        out, a = [], int(ship0)
        while a < ship1:
            i = self.value_of(a)
            b = min(int(ship1), (i + 1) * self.ships_per_value)
            out.append((a, b, self.scenarios[i]))
            a = b
        return out

    def summary(self) -> dict:
        """JSON-serialisable: keys, values (as written), labels, SI values, ships per value and ship
        ranges."""
        return {
            "keys": list(self.keys),
            "values": [list(v) for v in self.values],
            "labels": list(self.labels),
            "numeric": None if self.numeric is None else list(self.numeric),
            "dimension": self.dimension,
            "ships_per_value": self.ships_per_value,
            "ranges": [list(r) for r in self.ranges()],
        }


def load_scenario(path, *, ships=None, seed=None, duration=None) -> Scenario:
    """Read and validate a scenario file; any problem raises ScenarioError."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SCENARIO_BYTES + 1)
        if len(data) > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                path, "", f"larger than {MAX_SCENARIO_BYTES >> 20} MiB: not a scenario file"
            )
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            path, "", f"not UTF-8 text ({err.reason} at byte {err.start})"
        ) from None
    except OSError as err:
        raise ScenarioError(path, "", f"cannot read file: {err.strerror or err}") from None
    return parse_scenario(text, path, ships=ships, seed=seed, duration=duration)


def parse_scenario(
    text: str, path: str = "<string>", *, ships=None, seed=None, duration=None
) -> Scenario:
    """Validate scenario TOML source; ``path`` is used for the name default and in errors."""
    path = str(path)
    if len(text) > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            path, "", f"larger than {MAX_SCENARIO_BYTES >> 20} MiB: not a scenario file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(path, "", f"invalid TOML: {err}") from None
    except RecursionError:
        raise ScenarioError(path, "", "invalid TOML: arrays or tables nested too deeply") from None
    try:
        if "sweep" in data:
            return _sweep_scenario(data, path, text, _Overrides(ships, seed, duration))
        fields = _parse(_Table(data, "", _ROOT_KEYS), path, _Overrides(ships, seed, duration))
    except _Invalid as err:
        raise ScenarioError(path, err.key, err.message) from None
    return Scenario(path=path, text=text, **fields)


# --- reading TOML tables
# ---------------------------------------------------------------------------------


class _Invalid(Exception):
    """Raised while parsing; turned into ScenarioError (which also knows the path) at the API
    boundary."""

    def __init__(self, key: str, message: str):
        super().__init__(key, message)
        self.key = key
        self.message = message


_MISSING = object()
_schema_lock = threading.Lock()
_schema_log: list | None = (
    None  # while `schema()` runs: every key the parser reads, in the order it reads them
)


def _record(table: "_Table", name: str, kind: str, **info) -> None:
    if _schema_log is not None:
        _schema_log.append(
            {"key": re.sub(r"\[\d+\]", "[]", table.child(name)), "kind": kind, **info}
        )


class _Table:
    """A TOML table with its dotted key; unknown keys are rejected up front."""

    def __init__(self, data: dict, key: str, allowed):
        self.data = data
        self.key = key
        for name in data:
            if name not in allowed:
                raise _Invalid(self.child(name), _unknown_key_message(name, allowed))

    def child(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, required: bool = False):
        if required and name not in self.data:
            raise _Invalid(self.child(name), "missing required key")
        return self.data.get(name, _MISSING)

    def table(self, name: str, allowed) -> _Table:
        _record(self, name, "table")
        value = self.data.get(name, {})
        if not isinstance(value, dict):
            raise _Invalid(self.child(name), "table expected")
        return _Table(value, self.child(name), allowed)

    def tables(self, name: str, allowed) -> list[_Table]:
        _record(self, name, "array of tables")
        value = self.data.get(name, [])
        if not isinstance(value, list):
            raise _Invalid(self.child(name), "array of tables expected, e.g. [ { ... } ]")
        key = self.child(name)
        items = []
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise _Invalid(f"{key}[{i}]", "table expected")
            items.append(_Table(item, f"{key}[{i}]", allowed))
        return items

    def resolve(self, name: str, aliases=()) -> str:
        """The one spelling of a term present in the table (the canonical name when none is)."""
        present = [n for n in (name, *aliases) if n in self.data]
        if len(present) > 1:
            raise _Invalid(
                self.child(present[1]),
                f"give {present[0]} or {present[1]} (the same term), not both",
            )
        return present[0] if present else name

    def quantity(
        self, name: str, dimension: str, default: str | None = None, required: bool = False
    ) -> float:
        _record(self, name, "quantity", dimension=dimension, default=default, required=required)
        value = self.raw(name, required)
        if value is _MISSING and default is None:
            return None  # an optional key without a default (the caller decides)
        return _quantity(default if value is _MISSING else value, self.child(name), dimension)

    def string(
        self,
        name: str,
        default: str | None = None,
        choices=None,
        required: bool = False,
        default_text: str | None = None,
    ) -> str:
        _record(
            self,
            name,
            "string",
            default=default,
            choices=tuple(choices) if choices else None,
            required=required,
            default_text=default_text,
        )
        value = self.raw(name, required)
        if value is _MISSING:
            return default
        if not isinstance(value, str):
            raise _Invalid(self.child(name), "string expected")
        if choices is not None and value not in choices:
            raise _Invalid(
                self.child(name), f"{value!r} is not one of {', '.join(map(repr, choices))}"
            )
        return value

    def strings(self, name: str, choices) -> tuple[str, ...]:
        """An array of distinct strings, each one of `choices` (absent: empty), returned in the
        order of `choices`."""
        _record(self, name, "strings", choices=tuple(choices))
        value = self.raw(name)
        if value is _MISSING:
            return ()
        key = self.child(name)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise _Invalid(
                key, f"array of strings expected, e.g. [{', '.join(map(repr, choices))}]"
            )
        for i, v in enumerate(value):
            if v not in choices:
                raise _Invalid(
                    f"{key}[{i}]", f"{v!r} is not one of {', '.join(map(repr, choices))}"
                )
            if value.index(v) != i:
                raise _Invalid(f"{key}[{i}]", f"{v!r} is given twice")
        return tuple(c for c in choices if c in value)

    def number(self, name: str, default: float) -> float:
        """A plain dimensionless TOML number (integer or float)."""
        _record(self, name, "number", default=default)
        value = self.raw(name)
        if value is _MISSING:
            return default
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise _Invalid(self.child(name), f"finite number expected, got {_toml_type(value)}")
        return float(value)

    def integer(self, name: str, default: int) -> int:
        _record(self, name, "integer", default=default)
        value = self.raw(name)
        return default if value is _MISSING else _integer(value, self.child(name))

    def pair(self, name: str, dimension: str) -> tuple[float, float] | None:
        """An array of two quantities [lo, hi] with lo <= hi, or None when absent."""
        _record(self, name, "pair", dimension=dimension)
        value = self.raw(name)
        if value is _MISSING:
            return None
        key = self.child(name)
        if not isinstance(value, list) or len(value) != 2:
            raise _Invalid(
                key,
                f'array of 2 expected [lo, hi], e.g. ["{units.example(dimension)}", '
                f'"{units.example(dimension)}"]',
            )
        lo, hi = (_quantity(v, f"{key}[{i}]", dimension) for i, v in enumerate(value))
        if hi < lo:
            raise _Invalid(key, f"reversed: {lo:g} to {hi:g} (give [lo, hi] with lo <= hi)")
        return lo, hi

    def time_or_infinite(self, name: str, default: str) -> float:
        """A time, or the string "inf" (math.inf)."""
        _record(self, name, "quantity", dimension="time", default=default, required=False)
        value = self.raw(name)
        value = default if value is _MISSING else value
        if value == "inf":
            return math.inf
        return _quantity(value, self.child(name), "time")

    def triad(
        self,
        name: str,
        dimension: str,
        minimum: float | None = None,
        aliases=(),
        per_second: tuple[str, float] | None = None,
    ) -> tuple[float, float, float]:
        """One quantity for all three axes, or an array of three. ``per_second`` = (dimension, h):
        values may also be given in that dimension, which are multiplied by h (a rate LSB to the LSB
        of an increment over h)."""
        _record(
            self,
            name,
            "triad",
            dimension=dimension,
            minimum=minimum,
            aliases=tuple(aliases),
            per_second=per_second[0] if per_second else None,
        )
        name = self.resolve(name, aliases)
        value = self.raw(name)
        key = self.child(name)
        if value is _MISSING:
            return (0.0, 0.0, 0.0)
        if not isinstance(value, list):
            return (_bounded_quantity(value, key, dimension, minimum, per_second),) * 3
        if len(value) != 3:
            raise _Invalid(key, f"array of 3 expected (x, y, z), got {len(value)} values")
        return tuple(
            _bounded_quantity(v, f"{key}[{i}]", dimension, minimum, per_second)
            for i, v in enumerate(value)
        )

    def matrix(
        self,
        name: str,
        dimension: str,
        minimum: float | None = None,
        aliases=(),
        short: str = "diagonal",
    ) -> tuple[str, tuple]:
        """A 3x3 array of quantities (row: sensor axis, column: body axis), or a short form: one
        quantity (or, for short = "diagonal", an array of three) meaning the diagonal, or for short
        = "off-diagonal" every off-diagonal entry. Returns (the spelling used, the matrix)."""
        _record(
            self,
            name,
            "matrix",
            dimension=dimension,
            minimum=minimum,
            aliases=tuple(aliases),
            short=short,
        )
        name = self.resolve(name, aliases)
        value = self.raw(name)
        key = self.child(name)
        if value is _MISSING:
            return name, _ZERO33
        shape_hint = "a 3x3 array of quantities [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]]"
        if not isinstance(value, list):
            if short == "none":
                raise _Invalid(key, f"{shape_hint} expected")
            q = _bounded_quantity(value, key, dimension, minimum)
            if short == "diagonal":
                return name, tuple(tuple(q if i == j else 0.0 for j in range(3)) for i in range(3))
            return name, tuple(tuple(0.0 if i == j else q for j in range(3)) for i in range(3))
        if short == "diagonal" and len(value) == 3 and not any(isinstance(v, list) for v in value):
            d = [
                _bounded_quantity(v, f"{key}[{i}]", dimension, minimum) for i, v in enumerate(value)
            ]
            return name, tuple(tuple(d[i] if i == j else 0.0 for j in range(3)) for i in range(3))
        if len(value) != 3 or not all(isinstance(row, list) and len(row) == 3 for row in value):
            raise _Invalid(key, f"{shape_hint} expected")
        return name, tuple(
            tuple(
                _bounded_quantity(v, f"{key}[{i}][{j}]", dimension, minimum)
                for j, v in enumerate(row)
            )
            for i, row in enumerate(value)
        )


def _quantity(value, key: str, dimension: str) -> float:
    try:
        return units.parse_quantity(value, dimension)
    except UnitError as err:
        raise _Invalid(key, str(err)) from None


def _bounded_quantity(
    value,
    key: str,
    dimension: str,
    minimum: float | None,
    per_second: tuple[str, float] | None = None,
) -> float:
    try:
        quantity = units.parse_quantity(value, dimension)
    except UnitError as err:
        if per_second is None:
            raise _Invalid(key, str(err)) from None
        try:
            quantity = units.parse_quantity(value, per_second[0]) * per_second[1]
        except UnitError:
            raise _Invalid(
                key,
                f"{err}; or a {per_second[0]} per LSB (accepted: "
                f"{', '.join(units.accepted_units(per_second[0]))})",
            ) from None
    return quantity if minimum is None else _at_least(quantity, minimum, key)


def _integer(value, key: str) -> int:
    # bool is an int subclass in Python; TOML true/false is not an integer.
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Invalid(key, f"integer expected, got {_toml_type(value)}")
    return value


def _toml_type(value) -> str:
    names = {
        bool: "boolean",
        str: "string",
        float: "float",
        int: "integer",
        list: "array",
        dict: "table",
    }
    return next((n for t, n in names.items() if isinstance(value, t)), type(value).__name__)


def _unknown_key_message(name: str, allowed) -> str:
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown key; {hint}allowed: {', '.join(allowed)}"


def _at_least(value: float, minimum: float, key: str) -> float:
    if value < minimum:
        raise _Invalid(key, f"must be >= {minimum:g}")
    return value


def _at_most(value: float, limit: float, key: str, unit: str, why: str) -> float:
    if not abs(value) <= limit:
        raise _Invalid(key, f"{value:.6g} {unit} is {why} (|value| <= {limit:g} {unit})")
    return value


def _positive(value: float, key: str) -> float:
    if not value > 0.0:
        raise _Invalid(key, "must be > 0")
    return value


def _multiple(value: float, step: float) -> int | None:
    """``value / step`` if it is a whole number >= 1 (within MULTIPLE_RTOL), else None."""
    ratio = value / step
    count = round(ratio)
    return count if count >= 1 and abs(ratio - count) <= MULTIPLE_RTOL * count else None


def _plain(value):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


# --- sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Overrides:
    """Command-line values that replace the file's (which are then neither read nor required)."""

    ships: Any = None
    seed: Any = None
    duration: Any = None


def _parse(root: _Table, path: str, overrides: _Overrides) -> dict[str, Any]:
    fields = _run(root.table("run", _RUN_KEYS), path, overrides.duration)
    fields.update(_fleet(root.table("fleet", _FLEET_KEYS), overrides))
    initial = root.table("initial", _INITIAL_KEYS)
    motion = root.table("motion", _MOTION_KEYS)
    on_track = motion.has("track") or motion.has("waypoint")
    fields.update(_initial(initial, on_track))
    _check_dispersion(fields, root.table("fleet", _FLEET_KEYS))
    fields["velocity_model"] = motion.string(
        "velocity_model", VelocityModel.COURSE.label, VelocityModel.labels()
    )
    motion.quantity(
        "transition", "time", "0 s"
    )  # read before the segment tables: the reference lists the
    motion.string("track", None)  # keys of [motion] before its arrays of tables
    motion.quantity("waypoint_turn_rate", "rate", "1 deg/s")
    fields["segments"], segment_keys = _segments(
        motion, fields["dt"], fields["speed"], fields["course"]
    )
    fields["transition"] = _transition(motion, fields, segment_keys)
    fields["track"] = _track(motion, path, fields, root.table("fleet", _FLEET_KEYS))
    fields.update(
        _oscillation(root.table("oscillation", _OSCILLATION_KEYS), fields["dt"], fields["height"])
    )
    if root.has("sea"):
        fields["sea"] = _sea(root.table("sea", _SEA_KEYS), fields)
    imu = root.table("imu", ("grade", "lever_arm", "gyro", "accel"))
    fields["lever_arm"] = _lever_arm(imu, fields)
    grade = imu.string("grade", None, GRADES)
    h = 0.5 * fields["dt"]
    fields["gyro"] = _sensor(imu.table("gyro", _SENSOR_KEYS["gyro"]), "gyro", grade, h)
    fields["accel"] = _sensor(imu.table("accel", _SENSOR_KEYS["accel"]), "accel", grade, h)
    fields.update(
        _aided(root, fields, "--duration" if overrides.duration is not None else "run.duration")
    )
    return fields


# --- sweeps
# ---------------------------------------------------------------------------------------------


def _sweep_scenario(data: dict, path: str, text: str, overrides: _Overrides) -> Scenario:
    """A scenario with a [sweep]: every value's block parsed as the file with that value written in
    (so each value is validated as the file's own would be); the result has the first block's fields
    and the Sweep."""
    root = _Table(data, "", _ROOT_KEYS)
    sweep = root.table("sweep", _SWEEP_KEYS)
    keys, listed = _sweep_keys(sweep)
    values = _sweep_values(sweep, keys, listed)
    ships = _sweep_ships(sweep, root.table("fleet", _FLEET_KEYS), len(values), overrides)
    base = {name: value for name, value in data.items() if name != "sweep"}
    blocks = []
    for i, value in enumerate(values):
        block = copy.deepcopy(base)
        for j, (key, v) in enumerate(zip(keys, value)):
            _set_key(block, key, v, _listed(sweep.child("key"), j, listed))
        try:
            fields = _parse(
                _Table(block, "", _ROOT_KEYS), path, dataclasses.replace(overrides, ships=ships)
            )
        except _Invalid as err:
            raise _sweep_error(err, sweep, keys, listed, value, i) from None
        blocks.append(Scenario(path=path, text=text, **fields))
    labels = tuple(", ".join(_label(v) for v in value) for value in values)
    numeric, dimension = _sweep_numeric(keys, values)
    found = Sweep(keys, values, labels, numeric, dimension, ships // len(values), tuple(blocks))
    return dataclasses.replace(blocks[0], sweep=found)


def _listed(key: str, index: int, listed: bool) -> str:
    return f"{key}[{index}]" if listed else key


def _sweep_keys(sweep: _Table) -> tuple[tuple[str, ...], bool]:
    _record(sweep, "key", "string or array of strings", required=True)
    raw = sweep.raw("key", required=True)
    listed = isinstance(raw, list)
    names = raw if listed else [raw]
    if not names:
        raise _Invalid(sweep.child("key"), "empty array: name at least one scenario key")
    keys: list[str] = []
    for j, name in enumerate(names):
        where = _listed(sweep.child("key"), j, listed)
        if not isinstance(name, str):
            raise _Invalid(
                where,
                'a dotted scenario key expected (e.g. "imu.gyro.bias_sigma"), got '
                f"{_toml_type(name)}",
            )
        if not _SWEEP_KEY_SYNTAX.fullmatch(name):
            raise _Invalid(
                where,
                f'{name!r} is not a dotted scenario key (e.g. "oscillation.roll[0].amplitude")',
            )
        table = name.split(".")[0].split("[")[0]
        if table not in _ROOT_KEYS or table == "sweep":
            raise _Invalid(
                where,
                f"{name}: no table {table!r} to sweep; "
                + _unknown_key_message(table, _ROOT_KEYS[:-1]),
            )
        if re.sub(r"\[\d+\]", "", name) in SWEEP_FIXED:
            raise _Invalid(
                where,
                f"{name} cannot be swept: the ships of one run share its timing (run.dt, "
                "run.duration, run.output_interval), the fleet's size and seed and the run's name; "
                "make separate runs",
            )
        if name in keys:
            raise _Invalid(where, f"{name} is named twice")
        keys.append(name)
    return tuple(keys), listed


def _sweep_values(sweep: _Table, keys: tuple[str, ...], listed: bool) -> tuple[tuple, ...]:
    _record(sweep, "values", "array", required=True)
    raw = sweep.raw("values", required=True)
    where = sweep.child("values")
    if not isinstance(raw, list):
        raise _Invalid(
            where, f"array expected (one value per block of ships), got {_toml_type(raw)}"
        )
    if not raw:
        raise _Invalid(where, "empty array: give at least one value")
    if len(raw) > MAX_SWEEP_VALUES:
        raise _Invalid(where, f"at most {MAX_SWEEP_VALUES} values, got {len(raw)}")
    out: list[tuple] = []
    for i, value in enumerate(raw):
        if listed:
            if not isinstance(value, list) or len(value) != len(keys):
                raise _Invalid(
                    f"{where}[{i}]",
                    f"an array of {len(keys)} value(s) expected, one for each sweep.key "
                    f"({', '.join(keys)})",
                )
            entry = tuple(value)
        else:
            entry = (value,)
        if entry in out:
            raise _Invalid(f"{where}[{i}]", f"repeats sweep.values[{out.index(entry)}]")
        out.append(entry)
    return tuple(out)


def _sweep_ships(sweep: _Table, fleet: _Table, count: int, overrides: _Overrides) -> int:
    """The fleet's ship count: --ships, else ships_per_value x values, else fleet.ships; a whole
    number per value."""
    _record(
        sweep,
        "ships_per_value",
        "integer",
        default=None,
        default_text="fleet.ships / number of values",
    )
    given = sweep.raw("ships_per_value")
    key = sweep.child("ships_per_value")
    if overrides.ships is not None:
        ships = _override_ships(overrides.ships)
        _ships_per_value(ships, count, "--ships")
        return ships
    if given is _MISSING:
        ships = _check_ships(fleet.integer("ships", 1), fleet.child("ships"))
        _ships_per_value(ships, count, fleet.child("ships"))
        return ships
    per_value = _integer(given, key)
    if per_value < 1:
        raise _Invalid(key, f"must be >= 1, got {per_value}")
    ships = _check_ships(per_value * count, key)
    if fleet.has("ships") and fleet.integer("ships", 1) != ships:
        raise _Invalid(
            key,
            f"{per_value} ships x {count} value{'s' * (count > 1)} is {ships} ships, but "
            "fleet.ships = "
            f"{fleet.raw('ships')}: give one of the two, or make them agree",
        )
    return ships


def _ships_per_value(ships: int, count: int, key: str) -> int:
    if ships % count:
        raise _Invalid(
            key,
            f"{ships} ships do not split evenly into the sweep's {count} values: give a multiple "
            "of "
            f"{count}",
        )
    return ships // count


def _set_key(data: dict, key: str, value, where: str) -> None:
    """Write `value` at the dotted `key` (tables made where missing; an item of an array must exist)
    in place of the term under any of its spellings."""
    node: Any = data
    done = ""
    parts = key.split(".")
    for k, part in enumerate(parts):
        match = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        name, index = match.group(1), match.group(2)
        last = k == len(parts) - 1
        parent, done = done, f"{done}.{name}" if done else name
        if index is None:
            if last:
                if parent in ("imu.gyro", "imu.accel"):
                    for term, aliases in _SENSOR_TERMS.items():
                        if name in (term, *aliases):
                            for spelling in (term, *aliases):
                                node.pop(spelling, None)
                node[name] = value
                return
            node = node.setdefault(name, {})
        else:
            items, i = node.get(name), int(index)
            if not isinstance(items, list) or i >= len(items):
                given = len(items) if isinstance(items, list) else 0
                raise _Invalid(where, f"{key}: the scenario has no {done}[{i}] ({given} given)")
            done = f"{done}[{i}]"
            if last:
                items[i] = value
                return
            node = items[i]
        if not isinstance(node, dict):
            raise _Invalid(where, f"{key}: {done} is not a table in the scenario")


def _sweep_error(
    err: _Invalid, sweep: _Table, keys: tuple[str, ...], listed: bool, value: tuple, i: int
) -> _Invalid:
    """A block's parse error as one line naming the sweep: sweep.key when the key itself is not a
    scenario value, else sweep.values[i] with the key and value."""
    for j, key in enumerate(keys):
        inside = key == err.key or key.startswith(err.key + ".") or key.startswith(err.key + "[")
        if inside and err.message.startswith("unknown key"):
            shown = key if key == err.key else f"{key}: {err.key}"
            return _Invalid(_listed(sweep.child("key"), j, listed), f"{shown}: {err.message}")
        if key == err.key and err.message.endswith("expected") and "table" in err.message:
            return _Invalid(
                _listed(sweep.child("key"), j, listed),
                f"{key} is a table, not a value: name one of its keys",
            )
    where = f"{sweep.child('values')}[{i}]"
    if err.key in keys:
        j = keys.index(err.key)
        return _Invalid(_listed(where, j, listed), f"{err.key} = {_shown(value[j])}: {err.message}")
    written = ", ".join(f"{k} = {_shown(v)}" for k, v in zip(keys, value))
    return _Invalid(where, f"with {written}: {err.key}: {err.message}")


def _shown(value) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _label(value) -> str:
    return value if isinstance(value, str) else _shown(value)


def _sweep_numeric(
    keys: tuple[str, ...], values: tuple[tuple, ...]
) -> tuple[tuple[float, ...] | None, str | None]:
    """The SI value of each sweep value where one key is swept with quantities of one dimension, or
    with plain numbers (an integer code such as a sea state: dimension "number"); the report plots
    against it. Else (None, None)."""
    if len(keys) != 1:
        return None, None
    if all(isinstance(v[0], (int, float)) and not isinstance(v[0], bool) for v in values):
        return tuple(float(v[0]) for v in values), "number"
    if not all(isinstance(v[0], str) for v in values):
        return None, None
    for dimension in units.DIMENSIONS:
        try:
            return tuple(units.parse_quantity(v[0], dimension) for v in values), dimension
        except UnitError:
            continue
    return None, None


def _name_problem(name: str) -> str | None:
    """Why `name` cannot name a run directory, or None."""
    if name == "":
        return "empty"
    if name in (".", ".."):
        return f"{name!r} is not a name"
    if "/" in name or "\\" in name:
        return "contains a path separator (a run name is one directory name, not a path)"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "contains a control character"
    if name != name.strip():
        return "has leading or trailing whitespace"
    if name[0] in ".-":
        return f"starts with {name[0]!r}"
    if len(name) > MAX_NAME_LENGTH or len(name.encode("utf-8")) > 255:
        return f"longer than {MAX_NAME_LENGTH} characters"
    return None


def _run_name(run: _Table, path: str) -> str:
    given = run.has("name")
    name = run.string("name", Path(path).stem)
    problem = _name_problem(name)
    if problem:
        shown = name if len(name) <= 40 else name[:37] + "..."
        where = (
            ""
            if given
            else f" (the file name {Path(path).name!r} gives no usable run name: set run.name)"
        )
        raise _Invalid(run.child("name"), f"{shown!r} {problem}{where}")
    return name


def _check_dispersion(fields: dict, fleet: _Table) -> None:
    """Dispersed starts (DISPERSION_SIGMAS sigma) must stay inside the validated latitude band."""
    sigma = fields["position_sigma"]
    if sigma == 0.0:
        return
    radius = float(earth_model(fields["latitude"], fields["height"])["R_M"]) + fields["height"]
    reach = math.degrees(abs(fields["latitude"]) + DISPERSION_SIGMAS * sigma / radius)
    if reach > POLE_LIMIT_DEG:
        raise _Invalid(
            fleet.child("position_sigma"),
            f"{sigma:g} m of dispersion at latitude {math.degrees(fields['latitude']):g} deg "
            "would start "
            f"ships up to {reach:.3g} deg ({DISPERSION_SIGMAS:g} sigma), beyond the validated "
            f"+-{POLE_LIMIT_DEG:g} deg; reduce it or start further from the pole",
        )


def _run(run: _Table, path: str, duration_override) -> dict[str, Any]:
    dt = run.quantity("dt", "time", "2 ms")
    _positive(dt, run.child("dt"))
    if dt > MAX_DT:
        raise _Invalid(run.child("dt"), f"must be <= {MAX_DT:g} s")
    output_interval = _positive(
        run.quantity("output_interval", "time", "1 s"), run.child("output_interval")
    )
    if duration_override is None:
        duration, duration_key = (
            run.quantity("duration", "time", required=True),
            run.child("duration"),
        )
    else:
        duration, duration_key = _override_duration(duration_override), "--duration"
    return {
        "name": _run_name(run, path),
        "description": run.string("description", ""),
        "dt": dt,
        "output_interval": output_interval,
        "duration": duration,
        **_timing(dt, output_interval, duration, duration_key),
        "algorithm": Algorithm.from_label(
            run.string("algorithm", Algorithm.TWO_SAMPLE.label, Algorithm.accepted())
        ).label,
        "vertical_channel": run.string(
            "vertical_channel", VerticalChannel.TRUTH.label, VerticalChannel.labels()
        ),
    }


def _timing(
    dt: float, output_interval: float, duration: float, duration_key: str
) -> dict[str, int]:
    output_every = _multiple(output_interval, dt)
    if output_every is None:
        raise _Invalid("run.output_interval", f"must be a whole multiple of run.dt ({dt:g} s)")
    _positive(duration, duration_key)
    steps = _multiple(duration, dt)
    if steps is None:
        raise _Invalid(duration_key, f"must be a whole multiple of run.dt ({dt:g} s)")
    if steps >= STEP_LIMIT:
        raise _Invalid(duration_key, f"{steps} steps of run.dt is too many (limit 2**32 - 1)")
    if steps % output_every:
        raise _Invalid(
            duration_key, f"must be a whole multiple of run.output_interval ({output_interval:g} s)"
        )
    return {"steps": steps, "output_every": output_every, "epochs": steps // output_every + 1}


def _fleet(fleet: _Table, overrides: _Overrides) -> dict[str, Any]:
    return {
        "ships": _override_ships(overrides.ships)
        if overrides.ships is not None
        else _check_ships(fleet.integer("ships", 1), fleet.child("ships")),
        "seed": _override_seed(overrides.seed)
        if overrides.seed is not None
        else _check_seed(fleet.integer("seed", 0), fleet.child("seed")),
        "sway_phase": fleet.string("sway_phase", "fixed", SWAY_PHASES),
        "course_sigma": _at_least(
            fleet.quantity("course_sigma", "angle", "0 rad"), 0.0, fleet.child("course_sigma")
        ),
        "position_sigma": _at_least(
            fleet.quantity("position_sigma", "length", "0 m"), 0.0, fleet.child("position_sigma")
        ),
    }


def _check_ships(ships: int, key: str) -> int:
    if not 1 <= ships <= MAX_SHIPS:
        raise _Invalid(key, f"must be between 1 and 2**31 - 1, got {ships}")
    return ships


def _check_seed(seed: int, key: str) -> int:
    if not 0 <= seed < SEED_LIMIT:
        raise _Invalid(key, f"must be between 0 and 2**64 - 1, got {seed}")
    return seed


def _override_ships(ships) -> int:
    return _check_ships(_integer(ships, "--ships"), "--ships")


def _override_seed(seed) -> int:
    return _check_seed(_integer(seed, "--seed"), "--seed")


def _override_duration(duration) -> float:
    """A quantity string ("600 s"), or a plain number already in seconds (Python callers)."""
    if isinstance(duration, (int, float)) and not isinstance(duration, bool):
        if not math.isfinite(duration):
            raise _Invalid("--duration", "must be a finite number of seconds")
        return float(duration)
    return _quantity(duration, "--duration", "time")


def _initial(initial: _Table, on_track: bool = False) -> dict[str, float]:
    if on_track:  # the track gives the start, its course and speed
        for name in ("latitude", "longitude", "course", "speed"):
            if initial.has(name):
                raise _Invalid(
                    initial.child(name),
                    "not allowed with motion.track or motion.waypoint (the track "
                    "gives the start position, course and speed)",
                )
        initial = _Table(
            {**initial.data, "latitude": "0 deg", "longitude": "0 deg"}, initial.key, _INITIAL_KEYS
        )
    latitude = initial.quantity("latitude", "angle", required=True)
    if abs(math.degrees(latitude)) > 90.0 + 1e-9:
        raise _Invalid(initial.child("latitude"), "out of range (|latitude| <= 90 deg)")
    if abs(math.degrees(latitude)) > POLE_LIMIT_DEG:
        raise _Invalid(
            initial.child("latitude"),
            f"too close to the pole for the NED mechanization (|latitude| <= {POLE_LIMIT_DEG:g} "
            "deg)",
        )
    longitude = initial.quantity("longitude", "angle", required=True)
    if not -180.0 - 1e-9 <= math.degrees(longitude) <= 360.0 + 1e-9:
        raise _Invalid(initial.child("longitude"), "out of range (-180 deg to 360 deg)")
    height = initial.quantity("height", "length", "0 m")
    if abs(height) > MAX_HEIGHT:
        raise _Invalid(initial.child("height"), "out of range (|height| <= 10 km)")
    return {
        "latitude": latitude,
        "longitude": longitude,
        "height": height,
        "course": initial.quantity("course", "angle", "0 rad"),
        "speed": _at_most(
            _at_least(initial.quantity("speed", "speed", "0 m/s"), 0.0, initial.child("speed")),
            MAX_SPEED,
            initial.child("speed"),
            "m/s",
            "beyond any vessel",
        ),
    }


def _segments(motion: _Table, dt: float, speed: float, course: float = 0.0):
    """The segments, and the duration key of the table each came from (a zig-zag makes several)."""
    tables = motion.tables("segment", _SEGMENT_KEYS)
    if len(tables) > MAX_SEGMENTS:
        raise _Invalid(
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


def _segment(table: _Table, dt: float, speed: float, course: float) -> list[Segment]:
    kind = table.string("kind", choices=SEGMENT_KINDS, required=True)
    for name in _SEGMENT_KEYS[2:]:
        if table.has(name) and name not in _SEGMENT_EXTRAS[kind]:
            raise _Invalid(table.child(name), f"not allowed in a {kind!r} segment")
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
        raise _Invalid(
            table.child(change), f"give two of duration, {change} and its rate, not all three"
        )
    duration = (
        None
        if derived
        else _positive(table.quantity("duration", "time", required=True), table.child("duration"))
    )
    if duration is not None and _multiple(duration, dt) is None:
        raise _Invalid(table.child("duration"), f"must be a whole multiple of run.dt ({dt:g} s)")
    if kind == "speed":
        return [_speed_change(table, dt, speed, duration)]
    acceleration = table.quantity("acceleration", "accel", "0 m/s^2", required=kind == "accelerate")
    _at_most(
        acceleration, MAX_ACCELERATION, table.child("acceleration"), "m/s^2", "beyond any vessel"
    )
    turn_rate = 0.0
    if kind == "turn":
        duration, turn_rate = _turn(table, duration, dt, course)
    _at_most(
        turn_rate,
        MAX_RATE,
        table.child("turn" if table.has("turn") else "turn_rate"),
        "rad/s",
        "a turn rate beyond any vessel",
    )
    return [Segment(kind, duration, acceleration, turn_rate)]


def _speed_change(table: _Table, dt: float, speed: float, duration: float | None) -> Segment:
    """Change speed to a value: at a given acceleration (the duration is rounded to whole updates
    and the acceleration adjusted so the speed is exact) or over a given duration."""
    target = _at_least(table.quantity("speed", "speed", required=True), 0.0, table.child("speed"))
    _at_most(target, MAX_SPEED, table.child("speed"), "m/s", "beyond any vessel")
    change = target - speed
    if duration is None:
        rate = _positive(abs(table.quantity("acceleration", "accel")), table.child("acceleration"))
        _at_most(rate, MAX_ACCELERATION, table.child("acceleration"), "m/s^2", "beyond any vessel")
        if change == 0.0:
            raise _Invalid(
                table.child("speed"),
                f"the ship is already at {target:g} m/s: give a duration to hold it",
            )
        duration = _whole_updates(abs(change) / rate, dt)
    return Segment("speed", duration, change / duration, 0.0)


def _turn(table: _Table, duration: float | None, dt: float, course: float) -> tuple[float, float]:
    """(duration, turn rate) of a turn: two of duration, turn (or to_course) and turn_rate."""
    if table.has("to_course"):
        if table.has("turn"):
            raise _Invalid(table.child("to_course"), "give turn or to_course, not both")
        turn = _course_change(
            course,
            table.quantity("to_course", "angle"),
            table.string("direction", "shortest", TURN_DIRECTIONS),
        )
        if duration is not None and table.has("turn_rate"):
            raise _Invalid(
                table.child("turn_rate"),
                "give two of duration, to_course and turn_rate, not all three",
            )
    elif table.has("direction"):
        raise _Invalid(table.child("direction"), "only with to_course")
    elif duration is not None:
        return duration, _turn_rate(table, duration)
    else:
        turn = table.quantity("turn", "angle")
    if duration is None:
        rate = _positive(abs(table.quantity("turn_rate", "rate")), table.child("turn_rate"))
        _at_most(rate, MAX_RATE, table.child("turn_rate"), "rad/s", "a turn rate beyond any vessel")
        if turn == 0.0:
            raise _Invalid(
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


def _zigzag(table: _Table, dt: float) -> list[Segment]:
    """The heading pattern of a zig-zag manoeuvre (IMO Resolution MSC.137(76), Standards for ship
    manoeuvrability, 2002, and MSC/Circ.1053: the heading is swung to +-angle about the base course
    and reversed there): a turn to the first side by angle, then legs - 1 turns of 2 angle
    alternating, then a turn back to the base course, all at turn_rate (rounded so that every leg is
    whole updates and the angle exact). Kinematic: no rudder or hull dynamics, so no overshoot."""
    angle = _positive(table.quantity("angle", "angle", required=True), table.child("angle"))
    if angle >= math.pi / 2:
        raise _Invalid(table.child("angle"), "must be < 90 deg")
    rate = _positive(
        abs(table.quantity("turn_rate", "rate", required=True)), table.child("turn_rate")
    )
    _at_most(rate, MAX_RATE, table.child("turn_rate"), "rad/s", "a turn rate beyond any vessel")
    legs = table.integer("legs", 4)
    if not 1 <= legs <= MAX_PIECES // 4:
        raise _Invalid(table.child("legs"), f"must be between 1 and {MAX_PIECES // 4}")
    sign = 1.0 if table.string("first", "starboard", SIDES) == "starboard" else -1.0
    half = _whole_updates(angle / rate, dt)
    rate = sign * angle / half
    out = [Segment("zigzag", half, 0.0, rate)]
    for leg in range(1, legs):
        out.append(Segment("zigzag", 2.0 * half, 0.0, -rate if leg % 2 else rate))
    out.append(Segment("zigzag", half, 0.0, rate if legs % 2 == 0 else -rate))
    return out


def _transition(motion: _Table, fields: dict, keys: list[str]) -> float:
    """Smooth joins of the segments (engine/physics/mean_motion.py); 0 keeps the steps."""
    T = _at_least(motion.quantity("transition", "time", "0 s"), 0.0, motion.child("transition"))
    if T == 0.0:
        return 0.0
    dt = fields["dt"]
    if _multiple(T, dt) is None:
        raise _Invalid(motion.child("transition"), f"must be a whole multiple of run.dt ({dt:g} s)")
    T = _multiple(T, dt) * dt
    segments, duration = fields["segments"], fields["duration"]
    keys = keys + [motion.child("transition")]  # the straight continuation after the last segment
    profile = mean_motion.step_profile(segments, duration)
    if len(profile) * 2 > MAX_PIECES:
        raise _Invalid(
            motion.child("segment"), f"more than {MAX_PIECES} pieces with the transitions"
        )
    # each change needs T/2 on either side of its boundary (T after t = 0) inside its two segments
    prev, reach = (0.0, 0.0), 0.0
    for i, (t0, length, a, r) in enumerate(profile):
        if (a, r) == prev:
            continue
        start = 0.0 if t0 == 0.0 else t0 - 0.5 * T
        if start < reach - 1e-9 * T:
            raise _Invalid(
                keys[i - 1],
                f"too short for the transitions at its ends (motion.transition = {T:g} s)",
            )
        if start + T > t0 + length + 1e-9 * T and t0 + length < duration:
            raise _Invalid(keys[i], f"too short for its transition (motion.transition = {T:g} s)")
        reach, prev = start + T, (a, r)
    pieces = mean_motion.smooth_pieces(segments, fields["speed"], T, duration)
    ends = np.append(pieces["t0"][1:], duration)
    for t0, t1, speed in zip(pieces["t0"], ends, pieces["speed"]):
        v = mean_motion.evaluate(speed, np.linspace(0.0, max(t1 - t0, 0.0), 65))
        i = max(j for j, p in enumerate(profile) if p[0] <= t0 + 1e-9)
        if v.min() < -1e-9 * max(1.0, abs(v).max()):
            raise _Invalid(
                keys[i],
                f"the speed would go negative in the transition from {t0:g} s "
                f"({v.min():.3g} m/s); lengthen the segment or shorten motion.transition",
            )
        if v.max() > MAX_SPEED:
            raise _Invalid(
                keys[i],
                f"the speed would reach {v.max():.6g} m/s in the transition from {t0:g} s, "
                f"beyond any vessel (<= {MAX_SPEED:g} m/s)",
            )
    return T


def _track(motion: _Table, path: str, fields: dict, fleet: _Table) -> Track | None:
    """The track of motion.track (a CSV file) or of [[motion.waypoint]]; sets the start fields from
    it."""
    waypoints = motion.tables("waypoint", _WAYPOINT_KEYS)
    file = motion.string("track", None)
    if file is None and not waypoints:
        return None
    if file is not None and waypoints:
        raise _Invalid(motion.child("waypoint"), "give motion.track or motion.waypoint, not both")
    for name, why in (
        ("segment", "the track is the motion"),
        ("transition", "a track is smooth already"),
    ):
        if motion.has(name):
            raise _Invalid(motion.child(name), f"not allowed with a track ({why})")
    if fields["velocity_model"] != VelocityModel.COURSE.label:
        raise _Invalid(
            motion.child("velocity_model"), 'a track moves along the course over ground: "course"'
        )
    for name in ("course_sigma", "position_sigma"):
        if fields[name] != 0.0:
            raise _Invalid(
                fleet.child(name),
                "not allowed with a track (the track fixes the start and the course)",
            )
    dt = fields["dt"]
    if file is not None:
        source = Path(path).parent / file
        try:
            with open(source, "rb") as f:
                data = f.read(tracks.MAX_TRACK_BYTES + 1)
            if len(data) > tracks.MAX_TRACK_BYTES:
                raise ScenarioError(
                    str(source), "", f"larger than {tracks.MAX_TRACK_BYTES >> 20} MiB"
                )
            points = tracks.read_track_csv(data.decode("utf-8"), MAX_SPEED)
        except OSError as err:
            raise _Invalid(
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
            raise _Invalid(source, "at least 2 waypoints")
        lat, lon, speed = [], [], []
        for i, w in enumerate(waypoints):
            lat.append(w.quantity("latitude", "angle", required=True))
            lon.append(w.quantity("longitude", "angle", required=True))
            if abs(math.degrees(lat[-1])) > POLE_LIMIT_DEG:
                raise _Invalid(w.child("latitude"), f"beyond +-{POLE_LIMIT_DEG:g} deg")
            if i == 0:
                if w.has("speed"):
                    raise _Invalid(
                        w.child("speed"),
                        "not allowed on the first waypoint (speed[i] is the speed of "
                        "the leg arriving at waypoint i)",
                    )
                speed.append(0.0)
                continue
            v = _positive(w.quantity("speed", "speed", required=True), w.child("speed"))
            speed.append(_at_most(v, MAX_SPEED, w.child("speed"), "m/s", "beyond any vessel"))
            if tracks.rhumb_distance(lat[-2], lon[-2], lat[-1], lon[-1]) == 0.0:
                raise _Invalid(w.child("latitude"), "the same point as the previous waypoint")
        rate = _positive(
            motion.quantity("waypoint_turn_rate", "rate", "1 deg/s"),
            motion.child("waypoint_turn_rate"),
        )
        _at_most(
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
            raise _Invalid(f"{source}[{err.where}]", err.message) from None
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
        raise _Invalid(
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


def _lever_arm(imu: _Table, fields: dict) -> tuple[float, float, float]:
    lever = imu.triad("lever_arm", "length")
    key = imu.child("lever_arm")
    if math.sqrt(sum(v * v for v in lever)) > MAX_LEVER_ARM:
        raise _Invalid(key, f"longer than {MAX_LEVER_ARM:g} m, beyond any hull")
    if (
        any(lever)
        and fields["track"] is None
        and fields["transition"] == 0.0
        and any(s.turn_rate != 0.0 and s.kind != "moored" for s in fields["segments"])
    ):
        raise _Invalid(
            key,
            "a lever arm on a turn needs a continuous turn rate (the lever-arm velocity jumps with "
            "it): set motion.transition",
        )
    return lever


def _turn_rate(table: _Table, duration: float) -> float:
    if table.has("turn_rate") and table.has("turn"):
        raise _Invalid(table.child("turn"), "give turn_rate or turn, not both")
    if table.has("turn"):
        return table.quantity("turn", "angle") / duration
    if not table.has("turn_rate"):
        raise _Invalid(
            table.child("turn_rate"), "missing required key (or give turn, the total course change)"
        )
    return table.quantity("turn_rate", "rate")


def _speed_after(segment: Segment, speed: float, table: _Table) -> float:
    """Speed at the end of ``segment``; speed is linear within a segment, so checking the end
    suffices."""
    tolerance = 1e-9 * max(1.0, speed)
    if segment.kind == "moored":
        if speed > tolerance:
            raise _Invalid(
                table.child("kind"),
                f"a moored segment needs speed 0 at its start (it is {speed:g} m/s)",
            )
        return 0.0
    end = speed + segment.acceleration * segment.duration
    if end < -tolerance:
        raise _Invalid(
            table.child("acceleration"),
            f"speed would go negative in this segment ({end:g} m/s at its end)",
        )
    if end > MAX_SPEED:
        raise _Invalid(
            table.child("acceleration" if segment.acceleration else "kind"),
            f"the speed would reach {end:.6g} m/s in this segment, beyond any vessel "
            f"(<= {MAX_SPEED:g} m/s)",
        )
    centripetal = max(speed, end) * abs(segment.turn_rate)
    if centripetal > MAX_ACCELERATION:
        raise _Invalid(
            table.child("turn" if table.has("turn") else "turn_rate"),
            f"{centripetal:.6g} m/s^2 of centripetal acceleration at {max(speed, end):g} m/s, "
            "beyond any "
            f"vessel (<= {MAX_ACCELERATION:g} m/s^2)",
        )
    return max(end, 0.0)


def _oscillation(osc: _Table, dt: float, height: float) -> dict[str, Any]:
    fields = {
        f"{axis}_mean": osc.quantity(f"{axis}_mean", "angle", "0 rad")
        for axis in ("roll", "pitch", "yaw")
    }
    for channel in ("roll", "pitch", "yaw"):
        fields[channel] = _terms(osc, channel, "angle", dt)
        rate = sum(term.amplitude * term.omega for term in fields[channel])
        if rate > MAX_RATE:
            raise _Invalid(
                osc.child(channel),
                f"peak angular rate {rate:.6g} rad/s (sum of amplitude x 2 pi / period) "
                f"is beyond any vessel (<= {MAX_RATE:g} rad/s)",
            )
    for channel in ("surge", "sway", "heave"):
        fields[channel] = _terms(osc, channel, "length", dt)
        speed = sum(term.amplitude * term.omega for term in fields[channel])
        accel = sum(term.amplitude * term.omega**2 for term in fields[channel])
        if speed > MAX_SPEED:
            raise _Invalid(
                osc.child(channel),
                f"peak velocity {speed:.6g} m/s is beyond any vessel (<= {MAX_SPEED:g} m/s)",
            )
        if accel > MAX_ACCELERATION:
            raise _Invalid(
                osc.child(channel),
                f"peak acceleration {accel:.6g} m/s^2 (sum of amplitude x (2 pi / "
                f"period)^2) is beyond any vessel (<= {MAX_ACCELERATION:g} m/s^2)",
            )
    heave = sum(term.amplitude for term in fields["heave"])
    if abs(height) + heave > MAX_HEIGHT:
        raise _Invalid(
            osc.child("heave"),
            f"initial.height plus the heave amplitudes reaches {abs(height) + heave:g} m,"
            f" beyond the validated |height| <= {MAX_HEIGHT:g} m",
        )
    peak_pitch = abs(fields["pitch_mean"]) + sum(term.amplitude for term in fields["pitch"])
    if peak_pitch >= math.pi / 2:
        raise _Invalid(
            osc.child("pitch"),
            "pitch_mean plus the amplitudes reaches 90 deg (Euler-angle singularity)",
        )
    return fields


def _terms(osc: _Table, channel: str, dimension: str, dt: float) -> tuple[Sinusoid, ...]:
    tables = osc.tables(channel, _TERM_KEYS)
    if len(tables) > MAX_TERMS:
        raise _Invalid(osc.child(channel), f"at most {MAX_TERMS} terms, got {len(tables)}")
    return tuple(_term(table, dimension, dt) for table in tables)


def _term(table: _Table, dimension: str, dt: float) -> Sinusoid:
    amplitude = _at_least(
        table.quantity("amplitude", dimension, required=True), 0.0, table.child("amplitude")
    )
    if table.has("period") and table.has("frequency"):
        raise _Invalid(table.child("frequency"), "give period or frequency, not both")
    if table.has("frequency"):
        key = table.child("frequency")
        omega = _positive(table.quantity("frequency", "frequency"), key)
    elif table.has("period"):
        key = table.child("period")
        omega = 2.0 * math.pi / _positive(table.quantity("period", "time"), key)
    else:
        raise _Invalid(table.child("period"), "missing required key (or give frequency)")
    period = 2.0 * math.pi / omega
    if period < MIN_UPDATES_PER_PERIOD * dt * (1.0 - MULTIPLE_RTOL):
        raise _Invalid(
            key,
            f"a period of {period:.6g} s is shorter than {MIN_UPDATES_PER_PERIOD} updates of "
            "run.dt "
            f"({dt:g} s): the update cannot represent this motion (at 2 dt it aliases to none); "
            "lengthen the period or shorten run.dt",
        )
    return Sinusoid(amplitude, omega, table.quantity("phase", "angle", "0 rad"))


def _sea(table: _Table, fields: dict):
    """The [sea] table: spectrum and sea state, heading, spreading, realisation and the ship's
    response."""
    from .physics import sea as sea_physics

    spectrum = table.string("spectrum", "jonswap", sea_physics.SPECTRA)
    code = table.integer("sea_state", None)
    hs = table.quantity("significant_wave_height", "length", None)
    tp = table.quantity("peak_period", "time", None)
    gamma = table.number("gamma", sea_physics.DEFAULT_GAMMA)
    heading = table.quantity("relative_heading", "angle", "180 deg")
    spreading = table.string("spreading", "none", sea_physics.SPREADINGS)
    exponent = table.number("spreading_exponent", 1.0)
    count = table.integer("components", sea_physics.DEFAULT_COMPONENTS)
    phases = table.string("phases", "per-ship", SEA_PHASES)
    dt = fields["dt"]
    knot = table.quantity("knot_interval", "time", None)
    ship_name = table.string("ship", "frigate", sea_physics.SHIPS)
    hull = {
        name: table.quantity(key, "length", None)
        for name, key in (
            ("length", "length"),
            ("beam", "beam"),
            ("draft", "draft"),
            ("gm", "metacentric_height"),
        )
    }
    roll_period = table.quantity("roll_period", "time", None)
    roll_damping = table.number("roll_damping", None)

    if code is not None:
        if table.has("significant_wave_height"):
            raise _Invalid(
                table.child("significant_wave_height"),
                "give sea_state or significant_wave_height, not both",
            )
        if not 0 <= code <= 8:
            raise _Invalid(
                table.child("sea_state"), f"WMO sea-state code 0 to 8 expected, got {code}"
            )
        hs, tp_code = sea_physics.sea_state(code)
        tp = tp_code if tp is None else tp
    elif hs is None:
        raise _Invalid(
            table.child("significant_wave_height"), "missing required key (or give sea_state)"
        )
    elif tp is None:
        raise _Invalid(
            table.child("peak_period"), "missing required key (with significant_wave_height)"
        )
    if hs < 0.0:
        raise _Invalid(table.child("significant_wave_height"), "must be >= 0")
    if hs > 20.0:
        raise _Invalid(
            table.child("significant_wave_height"), f"{hs:g} m is beyond any measured sea (<= 20 m)"
        )
    _positive(tp, table.child("peak_period"))
    if sea_physics.steepness(hs, tp) > sea_physics.steepness_limit(tp):
        raise _Invalid(
            table.child("sea_state" if code is not None else "significant_wave_height"),
            f"Hs {hs:g} m at Tp {tp:g} s is a steepness 2 pi Hs / (g Tp^2) of "
            f"{sea_physics.steepness(hs, tp):.3g}, beyond the limit "
            f"{sea_physics.steepness_limit(tp):.3g} "
            "of DNV-RP-C205 (the sea would break): lengthen peak_period",
        )
    if table.has("gamma"):
        if spectrum != "jonswap":
            raise _Invalid(
                table.child("gamma"),
                'the peak enhancement factor applies to spectrum = "jonswap" only',
            )
        if not 1.0 <= gamma <= 10.0:
            raise _Invalid(
                table.child("gamma"),
                f"must be between 1 and 10 (1 is Pierson-Moskowitz), got {gamma:g}",
            )
    if table.has("spreading_exponent"):
        if spreading != "cos-2s":
            raise _Invalid(
                table.child("spreading_exponent"), 'applies to spreading = "cos-2s" only'
            )
        if not 0.0 < exponent <= 100.0:
            raise _Invalid(
                table.child("spreading_exponent"), f"must be > 0 and <= 100, got {exponent:g}"
            )
    if not 1 <= count <= MAX_SEA_COMPONENTS:
        raise _Invalid(
            table.child("components"), f"must be between 1 and {MAX_SEA_COMPONENTS}, got {count}"
        )
    if knot is not None:
        _positive(knot, table.child("knot_interval"))
        if _multiple(knot, dt) is None:
            raise _Invalid(
                table.child("knot_interval"), f"must be a whole multiple of run.dt ({dt:g} s)"
            )
        if knot > 1.0:
            raise _Invalid(table.child("knot_interval"), "must be <= 1 s")
        knot = _multiple(knot, dt) * dt
    for name, key in (
        ("length", "length"),
        ("beam", "beam"),
        ("draft", "draft"),
        ("gm", "metacentric_height"),
    ):
        if hull[name] is not None:
            _positive(hull[name], table.child(key))
    if roll_period is not None:
        _positive(roll_period, table.child("roll_period"))
    if roll_damping is not None and not 0.0 < roll_damping <= 1.0:
        raise _Invalid(
            table.child("roll_damping"), f"damping ratio must be > 0 and <= 1, got {roll_damping:g}"
        )
    ship = sea_physics.ship_preset(
        ship_name, roll_period=roll_period, roll_damping=roll_damping, **hull
    )
    if not ship.roll_period > 0.0:
        raise _Invalid(
            table.child("metacentric_height" if table.has("metacentric_height") else "beam"),
            f"the IMO roll-period formula gives {ship.roll_period:.3g} s for these dimensions: "
            "give "
            "roll_period",
        )
    spec = sea_physics.SeaSpec(
        spectrum=spectrum,
        hs=hs,
        tp=tp,
        gamma=gamma,
        relative_heading=heading,
        spreading=spreading,
        spreading_s=exponent,
        components=count,
        speed=fields["speed"],
        ship=ship,
        phases=phases,
        knot_interval=knot or dt,
    )
    comp = sea_physics.components(spec)
    if (
        knot is None
    ):  # the largest multiple of dt within MAX_KNOT_INTERVAL and 1/8 of the shortest period
        limit = min(MAX_KNOT_INTERVAL, _shortest_period(comp) / 8.0)
        spec = dataclasses.replace(
            spec, knot_interval=max(1, math.floor(limit / dt * (1.0 + MULTIPLE_RTOL))) * dt
        )
    _check_sea_motion(table, spec, comp, fields, code is not None)
    return spec


def _shortest_period(comp) -> float:
    """Shortest encounter period of the components that move the ship (inf for none)."""
    moving = (comp.amplitude > 0.0).any(axis=0) & (comp.encounter > 0.0)
    return 2.0 * math.pi / comp.encounter[moving].max() if moving.any() else math.inf


def _check_sea_motion(table: _Table, spec, comp, fields: dict, from_code: bool) -> None:
    """The sea's motion, added to [oscillation]'s, within the limits the explicit sinusoids obey
    (bounded by the sums of the component amplitudes)."""
    from .physics import sea as sea_physics

    key = table.child("sea_state" if from_code else "significant_wave_height")
    amp, om = comp.amplitude, comp.encounter
    shortest = _shortest_period(comp)
    if math.isfinite(shortest):
        if shortest < MIN_UPDATES_PER_PERIOD * fields["dt"]:
            raise _Invalid(
                key,
                f"the sea's shortest encounter period {shortest:.4g} s is shorter than "
                f"{MIN_UPDATES_PER_PERIOD} updates of run.dt: shorten run.dt",
            )
        if shortest < 8.0 * spec.knot_interval:
            raise _Invalid(
                table.child("knot_interval"),
                f"{spec.knot_interval:g} s is longer than 1/8 of the sea's "
                f"shortest encounter period ({shortest:.4g} s)",
            )
    for i, channel in enumerate(sea_physics.CHANNELS):
        explicit = fields[channel]
        if i < 3:
            rate = (amp[i] * om).sum() + sum(t.amplitude * t.omega for t in explicit)
            if rate > MAX_RATE:
                raise _Invalid(
                    key,
                    f"peak {channel} rate {rate:.6g} rad/s (sum over the sea's components and "
                    f"[oscillation]) is beyond any vessel (<= {MAX_RATE:g} rad/s)",
                )
        else:
            accel = (amp[i] * om**2).sum() + sum(t.amplitude * t.omega**2 for t in explicit)
            if accel > MAX_ACCELERATION:
                raise _Invalid(
                    key,
                    f"peak {channel} acceleration {accel:.6g} m/s^2 is beyond any vessel "
                    f"(<= {MAX_ACCELERATION:g} m/s^2)",
                )
    pitch = abs(fields["pitch_mean"]) + amp[1].sum() + sum(t.amplitude for t in fields["pitch"])
    if pitch >= math.pi / 2:
        raise _Invalid(
            key,
            "pitch_mean plus the pitch amplitudes of the sea and [oscillation] reach 90 deg "
            "(Euler-angle singularity)",
        )
    heave = abs(fields["height"]) + amp[5].sum() + sum(t.amplitude for t in fields["heave"])
    if heave > MAX_HEIGHT:
        raise _Invalid(
            key,
            f"initial.height plus the heave amplitudes reaches {heave:g} m, beyond the validated "
            f"|height| <= {MAX_HEIGHT:g} m",
        )


def _with_preset(table: _Table, kind: str, grade: str | None) -> _Table:
    """The sensor table with the preset's value of every term the table does not write (under any
    spelling)."""
    if not grade:
        return table
    data = dict(table.data)
    for term, value in PRESETS[grade][kind].items():
        if not any(n in data for n in (term, *_SENSOR_TERMS[term])):
            data[term] = value
    return _Table(data, table.key, _SENSOR_KEYS[kind])


def _sensor(table: _Table, kind: str, imu_grade: str | None, h: float) -> SensorSpec:
    dims = _SENSOR_DIMENSIONS[kind]
    alias = _SENSOR_TERMS.__getitem__
    grade = table.string("grade", imu_grade, GRADES, default_text="[imu] grade")
    table = _with_preset(table, kind, grade)
    read = {
        "bias": table.triad("bias", dims["bias"], aliases=alias("bias")),
        "bias_sigma": table.triad("bias_sigma", dims["bias"], minimum=0.0),
        "scale_factor": table.triad("scale_factor", "ratio"),
        "scale_factor_sigma": table.triad("scale_factor_sigma", "ratio", minimum=0.0),
        "noise_density": table.triad("noise", dims["noise"], 0.0, alias("noise")),
        "bias_instability": table.triad(
            "bias_instability", dims["bias"], 0.0, alias("bias_instability")
        ),
        "bias_correlation_time": table.triad("bias_correlation_time", "time"),
        "bias_instability_start": table.string("bias_instability_start", "stationary", BIAS_STARTS),
        "random_walk": table.triad("random_walk", dims["random_walk"], 0.0, alias("random_walk")),
        "scale_factor_asymmetry": table.triad("scale_factor_asymmetry", "ratio"),
        "scale_factor_asymmetry_sigma": table.triad(
            "scale_factor_asymmetry_sigma", "ratio", minimum=0.0
        ),
    }
    misalignment_name, misalignment = table.matrix(
        "misalignment", "small_angle", aliases=alias("misalignment"), short="none"
    )
    if misalignment_name == "AxesMisalignment":  # MATLAB: the full matrix (I + M) in %
        misalignment = tuple(
            tuple(v - (1.0 if i == j else 0.0) for j, v in enumerate(row))
            for i, row in enumerate(misalignment)
        )
    _near_identity(table, misalignment_name, misalignment)
    read["misalignment"] = misalignment
    read["misalignment_sigma"] = _check_sigma_matrix(
        table,
        "misalignment_sigma",
        table.matrix("misalignment_sigma", "small_angle", 0.0, short="off-diagonal")[1],
    )
    read["resolution"] = table.triad(
        "resolution",
        dims["resolution"][0],
        0.0,
        alias("resolution"),
        per_second=(dims["resolution"][1], h),
    )
    if kind == "gyro":
        read["g_sensitivity"] = table.matrix(
            "g_sensitivity", "g_sensitivity", aliases=alias("g_sensitivity")
        )[1]
        read["g_sensitivity_sigma"] = table.matrix("g_sensitivity_sigma", "g_sensitivity", 0.0)[1]
    tau, tau_key = read["bias_correlation_time"], table.child("bias_correlation_time")
    for axis in range(3):
        if table.has("bias_correlation_time") and tau[axis] <= 0.0:
            listed = isinstance(table.raw("bias_correlation_time"), list)
            raise _Invalid(f"{tau_key}[{axis}]" if listed else tau_key, "must be > 0")
        if read["bias_instability"][axis] > 0.0 and tau[axis] <= 0.0:
            raise _Invalid(
                tau_key, "missing required key (bias_instability is set: give its correlation time)"
            )
    _within_sensor_limits(table, read, dims)
    return SensorSpec(**read, grade=grade or "")


def _within_sensor_limits(table: _Table, read: dict, dims: dict) -> None:
    """Bias, scale factor and white noise beyond any sensor the error model describes are
    refused."""
    unit = {
        "rate": "rad/s",
        "accel": "m/s^2",
        "ratio": "",
        "arw": "rad/sqrt(s)",
        "vrw": "m/s/sqrt(s)",
    }
    for names, dimension in (
        (("bias", "bias_sigma"), dims["bias"]),
        (("scale_factor", "scale_factor_sigma"), "ratio"),
        (("noise",), dims["noise"]),
    ):
        fields = {"noise": "noise_density"}
        total = [sum(abs(read[fields.get(n, n)][axis]) for n in names) for axis in range(3)]
        limit = SENSOR_LIMITS[dimension]
        if max(total) > limit:
            shown = " + ".join(names)
            raise _Invalid(
                table.child(names[0]),
                f"{shown} of {max(total):.6g} {unit[dimension]} is beyond any "
                f"sensor the error model describes (<= {limit:g} {unit[dimension]})",
            )


def _near_identity(table: _Table, name: str, matrix) -> None:
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if abs(v) > MAX_MISALIGNMENT:
                what = (
                    "the full matrix (I + misalignment) in %, 100 % on the diagonal, so |entry - "
                    "identity|"
                    if name == "AxesMisalignment"
                    else "a small-angle matrix, so |entry|"
                )
                raise _Invalid(
                    f"{table.child(name)}[{i}][{j}]",
                    f"not near the identity: {name} is {what} must be <= {MAX_MISALIGNMENT:g} "
                    f"({MAX_MISALIGNMENT * 100:g} %, {math.degrees(MAX_MISALIGNMENT):.2g} deg), "
                    f"got {v:.3g}",
                )


def _check_sigma_matrix(table: _Table, name: str, matrix):
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if v > MAX_MISALIGNMENT:
                raise _Invalid(
                    f"{table.child(name)}[{i}][{j}]"
                    if isinstance(table.raw(name), list)
                    else table.child(name),
                    f"must be <= {MAX_MISALIGNMENT:g} (small angles)",
                )
    return matrix


# --- initial errors, aiding, filter
# --------------------------------------------------------------------


def _aided(root: _Table, fields: dict, duration_key: str = "run.duration") -> dict[str, Any]:
    """[initial_error], [[aiding]] and [filter]: present together or the filter absent (free
    inertial)."""
    out: dict[str, Any] = {}
    warnings: list[tuple[str, str]] = []
    err = root.table("initial_error", _INITIAL_ERROR_KEYS)
    if root.has("initial_error"):
        out["initial_error"] = InitialError(
            err.triad("attitude", "small_angle", 0.0),
            err.triad("velocity", "speed", 0.0),
            err.triad("position", "length", 0.0),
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
    aiding = tuple(
        _aiding_source(t, fields, duration_key) for t in root.tables("aiding", _AIDING_KEYS)
    )
    filt = root.table("filter", _FILTER_KEYS)
    align = (
        _alignment(root.table("alignment", _ALIGNMENT_KEYS), fields)
        if root.has("alignment")
        else None
    )
    if align is None:
        _alignment(root.table("alignment", _ALIGNMENT_KEYS), fields, schema_only=True)
    if root.has("damping") and root.has("filter"):
        raise _Invalid(
            "damping",
            "give [damping] or [filter], not both: classical damping is the alternative to "
            "the Kalman filter",
        )
    damping = root.table("damping", _DAMPING_KEYS)
    if root.has("damping"):
        out["damping"] = _damping(damping, fields, aiding, warnings, duration_key)
        out["aiding"] = aiding
    else:
        _damping(
            damping, fields, (), [], duration_key, schema_only=True
        )  # the schema reads every key
    if aiding and not root.has("filter") and not root.has("damping"):
        raise _Invalid(
            "filter", "missing table: [[aiding]] needs a [filter] (or a [damping]) to use its fixes"
        )
    if align is not None and not root.has("filter"):
        raise _Invalid("filter", "missing table: [alignment] runs the [filter] at the mooring")
    if align is not None and root.has("initial_error"):
        raise _Invalid(
            "initial_error",
            "give [initial_error] or [alignment]: the alignment's result is the initial error",
        )
    out["alignment"] = align
    if root.has("filter"):
        if not aiding and align is None:
            raise _Invalid(
                "aiding", "missing: a [filter] needs an [[aiding]] source or an [alignment]"
            )
        if fields["vertical_channel"] == VerticalChannel.HOLD.label:
            raise _Invalid(
                "run.vertical_channel",
                "'hold' is not modelled by the filter: use 'truth' or 'free'",
            )
        out["filter"] = _filter(
            filt, fields, aiding, out.get("initial_error"), warnings, align is not None
        )
        out["aiding"] = aiding
    else:
        _filter(filt, fields, (), None, [])  # the schema reads every key
    out["warnings"] = tuple(warnings)
    return out


def _damping(
    table: _Table,
    fields: dict,
    aiding: tuple[Aiding, ...],
    warnings: list,
    duration_key: str,
    schema_only: bool = False,
) -> DampingSpec | None:
    """[damping]: the loops, their gains, and the reference sources they need among the [[aiding]]
    tables."""
    horizontal = table.string("horizontal", "on", ("on", "off")) == "on"
    zeta = table.number("damping_ratio", 0.5)
    ratio = table.number("frequency_ratio", 1.0)
    vertical = table.string("vertical", "off", ("on", "off")) == "on"
    tau = _positive(
        table.quantity("vertical_time_constant", "time", "100 s"),
        table.child("vertical_time_constant"),
    )
    order = table.integer("vertical_order", 3)
    off = []
    for o in table.tables("horizontal_off", _WINDOW_KEYS):
        o_start = _at_least(o.quantity("start", "time", required=True), 0.0, o.child("start"))
        off.append(
            Outage(
                o_start,
                o_start
                + _positive(o.quantity("duration", "time", required=True), o.child("duration")),
            )
        )
    if schema_only:
        return None
    if not zeta > 0.0:
        raise _Invalid(
            table.child("damping_ratio"),
            f"{zeta:g}: must be > 0 (0 is the undamped Schuler loop: set horizontal = 'off')",
        )
    _positive(ratio, table.child("frequency_ratio"))
    if order not in DAMPING_ORDERS:
        raise _Invalid(
            table.child("vertical_order"), f"{order} is not one of 2, 3 (the loop's order)"
        )
    for i, a in enumerate(aiding):
        if a.kind == "gnss":
            raise _Invalid(
                f"aiding[{i}].kind",
                "'gnss' is not a [damping] reference (its loops take a log or dvl "
                "velocity and a depth): use a [filter]",
            )
    for kinds, label in ((("log", "dvl"), "log or dvl"), (("depth",), "depth")):
        same = [i for i, a in enumerate(aiding) if a.kind in kinds]
        if len(same) > 1:
            raise _Invalid(
                f"aiding[{same[1]}].kind",
                f"one {label} source at most (the first is aiding[{same[0]}])",
            )
    body = next((i for i, a in enumerate(aiding) if a.kind in ("log", "dvl")), None)
    depth = next((i for i, a in enumerate(aiding) if a.kind == "depth"), None)
    if not (horizontal or vertical):
        raise _Invalid(
            table.child("horizontal"),
            "both loops are off: remove [damping] for a free-inertial run",
        )
    if horizontal and body is None:
        raise _Invalid(
            table.child("horizontal"),
            "'on' needs an [[aiding]] of kind 'log' or 'dvl' (the reference velocity)",
        )
    if vertical and depth is None:
        raise _Invalid(
            table.child("vertical"),
            "'on' needs an [[aiding]] of kind 'depth' (the height reference)",
        )
    if vertical and fields["vertical_channel"] != VerticalChannel.FREE.label:
        raise _Invalid(
            "run.vertical_channel",
            "vertical damping needs 'free' (the loop damps the free channel)",
        )
    if horizontal:
        a = aiding[body]
        e = earth_model(fields["latitude"], fields["height"])
        omega_s = math.sqrt(float(e["gamma"]) / float(min(e["R_M"], e["R_N"])))
        step = 2.0 * zeta * ratio * omega_s * a.interval
        if step > MAX_DAMPING_STEP:
            raise _Invalid(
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
            raise _Invalid(
                table.child("vertical_time_constant"),
                f"{tau:g} s is too short for depth readings every {a.interval:g} s: k1 T = "
                f"{step:.3g} > "
                f"{MAX_DAMPING_STEP:g}",
            )
    elif depth is not None:
        warnings.append((f"aiding[{depth}]", "not used: damping.vertical is 'off'"))
    if off and not horizontal:
        raise _Invalid(
            table.child("horizontal_off"), "windows of a horizontal damping that is 'off'"
        )
    _check_windows(tuple(off), fields["duration"], table.child("horizontal_off"), duration_key)
    return DampingSpec(horizontal, zeta, ratio, tuple(off), vertical, tau, order)


def _check_windows(
    windows: tuple[Outage, ...], duration: float, key: str, duration_key: str
) -> None:
    for k, o in enumerate(windows):
        if o.start >= duration or o.stop > duration * (1.0 + MULTIPLE_RTOL):
            raise _Invalid(
                f"{key}[{k}]",
                f"{o.start:g} s to {o.stop:g} s is outside the run (0 to {duration:g} s, "
                f"{duration_key})",
            )


def _alignment(table: _Table, fields: dict, schema_only: bool = False) -> Alignment | None:
    dt = fields["dt"]
    duration = table.quantity(
        "duration", "time", "600 s" if schema_only else None, required=not schema_only
    )
    coarse = table.quantity("coarse", "time", "60 s")
    vel = table.triad("velocity_noise", "speed", 0.0)
    pos = table.triad("position_noise", "length", 0.0)
    out = Alignment(
        duration,
        coarse,
        vel if table.has("velocity_noise") else (0.01,) * 3,
        pos if table.has("position_noise") else (0.1,) * 3,
        _at_least(
            table.quantity("level_sigma", "angle", "0.1 deg"), 0.0, table.child("level_sigma")
        ),
        _at_least(
            table.quantity("heading_sigma", "angle", "2 deg"), 0.0, table.child("heading_sigma")
        ),
    )
    if schema_only:
        return None
    for name, value in (("coarse", coarse), ("duration", duration)):
        if _multiple(value, dt) is None:
            raise _Invalid(table.child(name), f"must be a whole multiple of run.dt ({dt:g} s)")
    if not coarse < duration:
        raise _Invalid(
            table.child("coarse"), f"must be shorter than alignment.duration ({duration:g} s)"
        )
    for name in ("velocity_noise", "position_noise"):
        if not all(v > 0.0 for v in getattr(out, name)):
            raise _Invalid(table.child(name), "must be > 0 on every axis")
    segs = fields["segments"]
    if not segs or segs[0].kind != "moored" or segs[0].duration < duration * (1.0 - MULTIPLE_RTOL):
        raise _Invalid(
            table.child("duration"),
            "the ship must be moored (a first [[motion.segment]] of kind "
            "'moored' at least this long) while it aligns",
        )
    if duration > fields["duration"]:
        raise _Invalid(table.child("duration"), f"longer than the run ({fields['duration']:g} s)")
    return out


def _rate_interval(
    table: _Table, name: str, default: str | None, dt: float, required: bool = False
):
    """A rate ("1 Hz") as its interval in seconds and in updates of run.dt (a whole multiple)."""
    omega = _positive(
        table.quantity(name, "frequency", default, required=required), table.child(name)
    )
    interval = 2.0 * math.pi / omega
    every = _multiple(interval, dt)
    if every is None:
        raise _Invalid(
            table.child(name),
            f"its interval {interval:.6g} s is not a whole multiple of run.dt ({dt:g} s)",
        )
    return every * dt, every


def _aiding_source(table: _Table, fields: dict, duration_key: str) -> Aiding:
    kind = table.string("kind", choices=AIDING_KINDS, required=True)
    if kind != "gnss":
        return _body_aiding_source(table, kind, fields, duration_key)
    for name in ("axes", "scale_factor_sigma", "misalignment_sigma", "depth_noise") + _HEADING_KEYS:
        if table.has(name):
            raise _Invalid(
                table.child(name),
                f"not a key of kind 'gnss' (for "
                f"{'depth' if name == 'depth_noise' else 'heading' if name in _HEADING_KEYS else 'log or dvl'})",
            )
    interval, every = _rate_interval(table, "rate", None, fields["dt"], required=True)
    pos = table.triad("position_noise", "length", 0.0)
    vel = table.triad("velocity_noise", "speed", 0.0)
    measure_pos, measure_vel = table.has("position_noise"), table.has("velocity_noise")
    for name, sigmas, measured in (
        ("position_noise", pos, measure_pos),
        ("velocity_noise", vel, measure_vel),
    ):
        if measured and not all(v > 0.0 for v in sigmas):
            raise _Invalid(
                table.child(name),
                "must be > 0 on every axis (a perfect fix is singular for the filter)",
            )
    if not (measure_pos or measure_vel):
        raise _Invalid(
            table.child("position_noise"), "missing: give position_noise and/or velocity_noise"
        )
    start = _at_least(table.quantity("start", "time", "0 s"), 0.0, table.child("start"))
    if table.has("stop"):
        stop = table.quantity("stop", "time")
    else:
        _record(table, "stop", "quantity", dimension="time", default=None, required=False)
        stop = fields["duration"]
    outages = tuple(_outage(o) for o in table.tables("outage", _OUTAGE_KEYS))
    lever = table.triad("lever_arm", "length")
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
    _check_aiding_window(source, fields["duration"], table.key, duration_key)
    return source


def _outage(o: _Table) -> Outage:
    """A fixed window (start, duration) or one drawn per ship (start_within and/or
    duration_within)."""
    start = o.quantity("start", "time")
    within = o.pair("start_within", "time")
    length = o.quantity("duration", "time")
    length_within = o.pair("duration_within", "time")
    if (start is None) == (within is None):
        raise _Invalid(
            o.child("start"),
            "give start or start_within (one of them)"
            if start is not None
            else "missing required key (or start_within)",
        )
    if (length is None) == (length_within is None):
        raise _Invalid(
            o.child("duration"),
            "give duration or duration_within (one of them)"
            if length is not None
            else "missing required key (or duration_within)",
        )
    if start is not None:
        _at_least(start, 0.0, o.child("start"))
    else:
        _at_least(within[0], 0.0, o.child("start_within"))
    if length is not None:
        _positive(length, o.child("duration"))
    elif not length_within[0] > 0.0:
        raise _Invalid(o.child("duration_within"), "must be > 0")
    if within is None and length_within is None:
        return Outage(start, start + length)
    lo, hi = within if within is not None else (start, start)
    longest = length_within[1] if length_within is not None else length
    return Outage(lo, hi + longest, within, length or 0.0, length_within)


def _position_bias(table: _Table, measure_pos: bool) -> dict:
    """The GNSS position bias: a first-order Gauss-Markov process per ship and axis (sigma,
    correlation time) or, with correlation time "inf", a random walk (position_bias_random_walk,
    from a start of 1-sigma sigma)."""
    sigma = table.triad("position_bias_sigma", "length", 0.0)
    tau = table.time_or_infinite("position_bias_correlation_time", "inf")
    walk = table.triad("position_bias_random_walk", "length_rw", 0.0)
    if not tau > 0.0:
        raise _Invalid(
            table.child("position_bias_correlation_time"), 'must be > 0 (or "inf": a random walk)'
        )
    if math.isfinite(tau) and table.has("position_bias_random_walk"):
        raise _Invalid(
            table.child("position_bias_random_walk"),
            "only with position_bias_correlation_time = "
            '"inf" (a Gauss-Markov bias is driven by what its sigma and correlation time imply)',
        )
    if math.isfinite(tau) and not table.has("position_bias_sigma"):
        raise _Invalid(
            table.child("position_bias_sigma"),
            "missing: the stationary 1-sigma of the Gauss-Markov "
            "bias (position_bias_correlation_time is given)",
        )
    given = [n for n in _GNSS_BIAS_KEYS if table.has(n)]
    if given and not measure_pos:
        raise _Invalid(
            table.child(given[0]), "the bias is on the position fix: give position_noise"
        )
    return {
        "position_bias_sigma": sigma,
        "position_bias_correlation_time": tau if math.isfinite(tau) else 0.0,
        "position_bias_random_walk": walk,
    }


def _aiding_stop(table: _Table, fields: dict) -> tuple[float, float]:
    start = _at_least(table.quantity("start", "time", "0 s"), 0.0, table.child("start"))
    if table.has("stop"):
        return start, table.quantity("stop", "time")
    return start, fields["duration"]


def _body_aiding_source(table: _Table, kind: str, fields: dict, duration_key: str) -> Aiding:
    """A log / DVL (velocity of its point in body axes) or a depth sensor."""
    refused = _GNSS_ONLY_KEYS + (
        (_BODY_VELOCITY_KEYS + ("velocity_noise",))
        if kind in ("depth", "heading")
        else ("depth_noise",)
    )
    refused += ("depth_noise",) if kind == "heading" else _HEADING_KEYS
    for name in refused:
        if table.has(name):
            raise _Invalid(
                table.child(name),
                f"not a key of kind {kind!r}"
                + (
                    " (outages are modelled for 'gnss': use start and stop)"
                    if name == "outage"
                    else ""
                ),
            )
    interval, every = _rate_interval(table, "rate", None, fields["dt"], required=True)
    start, stop = _aiding_stop(table, fields)
    if kind == "heading":
        noise = _positive(
            table.quantity("heading_noise", "angle", required=True), table.child("heading_noise")
        )
        bias = _at_least(
            table.quantity("heading_bias_sigma", "angle", "0 deg"),
            0.0,
            table.child("heading_bias_sigma"),
        )
        source = Aiding(
            kind,
            interval,
            every,
            _ZERO3,
            _ZERO3,
            False,
            False,
            start,
            stop,
            (),
            heading_noise=noise,
            heading_bias_sigma=bias,
        )
    elif kind == "depth":
        noise = _positive(
            table.quantity("depth_noise", "length", required=True), table.child("depth_noise")
        )
        if fields["vertical_channel"] != VerticalChannel.FREE.label:
            raise _Invalid(
                "run.vertical_channel",
                "a depth aiding needs 'free' (the filter then keeps dv_D and dh)",
            )
        source = Aiding(
            kind, interval, every, _ZERO3, _ZERO3, False, False, start, stop, (), depth_noise=noise
        )
    else:
        axes_name = table.string(
            "axes",
            "forward" if kind == "log" else "xyz",
            choices=BODY_VELOCITY_AXES,
            default_text="'forward' for a log, 'xyz' for a dvl",
        )
        if kind == "log" and axes_name != "forward":
            raise _Invalid(
                table.child("axes"),
                "a log measures the forward axis only: 'forward' (or use kind 'dvl')",
            )
        vel = table.triad("velocity_noise", "speed", 0.0)
        if not table.has("velocity_noise"):
            raise _Invalid(
                table.child("velocity_noise"), f"missing: the white noise of the {kind} (> 0)"
            )
        axes = 1 if axes_name == "forward" else 3
        if not all(v > 0.0 for v in vel[:axes]):
            raise _Invalid(
                table.child("velocity_noise"),
                "must be > 0 on every measured axis (a perfect fix is singular for the filter)",
            )
        scale = _at_least(
            table.quantity("scale_factor_sigma", "ratio", "0 ppm"),
            0.0,
            table.child("scale_factor_sigma"),
        )
        mis = _at_least(
            table.quantity("misalignment_sigma", "small_angle", "0 rad"),
            0.0,
            table.child("misalignment_sigma"),
        )
        lever = table.triad("lever_arm", "length")
        source = Aiding(
            kind,
            interval,
            every,
            _ZERO3,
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
    _check_aiding_window(source, fields["duration"], table.key, duration_key)
    return source


def _check_aiding_window(a: Aiding, duration: float, key: str, duration_key: str) -> None:
    if a.stop <= a.start:
        raise _Invalid(f"{key}.stop", f"must be after start ({a.start:g} s)")
    if a.stop > duration * (1.0 + MULTIPLE_RTOL):
        raise _Invalid(
            f"{key}.stop",
            f"{a.stop:g} s is after the end of the run ({duration:g} s, {duration_key})",
        )
    for k, o in enumerate(a.outages):
        if o.start >= duration or o.stop > duration * (1.0 + MULTIPLE_RTOL):
            raise _Invalid(
                f"{key}.outage[{k}]",
                f"{o.start:g} s to {o.stop:g} s is outside the run "
                f"(0 to {duration:g} s, {duration_key})",
            )


def _filter(
    table: _Table,
    fields: dict,
    aiding: tuple[Aiding, ...],
    initial: InitialError | None,
    warnings: list,
    aligned: bool = False,
) -> FilterSpec | None:
    states = table.integer("states", 15)
    if states not in FILTER_STATES:
        raise _Invalid(
            table.child("states"),
            f"{states} is not one of {', '.join(map(str, FILTER_STATES))} "
            "(attitude, velocity, position, gyro bias, accelerometer bias)",
        )
    interval, every = _rate_interval(table, "rate", "10 Hz", fields["dt"])
    for i, a in enumerate(aiding):
        if a.every % every:
            raise _Invalid(
                f"aiding[{i}].rate",
                f"its interval {a.interval:g} s is not a whole multiple of the "
                f"filter's propagation interval ({interval:g} s, filter.rate)",
            )
    gyro, accel = fields["gyro"], fields["accel"]
    rss = lambda a, b: tuple(math.hypot(x, y) for x, y in zip(a, b))  # noqa: E731
    init = initial or InitialError(_ZERO3, _ZERO3, _ZERO3)
    gnss = next((a for a in aiding if a.kind == "gnss"), None)
    for kinds, label in (
        (("gnss",), "gnss"),
        (("log", "dvl"), "log or dvl"),
        (("depth",), "depth"),
        (("heading",), "heading"),
    ):
        same = [i for i, a in enumerate(aiding) if a.kind in kinds]
        if len(same) > 1:
            raise _Invalid(
                f"aiding[{same[1]}].kind",
                f"one {label} source at most (the first is aiding[{same[0]}])",
            )
    body = next((a for a in aiding if a.kind in ("log", "dvl")), None)
    depth = next((a for a in aiding if a.kind == "depth"), None)
    heading = next((a for a in aiding if a.kind == "heading"), None)
    # told of a GNSS position bias or a heading bias as white noise (no augmented states): R =
    # noise^2 + sigma^2
    gnss_pos = (
        tuple(math.hypot(x, b) for x, b in zip(gnss.position_noise, gnss.position_bias_sigma))
        if gnss
        else _ZERO3
    )
    spec = FilterSpec(
        states=states,
        interval=interval,
        every=every,
        gyro_noise=_triad_or(table, "gyro_noise", "arw", gyro.noise_density),
        accel_noise=_triad_or(table, "accel_noise", "vrw", accel.noise_density),
        gyro_bias_sigma=_triad_or(
            table, "gyro_bias_sigma", "rate", rss(gyro.bias, gyro.bias_sigma)
        ),
        accel_bias_sigma=_triad_or(
            table, "accel_bias_sigma", "accel", rss(accel.bias, accel.bias_sigma)
        ),
        gyro_bias_drift=_triad_or(table, "gyro_bias_drift", "rrw", _ZERO3),
        accel_bias_drift=_triad_or(table, "accel_bias_drift", "accel_rw", _ZERO3),
        attitude_sigma=_triad_or(table, "attitude_sigma", "small_angle", init.attitude),
        velocity_sigma=_triad_or(table, "velocity_sigma", "speed", init.velocity),
        position_sigma=_triad_or(table, "position_sigma", "length", init.position),
        position_noise=_triad_or(table, "position_noise", "length", gnss_pos),
        velocity_noise=_triad_or(
            table, "velocity_noise", "speed", gnss.velocity_noise if gnss else _ZERO3
        ),
        body_velocity_noise=_triad_or(
            table, "body_velocity_noise", "speed", body.velocity_noise if body else _ZERO3
        ),
        depth_noise=_assumed_depth_noise(table, depth),
        gnss_lever_arm=_lever_or(table, gnss),
        heading_noise=_assumed_heading_noise(table, heading),
        **_scale_factor_states(table, gyro, accel, body),
    )
    if heading is not None and not spec.heading_noise > 0.0:
        raise _Invalid(table.child("heading_noise"), "must be > 0")
    if body is not None and not all(v > 0.0 for v in spec.body_velocity_noise[: body.axes]):
        raise _Invalid(table.child("body_velocity_noise"), "must be > 0 on every measured axis")
    if depth is not None and not spec.depth_noise > 0.0:
        raise _Invalid(table.child("depth_noise"), "must be > 0")
    if not aiding:
        return spec if aligned else None
    for name in ("position_noise", "velocity_noise"):
        measured = any(getattr(a, "measure_" + name.split("_")[0]) for a in aiding)
        if measured and table.has(name) and not all(v > 0.0 for v in getattr(spec, name)):
            raise _Invalid(table.child(name), "must be > 0 on every axis")
    if not any(a.measure_position for a in aiding):
        warnings.append(
            (
                "aiding",
                "no source measures position: the filter's latitude and longitude errors are "
                "unobservable (they drift with the velocity error)",
            )
        )
    manoeuvres = fields.get("track") is not None or any(
        seg.kind not in ("straight", "moored") for seg in fields["segments"]
    )
    if not manoeuvres:
        warnings.append(
            (
                "filter.states",
                "the motion has only straight and moored segments: heading and the horizontal "
                "accelerometer biases are unobservable (only their combination with the "
                "level errors is), their sigma stays near its initial value",
            )
        )
        scale = [s for s in spec.scale_factor_states if s in ("gyro", "accel")]
        if scale:
            warnings.append(
                (
                    "filter.scale_factor_states",
                    f"{' and '.join(repr(s) for s in scale)} on straight and moored segments "
                    "only: the "
                    "gyro scale factors are seen only through the sway's rates and the horizontal "
                    "accelerometer ones through its tilts (the vertical one only with height "
                    "fixes), "
                    "weakly; their sigma stays near its initial value unless the sway is large",
                )
            )
    return spec


def _scale_factor_states(
    table: _Table, gyro: SensorSpec, accel: SensorSpec, body: Aiding | None
) -> dict:
    """filter.scale_factor_states and the initial 1-sigma of each (default: the rss of the IMU's
    fixed and random scale factor, the log / DVL source's scale_factor_sigma); a state needs a
    source and a sigma > 0 (a random constant with zero variance would never move)."""
    states = table.strings("scale_factor_states", SCALE_FACTOR_STATES)
    rss = lambda a, b: tuple(math.hypot(x, y) for x, y in zip(a, b))  # noqa: E731
    out = {
        "scale_factor_states": states,
        "gyro_scale_factor_sigma": _triad_or(
            table,
            "gyro_scale_factor_sigma",
            "ratio",
            rss(gyro.scale_factor, gyro.scale_factor_sigma),
        ),
        "accel_scale_factor_sigma": _triad_or(
            table,
            "accel_scale_factor_sigma",
            "ratio",
            rss(accel.scale_factor, accel.scale_factor_sigma),
        ),
    }
    value = table.quantity("log_scale_factor_sigma", "ratio")
    out["log_scale_factor_sigma"] = (
        _at_least(value, 0.0, table.child("log_scale_factor_sigma"))
        if value is not None
        else (body.scale_factor_sigma if body else 0.0)
    )
    value = table.quantity("log_misalignment_sigma", "small_angle")
    out["log_misalignment_sigma"] = (
        _at_least(value, 0.0, table.child("log_misalignment_sigma"))
        if value is not None
        else (body.misalignment_sigma if body else 0.0)
    )
    for name in ("log", "log_misalignment"):
        if name in states and body is None:
            raise _Invalid(
                table.child("scale_factor_states"), f"{name!r} needs a log or dvl [[aiding]] source"
            )
    for name in states:
        key = (
            "log_misalignment_sigma" if name == "log_misalignment" else f"{name}_scale_factor_sigma"
        )
        sigma = out[key]
        if not all(s > 0.0 for s in (sigma if isinstance(sigma, tuple) else (sigma,))):
            raise _Invalid(
                table.child(key),
                f"must be > 0 (on every axis) for the {name!r} states: the scenario's "
                "own value is zero, give the filter's initial 1-sigma here",
            )
    return out


def _assumed_depth_noise(table: _Table, depth: Aiding | None) -> float:
    value = table.quantity("depth_noise", "length")
    if value is None:
        return depth.depth_noise if depth else 0.0
    return _at_least(value, 0.0, table.child("depth_noise"))


def _assumed_heading_noise(table: _Table, heading: Aiding | None) -> float:
    value = table.quantity("heading_noise", "angle")
    if value is None:
        return math.hypot(heading.heading_noise, heading.heading_bias_sigma) if heading else 0.0
    return _at_least(value, 0.0, table.child("heading_noise"))


def _lever_or(table: _Table, gnss: Aiding | None) -> tuple[float, float, float]:
    value = table.triad("gnss_lever_arm", "length")
    if table.has("gnss_lever_arm"):
        if gnss is None:
            raise _Invalid(table.child("gnss_lever_arm"), "no [[aiding]] of kind 'gnss'")
        return value
    return gnss.lever_arm if gnss else _ZERO3


def _triad_or(
    table: _Table, name: str, dimension: str, default: tuple
) -> tuple[float, float, float]:
    """A non-negative triad, or `default` (the scenario's own value) when absent."""
    value = table.triad(name, dimension, 0.0)
    return value if table.has(name) else tuple(default)


# Every table, segment kind and alternative key once, so that parsing it reads every key the parser
# knows.
_EVERY_KEY = """
[run]
duration = "4 s"
vertical_channel = "free"
[initial]
latitude = "36 deg"
longitude = "120 deg"
[[motion.segment]]
kind = "moored"
duration = "1 s"
[[motion.segment]]
kind = "straight"
duration = "1 s"
[[motion.segment]]
kind = "turn"
duration = "1 s"
turn = "1 deg"
[[motion.segment]]
kind = "turn"
duration = "1 s"
turn_rate = "1 deg/s"
[[motion.segment]]
kind = "accelerate"
duration = "1 s"
acceleration = "0.1 m/s^2"
[[motion.segment]]
kind = "speed"
speed = "0.2 m/s"
duration = "1 s"
[[motion.segment]]
kind = "speed"
speed = "0.1 m/s"
acceleration = "0.1 m/s^2"
[[motion.segment]]
kind = "turn"
turn = "1 deg"
turn_rate = "1 deg/s"
[[motion.segment]]
kind = "turn"
to_course = "0 deg"
direction = "port"
turn_rate = "1 deg/s"
[[motion.segment]]
kind = "zigzag"
angle = "1 deg"
turn_rate = "1 deg/s"
legs = 2
first = "port"
[oscillation]
roll = [ { amplitude = "1 deg", period = "8 s" }, { amplitude = "1 deg", frequency = "0.1 Hz" } ]
pitch = [ { amplitude = "1 deg", period = "8 s" }, { amplitude = "1 deg", frequency = "0.1 Hz" } ]
yaw = [ { amplitude = "1 deg", period = "8 s" }, { amplitude = "1 deg", frequency = "0.1 Hz" } ]
surge = [ { amplitude = "1 m", period = "8 s" }, { amplitude = "1 m", frequency = "0.1 Hz" } ]
sway = [ { amplitude = "1 m", period = "8 s" }, { amplitude = "1 m", frequency = "0.1 Hz" } ]
heave = [ { amplitude = "1 m", period = "8 s" }, { amplitude = "1 m", frequency = "0.1 Hz" } ]
[initial_error]
attitude = "1 arcmin"
[[aiding]]
kind = "gnss"
rate = "1 Hz"
position_noise = "1 m"
outage = [ { start = "1 s", duration = "1 s" }, { start_within = ["1 s", "2 s"], duration_within = ["1 s", "2 s"] } ]
lever_arm = ["1 m", "0 m", "-2 m"]
position_bias_sigma = "1 m"
position_bias_correlation_time = "inf"
position_bias_random_walk = "1 m/sqrt(h)"
[[aiding]]
kind = "dvl"
rate = "1 Hz"
velocity_noise = "0.01 m/s"
axes = "xyz"
scale_factor_sigma = "0.1 %"
misalignment_sigma = "1 mrad"
lever_arm = ["1 m", "0 m", "2 m"]
[[aiding]]
kind = "depth"
rate = "1 Hz"
depth_noise = "0.1 m"
[[aiding]]
kind = "heading"
rate = "1 Hz"
heading_noise = "0.1 deg"
heading_bias_sigma = "0.05 deg"
[filter]
[sea]
sea_state = 3
spectrum = "jonswap"
gamma = 3.3
spreading = "cos-2s"
spreading_exponent = 2
"""


# The keys of a [damping] (exclusive with [filter]) and its windows.
_EVERY_DAMPING_KEY = """
[run]
duration = "4 s"
vertical_channel = "free"
[initial]
latitude = "36 deg"
longitude = "120 deg"
[[motion.segment]]
kind = "straight"
duration = "4 s"
[[aiding]]
kind = "log"
rate = "1 Hz"
velocity_noise = "0.01 m/s"
[[aiding]]
kind = "depth"
rate = "1 Hz"
depth_noise = "0.1 m"
[damping]
vertical = "on"
horizontal_off = [ { start = "1 s", duration = "1 s" } ]
"""


_EVERY_SWEEP_KEY = """
[sweep]
key = "imu.gyro.bias"
values = ["0 deg/h", "0.01 deg/h"]
ships_per_value = 1
"""


# The keys of a waypoint track (a scenario cannot have segments and a track at once).
_EVERY_TRACK_KEY = """
[run]
duration = "4 s"
[[motion.waypoint]]
latitude = "36 deg"
longitude = "120 deg"
[[motion.waypoint]]
latitude = "36.001 deg"
longitude = "120 deg"
speed = "10 m/s"
"""


def schema() -> list[dict]:
    """The keys the parser reads, as it reads them: dotted key ([] for array items), kind, and for
    values the dimension or choices, default and whether required. Made by parsing a scenario that
    touches every key, so the reference generated from it (docs/SCENARIOS.md) cannot drift from the
    parser."""
    global _schema_log
    with _schema_lock:
        _schema_log = []
        try:
            parse_scenario(_EVERY_KEY, "<schema>")
            parse_scenario(_EVERY_DAMPING_KEY, "<schema>")
            parse_scenario(
                _EVERY_KEY + _EVERY_SWEEP_KEY, "<schema>"
            )  # after the rest: [sweep] comes last
            parse_scenario(_EVERY_TRACK_KEY, "<schema>")
            log = _schema_log
        finally:
            _schema_log = None
    seen, out = set(), []
    for entry in log:
        if entry["key"] in seen:
            continue
        seen.add(entry["key"])
        # a key read only by the later parse goes after the last key of its table read so far
        parent = entry["key"].rsplit(".", 1)[0].removesuffix("[]")
        after = [
            i
            for i, e in enumerate(out)
            if e["key"] == parent or e["key"].startswith((parent + ".", parent + "[]."))
        ]
        out.insert(after[-1] + 1 if after else len(out), entry)
    return out
