"""[transfer] and [[transfer.slave]]: transfer alignment of slave IMUs from the ship's master INS
(kernels/transfer.py).

The master is the ship's INS as the rest of the scenario defines it (free, damped or aided); it
sends its solution over a link every `1 / rate` seconds. Each slave is an IMU on the deck at a
lever arm from the master, with its own sensor model (the keys of [imu.gyro] / [imu.accel]), a
mounting misalignment drawn per ship and slave, a static flexure and a dynamic deck flexure (a
second-order Gauss-Markov process per axis, engine/physics/flexure.py). Its own strapdown INS starts
from the master's message at t = 0 with the nominal (zero) mounting, and a Kalman filter per slave
(velocity or velocity-plus-attitude matching) estimates its attitude, velocity, biases, mounting
misalignment and, when modelled, the flexure angle and rate."""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import keys as k
from .aiding import rate_interval
from .estimator import _flat
from .imu import ACCEL, GYRO, GRADES, SensorSpec, read_sensor
from .keys import Invalid, Table

MATCHING = ("velocity", "velocity+attitude", "velocity+rate")
MASTERS = ("ins", "perfect")
MAX_SLAVES = 8
MAX_SLAVE_ARM = 500.0  # m, master to slave (a carrier's deck is about 330 m long)
MAX_FLEXURE = math.radians(1.0)  # rad, flexure sigma: beyond it the small-angle model fails
MAX_MOUNTING = math.radians(10.0)  # rad, mounting sigma (the filter is linearised about zero)
KNOT_INTERVAL = 0.02  # s, default flexure knot interval (the link interval where shorter)


@dataclass(frozen=True)
class FlexureSpec:
    """The dynamic deck flexure of one slave: per slave axis sigma (rad) and correlation time (s)
    of the critically damped second-order Gauss-Markov process (engine/physics/flexure.py) and the
    knot interval of its truth (a cubic Hermite through the exact discrete process); the
    sea-driven hull bend about y (engine/physics/hull_flexure.py), its rms in the scenario's sea
    or the hull's bending stiffness; and the filter's model of the flexure (a second-order
    Gauss-Markov process per axis: sigma, natural frequency, damping ratio)."""

    sigma: tuple[float, float, float]
    correlation_time: tuple[float, float, float]
    knot_interval: float
    sea_sigma: float = 0.0
    """rad, rms of the sea-driven bend (0: none, unless bending_stiffness)"""
    bending_stiffness: float = 0.0
    """N m^2, EI of the hull (0: scaled by sea_sigma instead)"""
    model_sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    model_frequency: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """rad/s, w0 of the filter's model"""
    model_damping_ratio: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @property
    def on(self) -> bool:
        """The Gauss-Markov part is on."""
        return any(s > 0.0 for s in self.sigma)

    @property
    def sea_on(self) -> bool:
        return self.sea_sigma > 0.0 or self.bending_stiffness > 0.0

    @property
    def modelled(self) -> bool:
        return any(s > 0.0 for s in self.model_sigma)


@dataclass(frozen=True)
class SlaveSpec:
    name: str
    lever_arm: tuple[float, float, float]
    """m, master to slave, body axes (forward, starboard, down)"""
    gyro: SensorSpec
    accel: SensorSpec
    mounting_sigma: tuple[float, float, float]
    """rad, 1-sigma per axis of the mounting misalignment (a rotation vector drawn per ship)"""
    static_flexure: tuple[float, float, float]
    """rad, fixed deck bend at the slave (a rotation vector after the mounting)"""
    arm_factor: float
    """the slave point moves by arm_factor * (theta x l) under a flexure angle theta"""
    flexure: FlexureSpec
    flexure_states: bool
    """the filter models the flexure angle and rate (6 states)"""


@dataclass(frozen=True)
class TransferSpec:
    matching: str
    interval: float
    """s, between link messages (and filter steps)"""
    every: int
    """updates per link message"""
    master: str
    link_velocity_noise: tuple[float, float, float]
    link_attitude_noise: tuple[float, float, float]
    master_velocity_sigma: tuple[float, float, float]
    master_attitude_sigma: tuple[float, float, float]
    initial_velocity_sigma: tuple[float, float, float]
    slaves: tuple[SlaveSpec, ...]
    master_velocity_correlation_time: float = 0.0
    """s: the master's velocity error is a first-order Gauss-Markov process of this correlation
    time and sigma master_velocity_sigma, 3 filter states (0: white measurement noise)"""

    @property
    def master_states(self) -> bool:
        return self.master_velocity_correlation_time > 0.0 and any(self.master_velocity_sigma)

    @property
    def attitude_matching(self) -> bool:
        return self.matching == "velocity+attitude"

    @property
    def rate_matching(self) -> bool:
        return self.matching == "velocity+rate"

    def measurement_variances(self) -> tuple[tuple, tuple]:
        """What the filter is told of each matching row: the link's noise plus the master's error
        where that is not a state (white, an approximation for an INS error that wanders)."""
        master = (0.0, 0.0, 0.0) if self.master_states else self.master_velocity_sigma
        return (
            tuple(a * a + b * b for a, b in zip(self.link_velocity_noise, master)),
            tuple(
                a * a + b * b for a, b in zip(self.link_attitude_noise, self.master_attitude_sigma)
            ),
        )


FLEXURE = k.table(
    "flexure",
    "the slave's dynamic deck flexure: per slave axis a critically damped second-order "
    "Gauss-Markov angle (theta'' + 2 beta theta' + beta^2 theta = w, beta = 2.146 / tau, the "
    "classical transfer-alignment model; engine/physics/flexure.py); absent or sigma 0: none",
    [
        k.triad("sigma", "angle", "1-sigma of the flexure angle per axis", example="2 arcmin"),
        k.triad(
            "correlation_time",
            "time",
            "tau per axis (the autocorrelation falls to 1/e at tau)",
            example="2 s",
        ),
        k.quantity(
            "knot_interval",
            "time",
            "interval of the flexure truth's knots (exact discrete process values; a cubic "
            "between them); a whole multiple of run.dt dividing the link interval",
            default_text=f"{KNOT_INTERVAL:g} s, or the link interval where shorter",
            example="20 ms",
        ),
        k.quantity(
            "sea_sigma",
            "angle",
            "rms of the sea-driven bend about y in this scenario's [sea]: the hull's quasi-static "
            "vertical bending under the ship's own wave components (a uniform free-free beam, "
            "engine/physics/hull_flexure.py), added to the Gauss-Markov part; needs a [sea] and "
            "the slave on the hull (|x| <= L/2 with the master at imu.lever_arm x from midship)",
            example="2 arcmin",
        ),
        k.number(
            "bending_stiffness",
            "EI of the hull in N m^2 instead of sea_sigma: the bend then follows from the waves "
            "(rho 1025 kg/m^3)",
            default=None,
            example=1.2e14,
        ),
        k.triad(
            "model_sigma",
            "angle",
            "the filter's flexure model: sigma per axis of its second-order Gauss-Markov states "
            "(default: the Gauss-Markov part's; with a sea-driven bend give it)",
            example="2 arcmin",
        ),
        k.triad(
            "model_correlation_time",
            "time",
            "its correlation time, critically damped (w0 = 2.146 / tau; default: the Gauss-Markov "
            "part's)",
            example="2 s",
        ),
        k.triad(
            "model_frequency",
            "frequency",
            "or its natural frequency w0 (with model_damping_ratio; e.g. the sea's peak "
            "encounter frequency for a sea-driven bend)",
            example="0.15 Hz",
        ),
        k.number(
            "model_damping_ratio",
            "its damping ratio zeta with model_frequency (> 0; one number, or three: x, y, z)",
            default=None,
            example=0.3,
        ),
    ],
)
SLAVE = k.tables(
    "slave",
    f"a slave IMU on the deck (at most {MAX_SLAVES})",
    [
        k.string("name", "the slave's name (store group transfer/NAME)", required=True),
        k.triad(
            "lever_arm",
            "length",
            "position from the master IMU in body axes (forward, starboard, down)",
            example="100 m",
        ),
        k.string(
            "grade",
            f"class preset of both triads ({', '.join(GRADES)}), as [imu] grade",
            choices=GRADES,
            example="tactical",
        ),
        k.triad(
            "mounting_sigma",
            "angle",
            "1-sigma per axis of the mounting misalignment, drawn per ship (a rotation vector)",
            example="1 deg",
        ),
        k.triad(
            "static_flexure",
            "angle",
            "fixed deck bend at the slave, after the mounting (part of the misalignment the "
            "filter estimates)",
            example="1 arcmin",
        ),
        k.number(
            "arm_factor",
            "kappa: a flexure angle theta moves the slave point by kappa theta x l (0.5: a "
            "uniformly bent beam of length |l|, whose end turns by theta and deflects by theta l "
            "/ 2; 0: the arm stays rigid)",
            default=0.5,
        ),
        k.string(
            "flexure_states",
            "'on': the filter models the flexure angle and rate (6 states, with the world's "
            "parameters); 'off': 15 states, flexure unmodelled",
            default="on",
            choices=("on", "off"),
        ),
        GYRO,
        ACCEL,
        FLEXURE,
    ],
)
TRANSFER = k.table(
    "transfer",
    "transfer alignment of slave IMUs from the master INS (kernels/transfer.py): each slave's "
    "own INS and Kalman filter, the master's solution sent over a link as the reference",
    [
        k.string(
            "matching",
            "'velocity' (the lever-arm compensated velocity difference), 'velocity+attitude' "
            "(Kain and Cloutier's rapid transfer alignment: the attitude difference as well) or "
            "'velocity+rate' (the slave's body rate against the master's, turned by the "
            "misalignment estimate: its noise is the two gyros' white noise at one update)",
            default="velocity+attitude",
            choices=MATCHING,
        ),
        k.quantity(
            "rate",
            "frequency",
            "link message rate (and filter step); its interval a whole multiple of run.dt "
            "dividing run.output_interval",
            default="10 Hz",
        ),
        k.string(
            "master",
            "'ins': the master's solution (its errors reach the slaves); 'perfect': the truth "
            "of the master point",
            default="ins",
            choices=MASTERS,
        ),
        k.triad(
            "link_velocity_noise",
            "speed",
            "white noise on each sent velocity component (N, E, D)",
            example="0.01 m/s",
        ),
        k.triad(
            "link_attitude_noise",
            "angle",
            "white noise on the sent attitude (a rotation about N, E, D)",
            example="0.1 mrad",
        ),
        k.triad(
            "master_velocity_sigma",
            "speed",
            "the master's velocity error as the filter is told it (added to the link noise as "
            "white measurement noise)",
            example="0.05 m/s",
        ),
        k.quantity(
            "master_velocity_correlation_time",
            "time",
            "> 0: the master's velocity error is a first-order Gauss-Markov process (sigma "
            "master_velocity_sigma, this correlation time), three filter states, instead of "
            "white noise (an aided or damped master's error wanders slowly: as white noise the "
            "slave's filter averages it away and grows overconfident)",
            example="60 s",
        ),
        k.triad(
            "master_attitude_sigma",
            "angle",
            "the master's attitude error as the filter is told it",
            example="10 arcsec",
        ),
        k.triad(
            "initial_velocity_sigma",
            "speed",
            "the slave's initial velocity error beyond the link noise and the modelled flexure "
            "(the master's initial velocity error)",
            example="0.01 m/s",
        ),
        SLAVE,
    ],
)


def _ratios(table: Table, name: str) -> tuple[float, float, float]:
    """A positive plain number, or three (x, y, z)."""
    raw = table.raw(name)
    values = raw if isinstance(raw, list) else [raw]
    if (
        not table.has(name)
        or len(values) not in (1, 3)
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values)
        or not all(math.isfinite(v) and v > 0.0 for v in values)
    ):
        raise Invalid(
            table.child(name), "one positive number or three (x, y, z); model_frequency is given"
        )
    return tuple(float(v) for v in (values * 3 if len(values) == 1 else values))


def _flexure(
    table: Table, fields: dict, interval: float, every: int, dt: float, states: bool
) -> FlexureSpec:
    sigma = table.triad("sigma")
    tau = table.triad("correlation_time")
    key = table.child("correlation_time")
    for a in range(3):
        if sigma[a] > MAX_FLEXURE:
            raise Invalid(
                table.child("sigma"),
                f"{math.degrees(sigma[a]) * 60:.3g} arcmin is beyond the small-angle flexure model "
                f"(at most {math.degrees(MAX_FLEXURE) * 60:g} arcmin)",
            )
        if sigma[a] > 0.0 and not tau[a] > 0.0:
            raise Invalid(key, "missing required key (sigma is set: give its correlation time)")
        if sigma[a] > 0.0 and 2.146 / tau[a] * dt > 0.05:
            raise Invalid(key, f"{tau[a]:g} s is too short for run.dt = {dt:g} s (tau >= 43 dt)")
    knot = table.quantity("knot_interval")
    if knot is None:
        knot = min(KNOT_INTERVAL, interval)
    knot_every = k.multiple(knot, dt)
    if knot_every is None or knot_every < 1 or every % knot_every:
        raise Invalid(
            table.child("knot_interval"),
            f"{knot:g} s must be a whole multiple of run.dt ({dt:g} s) dividing the link "
            f"interval ({interval:g} s)",
        )
    sea_sigma = table.quantity("sea_sigma") or 0.0
    stiffness = table.number("bending_stiffness") or 0.0
    if table.has("sea_sigma") and table.has("bending_stiffness"):
        raise Invalid(table.child("bending_stiffness"), "give sea_sigma or bending_stiffness")
    if sea_sigma > MAX_FLEXURE or sea_sigma < 0.0:
        raise Invalid(
            table.child("sea_sigma"), f"must be in [0, {math.degrees(MAX_FLEXURE) * 60:g} arcmin]"
        )
    if stiffness < 0.0:
        raise Invalid(table.child("bending_stiffness"), "must be > 0 N m^2")
    if (sea_sigma > 0.0 or stiffness > 0.0) and fields.get("sea") is None:
        key = "sea_sigma" if sea_sigma > 0.0 else "bending_stiffness"
        raise Invalid(table.child(key), "a sea-driven bend needs a [sea] table")
    model_sigma = table.triad("model_sigma") if table.has("model_sigma") else sigma
    if max(model_sigma) > MAX_FLEXURE:
        raise Invalid(
            table.child("model_sigma"), f"at most {math.degrees(MAX_FLEXURE) * 60:g} arcmin"
        )
    if table.has("model_frequency"):
        if table.has("model_correlation_time"):
            raise Invalid(
                table.child("model_frequency"), "give model_frequency or model_correlation_time"
            )
        w0 = table.triad("model_frequency")
        zeta3 = _ratios(table, "model_damping_ratio")
    else:
        if table.has("model_damping_ratio"):
            raise Invalid(
                table.child("model_damping_ratio"), "goes with model_frequency (give it too)"
            )
        model_tau = (
            table.triad("model_correlation_time") if table.has("model_correlation_time") else tau
        )
        w0 = tuple(2.146 / t if t > 0.0 else 1.0 for t in model_tau)
        zeta3 = (1.0, 1.0, 1.0)
        for a in range(3):
            if model_sigma[a] > 0.0 and not model_tau[a] > 0.0:
                raise Invalid(
                    table.child("model_correlation_time"),
                    "missing required key (model_sigma is set: give its correlation time or "
                    "model_frequency)",
                )
    for a in range(3):
        if model_sigma[a] > 0.0 and not w0[a] > 0.0:
            raise Invalid(table.child("model_frequency"), "must be > 0")
        if model_sigma[a] > 0.0 and w0[a] * dt > 0.05:
            raise Invalid(table.child("model_frequency"), f"too fast for run.dt = {dt:g} s")
    if (
        states
        and (sea_sigma > 0.0 or stiffness > 0.0)
        and not table.has("model_sigma")
        and not any(sigma)
    ):
        raise Invalid(
            table.child("model_sigma"),
            "missing: the sea-driven bend is not a Gauss-Markov process; give the filter's model "
            "of it (model_sigma with model_frequency and model_damping_ratio), or "
            "flexure_states = 'off'",
        )
    return FlexureSpec(
        sigma, tau, knot_every * dt, sea_sigma, stiffness, model_sigma, tuple(w0), zeta3
    )


def _slave(table: Table, fields: dict, interval: float, every: int) -> SlaveSpec:
    name = table.string("name")
    if not name or not name.replace("_", "").replace("-", "").isalnum() or len(name) > 32:
        raise Invalid(
            table.child("name"), f"{name!r}: letters, digits, '-' and '_' only, at most 32"
        )
    lever = table.triad("lever_arm")
    if math.sqrt(sum(x * x for x in lever)) > MAX_SLAVE_ARM:
        raise Invalid(table.child("lever_arm"), f"longer than {MAX_SLAVE_ARM:g} m")
    grade = table.string("grade")
    h = 0.5 * fields["dt"]
    gyro = read_sensor(table.table("gyro"), "gyro", grade, h)
    accel = read_sensor(table.table("accel"), "accel", grade, h)
    mounting = table.triad("mounting_sigma")
    if max(mounting) > MAX_MOUNTING:
        raise Invalid(
            table.child("mounting_sigma"),
            f"at most {math.degrees(MAX_MOUNTING):g} deg (the filter is linearised about zero)",
        )
    static = table.triad("static_flexure")
    if max(abs(x) for x in static) > MAX_FLEXURE:
        raise Invalid(
            table.child("static_flexure"), f"at most {math.degrees(MAX_FLEXURE) * 60:g} arcmin"
        )
    kappa = table.number("arm_factor")
    if not 0.0 <= kappa <= 1.0:
        raise Invalid(table.child("arm_factor"), f"{kappa:g}: must be in [0, 1]")
    states = table.string("flexure_states") == "on"
    flexure = _flexure(table.table("flexure"), fields, interval, every, fields["dt"], states)
    states = states and flexure.modelled
    if flexure.sea_on:
        half = 0.5 * fields["sea"].ship.length
        x_master = fields["lever_arm"][0]
        for x, key in (
            (x_master, "imu.lever_arm"),
            (x_master + lever[0], table.child("lever_arm")),
        ):
            if abs(x) > half:
                raise Invalid(
                    key,
                    f"x = {x:g} m from midship is off the {2 * half:g} m hull: the sea-driven bend "
                    "needs the master and the slave on it",
                )
    return SlaveSpec(name, lever, gyro, accel, mounting, static, kappa, flexure, states)


def read_transfer(table: Table, fields: dict) -> TransferSpec:
    interval, every = rate_interval(table, "rate", fields["dt"])
    if fields["output_every"] % every:
        raise Invalid(
            table.child("rate"),
            f"its interval {interval:g} s must divide run.output_interval "
            f"({fields['output_interval']:g} s)",
        )
    slaves = tuple(_slave(t, fields, interval, every) for t in table.tables("slave"))
    if not slaves:
        raise Invalid(table.child("slave"), "missing: at least one [[transfer.slave]]")
    if len(slaves) > MAX_SLAVES:
        raise Invalid(table.child("slave"), f"{len(slaves)} slaves: at most {MAX_SLAVES}")
    names = [s.name for s in slaves]
    for j, n in enumerate(names):
        if n in names[:j]:
            raise Invalid(f"{table.child('slave')}[{j}].name", f"{n!r} is given twice")
    spec = TransferSpec(
        table.string("matching"),
        interval,
        every,
        table.string("master"),
        table.triad("link_velocity_noise"),
        table.triad("link_attitude_noise"),
        table.triad("master_velocity_sigma"),
        table.triad("master_attitude_sigma"),
        table.triad("initial_velocity_sigma"),
        slaves,
        k.at_least(
            table.quantity("master_velocity_correlation_time") or 0.0,
            0.0,
            table.child("master_velocity_correlation_time"),
        ),
    )
    r_vel, r_att = spec.measurement_variances()
    if min(r_vel) <= 0.0:
        raise Invalid(
            table.child("link_velocity_noise"),
            "must be > 0 on every axis (with master_velocity_sigma: the filter's measurement "
            "noise)",
        )
    if spec.attitude_matching and min(r_att) <= 0.0:
        raise Invalid(
            table.child("link_attitude_noise"),
            "must be > 0 on every axis for attitude matching (with master_attitude_sigma)",
        )
    return spec


def transfer_warnings(spec: TransferSpec, fields: dict) -> list[tuple[str, str]]:
    """Legal but questionable: slave sensor terms the transfer filter has no states for, and a
    master whose own errors reach the slaves unmodelled."""
    out = []
    for j, slave in enumerate(spec.slaves):
        terms = [
            f"{kind}.{term}"
            for kind, sensor in (("gyro", slave.gyro), ("accel", slave.accel))
            for term in (
                "scale_factor",
                "misalignment",
                "g_sensitivity",
                "scale_factor_asymmetry",
            )
            if hasattr(sensor, term)
            and any(
                v != 0.0
                for part in (getattr(sensor, term), getattr(sensor, term + "_sigma"))
                for v in _flat(part)
            )
        ]
        if terms:
            out.append(
                (
                    f"transfer.slave[{j}]",
                    f"{', '.join(terms)}: not states of the transfer filter: under the ship's "
                    "motion they make errors its sigma does not hold (its NEES above the band)",
                )
            )
    if spec.master == "ins" and not spec.master_states:
        free = fields.get("filter") is None and fields.get("damping") is None
        out.append(
            (
                "transfer.master_velocity_sigma",
                "the master's velocity error is told to the filter as white noise"
                + (" and the master is free inertial: its error grows" if free else "")
                + "; give master_velocity_correlation_time to model it as states",
            )
        )
    return out
