"""Fleet accuracy statistics of a stored run: per output epoch (over the finite ships) and per ship.

A ship is *finite* when every error channel of it is finite at every epoch; only finite ships enter the epoch
statistics. Non-finite ships are kept in the per-ship table and flagged, never dropped silently.

Epoch statistics per channel (SI units of the channel, `UNITS`):
  mean, std    of the signed error (std with ddof=1; 0 for a single ship)
  rms          sqrt(mean(error^2))
  p50/p95/p99  numpy percentiles (method "linear") of |error|
  max          max |error|
`horiz` = sqrt(pos_n^2 + pos_e^2) is the horizontal radial error: its p50 is the CEP, its p95 the R95.

A ship is flagged *diverged* when, at any epoch (non-finite values ignored), one of
  horiz > DIVERGED_HORIZ_FACTOR x the median final horiz of the finite ships (only if that median is > 0),
  horiz > DIVERGED_HORIZ_M,
  |attitude error| (att_n/e/d, roll, pitch, heading) > DIVERGED_ATTITUDE_RAD.
Diverged ships that are finite stay in the statistics (their errors are real results of the run).
"""

from __future__ import annotations

import os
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
MAX_WORKERS = 2      # peak memory is about 5 x 8 bytes x ships x epochs per worker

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
def read_error(run, ch: str) -> np.ndarray:
    """(ships, epochs) error of one channel; reads Zarr directly so that a 10k-ship run is not cached 13 times."""
    if ch == "horiz":
        return horizontal_error(read_error(run, "pos_n"), read_error(run, "pos_e"))
    try:
        return np.asarray(run.root[f"error/{ch}"][...], dtype=np.float64)
    except KeyError:
        raise StoreError(f"{run.path}: error channel {ch!r} missing from the run store") from None


def horizontal_error(pos_n: np.ndarray, pos_e: np.ndarray) -> np.ndarray:
    return np.hypot(pos_n, pos_e)


def read_groups() -> list[tuple[str, ...]]:
    """Channels read and reduced together: pos_n and pos_e also give horiz. Largest group first (load balance)."""
    return [("pos_n", "pos_e", "horiz")] + [(ch,) for ch in ERROR_CHANNELS if ch not in ("pos_n", "pos_e")]


# -- statistics ------------------------------------------------------------------------------------------------
def finite_ships(x: np.ndarray) -> np.ndarray:
    return np.isfinite(x).all(axis=1)


def epoch_statistics(x: np.ndarray) -> dict[str, np.ndarray]:
    """EPOCH_STATS over the ships (rows) of a finite (ships, epochs) array."""
    n, epochs = x.shape
    if n == 0:
        return {name: np.full(epochs, np.nan) for name in EPOCH_STATS}
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.abs(x)
        result = {
            "mean": x.mean(axis=0),
            "std": x.std(axis=0, ddof=1) if n > 1 else np.zeros(epochs),
            "rms": np.sqrt(np.mean(x ** 2, axis=0)),
            "max": a.max(axis=0),
        }
        # `a` is a private temporary: let the partition reorder it instead of copying 8 bytes x ships x epochs
        result["p50"], result["p95"], result["p99"] = np.percentile(a, PERCENTILES, axis=0, method="linear",
                                                                    overwrite_input=True)
    return {name: result[name] for name in EPOCH_STATS}


def channel_statistics(x: np.ndarray, finite: np.ndarray, sample_ships: np.ndarray) -> ChannelStats:
    rows = x if finite.all() else x[finite]
    return ChannelStats(**epoch_statistics(rows), final=x[:, -1].copy(),
                        maxabs=np.fmax.reduce(np.abs(x), axis=1), samples=x[sample_ships].copy())


def lowest_ids(finite: np.ndarray, count: int = SAMPLE_SHIPS) -> np.ndarray:
    return np.flatnonzero(finite)[:count]


def group_statistics(run, group: tuple[str, ...]) -> dict[str, tuple[np.ndarray, ChannelStats]]:
    """(own finite-ship mask, ChannelStats over that mask) of each channel in a read group."""
    result, arrays = {}, {}
    for ch in group:
        x = horizontal_error(arrays.pop("pos_n"), arrays.pop("pos_e")) if ch == "horiz" else read_error(run, ch)
        if ch in ("pos_n", "pos_e"):
            arrays[ch] = x
        mask = finite_ships(x)
        result[ch] = (mask, channel_statistics(x, mask, lowest_ids(mask)))
        del x
    return result


def fleet_statistics(run, workers: int | None = None) -> FleetStats:
    """Read every error channel once (channels in parallel threads: Zarr decoding, numpy partitions and
    reductions release the GIL); a channel whose own finite-ship set differs from the fleet's is re-read."""
    workers = workers or min(MAX_WORKERS, os.cpu_count() or 1)
    with ThreadPoolExecutor(workers) as pool:
        results = list(pool.map(lambda group: group_statistics(run, group), read_groups()))
    masks = {ch: mask for result in results for ch, (mask, _) in result.items()}
    channels = {ch: next(r[ch][1] for r in results if ch in r) for ch in CHANNELS}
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
