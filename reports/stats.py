"""Fleet accuracy statistics of a stored run: per output epoch (over the finite ships) and per ship.

A ship is *finite* when every error channel of it is finite at every epoch; only finite ships enter the epoch
statistics. Non-finite ships are kept in the per-ship table and flagged, never dropped silently.

Epoch statistics per channel (SI units of the channel, `UNITS`):
  mean, std    of the signed error (std with ddof=1; 0 for a single ship)
  rms          sqrt(mean(error^2))
  p50/p95/p99  numpy percentiles (method "linear") of |error|
  max          max |error|
`horiz` = sqrt(pos_n^2 + pos_e^2) is the horizontal radial error: its p50 is the CEP, its p95 the R95.

A ship is flagged *diverged* when, at any epoch (NaN ignored; an inf is beyond every threshold), one of
  horiz > DIVERGED_HORIZ_FACTOR x the median final horiz of the finite ships (only if that median is > 0),
  horiz > DIVERGED_HORIZ_M,
  |attitude error| (att_n/e/d, roll, pitch, heading) > DIVERGED_ATTITUDE_RAD.
Diverged ships that are finite stay in the statistics (their errors are real results of the run).
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from fleetins.engine.store import CHANNEL_UNITS, ERROR_CHANNELS, SENSOR_FIELDS, StoreError

CHANNELS = ERROR_CHANNELS + ("horiz",)
UNITS = {**{ch: CHANNEL_UNITS[ch] for ch in ERROR_CHANNELS}, "horiz": "m"}
ATTITUDE_CHANNELS = ("att_n", "att_e", "att_d", "roll", "pitch", "heading")
EPOCH_STATS = ("mean", "std", "rms", "p50", "p95", "p99", "max")
PERCENTILES = (50.0, 95.0, 99.0)
SAMPLE_SHIPS = 5
MAX_WORKERS = 2      # each worker holds up to 3 buffers of 8 bytes x ships x epochs

DIVERGED_HORIZ_FACTOR = 1000.0
DIVERGED_HORIZ_M = 1e7
DIVERGED_ATTITUDE_RAD = 0.1

G0 = 9.80665
RAD_PER_S_TO_DEG_PER_H = 180.0 / np.pi * 3600.0
# per-ship sensor constant columns: (store field, column suffix, factor from the stored SI value)
SENSOR_COLUMNS = {
    "gyro_bias": ("degph", RAD_PER_S_TO_DEG_PER_H),
    "gyro_scale": ("ppm", 1e6),
    "accel_bias": ("ug", 1e6 / G0),
    "accel_scale": ("ppm", 1e6),
}


@dataclass
class ChannelStats:
    """Statistics of one channel: epoch arrays (epochs,), per-ship arrays (ships,), sample ship histories."""

    mean: np.ndarray
    std: np.ndarray
    rms: np.ndarray
    p50: np.ndarray
    p95: np.ndarray
    p99: np.ndarray
    max: np.ndarray
    final: np.ndarray          # signed error of every ship at the last epoch
    maxabs: np.ndarray         # max |error| of every ship over the run, non-finite values ignored
    samples: np.ndarray        # (len(FleetStats.sample_ships), epochs) signed error of the sample ships

    def epoch(self, name: str) -> np.ndarray:
        return getattr(self, name)


@dataclass
class FleetStats:
    """Everything the report needs: `stats[ch]` is the ChannelStats of a channel in CHANNELS."""

    t: np.ndarray
    channels: dict[str, ChannelStats]
    finite: np.ndarray                 # (ships,) bool
    diverged: np.ndarray               # (ships,) bool
    sample_ships: np.ndarray           # ids of the up to SAMPLE_SHIPS lowest-id finite ships
    sensors: dict[str, np.ndarray]     # column name -> (ships,) in report units (deg/h, ppm, ug)
    bounds: dict = field(default_factory=dict)   # channel -> bounds.Bound, filled by the generator

    def __getitem__(self, ch: str) -> ChannelStats:
        return self.channels[ch]

    @property
    def ships(self) -> int:
        return int(self.finite.size)

    @property
    def finite_ships(self) -> int:
        return int(self.finite.sum())


# -- reading ---------------------------------------------------------------------------------------------------
class Workspace:
    """Reusable float64 buffers of one worker thread: a fresh 100 MB array per channel costs more in page faults
    than the arithmetic done on it."""

    def __init__(self):
        self._flat = {}

    def array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        flat = self._flat.get(name)
        if flat is None or flat.size < size:
            flat = self._flat[name] = np.empty(size)
        return flat[:size].reshape(shape)


def read_error(run, ch: str, out: np.ndarray | None = None) -> np.ndarray:
    """(ships, epochs) error of one channel, read from Zarr directly (not cached in `run.error`, which would hold
    every channel of a 10k-ship run at once), into `out` when given."""
    if ch == "horiz":
        pos_n = read_error(run, "pos_n")
        return horizontal_error(pos_n, read_error(run, "pos_e"), out=pos_n)
    try:
        arr = run.root[f"error/{ch}"]
    except KeyError:
        raise StoreError(f"{run.path}: error channel {ch!r} missing from the run store") from None
    if out is None or out.shape != arr.shape or arr.dtype != np.float64:
        return np.asarray(arr[...], dtype=np.float64)
    return read_into(arr, out)


def read_into(arr, out: np.ndarray) -> np.ndarray:
    try:
        from zarr.core.buffer import cpu
        arr.get_basic_selection(Ellipsis, out=cpu.NDBuffer.from_numpy_array(out))
    except (ImportError, AttributeError, TypeError):       # a zarr without the out= buffer API
        out[...] = arr[...]
    return out


def horizontal_error(pos_n: np.ndarray, pos_e: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    return np.hypot(pos_n, pos_e, out=out)


def read_groups() -> list[tuple[str, ...]]:
    """Channels read and reduced together: pos_n and pos_e also give horiz. Largest group first (load balance)."""
    return [("pos_n", "pos_e", "horiz")] + [(ch,) for ch in ERROR_CHANNELS if ch not in ("pos_n", "pos_e")]


# -- statistics ------------------------------------------------------------------------------------------------
def finite_ships(x: np.ndarray) -> np.ndarray:
    return np.isfinite(x).all(axis=1)


def epoch_statistics(x: np.ndarray, work: Workspace | None = None) -> dict[str, np.ndarray]:
    """EPOCH_STATS over the ships (rows) of a finite (ships, epochs) array.

    The operations are numpy's own (std as np.std(ddof=1), rms as np.mean(x**2)) written out to run in one
    reused buffer; results are bit-identical to the plain numpy calls.
    """
    n, epochs = x.shape
    if n == 0:
        return {name: np.full(epochs, np.nan) for name in EPOCH_STATS}
    work = work or Workspace()
    w = work.array("scratch", x.shape)
    result = {}
    with np.errstate(over="ignore", invalid="ignore"):
        result["mean"] = x.mean(axis=0)
        np.subtract(x, result["mean"], out=w)
        np.square(w, out=w)
        result["std"] = np.sqrt(w.sum(axis=0) / (n - 1)) if n > 1 else np.zeros(epochs)
        np.square(x, out=w)
        result["rms"] = np.sqrt(w.mean(axis=0))
        # Sort |error| per epoch in a contiguous (epochs, ships) view of the same buffer before np.percentile:
        # numpy's SIMD sort is several times faster than the partition inside np.percentile, and percentiles
        # of the sorted rows are the same numbers.
        s = np.abs(x.T, out=work.array("scratch", (epochs, n)))
        s.sort(axis=1)
        result["max"] = s[:, -1].copy()
        result["p50"], result["p95"], result["p99"] = np.percentile(s, PERCENTILES, axis=1, method="linear",
                                                                    overwrite_input=True)
    return {name: result[name] for name in EPOCH_STATS}


def channel_statistics(x: np.ndarray, finite: np.ndarray, sample_ships: np.ndarray,
                       work: Workspace | None = None) -> ChannelStats:
    work = work or Workspace()
    maxabs = np.fmax.reduce(np.abs(x, out=work.array("scratch", x.shape)), axis=1)
    rows = x if finite.all() else x[finite]
    return ChannelStats(**epoch_statistics(rows, work), final=x[:, -1].copy(), maxabs=maxabs,
                        samples=x[sample_ships].copy())


def lowest_ids(finite: np.ndarray, count: int = SAMPLE_SHIPS) -> np.ndarray:
    return np.flatnonzero(finite)[:count]


def group_statistics(run, group: tuple[str, ...], work: Workspace) -> dict[str, tuple[np.ndarray, ChannelStats]]:
    """(own finite-ship mask, ChannelStats over that mask) of each channel in a read group.

    Nothing returned refers to the workspace buffers (ChannelStats holds copies)."""
    result, read = {}, {}
    for ch in group:
        if ch == "horiz":
            x = horizontal_error(read["pos_n"], read["pos_e"], out=read["pos_n"])
        else:
            shape = (int(run.meta["ships"]), int(run.t.size))
            x = read[ch] = read_error(run, ch, out=work.array(f"read{len(read)}", shape))
        mask = finite_ships(x)
        result[ch] = (mask, channel_statistics(x, mask, lowest_ids(mask), work))
    return result


def fleet_statistics(run, workers: int | None = None) -> FleetStats:
    """Read every error channel once (groups of channels in parallel threads: Zarr decoding, numpy partitions
    and reductions release the GIL); a channel whose own finite-ship set differs from the fleet's is re-read."""
    workers = workers or min(MAX_WORKERS, os.cpu_count() or 1)
    local = threading.local()

    def task(group):
        if not hasattr(local, "work"):
            local.work = Workspace()
        return group_statistics(run, group, local.work)

    with ThreadPoolExecutor(workers) as pool:
        results = {ch: value for result in pool.map(task, read_groups()) for ch, value in result.items()}
    masks = {ch: results[ch][0] for ch in CHANNELS}
    channels = {ch: results[ch][1] for ch in CHANNELS}
    finite = np.logical_and.reduce([masks[ch] for ch in CHANNELS])
    samples = lowest_ids(finite)
    for ch in CHANNELS:
        if not np.array_equal(masks[ch], finite):
            channels[ch] = channel_statistics(read_error(run, ch), finite, samples)
    return FleetStats(t=np.asarray(run.t, dtype=np.float64), channels=channels, finite=finite,
                      diverged=diverged_ships(channels, finite), sample_ships=samples,
                      sensors=sensor_columns(run, finite.size))


def diverged_ships(channels: dict[str, ChannelStats], finite: np.ndarray) -> np.ndarray:
    horiz = channels["horiz"]
    final = horiz.final[finite]
    median_final = float(np.median(final)) if final.size else np.nan
    with np.errstate(invalid="ignore"):
        diverged = horiz.maxabs > DIVERGED_HORIZ_M
        if median_final > 0:
            diverged |= horiz.maxabs > DIVERGED_HORIZ_FACTOR * median_final
        for ch in ATTITUDE_CHANNELS:
            diverged |= channels[ch].maxabs > DIVERGED_ATTITUDE_RAD
    return diverged


def sensor_columns(run, ships: int) -> dict[str, np.ndarray]:
    """Drawn sensor constants per ship in report units; NaN where the store holds none."""
    columns = {}
    for name in SENSOR_FIELDS:
        suffix, factor = SENSOR_COLUMNS[name]
        values = (np.asarray(run.sensors[name], dtype=np.float64) if name in run.sensors
                  else np.full((ships, 3), np.nan))
        for axis, label in enumerate("xyz"):
            columns[f"{name}_{label}_{suffix}"] = values[:, axis] * factor
    return columns


def cep_rate_nmi_per_h(t: np.ndarray, cep: np.ndarray) -> float:
    """Least-squares slope through the origin of CEP(t), in nmi/h."""
    ok = np.isfinite(cep)
    tt = float(np.dot(t[ok], t[ok]))
    if not ok.any() or tt == 0.0:
        return float("nan")
    return float(np.dot(t[ok], cep[ok]) / tt) * 3600.0 / 1852.0
