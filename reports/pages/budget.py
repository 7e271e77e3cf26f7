"""The error-budget page: the linear-theory contribution of each error source to the final
position, velocity, heading and tilt error (budget.error_budget), as a table, a stacked bar and the
growth of each source against time."""

from __future__ import annotations


import numpy as np


from matplotlib.ticker import LogLocator, NullLocator

from ..budget import INTERACTION, QUANTITIES, SOURCE_COLORS, SOURCE_LABELS, Budget, error_budget
from ..draw import (
    plural,
    fmt,
    one_ship,
    display_unit,
    time_axis,
    plain,
    text_table,
    paragraph,
)


# the table's row labels where the legend's are too long for its first column
TABLE_LABELS = {
    "datasheet_terms": "datasheet terms (below)",
    INTERACTION: "interaction of fixed errors",
}
DATASHEET_TERMS = (
    "bias instability, random walks, scale-factor asymmetry, misalignment, g-sensitivity"
)


def quantity_unit(quantity: str, budget: Budget) -> tuple[str, float]:
    root = np.sqrt(max(budget.total[quantity], budget.simulated[quantity], 0.0))
    if quantity in ("heading", "tilt (level attitude)"):
        return display_unit("att_n", root)
    if quantity == "horizontal position":
        return display_unit("pos_n", root)
    return "m/s", 1.0


def signed_root(value: float) -> float:
    return float(np.sign(value) * np.sqrt(abs(value)))


def budget_page(fig, run, stats) -> bool:
    pred = stats.prediction
    if pred is None:
        return False
    budget = error_budget(pred, stats)
    if not any(
        budget.total[q] > 0 for q, _ in QUANTITIES
    ):  # an error-free IMU: nothing to apportion
        return False
    units = {q: quantity_unit(q, budget) for q, _ in QUANTITIES}
    active = [s for s in budget.sources if any(budget.ms[q][s] > 0 for q, _ in QUANTITIES)]
    idle = [s for s in budget.sources if s not in active]
    plain(
        fig,
        0.05,
        0.962,
        f"Error budget at t = {budget.t:g} s: what each error source contributes",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.94,
        "Linear theory (linear_error.propagate_sources), one source at a time. Each cell: the "
        "source's rms contribution sqrt(mean² + sigma²) and its share of the all-sources mean "
        "square. "
        "Contributions add in variance: independent random parts add exactly, fixed parts add as "
        "signed "
        "values, and their cross terms are the 'interaction' row (negative where fixed errors "
        "cancel), so "
        "each column adds to 100%.",
        width=125,
        fontsize=7.5,
    )
    header = ["source"] + [f"{q}\n({units[q][0]})" for q, _ in QUANTITIES]
    rows = []
    for source in active + [INTERACTION]:
        cells = [TABLE_LABELS.get(source, SOURCE_LABELS.get(source, source))]
        for q, _ in QUANTITIES:
            value, share = budget.ms[q][source], budget.share(q, source)
            cells.append(f"{fmt(signed_root(value) / units[q][1], 3)}  ({fmt(100 * share, 3)}%)")
        rows.append(cells)
    rows.append(
        ["all sources (linear theory)"]
        + [fmt(np.sqrt(budget.total[q]) / units[q][1], 4) for q, _ in QUANTITIES]
    )
    who = (
        f"ship {stats.sample_ships[0]}"
        if one_ship(stats)
        else f"fleet rms, {plural(stats.finite_ships, 'ship')}"
    )
    rows.append(
        [f"this simulation ({who})"]
        + [fmt(np.sqrt(budget.simulated[q]) / units[q][1], 4) for q, _ in QUANTITIES]
    )
    y = text_table(
        fig,
        0.04,
        0.875,
        header,
        rows,
        [0.26, 0.17, 0.17, 0.17, 0.17],
        fontsize=7.3,
        aligns="lrrrr",
        header_lines=2,
    )
    notes = ["Initial navigation errors: none (the navigation starts at the truth)."]
    if "datasheet_terms" in active:
        notes.append(f"Datasheet terms: {DATASHEET_TERMS}.")
    if idle:
        notes.append(
            "Not configured (zero): " + ", ".join(SOURCE_LABELS.get(s, s) for s in idle) + "."
        )
    y = paragraph(fig, 0.05, y - 0.004, " ".join(notes), width=130, fontsize=7.2, color="0.3")
    # stacked bars of the shares
    ax = fig.add_axes([0.25, y - 0.25, 0.70, 0.19])
    names = [q for q, _ in QUANTITIES]
    for i, q in enumerate(names):
        left = 0.0
        for source in active:
            share = 100 * budget.share(q, source)
            if share > 0:
                ax.barh(
                    i,
                    share,
                    left=left,
                    color=SOURCE_COLORS.get(source, "0.5"),
                    height=0.6,
                    label=SOURCE_LABELS.get(source, source) if i == 0 else None,
                )
                left += share
        inter = 100 * budget.share(q, INTERACTION)
        if np.isfinite(inter) and inter != 0:
            start = left if inter > 0 else 0.0
            ax.barh(
                i,
                abs(inter),
                left=start if inter > 0 else -abs(inter),
                color="white",
                edgecolor="0.3",
                hatch="///",
                height=0.6,
                lw=0.5,
                label=INTERACTION if i == 0 else None,
            )
    ax.set_yticks(range(len(names)), names, fontsize=7.5)
    ax.invert_yaxis()
    ax.set_xlabel("share of the all-sources mean square (%)", fontsize=7.5)
    ax.axvline(0, color="k", lw=0.6)
    ax.axvline(100, color="k", lw=0.6, ls=":")
    ax.tick_params(labelsize=7)
    ax.grid(True, axis="x", lw=0.3, alpha=0.6)
    ax.legend(fontsize=6.5, ncol=3, loc="upper center", bbox_to_anchor=(0.35, -0.25), frameon=False)
    # growth of each source's contribution to the horizontal position error
    # below the bars' legend (its rows of 6.5 pt at ~1.5 line spacing, anchored 0.25 of the bars'
    # height under them), with room for the title and tick labels of the growth plot
    legend_rows = -(-(len(active) + 1) // 3)
    legend_bottom = y - 0.25 - 0.25 * 0.19 - legend_rows * 6.5 * 1.6 / 72 / fig.get_figheight()
    ax2 = fig.add_axes([0.12, 0.06, 0.83, min(0.25, legend_bottom - 0.035 - 0.06)])
    th, tlabel, _ = time_axis(pred.t)
    unit, scale = units["horizontal position"]
    for source in active:
        rms = pred.radial_rms("pos", source)
        if np.any(rms > 0):
            ax2.plot(
                th[1:],
                rms[1:] / scale,
                color=SOURCE_COLORS.get(source, "0.5"),
                lw=1.0,
                label=SOURCE_LABELS.get(source, source),
            )
    ax2.plot(
        th[1:], pred.radial_rms("pos")[1:] / scale, color="k", lw=0.9, ls="--", label="all sources"
    )
    ax2.set_yscale("log")
    ax2.yaxis.set_major_locator(LogLocator(numticks=6))
    ax2.yaxis.set_minor_locator(NullLocator())
    # the sources' colours are the bars' legend above: only the total needs naming here
    total = [line for line in ax2.get_lines() if line.get_label() == "all sources"]
    ax2.legend(handles=total, fontsize=6, loc="lower right")
    ax2.set_xlabel(tlabel, fontsize=7.5)
    ax2.set_ylabel(f"horizontal position\nrms ({unit})", fontsize=7.5)
    ax2.tick_params(labelsize=7)
    ax2.grid(True, lw=0.3, alpha=0.6, which="major")
    ax2.set_title(
        "contribution of each source to the horizontal position error against time (rms, log "
        "scale; colours as in the legend above)",
        fontsize=7.5,
    )
    return True
