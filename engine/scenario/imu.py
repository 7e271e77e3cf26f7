"""[imu]: the sensor triads [imu.gyro] and [imu.accel] and the IMU's lever arm.

Each triad takes the datasheet terms of kernels/imu.py under canonical snake_case keys or the names
of MATLAB's gyroparams/accelparams (``NoiseDensity``, ``BiasInstability``...; one spelling per
term), and a ``grade`` preset (engine/grades.py) fills the terms a table leaves out."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import units
from ..grades import GRADES, PRESETS
from . import keys as k
from .keys import ZERO3, ZERO33, Invalid, Table
from .limits import MAX_LEVER_ARM

# (bias dimension) -> |bias| + bias_sigma, |scale| + scale_sigma, noise density bounds
SENSOR_LIMITS = {
    "rate": 1.0,  # rad/s of gyro bias
    "accel": 10.0 * units.G0,  # m/s^2 of accelerometer bias
    "ratio": 0.1,  # 10 % scale-factor error
    "arw": 0.1,  # rad/sqrt(s)
    "vrw": 10.0,  # m/s/sqrt(s)
}
# The coarsest output quantum (LSB of one increment) taken as a sensor's: about 100 times the pulse
# weight of the coarsest inertial outputs in use (a ring-laser gyro's 1-3 arcsec pulse, about 10
# urad; a pulse-rebalanced accelerometer's velocity quantum of about 1 mm/s). Beyond it the output
# is not an inertial sensor's (a 1 rad gyro LSB leaves every increment of a ship's motion below one
# count) and the first-order error model no longer describes it.
MAX_RESOLUTION = {"gyro": 1e-3, "accel": 0.1}  # rad, m/s
MAX_MISALIGNMENT = 0.05  # |entry| of the small-angle matrix M (rad, 2.9 deg): first-order model
BIAS_STARTS = ("stationary", "zero")
GYRO_ONLY = ("g_sensitivity", "g_sensitivity_sigma")
# the dimensions of each sensor kind: bias, noise (white), random walk, resolution (increment LSB or
# rate LSB)
_DIMENSIONS = {
    "gyro": {"bias": "rate", "noise": "arw", "random_walk": "rrw", "resolution": ("angle", "rate")},
    "accel": {
        "bias": "accel",
        "noise": "vrw",
        "random_walk": "accel_rw",
        "resolution": ("velocity_increment", "accel"),
    },
}
_UNIT = {"rate": "rad/s", "accel": "m/s^2", "ratio": "", "arw": "rad/sqrt(s)", "vrw": "m/s/sqrt(s)"}


@dataclass(frozen=True)
class SensorSpec:
    """One sensor triad (x, y, z body axes); see the error model in kernels/imu.py and
    docs/CONVENTIONS.md.

    Triads are per axis; matrices are 3x3 (row: sensor axis, column: body axis). ``*_sigma`` fields
    are the 1-sigma of each ship's random constant, added to the fixed part."""

    bias: tuple[float, float, float]
    """constant bias, fixed part, rad/s (gyro) or m/s^2 (accelerometer)"""
    bias_sigma: tuple[float, float, float]
    """per-ship random constant, added to bias"""
    scale_factor: tuple[float, float, float]
    """scale-factor error, fixed part, dimensionless"""
    scale_factor_sigma: tuple[float, float, float]
    noise_density: tuple[float, float, float]
    """white-noise density, rad/sqrt(s) (angle random walk) or m/s/sqrt(s) (velocity random walk)"""
    bias_instability: tuple[float, float, float] = ZERO3
    """stationary sigma of the Gauss-Markov bias, rad/s, m/s^2"""
    bias_correlation_time: tuple[float, float, float] = ZERO3
    """s (0 where bias_instability is 0)"""
    bias_instability_start: str = "stationary"
    """Gauss-Markov state at t = 0: N(0, sigma^2) or 0"""
    random_walk: tuple[float, float, float] = ZERO3
    """rate / acceleration random walk, rad/s/sqrt(s), m/s^2/sqrt(s)"""
    scale_factor_asymmetry: tuple[float, float, float] = ZERO3
    """(K+ - K-) / K, dimensionless"""
    scale_factor_asymmetry_sigma: tuple[float, float, float] = ZERO3
    misalignment: tuple = ZERO33
    """small-angle matrix M: sensed = (I + M) true, rad"""
    misalignment_sigma: tuple = ZERO33
    resolution: tuple[float, float, float] = ZERO3
    """LSB of an output increment, rad or m/s (0: not quantized)"""
    g_sensitivity: tuple = ZERO33
    """gyro rate bias per specific force, rad/s per m/s^2 (gyro only)"""
    g_sensitivity_sigma: tuple = ZERO33
    grade: str = ""
    """the preset that filled the terms not written in the table ("" for none)"""

    @classmethod
    def zero(cls) -> SensorSpec:
        return cls(ZERO3, ZERO3, ZERO3, ZERO3, ZERO3)


def _sensor_keys(kind: str) -> list[k.Key]:
    """The keys of one triad's table, in the order of the format (gyro: with g-sensitivity)."""
    gyro = kind == "gyro"
    dims = _DIMENSIONS[kind]
    ex = {
        "bias": ("0.01 deg/h", "25 ug"),
        "bias_sigma": ("0.005 deg/h", "25 ug"),
        "scale_factor": ("5 ppm", "50 ppm"),
        "noise": ("0.001 deg/sqrt(h)", "10 ug/sqrt(Hz)"),
        "bias_instability": ("0.003 deg/h", "10 ug"),
        "random_walk": ("0.0005 deg/h/sqrt(h)", "1 ug/sqrt(h)"),
        "scale_factor_asymmetry": ("2 ppm", "20 ppm"),
        "misalignment": ("10 urad", "10 arcsec"),
        "misalignment_sigma": ("5 arcsec", "20 urad"),
        "resolution": ("0.1 urad", "0.05 mm/s"),
    }
    e = {name: pair[0 if gyro else 1] for name, pair in ex.items()}
    keys = [
        k.string(
            "grade",
            f"class preset of this triad ({', '.join(GRADES)}; default: [imu] grade), overridable "
            "per term",
            choices=GRADES,
            default_text="[imu] grade",
            example="tactical",
        ),
        k.triad(
            "bias",
            dims["bias"],
            f"constant {'gyro' if gyro else 'accelerometer'} bias, fixed part (one value for x, "
            "y, z or an array of three)",
            aliases=("ConstantBias", "constant_bias"),
            example=e["bias"],
        ),
        k.triad(
            "bias_sigma",
            dims["bias"],
            "1-sigma of each ship's random-constant bias, added to the fixed part",
            minimum=0.0,
            example=e["bias_sigma"],
        ),
        k.triad(
            "scale_factor", "ratio", "scale-factor error, fixed part", example=e["scale_factor"]
        ),
        k.triad(
            "scale_factor_sigma",
            "ratio",
            "1-sigma of each ship's random-constant scale-factor error",
            minimum=0.0,
            example=e["scale_factor"],
        ),
        k.triad(
            "noise",
            dims["noise"],
            f"white-noise density ({'angle' if gyro else 'velocity'} random walk); per sub-sample "
            "sigma = noise sqrt(T/2)",
            minimum=0.0,
            aliases=("NoiseDensity", "noise_density"),
            example=e["noise"],
        ),
        k.triad(
            "bias_instability",
            dims["bias"],
            "bias instability: stationary 1-sigma of a first-order Gauss-Markov bias (exact "
            "discrete form over each sub-interval, exact integral into the increment); its Allan "
            "deviation peaks at 0.617 of it near 1.89 correlation times, so a datasheet Allan "
            "floor B means B/0.617. MATLAB's BiasInstability is read as this sigma",
            minimum=0.0,
            aliases=("BiasInstability",),
            example=e["bias_instability"],
        ),
        k.triad(
            "bias_correlation_time",
            "time",
            "correlation time of the Gauss-Markov bias (> 0; required where bias_instability is "
            "set)",
            example="3600 s",
        ),
        k.string(
            "bias_instability_start",
            "Gauss-Markov state at t = 0: drawn per ship from its stationary N(0, sigma^2), or "
            "zero",
            default="stationary",
            choices=BIAS_STARTS,
        ),
        k.triad(
            "random_walk",
            dims["random_walk"],
            "rate random walk K (Allan slope +1/2, sigma(tau) = K sqrt(tau/3)); the walk starts "
            "at 0"
            if gyro
            else "acceleration random walk (Allan slope +1/2); the walk starts at 0",
            minimum=0.0,
            aliases=("RandomWalk",),
            example=e["random_walk"],
        ),
        k.triad(
            "scale_factor_asymmetry",
            "ratio",
            "scale-factor asymmetry a = (K+ - K-)/K, fixed part: the scale is 1 + scale_factor + "
            "a/2 for positive and 1 + scale_factor - a/2 for negative input (applied to each "
            "sub-interval increment)",
            example=e["scale_factor_asymmetry"],
        ),
        k.triad(
            "scale_factor_asymmetry_sigma",
            "ratio",
            "1-sigma of each ship's random-constant asymmetry",
            minimum=0.0,
            example=e["scale_factor_asymmetry"],
        ),
        k.matrix(
            "misalignment",
            "small_angle",
            "misalignment / non-orthogonality, fixed part: the small-angle 3x3 matrix M of sensed "
            "= (I + M) true (row: sensor axis, column: body axis; M_xy is the x sensor's "
            f"sensitivity to the body y axis), every entry within {MAX_MISALIGNMENT:g} (the "
            "diagonal normally 0: it adds to the scale factor). MATLAB's AxesMisalignment is the "
            "full matrix I + M in %, 100 % on the diagonal",
            aliases=("AxesMisalignment",),
            short="none",
            example=e["misalignment"],
        ),
        k.matrix(
            "misalignment_sigma",
            "small_angle",
            "1-sigma of each ship's random misalignment: one value for every off-diagonal entry, "
            "or a 3x3 array",
            minimum=0.0,
            short="off-diagonal",
            example=e["misalignment_sigma"],
        ),
        k.triad(
            "resolution",
            dims["resolution"][0],
            "quantization: LSB of an output angle increment (or a rate LSB, (rad/s)/LSB as "
            "MATLAB's Resolution, times T/2); the residual below one LSB is carried to the next "
            "sample, so the sum of the outputs tracks the sum of the increments within LSB/2"
            if gyro
            else "quantization: LSB of an output velocity increment (or an acceleration LSB, "
            "(m/s^2)/LSB as MATLAB's Resolution, times T/2); the residual is carried as for the "
            "gyros",
            minimum=0.0,
            aliases=("Resolution",),
            per_second=dims["resolution"][1],
            example=e["resolution"],
        ),
    ]
    if gyro:
        keys += [
            k.matrix(
                "g_sensitivity",
                "g_sensitivity",
                "g-sensitivity G, fixed part: gyro rate bias G f for specific force f (a 3x3 "
                "matrix, or one value / three values for its diagonal, as MATLAB's "
                "AccelerationBias)",
                aliases=("AccelerationBias",),
                example="1 deg/h/g",
            ),
            k.matrix(
                "g_sensitivity_sigma",
                "g_sensitivity",
                "1-sigma of each ship's random g-sensitivity (one value / three values: the "
                "diagonal; or a 3x3 array)",
                minimum=0.0,
                example="0.5 deg/h/g",
            ),
        ]
    return keys


GYRO = k.table(
    "gyro",
    "gyro triad: measured increment = (1 + scale factor)(true increment + bias h + noise); with "
    "any of the terms after `noise`, the full model of kernels/imu.py: out = (1 + dK)((I + M) d + "
    "b h + n + G dv + int b_GM + int b_RW) + (a/2)|.|, quantized with the residual carried",
    _sensor_keys("gyro"),
)
ACCEL = k.table(
    "accel",
    "accelerometer triad, same model as the gyros (without g-sensitivity)",
    _sensor_keys("accel"),
)
IMU = k.table(
    "imu",
    "the sensors: [imu.gyro] and [imu.accel], each a triad on the body axes (FRD). Every term has "
    "one canonical snake_case key; the aliases beside it (MATLAB gyroparams/accelparams names) "
    "mean the same term, and a table may give a term under one spelling only",
    [
        k.string(
            "grade",
            f"class preset of both triads ({', '.join(GRADES)}): fills every term the triad "
            "tables do not set (values and their datasheet/textbook sources in engine/grades.py); "
            "any key written in a table overrides the preset's value of that term",
            choices=GRADES,
            example="navigation",
        ),
        k.triad(
            "lever_arm",
            "length",
            "IMU position from the centre of rotation in body axes (forward, starboard, down); "
            "the stored truth is then the IMU point's (what the INS navigates): it starts at "
            "C_b^n l from initial.latitude/longitude (or the track), which are the centre of "
            "rotation's",
            example="10 m",
        ),
        GYRO,
        ACCEL,
    ],
)
# canonical sensor term -> its other spellings (MATLAB gyroparams/accelparams names, snake_case)
SENSOR_TERMS = {key.name: key.aliases for key in GYRO.keys}


def _with_preset(table: Table, kind: str, grade: str | None) -> Table:
    """The sensor table with the preset's value of every term the table does not write (under any
    spelling)."""
    if not grade:
        return table
    data = dict(table.data)
    for term, value in PRESETS[grade][kind].items():
        if not any(n in data for n in (term, *SENSOR_TERMS[term])):
            data[term] = value
    return table.with_data(data)


def read_sensor(table: Table, kind: str, imu_grade: str | None, h: float) -> SensorSpec:
    """One triad's SensorSpec; ``h`` is the sub-interval (T/2) a rate LSB is multiplied by."""
    dims = _DIMENSIONS[kind]
    grade = table.string("grade", default=imu_grade)
    table = _with_preset(table, kind, grade)
    read = {
        "bias": table.triad("bias"),
        "bias_sigma": table.triad("bias_sigma"),
        "scale_factor": table.triad("scale_factor"),
        "scale_factor_sigma": table.triad("scale_factor_sigma"),
        "noise_density": table.triad("noise"),
        "bias_instability": table.triad("bias_instability"),
        "bias_correlation_time": table.triad("bias_correlation_time"),
        "bias_instability_start": table.string("bias_instability_start"),
        "random_walk": table.triad("random_walk"),
        "scale_factor_asymmetry": table.triad("scale_factor_asymmetry"),
        "scale_factor_asymmetry_sigma": table.triad("scale_factor_asymmetry_sigma"),
    }
    misalignment_name, misalignment = table.matrix("misalignment")
    if misalignment_name == "AxesMisalignment":  # MATLAB: the full matrix (I + M) in %
        misalignment = tuple(
            tuple(v - (1.0 if i == j else 0.0) for j, v in enumerate(row))
            for i, row in enumerate(misalignment)
        )
    _near_identity(table, misalignment_name, misalignment)
    read["misalignment"] = misalignment
    read["misalignment_sigma"] = _check_sigma_matrix(
        table, "misalignment_sigma", table.matrix("misalignment_sigma")[1]
    )
    read["resolution"] = table.triad("resolution", h)
    _check_resolution(table, kind, read["resolution"])
    if kind == "gyro":
        read["g_sensitivity"] = table.matrix("g_sensitivity")[1]
        read["g_sensitivity_sigma"] = table.matrix("g_sensitivity_sigma")[1]
    tau, tau_key = read["bias_correlation_time"], table.child("bias_correlation_time")
    for axis in range(3):
        if table.has("bias_correlation_time") and tau[axis] <= 0.0:
            listed = isinstance(table.raw("bias_correlation_time"), list)
            raise Invalid(f"{tau_key}[{axis}]" if listed else tau_key, "must be > 0")
        if read["bias_instability"][axis] > 0.0 and tau[axis] <= 0.0:
            raise Invalid(
                tau_key, "missing required key (bias_instability is set: give its correlation time)"
            )
    _within_sensor_limits(table, read, dims)
    return SensorSpec(**read, grade=grade or "")


def _check_resolution(table: Table, kind: str, lsb: tuple[float, float, float]) -> None:
    limit, unit = MAX_RESOLUTION[kind], "rad" if kind == "gyro" else "m/s"
    if max(lsb) > limit:
        raise Invalid(
            table.child(table.resolve("resolution")),
            f"an output increment LSB of {max(lsb):.6g} {unit} is beyond any sensor the error "
            f"model describes (<= {limit:g} {unit})",
        )


def _within_sensor_limits(table: Table, read: dict, dims: dict) -> None:
    """Bias, scale factor and white noise beyond any sensor the error model describes are
    refused."""
    unit = _UNIT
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
            raise Invalid(
                table.child(names[0]),
                f"{shown} of {max(total):.6g} {unit[dimension]} is beyond any "
                f"sensor the error model describes (<= {limit:g} {unit[dimension]})",
            )


def _near_identity(table: Table, name: str, matrix) -> None:
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if abs(v) > MAX_MISALIGNMENT:
                what = (
                    "the full matrix (I + misalignment) in %, 100 % on the diagonal, so |entry - "
                    "identity|"
                    if name == "AxesMisalignment"
                    else "a small-angle matrix, so |entry|"
                )
                raise Invalid(
                    f"{table.child(name)}[{i}][{j}]",
                    f"not near the identity: {name} is {what} must be <= {MAX_MISALIGNMENT:g} "
                    f"({MAX_MISALIGNMENT * 100:g} %, {math.degrees(MAX_MISALIGNMENT):.2g} deg), "
                    f"got {v:.3g}",
                )


def _check_sigma_matrix(table: Table, name: str, matrix):
    for i, row in enumerate(matrix):
        for j, v in enumerate(row):
            if v > MAX_MISALIGNMENT:
                raise Invalid(
                    f"{table.child(name)}[{i}][{j}]"
                    if isinstance(table.raw(name), list)
                    else table.child(name),
                    f"must be <= {MAX_MISALIGNMENT:g} (small angles)",
                )
    return matrix


# --- initial errors, aiding, filter
# --------------------------------------------------------------------


def read_lever_arm(imu: Table, fields: dict) -> tuple[float, float, float]:
    lever = imu.triad("lever_arm")
    key = imu.child("lever_arm")
    if math.sqrt(sum(v * v for v in lever)) > MAX_LEVER_ARM:
        raise Invalid(key, f"longer than {MAX_LEVER_ARM:g} m, beyond any hull")
    if (
        any(lever)
        and fields["track"] is None
        and fields["transition"] == 0.0
        and any(s.turn_rate != 0.0 and s.kind != "moored" for s in fields["segments"])
    ):
        raise Invalid(
            key,
            "a lever arm on a turn needs a continuous turn rate (the lever-arm velocity jumps with "
            "it): set motion.transition",
        )
    return lever
