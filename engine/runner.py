"""The run lifecycle: a run directory is created from a scenario, its shards are computed (in
threads here, or as Dask tasks by engine/distributed.py) and it is marked complete.

A shard is a pure function of (scenario, seed, first ship, ship count): a Fleet of its ships
advances in time chunks aligned with the store's epoch chunks, writes its own store region (in the
background while the next chunk computes) and then marks itself done."""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import platform
import shutil
import threading
import time
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .devices import cpu_threads, load_kernels, resolve_devices, warp
from .errors import RunError
from .fleet import Fleet, shared_trajectory, truth_mode, truth_profile
from .physics.channels import (
    CHANNEL_UNITS,
    DISPLAY_UNITS,
    DIVERGED_ATTITUDE_RAD,
    DIVERGED_HORIZ_M,
    DIVERGED_VERTICAL_M,
    ERROR_CHANNELS,
    N_OUTPUT_CHANNELS,
    OUTPUT_CHANNELS,
    row,
)
from .physics.draws import sensor_term_fields
from .progress import BackgroundWriter, Progress
from .staging import ChunkStager, wrap_longitude
from .scenario import POLE_LIMIT_DEG, Scenario, parse_scenario
from .sizing import human_bytes, store_estimate
from .store import MAX_SHARDS, RunWriter, StoreError, check_store, load_run, meta_value

OUT_BUFFER_BYTES = 256 << 20  # bound on one shard's epoch buffer
CPU_SHARD_SHIPS = 2048  # most ships of a default CPU shard (one core's cache-friendly batch)
GPU_SHARD_SHIPS = 262144  # a GPU wants >= 128k threads in flight
CPU_LAUNCH_SHIP_STEPS = (
    1 << 22
)  # most ship-updates of one CPU launch (a few s): a stop waits at most one launch
# end-of-run summary: a ship is flagged diverged when at the last epoch one of these is exceeded
ATTITUDE_ERRORS = ("att_n", "att_e", "att_d", "roll", "pitch", "heading")

__all__ = [
    "RunError",
    "RunRequest",
    "DomainError",
    "RunInterrupted",
    "create_run",
    "complete_run",
    "repair_run",
    "run_fleet",
    "run_shards",
    "simulate_shard",
    "scenario_for",
    "final_error_summary",
]


class DomainError(RunError):
    """A truth trajectory that leaves the domain the models are valid in (the run stops; its
    complete shards stay)."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C: the in-flight shards stopped at their next time chunk; `done` of `total` shards are
    complete (and the run was marked complete if that is all of them)."""

    def __init__(
        self, done: int, total: int, complete: bool, how: str = "stopped at their next time chunk"
    ):
        super().__init__(done, total, complete, how)
        self.done, self.total, self.complete, self.how = done, total, complete, how


class ShardStopped(Exception):
    """A shard that stopped at a time chunk because the run is stopping (no marker; resume
    recomputes it)."""


# ----------------------------------------------------------------------------------------------
# shard plan
def default_shard_ships(ships: int, devices: list[str]) -> int:
    """Ships per shard such that the shards come in whole rounds of one per core (CPU) or per GPU,
    of equal size, each at most CPU_SHARD_SHIPS / GPU_SHARD_SHIPS ships (and at most MAX_SHARDS
    shards): every core stays busy to the end instead of one core computing a last, lone shard."""
    slots = cpu_threads() if devices[0] == "cpu" else len(devices)
    cap = CPU_SHARD_SHIPS if devices[0] == "cpu" else GPU_SHARD_SHIPS
    rounds = math.ceil(ships / (slots * cap))
    shards = max(1, min(ships, slots * rounds))
    return max(1, math.ceil(ships / shards), math.ceil(ships / MAX_SHARDS))


def default_epoch_chunk(shard_ships: int, epochs: int) -> int:
    per_epoch = N_OUTPUT_CHANNELS * 8 * shard_ships
    return int(max(1, min(128, epochs, OUT_BUFFER_BYTES // per_epoch)))


# -------------------------------------------------------------------------------------------------
# one shard
_TRUTH_ROWS = [k for k, c in enumerate(OUTPUT_CHANNELS) if c.group == "truth"]
_LAT_ROW = row("truth", "lat")
_POLE_LIMIT = math.radians(POLE_LIMIT_DEG)


def check_domain(buf: np.ndarray, epoch0: int, ship0: int, interval: float) -> None:
    """The truth of buffer epochs (channels, epochs, ships) inside the models' domain: finite,
    |latitude| within the validated POLE_LIMIT_DEG (the NED mechanization's tan L and 1/cos L break
    down at the pole)."""
    truth = buf[_TRUTH_ROWS]
    bad_finite = ~np.isfinite(truth).all(axis=0)
    with np.errstate(invalid="ignore"):
        bad_lat = np.abs(buf[_LAT_ROW]) > _POLE_LIMIT
    bad = bad_finite | bad_lat
    if not bad.any():
        return
    e, s = np.unravel_index(np.flatnonzero(bad.ravel())[0], bad.shape)
    t = (epoch0 + e) * interval
    if bad_finite[e, s]:
        why = "its true state is not finite (NaN or inf)"
    else:
        why = (
            f"its true latitude {math.degrees(buf[_LAT_ROW, e, s]):.4f} deg is beyond "
            f"+-{POLE_LIMIT_DEG:g} deg, "
            "where the NED mechanization is not valid"
        )
    raise DomainError(
        f"ship {ship0 + s} leaves the valid domain at t = {t:g} s: {why}; shorten run.duration or "
        "change the motion"
    )


def simulate_shard(
    sc: Scenario,
    writer: RunWriter,
    shard: int,
    device: str,
    *,
    progress=None,
    stop: threading.Event | None = None,
) -> dict:
    """Run ships [ship0, ship1) of the fleet over the whole duration and write their store region,
    one store chunk of epochs at a time (on the CPU in launches of at most CPU_LAUNCH_SHIP_STEPS
    ship-updates; the carried state makes any split bit-identical). Each launch's epochs go to a
    staging buffer (engine/staging.py); the host checks the previous launch's truth and hands
    complete store chunks to the writer pool while the device computes the next one. A sweep's shard
    may hold ships of several values: one Fleet per value's part, each filling its columns of the
    staging buffer. With `stop` set (Ctrl-C, another shard failing) the shard ends at its next
    launch, within one time chunk, without a marker (ShardStopped)."""
    wp = warp()
    ship0, ship1 = writer.shards[shard]
    n = ship1 - ship0
    record_all = list(writer.meta.get("record_imu", []))
    record_rows = {s: record_all.index(s) for s in record_all if ship0 <= s < ship1}
    mode = writer.meta.get("truth_mode", "per-ship")
    epochs, chunk, every = sc.epochs, int(writer.meta["epoch_chunk"]), sc.output_every
    pieces = sc.sweep.pieces(ship0, ship1) if sc.sweep is not None else [(ship0, ship1, sc)]
    started = time.perf_counter()
    clock = PhaseClock()
    stager = imu_writer = None
    try:
        with wp.ScopedDevice(device):
            fleets = [
                Fleet(
                    piece_sc,
                    a,
                    b,
                    device,
                    truth=mode,
                    chunk_epochs=chunk,
                    record_ships=[s for s in record_rows if a <= s < b],
                )
                for a, b, piece_sc in pieces
            ]
            stager = ChunkStager(
                writer, ship0, (fleets[0].output.epochs.shape[0], chunk, n), device
            )
            imu_writer = (
                BackgroundWriter() if record_rows else None
            )  # recorded increments: one writer, in order
            clock.lap("setup")

            def copy_out(arr, col0, n_ep):
                """Every fleet's launch into its ships' columns of the staging buffer; the last
                copy's event."""
                events = [
                    f.copy_epochs(arr, col0, n_ep, ship_offset=f.ship0 - ship0, width=n)
                    for f in fleets
                ]
                return events[-1]

            for fleet in fleets:
                fleet.start()
                if fleet.slaves is not None and fleet.record_ships:
                    for k, s in enumerate(fleet.record_ships):
                        imu_writer.submit(
                            writer.write_transfer_record,
                            record_rows[s],
                            0,
                            fleet.slaves.start_messages[k : k + 1],
                            [],
                            True,
                        )
            arr, host = stager.buffer(0)
            event = copy_out(arr, 0, 1)
            if event is not None:
                wp.synchronize_event(event)
            check_domain(host[:, :1], 0, ship0, sc.output_interval)
            if epochs == 1 or chunk == 1:
                stager.submit(0, 0, 1)
            pending = None  # the last launch: its epochs are being copied, not yet checked

            def settle(p):
                """Check a finished launch's truth; a launch that completes its store chunk has it
                written."""
                event, view, e0, base, e1, complete = p
                if event is not None:
                    wp.synchronize_event(event)
                clock.lap("device wait")
                check_domain(view[:, e0 - base : e1 - base], e0, ship0, sc.output_interval)
                if complete:
                    stager.submit(base // chunk, base, e1 - base)
                clock.lap("domain check")

            launch = (
                chunk
                if device != "cpu"
                else max(1, min(chunk, CPU_LAUNCH_SHIP_STEPS // (n * every)))
            )
            e = 1
            while e < epochs:
                if stop is not None and stop.is_set():
                    raise ShardStopped(shard)
                base = (e // chunk) * chunk
                chunk_end = min(base + chunk, epochs)
                e_end = min(
                    chunk_end, e + launch
                )  # a store chunk in launches of bounded work (stop latency)
                n_ep = e_end - e
                step0 = (e - 1) * every
                if (
                    e == base
                ):  # a new store chunk: the other staging buffer, once its old writes are done
                    clock.lap("launch")
                    arr, host = stager.buffer(base // chunk)
                    clock.lap("store wait")
                for fleet in fleets:
                    fleet.advance(step0, n_ep * every)
                event = copy_out(arr, e - base, n_ep)
                for fleet in fleets:
                    if fleet.record_ships:
                        rec = (
                            fleet.output.record.numpy().copy()
                        )  # before the next launch reuses the buffer
                        for k, s in enumerate(fleet.record_ships):
                            imu_writer.submit(
                                writer.write_imu,
                                record_rows[s],
                                2 * step0,
                                rec[k, : 2 * n_ep * every],
                            )
                        if fleet.slaves is not None:
                            records = fleet.slaves.records(n_ep * every)
                            for k, s in enumerate(fleet.record_ships):
                                link, per_slave = records[k]
                                imu_writer.submit(
                                    writer.write_transfer_record,
                                    record_rows[s],
                                    step0,
                                    link,
                                    per_slave,
                                )
                clock.lap("launch")
                if pending is not None:
                    settle(pending)  # overlaps the launch just queued on a GPU
                pending = (event, host, e, base, e_end, e_end == chunk_end)
                if progress is not None:
                    progress(n * n_ep * every)
                e = e_end
            if pending is not None:
                settle(pending)
    except BaseException:
        for w in (stager, imu_writer):
            if w is not None:
                w.abandon()
        raise
    stager.close()
    if imu_writer is not None:
        imu_writer.close()
    clock.lap("store wait")
    writer.write_sensors(
        ship0, fleets[0].sensors if sc.sweep is None else _joined_sensors(writer, fleets)
    )
    seconds = time.perf_counter() - started
    info = {
        "shard": shard,
        "ships": [ship0, ship1],
        "device": device,
        "seconds": seconds,
        "truth_mode": mode,
    }
    writer.mark_done(shard, info)
    clock.lap("checksums")
    info["phases_s"] = clock.rounded()
    return info


class PhaseClock:
    """Wall time of a shard by phase (setup, launch: queueing or running kernels and copies, device
    wait, domain check, store wait: the writer pool behind, checksums): what the host spends where,
    in the shard's info."""

    def __init__(self):
        self.t, self.phases = time.perf_counter(), {}

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.phases[phase] = self.phases.get(phase, 0.0) + now - self.t
        self.t = now

    def rounded(self) -> dict:
        return {k: round(v, 4) for k, v in self.phases.items()}


def _joined_sensors(writer: RunWriter, fleets: list[Fleet]) -> dict[str, np.ndarray]:
    """The sensor constants of a sweep shard's ships from the Fleets of its values: every array the
    store holds (a value whose model leaves a full-model term off drew none of it: its constant is
    0)."""
    names = [
        spec.path[len("sensors/") :] for spec in writer.specs if spec.path.startswith("sensors/")
    ]
    out = {}
    for name in names:
        parts = []
        for fleet in fleets:
            shape = next(s.shape[1:] for s in writer.specs if s.path == f"sensors/{name}")
            parts.append(fleet.sensors.get(name, np.zeros((fleet.ships, *shape))))
        out[name] = np.concatenate(parts, axis=0)
    return out


# ---------------------------------------------------------------------------------------------
# whole runs
def versions() -> dict:
    import zarr

    from importlib import metadata

    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {
        "fleetins": version("fleetins"),
        "warp": warp().config.version,
        "numpy": np.__version__,
        "zarr": zarr.__version__,
        "python": platform.python_version(),
    }


@dataclass
class RunRequest:
    """What a run needs besides the scenario; stored in run.json so that --resume can rebuild it."""

    perfect_imu: bool = False
    record_imu: tuple[int, ...] = ()
    truth: str = (
        "auto"  # "shared": one truth per trajectory; "per-ship": fused in every ship thread
    )
    overrides: dict = field(default_factory=dict)


def scenario_for(meta: dict, run_dir="") -> Scenario:
    """The scenario of a stored run, rebuilt from its TOML text and the command-line overrides."""
    text = meta_value(meta, "scenario_text", run_dir)
    overrides = meta.get("overrides", {})
    if not isinstance(text, str) or not isinstance(overrides, dict):
        raise StoreError(
            f"{Path(run_dir) / 'run.json'}: damaged run metadata: scenario_text or overrides"
        )
    try:
        sc = parse_scenario(text, meta.get("scenario_path", "<run.json>"), **overrides)
    except TypeError:
        raise StoreError(
            f"{Path(run_dir) / 'run.json'}: damaged run metadata: overrides {overrides!r}"
        ) from None
    stored = meta.get("scenario", {}).get("track")
    if sc.track is not None and stored is not None and sc.to_dict()["track"] != stored:
        raise StoreError(
            f"{sc.track.source}: the track file changed since the run {Path(run_dir)} was made "
            "(its points differ from the stored ones)"
        )
    return sc.perfect() if meta.get("perfect_imu") else sc


def _free_bytes(path: Path) -> int | None:
    p = Path(path).absolute()
    while not p.exists() and p.parent != p:
        p = p.parent
    try:
        usage = shutil.disk_usage(p)
    except OSError:
        return None
    return usage.free if usage.total > 0 else None  # a pseudo file system (/proc) tells nothing


def check_profile_domain(profile: dict) -> None:
    """Ship 0's truth profile (every 0.1 s over the whole run) inside the domain, before anything is
    computed."""
    lat = np.asarray(profile["lat"])
    state = np.column_stack(
        [np.asarray(profile[k]).reshape(len(lat), -1) for k in ("lat", "lon", "h", "vel_ned")]
    )
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(state).all(axis=1) | (np.abs(lat) > _POLE_LIMIT)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        t = float(profile["t"][k])
        why = (
            "its true state is not finite (NaN or inf)"
            if not np.isfinite(state[k]).all()
            else f"its true latitude {math.degrees(lat[k]):.4f} deg is beyond "
            f"+-{POLE_LIMIT_DEG:g} deg, where the NED "
            "mechanization is not valid"
        )
        raise DomainError(
            f"ship 0 leaves the valid domain at t = {t:g} s: {why}; shorten run.duration or change "
            "the motion"
        )


def plan_run(
    sc: Scenario, out_dir, request: "RunRequest", *, device: str, shard_ships: int | None = None
) -> dict:
    """Everything about a run that can be refused before its directory exists: devices, recorded
    ships, the shard plan, the storage it needs. Returns {"devices", "shard_ships", "bytes"}."""
    devices = resolve_devices(device)
    for s in request.record_imu:
        if not 0 <= s < sc.ships:
            raise RunError(f"--record-imu: ship {s} is not in the fleet (0..{sc.ships - 1})")
    shard = int(shard_ships) if shard_ships is not None else default_shard_ships(sc.ships, devices)
    if shard < 1:
        raise RunError("--shard-ships: must be >= 1")
    shards = math.ceil(sc.ships / shard)
    if shards > MAX_SHARDS:
        raise RunError(
            f"--shard-ships {shard}: {shards} shards of {sc.ships} ships is too many (at most "
            f"{MAX_SHARDS}); give at least {math.ceil(sc.ships / MAX_SHARDS)} ships per shard"
        )
    truth_mode(sc, request.truth)
    need = store_estimate(sc, request.record_imu)
    free = _free_bytes(Path(out_dir))
    if free is not None and need > free:
        raise RunError(
            f"{out_dir}: the run needs about {human_bytes(need)} of storage ({sc.ships} ships x "
            f"{sc.epochs} "
            f"epochs x {N_OUTPUT_CHANNELS} channels of float64, before compression) and only "
            f"{human_bytes(free)} "
            "are free there; use fewer ships, a shorter run.duration or a larger output_interval"
        )
    return {"devices": devices, "shard_ships": shard, "bytes": need}


def create_run(
    sc: Scenario,
    out_dir,
    request: RunRequest,
    *,
    device: str,
    shard_ships: int | None = None,
    epoch_chunk: int | None = None,
    hold_lock: bool = False,
    base=None,
) -> RunWriter:
    """Create a run directory (refused before anything is written if the plan is not possible). With
    `hold_lock` the returned writer keeps the run's lock (pass it to `complete_run`, then `close()`
    it). `base`: `store.creation_base(out_dir)` taken when the caller checked `out_dir` (default:
    now)."""
    plan = plan_run(sc, out_dir, request, device=device, shard_ships=shard_ships)
    devices, shard = plan["devices"], plan["shard_ships"]
    # the stored overrides pin ships, seed and duration, so that --resume rebuilds exactly this
    # scenario
    request = dataclasses.replace(
        request,
        overrides={
            **request.overrides,
            "ships": sc.ships,
            "seed": sc.seed,
            "duration": sc.duration,
        },
    )
    if request.perfect_imu:
        sc = sc.perfect()
    meta = {
        "ships": sc.ships,
        "seed": sc.seed,
        "dt": sc.dt,
        "duration": sc.duration,
        "output_interval": sc.output_interval,
        "steps": sc.steps,
        "output_every": sc.output_every,
        "algorithm": sc.algorithm,
        "vertical_channel": sc.vertical_channel,
        "scenario": sc.to_dict(),
        "scenario_text": sc.text,
        "scenario_path": sc.path,
        "overrides": request.overrides,
        "perfect_imu": request.perfect_imu,
        "truth_mode": truth_mode(sc, request.truth),
        "device": ",".join(devices),
        "device_request": device,
        "versions": versions(),
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "host": platform.node(),
    }
    if sc.sweep is not None:
        meta["sweep"] = dict(
            sc.sweep.summary(), scenarios=[block.to_dict() for block in sc.sweep.scenarios]
        )
    if sc.aided:
        meta["aided"] = (
            True  # the store holds the filter's groups (engine.physics.channels AIDED_CHANNELS)
        )
        if sc.filter.scale_factor_states:  # and its scale-factor channels (aided_channels)
            meta["scale_factor_states"] = list(sc.filter.scale_factor_states)
    if sc.transfer is not None:  # each slave's block (engine.physics.channels epoch_channels)
        meta["transfer"] = [
            {
                "name": slave.name,
                "flexure_states": slave.flexure_states,
                "master_states": sc.transfer.master_states,
            }
            for slave in sc.transfer.slaves
        ]
        meta["transfer_link_every"] = sc.transfer.every
    t = np.arange(sc.epochs) * sc.output_interval
    profile = stored_profile(sc)
    return RunWriter.create(
        out_dir,
        meta,
        t=t,
        shard_ships=shard,
        epoch_chunk=int(epoch_chunk or default_epoch_chunk(shard, sc.epochs)),
        record_ships=tuple(request.record_imu),
        imu_samples=2 * sc.steps,
        profile=profile,
        hold_lock=hold_lock,
        sensor_terms=sensor_term_fields(sc),
        sweep_profiles=stored_sweep_profiles(sc, profile),
        base=base,
    )


def stored_profile(sc: Scenario, ship: int = 0) -> dict:
    """A ship's (default ship 0's) truth profile as stored (longitude wrapped), checked to stay in
    the valid domain."""
    profile = truth_profile(sc, ship=ship)
    check_profile_domain(profile)
    wrap_longitude(profile["lon"])
    return profile


def _trajectory_only(sc: Scenario) -> Scenario:
    """The scenario without what leaves the truth unchanged (the sensors, the strapdown algorithm
    and its vertical channel), to compare the motion of two values of a sweep."""
    return dataclasses.replace(sc.perfect(), algorithm="", vertical_channel="")


def stored_sweep_profiles(sc: Scenario, profile: dict) -> dict | None:
    """A sweep's truth profile of each value's first ship, stacked (value, sample[, component]); a
    value whose ships all follow ship 0's trajectory (the motion is not swept) takes ship 0's
    `profile`. None without a sweep."""
    if sc.sweep is None:
        return None
    first = _trajectory_only(sc.sweep.scenarios[0])
    profiles = []
    for (ship, _), block in zip(sc.sweep.ranges(), sc.sweep.scenarios):
        same = shared_trajectory(block) and _trajectory_only(block) == first
        profiles.append(profile if same or ship == 0 else stored_profile(block, ship))
    return {name: np.stack([p[name] for p in profiles]) for name in profile}


def run_shards(
    writer: RunWriter,
    sc: Scenario,
    device: str,
    *,
    shards=None,
    progress: Progress | None = None,
    threads: int | None = None,
    stop: threading.Event | None = None,
) -> list[dict]:
    """Compute the given (default: all missing) shards with one worker thread per core or per GPU.
    If a shard fails or Ctrl-C arrives, every in-flight shard stops at its next time chunk (complete
    shards keep their markers) and the error is raised once they have."""
    devices = resolve_devices(device)
    todo = (
        sorted(set(range(len(writer.shards))) - writer.done_shards())
        if shards is None
        else list(shards)
    )
    if not todo:
        return []
    load_kernels(devices)
    workers = threads or (cpu_threads() if devices == ["cpu"] else len(devices))
    stop = stop or threading.Event()
    pool = ThreadPoolExecutor(max_workers=workers)
    futures = [
        pool.submit(
            simulate_shard, sc, writer, s, devices[k % len(devices)], progress=progress, stop=stop
        )
        for k, s in enumerate(todo)
    ]
    try:
        wait(futures, return_when=FIRST_EXCEPTION)
    except BaseException:  # Ctrl-C: stop at the next chunk, keep what is complete
        _stop(pool, futures, stop)
        raise
    failed = [f for f in futures if f.done() and not f.cancelled() and f.exception() is not None]
    if failed:
        _stop(pool, futures, stop)
        errors = [f.exception() for f in failed if not isinstance(f.exception(), ShardStopped)]
        raise errors[0] if errors else failed[0].exception()
    pool.shutdown()
    return [f.result() for f in futures]


def _stop(pool: ThreadPoolExecutor, futures, stop: threading.Event) -> None:
    stop.set()
    for f in futures:
        f.cancel()
    pool.shutdown(wait=True)


def run_fleet(
    sc: Scenario,
    out_dir,
    *,
    device: str = "auto",
    shard_ships: int | None = None,
    perfect_imu: bool = False,
    record_imu=(),
    overrides=None,
    progress: bool = True,
    threads: int | None = None,
    epoch_chunk: int | None = None,
    truth: str = "auto",
) -> Path:
    """Run a whole fleet into a new run directory (holding its lock throughout); returns its
    path."""
    # the stored overrides pin ships, seed and duration, so --resume rebuilds exactly this scenario
    pinned = {"ships": sc.ships, "seed": sc.seed, "duration": sc.duration, **dict(overrides or {})}
    request = RunRequest(
        perfect_imu=perfect_imu, record_imu=tuple(record_imu), overrides=pinned, truth=truth
    )
    with create_run(
        sc,
        out_dir,
        request,
        device=device,
        shard_ships=shard_ships,
        epoch_chunk=epoch_chunk,
        hold_lock=True,
    ) as writer:
        return complete_run(writer, device=device, progress=progress, threads=threads)


def complete_run(
    run, *, device: str | None = None, progress: bool = True, threads: int | None = None
) -> Path:
    """Compute every missing shard of a run (a new one or an interrupted one) and mark it complete.
    `run` is a run directory (its lock is taken for the call) or a RunWriter that holds the lock.
    Ctrl-C raises RunInterrupted once the in-flight shards have stopped."""
    if isinstance(run, RunWriter):
        return _complete(run, device, progress, threads)
    with RunWriter(run, lock=True) as writer:
        return _complete(writer, device, progress, threads)


def _complete(writer: RunWriter, device, progress, threads) -> Path:
    sc = scenario_for(writer.meta, writer.run_dir)
    device = device or writer.meta.get("device_request", "auto")
    done = writer.done_shards()
    missing = len(writer.shards) - len(done)
    bar = Progress(
        sum(b - a for i, (a, b) in enumerate(writer.shards) if i not in done) * sc.steps,
        enabled=progress,
    )
    started = time.perf_counter()
    try:
        run_shards(writer, sc, device, progress=bar)
    except KeyboardInterrupt:
        bar.close()
        now = len(writer.done_shards())
        complete = now == len(writer.shards)
        if complete:
            writer.finish(
                wall_seconds=round(time.perf_counter() - started, 3), shards_computed_last=missing
            )
        raise RunInterrupted(now, len(writer.shards), complete) from None
    finally:
        bar.close()
    writer.finish(
        wall_seconds=round(time.perf_counter() - started, 3), shards_computed_last=missing
    )
    return writer.where


def repair_run(writer: RunWriter) -> dict:
    """Find storage damage (full check) and undo it: restore missing array metadata, rewrite t and
    the truth profile if they are damaged, and forget the damaged shards so that `complete_run`
    recomputes just those (the results are bit-identical: a shard is a pure function of the
    scenario, the seed and its ships). A chunk path of those shards that is not a file (a
    directory, a link) is removed first; a run of the release before checksums is signed. Returns
    {"restored": arrays, "shards": shards to recompute, "created": bool, "cleared": chunk paths
    removed}."""
    # run.json is what every check trusts: the writer verified it as it opened the run (its
    # checksum, or a legacy run's recomputation), so nothing here rebuilds the run from an edit
    restored = writer.restore_layout()
    damage = check_store(writer.run_dir, writer.meta, full=True)
    if damage.layout:
        raise StoreError(f"{writer.run_dir}: cannot restore the store layout ({damage.layout[0]})")
    if damage.created:
        sc = scenario_for(writer.meta, writer.run_dir)
        profile = stored_profile(sc)
        writer.rewrite_created(
            np.arange(sc.epochs) * sc.output_interval, profile, stored_sweep_profiles(sc, profile)
        )
    bad = sorted(damage.shards)
    # a chunk path that became a directory (or a link) is cleared for the shard to write it again
    cleared = writer.clear_chunk_paths(bad)
    writer.sign_legacy(skip=bad)
    if bad or damage.created or restored:
        writer.discard(bad)
        writer.mark_incomplete()
    return {
        "restored": restored,
        "shards": bad,
        "created": bool(damage.created),
        "cleared": cleared,
    }


def final_error_summary(run_dir) -> dict:
    """The last epoch's absolute errors in display units over the finite ships: {"rows": [(channel,
    unit, median, p95)], "ships", "nonfinite": ship ids with a non-finite error, "diverged": ship
    ids beyond the DIVERGED_* criteria (horizontal, vertical or attitude), "sweep": [(value label,
    first ship, end, horiz median, p95)] of each swept value's finite ships (empty without a
    sweep)}."""
    run = load_run(run_dir)
    last = {ch: run.read(f"error/{ch}", (slice(None), -1)) for ch in ERROR_CHANNELS}
    horiz = np.hypot(last["pos_n"], last["pos_e"])
    finite = np.logical_and.reduce([np.isfinite(v) for v in last.values()])
    with np.errstate(invalid="ignore"):
        diverged = (horiz > DIVERGED_HORIZ_M) | (np.abs(last["pos_d"]) > DIVERGED_VERTICAL_M)
        for ch in ATTITUDE_ERRORS:
            diverged |= np.abs(last[ch]) > DIVERGED_ATTITUDE_RAD
    diverged &= finite

    def stats(values):
        kept = values[finite]
        return (
            (float(np.median(kept)), float(np.percentile(kept, 95)))
            if kept.size
            else (math.nan, math.nan)
        )

    rows = []
    for ch in ERROR_CHANNELS:
        k, label = DISPLAY_UNITS[CHANNEL_UNITS[ch]]
        rows.append((ch, label, *stats(np.abs(last[ch]) * k)))
    rows.append(("horiz", "m", *stats(horiz)))
    by_value = []
    for label, (a, b) in zip(
        *(
            (run.meta["sweep"]["labels"], run.meta["sweep"]["ranges"])
            if "sweep" in run.meta
            else ((), ())
        )
    ):
        kept = horiz[a:b][finite[a:b]]
        by_value.append(
            (
                label,
                a,
                b,
                *(
                    (float(np.median(kept)), float(np.percentile(kept, 95)))
                    if kept.size
                    else (math.nan, math.nan)
                ),
            )
        )
    return {
        "rows": rows,
        "ships": int(finite.size),
        "nonfinite": np.flatnonzero(~finite).tolist(),
        "diverged": np.flatnonzero(diverged).tolist(),
        "sweep": by_value,
    }
