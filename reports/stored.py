"""The stored scenario as the reports read it: frozen dataclasses built once per run from run.json's
`scenario` (engine Scenario.to_dict, SI) and `sweep` entries.

Every field a report page reads is named here, and each default is declared once, as the field's
default: a key the stored dict lacks takes it. A field without a default is required: where the
stored dict lacks it, `scenario_of` raises StoredScenarioError naming the run's run.json and the
key (a renamed field never silently reads a default). Sections the scenario format makes optional
([sea], [initial_error], [filter], [damping], [alignment], [transfer]) are None where absent or
null. A run without motion keys at all (the synthetic runs of bench_report and the tests) has
`motion` None; one with some motion keys must have every required one.

The untouched dict stays in `raw` for the engine's own readers of it
(linear_error.sensors_from_scenario, parameters.draw_outages)."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

from fleetins.engine.store import StoreError

_CACHE = "_fleetins_stored_scenario"
Vec3 = tuple  # three floats (x, y, z or north, east, down)
Mat3 = tuple  # three rows of three floats (row: sensor axis, column: body axis)
ZERO3 = (0.0, 0.0, 0.0)
ZERO33 = (ZERO3, ZERO3, ZERO3)


class StoredScenarioError(StoreError):
    """run.json's scenario lacks a field the reports need, or holds one of the wrong shape."""


@dataclass(frozen=True)
class Sinusoid:
    amplitude: float  # rad or m
    omega: float  # rad/s
    phase: float = 0.0  # rad


@dataclass(frozen=True)
class Segment:
    kind: str
    duration: float  # s
    acceleration: float = 0.0  # m/s^2 along the track
    turn_rate: float = 0.0  # rad/s


@dataclass(frozen=True)
class Motion:
    """Start, mean motion and oscillation of the ships (the scenario's top-level motion keys)."""

    latitude: float  # rad
    longitude: float  # rad
    course: float  # rad
    speed: float  # m/s
    velocity_model: str
    segments: tuple[Segment, ...]
    height: float = 0.0  # m
    course_sigma: float = 0.0  # rad, per-ship dispersion of the course
    position_sigma: float = 0.0  # m, per-ship dispersion of the start
    sway_phase: str = "fixed"  # "random": the oscillation phases are drawn per ship
    roll_mean: float = 0.0  # rad
    pitch_mean: float = 0.0
    yaw_mean: float = 0.0
    roll: tuple[Sinusoid, ...] = ()
    pitch: tuple[Sinusoid, ...] = ()
    yaw: tuple[Sinusoid, ...] = ()
    surge: tuple[Sinusoid, ...] = ()  # m
    sway: tuple[Sinusoid, ...] = ()
    heave: tuple[Sinusoid, ...] = ()
    transition: float = 0.0  # s, smooth joins of the segments
    lever_arm: Vec3 = ZERO3  # m, IMU from the centre of rotation, body axes
    track: dict | None = None  # a spline track (motion.track or waypoints): its points

    @property
    def oscillates(self) -> bool:
        return any(getattr(self, name) for name in OSCILLATIONS)


OSCILLATIONS = ("roll", "pitch", "yaw", "surge", "sway", "heave")


@dataclass(frozen=True)
class Triad:
    """One sensor triad's error terms (engine SensorSpec), SI per axis."""

    bias: Vec3
    bias_sigma: Vec3
    scale_factor: Vec3
    scale_factor_sigma: Vec3
    noise_density: Vec3
    bias_instability: Vec3 = ZERO3
    bias_correlation_time: Vec3 = ZERO3
    bias_instability_start: str = "stationary"
    random_walk: Vec3 = ZERO3
    scale_factor_asymmetry: Vec3 = ZERO3
    scale_factor_asymmetry_sigma: Vec3 = ZERO3
    misalignment: Mat3 = ZERO33
    misalignment_sigma: Mat3 = ZERO33
    resolution: Vec3 = ZERO3
    g_sensitivity: Mat3 = ZERO33
    g_sensitivity_sigma: Mat3 = ZERO33
    grade: str = ""  # the preset that filled the terms the table left out ("" for none)


@dataclass(frozen=True)
class SeaShip:
    length: float  # m
    beam: float
    draft: float
    gm: float
    roll_damping: float
    roll_period: float  # s


@dataclass(frozen=True)
class Sea:
    """The [sea] table (engine.physics.sea.SeaSpec)."""

    spectrum: str
    hs: float  # m, significant wave height
    tp: float  # s, peak period
    relative_heading: float  # rad, wave direction from the bow
    components: int
    ship: SeaShip
    gamma: float = 3.3
    spreading: str = "none"
    speed: float = 0.0
    phases: str = "per-ship"  # "fleet": every ship takes ship 0's phases


@dataclass(frozen=True)
class InitialError:
    attitude: Vec3  # rad, phi about north, east, down (1 sigma)
    velocity: Vec3  # m/s
    position: Vec3  # m


@dataclass(frozen=True)
class Outage:
    start: float  # s (the envelope of every ship's window where drawn)
    stop: float
    start_within: tuple[float, ...] | None = None
    duration: float = 0.0
    duration_within: tuple[float, ...] | None = None

    @property
    def drawn(self) -> bool:
        return self.start_within is not None or self.duration_within is not None


@dataclass(frozen=True)
class Aiding:
    kind: str  # gnss, log, dvl, depth, heading
    start: float  # s
    stop: float
    interval: float = 0.0  # s between fixes
    outages: tuple[Outage, ...] = ()
    scale_factor_sigma: float = 0.0
    misalignment_sigma: float = 0.0  # rad
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def velocity(self) -> bool:
        return self.kind in ("log", "dvl")


@dataclass(frozen=True)
class Filter:
    """The [filter] keys the pages read (engine FilterSpec)."""

    states: int
    gyro_bias_drift: Vec3 = ZERO3  # assumed rate random walk, rad/s/sqrt(s)
    accel_bias_drift: Vec3 = ZERO3  # m/s^2/sqrt(s)
    scale_factor_states: tuple[str, ...] = ()


@dataclass(frozen=True)
class Alignment:
    duration: float  # s, end of the fine alignment
    coarse: float = 0.0


@dataclass(frozen=True)
class Damping:
    horizontal: bool
    vertical: bool = False


@dataclass(frozen=True)
class TransferFlexure:
    """A slave's dynamic deck flexure (engine FlexureSpec): the world's Gauss-Markov part and
    sea-driven bend, and the filter's own model of it. Runs from before the sea-driven bend and the
    filter's own model lack those keys: no bend, and a model that is the Gauss-Markov part
    (critically damped, w0 = 2.146 / tau), as the filter then had."""

    sigma: Vec3  # rad, the Gauss-Markov part per slave axis
    correlation_time: Vec3  # s
    sea_sigma: float = 0.0  # rad rms, the sea-driven bend about y (0: none, unless the stiffness)
    bending_stiffness: float = 0.0  # N m^2, the hull's EI instead of sea_sigma (0: none)
    model_sigma: Vec3 | None = None  # rad, the filter's model per axis (None: sigma)
    model_frequency: Vec3 | None = None  # rad/s, its w0 (None: 2.146 / correlation_time)
    model_damping_ratio: Vec3 | None = None  # its zeta (None: 1, critically damped)

    @property
    def gauss_markov(self) -> bool:
        return any(s > 0.0 for s in self.sigma)

    @property
    def sea(self) -> bool:
        return self.sea_sigma > 0.0 or self.bending_stiffness > 0.0

    def model(self) -> tuple[Vec3, Vec3, Vec3]:
        """The filter's flexure model per axis: sigma (rad), w0 (rad/s), zeta."""
        sigma = self.model_sigma if self.model_sigma is not None else self.sigma
        w0 = self.model_frequency
        if w0 is None:
            w0 = tuple(2.146 / t if t > 0.0 else 1.0 for t in self.correlation_time)
        zeta = self.model_damping_ratio if self.model_damping_ratio is not None else (1.0,) * 3
        return tuple(sigma), tuple(w0), tuple(zeta)


@dataclass(frozen=True)
class TransferSlave:
    """One [[transfer.slave]] (engine SlaveSpec)."""

    name: str
    lever_arm: Vec3  # m, master to slave, body axes
    mounting_sigma: Vec3  # rad, drawn per ship
    flexure_states: bool  # the filter models the flexure (6 states)
    static_flexure: Vec3 = ZERO3  # rad
    flexure: TransferFlexure | None = None
    gyro: Triad | None = None
    accel: Triad | None = None


@dataclass(frozen=True)
class Transfer:
    """The [transfer] table (engine TransferSpec)."""

    matching: str  # "velocity", "velocity+attitude" or "velocity+rate"
    interval: float  # s between link messages
    master: str  # "ins" or "perfect"
    slaves: tuple[TransferSlave, ...]
    link_velocity_noise: Vec3 = ZERO3  # m/s
    link_attitude_noise: Vec3 = ZERO3  # rad
    master_velocity_sigma: Vec3 = ZERO3  # m/s, the master's error as the filter is told it
    master_attitude_sigma: Vec3 = ZERO3  # rad
    master_velocity_correlation_time: float = 0.0  # s; > 0: the master's velocity error as states
    initial_velocity_sigma: Vec3 = ZERO3  # m/s

    @property
    def master_states(self) -> bool:
        """The master's velocity error is 3 first-order Gauss-Markov filter states (engine
        TransferSpec.master_states); otherwise white measurement noise."""
        return self.master_velocity_correlation_time > 0.0 and any(self.master_velocity_sigma)


@dataclass(frozen=True)
class StoredScenario:
    name: str
    seed: int  # the scenario's (run.json's own `seed` where the dict has none: synthetic runs)
    duration: float  # s (likewise run.json's own `duration`)
    description: str = ""
    vertical_channel: str = "truth"
    motion: Motion | None = None
    gyro: Triad | None = None
    accel: Triad | None = None
    sea: Sea | None = None
    initial_error: InitialError | None = None
    aiding: tuple[Aiding, ...] = ()
    filter: Filter | None = None
    alignment: Alignment | None = None
    damping: Damping | None = None
    transfer: Transfer | None = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def dispersed(self) -> bool:
        m = self.motion
        return m is not None and bool(m.course_sigma or m.position_sigma)

    @property
    def per_ship_motion(self) -> str:
        """Why the ships' trajectories differ from ship 0's ("" where they all follow it)."""
        reasons = []
        if self.motion is not None and self.motion.sway_phase == "random":
            reasons.append("oscillation phases drawn per ship")
        if self.sea is not None and self.sea.phases != "fleet":
            reasons.append("wave phases drawn per ship ([sea])")
        if self.dispersed:
            reasons.append("dispersed starts")
        return "; ".join(reasons)


@dataclass(frozen=True)
class StoredSweep:
    keys: tuple[str, ...]
    labels: tuple[str, ...]
    ships_per_value: int
    ranges: tuple[tuple[int, ...], ...]
    numeric: tuple[float, ...] | None = None
    scenarios: tuple[StoredScenario, ...] = ()

    @property
    def keys_text(self) -> str:
        return " + ".join(self.keys)


SECTIONS = {"motion": Motion}  # built from the top-level dict itself, not from one key of it


class _Reader:
    """Builds the dataclasses above from nested dicts, naming the run.json key of any fault."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, words: str):
        return StoredScenarioError(f"{self.where}: {key}: {words}")

    def build(self, cls, data, key: str):
        if not isinstance(data, dict):
            raise self.fail(key, f"expected a table, found {type(data).__name__}")
        kwargs = {}
        for f in dataclasses.fields(cls):
            name, path = f.name, f"{key}.{f.name}"
            if name == "raw":
                kwargs[name] = data
                continue
            if name in SECTIONS:
                section = SECTIONS[name]
                if any(g.name in data for g in dataclasses.fields(section)):
                    kwargs[name] = self.build(section, data, key)
                continue
            if name not in data:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    raise self.fail(path, "missing from the stored scenario")
                continue
            kwargs[name] = self.value(f.type, data[name], path)
        return cls(**kwargs)

    def value(self, kind: str, value, path: str):
        optional = kind.endswith(" | None")
        kind = kind.removesuffix(" | None")
        if value is None:
            if optional:
                return None
            raise self.fail(path, "null where a value is needed")
        try:
            if kind in CLASSES:
                return self.build(CLASSES[kind], value, path)
            item = re.fullmatch(r"tuple\[(\w+), \.\.\.\]", kind)
            if item:
                return tuple(
                    self.value(item.group(1), v, f"{path}[{i}]") for i, v in enumerate(value)
                )
            if kind in ("Vec3", "tuple"):
                return tuple(float(v) for v in value)
            if kind == "Mat3":
                return tuple(tuple(float(v) for v in row) for row in value)
            if kind == "dict":
                if not isinstance(value, dict):
                    raise TypeError
                return value
            return {"float": float, "int": int, "str": str, "bool": bool}[kind](value)
        except (TypeError, ValueError):
            raise self.fail(path, f"cannot be read as {kind}: {value!r}") from None


CLASSES = {
    c.__name__: c
    for c in (
        Sinusoid,
        Segment,
        Triad,
        SeaShip,
        Sea,
        InitialError,
        Outage,
        Aiding,
        Filter,
        Alignment,
        Damping,
        TransferFlexure,
        TransferSlave,
        Transfer,
        StoredScenario,
    )
}


def from_meta(meta: dict, run_json: str = "run.json") -> tuple[StoredScenario, StoredSweep | None]:
    """The typed scenario and sweep of one run's metadata (run.json)."""
    reader = _Reader(run_json)
    data = meta.get("scenario")
    if not isinstance(data, dict):
        raise reader.fail("scenario", "missing from run.json (not a fleetins run?)")
    data = {**{k: meta[k] for k in ("seed", "duration") if k in meta}, **data}
    scenario = reader.build(StoredScenario, data, "scenario")
    sweep = meta.get("sweep")
    if sweep is None:
        return scenario, None
    if not isinstance(sweep, dict):
        raise reader.fail("sweep", "expected a table")
    for key in ("keys", "labels", "ships_per_value", "ranges"):
        if key not in sweep:
            raise reader.fail(f"sweep.{key}", "missing from the stored sweep")
    blocks = sweep.get("scenarios") or ()
    return scenario, StoredSweep(
        keys=tuple(map(str, sweep["keys"])),
        labels=tuple(map(str, sweep["labels"])),
        ships_per_value=int(sweep["ships_per_value"]),
        ranges=tuple(tuple(int(v) for v in r) for r in sweep["ranges"]),
        numeric=None if sweep.get("numeric") is None else tuple(map(float, sweep["numeric"])),
        scenarios=tuple(
            reader.build(StoredScenario, {**data, **block}, f"sweep.scenarios[{i}]")
            for i, block in enumerate(blocks)
        ),
    )


def _cached(run) -> tuple[StoredScenario, StoredSweep | None]:
    cache = getattr(run, "__dict__", None)
    if cache is not None and _CACHE in cache:
        return cache[_CACHE]
    path = getattr(run, "path", None)
    where = str(Path(path) / "run.json") if path is not None else "run.json"
    built = from_meta(run.meta, where)
    if cache is not None:
        cache[_CACHE] = built
    return built


def scenario_of(run) -> StoredScenario:
    """The run's typed scenario, built on first use and kept with the run."""
    return _cached(run)[0]


def sweep_of(run) -> StoredSweep | None:
    """The run's typed sweep (None for a run without one)."""
    return _cached(run)[1]
