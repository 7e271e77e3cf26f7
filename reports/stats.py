"""Fleet accuracy statistics of a stored run: per output epoch (over the finite ships) and per ship.

A ship is *finite* when every error channel of it is finite at every epoch; only finite ships enter
the epoch statistics. Non-finite ships are kept in the per-ship table and flagged, never dropped
silently.

Epoch statistics per channel (SI units of the channel, `UNITS`):
  mean, std    of the signed error (std with ddof=1; 0 for a single ship)
  rms          sqrt(mean(error^2))
  p50/p95/p99  numpy percentiles (method "linear") of |error|
  max          max |error|
`horiz` = sqrt(pos_n^2 + pos_e^2) is the horizontal radial error: its p50 is the CEP, its p95 the
R95.

Confidence intervals (CI_FIELDS, per epoch): the distribution-free order-statistic interval [X_(l),
X_(u)] of the sorted |error| of the n ships that holds the true p50 (p95) of the population the
ships are drawn from with probability >= CI_LEVEL (equal tails; `order_statistic_ranks`). Where n is
too small for a rank on one side that limit is NaN: the upper limit of p95 needs n >= 72 ships at
95%, any limit of p50 n >= 6.

A ship is flagged *diverged* when, at any epoch of the whole run (NaN ignored; an inf is beyond
every threshold), its error passes a physical limit (engine.physics.channels, the engine's own):
  horiz > DIVERGED_HORIZ_M,
  |pos_d| > DIVERGED_VERTICAL_M (a free vertical channel run away),
  |attitude error| (att_n/e/d, roll, pitch, heading) > DIVERGED_ATTITUDE_RAD (small angles no more),
or, where the linear theory applies (free inertial: `theory_diverged`), horiz passes
DIVERGED_THEORY_FACTOR x the largest 2DRMS the theory predicts over the run. Nothing is judged
against the fleet's final error: an aided fleet's final error says nothing of its worst epoch.
Diverged ships that are finite stay in the statistics (their errors are real results of the run).

Memory: the error channels are streamed in read blocks of epochs (every ship; a multiple of the
store's epoch chunk where one fits, so that every chunk is decoded once), each reduced in compute
blocks of at most COMPUTE_BLOCK epochs. The widths keep the (ships, block) float64 buffers of all
worker threads together within `memory_budget` (DEFAULT_MEMORY_BUDGET bytes) for any ships x epochs,
unless even blocks of MIN_BLOCK epochs do not fit; Zarr's decoded chunks in flight and the O(ships +
epochs) results come on top. Epoch statistics are columnwise, so each block gives its epochs' final
values; the per-ship values (finite flag, max |error|, final error, sample-ship histories)
accumulate over the blocks. The first pass takes every ship as finite. Only if some ship turns out
non-finite does a second pass read the run again and redo the epoch statistics and sample histories
of every channel over the finite ships (an excluded ship changes every channel at every epoch). The
numbers are bit-identical to numpy's reductions over whole (ships, epochs) arrays."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from fleetins.engine.physics.channels import (
    CHANNEL_UNITS,
    DIVERGED_ATTITUDE_RAD,
    DIVERGED_HORIZ_M,
    DIVERGED_VERTICAL_M,
    ERROR_CHANNELS,
)
from fleetins.engine.physics.constants import G0, SCHULER_RATE
from fleetins.engine.store import SENSOR_FIELDS, StoreError

CHANNELS = ERROR_CHANNELS + ("horiz",)
UNITS = {**{ch: CHANNEL_UNITS[ch] for ch in ERROR_CHANNELS}, "horiz": "m"}
ATTITUDE_CHANNELS = ("att_n", "att_e", "att_d", "roll", "pitch", "heading")
EPOCH_STATS = ("mean", "std", "rms", "p50", "p95", "p99", "max")
PERCENTILES = (50.0, 95.0, 99.0)
CI_LEVEL = 0.95
CI_FIELDS = (
    "p50_lo",
    "p50_hi",
    "p95_lo",
    "p95_hi",
)  # order-statistic confidence limits, see the docstring
SAMPLE_SHIPS = 5
MAX_WORKERS = 2
DEFAULT_MEMORY_BUDGET = 512 << 20
COMPUTE_BLOCK = 16  # epochs reduced at a time: narrow blocks transpose and sort in cache
COMPUTE_BUFFERS = (
    2  # per worker, (ships, compute block) each: a contiguous copy of the block and the scratch
)
MIN_BLOCK = 2  # epochs; see epoch_blocks

DIVERGED_THEORY_FACTOR = 100.0  # x the theory's largest 2DRMS: a 200-sigma ship

RAD_PER_S_TO_DEG_PER_H = 180.0 / np.pi * 3600.0
# per-ship sensor constant columns: (store field, column suffix, factor from the stored SI value)
SENSOR_COLUMNS = {
    "gyro_bias": ("deg_h", RAD_PER_S_TO_DEG_PER_H),
    "gyro_scale": ("ppm", 1e6),
    "accel_bias": ("ug", 1e6 / G0),
    "accel_scale": ("ppm", 1e6),
}


@dataclass
class ChannelStats:
    """Statistics of one channel: epoch arrays (epochs,), per-ship arrays (ships,), sample ship
    histories."""

    mean: np.ndarray
    std: np.ndarray
    rms: np.ndarray
    p50: np.ndarray
    p95: np.ndarray
    p99: np.ndarray
    max: np.ndarray
    final: np.ndarray  # signed error of every ship at the last epoch
    maxabs: np.ndarray  # max |error| of every ship over the run, non-finite values ignored
    samples: np.ndarray  # (len(FleetStats.sample_ships), epochs) signed error of the sample ships
    p50_lo: np.ndarray = (
        None  # CI_LEVEL confidence limits of p50 and p95 (epochs,), NaN where n is too small
    )
    p50_hi: np.ndarray = None
    p95_lo: np.ndarray = None
    p95_hi: np.ndarray = None

    def epoch(self, name: str) -> np.ndarray:
        return getattr(self, name)


@dataclass
class FleetStats:
    """Everything the report needs: `stats[ch]` is the ChannelStats of a channel in CHANNELS."""

    t: np.ndarray
    channels: dict[str, ChannelStats]
    finite: np.ndarray  # (ships,) bool
    diverged: np.ndarray  # (ships,) bool
    sample_ships: np.ndarray  # ids of the up to SAMPLE_SHIPS lowest-id finite ships
    sensors: dict[str, np.ndarray]  # column name -> (ships,) in report units (deg/h, ppm, ug)
    bounds: dict = field(default_factory=dict)  # channel -> bounds.Bound, filled by the generator
    prediction: object = None  # prediction.Prediction (linear theory), filled by the generator
    held: tuple = ()  # channels held at the truth reference (identically zero)
    imu: object = None  # imu.ImuRecord of the first recorded ship, filled by the generator
    sweep: list | None = None  # sweep.Group per swept value (a sweep), filled by the generator

    def __getitem__(self, ch: str) -> ChannelStats:
        return self.channels[ch]

    @property
    def ships(self) -> int:
        return int(self.finite.size)

    @property
    def finite_ships(self) -> int:
        return int(self.finite.sum())


# -- blocks of epochs ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Blocks:
    """Epoch blocks: `read` from Zarr into (ships, read block) buffers, each reduced in compute
    blocks of at most `compute` epochs."""

    read: list[slice]
    compute: int

    def parts(self, cols: slice) -> list[tuple[slice, slice]]:
        """(columns of the read buffer, epochs) of the compute blocks of the read block `cols`."""
        return [
            (part, slice(cols.start + part.start, cols.start + part.stop))
            for part in epoch_blocks(cols.stop - cols.start, self.compute)
        ]


def read_groups() -> list[tuple[str, ...]]:
    """Channels read and reduced together: pos_n and pos_e also give horiz. Largest group first
    (load balance)."""
    return [("pos_n", "pos_e", "horiz")] + [
        (ch,) for ch in ERROR_CHANNELS if ch not in ("pos_n", "pos_e")
    ]


def read_buffers(group: tuple[str, ...]) -> int:
    """(ships, read block) float64 buffers a worker holds for a read group: one per channel read."""
    return sum(ch != "horiz" for ch in group)


def block_widths(
    ships: int, epochs: int, chunk: int, budget: int, reads: int, computes: int
) -> tuple[int, int]:
    """(read, compute) epochs per block such that `reads` (ships, read) and `computes` (ships,
    compute) float64 buffers fit in `budget` bytes. A read block is a multiple of the epoch chunk
    where one chunk fits (every chunk is then decoded once), else as wide as fits."""
    column = 8 * max(ships, 1)
    compute = max(MIN_BLOCK, min(COMPUTE_BLOCK, budget // (column * (reads + computes))))
    fit = (budget - column * computes * compute) // (column * reads)
    read = min(epochs, max(MIN_BLOCK, fit // chunk * chunk if fit >= chunk else fit))
    return read, min(compute, read)


def epoch_blocks(epochs: int, width: int) -> list[slice]:
    """Consecutive blocks of `width` epochs. A last block of one epoch is widened back to MIN_BLOCK
    (one epoch is computed twice): numpy sums a single column pairwise but the columns of a wider
    array row by row, so a one-column block would change the last bits of its sums."""
    blocks = [slice(a, min(a + width, epochs)) for a in range(0, epochs, width)]
    if len(blocks) > 1 and blocks[-1].stop - blocks[-1].start == 1:
        blocks[-1] = slice(epochs - MIN_BLOCK, epochs)
    return blocks


def plan_blocks(run, budget: int, workers: int) -> Blocks:
    """Blocks such that the buffers of the `workers` most demanding read groups, held at once, fit
    the budget."""
    reads = sum(sorted(map(read_buffers, read_groups()), reverse=True)[:workers])
    arr = error_array(run, ERROR_CHANNELS[0])
    ships, epochs = arr.shape
    read, compute = block_widths(
        ships, epochs, arr.chunks[1], budget, reads, COMPUTE_BUFFERS * workers
    )
    return Blocks(epoch_blocks(epochs, read), compute)


# -- reading ---------------------------------------------------------------------------------------
class Workspace:
    """Reusable float64 buffers of one worker thread: a fresh array per block costs more in page
    faults than the arithmetic done on it."""

    def __init__(self):
        self._flat = {}

    def array(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        flat = self._flat.get(name)
        if flat is None or flat.size < size:
            flat = self._flat[name] = np.empty(size)
        return flat[:size].reshape(shape)


def error_array(run, ch: str):
    """The Zarr array of one error channel, read directly (not through `run.error`, which caches
    whole channels)."""
    try:
        return run.root[f"error/{ch}"]
    except KeyError:
        raise StoreError(f"{run.path}: error channel {ch!r} missing from the run store") from None


def read_columns(arr, cols: slice, out: np.ndarray) -> np.ndarray:
    """Epochs `cols` of an error channel's Zarr array, every ship, into the (ships, block) float64
    array `out`."""
    selection = (slice(None), cols)
    if arr.dtype == np.float64:
        try:
            from zarr.core.buffer import cpu

            arr.get_basic_selection(selection, out=cpu.NDBuffer.from_numpy_array(out))
            return out
        except (ImportError, AttributeError, TypeError):  # a zarr without the out= buffer API
            pass
    out[...] = arr[selection]
    return out


def horizontal_error(
    pos_n: np.ndarray, pos_e: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    return np.hypot(pos_n, pos_e, out=out)


def group_arrays(run, group: tuple[str, ...]) -> dict:
    """The Zarr arrays of the channels read for a group, opened once per pass (each opening reads
    metadata)."""
    return {ch: error_array(run, ch) for ch in group if ch != "horiz"}


def group_columns(
    group: tuple[str, ...], arrays: dict, cols: slice, work: Workspace
) -> Iterator[tuple[str, np.ndarray]]:
    """(channel, (ships, block) error in a workspace buffer) of each channel of a read group over
    the epochs `cols`; horiz overwrites pos_n's buffer, so pos_n must be used up before the next
    item is asked for."""
    read = {}
    for ch in group:
        if ch == "horiz":
            x = horizontal_error(read["pos_n"], read["pos_e"], out=read["pos_n"])
        else:
            shape = (arrays[ch].shape[0], cols.stop - cols.start)
            x = read[ch] = read_columns(arrays[ch], cols, work.array(f"read{len(read)}", shape))
        yield ch, x


# -- statistics ------------------------------------------------------------------------------------
def epoch_statistics(x: np.ndarray, work: Workspace | None = None) -> dict[str, np.ndarray]:
    """EPOCH_STATS over the ships (rows) of a finite (ships, epochs) array.

    The operations are numpy's own (std as np.std(ddof=1), rms as np.mean(x**2)) written out to run
    in one reused buffer; results are bit-identical to the plain numpy calls."""
    n, epochs = x.shape
    if n == 0:
        return {name: np.full(epochs, np.nan) for name in EPOCH_STATS + CI_FIELDS}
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
        # Sort |error| per epoch in a contiguous (epochs, ships) view of the same buffer before
        # np.percentile: numpy's SIMD sort is several times faster than the partition inside
        # np.percentile, and percentiles of the sorted rows are the same numbers.
        s = np.abs(x.T, out=work.array("scratch", (epochs, n)))
        s.sort(axis=1)
        result["max"] = s[:, -1].copy()
        for name, ranks in zip(CI_FIELDS, confidence_ranks(n)):
            result[name] = s[:, ranks - 1].copy() if ranks else np.full(epochs, np.nan)
        result["p50"], result["p95"], result["p99"] = np.percentile(
            s, PERCENTILES, axis=1, method="linear", overwrite_input=True
        )
    return {name: result[name] for name in EPOCH_STATS + CI_FIELDS}


def store_columns(stats: ChannelStats, cols: slice, values: dict[str, np.ndarray]) -> None:
    for name, column_values in values.items():
        getattr(stats, name)[cols] = column_values


def empty_channel(ships: int, epochs: int, samples: int) -> ChannelStats:
    """A ChannelStats to fill block by block (max |error| starts all-NaN, which np.fmax ignores)."""
    return ChannelStats(
        **{name: np.full(epochs, np.nan) for name in EPOCH_STATS + CI_FIELDS},
        final=np.full(ships, np.nan),
        maxabs=np.full(ships, np.nan),
        samples=np.full((samples, epochs), np.nan),
    )


def accumulate(stats: ChannelStats, finite: np.ndarray, x: np.ndarray) -> None:
    """Max |error| and finite flag of every ship over one read block of a channel, into its
    ChannelStats and its own finite-ship mask, by row reductions of the block itself (no |error|
    buffer)."""
    low = np.fmin.reduce(x, axis=1)
    # max |x| = max(max x, -min x) with NaN ignored; np.abs turns -0.0 and -NaN into the +0.0 and
    # +NaN of |x|
    np.fmax(stats.maxabs, np.abs(np.fmax(np.fmax.reduce(x, axis=1), -low)), out=stats.maxabs)
    # np.maximum propagates NaN and shows +inf; np.fmin shows -inf
    finite &= np.isfinite(np.maximum.reduce(x, axis=1)) & np.isfinite(low)


def reduce_epochs(
    stats: ChannelStats,
    blocks: Blocks,
    cols: slice,
    x: np.ndarray,
    finite: np.ndarray | None,
    work: Workspace,
) -> None:
    """Epoch statistics of the read block `cols` of a channel over every ship (finite None) or the
    finite ones, each compute block copied to a contiguous buffer first: numpy reduces a strided
    view several times slower."""
    rows = x.shape[0] if finite is None else int(finite.sum())
    for part, span in blocks.parts(cols):
        block = work.array("block", (rows, part.stop - part.start))
        if finite is None:
            np.copyto(block, x[:, part])
        else:
            np.compress(finite, x[:, part], axis=0, out=block)
        store_columns(stats, span, epoch_statistics(block, work))


def first_pass(
    group: tuple[str, ...],
    work: Workspace,
    run,
    blocks: Blocks,
    channels: dict[str, ChannelStats],
    masks: dict[str, np.ndarray],
    nonfinite: threading.Event,
) -> None:
    """Per-ship values of the channels of a read group (sample histories of the lowest ids, the
    sample ships when every ship is finite), and their epoch statistics over every ship until some
    ship of any channel turns out non-finite (from then on they are left to the second pass)."""
    arrays = group_arrays(run, group)
    for cols in blocks.read:
        for ch, x in group_columns(group, arrays, cols, work):
            stats = channels[ch]
            stats.samples[:, cols] = x[: len(stats.samples)]
            if cols.stop == stats.mean.size:
                stats.final[:] = x[:, -1]
            accumulate(stats, masks[ch], x)
            if not masks[ch].all():
                nonfinite.set()
            if not nonfinite.is_set():
                reduce_epochs(stats, blocks, cols, x, None, work)


def second_pass(
    group: tuple[str, ...],
    work: Workspace,
    run,
    blocks: Blocks,
    channels: dict[str, ChannelStats],
    finite: np.ndarray,
    sample_ships: np.ndarray,
) -> None:
    """Epoch statistics over the finite ships and the sample ships' histories of the channels of a
    read group."""
    arrays = group_arrays(run, group)
    for cols in blocks.read:
        for ch, x in group_columns(group, arrays, cols, work):
            channels[ch].samples[:, cols] = x[sample_ships]
            reduce_epochs(channels[ch], blocks, cols, x, finite, work)


def lowest_ids(finite: np.ndarray, count: int = SAMPLE_SHIPS) -> np.ndarray:
    return np.flatnonzero(finite)[:count]


def for_each_group(workers: int, task, *args) -> None:
    """task(group, workspace, *args) for every read group in `workers` threads, a workspace each
    (Zarr decoding and numpy's reductions and sorts release the GIL); the workspaces go with the
    threads."""
    local = threading.local()

    def run_task(group):
        if not hasattr(local, "work"):
            local.work = Workspace()
        task(group, local.work, *args)

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(run_task, read_groups()))


def fleet_statistics(
    run, workers: int | None = None, memory_budget: int | None = None
) -> FleetStats:
    """Stream every error channel once (twice if some ship is non-finite), groups of channels in
    parallel threads, the block buffers of each pass within `memory_budget` bytes (default
    DEFAULT_MEMORY_BUDGET)."""
    workers = workers or min(MAX_WORKERS, os.cpu_count() or 1)
    budget = DEFAULT_MEMORY_BUDGET if memory_budget is None else int(memory_budget)
    if budget <= 0:
        raise ValueError(f"memory budget must be > 0 bytes, got {memory_budget}")
    ships, epochs = error_array(run, ERROR_CHANNELS[0]).shape
    channels = {ch: empty_channel(ships, epochs, min(SAMPLE_SHIPS, ships)) for ch in CHANNELS}
    masks = {ch: np.ones(ships, dtype=bool) for ch in CHANNELS}
    blocks = plan_blocks(run, budget, workers)
    for_each_group(workers, first_pass, run, blocks, channels, masks, threading.Event())
    finite = np.logical_and.reduce([masks[ch] for ch in CHANNELS])
    samples = lowest_ids(finite)
    if not finite.all():
        for stats in channels.values():
            stats.samples = np.empty((samples.size, epochs))
        for_each_group(workers, second_pass, run, blocks, channels, finite, samples)
    return FleetStats(
        t=np.asarray(run.t, dtype=np.float64),
        channels=channels,
        finite=finite,
        diverged=diverged_ships(channels, finite),
        sample_ships=samples,
        sensors=sensor_columns(run, finite.size),
    )


def diverged_ships(channels: dict[str, ChannelStats], finite: np.ndarray) -> np.ndarray:
    """Ships past a physical limit at any epoch (`finite` is kept for the callers' signature: a
    non-finite ship is judged by its finite epochs, an inf passing every limit)."""
    horiz = channels["horiz"]
    with np.errstate(invalid="ignore"):
        diverged = (horiz.maxabs > DIVERGED_HORIZ_M) | (
            channels["pos_d"].maxabs > DIVERGED_VERTICAL_M
        )
        for ch in ATTITUDE_CHANNELS:
            diverged |= channels[ch].maxabs > DIVERGED_ATTITUDE_RAD
    return diverged


def theory_diverged(horiz_maxabs: np.ndarray, theory_2drms: np.ndarray) -> np.ndarray:
    """Ships whose horizontal error passes DIVERGED_THEORY_FACTOR x the largest 2DRMS the linear
    theory predicts over the run (none where the theory predicts no error)."""
    limit = DIVERGED_THEORY_FACTOR * float(np.max(theory_2drms, initial=0.0))
    if not limit > 0:
        return np.zeros(horiz_maxabs.shape, bool)
    with np.errstate(invalid="ignore"):
        return horiz_maxabs > limit


DIVERGED_WORDS = (
    f"at any epoch horiz > {DIVERGED_HORIZ_M:g} m, |pos_d| > {DIVERGED_VERTICAL_M:g} m or "
    f"|attitude error| > {DIVERGED_ATTITUDE_RAD:g} rad, or (free inertial) horiz > "
    f"{DIVERGED_THEORY_FACTOR:g} x the linear theory's largest 2DRMS"
)


def sensor_columns(run, ships: int) -> dict[str, np.ndarray]:
    """Drawn sensor constants per ship in report units; NaN where the store holds none."""
    columns = {}
    for name in SENSOR_FIELDS:
        suffix, factor = SENSOR_COLUMNS[name]
        values = (
            np.asarray(run.sensors[name], dtype=np.float64)
            if name in run.sensors
            else np.full((ships, 3), np.nan)
        )
        for axis, label in enumerate("xyz"):
            columns[f"{name}_{label}_{suffix}"] = values[:, axis] * factor
    return columns


# -- confidence intervals of percentiles -----------------------------------------------------------
def order_statistic_ranks(
    n: int, q: float, level: float = CI_LEVEL
) -> tuple[int | None, int | None]:
    """1-based ranks (l, u) of the distribution-free interval [X_(l), X_(u)] of n sorted values that
    holds the population q-quantile with probability >= level, (1 - level)/2 in each tail.

    With B ~ Binomial(n, q) the number of values below the quantile, X_(l) lies above it when B < l
    and X_(u) below it when B >= u: l is the largest rank with P(B < l) <= (1 - level)/2, u the
    smallest with P(B >= u) <= (1 - level)/2. None on a side where no rank qualifies (n too small
    for that limit)."""
    from scipy.special import bdtr

    tail = 0.5 * (1.0 - level)
    k = np.arange(n + 1)
    below = bdtr(k, n, q)  # P(B <= k), k = 0..n
    lower = np.flatnonzero(below[:n] <= tail)  # P(B < l) = P(B <= l - 1) for l = 1..n
    upper = np.flatnonzero(1.0 - below[:n] <= tail)  # P(B >= u) = 1 - P(B <= u - 1) for u = 1..n
    return (int(lower[-1]) + 1 if lower.size else None, int(upper[0]) + 1 if upper.size else None)


def order_statistic_coverage(n: int, q: float, ranks: tuple[int | None, int | None]) -> float:
    """Exact probability that [X_(l), X_(u)] holds the q-quantile (a missing side counts as
    unbounded)."""
    from scipy.special import bdtr

    lo, up = ranks
    below_u = 1.0 if up is None else float(bdtr(up - 1, n, q))
    below_l = 0.0 if lo is None else float(bdtr(lo - 1, n, q))
    return below_u - below_l


_RANK_CACHE: dict[int, tuple] = {}


def confidence_ranks(n: int) -> tuple:
    """Ranks (or None) of CI_FIELDS for n ships: p50 lower, p50 upper, p95 lower, p95 upper."""
    if n not in _RANK_CACHE:
        ranks = order_statistic_ranks(n, 0.5) + order_statistic_ranks(n, 0.95)
        _RANK_CACHE[n] = ranks
    return _RANK_CACHE[n]


def min_ships_for_p95_upper_limit(level: float = CI_LEVEL) -> int:
    """Smallest fleet whose p95 has an upper order-statistic confidence limit: 0.95^n <= (1 -
    level)/2."""
    return int(np.ceil(np.log(0.5 * (1.0 - level)) / np.log(0.95)))


# -- position-error rate ---------------------------------------------------------------------------
SCHULER_PERIOD_S = 2.0 * np.pi / SCHULER_RATE  # 84.4 min
NMI = 1852.0


@dataclass(frozen=True)
class PositionRate:
    """CEP growth rate over whole Schuler periods: CEP(n T_s) / (n T_s) in nmi/h, n = whole periods
    in the run.

    A marine INS's position error oscillates with the Schuler period on top of its growth; a rate
    taken over part of a period depends on where in the oscillation the run ends, so none is given
    for a run shorter than one period (`rate` NaN, `reason` says why)."""

    rate_nmi_per_h: float
    periods: int
    t_used: float
    reason: str


def position_rate(t: np.ndarray, cep: np.ndarray) -> PositionRate:
    t, cep = np.asarray(t, dtype=np.float64), np.asarray(cep, dtype=np.float64)
    span = float(t[-1]) if t.size else 0.0
    periods = int(span // SCHULER_PERIOD_S)
    if periods < 1:
        return PositionRate(
            float("nan"),
            0,
            span,
            f"not meaningful: the run ({span / 60:.1f} min) is shorter than one Schuler period "
            f"({SCHULER_PERIOD_S / 60:.1f} min)",
        )
    end = periods * SCHULER_PERIOD_S
    ok = np.isfinite(cep)
    if ok.sum() < 2:
        return PositionRate(float("nan"), periods, end, "not available: no finite CEP")
    value = float(np.interp(end, t[ok], cep[ok]))
    return PositionRate(
        value / end * 3600.0 / NMI,
        periods,
        end,
        f"CEP after {periods} whole Schuler period{'s' if periods > 1 else ''} "
        f"({end / 60:.1f} min) / elapsed time",
    )


def cep_rate_nmi_per_h(t: np.ndarray, cep: np.ndarray) -> float:
    """CEP growth rate over whole Schuler periods in nmi/h; NaN for a run shorter than one (see
    PositionRate)."""
    return position_rate(t, cep).rate_nmi_per_h


def percentile_ci(values: np.ndarray, q: float) -> tuple[float, float, float]:
    """(percentile, lower, upper) of the values with the order-statistic CI (NaN where n is too
    small)."""
    v = np.sort(values)
    n = v.size
    if n == 0:
        return (np.nan,) * 3
    lo, hi = order_statistic_ranks(n, q)
    return (
        float(np.percentile(v, 100 * q, method="linear")),
        float(v[lo - 1]) if lo else np.nan,
        float(v[hi - 1]) if hi else np.nan,
    )
