"""What a run will cost before it starts: epochs, store size and an estimated run time on this
machine.

The run time is measured, not modelled: a short launch of the scenario's own fleet kernel on the CPU
(a few hundred ships, up to a thousand updates, after the kernels are loaded) gives the per-thread
rate, scaled to the cores and the fleet. Store writes and the one-off truth profile are not in the
estimate."""

from __future__ import annotations

import math
import time

from .devices import cpu_threads, load_kernels
from .fleet import PROFILE_INTERVAL, Fleet, truth_mode
from .physics.draws import sensor_term_fields
from .physics.channels import N_OUTPUT_CHANNELS, aided_channels, transfer_channels
from .scenario import Scenario
from .store import SENSOR_FIELDS

CALIBRATION_SHIPS = 256
CALIBRATION_STEPS = 1000


def store_estimate(sc: Scenario, record_imu=()) -> int:
    """Bytes of a run's arrays before compression (Blosc LZ4 saves 1.4x-2.5x on the stored
    channels): the epoch channels (the slaves' too), the sensor constants, the recorded increments
    (and transfer data) and the truth profile."""
    aided = len(aided_channels(sc.filter.scale_factor_states)) if sc.aided else 0
    slaves = 0
    if sc.transfer is not None:  # each slave's block, and its recorded data (engine/store.py)
        t = sc.transfer
        slaves = sum(len(transfer_channels(s.flexure_states, t.master_states)) for s in t.slaves)
        record_imu_transfer = len(record_imu) * (
            (sc.steps // t.every + 1) * 13 + len(t.slaves) * sc.steps * 18
        )
    else:
        record_imu_transfer = 0
    channels = sc.ships * sc.epochs * (N_OUTPUT_CHANNELS + aided + slaves)
    sensors = sc.ships * (
        3 * len(SENSOR_FIELDS)
        + sum(math.prod(shape) for shape, _ in sensor_term_fields(sc).values())
    )
    imu = len(record_imu) * 2 * sc.steps * 12
    profile = (int(sc.duration / PROFILE_INTERVAL) + 1) * 16 * (
        1 + (len(sc.sweep.labels) if sc.sweep else 0)
    ) + sc.epochs
    return 8 * (channels + sensors + imu + record_imu_transfer + profile)


def estimate_seconds(sc: Scenario, truth: str = "auto") -> dict:
    """Calibrated CPU kernel time of the whole fleet: {'seconds', 'rate_per_thread', 'threads',
    'truth'}."""
    mode = truth_mode(sc, truth)
    calibrated = (
        sc.sweep.scenarios[0] if sc.sweep is not None else sc
    )  # a sweep: its first value's kernel
    ships, steps = min(sc.ships, CALIBRATION_SHIPS), max(1, min(sc.steps, CALIBRATION_STEPS))
    load_kernels(["cpu"])
    fleet = Fleet(
        calibrated, 0, ships, "cpu", truth=mode, chunk_epochs=max(1, steps // sc.output_every)
    )
    fleet.start()
    fleet.advance(0, min(steps, 50))  # first touch of the buffers out of the timing
    start = time.perf_counter()
    fleet.advance(0, steps)
    rate = ships * steps / max(time.perf_counter() - start, 1e-9)
    threads = min(cpu_threads(), max(1, sc.ships))
    return {
        "seconds": sc.ships * sc.steps / (rate * threads),
        "rate_per_thread": rate,
        "threads": threads,
        "truth": mode,
    }


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"


def human_seconds(s: float) -> str:
    if not math.isfinite(s):
        return "unknown"
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 2 * 86400:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"
