"""A sweep in the report: the final-epoch headline errors of each swept value's ships (their own
block of the fleet), the linear theory of each value with that value's own sensors and truth
profile, the table and figure of the sweep page and sweep.csv.

A run with a [sweep] (run.json `sweep`: keys, values, labels, SI values, ship ranges and each
value's scenario summary) keeps every ship's statistics in ships.csv; here they are grouped by
value. Per value, over its finite ships (the report's finite mask: finite at every epoch) at the
last epoch:
  CEP, R95        p50 and p95 of the radial position error sqrt(pos_n^2 + pos_e^2), with the
                  order-statistic CI
  2DRMS           2 sqrt(mean radial^2)
  vel p50/p95     of the horizontal velocity error sqrt(vel_n^2 + vel_e^2)
  heading p50/p95 of |heading error|
  pos_d p95       of |pos_d| (identically zero with the vertical channel held at the truth)
and the linear theory's values of the same (prediction.py: the propagated mean and covariance taken
as normal) along the value's own stored truth profile (sweep_profile/, its first ship) with its own
sensor statistics (linear_error.sensors_from_scenario of its scenario summary). The fleet-wide
theory pages do not apply to a sweep (its ships do not share one model: validation.applicable); each
value gets its own error budget page and its own page of sample sigma against its own theory instead
(`theory_pages`)."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np

from fleetins.engine.physics.linear_error import CHANNELS as THEORY_CHANNELS
from fleetins.engine.physics.linear_error import propagate_sources, sensors_from_scenario
from fleetins.engine.store import atomic_file

from .prediction import Prediction
from .stats import percentile_ci
from .stored import StoredSweep, sweep_of
from .validation import profile_index


# (column, label, unit kind, quantile or None); unit kind picks the display unit
HEADLINES = (
    ("cep", "CEP (p50 radial position)", "pos", 0.5),
    ("r95", "R95 (p95 radial position)", "pos", 0.95),
    ("drms2", "2DRMS", "pos", None),
    ("vel_p50", "horizontal velocity p50", "vel", 0.5),
    ("vel_p95", "horizontal velocity p95", "vel", 0.95),
    ("heading_p50", "heading p50", "heading", 0.5),
    ("heading_p95", "heading p95", "heading", 0.95),
    ("pos_d_p95", "vertical position p95", "pos_d", 0.95),
)


MAX_THEORY_PAGES = 8  # values with a sample-sigma-vs-theory page of their own (the first ones)


SIGMA_READ_BYTES = 64 << 20  # one block of a value's error channel read for its sample sigma


SI_UNITS = {"pos": "m", "vel": "m/s", "heading": "rad", "pos_d": "m"}


UNIT_SUFFIX = {"m": "m", "m/s": "m_s", "rad": "rad"}


@dataclass
class Group:
    """One swept value's ships [ship0, ship1) and their final-epoch headline errors (SI)."""

    index: int
    label: str
    ship0: int
    ship1: int
    numeric: float  # SI value of the swept key (NaN where the sweep is not numeric)
    finite_ships: int
    diverged_ships: int
    values: dict  # column -> value
    ci: dict  # column -> (lo, hi) order-statistic CI (percentile columns)
    theory: dict = field(
        default_factory=dict
    )  # column -> linear-theory value (empty where it does not apply)
    theory_note: str = ""  # why there is no theory for this value ("" where there is)
    prediction: Prediction | None = None  # the value's own linear theory at every epoch
    sample_sigma: dict | None = (
        None  # channel -> (epochs,) std (ddof=1) over the value's finite ships
    )

    @property
    def ships(self) -> int:
        return self.ship1 - self.ship0


def headline_values(pos_n, pos_e, vel_n, vel_e, heading, pos_d) -> tuple[dict, dict]:
    """The headline errors of one set of ships' final errors (1-D arrays over the finite ships):
    values and CIs."""
    radial, velocity = np.hypot(pos_n, pos_e), np.hypot(vel_n, vel_e)
    samples = {"pos": radial, "vel": velocity, "heading": np.abs(heading), "pos_d": np.abs(pos_d)}
    values, ci = {}, {}
    for column, _, kind, q in HEADLINES:
        if q is None:
            values[column] = 2.0 * float(np.sqrt(np.mean(radial**2))) if radial.size else np.nan
            continue
        value, lo, hi = percentile_ci(samples[kind], q)
        values[column], ci[column] = value, (lo, hi)
    return values, ci


def theory_values(pred: Prediction) -> dict:
    """The linear theory's headline values at the last epoch."""
    last = [-1]
    out = {}
    for column, _, kind, q in HEADLINES:
        if kind in ("pos", "vel") and q is not None:
            out[column] = float(pred.radial_percentile(kind, q, index=last)[0])
        elif q is None:
            out[column] = 2.0 * float(pred.radial_rms("pos", index=last)[0])
        else:
            out[column] = float(
                pred.abs_percentile("heading" if kind == "heading" else "pos_d", q, index=last)[0]
            )
    return out


def group_prediction(run, index: int) -> tuple[Prediction | None, str]:
    """The linear theory of one value's ships: its own sensors along its own stored truth profile,
    or why not."""
    sc = sweep_of(run).scenarios[index]
    if sc.dispersed:
        return None, "dispersed starts: the prediction follows one trajectory"
    profile = run.sweep_profile
    if profile is None or "t" not in profile:
        return None, "the run store holds no truth profile of the sweep's values"
    prof = {k: np.asarray(profile[k][index], dtype=np.float64) for k in profile}
    idx = profile_index(run, prof)
    if idx is None:
        return None, "the stored truth profile does not sample the run's epochs"
    sensors = sensors_from_scenario(sc.raw, bool(run.meta.get("perfect_imu")))
    vertical = sc.vertical_channel
    out = propagate_sources(prof, sensors, vertical_channel=vertical, output_index=idx)
    return Prediction(
        t=out["t"],
        sources=out["sources"],
        total=out["total"],
        sensors=sensors,
        vertical_channel=vertical,
    ), ""


def sweep_groups(run, stats, theory: bool = True) -> list[Group] | None:
    """Every swept value's group (None for a run without a sweep)."""
    sweep = sweep_of(run)
    if sweep is None:
        return None
    numeric = sweep.numeric
    groups = []
    for i, ((a, b), label) in enumerate(zip(sweep.ranges, sweep.labels)):
        finite = stats.finite[a:b]
        final = {
            ch: stats[ch].final[a:b][finite]
            for ch in ("pos_n", "pos_e", "vel_n", "vel_e", "heading", "pos_d")
        }
        values, ci = headline_values(**final)
        group = Group(
            index=i,
            label=label,
            ship0=a,
            ship1=b,
            numeric=float(numeric[i]) if numeric is not None else np.nan,
            finite_ships=int(finite.sum()),
            diverged_ships=int(stats.diverged[a:b].sum()),
            values=values,
            ci=ci,
        )
        if theory:
            group.prediction, group.theory_note = group_prediction(run, i)
            if group.prediction is not None:
                group.theory = theory_values(group.prediction)
                if group.finite_ships >= 2 and i < MAX_THEORY_PAGES:
                    group.sample_sigma = group_sample_sigma(run, a, b, finite)
        groups.append(group)
    return groups


def group_sample_sigma(
    run, ship0: int, ship1: int, finite: np.ndarray, budget: int = SIGMA_READ_BYTES
) -> dict:
    """Monte Carlo sample sigma (ddof=1) per error channel and epoch over the finite ships of
    [ship0, ship1), read in blocks of ships within `budget` bytes: the mean in a first pass, the
    squared deviations in a second."""
    rows = max(1, budget // (8 * max(1, run.epochs)))
    starts = range(ship0, ship1, rows)
    n = int(finite.sum())

    def blocks(ch):
        for s0 in starts:
            s1 = min(ship1, s0 + rows)
            keep = finite[s0 - ship0 : s1 - ship0]
            if keep.any():
                yield run.read(f"error/{ch}", (slice(s0, s1), slice(None)))[keep]

    out = {}
    for ch in THEORY_CHANNELS:
        mean = sum(block.sum(axis=0) for block in blocks(ch)) / n
        squares = sum(((block - mean) ** 2).sum(axis=0) for block in blocks(ch))
        out[ch] = np.sqrt(squares / (n - 1))
    return out


class ValueView:
    """One swept value's ships as the report's pages read a FleetStats: its finite mask, final
    errors, sample ships and its own linear theory (so pages/budget.budget_page draws the value's
    error budget)."""

    def __init__(self, stats, group: Group):
        a, b = group.ship0, group.ship1
        self.t, self.held, self.prediction = stats.t, stats.held, group.prediction
        self.finite = stats.finite[a:b]
        self.diverged = stats.diverged[a:b]
        self.sample_ships = np.flatnonzero(self.finite)[:5] + a
        self._final = {ch: stats[ch].final[a:b] for ch in stats.channels}

    def __getitem__(self, ch: str):
        return _Final(self._final[ch])

    @property
    def ships(self) -> int:
        return int(self.finite.size)

    @property
    def finite_ships(self) -> int:
        return int(self.finite.sum())


@dataclass
class _Final:
    final: np.ndarray


# -- sweep.csv -------------------------------------------------------------------------------------
def csv_header(sweep: StoredSweep) -> list[str]:
    header = ["value", "label"]
    if sweep.numeric is not None:
        header.append(f"{sweep.keys[0]}_si")
    header += ["ship0", "ship1", "ships", "finite_ships", "diverged_ships"]
    for column, _, kind, q in HEADLINES:
        suffix = UNIT_SUFFIX[SI_UNITS[kind]]
        header.append(f"{column}_{suffix}")
        if q is not None:
            header += [f"{column}_lo_{suffix}", f"{column}_hi_{suffix}"]
    header += [f"{column}_pred_{UNIT_SUFFIX[SI_UNITS[kind]]}" for column, _, kind, _ in HEADLINES]
    return header + ["theory_note"]


def write_sweep_csv(path, run, groups: list[Group]) -> None:
    """One row per swept value: its ships, the headline errors with their CIs and the linear
    theory's (SI)."""
    sweep = sweep_of(run)
    with atomic_file(path, "w") as f:
        writer = csv.writer(f)
        writer.writerow(csv_header(sweep))
        for g in groups:
            row = [g.index, g.label] + ([repr(g.numeric)] if sweep.numeric is not None else [])
            row += [g.ship0, g.ship1, g.ships, g.finite_ships, g.diverged_ships]
            for column, _, _, q in HEADLINES:
                row.append(repr(float(g.values[column])))
                if q is not None:
                    row += [repr(float(v)) for v in g.ci[column]]
            row += [repr(float(g.theory.get(column, np.nan))) for column, _, _, _ in HEADLINES]
            writer.writerow(row + [g.theory_note])
