"""[filter]: the error-state Kalman filter of kernels/estimator.py and the models it assumes, each
by default the scenario's own (set one to mis-tune the filter on purpose)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import keys as k
from .aiding import Aiding, rate_interval
from .imu import SensorSpec
from .keys import ZERO3, Invalid, Table
from .limits import MAX_LEVER_ARM

FILTER_STATES = (15,)
# optional filter states, in their state order after the 15, and how many each adds
SCALE_FACTOR_STATES = ("gyro", "accel", "log", "log_misalignment")
_STATE_COUNT = {"gyro": 3, "accel": 3, "log": 1, "log_misalignment": 3}


@dataclass(frozen=True)
class InitialError:
    """1-sigma per axis of each ship's INS initialisation error, drawn from DOMAIN_INITIAL_ERROR."""

    attitude: tuple[float, float, float]
    """phi about north, east, down, rad"""
    velocity: tuple[float, float, float]
    """north, east, down, m/s"""
    position: tuple[float, float, float]
    """north, east, down, m"""


@dataclass(frozen=True)
class FilterSpec:
    """The error-state Kalman filter of kernels/estimator.py and the models it assumes (which may be
    mis-tuned)."""

    states: int
    interval: float
    """s between covariance propagations"""
    every: int
    """updates between covariance propagations"""
    gyro_noise: tuple[float, float, float]
    """assumed angle random walk, rad/sqrt(s)"""
    accel_noise: tuple[float, float, float]
    """assumed velocity random walk, m/s/sqrt(s)"""
    gyro_bias_sigma: tuple[float, float, float]
    """initial 1-sigma of the gyro bias, rad/s"""
    accel_bias_sigma: tuple[float, float, float]
    """initial 1-sigma of the accelerometer bias, m/s^2"""
    gyro_bias_drift: tuple[float, float, float]
    """assumed rate random walk of the gyro bias, rad/s/sqrt(s)"""
    accel_bias_drift: tuple[float, float, float]
    """assumed random walk of the accelerometer bias, m/s^2/sqrt(s)"""
    attitude_sigma: tuple[float, float, float]
    """initial 1-sigma of phi (N, E, D), rad"""
    velocity_sigma: tuple[float, float, float]
    """initial 1-sigma of the velocity error, m/s"""
    position_sigma: tuple[float, float, float]
    """initial 1-sigma of the position error (N, E, D), m"""
    position_noise: tuple[float, float, float]
    """assumed GNSS position noise, m"""
    velocity_noise: tuple[float, float, float]
    """assumed GNSS velocity noise, m/s"""
    body_velocity_noise: tuple[float, float, float] = ZERO3
    """assumed log / DVL noise, body, m/s"""
    depth_noise: float = 0.0
    """assumed depth noise, m"""
    gnss_lever_arm: tuple[float, float, float] = ZERO3
    """assumed GNSS antenna lever arm, body, m"""
    heading_noise: float = 0.0
    """assumed heading-reference noise, rad"""
    scale_factor_states: tuple[str, ...] = ()
    """optional states (SCALE_FACTOR_STATES order): gyro, accel, log"""
    gyro_scale_factor_sigma: tuple[float, float, float] = ZERO3
    """their initial 1-sigma (ratio)"""
    accel_scale_factor_sigma: tuple[float, float, float] = ZERO3
    log_scale_factor_sigma: float = 0.0
    log_misalignment_sigma: float = 0.0
    """rad, per axis"""

    @property
    def n_states(self) -> int:
        """The filter's state count: the 15 and the scale-factor states."""
        return self.states + sum(_STATE_COUNT[s] for s in self.scale_factor_states)


FILTER = k.table(
    "filter",
    "the error-state Kalman filter, one per ship inside the fleet kernel, closed loop (its "
    "estimates correct the INS and the IMU increments); each key is the model the filter assumes, "
    "by default the scenario's own (set one to mis-tune the filter on purpose). Tuning: the bias "
    "states are random walks, and their default drift matches a Gauss-Markov bias_instability "
    "(q = random_walk^2 + 2 sigma^2 / tau); terms the filter has no states for are not in its "
    "defaults: scale factors (add them with scale_factor_states), and the accelerometer "
    "misalignments, g-sensitivity and scale-factor asymmetry, which `check` names: gravity, turns "
    "and sway make them errors the filter does not expect, and no setting of its bias sigmas "
    "makes up for them (measured: the tactical preset with GNSS through a turn, fleet NEES about "
    "220 against a band of 10-16, also with the bias sigmas raised by the gravity-coupled part; "
    "in band with those terms zero)",
    [
        k.integer(
            "states",
            (
                "15: attitude error, velocity error, position error (latitude, longitude, "
                "height), gyro bias, accelerometer bias"
            ),
            default=15,
            example=15,
        ),
        k.quantity(
            "rate",
            "frequency",
            (
                "rate of the covariance propagation (discrete transition of the linear SINS "
                "error model)"
            ),
            default="10 Hz",
            example="10 Hz",
        ),
        k.triad(
            "gyro_noise",
            "arw",
            "assumed gyro angle random walk (default imu.gyro.noise)",
            minimum=0.0,
            example="0.002 deg/sqrt(h)",
        ),
        k.triad(
            "accel_noise",
            "vrw",
            ("assumed accelerometer velocity random walk (default imu.accel.noise)"),
            minimum=0.0,
            example="10 ug/sqrt(Hz)",
        ),
        k.triad(
            "gyro_bias_sigma",
            "rate",
            (
                "initial 1-sigma of the gyro bias (default: the rss of imu.gyro.bias, bias_sigma "
                "and, when it starts stationary, bias_instability)"
            ),
            minimum=0.0,
            example="0.005 deg/h",
        ),
        k.triad(
            "accel_bias_sigma",
            "accel",
            (
                "initial 1-sigma of the accelerometer bias (default: the rss of imu.accel.bias, "
                "bias_sigma and, when it starts stationary, bias_instability)"
            ),
            minimum=0.0,
            example="25 ug",
        ),
        k.triad(
            "gyro_bias_drift",
            "rrw",
            (
                "assumed random walk of the gyro bias (process noise keeping the filter open; "
                "default: sqrt(random_walk^2 + 2 bias_instability^2 / bias_correlation_time) of "
                "imu.gyro, 0 for a random-constant bias)"
            ),
            minimum=0.0,
            example="0.0001 deg/h/sqrt(h)",
        ),
        k.triad(
            "accel_bias_drift",
            "accel_rw",
            (
                "assumed random walk of the accelerometer bias (default: as gyro_bias_drift, from "
                "imu.accel)"
            ),
            minimum=0.0,
            example="1 ug/sqrt(h)",
        ),
        k.triad(
            "attitude_sigma",
            "small_angle",
            ("initial 1-sigma of phi (N, E, D) (default initial_error.attitude)"),
            minimum=0.0,
            example="1 arcmin",
        ),
        k.triad(
            "velocity_sigma",
            "speed",
            ("initial 1-sigma of the velocity error (default initial_error.velocity)"),
            minimum=0.0,
            example="0.1 m/s",
        ),
        k.triad(
            "position_sigma",
            "length",
            ("initial 1-sigma of the position error N, E, D (default initial_error.position)"),
            minimum=0.0,
            example="10 m",
        ),
        k.triad(
            "position_noise",
            "length",
            ("assumed GNSS position noise (default the aiding's position_noise)"),
            minimum=0.0,
            example="3 m",
        ),
        k.triad(
            "velocity_noise",
            "speed",
            ("assumed GNSS velocity noise (default the aiding's velocity_noise)"),
            minimum=0.0,
            example="0.1 m/s",
        ),
        k.triad(
            "body_velocity_noise",
            "speed",
            ("assumed log / dvl noise per body axis (default that aiding's velocity_noise)"),
            minimum=0.0,
        ),
        k.quantity(
            "depth_noise",
            "length",
            "assumed depth noise (default the depth aiding's depth_noise)",
        ),
        k.triad(
            "gnss_lever_arm",
            "length",
            (
                "assumed GNSS antenna lever arm in its measurement model, h(x) = p + C_b^n l "
                "and v + C_b^n (w_eb^b x l) (default the gnss aiding's lever_arm; 0 to ignore "
                "it)"
            ),
            example="20 m",
        ),
        k.quantity(
            "heading_noise",
            "angle",
            (
                "assumed heading-reference noise (default the rss of the heading aiding's "
                "heading_noise and heading_bias_sigma)"
            ),
            example="0.1 deg",
        ),
        k.strings(
            "scale_factor_states",
            SCALE_FACTOR_STATES,
            (
                'optional states after the 15 (default none): "gyro" the 3 gyro and "accel" the'
                " 3 accelerometer scale-factor errors (random constants, the dKg, dKa of "
                'engine/physics/linear_error.py), "log" the log / DVL scale-factor error, '
                '"log_misalignment" its 3 misalignment angles (small rotation mu: the sensor '
                "reads (1 + s)(I - [mu x]) of the velocity; both need a log or dvl source); "
                "closed loop: the INS divides the increments by 1 + the estimate, the log's "
                "predicted reading is multiplied by it. Their estimates and sigmas are stored "
                "(estimate/ and sigma/ gyro_scale_x.., accel_scale_x.., log_scale, "
                "log_misalignment_x..)"
            ),
            example='["accel", "gyro"]',
        ),
        k.triad(
            "gyro_scale_factor_sigma",
            "ratio",
            (
                "initial 1-sigma of the gyro scale-factor states (default the rss of "
                "imu.gyro.scale_factor and scale_factor_sigma; must be > 0 when the state is "
                "on)"
            ),
            minimum=0.0,
            example="50 ppm",
        ),
        k.triad(
            "accel_scale_factor_sigma",
            "ratio",
            (
                "initial 1-sigma of the accelerometer scale-factor states (default the rss of "
                "imu.accel.scale_factor and scale_factor_sigma)"
            ),
            minimum=0.0,
            example="100 ppm",
        ),
        k.quantity(
            "log_scale_factor_sigma",
            "ratio",
            (
                "initial 1-sigma of the log / DVL scale-factor state (default the log or dvl "
                "aiding's scale_factor_sigma)"
            ),
            example="0.5 %",
        ),
        k.quantity(
            "log_misalignment_sigma",
            "small_angle",
            (
                "initial 1-sigma per axis of the log / DVL misalignment states (default the log"
                " or dvl aiding's misalignment_sigma)"
            ),
            example="1 mrad",
        ),
    ],
)


def read_filter(
    table: Table,
    fields: dict,
    aiding: tuple[Aiding, ...],
    initial: InitialError | None,
    warnings: list,
    aligned: bool = False,
) -> FilterSpec | None:
    states = table.integer("states")
    if states not in FILTER_STATES:
        raise Invalid(
            table.child("states"),
            f"{states} is not one of {', '.join(map(str, FILTER_STATES))} "
            "(attitude, velocity, position, gyro bias, accelerometer bias)",
        )
    interval, every = rate_interval(table, "rate", fields["dt"])
    for i, a in enumerate(aiding):
        if a.every % every:
            raise Invalid(
                f"aiding[{i}].rate",
                f"its interval {a.interval:g} s is not a whole multiple of the "
                f"filter's propagation interval ({interval:g} s, filter.rate)",
            )
    gyro, accel = fields["gyro"], fields["accel"]
    init = initial or InitialError(ZERO3, ZERO3, ZERO3)
    gnss = next((a for a in aiding if a.kind == "gnss"), None)
    for kinds, label in (
        (("gnss",), "gnss"),
        (("log", "dvl"), "log or dvl"),
        (("depth",), "depth"),
        (("heading",), "heading"),
    ):
        same = [i for i, a in enumerate(aiding) if a.kind in kinds]
        if len(same) > 1:
            raise Invalid(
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
        else ZERO3
    )
    spec = FilterSpec(
        states=states,
        interval=interval,
        every=every,
        gyro_noise=_triad_or(table, "gyro_noise", gyro.noise_density),
        accel_noise=_triad_or(table, "accel_noise", accel.noise_density),
        gyro_bias_sigma=_triad_or(table, "gyro_bias_sigma", initial_bias_sigma(gyro)),
        accel_bias_sigma=_triad_or(table, "accel_bias_sigma", initial_bias_sigma(accel)),
        gyro_bias_drift=_triad_or(table, "gyro_bias_drift", bias_drift(gyro)),
        accel_bias_drift=_triad_or(table, "accel_bias_drift", bias_drift(accel)),
        attitude_sigma=_triad_or(table, "attitude_sigma", init.attitude),
        velocity_sigma=_triad_or(table, "velocity_sigma", init.velocity),
        position_sigma=_triad_or(table, "position_sigma", init.position),
        position_noise=_triad_or(table, "position_noise", gnss_pos),
        velocity_noise=_triad_or(table, "velocity_noise", gnss.velocity_noise if gnss else ZERO3),
        body_velocity_noise=_triad_or(
            table, "body_velocity_noise", body.velocity_noise if body else ZERO3
        ),
        depth_noise=_assumed_depth_noise(table, depth),
        gnss_lever_arm=_lever_or(table, gnss),
        heading_noise=_assumed_heading_noise(table, heading),
        **_scale_factor_states(table, gyro, accel, body),
    )
    if heading is not None and not spec.heading_noise > 0.0:
        raise Invalid(table.child("heading_noise"), "must be > 0")
    if body is not None and not all(v > 0.0 for v in spec.body_velocity_noise[: body.axes]):
        raise Invalid(table.child("body_velocity_noise"), "must be > 0 on every measured axis")
    if depth is not None and not spec.depth_noise > 0.0:
        raise Invalid(table.child("depth_noise"), "must be > 0")
    if not aiding:
        return spec if aligned else None
    for name in ("position_noise", "velocity_noise"):
        measured = any(getattr(a, "measure_" + name.split("_")[0]) for a in aiding)
        if measured and table.has(name) and not all(v > 0.0 for v in getattr(spec, name)):
            raise Invalid(table.child(name), "must be > 0 on every axis")
    warnings.extend(_unmodelled_warnings(spec, gyro, accel))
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
    table: Table, gyro: SensorSpec, accel: SensorSpec, body: Aiding | None
) -> dict:
    """filter.scale_factor_states and the initial 1-sigma of each (default: the rss of the IMU's
    fixed and random scale factor, the log / DVL source's scale_factor_sigma); a state needs a
    source and a sigma > 0 (a random constant with zero variance would never move)."""
    states = table.strings("scale_factor_states")
    rss = lambda a, b: tuple(math.hypot(x, y) for x, y in zip(a, b))  # noqa: E731
    out = {
        "scale_factor_states": states,
        "gyro_scale_factor_sigma": _triad_or(
            table,
            "gyro_scale_factor_sigma",
            rss(gyro.scale_factor, gyro.scale_factor_sigma),
        ),
        "accel_scale_factor_sigma": _triad_or(
            table,
            "accel_scale_factor_sigma",
            rss(accel.scale_factor, accel.scale_factor_sigma),
        ),
    }
    value = table.quantity("log_scale_factor_sigma")
    out["log_scale_factor_sigma"] = (
        k.at_least(value, 0.0, table.child("log_scale_factor_sigma"))
        if value is not None
        else (body.scale_factor_sigma if body else 0.0)
    )
    value = table.quantity("log_misalignment_sigma")
    out["log_misalignment_sigma"] = (
        k.at_least(value, 0.0, table.child("log_misalignment_sigma"))
        if value is not None
        else (body.misalignment_sigma if body else 0.0)
    )
    for name in ("log", "log_misalignment"):
        if name in states and body is None:
            raise Invalid(
                table.child("scale_factor_states"), f"{name!r} needs a log or dvl [[aiding]] source"
            )
    for name in states:
        key = (
            "log_misalignment_sigma" if name == "log_misalignment" else f"{name}_scale_factor_sigma"
        )
        sigma = out[key]
        if not all(s > 0.0 for s in (sigma if isinstance(sigma, tuple) else (sigma,))):
            raise Invalid(
                table.child(key),
                f"must be > 0 (on every axis) for the {name!r} states: the scenario's "
                "own value is zero, give the filter's initial 1-sigma here",
            )
    return out


def _assumed_depth_noise(table: Table, depth: Aiding | None) -> float:
    value = table.quantity("depth_noise")
    if value is None:
        return depth.depth_noise if depth else 0.0
    return k.at_least(value, 0.0, table.child("depth_noise"))


def _assumed_heading_noise(table: Table, heading: Aiding | None) -> float:
    value = table.quantity("heading_noise")
    if value is None:
        return math.hypot(heading.heading_noise, heading.heading_bias_sigma) if heading else 0.0
    return k.at_least(value, 0.0, table.child("heading_noise"))


def _lever_or(table: Table, gnss: Aiding | None) -> tuple[float, float, float]:
    value = table.triad("gnss_lever_arm")
    if table.has("gnss_lever_arm"):
        if gnss is None:
            raise Invalid(table.child("gnss_lever_arm"), "no [[aiding]] of kind 'gnss'")
        if math.sqrt(sum(v * v for v in value)) > MAX_LEVER_ARM:
            raise Invalid(
                table.child("gnss_lever_arm"), f"longer than {MAX_LEVER_ARM:g} m, beyond any hull"
            )
        return value
    return gnss.lever_arm if gnss else ZERO3


def _unmodelled_warnings(spec, gyro: SensorSpec, accel: SensorSpec) -> list:
    """Datasheet terms of the world's IMU that the filter has no states for and no default covers:
    misalignment and g-sensitivity matrices and scale-factor asymmetry. Gravity turns the
    accelerometer misalignment and the gyro g-sensitivity into biases the bias states take up, and
    turns and sway turn the gyro misalignment into attitude errors the filter does not expect, so
    its errors exceed its sigma (measured: the tactical preset with 1 Hz GNSS through a 90 deg
    turn, fleet NEES about 220 against a band of 10-16; with these terms zero, in band). Scale
    factors are left out here: the filter can take them as states (scale_factor_states)."""
    terms = [
        f"imu.{name}.{term}"
        for name, sensor in (("gyro", gyro), ("accel", accel))
        for term in ("misalignment", "g_sensitivity", "scale_factor_asymmetry")
        if hasattr(sensor, term)
        and any(
            v != 0.0
            for part in (getattr(sensor, term), getattr(sensor, term + "_sigma"))
            for v in _flat(part)
        )
    ]
    if not terms:
        return []
    return [
        (
            "imu",
            f"{', '.join(terms)}: not states of the filter and in none of its defaults: where "
            "gravity, turns and sway excite them its errors exceed its sigma and the fleet NEES "
            "sits above its band (docs/SCENARIOS.md, [filter])",
        )
    ]


def _flat(value):
    """The numbers of a triad or a 3x3 matrix."""
    for v in value:
        if isinstance(v, (tuple, list)):
            yield from v
        else:
            yield v


def initial_bias_sigma(sensor) -> tuple[float, float, float]:
    """The filter's default initial bias sigma: what the world draws at t = 0, the fixed bias, the
    per-ship turn-on bias and, when the Gauss-Markov bias starts stationary, its stationary
    sigma."""
    gm = sensor.bias_instability if sensor.bias_instability_start == "stationary" else ZERO3
    return tuple(
        math.sqrt(b * b + s * s + g * g) for b, s, g in zip(sensor.bias, sensor.bias_sigma, gm)
    )


def bias_drift(sensor) -> tuple[float, float, float]:
    """The filter's default bias random walk (its bias states are random walks, b' = w): the
    sensor's own rate random walk K plus the random walk that matches the configured first-order
    Gauss-Markov bias over short times. The Gauss-Markov increment over dt << tau has variance
    2 sigma^2 dt / tau, the random walk's q dt, so q = K^2 + 2 sigma^2 / tau; over longer times the
    random walk grows faster than the bounded Gauss-Markov bias, so the filter stays conservative,
    never overconfident, about a bias it cannot see. A filter told 0 while the world's bias wanders
    becomes overconfident (fleet NEES about 12x its band with the tactical preset and 1 Hz GNSS)."""
    return tuple(
        math.sqrt(k * k + (2.0 * s * s / tau if s > 0.0 and tau > 0.0 else 0.0))
        for k, s, tau in zip(
            sensor.random_walk, sensor.bias_instability, sensor.bias_correlation_time
        )
    )


def _triad_or(table: Table, name: str, default: tuple) -> tuple[float, float, float]:
    """A non-negative triad, or `default` (the scenario's own value) when absent."""
    value = table.triad(name)
    return value if table.has(name) else tuple(default)
