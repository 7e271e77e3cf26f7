"""`fleetins report RUN_DIR [--out DIR] [--memory MIB] [--quiet]`: epochs.csv, ships.csv, bounds.csv
and report.pdf of a stored run (MIB bounds the memory of the statistics, see stats.py), for a
sweep sweep.csv (sweep.py), and for a run with transfer-alignment slaves transfer_<slave>.csv,
each ship's time to 1 arcmin and 1 mrad of misalignment (transfer.py write_accuracy_csv).

CSV files have one header row of column names and SI values (rad, m/s, m, s) written with 17
significant digits (float64 round trip); the units of every channel are in bounds.csv (`units`) and
in the PDF. Missing values are `nan`; ship flags are 0/1. Every file is written to a temporary file
in the output directory and moved into place (os.replace), so a reader never sees a half-written
file. Progress: one line per stage on stderr (off with
--quiet or progress=False).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from fleetins.engine.physics.constants import SCHULER_RATE
from fleetins.engine.store import StoreError, atomic_file, load_run

from . import bounds as bounds_mod
from . import pdf
from . import transfer as transfer_mod
from .imu import load_imu
from .prediction import build_prediction
from .stored import scenario_of
from .stats import (
    CHANNELS,
    CI_FIELDS,
    DEFAULT_MEMORY_BUDGET,
    EPOCH_STATS,
    UNITS,
    fleet_statistics,
    position_rate,
    theory_diverged,
)
from .sweep import sweep_groups, write_sweep_csv
from .validation import prediction_columns

FLOAT = "%.17g"
VERTICAL = ("vel_d", "pos_d")
HELD = "held at the truth reference"


class Progress:
    """One line per finished stage on stderr: `report: <stage> (<seconds> s)`."""

    def __init__(self, enabled: bool, stream=None):
        self.enabled, self.stream = enabled, stream or sys.stderr
        self.start = self.last = time.perf_counter()

    def stage(self, words: str, seconds: float | None = None) -> None:
        now = time.perf_counter()
        elapsed = now - self.last if seconds is None else seconds
        self.last = now
        if self.enabled:
            print(f"report: {words} ({elapsed:.2f} s)", file=self.stream, flush=True)

    def done(self, words: str) -> None:
        if self.enabled:
            print(
                f"report: {words} in {time.perf_counter() - self.start:.2f} s",
                file=self.stream,
                flush=True,
            )


# -- column names carry their units: <name>_<unit>, "/" written "_" (m/s -> m_s); counts and flags
# have none ----
UNIT_SUFFIX = {"rad": "rad", "m/s": "m_s", "m": "m", "s": "s"}


def with_unit(name: str, units: str) -> str:
    return f"{name}_{UNIT_SUFFIX[units]}"


def channel_of(name: str) -> str | None:
    """The error channel a column belongs to (att_n_p95 -> att_n), if any."""
    for ch in sorted(CHANNELS, key=len, reverse=True):
        if name.startswith(ch + "_"):
            return ch
    return None


def unit_names(columns: dict) -> dict:
    """Columns renamed with their units: t -> t_s, <channel>_<stat> -> <channel>_<stat>_<unit>."""
    out = {}
    for name, values in columns.items():
        ch = channel_of(name)
        out[with_unit(name, "s") if name == "t" else with_unit(name, UNITS[ch]) if ch else name] = (
            values
        )
    return out


# -- epochs.csv ------------------------------------------------------------------------------------
def epoch_columns(stats) -> dict[str, np.ndarray]:
    columns = {"t": stats.t}
    for ch in CHANNELS:
        for name in EPOCH_STATS + CI_FIELDS:
            columns[f"{ch}_{name}"] = stats[ch].epoch(name)
        columns[f"{ch}_bound"] = stats.bounds[ch].values
    return columns


def add_extra_columns(columns: dict, extra: dict, epochs: int) -> dict:
    for name, values in extra.items():
        values = np.asarray(values, dtype=np.float64)
        if name in columns:
            raise ValueError(f"extra column {name!r} already in epochs.csv")
        if values.shape != (epochs,):
            raise ValueError(
                f"extra column {name!r} has shape {values.shape}, expected ({epochs},)"
            )
        columns[name] = values
    return columns


def write_numeric_csv(path: Path, columns: dict[str, np.ndarray], formats: list[str]) -> None:
    """One header row, then every value as the shortest text that reads back to the same float64
    (0.003, not 0.0030000000000000001); integer columns (formats "%d") as integers."""
    names = list(columns)
    cells = [
        np.asarray(columns[n]).astype(np.int64 if f == "%d" else np.float64).tolist()
        for n, f in zip(names, formats)
    ]
    with atomic_file(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in zip(*cells):
            f.write(",".join(map(repr, row)) + "\n")


# -- ships.csv -------------------------------------------------------------------------------------
def ship_columns(stats) -> dict[str, np.ndarray]:
    columns = {"ship": np.arange(stats.ships)}
    for ch in CHANNELS:
        columns[f"{ch}_final"] = stats[ch].final
        columns[f"{ch}_maxabs"] = stats[ch].maxabs
    columns.update(stats.sensors)
    columns["diverged"] = stats.diverged.astype(int)
    columns["nonfinite"] = (~stats.finite).astype(int)
    return columns


def ship_formats(columns: dict) -> list[str]:
    return ["%d" if name in ("ship", "diverged", "nonfinite") else FLOAT for name in columns]


# -- bounds.csv ------------------------------------------------------------------------------------
BOUND_HEADER = (
    ["channel", "units", "status", "solver", "basis"]
    + [f"c_{name}" for name in bounds_mod.BASIS_NAMES]
    + [
        "coef_units",
        "schuler_period_s",
        "max_p95",
        "margin",
        "violation_solver",
        "lift",
        "violation",
        "mean_excess",
        "mean_excess_rel",
        "excess_median_rel",
        "excess_max_rel",
        "start_rel",
        "fit",
        "cep_rate_nmi_per_h",
        "note",
    ]
)
BOUND_NOTE = (
    "b(t)=sum c_j phi_j(t) >= p95 of |error| at every epoch; c_j >= 0; min integral of "
    "(b-p95)/max(p95,"
    f"{bounds_mod.FLOOR_REL:g}*max_p95); violation_solver=max(p95-b) of the LP solution must be <= "
    "margin=1e-9*max_p95; the constant coefficient is lifted by `lift` so that "
    "violation=max(p95-b) <= 0 "
    "exactly in float64; excess_*_rel: median and max of (b-p95)/p95 where p95 >= "
    f"{bounds_mod.QUALITY_FLOOR:g}*max_p95; start_rel=b(t0)/max_p95; cep_rate over whole Schuler "
    "periods "
    "(nan for a run shorter than one)"
)


def bound_row(ch: str, bound, t: np.ndarray, cep: np.ndarray) -> list:
    units = UNITS[ch]
    return (
        [ch, units, bound.status, bound.solver, ";".join(f for _, f, _ in bounds_mod.BASIS)]
        + [repr(bound.coefficients[name]) for name in bounds_mod.BASIS_NAMES]
        + [
            ";".join(units + suffix for _, _, suffix in bounds_mod.BASIS),
            repr(2 * np.pi / SCHULER_RATE),
        ]
        + [
            repr(float(v))
            for v in (
                bound.max_p95,
                bound.margin,
                bound.violation_solver,
                bound.lift,
                bound.violation,
                bound.mean_excess,
                bound.mean_excess_rel,
                bound.excess_median_rel,
                bound.excess_max_rel,
                bound.start_rel,
            )
        ]
        + [
            bound.quality() if bound.fitted else bound.status,
            repr(position_rate(t, cep).rate_nmi_per_h if ch == "horiz" else float("nan")),
            BOUND_NOTE,
        ]
    )


def write_bounds_csv(path: Path, stats) -> None:
    with atomic_file(path, "w") as f:
        writer = csv.writer(f)
        writer.writerow(BOUND_HEADER)
        for ch in CHANNELS:
            writer.writerow(bound_row(ch, stats.bounds[ch], stats.t, stats["horiz"].p50))


# -- summary ---------------------------------------------------------------------------------------
def last(values: np.ndarray) -> float:
    return float(values[-1]) if values.size else float("nan")


def summary(stats) -> dict:
    horiz = stats["horiz"]
    rate = position_rate(stats.t, horiz.p50)
    drms = np.sqrt(stats["pos_n"].rms ** 2 + stats["pos_e"].rms ** 2)
    return {
        "ships": stats.ships,
        "finite_ships": stats.finite_ships,
        "nonfinite_ships": int(stats.ships - stats.finite_ships),
        "diverged_ships": int(stats.diverged.sum()),
        "epochs": int(stats.t.size),
        "final_t_s": last(stats.t),
        "final_cep_m": last(horiz.p50),
        "final_r95_m": last(horiz.p95),
        "final_2drms_m": 2 * last(drms),
        "cep_rate_nmi_per_h": rate.rate_nmi_per_h,
        "cep_rate_note": rate.reason,
        "final_p95": {ch: last(stats[ch].p95) for ch in CHANNELS},
        "bound_status": {ch: stats.bounds[ch].status for ch in CHANNELS},
        "held_channels": list(stats.held),
        "prediction": stats.prediction is not None,
    }


def log_notes(stats, log) -> None:
    nonfinite = np.flatnonzero(~stats.finite)
    if nonfinite.size:
        log(
            f"note: {nonfinite.size} non-finite ship(s) excluded from the statistics "
            "(flagged in ships.csv): "
            f"{', '.join(map(str, nonfinite[:10]))}{' ...' if nonfinite.size > 10 else ''}"
        )
    if stats.diverged.any():
        log(f"note: {int(stats.diverged.sum())} diverged ship(s) flagged in ships.csv")
    unfitted = {}
    for ch, bound in stats.bounds.items():
        if not bound.fitted and ch not in stats.held and stats.finite_ships > 1:
            unfitted.setdefault(bound.status, []).append(ch)
    for status, channels in unfitted.items():
        log(f"note: bound {', '.join(channels)}: {status}")


def held_channels(run, stats) -> tuple[str, ...]:
    """Vertical channels held at the truth reference (vertical_channel "truth"): identically
    zero."""
    if run.meta.get("vertical_channel") != "truth":
        return ()
    return tuple(ch for ch in VERTICAL if np.all(stats[ch].maxabs[stats.finite] == 0))


def bound_model_note(run) -> str:
    """Why the error-growth bound's model (free-inertial growth from t = 0: Schuler terms and
    powers of t) does not describe this run ("" where it does)."""
    sc = scenario_of(run)
    if sc.filter is not None:
        return (
            "not fitted: the ships are aided by a Kalman filter ([filter]); the bound models "
            "free-inertial error growth"
        )
    if sc.damping is not None:
        return (
            "not fitted: the INS is damped ([damping]); the bound models free-inertial error growth"
        )
    return ""


def bound_skips(run, stats) -> dict:
    skip = {ch: HELD for ch in stats.held}
    note = bound_model_note(run)
    if note:
        skip.update({ch: note for ch in CHANNELS if ch not in skip})
    if stats.finite_ships == 1:
        skip.update(
            {
                ch: "not fitted: one ship (a percentile of one ship is that ship)"
                for ch in CHANNELS
                if ch not in skip
            }
        )
    return skip


def timed(fn, *args):
    start = time.perf_counter()
    return fn(*args), time.perf_counter() - start


# -- entry points ----------------------------------------------------------------------------------
def generate_report(
    run_dir,
    out_dir=None,
    *,
    extra_pages=(),
    extra_columns=None,
    log=None,
    memory_budget=None,
    progress: bool = True,
) -> dict:
    """Write epochs.csv, ships.csv, bounds.csv and report.pdf of a stored run; returns their paths
    and a summary.

    extra_pages: callables page(fig, run, stats) -> bool (drawn), placed before the scenario
    listing. extra_columns: callable(run, stats) -> {name: (epochs,) array}, appended to epochs.csv.
    memory_budget: bytes for the statistics' block buffers (None: stats.DEFAULT_MEMORY_BUDGET). log:
    callable for notes (default: stderr); progress: one line per stage on stderr."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    steps = Progress(progress)
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "report"
    out.mkdir(parents=True, exist_ok=True)
    steps.stage(f"opened {run.path.name}: {run.ships} ship(s) x {run.epochs} epochs")
    with ThreadPoolExecutor(
        2
    ) as pool:  # linear theory and IMU analysis beside the statistics (numpy frees the GIL)
        theory = pool.submit(timed, build_prediction, run)
        imu = pool.submit(timed, load_imu, run)
        stats = fleet_statistics(run, memory_budget=memory_budget)
        stats.held = held_channels(run, stats)
        steps.stage("fleet statistics")
        stats.bounds = bounds_mod.fit_bounds(
            stats.t, {ch: stats[ch].p95 for ch in CHANNELS}, bound_skips(run, stats)
        )
        steps.stage(f"95% bounds of {sum(b.fitted for b in stats.bounds.values())} channels")
        stats.imu, seconds = imu.result()
        if stats.imu is not None:
            steps.stage(
                f"IMU record of ship {stats.imu.ship}: {stats.imu.streams['dtheta'].shape[0]} "
                "sub-samples "
                "analysed",
                seconds,
            )
        stats.prediction, seconds = theory.result()
        if stats.prediction is not None:
            stats.diverged = stats.diverged | theory_diverged(
                stats["horiz"].maxabs, 2 * stats.prediction.radial_rms("pos")
            )
        steps.stage(
            "linear theory: "
            + (
                "not applicable"
                if stats.prediction is None
                else f"{len(stats.prediction.sources)} error sources along the truth profile"
            ),
            seconds,
        )
    steps.last = time.perf_counter()
    stats.sweep = sweep_groups(run, stats)
    if stats.sweep is not None:
        steps.stage(f"sweep: {len(stats.sweep)} values, each with its own linear theory")
    log_notes(stats, log)
    paths = {
        "epochs_csv": out / "epochs.csv",
        "ships_csv": out / "ships.csv",
        "bounds_csv": out / "bounds.csv",
        "pdf": out / "report.pdf",
    }
    if stats.sweep is not None:
        paths["sweep_csv"] = out / "sweep.csv"
        write_sweep_csv(paths["sweep_csv"], run, stats.sweep)
    columns = epoch_columns(stats)
    columns = add_extra_columns(columns, prediction_columns(stats.prediction), stats.t.size)
    if extra_columns is not None:
        columns = add_extra_columns(columns, extra_columns(run, stats), stats.t.size)
    write_numeric_csv(paths["epochs_csv"], unit_names(columns), [FLOAT] * len(columns))
    ships = ship_columns(stats)
    write_numeric_csv(paths["ships_csv"], unit_names(ships), ship_formats(ships))
    write_bounds_csv(paths["bounds_csv"], stats)
    steps.stage("epochs.csv, ships.csv, bounds.csv")
    transfer_csvs = transfer_mod.write_csvs(out, run)
    if transfer_csvs:
        paths.update(transfer_csvs)
        steps.stage(f"time to accuracy of {len(transfer_csvs)} slave(s): transfer_<slave>.csv")
    with atomic_file(paths["pdf"], "wb") as f:
        pages = pdf.write_pdf(f, run, stats, extra_pages)
    steps.stage(f"report.pdf: {len(pages)} pages")
    steps.done(f"{paths['pdf']}")
    return {
        **{k: str(v) for k, v in paths.items()},
        "summary": dict(summary(stats), pdf_pages=len(pages), page_names=pages),
    }


def full_report(run_dir, out_dir=None, log=None, memory_budget=None, progress=True) -> dict:
    """The product report (`generate_report`): statistics, bounds, linear theory, truth, sensor,
    error budget, Allan and (for the seed scenario) seed-paper pages, PDF and CSV, wherever they
    apply."""
    return generate_report(
        run_dir, out_dir, log=log, memory_budget=memory_budget, progress=progress
    )


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog="fleetins report", description="Accuracy report of a stored run."
    )
    parser.add_argument("run_dir", metavar="RUN_DIR")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="output directory (default RUN_DIR/report)"
    )
    parser.add_argument(
        "--memory",
        metavar="MIB",
        type=mebibytes,
        default=None,
        help=f"memory budget of the statistics (default {DEFAULT_MEMORY_BUDGET >> 20} MiB)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return parser.parse_args(argv)


def mebibytes(text: str) -> int:
    """Bytes from a positive whole number of MiB (an argparse type)."""
    if not text.isdigit() or int(text) == 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number of MiB, got {text!r}")
    return int(text) << 20


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        result = generate_report(
            args.run_dir,
            args.out,
            log=lambda msg: print(msg, file=sys.stderr),
            memory_budget=args.memory,
            progress=not args.quiet,
        )
    except (StoreError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for key in ("epochs_csv", "ships_csv", "bounds_csv", "sweep_csv", "pdf"):
        if key in result:
            print(result[key])
    for key in sorted(k for k in result if k.startswith("transfer_")):
        print(result[key])
    return 0


if __name__ == "__main__":
    sys.exit(main())
