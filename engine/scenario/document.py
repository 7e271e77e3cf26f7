"""The scenario document: its tables (``ROOT``, the declaration the reader and the reference walk),
the ``Scenario`` it parses into, and the order in which the tables are read (a table's checks may
need the values of the tables before it: the motion needs the timing, the sensors the motion)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from . import keys as k
from .aiding import AIDING, Aiding
from .damping import DAMPING, DampingSpec
from .estimator import FILTER, FilterSpec, InitialError
from .fleet import FLEET, INITIAL, check_dispersion, read_fleet, read_initial
from .imu import IMU, SensorSpec, read_lever_arm, read_sensor
from .keys import Table
from .motion import MOTION, Segment, read_segments, read_transition, read_velocity_model
from .navigation import ALIGNMENT, INITIAL_ERROR, Alignment, read_navigation
from .oscillation import OSCILLATION, Sinusoid, read_oscillation
from .overrides import Overrides, with_overrides
from .run import RUN, read_run
from .sea import SEA, read_sea
from .sweep import SWEEP, Sweep
from .track import Track, read_track
from .transfer import TRANSFER, TransferSpec, read_transfer, transfer_warnings

ROOT = k.table(
    "",
    "a scenario file",
    [
        RUN,
        FLEET,
        INITIAL,
        MOTION,
        OSCILLATION,
        SEA,
        IMU,
        INITIAL_ERROR,
        AIDING,
        FILTER,
        ALIGNMENT,
        DAMPING,
        TRANSFER,
        SWEEP,
    ],
)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units: every table's values as flat fields (``sc.dt``,
    ``sc.ships``, ``sc.gyro``, ``sc.aiding``...), the source text and where it came from."""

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
    sweep: Sweep | None = None
    """a [sweep]: the fields above are then those of its first value, and `sweep.scenarios`
    holds every value's"""
    transition: float = 0.0
    """s, smooth joins of the segments (0: steps)"""
    track: Track | None = None
    lever_arm: tuple[float, float, float] = k.ZERO3
    """m, IMU from the centre of rotation, body"""
    sea: Any = None
    """engine.physics.sea.SeaSpec of the [sea] table, or None"""
    initial_error: InitialError | None = None
    aiding: tuple[Aiding, ...] = ()
    filter: FilterSpec | None = None
    alignment: Alignment | None = None
    damping: DampingSpec | None = None
    transfer: TransferSpec | None = None
    """[transfer]: slave IMUs aligned from this INS (kernels/transfer.py)"""
    warnings: tuple[tuple[str, str], ...] = ()
    """(key, message): legal but questionable (one stderr line each)"""

    def with_overrides(self, *, ships=None, seed=None, duration=None) -> Scenario:
        """Copy with command-line style overrides, validated like the file values."""
        return with_overrides(self, ships=ships, seed=seed, duration=duration)

    @property
    def aided(self) -> bool:
        """True when a Kalman filter runs (kernels/estimator.py): the aided kernels instead of the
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
            f.name: k.plain(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in ("text", "sweep")
        }
        if self.sweep is not None:
            out["sweep"] = self.sweep.summary()
        return out


def parse_fields(root: Table, path: str, overrides: Overrides) -> dict[str, Any]:
    """The Scenario fields of a root table (the file's tables), read in dependency order."""
    fields = read_run(root.table("run"), path, overrides.duration)
    fields.update(read_fleet(root.table("fleet"), overrides.ships, overrides.seed))
    initial = root.table("initial")
    motion = root.table("motion")
    on_track = motion.has("track") or motion.has("waypoint")
    fields.update(read_initial(initial, on_track))
    check_dispersion(fields, root.table("fleet"))
    fields["velocity_model"] = read_velocity_model(motion)
    fields["segments"], segment_keys = read_segments(
        motion, fields["dt"], fields["speed"], fields["course"]
    )
    fields["transition"] = read_transition(motion, fields, segment_keys)
    fields["track"] = read_track(motion, path, fields, root.table("fleet"))
    fields.update(read_oscillation(root.table("oscillation"), fields["dt"], fields["height"]))
    if root.has("sea"):
        fields["sea"] = read_sea(root.table("sea"), fields)
    imu = root.table("imu")
    fields["lever_arm"] = read_lever_arm(imu, fields)
    grade = imu.string("grade")
    h = 0.5 * fields["dt"]
    fields["gyro"] = read_sensor(imu.table("gyro"), "gyro", grade, h)
    fields["accel"] = read_sensor(imu.table("accel"), "accel", grade, h)
    duration_key = "--duration" if overrides.duration is not None else "run.duration"
    fields.update(read_navigation(root, fields, duration_key))
    if root.has("transfer"):
        fields["transfer"] = read_transfer(root.table("transfer"), fields)
        fields["warnings"] = tuple(fields.get("warnings", ())) + tuple(
            transfer_warnings(fields["transfer"], fields)
        )
    return fields
