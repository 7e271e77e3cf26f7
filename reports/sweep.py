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

from fleetins.engine.physics.linear_error import propagate_sources, sensors_from_scenario
from fleetins.engine.store import atomic_file

from .prediction import Prediction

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
LOG_Y_RATIO = 30.0  # a panel whose values span more than this ratio gets a log y axis
MAX_TABLE_ROWS = 24  # values listed on the page (every value is in sweep.csv and the figure)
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


def sweep_meta(run) -> dict | None:
    return run.meta.get("sweep")


def sweep_keys_text(sweep: dict) -> str:
    return " + ".join(sweep["keys"])


def headline_values(pos_n, pos_e, vel_n, vel_e, heading, pos_d) -> tuple[dict, dict]:
    """The headline errors of one set of ships' final errors (1-D arrays over the finite ships):
    values and CIs."""
    from .figures import percentile_ci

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
    from .validation import profile_index

    sweep = sweep_meta(run)
    sc = sweep["scenarios"][index]
    if sc.get("course_sigma", 0) or sc.get("position_sigma", 0):
        return None, "dispersed starts: the prediction follows one trajectory"
    profile = run.sweep_profile
    if profile is None or "t" not in profile:
        return None, "the run store holds no truth profile of the sweep's values"
    prof = {k: np.asarray(profile[k][index], dtype=np.float64) for k in profile}
    idx = profile_index(run, prof)
    if idx is None:
        return None, "the stored truth profile does not sample the run's epochs"
    sensors = sensors_from_scenario(sc, bool(run.meta.get("perfect_imu")))
    vertical = sc.get("vertical_channel", run.meta.get("vertical_channel", "truth"))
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
    sweep = sweep_meta(run)
    if sweep is None:
        return None
    numeric = sweep.get("numeric")
    groups = []
    for i, ((a, b), label) in enumerate(zip(sweep["ranges"], sweep["labels"])):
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
    from fleetins.engine.physics.linear_error import CHANNELS as THEORY_CHANNELS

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
    errors, sample ships and its own linear theory (so budget.budget_page draws the value's error
    budget)."""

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


def value_title(fig, sweep: dict, group: Group) -> None:
    from .figures import plain

    plain(
        fig,
        0.05,
        0.985,
        f"Sweep value {sweep_keys_text(sweep)} = {group.label} (ships {group.ship0}-"
        f"{group.ship1 - 1}, its own sensors and truth)",
        fontsize=9,
        color="0.25",
        va="top",
    )


def theory_pages(run) -> list:
    """Two pages per swept value (the first MAX_THEORY_PAGES): its error budget by its own linear
    theory (budget.budget_page over its ships) and its ships' sample sigma against that theory, with
    the chi-square band (validation.theory_page's drawing)."""
    sweep = sweep_meta(run)
    if sweep is None:
        return []

    def budget(index):
        def draw(fig, run, stats) -> bool:
            from .budget import budget_page

            groups = getattr(stats, "sweep", None) or []
            group = groups[index] if index < len(groups) else None
            if group is None or group.prediction is None or group.finite_ships < 1:
                return False
            if not budget_page(fig, run, ValueView(stats, group)):
                return False
            value_title(fig, sweep, group)
            return True

        draw.__name__ = f"sweep_budget_page_{index}"
        return draw

    def page(index):
        def draw(fig, run, stats) -> bool:
            from .theory import draw_theory_page

            groups = getattr(stats, "sweep", None) or []
            group = groups[index] if index < len(groups) else None
            if group is None or group.prediction is None or group.sample_sigma is None:
                return False
            channels = [ch for ch in group.sample_sigma if ch not in stats.held]
            draw_theory_page(
                fig,
                run.t,
                group.sample_sigma,
                group.prediction.sigma_dict(),
                group.finite_ships,
                channels=channels,
            )
            fig.suptitle(
                f"Sweep value {sweep_keys_text(sweep)} = {group.label} (ships {group.ship0}-"
                f"{group.ship1 - 1})\nsample sigma of its {group.finite_ships} finite ships vs "
                "its own "
                "linear covariance, 99% chi-square band",
                fontsize=10,
                y=0.995,
                va="top",
            )
            return True

        draw.__name__ = f"sweep_theory_page_{index}"
        return draw

    return [
        draw
        for i in range(min(len(sweep["labels"]), MAX_THEORY_PAGES))
        for draw in (budget(i), page(i))
    ]


# -- sweep.csv
# -------------------------------------------------------------------------------------------------
def csv_header(sweep: dict) -> list[str]:
    header = ["value", "label"]
    if sweep.get("numeric") is not None:
        header.append(f"{sweep['keys'][0]}_si")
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
    sweep = sweep_meta(run)
    with atomic_file(path, "w") as f:
        writer = csv.writer(f)
        writer.writerow(csv_header(sweep))
        for g in groups:
            row = [g.index, g.label] + (
                [repr(g.numeric)] if sweep.get("numeric") is not None else []
            )
            row += [g.ship0, g.ship1, g.ships, g.finite_ships, g.diverged_ships]
            for column, _, _, q in HEADLINES:
                row.append(repr(float(g.values[column])))
                if q is not None:
                    row += [repr(float(v)) for v in g.ci[column]]
            row += [repr(float(g.theory.get(column, np.nan))) for column, _, _, _ in HEADLINES]
            writer.writerow(row + [g.theory_note])


# -- the sweep page
# --------------------------------------------------------------------------------------------
def display_units(groups: list[Group]) -> dict:
    """kind -> (unit, scale) for the page, from the largest value shown."""
    from .figures import METRE_LIMIT, NMI, display_unit

    def peak(kind):
        vals = [g.values[c] for g in groups for c, _, k, _ in HEADLINES if k == kind]
        vals += [g.theory.get(c, np.nan) for g in groups for c, _, k, _ in HEADLINES if k == kind]
        vals = [v for v in vals if np.isfinite(v)]
        return max(vals) if vals else 0.0

    return {
        "pos": ("m", 1.0) if peak("pos") <= METRE_LIMIT else ("nmi", NMI),
        "vel": ("m/s", 1.0),
        "heading": display_unit("heading", peak("heading")),
        "pos_d": ("m", 1.0),
    }


def x_positions(sweep: dict, groups: list[Group]) -> tuple[np.ndarray, bool, bool]:
    """(x of each value, numeric axis, log axis): the SI values where the sweep is numeric, else 0,
    1, 2, ..."""
    numeric = sweep.get("numeric")
    if numeric is None or len(groups) < 2:
        return np.arange(len(groups), dtype=float), False, False
    x = np.asarray(numeric, dtype=float)
    log = bool(np.all(x > 0) and x.max() / x.min() >= 10.0)
    return x, True, log


def sweep_page(fig, run, stats) -> bool:
    """Final-epoch headline errors of each swept value's ships: a table and CEP, R95 and the other
    headline errors against the value, with each value's linear theory."""
    from .figures import ci_text, fmt, paragraph, plain, plural, text_table

    groups = getattr(stats, "sweep", None)
    if not groups:
        return False
    sweep = sweep_meta(run)
    units = display_units(groups)
    t_end = float(stats.t[-1]) if stats.t.size else 0.0
    plain(
        fig,
        0.05,
        0.955,
        f"Sweep of {sweep_keys_text(sweep)}: final errors at t = {t_end:g} s by value",
        fontsize=13,
        weight="bold",
    )
    y = paragraph(
        fig,
        0.05,
        0.935,
        f"The fleet is {plural(len(groups), 'block')} of "
        f"{plural(sweep['ships_per_value'], 'ship')}, one "
        "per value, each the scenario with that value written in; every ship draws its "
        "randomness by its "
        "own ship id. Statistics per value over its finite ships at the last epoch (CI: the "
        "distribution-free 95% order-statistic interval). Theory: the linear error model with that "
        "value's own sensors along its own first ship's truth. The other pages pool every value.",
        width=125,
        fontsize=7.8,
    )
    pu, ps = units["pos"]
    hu, hs = units["heading"]
    header = [
        "value",
        "ships",
        "CEP",
        "CEP 95% CI",
        "theory\nCEP",
        "R95",
        "theory\nR95",
        "2DRMS",
        "vel p95\nm/s",
        "heading\np95",
    ]
    rows = []
    for g in groups[:MAX_TABLE_ROWS]:
        rows.append(
            [
                g.label,
                f"{g.finite_ships}/{g.ships}"
                + (f" ({g.diverged_ships} div.)" if g.diverged_ships else ""),
                fmt(g.values["cep"] / ps),
                ci_text(*g.ci["cep"], ps),
                fmt(g.theory.get("cep", np.nan) / ps),
                fmt(g.values["r95"] / ps),
                fmt(g.theory.get("r95", np.nan) / ps),
                fmt(g.values["drms2"] / ps),
                fmt(g.values["vel_p95"]),
                fmt(g.values["heading_p95"] / hs),
            ]
        )
    y = text_table(
        fig,
        0.05,
        y - 0.005,
        header,
        rows,
        [0.2, 0.1, 0.08, 0.16, 0.08, 0.08, 0.08, 0.08, 0.08, 0.08],
        fontsize=7,
        aligns="lrrrrrrrrr",
    )
    more = len(groups) - MAX_TABLE_ROWS
    plain(
        fig,
        0.05,
        y,
        (f"{more} more values in sweep.csv. " if more > 0 else "")
        + f"Position in {pu}, heading in {hu}; ships: finite of all (diverged ships are kept). "
        + "; ".join(
            f"value {g.label}: no theory ({g.theory_note})" for g in groups if g.theory_note
        )
        + (
            " Each value's error budget and sample sigma against its theory: the next pages "
            "(the first "
            f"{MAX_THEORY_PAGES} values)."
            if any(g.sample_sigma is not None for g in groups)
            else ""
        ),
        fontsize=7,
        va="top",
        color="0.3",
    )
    x, numeric, log = x_positions(sweep, groups)
    bottom = max(0.36, y - 0.04)
    panels = (
        ("Radial position", "pos", (("cep", "CEP (p50)", "C0"), ("r95", "R95 (p95)", "C3"))),
        ("Horizontal velocity", "vel", (("vel_p50", "p50", "C0"), ("vel_p95", "p95", "C3"))),
        ("Heading", "heading", (("heading_p50", "p50", "C0"), ("heading_p95", "p95", "C3"))),
    )
    height = (bottom - 0.06) / len(panels)
    for k, (title, kind, series) in enumerate(panels):
        ax = fig.add_axes([0.11, bottom - (k + 1) * height + 0.035, 0.84, height - 0.05])
        unit, scale = units[kind]
        for column, label, color in series:
            value = np.array([g.values[column] for g in groups]) / scale
            lo = np.array([g.ci[column][0] for g in groups]) / scale
            hi = np.array([g.ci[column][1] for g in groups]) / scale
            have = np.isfinite(lo) & np.isfinite(hi)
            ax.plot(x, value, "o-", color=color, ms=4, lw=1.0, label=f"{label}, simulation")
            if have.any():
                ax.errorbar(
                    x[have],
                    value[have],
                    yerr=[value[have] - lo[have], hi[have] - value[have]],
                    fmt="none",
                    ecolor=color,
                    elinewidth=0.8,
                    capsize=2,
                )
            theory = np.array([g.theory.get(column, np.nan) for g in groups]) / scale
            if np.isfinite(theory).any():
                ax.plot(x, theory, "--", color=color, lw=0.9, label=f"{label}, linear theory")
        if log:
            ax.set_xscale("log")
        shown = (
            np.array(
                [g.values[c] for g in groups for c, _, _ in series]
                + [g.theory.get(c, np.nan) for g in groups for c, _, _ in series]
            )
            / scale
        )
        shown = shown[np.isfinite(shown)]
        if shown.size and shown.min() > 0 and shown.max() / shown.min() >= LOG_Y_RATIO:
            ax.set_yscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels(
            [g.label for g in groups], fontsize=6.5, rotation=20 if len(groups) > 5 else 0
        )
        ax.minorticks_off()
        ax.set_ylabel(f"{title} [{unit}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.legend(fontsize=6.5, loc="best")
        if k == len(panels) - 1:
            ax.set_xlabel(
                f"{sweep_keys_text(sweep)}"
                + (" (log axis)" if log else "")
                + ("" if numeric else " (one position per value)"),
                fontsize=8,
            )
    return True


__all__ = [
    "Group",
    "HEADLINES",
    "ValueView",
    "headline_values",
    "group_prediction",
    "group_sample_sigma",
    "sweep_groups",
    "sweep_page",
    "theory_pages",
    "write_sweep_csv",
    "csv_header",
]
