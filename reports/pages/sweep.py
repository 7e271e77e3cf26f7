"""The sweep pages (sweep.py's statistics): the table and figure of each swept value's final
errors against its own linear theory, and each value's own error budget and theory page."""

from __future__ import annotations


import numpy as np

from ..draw import (
    METRE_LIMIT,
    NMI,
    ci_text,
    display_unit,
    fmt,
    paragraph,
    plain,
    plural,
    text_table,
)
from ..stored import StoredSweep, sweep_of
from ..sweep import HEADLINES, MAX_THEORY_PAGES, Group, ValueView
from .budget import budget_page
from .theory import draw_theory_page

LOG_Y_RATIO = 30.0  # a panel whose values span more than this ratio gets a log y axis


MAX_TABLE_ROWS = 24  # values listed on the page (every value is in sweep.csv and the figure)


def value_title(fig, sweep: StoredSweep, group: Group) -> None:
    plain(
        fig,
        0.05,
        0.994,
        f"Sweep value {sweep.keys_text} = {group.label} (ships {group.ship0}-"
        f"{group.ship1 - 1}, its own sensors and truth)",
        fontsize=8,
        color="0.25",
        va="top",
    )


def theory_pages(run) -> list:
    """Two pages per swept value (the first MAX_THEORY_PAGES): its error budget by its own linear
    theory (pages/budget.budget_page over its ships) and its ships' sample sigma against that
    theory, with the chi-square band (pages/theory.draw_theory_page)."""
    sweep = sweep_of(run)
    if sweep is None:
        return []

    def budget(index):
        def draw(fig, run, stats) -> bool:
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
                f"Sweep value {sweep.keys_text} = {group.label} (ships {group.ship0}-"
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
        for i in range(min(len(sweep.labels), MAX_THEORY_PAGES))
        for draw in (budget(i), page(i))
    ]


# -- the sweep page --------------------------------------------------------------------------------
def display_units(groups: list[Group]) -> dict:
    """kind -> (unit, scale) for the page, from the largest value shown."""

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


def x_positions(sweep: StoredSweep, groups: list[Group]) -> tuple[np.ndarray, bool, bool]:
    """(x of each value, numeric axis, log axis): the SI values where the sweep is numeric, else 0,
    1, 2, ..."""
    numeric = sweep.numeric
    if numeric is None or len(groups) < 2:
        return np.arange(len(groups), dtype=float), False, False
    x = np.asarray(numeric, dtype=float)
    log = bool(np.all(x > 0) and x.max() / x.min() >= 10.0)
    return x, True, log


def sweep_page(fig, run, stats) -> bool:
    """Final-epoch headline errors of each swept value's ships: a table and CEP, R95 and the other
    headline errors against the value, with each value's linear theory."""
    groups = getattr(stats, "sweep", None)
    if not groups:
        return False
    sweep = sweep_of(run)
    units = display_units(groups)
    t_end = float(stats.t[-1]) if stats.t.size else 0.0
    plain(
        fig,
        0.05,
        0.955,
        f"Sweep of {sweep.keys_text}: final errors at t = {t_end:g} s by value",
        fontsize=13,
        weight="bold",
    )
    y = paragraph(
        fig,
        0.05,
        0.935,
        f"The fleet is {plural(len(groups), 'block')} of "
        f"{plural(sweep.ships_per_value, 'ship')}, one "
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
        [0.16, 0.09, 0.075, 0.15, 0.075, 0.075, 0.075, 0.075, 0.075, 0.075],
        fontsize=7,
        aligns="lrrrrrrrrr",
    )
    more = len(groups) - MAX_TABLE_ROWS
    y = paragraph(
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
        width=140,
        fontsize=7,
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
                f"{sweep.keys_text}"
                + (" (log axis)" if log else "")
                + ("" if numeric else " (one position per value)"),
                fontsize=8,
            )
    return True
