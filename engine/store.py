"""The run store: one directory per run, owned by one writer at a time, that proves its own
integrity.

Layout::

    RUN_DIR/run.json             scenario, seed, versions, device, dt, epochs, shard plan,
                                 completion, checksums of the arrays written at creation (t,
                                 profile)
    RUN_DIR/.fleetins.lock       the run's lock: a `run` or `run --resume` holds it (flock) for its
                                 whole life
    RUN_DIR/data.zarr/           Zarr v3 group (consolidated metadata once the run is complete)
        t                        (epoch,) output times, s: the epoch coordinate
        error/<channel>          (ship, epoch) float64, solution minus truth
        truth/<channel>          (ship, epoch) float64
        nav/<channel>            (ship, epoch) float64
        sensors/<name>           (ship, axis) float64, the sensor constants each ship drew (SI);
                                 with the full sensor model also the terms it uses: <s>_asymmetry
                                 (ship, axis), <s>_misalignment, gyro_g_sensitivity (ship, axis,
                                 input_axis), <s>_gm_start
        imu/dtheta, imu/dv       (recorded_ship, sample, axis) full-rate measured sub-sample
                                 increments (rad, m/s)
        imu/dtheta_true, dv_true the same ships' error-free increments
        profile/<name>           (profile_sample[, component]) truth profile of ship 0 at a fine
                                 interval
        sweep_profile/<name>     a sweep only: (sweep_value, profile_sample[, component]) the same
                                 of each value's first ship (run.json `sweep`: keys, values, ship
                                 ranges, each value's scenario)
    RUN_DIR/shards/NNNNNN.done   one marker per completed shard, created atomically, holding the
                                 size and CRC-32 of every chunk file the shard wrote

Every array has named dimensions and `units`/`long_name` attributes, so `xarray.open_zarr(RUN_DIR /
"data.zarr")` (or `xarray.open_datatree(..., engine="zarr")` for every group) reads a run.

Ownership: a run is created only in a new or empty directory (never over files the engine did not
make); the lock refuses a second writer. Arrays are chunked (shard_ships, epoch_chunk) so that every
shard writes its own chunks and no two writers ever touch one chunk. Every file is replaced
atomically (Zarr's local store writes a temporary and renames it; `run.json`, markers and the
engine's other files go through `atomic_file`).

Integrity: nothing the store says about itself is trusted before it verifies. run.json carries a
`run_id` and the SHA-256 of its own canonical JSON (`description_sha256`); every marker carries the
run's id, its shard and ship range, the size and CRC-32 of every chunk the shard wrote, and the
SHA-256 of all that. A run.json that does not match its checksum is damage of the run's description,
named with the file, and cannot be repaired (it is what every other check trusts); a marker that
does not match its checksum, lacks one, belongs to another run or holds no chunk list is damage of
its shard, named with the file, and `--repair` recomputes that shard. Sizes read from run.json are
checked against limits (MAX_SHIPS, MAX_SHARDS, MAX_CHUNKS) and against each other and the arrays'
metadata before anything is allocated from them.

A shard counts as computed only once its marker exists and verifies (`check_store`): cheaply (the
descriptions, and every listed chunk present as a regular file with its size) whenever a run is
loaded, in full (CRC-32 of every chunk) on `--resume`, `--repair` and `report`; `load_run` then
checks the CRC-32 of every chunk a read touches before it decodes it (`verify="quick"`, the
default). A missing or damaged chunk is storage damage, reported with the shard that wrote it
(`fleetins run --resume RUN --repair` recomputes just those shards, bit-identically), never as a
diverged ship. Unwritten cells read back as NaN and `load_run` refuses a run whose shards are not
all marked unless asked for a partial view.

Runs of the release before these checksums (run.json without `description_sha256` and without
`run_id`, markers without their own checksum) are still read: their run.json is verified by
recomputation instead (its ships, seed, dt, duration, output interval, steps and epochs must be
what its own stored scenario text and overrides give, and the stored `t` must be the epochs times
the output interval), their markers must list every chunk of their shard with its CRC-32, and a
marker without a chunk list is damage. `--resume` and `--repair` of such a run sign it, once every
chunk has verified, so that it is checked like a new run from then on.

The run directory is held by a file descriptor while a writer has it open (`RunWriter.io_dir`,
/proc/self/fd/N): a rename of the directory or a re-pointed symlink mid-run changes nothing of
where the run writes, and nothing is ever created at the old path; a run is created only below the
directory that the caller resolved (`RunWriter.create(..., base=...)`), refused if that vanished.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import itertools
import json
import math
import os
import signal
import socket
import stat
import tempfile
import threading
import time
import uuid
import warnings
import zlib
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numcodecs
import numpy as np
import zarr

from .physics.channels import (
    CHANNEL_UNITS,
    aided_channels,
    epoch_channels,
    aided_group_channels,
    GROUP_CHANNELS,
    OUTPUT_CHANNELS,
)

FORMAT = "fleetins-run/1"
SENSOR_FIELDS = ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale")
IMU_ARRAYS = (("dtheta", "rad"), ("dv", "m/s"), ("dtheta_true", "rad"), ("dv_true", "m/s"))
SENSOR_UNITS = {"gyro_bias": "rad/s", "gyro_scale": "1", "accel_bias": "m/s^2", "accel_scale": "1"}
SENSOR_LONG_NAMES = {
    "gyro_bias": "gyro bias drawn per ship",
    "gyro_scale": "gyro scale-factor error drawn per ship",
    "accel_bias": "accelerometer bias drawn per ship",
    "accel_scale": "accelerometer scale-factor error drawn per ship",
}
IMU_LONG_NAMES = {
    "dtheta": "measured angle increment per sub-sample",
    "dv": "measured velocity increment per sub-sample",
    "dtheta_true": "error-free angle increment per sub-sample",
    "dv_true": "error-free velocity increment per sub-sample",
}
PROFILE_ATTRS = {  # name: (units, long name, component dimension or None)
    "t": ("s", "time of the truth profile sample", None),
    "lat": ("rad", "true latitude of ship 0", None),
    "lon": ("rad", "true longitude of ship 0", None),
    "h": ("m", "true height of ship 0", None),
    "vel_ned": ("m/s", "true velocity of ship 0, north east down", "ned"),
    "quat": ("1", "true attitude quaternion of ship 0 (body to NED; x, y, z, w)", "quat"),
    "f_b": ("m/s^2", "true specific force of ship 0, body axes", "axis"),
    "omega_ib_b": ("rad/s", "true inertial body rate of ship 0, body axes", "axis"),
}
LONG_NAMES = {(c.group, c.name): c.long_name for c in OUTPUT_CHANNELS}
LOCK_NAME = ".fleetins.lock"
CREATING_NAME = ".fleetins-creating"
ENGINE_ENTRIES = (
    "data.zarr",
    "shards",
    CREATING_NAME,
)  # what an interrupted creation may leave behind
IMU_CHUNK = 1 << 18
T_CHUNK = 1 << 20
PROFILE_CHUNK = 1 << 16
REQUIRED_META = {"ships": int, "epochs": int, "shard_ships": int, "epoch_chunk": int, "shards": int}
# a shard is one task, one marker and one store region; beyond this, raise shard_ships
MAX_SHARDS = 100_000
MAX_SHIPS = 2**31 - 1  # engine.scenario.MAX_SHIPS: a ship id is a 32-bit counter of the RNG
MAX_CHUNKS = 50_000_000  # chunk files of one run: beyond this run.json is not one the engine wrote
DIGEST_KEY = "description_sha256"  # run.json's and each marker's checksum of itself
# what belongs to a run inside its directory: nothing else may be written there
RUN_TREE = ("data.zarr", "shards", "run.json", LOCK_NAME, CREATING_NAME)


class StoreError(Exception):
    """A run directory that is missing, foreign, locked, incomplete or inconsistent."""


class DescriptionDamage(StoreError):
    """run.json does not verify: the description every other check trusts is damaged or edited, so
    nothing of the run is read and nothing is repaired from it."""


class StoreDamage(StoreError):
    """Storage damage: chunks, markers or metadata that do not match what the run wrote."""

    def __init__(self, run_dir, damage: "Damage"):
        self.run_dir, self.damage = Path(run_dir), damage
        super().__init__(damage.message(run_dir))


# ------------------------------------------------------------------------------------- atomic files
def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_file(path, mode: str = "wb"):
    """A temporary file beside `path`, yielded open in `mode` ("wb" or "w"; text is UTF-8); on
    success it is flushed, fsynced and renamed over `path`, so a reader (or a crash, or a full disk)
    sees the old file or the whole new one, never a torn one. On any error the temporary is removed
    and `path` is untouched."""
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_file: mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, _FILE_MODE)
        with os.fdopen(
            fd, mode, **({"encoding": "utf-8", "newline": ""} if mode == "w" else {})
        ) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if (
            exc.filename is None
        ):  # a failed write or fsync names no file: name the one being written
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path, text: str) -> None:
    with atomic_file(path, "w") as f:
        f.write(text)


def atomic_write_bytes(path, data: bytes) -> None:
    with atomic_file(path, "wb") as f:
        f.write(data)


# --------------------------------------------------------------------------------------------------
# lock
class RunLock:
    """Exclusive lock of a run directory (flock on RUN_DIR/.fleetins.lock), held for a run's life.
    Refuses a second writer at once with one line; a crashed writer's lock goes with its process."""

    def __init__(self, run_dir, shown=None):
        self.run_dir = Path(run_dir)
        self.shown = Path(shown) if shown is not None else self.run_dir  # named in messages
        self.path = self.run_dir / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> "RunLock":
        for _ in range(5):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _lock_holder(fd)
                os.close(fd)
                raise StoreError(
                    f"{self.shown}: another fleetins process{holder} is writing this run "
                    "(a run owns its directory); wait for it to end, or use another --out"
                ) from None
            except BaseException:
                os.close(fd)
                raise
            # the file may have been removed between open and flock (a failed creation cleaning up)
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                info = json.dumps(
                    {
                        "pid": os.getpid(),
                        "host": socket.gethostname(),
                        "since": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                    }
                ).encode()
                os.ftruncate(fd, 0)
                os.pwrite(fd, info + b"\n", 0)
                self.fd = fd
                return self
            os.close(fd)
        raise StoreError(
            f"{self.shown / LOCK_NAME}: cannot take the run lock (the lock file keeps changing)"
        )

    def release(self, *, remove: bool = False) -> None:
        if self.fd is None:
            return
        if remove:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None

    @property
    def held(self) -> bool:
        return self.fd is not None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def _lock_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        return f" (pid {int(info['pid'])} on {info['host']}, since {info['since']})"
    except (OSError, ValueError, KeyError, TypeError):
        return ""


# ----------------------------------------------------------------------------------------------
# run.json
def description_digest(obj: dict) -> str:
    """SHA-256 of a run description (run.json or a marker) without its own checksum key, over its
    canonical JSON (sorted keys, no whitespace): what `json.loads` gives back of a written file
    dumps to the same text, so the digest survives the round trip bit for bit."""
    body = {k: v for k, v in obj.items() if k != DIGEST_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def signed(obj: dict) -> dict:
    """`obj` with its description checksum."""
    out = {k: v for k, v in obj.items() if k != DIGEST_KEY}
    out[DIGEST_KEY] = description_digest(out)
    return out


def _verifies(obj: dict) -> bool:
    return isinstance(obj.get(DIGEST_KEY), str) and obj[DIGEST_KEY] == description_digest(obj)


def is_legacy(meta: dict) -> bool:
    """A run of the release before description checksums (verified by recomputation instead)."""
    return DIGEST_KEY not in meta and "run_id" not in meta


def read_meta(run_dir) -> dict:
    """run.json, verified: its checksum (a run of the release before checksums has none and is
    verified by recomputation in `check_store`), the keys every reader sizes things by, their
    limits and their agreement with each other. Raises StoreError naming the file."""
    path = Path(run_dir) / "run.json"
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise StoreError(f"{run_dir}: not a fleetins run (no run.json)") from None
    except NotADirectoryError:
        raise StoreError(f"{run_dir}: not a directory (no run.json)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise StoreError(f"{path}: unreadable run metadata ({exc})") from None
    if not isinstance(meta, dict):
        raise StoreError(
            f"{path}: unreadable run metadata (a JSON object expected, got {type(meta).__name__})"
        )
    if meta.get("format") != FORMAT:
        raise StoreError(f"{path}: format {meta.get('format')!r} is not {FORMAT!r}")
    if DIGEST_KEY in meta:
        if not _verifies(meta):
            raise DescriptionDamage(
                f"{path}: damaged run description: its content does not match its checksum "
                f"({DIGEST_KEY}; edited or corrupted), so nothing of this run can be trusted and "
                "it cannot be repaired; run the scenario again"
            )
    elif "run_id" in meta:
        raise DescriptionDamage(
            f"{path}: damaged run description: it has a run_id but no {DIGEST_KEY} (its checksum "
            "was removed); nothing of this run can be trusted"
        )
    for key, kind in REQUIRED_META.items():
        value = meta.get(key)
        if value is None:
            raise StoreError(f"{path}: damaged run metadata: missing key {key!r}")
        if (
            isinstance(value, bool)
            or not isinstance(value, kind)
            or value < 0
            or (key != "epochs" and value == 0)
        ):
            raise StoreError(
                f"{path}: damaged run metadata: {key} = {value!r} is not a positive integer"
            )
    ships, shard_ships = meta["ships"], meta["shard_ships"]
    if ships > MAX_SHIPS:
        raise StoreError(
            f"{path}: damaged run metadata: ships = {ships} is beyond the limit of {MAX_SHIPS}"
        )
    if meta["shards"] > MAX_SHARDS or meta["shards"] != -(-ships // shard_ships):
        raise StoreError(
            f"{path}: damaged run metadata: shards = {meta['shards']} does not match ships = "
            f"{ships} in shards of {shard_ships} (at most {MAX_SHARDS} shards)"
        )
    epochs, epoch_chunk = meta["epochs"], meta["epoch_chunk"]
    rows, cols = min(shard_ships, ships), max(1, min(epoch_chunk, epochs))
    grid = -(-ships // rows) * -(-max(epochs, 1) // cols)
    if grid > MAX_CHUNKS:
        raise StoreError(
            f"{path}: damaged run metadata: {ships} ships x {epochs} epochs in chunks of "
            f"{rows} x {cols} make {grid} chunk files per channel (at most {MAX_CHUNKS})"
        )
    record = meta.get("record_imu", [])
    if not isinstance(record, list) or any(
        isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < ships for s in record
    ):
        raise StoreError(f"{path}: damaged run metadata: record_imu = {record!r}")
    for key in ("profile_shapes", "sensor_terms", "sweep_profile_shapes"):
        problem = _shape_problem(meta.get(key) or {}, key == "sensor_terms")
        if problem:
            raise StoreError(f"{path}: damaged run metadata: {key}: {problem}")
    samples = meta.get("imu_samples", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or not 0 <= samples < 2**48:
        raise StoreError(f"{path}: damaged run metadata: imu_samples = {samples!r}")
    problem = _transfer_problem(meta)
    if problem:
        raise StoreError(f"{path}: damaged run metadata: {problem}")
    return meta


TRANSFER_LINK_COLUMNS = (
    "lat_rad",
    "lon_rad",
    "h_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "q_x",
    "q_y",
    "q_z",
    "q_w",
    "w_ib_x_rad_s",
    "w_ib_y_rad_s",
    "w_ib_z_rad_s",
)  # one master message (kernels/fleet.py LINK_*): position, NED velocity, C_b^n, body rate
TRANSFER_FLEXURE_ARRAYS = (("flexure_angle", "rad"), ("flexure_rate", "rad/s"))
MAX_SLAVES = 8


def transfer_record_specs(meta: dict, record: list, samples: int, every: int) -> list:
    """The recorded ships' transfer-alignment data: the master's messages transfer/link/message
    [recorded ship, message, 13] (message 0 the start at t = 0, then one every `every` updates),
    and per slave its measured and true increments transfer/NAME/imu/... and its true flexure at
    the end of every update transfer/NAME/imu/flexure_angle, flexure_rate."""
    steps = samples // 2
    messages = steps // every + 1
    specs = [
        ArraySpec(
            "transfer/link/message",
            (len(record), messages, len(TRANSFER_LINK_COLUMNS)),
            (1, min(messages, IMU_CHUNK), len(TRANSFER_LINK_COLUMNS)),
            ("recorded_ship", "message", "component"),
            {
                "units": "see columns",
                "long_name": "the master's link messages to its slaves",
                "columns": list(TRANSFER_LINK_COLUMNS),
                "ships": record,
                "every_updates": every,
            },
        )
    ]
    for slave in meta["transfer"]:
        base = f"transfer/{slave['name']}/imu"
        for name, units in IMU_ARRAYS:
            specs.append(
                ArraySpec(
                    f"{base}/{name}",
                    (len(record), samples, 3),
                    (1, min(samples, IMU_CHUNK), 3),
                    ("recorded_ship", "sample", "axis"),
                    {"units": units, "long_name": "slave " + IMU_LONG_NAMES[name], "ships": record},
                )
            )
        for name, units in TRANSFER_FLEXURE_ARRAYS:
            specs.append(
                ArraySpec(
                    f"{base}/{name}",
                    (len(record), steps, 3),
                    (1, min(steps, IMU_CHUNK), 3),
                    ("recorded_ship", "update", "axis"),
                    {
                        "units": units,
                        "long_name": f"true dynamic deck {name.replace('_', ' ')} at the end of "
                        "each update (slave axes)",
                        "ships": record,
                    },
                )
            )
    return specs


def _transfer_problem(meta: dict) -> str | None:
    """run.json's transfer entries that no run writes."""
    slaves = meta.get("transfer")
    if slaves is not None:
        if not isinstance(slaves, list) or not 1 <= len(slaves) <= MAX_SLAVES:
            return f"transfer = {slaves!r}"
        for sl in slaves:
            name = sl.get("name") if isinstance(sl, dict) else None
            if (
                not isinstance(name, str)
                or not 0 < len(name) <= 32
                or not name.replace("_", "").replace("-", "").isalnum()
                or not isinstance(sl.get("flexure_states"), bool)
                or not isinstance(sl.get("master_states", False), bool)
                or not set(sl) <= {"name", "flexure_states", "master_states"}
            ):
                return f"transfer = {slaves!r}"
    every = meta.get("transfer_link_every", 0)
    if isinstance(every, bool) or not isinstance(every, int) or not 0 <= every < 2**32:
        return f"transfer_link_every = {every!r}"
    return None


def _shape_problem(shapes, with_units: bool) -> str | None:
    """A run.json table of array shapes that no run writes (not a table of small lists of
    non-negative integers, or arrays beyond 2**48 elements)."""
    if not isinstance(shapes, dict):
        return "not a table"
    for name, entry in shapes.items():
        shape = entry[0] if with_units and isinstance(entry, list) and entry else entry
        if (
            not isinstance(shape, list)
            or len(shape) > 4
            or any(isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in shape)
            or math.prod(shape) > 2**48
        ):
            return f"{name} = {entry!r}"
    return None


def meta_value(meta: dict, key: str, run_dir=""):
    """A key of run.json that a command needs; a missing one is damaged metadata, one line."""
    try:
        return meta[key]
    except KeyError:
        raise StoreError(
            f"{Path(run_dir) / 'run.json'}: damaged run metadata: missing key {key!r}"
        ) from None


def write_meta(run_dir, meta: dict) -> None:
    """run.json, signed with its checksum (a run of the release before checksums is signed only
    by `RunWriter.sign_legacy`, once it has verified)."""
    if not is_legacy(meta):
        meta = signed(meta)
    atomic_write_text(Path(run_dir) / "run.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")


def shard_ranges(ships: int, shard_ships: int) -> list[tuple[int, int]]:
    return [(s, min(s + shard_ships, ships)) for s in range(0, ships, shard_ships)]


# --------------------------------------------------------------------------------------------------
# layout
@dataclass(frozen=True)
class ArraySpec:
    path: str
    shape: tuple
    chunks: tuple
    dims: tuple
    attrs: dict = field(hash=False)
    owner: str = "shard"  # "shard": written by the shards; "created": written at creation


def layout(meta: dict) -> list[ArraySpec]:
    """Every array of a run, from its run.json (also what `--repair` restores)."""
    ships, epochs = int(meta["ships"]), int(meta["epochs"])
    rows, cols = min(int(meta["shard_ships"]), ships), max(1, min(int(meta["epoch_chunk"]), epochs))
    specs = [
        ArraySpec(
            "t",
            (epochs,),
            (max(1, min(epochs, T_CHUNK)),),
            ("epoch",),
            {"units": "s", "long_name": "output time since the start of the run"},
            "created",
        )
    ]
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            specs.append(
                ArraySpec(
                    f"{group}/{ch}",
                    (ships, epochs),
                    (rows, cols),
                    ("ship", "epoch"),
                    {
                        "units": CHANNEL_UNITS[ch],
                        "long_name": LONG_NAMES[(group, ch)],
                        "coordinates": "t",
                    },
                )
            )
    if meta.get("aided"):  # the filter's estimates, sqrt(diag P) and NEES (kernels/estimator.py)
        for c in aided_channels(meta.get("scale_factor_states", ())):
            specs.append(
                ArraySpec(
                    f"{c.group}/{c.name}",
                    (ships, epochs),
                    (rows, cols),
                    ("ship", "epoch"),
                    {"units": c.units, "long_name": c.long_name, "coordinates": "t"},
                )
            )
    for path, c in epoch_channels(meta):  # the slaves' blocks (the others are declared above)
        if path.startswith("transfer/"):
            specs.append(
                ArraySpec(
                    path,
                    (ships, epochs),
                    (rows, cols),
                    ("ship", "epoch"),
                    {"units": c.units, "long_name": c.long_name, "coordinates": "t"},
                )
            )
    for name in SENSOR_FIELDS:
        specs.append(
            ArraySpec(
                f"sensors/{name}",
                (ships, 3),
                (rows, 3),
                ("ship", "axis"),
                {"units": SENSOR_UNITS[name], "long_name": SENSOR_LONG_NAMES[name]},
            )
        )
    for name, (shape, units) in (
        meta.get("sensor_terms") or {}
    ).items():  # the full sensor model's constants
        shape = tuple(int(n) for n in shape)
        dims = ("ship", "axis") + (("input_axis",) if len(shape) > 1 else ())
        specs.append(
            ArraySpec(
                f"sensors/{name}",
                (ships, *shape),
                (rows, *shape),
                dims,
                {"units": units, "long_name": f"full sensor model: {name.replace('_', ' ')}"},
            )
        )
    record = list(meta.get("record_imu") or [])
    samples = int(meta.get("imu_samples", 0))
    if record and samples:
        for name, units in IMU_ARRAYS:
            specs.append(
                ArraySpec(
                    f"imu/{name}",
                    (len(record), samples, 3),
                    (1, min(samples, IMU_CHUNK), 3),
                    ("recorded_ship", "sample", "axis"),
                    {"units": units, "long_name": IMU_LONG_NAMES[name], "ships": record},
                )
            )
    every = int(meta.get("transfer_link_every", 0))
    if record and samples and meta.get("transfer") and every:
        specs += transfer_record_specs(meta, record, samples, every)
    for name, shape in (meta.get("profile_shapes") or {}).items():
        units, long_name, component = PROFILE_ATTRS.get(
            name, ("1", f"truth profile {name}", "component")
        )
        shape = tuple(int(n) for n in shape)
        dims = ("profile_sample",) + ((component,) if len(shape) > 1 else ())
        specs.append(
            ArraySpec(
                f"profile/{name}",
                shape,
                (max(1, min(shape[0], PROFILE_CHUNK)),) + shape[1:],
                dims,
                {"units": units, "long_name": long_name},
                "created",
            )
        )
    for name, shape in (
        meta.get("sweep_profile_shapes") or {}
    ).items():  # a sweep: each value's first ship
        units, long_name, component = PROFILE_ATTRS.get(
            name, ("1", f"truth profile {name}", "component")
        )
        shape = tuple(int(n) for n in shape)
        dims = ("sweep_value", "profile_sample") + ((component,) if len(shape) > 2 else ())
        long_name = long_name.replace("ship 0", "the first ship of each sweep value")
        specs.append(
            ArraySpec(
                f"sweep_profile/{name}",
                shape,
                (1, max(1, min(shape[1], PROFILE_CHUNK))) + shape[2:],
                dims,
                {"units": units, "long_name": long_name},
                "created",
            )
        )
    return specs


_OPEN_LOCK = threading.Lock()
# Blosc LZ4 with byte shuffle: on the stored float64 channels it compresses 3.5-4.7x faster than
# Zstd level 0 (zarr's default) at the same or a better ratio (BENCHMARKS.md, store codec)
STORE_CODEC = {
    "name": "blosc",
    "configuration": {"cname": "lz4", "clevel": 5, "shuffle": "shuffle"},
}
_CHUNK_CODEC = numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.SHUFFLE, blocksize=0)


def _create_array(root, spec: ArraySpec):
    return root.create_array(
        spec.path,
        shape=spec.shape,
        chunks=spec.chunks,
        dtype="f8",
        fill_value=np.nan,
        compressors=[STORE_CODEC],
        dimension_names=spec.dims,
        attributes=dict(spec.attrs),
        config={"write_empty_chunks": True},
    )


def _chunk_grid(spec: ArraySpec) -> list[int]:
    return [max(1, math.ceil(n / c)) for n, c in zip(spec.shape, spec.chunks)]


def shard_chunks(meta: dict, specs: list[ArraySpec], shard: int) -> dict[str, list[tuple]]:
    """Chunk coordinates of every array region that shard `shard` writes."""
    ship0, ship1 = shard_ranges(int(meta["ships"]), int(meta["shard_ships"]))[shard]
    record = list(meta.get("record_imu") or [])
    slots = [k for k, s in enumerate(record) if ship0 <= s < ship1]
    out = {}
    for spec in specs:
        if spec.owner != "shard":
            continue
        grid = _chunk_grid(spec)
        if spec.dims[0] == "ship":
            out[spec.path] = [(shard, j) + (0,) * (len(grid) - 2) for j in range(grid[1])]
        elif spec.dims[0] == "recorded_ship" and slots:
            out[spec.path] = [(k, j, 0) for k in slots for j in range(grid[1])]
    return out


def created_chunks(specs: list[ArraySpec]) -> dict[str, list[tuple]]:
    out = {}
    for spec in specs:
        if spec.owner == "created":
            out[spec.path] = list(itertools.product(*(range(n) for n in _chunk_grid(spec))))
    return out


def chunk_key(coords: tuple) -> str:
    """Zarr v3 default chunk key encoding (separator "/")."""
    return "c/" + "/".join(str(int(c)) for c in coords)


def _crc_file(path: Path) -> tuple[int, int]:
    crc, size = 0, 0
    with open(path, "rb", buffering=0) as f:
        # a read allocates the whole block it asks for: a chunk's size, at most 1 MiB (a reader
        # verifying chunks stays within the memory budget of the report's statistics)
        block = max(1, min(os.fstat(f.fileno()).st_size, 1 << 20))
        while data := f.read(block):
            crc = zlib.crc32(data, crc)
            size += len(data)
    return size, crc


def checksums(zarr_dir: Path, chunks: dict[str, list[tuple]], threads: int = 4) -> dict[str, list]:
    """{array: [[chunk key, bytes, crc32], ...]} of the chunk files that exist (a chunk never
    written is left out; it reads back as NaN, as written)."""
    jobs = [(path, chunk_key(c)) for path, coords in chunks.items() for c in coords]

    def one(job):
        path, key = job
        try:
            return _crc_file(zarr_dir / path / key)
        except FileNotFoundError:
            return None

    with ThreadPoolExecutor(max_workers=threads) as pool:
        results = list(pool.map(one, jobs))
    out: dict[str, list] = {}
    for (path, key), res in zip(jobs, results):
        if res is not None:
            out.setdefault(path, []).append([key, res[0], res[1]])
    return out


# -----------------------------------------------------------------------------------------------
# checking
@dataclass
class Damage:
    """What `check_store` found; empty when the store is intact."""

    layout: list[str] = field(
        default_factory=list
    )  # groups/arrays whose metadata is missing or wrong
    created: list[str] = field(default_factory=list)  # chunks of t/profile (written at creation)
    shards: dict[int, list[str]] = field(default_factory=dict)  # chunk problems of completed shards
    shard_ranges: list = field(default_factory=list)
    chunks_checked: int = 0
    # the size and CRC-32 of every chunk the descriptions list: what a reader checks
    expected: "ChunkTable | None" = field(default=None, repr=False)

    def __bool__(self) -> bool:
        return bool(self.layout or self.created or self.shards)

    def message(self, run_dir) -> str:
        parts = []
        if self.layout:
            parts.append(
                f"{len(self.layout)} array(s) with missing or unreadable metadata ({self.layout[0]}"
                f"{', ...' if len(self.layout) > 1 else ''})"
            )
        if self.created:
            parts.append(f"arrays written at creation damaged ({self.created[0]})")
        if self.shards:
            bad = sorted(self.shards)
            first = self.shards[bad[0]][0]
            a, b = self.shard_ranges[bad[0]] if bad[0] < len(self.shard_ranges) else (0, 0)
            names = ", ".join(map(str, bad[:8])) + (", ..." if len(bad) > 8 else "")
            parts.append(
                f"shard{'s' if len(bad) > 1 else ''} {names} damaged (shard {bad[0]}, ships "
                f"{a}-{b - 1}: "
                f"{first}{'; ...' if len(self.shards[bad[0]]) > 1 else ''})"
            )
        return (
            f"{run_dir}: storage damage, not physics: {'; '.join(parts)}; recompute with "
            f"`fleetins run --resume {run_dir} --repair`"
        )


def _open_root(run_dir: Path, mode: str, shown=None):
    shown = run_dir if shown is None else shown
    try:
        return zarr.open_group(run_dir / "data.zarr", mode=mode, use_consolidated=False)
    except Exception as exc:  # zarr raises several types for a missing or damaged group
        reason = str(exc).replace(str(run_dir), str(shown))
        raise StoreError(
            f"{shown}: cannot open data.zarr ({type(exc).__name__}: {reason}); storage damage: "
            f"recompute with `fleetins run --resume {shown} --repair`"
        ) from None


def _spec_problem(root, spec: ArraySpec) -> str | None:
    try:
        arr = root[spec.path]
    except KeyError:
        return f"data.zarr/{spec.path} missing"
    except Exception as exc:
        return f"data.zarr/{spec.path} metadata unreadable ({type(exc).__name__})"
    # the shards own rows of chunks, so their arrays' chunks must match the plan; t and the profile
    # are read whole
    chunks_ok = spec.owner != "shard" or tuple(arr.chunks) == spec.chunks
    if (
        not isinstance(arr, zarr.Array)
        or tuple(arr.shape) != spec.shape
        or not chunks_ok
        or arr.dtype != np.float64
    ):
        return f"data.zarr/{spec.path}{_WRONG_SHAPE}"
    return None


_WRONG_SHAPE = " has the wrong shape, chunks or type"


def marker_path(run_dir, shard: int) -> Path:
    return Path(run_dir) / "shards" / f"{shard:06d}.done"


def done_shards(run_dir, count: int) -> set[int]:
    """Shards with a completion marker: one directory listing (linear in the shard count)."""
    try:
        names = os.listdir(Path(run_dir) / "shards")
    except FileNotFoundError:
        return set()
    done = set()
    for name in names:
        stem = name[:-5]
        if name.endswith(".done") and len(stem) == 6 and stem.isdigit() and int(stem) < count:
            done.add(int(stem))
    return done


def read_marker(run_dir, shard: int) -> dict | None:
    """A shard's marker, or None when it is unreadable (storage damage)."""
    try:
        info = json.loads(marker_path(run_dir, shard).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def _compare(
    zarr_dir: Path,
    listed: dict,
    full: bool,
    expected: dict[str, list[tuple]] | None = None,
    table: dict | None = None,
) -> tuple[list[str], int]:
    """Problems of the chunks a marker lists (present as regular files, sizes always, CRC-32 when
    full), and how many were compared; `table` (a ChunkTable) collects the listed chunks."""
    problems, count = [], 0
    if not isinstance(listed, dict):
        return ["checksum list unreadable"], 0
    allowed = (
        None if expected is None else {p: {chunk_key(c) for c in cs} for p, cs in expected.items()}
    )
    for path, rows in listed.items():
        for row in rows if isinstance(rows, list) else [None]:
            try:
                key, size, crc = row
                file = zarr_dir / path / key
                if allowed is not None and key not in allowed.get(path, ()):
                    raise ValueError
                if not isinstance(size, int) or not isinstance(crc, int):
                    raise ValueError
            except (TypeError, ValueError):
                problems.append(f"{path}: checksum entry unreadable")
                continue
            count += 1
            if table is not None:
                table.add(path, key, size, crc)
            try:
                st = file.lstat()
            except (FileNotFoundError, NotADirectoryError):
                problems.append(f"{path} chunk {key} missing")
                continue
            if not stat.S_ISREG(st.st_mode):
                problems.append(f"{path} chunk {key} is not a regular file")
            elif st.st_size != size:
                problems.append(f"{path} chunk {key} has {st.st_size} bytes, {size} were written")
            elif full and _crc_file(file)[1] != crc:
                problems.append(f"{path} chunk {key} checksum mismatch")
    return problems, count


def _marker_problems(
    run_dir: Path, meta: dict, specs: list, shard: int, full: bool, table: "ChunkTable"
) -> tuple[list[str], int]:
    """What is wrong with a completed shard's marker and the chunks it lists: a marker must verify
    (its own checksum, this run's id, this shard and its ships), and list its chunks' checksums; a
    marker of the release before checksums must list every chunk of its shard."""
    name = marker_path(run_dir, shard)
    info = read_marker(run_dir, shard)
    if info is None:
        return [f"{name} unreadable"], 0
    if DIGEST_KEY in info:
        if not _verifies(info):
            return [f"{name} does not match its checksum (edited or damaged)"], 0
        if info.get("run_id") != meta.get("run_id"):
            return [f"{name} belongs to another run"], 0
    elif not is_legacy(meta):
        return [f"{name} has no checksum of its own (damaged)"], 0
    if not isinstance(info.get("chunks"), dict) or not info["chunks"]:
        return [f"{name} holds no chunk checksums (damaged)"], 0
    ship_range = list(shard_ranges(int(meta["ships"]), int(meta["shard_ships"]))[shard])
    if info.get("shard", shard) != shard or info.get("ships", ship_range) != ship_range:
        return [f"{name} is not the marker of shard {shard}, ships {ship_range}"], 0
    expected = shard_chunks(meta, specs, shard)
    if DIGEST_KEY not in info:  # the release before checksums listed every chunk it wrote
        for path, coords in expected.items():
            listed = {
                row[0] for row in info["chunks"].get(path, []) if isinstance(row, list) and row
            }
            missing = [chunk_key(c) for c in coords if chunk_key(c) not in listed]
            if missing:
                return [f"{name} does not list {path} chunk {missing[0]}"], 0
    return _compare(run_dir / "data.zarr", info["chunks"], full, expected, table)


def _legacy_problem(run_dir: Path, meta: dict) -> str | None:
    """A run.json of the release before checksums, verified by recomputation: what its own stored
    scenario text and overrides give, and the stored epoch times."""
    from .scenario import ScenarioError, parse_scenario

    text, overrides = meta.get("scenario_text"), meta.get("overrides", {})
    if not isinstance(text, str) or not isinstance(overrides, dict):
        return "scenario_text or overrides missing"
    try:
        sc = parse_scenario(text, meta.get("scenario_path", "<run.json>"), **overrides)
    except (ScenarioError, TypeError, ValueError) as exc:
        return f"its stored scenario cannot be rebuilt to verify it ({exc})"
    expected = {
        "ships": sc.ships,
        "seed": sc.seed,
        "dt": sc.dt,
        "duration": sc.duration,
        "output_interval": sc.output_interval,
        "steps": sc.steps,
        "output_every": sc.output_every,
        "epochs": sc.epochs,
        "imu_samples": 2 * sc.steps if meta.get("record_imu") else 0,
    }
    for key, value in expected.items():
        if meta.get(key) != value:
            return f"{key} = {meta.get(key)!r}, but its own scenario gives {value!r}"
    try:
        root = zarr.open_group(run_dir / "data.zarr", mode="r", use_consolidated=False)
        t = np.asarray(root["t"][...], dtype=np.float64)
    except Exception:
        return None  # the layout check names a missing or unreadable t
    if t.shape == (sc.epochs,) and not np.array_equal(t, np.arange(sc.epochs) * sc.output_interval):
        return "its stored epoch times t are not its epochs x output_interval"
    return None


def verify_legacy(run_dir, meta: dict, root=None) -> None:
    """A run.json of the release before checksums (nothing for a signed one): it must agree with
    what its own scenario gives (`_legacy_problem`) and with the shapes and chunks of the arrays
    whose metadata is readable; DescriptionDamage naming the file otherwise (nothing tells which of
    run.json and the arrays is right, so neither is rebuilt from the other)."""
    if not is_legacy(meta):
        return
    run_dir = Path(run_dir)
    problem = _legacy_problem(run_dir, meta)
    if problem is None:
        if root is None:
            with contextlib.suppress(Exception):
                root = zarr.open_group(run_dir / "data.zarr", mode="r", use_consolidated=False)
        if root is not None:
            wrong = [p for p in (_spec_problem(root, s) for s in layout(meta)) if p]
            wrong = [p for p in wrong if p.endswith(_WRONG_SHAPE)]
            if wrong:
                problem = f"it does not agree with the arrays' own metadata ({wrong[0]})"
    if problem:
        raise DescriptionDamage(
            f"{run_dir / 'run.json'}: damaged run description (a run of the release before "
            f"description checksums, verified by recomputation): {problem}; nothing of this "
            "run can be trusted"
        )


def check_store(
    run_dir, meta: dict | None = None, *, full: bool = True, threads: int = 4
) -> Damage:
    """Compare the store with what the run wrote: every array's metadata, the arrays written at
    creation, and every completed shard's marker and the chunks it lists (size; CRC-32 as well
    when `full`). A run of the release before checksums has its run.json verified by
    recomputation (DescriptionDamage when it does not agree with itself)."""
    run_dir = Path(run_dir)
    meta = read_meta(run_dir) if meta is None else meta
    verify_legacy(run_dir, meta)
    specs = layout(meta)
    damage = Damage(
        shard_ranges=shard_ranges(int(meta["ships"]), int(meta["shard_ships"])),
        expected=ChunkTable(specs),
    )
    zarr_dir = run_dir / "data.zarr"
    try:
        root = zarr.open_group(zarr_dir, mode="r", use_consolidated=False)
    except Exception as exc:
        damage.layout.append(f"data.zarr group metadata unreadable ({type(exc).__name__})")
        return damage
    damage.layout = [p for p in (_spec_problem(root, s) for s in specs) if p]
    integrity = meta.get("integrity") or {}
    if "created" in integrity:
        damage.created, damage.chunks_checked = _compare(
            zarr_dir, integrity["created"], full, created_chunks(specs), damage.expected
        )
    elif not is_legacy(meta):
        damage.created = ["run.json lists no checksums of t and the profile"]
    done = sorted(done_shards(run_dir, len(damage.shard_ranges)))
    if meta.get("complete"):  # a complete run has every marker
        for shard in sorted(set(range(len(damage.shard_ranges))) - set(done)):
            damage.shards[shard] = [f"completion marker missing (shards/{shard:06d}.done)"]

    def one(shard):  # a damaged marker's entries go in too: a damaged store is not read
        return _marker_problems(run_dir, meta, specs, shard, full, damage.expected)

    with ThreadPoolExecutor(max_workers=threads) as pool:
        for shard, (problems, count) in zip(done, pool.map(one, done)):
            damage.chunks_checked += count
            if problems:
                damage.shards[shard] = problems
    return damage


class ChunkTable:
    """The size and CRC-32 of every chunk the verified descriptions list, as grids over each
    array's chunks (12 bytes a chunk, size -1 where none is listed), with the chunks a reader has
    verified (1 byte a chunk)."""

    def __init__(self, specs: list):
        self.grids = {s.path: tuple(_chunk_grid(s)) for s in specs}
        self.tables: dict = {}
        self._lock = threading.Lock()

    def _table(self, path: str):
        table = self.tables.get(path)
        if table is None:
            with self._lock:
                table = self.tables.get(path)
                if table is None:
                    grid = self.grids[path]
                    table = self.tables[path] = (
                        np.full(grid, -1, dtype=np.int64),
                        np.zeros(grid, dtype=np.uint32),
                        np.zeros(grid, dtype=bool),
                    )
        return table

    def add(self, path: str, key: str, size: int, crc: int) -> None:
        grid = self.grids.get(path)
        try:
            coords = tuple(int(c) for c in key.split("/")[1:])
        except ValueError:
            return
        if (
            grid is None
            or len(coords) != len(grid)
            or not all(0 <= c < n for c, n in zip(coords, grid))
        ):
            return
        sizes, crcs, _ = self._table(path)
        sizes[coords], crcs[coords] = size, crc

    def listed(self, path: str):
        """Coordinates of the listed chunks of an array."""
        if path not in self.tables:
            return []
        return [tuple(int(i) for i in c) for c in np.argwhere(self.tables[path][0] >= 0)]


# --------------------------------------------------------------------------------------------------
# writer
class RunWriter:
    """Creates a run directory and writes shard regions into it. Safe for one writer per shard; with
    `lock=True` (a run's lifecycle) it holds the run's lock until `close()`. The directory is held
    by a file descriptor for the writer's life: every write goes through `io_dir` (the directory as
    opened, wherever it is moved to), `run_dir` is the path as given and `where` the directory's
    current path."""

    def __init__(
        self,
        run_dir,
        *,
        lock: bool = False,
        check: bool = True,
        _lock: RunLock | None = None,
        _fd: int | None = None,
    ):
        self.run_dir = Path(run_dir)
        self._fd = None
        self.lock = None
        if _fd is None:
            if lock and _lock is None:
                read_meta(self.run_dir)  # a directory that holds no run gets no lock file either
            _fd = _open_dir(self.run_dir)
        self._fd = _fd
        self.io_dir = _held_path(_fd, self.run_dir)
        try:
            self.lock = _lock or (
                RunLock(self.io_dir, shown=self.run_dir).acquire() if lock else None
            )
            self.meta = self._read_meta()
            self.shards = shard_ranges(int(self.meta["ships"]), int(self.meta["shard_ships"]))
            self.specs = layout(self.meta)
            self._arrays = {}
            try:
                self.root = _open_root(self.io_dir, "r+", shown=self.run_dir)
            except StoreError:
                if check:
                    raise
                self.root = None  # for restore_layout (--repair)
            if lock:  # a run's lifecycle (resume, repair) verifies it before anything is written
                verify_legacy(self.run_dir, self.meta, self.root)
            if check:
                problems = [p for p in (_spec_problem(self.root, s) for s in self.specs) if p]
                if problems:
                    raise StoreDamage(
                        self.run_dir, Damage(layout=problems, shard_ranges=self.shards)
                    )
        except BaseException:
            self.close()
            self._close_dir()
            raise

    def _read_meta(self) -> dict:
        """run.json through the held directory, its errors naming the path as given."""
        try:
            return read_meta(self.io_dir)
        except StoreError as exc:
            if self.io_dir == self.run_dir:
                raise
            raise type(exc)(str(exc).replace(str(self.io_dir), str(self.run_dir))) from None

    @property
    def where(self) -> Path:
        """The run directory's current path (where it was moved to, if it was)."""
        if self._fd is not None and self.io_dir != self.run_dir:
            with contextlib.suppress(OSError):
                now = os.readlink(self.io_dir)
                if now != os.path.realpath(self.run_dir):
                    return Path(now)
        return self.run_dir

    def close(self) -> None:
        """Release the lock (the writer can still write: it holds its directory until it goes)."""
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def _close_dir(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            self.io_dir = self.run_dir
            with contextlib.suppress(OSError):
                os.close(fd)

    def __del__(self):
        with contextlib.suppress(Exception):
            self._close_dir()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @classmethod
    def create(
        cls,
        run_dir,
        meta: dict,
        *,
        t: np.ndarray,
        shard_ships: int,
        epoch_chunk: int,
        record_ships=(),
        imu_samples: int = 0,
        profile: dict | None = None,
        hold_lock: bool = False,
        sensor_terms: dict | None = None,
        sweep_profiles: dict | None = None,
        base: CreationBase | None = None,
    ) -> "RunWriter":
        """Create a run in `run_dir`, a new or empty directory (or one that an interrupted creation
        of this engine left); anything else is refused, never overwritten. With `hold_lock` the
        writer keeps the run's lock. `sensor_terms`: the full sensor model's per-ship constants,
        name -> (shape per ship, units); `sweep_profiles` (a sweep): the truth profile of each
        value's first ship, name -> (values, samples[, component]). `base` (`creation_base`, taken
        when the caller checked the path): the directories are made only below the one it named,
        and the run is refused if that has vanished or been replaced since. Ctrl-C while the store
        is made is held until it is made and then undoes it: KeyboardInterrupt, nothing left."""
        run_dir = Path(run_dir)
        if run_dir.exists() and not run_dir.is_dir():
            raise StoreError(f"{run_dir}: exists and is not a directory")
        ships, epochs = int(meta["ships"]), len(t)
        shards = len(shard_ranges(ships, shard_ships))
        if shards > MAX_SHARDS:
            raise StoreError(
                f"{run_dir}: {shards} shards of {shard_ships} ships is too many (at most "
                f"{MAX_SHARDS}); "
                "give larger shards (--shard-ships)"
            )
        if run_dir.is_dir():
            _creation_target(run_dir)  # refuse before writing anything (not even the lock file)
        base = base or creation_base(run_dir)
        with defer_interrupt() as interrupted:
            fd, made = _make_held_dirs(run_dir, base)
            io = _held_path(fd, run_dir)
            lock = None
            created = False
            try:
                lock = RunLock(io, shown=run_dir).acquire()
                # an interrupted creation of this engine: what it left is ours
                if _creation_target(io, shown=run_dir):
                    _remove_engine_entries(io)
                created = True
                atomic_write_text(io / CREATING_NAME, json.dumps({"pid": os.getpid()}) + "\n")
                (io / "shards").mkdir()
                meta = dict(
                    meta,
                    format=FORMAT,
                    run_id=uuid.uuid4().hex,
                    epochs=epochs,
                    shard_ships=int(shard_ships),
                    epoch_chunk=int(epoch_chunk),
                    shards=shards,
                    record_imu=list(record_ships),
                    imu_samples=int(imu_samples) if record_ships else 0,
                    profile_shapes={k: list(np.shape(v)) for k, v in (profile or {}).items()},
                    sensor_terms={
                        k: [list(shape), units]
                        for k, (shape, units) in (sensor_terms or {}).items()
                    },
                    complete=False,
                )
                if sweep_profiles:
                    meta["sweep_profile_shapes"] = {
                        k: list(np.shape(v)) for k, v in sweep_profiles.items()
                    }
                specs = layout(meta)
                root = zarr.open_group(io / "data.zarr", mode="w-")
                root.attrs["coordinates"] = "t"
                for spec in specs:
                    arr = _create_array(root, spec)
                    if spec.path == "t":
                        arr[...] = np.asarray(t, dtype=np.float64)
                    elif spec.path.startswith("profile/"):
                        arr[...] = np.asarray(
                            profile[spec.path[len("profile/") :]], dtype=np.float64
                        )
                    elif spec.path.startswith("sweep_profile/"):
                        arr[...] = np.asarray(
                            sweep_profiles[spec.path[len("sweep_profile/") :]], dtype=np.float64
                        )
                meta["integrity"] = {
                    "checksum": "crc32",
                    "created": checksums(io / "data.zarr", created_chunks(specs)),
                }
                write_meta(io, meta)
                os.unlink(io / CREATING_NAME)
                _fsync_dir(io)
                writer = cls(run_dir, _lock=lock, _fd=os.dup(fd))  # the writer's own descriptor
                if interrupted():
                    raise KeyboardInterrupt
            except BaseException:
                if created:  # only what this call made
                    _remove_engine_entries(io)
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(io / "run.json")
                if lock is not None:
                    lock.release(remove=created or bool(made))
                for parent, name in reversed(made):
                    with contextlib.suppress(OSError):
                        os.rmdir(name, dir_fd=parent)
                raise
            finally:
                for d in [fd, *(parent for parent, _ in made)]:
                    with contextlib.suppress(OSError):
                        os.close(d)
        if not hold_lock:
            writer.close()
        return writer

    # -- shard bookkeeping
    # -------------------------------------------------------------------------------------
    def marker(self, shard: int) -> Path:
        return marker_path(self.io_dir, shard)

    def done_shards(self) -> set[int]:
        return done_shards(self.io_dir, len(self.shards))

    def mark_done(self, shard: int, info: dict) -> None:
        """Mark a shard computed, with the size and CRC-32 of every chunk file it wrote (read back
        once), the run's id, the shard and its ships, signed with the marker's own checksum."""
        info = dict(
            info,
            shard=shard,
            ships=list(self.shards[shard]),
            run_id=self.meta.get("run_id"),
            chunks=checksums(self.io_dir / "data.zarr", shard_chunks(self.meta, self.specs, shard)),
        )
        self._write_marker(shard, info)

    def _write_marker(self, shard: int, info: dict) -> None:
        if info.get("run_id") is None:  # a run of the release before checksums, not yet signed
            info = {k: v for k, v in info.items() if k != "run_id"}
        atomic_write_text(self.marker(shard), json.dumps(signed(info), sort_keys=True) + "\n")

    def sign_legacy(self, skip=()) -> bool:
        """Sign a run of the release before description checksums once `check_store` has verified
        it in full: a run_id and a checksum for run.json, and every marker (but those of `skip`,
        shards about to be recomputed) rewritten with the run's id and its own checksum. Returns
        whether there was anything to sign."""
        if not is_legacy(self.meta):
            return False
        run_id = uuid.uuid4().hex
        for shard in sorted(self.done_shards() - set(skip)):
            info = read_marker(self.io_dir, shard)
            self._write_marker(shard, dict(info, run_id=run_id))
        self.meta = dict(self.meta, run_id=run_id)
        write_meta(self.io_dir, self.meta)
        return True

    def clear_chunk_paths(self, shards) -> list[str]:
        """Remove whatever is at a chunk path of these shards and is not a regular file (a
        directory, a link), so that the shards can write their chunks again; returns those
        paths."""
        zarr_dir = self.io_dir / "data.zarr"
        cleared = []
        for shard in shards:
            for path, coords in shard_chunks(self.meta, self.specs, shard).items():
                for c in coords:
                    key = chunk_key(c)
                    # a chunk path or one of its directories (c/, c/i) that is not what it should be
                    parts = key.split("/")
                    for depth in range(1, len(parts) + 1):
                        p = zarr_dir / path / "/".join(parts[:depth])
                        leaf = depth == len(parts)
                        try:
                            st = p.lstat()
                        except FileNotFoundError:
                            break
                        ok = stat.S_ISREG(st.st_mode) if leaf else stat.S_ISDIR(st.st_mode)
                        if not ok:
                            if stat.S_ISDIR(st.st_mode):
                                import shutil

                                shutil.rmtree(p)
                            else:
                                p.unlink()
                            cleared.append(f"data.zarr/{path}/{'/'.join(parts[:depth])}")
                            break
        return cleared

    def discard(self, shards) -> None:
        """Forget shards (their markers, which the engine wrote) so that they are computed again."""
        for s in shards:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.marker(s))

    def finish(self, **updates) -> None:
        missing = sorted(set(range(len(self.shards))) - self.done_shards())
        if missing:
            raise StoreError(f"{self.where}: shards {missing[:8]} not complete")
        consolidate(self.io_dir)
        self.meta = dict(self._read_meta(), **updates, complete=True)
        write_meta(self.io_dir, self.meta)

    def mark_incomplete(self) -> None:
        self.meta = dict(self._read_meta(), complete=False)
        write_meta(self.io_dir, self.meta)

    # -- repair
    # ----------------------------------------------------------------------------------------------
    def restore_layout(self) -> list[str]:
        """Write again the metadata of every group and array that is missing or unreadable (never
        their chunks); returns the arrays restored."""
        zarr_dir = self.io_dir / "data.zarr"
        restored = []
        try:
            zarr.open_group(zarr_dir, mode="r", use_consolidated=False)
        except Exception:
            zarr_dir.mkdir(exist_ok=True)
            atomic_write_text(
                zarr_dir / "zarr.json",
                json.dumps(
                    {"zarr_format": 3, "node_type": "group", "attributes": {"coordinates": "t"}}
                ),
            )
            restored.append("data.zarr")
        root = zarr.open_group(zarr_dir, mode="r+", use_consolidated=False)
        for group in {s.path.split("/")[0] for s in self.specs if "/" in s.path}:
            try:
                root.require_group(group)
            except Exception:
                atomic_write_text(
                    zarr_dir / group / "zarr.json",
                    json.dumps({"zarr_format": 3, "node_type": "group", "attributes": {}}),
                )
        root = zarr.open_group(zarr_dir, mode="r+", use_consolidated=False)
        for spec in self.specs:
            if _spec_problem(root, spec) is None:
                continue
            with contextlib.suppress(FileNotFoundError):
                os.unlink(zarr_dir / spec.path / "zarr.json")
            _create_array(zarr.open_group(zarr_dir, mode="r+", use_consolidated=False), spec)
            restored.append(spec.path)
        self.root = _open_root(self.io_dir, "r+", shown=self.run_dir)
        self._arrays = {}
        return restored

    def rewrite_created(
        self, t: np.ndarray, profile: dict, sweep_profiles: dict | None = None
    ) -> None:
        """Write t and the truth profile(s) again (recomputed by the caller) and their checksums."""
        for spec in self.specs:
            if spec.owner == "created":
                group, _, name = spec.path.partition("/")
                values = (
                    t
                    if spec.path == "t"
                    else (sweep_profiles if group == "sweep_profile" else profile)[name]
                )
                self.array(spec.path)[...] = np.asarray(values, dtype=np.float64)
        meta = self._read_meta()
        meta["integrity"] = dict(
            meta.get("integrity") or {},
            checksum="crc32",
            created=checksums(self.io_dir / "data.zarr", created_chunks(self.specs)),
        )
        write_meta(self.io_dir, meta)
        self.meta = meta

    # -- writes
    # ----------------------------------------------------------------------------------------------
    def array(self, path: str):
        arr = self._arrays.get(path)
        if arr is None:
            with _OPEN_LOCK:  # the writer pool's threads open arrays concurrently
                arr = self._arrays.get(path)
                if arr is None:
                    arr = self._arrays[path] = self.root[path].with_config(
                        {"write_empty_chunks": True}
                    )
        return arr

    def write_epochs(
        self, ship0: int, epoch0: int, blocks: dict[str, dict[str, np.ndarray]]
    ) -> None:
        """blocks[group][channel] is (ships_in_shard, n_epochs) starting at (ship0, epoch0)."""
        for group, channels in blocks.items():
            for ch, values in channels.items():
                self.array(f"{group}/{ch}")[
                    ship0 : ship0 + values.shape[0], epoch0 : epoch0 + values.shape[1]
                ] = values

    def write_channel(self, name: str, ship0: int, epoch0: int, values: np.ndarray) -> None:
        """One epoch channel `group/channel`: values (ships_in_shard, n_epochs) at (ship0, epoch0).
        A block that is exactly one store chunk (a shard's ships, one epoch chunk; the shards' own
        writes always are) is encoded here and written as that chunk's file (write_chunk); any other
        region goes through Zarr."""
        rows, cols = (
            min(int(self.meta["shard_ships"]), int(self.meta["ships"])),
            int(self.meta["epoch_chunk"]),
        )
        n, m = values.shape
        epochs = int(self.meta["epochs"])
        if (
            ship0 % rows == 0
            and epoch0 % cols == 0
            and (n == rows or ship0 + n == int(self.meta["ships"]))
            and (m == cols or epoch0 + m == epochs)
        ):
            self.write_chunk(name, (ship0 // rows, epoch0 // cols), values, (rows, cols))
        else:
            self.array(name)[ship0 : ship0 + n, epoch0 : epoch0 + m] = values

    def write_chunk(self, name: str, coords: tuple, values: np.ndarray, chunk_shape: tuple) -> None:
        """One whole chunk file, encoded as Zarr would (the array's codecs: little-endian bytes,
        STORE_CODEC; an edge chunk padded with the NaN fill value; tested byte for byte against
        Zarr's own write) and renamed into place, so that a reader sees the old chunk or the new
        one. Not fsynced: a torn chunk after a crash fails its shard's CRC-32 (the marker is written
        after the chunks are read back)."""
        if values.shape != tuple(chunk_shape):
            padded = np.full(chunk_shape, np.nan)
            padded[: values.shape[0], : values.shape[1]] = values
            values = padded
        data = _CHUNK_CODEC.encode(np.ascontiguousarray(values, dtype="<f8"))
        path = self.io_dir / "data.zarr" / name / chunk_key(coords)
        _chunk_dirs(self.io_dir / "data.zarr" / name, path)
        tmp = path.with_name(f".{path.name}.{threading.get_ident()}.tmp")
        try:
            with open(tmp, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise

    def write_sensors(self, ship0: int, sensors: dict[str, np.ndarray]) -> None:
        for name, values in sensors.items():
            self.array(f"sensors/{name}")[ship0 : ship0 + values.shape[0]] = values

    def write_transfer_record(
        self, slot: int, step0: int, link: np.ndarray, slaves: list, start: bool = False
    ) -> None:
        """A recorded ship's transfer data of updates [step0, ...): its link messages [m, 13]
        (with `start`, the start message alone, at message 0) and per slave (name, increments
        [2 n, 12], flexure [n, 6])."""
        every = int(self.meta["transfer_link_every"])
        m0 = 0 if start else step0 // every + 1
        self.array("transfer/link/message")[slot, m0 : m0 + link.shape[0]] = link
        for name, inc, flex in slaves:
            n = inc.shape[0]
            for k, (array, _) in enumerate(IMU_ARRAYS):
                self.array(f"transfer/{name}/imu/{array}")[slot, 2 * step0 : 2 * step0 + n] = inc[
                    :, 3 * k : 3 * k + 3
                ]
            for k, (array, _) in enumerate(TRANSFER_FLEXURE_ARRAYS):
                self.array(f"transfer/{name}/imu/{array}")[slot, step0 : step0 + flex.shape[0]] = (
                    flex[:, 3 * k : 3 * k + 3]
                )

    def write_imu(self, slot: int, sample0: int, increments: np.ndarray) -> None:
        """increments (n, 12): measured dtheta, dv, then the true (error-free) dtheta, dv of
        sub-samples."""
        n = increments.shape[0]
        for k, (name, _) in enumerate(IMU_ARRAYS):
            self.array(f"imu/{name}")[slot, sample0 : sample0 + n] = increments[
                :, 3 * k : 3 * k + 3
            ]


def consolidate(run_dir) -> None:
    """Consolidated metadata in data.zarr/zarr.json (one read opens every array; xarray uses it)."""
    with warnings.catch_warnings():
        warnings.simplefilter(
            "ignore"
        )  # "consolidated metadata is not part of the Zarr v3 specification"
        zarr.consolidate_metadata(Path(run_dir) / "data.zarr")


def _creation_target(run_dir: Path, shown=None) -> bool:
    """Refuse a directory that holds a run or anything the engine did not make; True when it holds
    what an interrupted creation left (its marker says so)."""
    entries = set(os.listdir(run_dir)) - {LOCK_NAME}
    run_dir = run_dir if shown is None else shown
    if "run.json" in entries:
        raise StoreError(
            f"{run_dir}: already holds a run (use --resume {run_dir}, or another --out)"
        )
    temporaries = {n for n in entries if _engine_temporary(n)}
    if entries - temporaries <= set(ENGINE_ENTRIES) and (
        CREATING_NAME in entries or entries == temporaries != set()
    ):
        return True
    if entries:
        shown = ", ".join(sorted(entries)[:3]) + (", ..." if len(entries) > 3 else "")
        raise StoreError(
            f"{run_dir}: not empty and not a fleetins run (holds {shown}); a run is created only "
            "in a "
            "new or empty directory: give another --out"
        )
    return False


def _engine_temporary(name: str) -> bool:
    """A temporary of `atomic_file` for run.json or the creation marker (left by a kill during its
    write)."""
    return name.endswith(".tmp") and any(
        name.startswith(f".{n}.") for n in ("run.json", CREATING_NAME)
    )


class CreationBase:
    """Where a new run directory will be made, resolved once (`creation_base`): the nearest existing
    directory, held open, and the names to make below it. `RunWriter.create` makes the run there
    and nowhere else, and refuses if that directory has been removed meanwhile (another directory
    made at its path is not it)."""

    def __init__(self, path: Path, fd: int, parts: tuple):
        self.path, self.fd, self.parts = path, fd, parts

    def close(self) -> None:
        fd, self.fd = self.fd, None
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)

    def __del__(self):
        self.close()


def creation_base(run_dir) -> CreationBase:
    """The CreationBase of a run directory to be made at `run_dir` (see there)."""
    p = Path(os.path.abspath(run_dir))
    parts: list[str] = []
    while not p.exists() and p.parent != p:
        parts.append(p.name)
        p = p.parent
    anc = Path(os.path.realpath(p))
    try:
        fd = os.open(anc, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except NotADirectoryError:
        raise StoreError(f"{run_dir}: {p} is not a directory") from None
    except OSError as exc:
        raise StoreError(f"{run_dir}: {anc} cannot be opened ({exc.strerror})") from None
    return CreationBase(anc, fd, tuple(reversed(parts)))


_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC


def _open_dir(path: Path) -> int:
    try:
        return os.open(path, _DIR_FLAGS)
    except FileNotFoundError:
        raise StoreError(f"{path}: not a fleetins run (no such directory)") from None
    except NotADirectoryError:
        raise StoreError(f"{path}: not a directory (no run.json)") from None


def _held_path(fd: int, fallback: Path) -> Path:
    """A path that names the open directory `fd` itself, wherever it is moved to (Linux
    /proc/self/fd/N); `fallback` where there is no such file system."""
    proc = Path(f"/proc/self/fd/{fd}")
    try:
        if os.path.samestat(os.stat(proc), os.fstat(fd)):
            return proc
    except OSError:
        pass
    return Path(fallback)


def _make_held_dirs(run_dir: Path, base: CreationBase) -> tuple[int, list]:
    """The run directory made below `base` and opened: (its descriptor, [(parent descriptor, name)
    of each directory made], the parents left open for an undo)."""
    anc, parts = base.path, base.parts
    fd = None if base.fd is None else os.dup(base.fd)
    if fd is None or os.fstat(fd).st_nlink == 0:
        if fd is not None:
            os.close(fd)
        raise StoreError(
            f"{run_dir}: {anc} has vanished or been replaced since the run was started; nothing "
            "was created"
        )
    made: list = []
    opened = [fd]
    try:
        here = Path(anc)
        for name in parts:
            here = here / name
            try:
                os.mkdir(name, 0o777, dir_fd=fd)
                made.append((fd, name))
            except FileExistsError:
                pass
            try:
                fd = os.open(name, _DIR_FLAGS | os.O_NOFOLLOW, dir_fd=fd)
            except (NotADirectoryError, OSError) as exc:
                if isinstance(exc, NotADirectoryError) or exc.errno == errno.ELOOP:
                    raise StoreError(f"{here}: exists and is not a directory") from None
                raise
            opened.append(fd)
    except BaseException:
        for parent, name in reversed(made):
            with contextlib.suppress(OSError):
                os.rmdir(name, dir_fd=parent)
        for d in opened:
            with contextlib.suppress(OSError):
                os.close(d)
        raise
    parents = {p for p, _ in made}
    for d in opened[:-1]:  # keep only the parents of what was made, for an undo
        if d not in parents:
            os.close(d)
    return fd, made


@contextlib.contextmanager
def defer_interrupt():
    """Ctrl-C (SIGINT) recorded instead of raised for the block, in the main thread (elsewhere
    nothing changes); yields a callable that says whether one came, so that the block can finish
    or undo what it made and then raise KeyboardInterrupt itself."""
    got: list = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    try:
        previous = signal.signal(signal.SIGINT, lambda *_: got.append(True))
    except (ValueError, TypeError):
        yield lambda: False
        return
    try:
        yield lambda: bool(got)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)


def _chunk_dirs(array_dir: Path, chunk: Path) -> None:
    """The directories of a chunk file below its array's directory (never the array's own or
    anything above it: an array that is gone is an error, not made again)."""
    missing = []
    p = chunk.parent
    while p != array_dir and not p.is_dir():
        missing.append(p)
        p = p.parent
    if p == array_dir and not array_dir.is_dir():
        raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), str(array_dir))
    for d in reversed(missing):
        with contextlib.suppress(FileExistsError):
            d.mkdir()


def run_tree_part(path) -> tuple[Path, str] | None:
    """(run directory, the entry of it that `path` is or lies in) when `path`, resolved, lies
    inside a fleetins run directory (one with run.json and shards/), None otherwise."""
    p = Path(os.path.abspath(path))
    rest: list[str] = []
    while not p.exists() and p.parent != p:
        rest.append(p.name)
        p = p.parent
    full = Path(os.path.realpath(p)).joinpath(*reversed(rest))
    for anc in full.parents:
        if (anc / "run.json").is_file() and (anc / "shards").is_dir():
            return anc, full.relative_to(anc).parts[0]
    return None


def _remove_engine_entries(run_dir: Path) -> None:
    import shutil

    for name in ENGINE_ENTRIES:
        p = run_dir / name
        if p.is_symlink() or p.is_file():
            p.unlink()
        elif p.is_dir():
            shutil.rmtree(p)
    for p in run_dir.iterdir():
        if _engine_temporary(p.name):
            p.unlink()


def check_outside_run_tree(path, option: str = "--out") -> None:
    """Refuse a path that is a run directory or lies in what a run's directory holds of its own (its
    store, its markers, run.json, its lock), of any run: report and export files never go there."""
    inside = run_tree_part(path)
    if inside is not None and inside[1] in RUN_TREE:
        raise StoreError(
            f"{option} {path}: inside {inside[0] / inside[1]}, which belongs to the run "
            f"{inside[0]} (its store and markers are written by the engine only)"
        )
    if (
        Path(path).is_dir()
        and (Path(path) / "run.json").is_file()
        and (Path(path) / "shards").is_dir()
    ):
        raise StoreError(f"{option} {path}: a run directory (give another --out)")


# --------------------------------------------------------------------------------------------------
# reading
class _ReadVerifier:
    """CRC-32 of every chunk a read touches, against the verified descriptions (`check_store`'s
    ChunkTable), once per chunk, before Zarr decodes it."""

    def __init__(self, run_dir: Path, meta: dict, expected: ChunkTable):
        self.run_dir, self.meta, self.expected = run_dir, meta, expected

    def check(self, path: str, shape, chunks, selection) -> None:
        if path not in self.expected.tables:
            return
        sizes, crcs, checked = self.expected.tables[path]
        touched = _touched(shape, chunks, selection, sizes.size)
        for coords in self.expected.listed(path) if touched is None else touched:
            if not all(0 <= c < n for c, n in zip(coords, sizes.shape)):
                continue
            if sizes[coords] < 0 or checked[coords]:
                continue
            file = self.run_dir / "data.zarr" / path / chunk_key(coords)
            try:
                ok = stat.S_ISREG(file.lstat().st_mode) and _crc_file(file) == (
                    int(sizes[coords]),
                    int(crcs[coords]),
                )
            except OSError:
                ok = False
            if not ok:
                damage = check_store(self.run_dir, self.meta, full=True)
                if damage:
                    raise StoreDamage(self.run_dir, damage)
                raise StoreError(
                    f"{self.run_dir}: data.zarr/{path}/{chunk_key(coords)} changed while it was "
                    "read"
                )
            checked[coords] = True


def _touched(shape, chunks, selection, limit: int):
    """Chunk coordinates a basic selection (ints, slices, Ellipsis) reads, or None for all of them
    (any other selection, or more chunks than the array has)."""
    if selection is Ellipsis:
        return None
    sel = selection if isinstance(selection, tuple) else (selection,)
    if any(s is Ellipsis for s in sel):
        if sum(s is Ellipsis for s in sel) > 1:
            return None
        k = sel.index(Ellipsis)
        sel = sel[:k] + (slice(None),) * (len(shape) - len(sel) + 1) + sel[k + 1 :]
    if len(sel) > len(shape):
        return None
    sel = sel + (slice(None),) * (len(shape) - len(sel))
    ranges = []
    count = 1
    for s, n, c in zip(sel, shape, chunks):
        if isinstance(s, (int, np.integer)) and not isinstance(s, bool):
            i = int(s) + n if s < 0 else int(s)
            if not 0 <= i < n:
                return None
            ranges.append(range(i // c, i // c + 1))
        elif isinstance(s, slice):
            idx = range(*s.indices(n))
            if len(idx) == 0:
                return []
            lo, hi = min(idx[0], idx[-1]), max(idx[0], idx[-1])
            ranges.append(range(lo // c, hi // c + 1))
        else:
            return None
        count *= len(ranges[-1])
        if count > limit:
            return None
    return list(itertools.product(*ranges))


class _VerifiedArray:
    """A Zarr array whose reads (`[...]`, `get_basic_selection`) verify the chunks they touch;
    everything else is the array's."""

    def __init__(self, arr, path: str, verifier: _ReadVerifier):
        self._arr, self._path, self._verifier = arr, path, verifier

    def __getitem__(self, selection):
        self._verifier.check(self._path, self._arr.shape, self._arr.chunks, selection)
        return self._arr[selection]

    def get_basic_selection(self, selection=Ellipsis, **kwargs):
        self._verifier.check(self._path, self._arr.shape, self._arr.chunks, selection)
        return self._arr.get_basic_selection(selection, **kwargs)

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self[...], dtype=dtype)

    def __getattr__(self, name):
        return getattr(self._arr, name)

    def __len__(self):
        return len(self._arr)


class _VerifiedGroup:
    """A Zarr group whose arrays are `_VerifiedArray`s."""

    def __init__(self, group, prefix: str, verifier: _ReadVerifier):
        self._group, self._prefix, self._verifier = group, prefix, verifier

    def __getitem__(self, key):
        obj = self._group[key]
        path = f"{self._prefix}{key}".strip("/")
        if isinstance(obj, zarr.Array):
            return _VerifiedArray(obj, path, self._verifier)
        if isinstance(obj, zarr.Group):
            return _VerifiedGroup(obj, f"{path}/", self._verifier)
        return obj

    def __contains__(self, key):
        return key in self._group

    def __iter__(self):
        return iter(self._group)

    def __getattr__(self, name):
        return getattr(self._group, name)


class _LazyGroup(Mapping):
    """Channel name -> numpy array, read from Zarr on first access."""

    def __init__(self, run, group: str, names):
        self._run, self._group, self._names, self._cache = run, group, tuple(names), {}

    def __getitem__(self, name):
        if name not in self._names:
            raise KeyError(name)
        if name not in self._cache:
            self._cache[name] = self._run.read(f"{self._group}/{name}")
        return self._cache[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


@dataclass
class Run:
    """A stored run: `t` (epochs,), `meta` (run.json), and `error`, `truth`, `nav`, `sensors`,
    `profile` mappings."""

    path: Path
    meta: dict
    t: np.ndarray
    error: Mapping
    truth: Mapping
    nav: Mapping
    sensors: Mapping
    profile: Mapping
    root: object
    sweep_profile: Mapping | None = (
        None  # a sweep: (value, sample[, component]) truth of each value's first ship
    )
    estimate: Mapping | None = None  # aided runs: the filter's bias estimates
    sigma: Mapping | None = None  # aided runs: the filter's sqrt(diag P)
    consistency: Mapping | None = None  # aided runs: NEES

    @property
    def ships(self) -> int:
        return int(self.meta["ships"])

    @property
    def epochs(self) -> int:
        return int(self.meta["epochs"])

    @property
    def recorded_ships(self) -> list[int]:
        return list(self.meta.get("record_imu", []))

    def read(self, path: str, selection=Ellipsis) -> np.ndarray:
        """An array (or a selection of it) as float64; a chunk that cannot be decoded is storage
        damage, named with its shard, not a codec traceback."""
        try:
            return np.asarray(self.root[path][selection], dtype=np.float64)
        except (KeyError, IndexError, TypeError, StoreError):
            raise
        except Exception as exc:
            damage = check_store(self.path, self.meta, full=True)
            if damage:
                raise StoreDamage(self.path, damage) from None
            raise StoreError(
                f"{self.path}: data.zarr/{path} unreadable ({type(exc).__name__}: {exc})"
            ) from None

    def transfer_data(self, slave: str, ship: int) -> dict[str, np.ndarray]:
        """A recorded ship's transfer-alignment data: "link" [message, 13] (the master's messages,
        message 0 the start; columns TRANSFER_LINK_COLUMNS), the slave's "dtheta", "dv",
        "dtheta_true", "dv_true" [sub-sample, 3] and "flexure_angle", "flexure_rate" [update, 3]."""
        return _transfer_data(self, slave, ship)

    def imu(
        self, ship: int, *, true: bool = False, samples: slice = slice(None)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Full-rate sub-sample increments (dtheta rad, dv m/s), each (2*steps, 3), of a recorded
        ship: as measured (with the sensor errors), or with `true=True` the error-free increments of
        the same motion; `samples` selects a range of sub-samples."""
        ships = self.recorded_ships
        if ship not in ships:
            raise StoreError(
                f"{self.path}: ship {ship} was not recorded (recorded: {ships or 'none'}; "
                "run with --record-imu)"
            )
        slot = ships.index(ship)
        suffix = "_true" if true else ""
        return (
            self.read(f"imu/dtheta{suffix}", (slot, samples)),
            self.read(f"imu/dv{suffix}", (slot, samples)),
        )


def _transfer_data(run, slave: str, ship: int) -> dict[str, np.ndarray]:
    ships = run.recorded_ships
    names = [sl["name"] for sl in run.meta.get("transfer") or ()]
    if slave not in names:
        raise StoreError(f"{run.path}: no slave {slave!r} (slaves: {', '.join(names) or 'none'})")
    if ship not in ships:
        raise StoreError(
            f"{run.path}: ship {ship} was not recorded (recorded: {ships or 'none'}; run with "
            "--record-imu)"
        )
    slot = ships.index(ship)
    out = {"link": run.read("transfer/link/message", slot)}
    for name, _ in IMU_ARRAYS + TRANSFER_FLEXURE_ARRAYS:
        out[name] = run.read(f"transfer/{slave}/imu/{name}", slot)
    return out


def _names(root, group):
    return sorted(root[group].array_keys()) if group in root else []


def load_run(run_dir, *, allow_partial: bool = False, verify: str = "quick") -> Run:
    """Open a stored run. Raises StoreError (one line) if it is not a complete fleetins run, and
    StoreDamage if its store does not match what the run wrote. run.json is always verified (its
    checksum, its limits). `verify="quick"` (default) verifies every marker and checks that every
    chunk they list is there with its size, and then the CRC-32 of each chunk as a read (through
    `Run.read`, the mappings or `Run.root`) first touches it; `"full"` checks every CRC-32 now;
    `"none"` checks no marker or chunk."""
    run_dir = Path(run_dir)
    meta = read_meta(run_dir)
    if not meta.get("complete") and not allow_partial:
        done = len(done_shards(run_dir, int(meta["shards"])))
        raise StoreError(
            f"{run_dir}: run incomplete ({done} of {meta.get('shards')} shards done); "
            f"complete it with `fleetins run --resume {run_dir}`"
        )
    if verify not in ("quick", "full", "none"):
        raise ValueError(f"load_run: verify must be 'quick', 'full' or 'none', got {verify!r}")
    damage = None
    if verify != "none":
        damage = check_store(run_dir, meta, full=verify == "full")
        if damage:
            raise StoreDamage(run_dir, damage)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            root = zarr.open_group(run_dir / "data.zarr", mode="r")
    except Exception as exc:  # zarr raises several types for a missing or damaged group
        raise StoreError(f"{run_dir}: cannot open data.zarr ({exc})") from None
    if verify == "quick":  # sizes checked now; each chunk's CRC-32 when a read first touches it
        root = _VerifiedGroup(root, "", _ReadVerifier(run_dir, meta, damage.expected))
    run = Run(
        path=run_dir,
        meta=meta,
        t=np.empty(0),
        root=root,
        error=None,
        truth=None,
        nav=None,
        sensors=None,
        profile=None,
    )
    for g, ch in GROUP_CHANNELS.items():
        setattr(run, g, _LazyGroup(run, g, ch))
    if meta.get("aided"):
        for g, ch in aided_group_channels(meta.get("scale_factor_states", ())).items():
            setattr(run, g, _LazyGroup(run, g, ch))
    run.sensors = _LazyGroup(run, "sensors", _names(root, "sensors"))
    run.profile = _LazyGroup(run, "profile", _names(root, "profile"))
    run.sweep_profile = _LazyGroup(run, "sweep_profile", _names(root, "sweep_profile"))
    run.t = run.read("t")
    return run
