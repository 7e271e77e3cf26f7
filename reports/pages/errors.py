"""The fleet error pages: position (radial CEP/R95/DRMS and each channel), velocity and attitude
against time (or one ship against the linear theory), the final-epoch table with the fitted bounds,
the final-error distribution and the worst ships."""

from __future__ import annotations

import textwrap

import numpy as np

from fleetins.engine.physics.constants import G0

from ..draw import (
    lean_axes,
    ARCSEC,
    ATTITUDE,
    VELOCITY,
    POSITION,
    HELD_TEXT,
    plural,
    fmt,
    one_ship,
    channels_shown,
    short_fleet_note,
    fleet_size_note,
    peak,
    display_unit,
    time_axis,
    plain,
    text_table,
    paragraph,
    mark_schuler,
    ci_text,
    set_limits,
    finish_axes,
    held_note,
    curve_index,
)
from .. import bounds as bounds_mod
from ..stored import sweep_of
from ..stats import (
    DIVERGED_WORDS,
    CHANNELS,
    CI_LEVEL,
    UNITS,
    position_rate,
)


WORST_SHIPS = 10


STRIP_SHIPS = (
    50  # below this many ships the final errors are shown ship by ship, not as a histogram
)


PLOTTED_SHIPS = 3  # signed error histories drawn on the fleet pages


# -- final-epoch table and bounds ------------------------------------------------------------------
def summary_unit(ch: str) -> tuple[str, float]:
    return ("arcsec", ARCSEC) if UNITS[ch] == "rad" else (UNITS[ch], 1.0)


def final_value_rows(stats) -> tuple[list[str], list[list[str]]]:
    pred = stats.prediction
    header = [
        "channel",
        "unit",
        "p50",
        f"p50 {100 * CI_LEVEL:g}% CI",
        "p95",
        f"p95 {100 * CI_LEVEL:g}% CI",
        "max",
        "mean",
        "std",
        "theory\np95",
        "95%\nbound",
    ]
    rows = []
    for ch in CHANNELS:
        s, (unit, scale) = stats[ch], summary_unit(ch)
        if ch in stats.held:
            rows.append(
                [ch, unit, (HELD_TEXT + " (identically zero)", "l")] + [""] * (len(header) - 3)
            )
            continue
        bound = stats.bounds[ch].values[-1] if ch in stats.bounds and stats.t.size else np.nan
        theory = np.nan
        if pred is not None:
            theory = (
                float(pred.radial_percentile("pos", 0.95, index=[-1])[0])
                if ch == "horiz"
                else float(pred.abs_percentile(ch, 0.95, index=[-1])[0])
            )
        rows.append(
            [
                ch,
                unit,
                fmt(s.p50[-1] / scale),
                ci_text(s.p50_lo[-1], s.p50_hi[-1], scale),
                fmt(s.p95[-1] / scale),
                ci_text(s.p95_lo[-1], s.p95_hi[-1], scale),
                fmt(s.max[-1] / scale),
                fmt(s.mean[-1] / scale),
                fmt(s.std[-1] / scale),
                fmt(theory / scale),
                fmt(bound / scale),
            ]
        )
    return header, rows


def summary_page(fig, run, stats) -> bool:
    """Final-epoch statistics of every channel and the fitted bounds in words (fleets of two or
    more)."""
    if one_ship(stats):
        return False
    plain(
        fig,
        0.05,
        0.955,
        f"Final-epoch statistics at t = {stats.t[-1]:g} s and the 95% error-growth bounds",
        fontsize=13,
        weight="bold",
    )
    y = paragraph(
        fig,
        0.05,
        0.935,
        "Percentiles are of |error| over the "
        + plural(stats.finite_ships, "finite ship")
        + "; mean and std of the signed error; theory p95: the linear theory's p95 of "
        "|error|; attitude in arcsec, velocity m/s, position m. "
        + fleet_size_note(stats.finite_ships),
        width=125,
        fontsize=7.8,
    )
    header, rows = final_value_rows(stats)
    y = text_table(
        fig,
        0.05,
        y - 0.005,
        header,
        rows,
        [0.07, 0.06, 0.07, 0.14, 0.07, 0.15, 0.07, 0.08, 0.07, 0.07, 0.07],
        fontsize=7,
        aligns="llrrrrrrrrr",
    )
    y -= 0.02
    plain(
        fig,
        0.05,
        y,
        "95% error-growth bounds: how closely b(t) follows the fleet p95",
        fontsize=11,
        weight="bold",
        va="top",
    )
    y = paragraph(
        fig,
        0.05,
        y - 0.02,
        "b(t) is the smallest non-negative combination of 1, sqrt(t), t, t^1.5, "
        "t², t³ and the Schuler terms 1 - cos(ws t), |sin(ws t)|, t - sin(ws t)/ws (84.4 min "
        "period) "
        "that lies above the p95 at every epoch, fitted to the p95 relative to its size so that it "
        "follows it from t = 0. 'Within x% of p95' is the largest (b - p95)/p95 over the epochs "
        "where "
        f"p95 is at least {100 * bounds_mod.QUALITY_FLOOR:g}% of its peak. Coefficients: "
        "bounds.csv.",
        width=125,
        fontsize=7.8,
    )
    reasons = {b.status for ch, b in stats.bounds.items() if ch not in stats.held}
    if len(reasons) == 1 and not any(b.fitted for b in stats.bounds.values()):
        paragraph(fig, 0.05, y - 0.004, f"No channel has a bound: {reasons.pop()}.", width=125)
        return True
    rows = []
    for ch in CHANNELS:
        b = stats.bounds.get(ch)
        if b is None:
            continue
        rows.append([ch, HELD_TEXT if ch in stats.held else b.quality()])
    text_table(
        fig, 0.05, y - 0.004, ["channel", "fit"], rows, [0.08, 0.82], fontsize=7.2, aligns="ll"
    )
    return True


# -- time histories: fleet -------------------------------------------------------------------------
def fleet_axes(fig, stats, ch, ax, unit, scale, th, legend):
    s = stats[ch]
    pred = stats.prediction
    ax.fill_between(
        th, 0.0, s.p95 / scale, color="tab:blue", alpha=0.18, lw=0, label="|error| 0..p95"
    )
    ax.plot(th, s.p50 / scale, color="tab:blue", lw=1.3, label="|error| p50")
    if np.isfinite(s.p50_lo).any():
        ax.fill_between(
            th,
            s.p50_lo / scale,
            s.p50_hi / scale,
            color="tab:blue",
            alpha=0.30,
            lw=0,
            label=f"p50 {100 * CI_LEVEL:g}% CI",
        )
    if np.isfinite(s.p95_hi).any():
        ax.fill_between(
            th,
            s.p95_lo / scale,
            s.p95_hi / scale,
            color="tab:cyan",
            alpha=0.30,
            lw=0,
            label=f"p95 {100 * CI_LEVEL:g}% CI",
        )
    ax.plot(th, s.mean / scale, color="tab:orange", lw=0.8, label="signed mean ± 1 std")
    ax.fill_between(
        th, (s.mean - s.std) / scale, (s.mean + s.std) / scale, color="tab:orange", alpha=0.25, lw=0
    )
    shown = stats.sample_ships[:PLOTTED_SHIPS]
    for k in range(len(shown)):
        ax.plot(
            th,
            s.samples[k] / scale,
            color="0.35",
            lw=0.45,
            alpha=0.7,
            label=f"ships {', '.join(map(str, shown))} (signed)" if k == 0 else None,
        )
    covered = [s.p95]
    if pred is not None:
        theory = pred.abs_percentile(ch, 0.95)
        ax.plot(th, theory / scale, color="tab:green", lw=1.0, ls="--", label="linear theory p95")
        covered.append(theory)
    bound = stats.bounds.get(ch)
    if bound is not None and bound.fitted:
        ax.plot(
            th, bound.values / scale, color="k", lw=1.1, ls=(0, (4, 2)), label="fitted 95% bound"
        )
        covered.append(bound.values)
    set_limits(ax, covered, [s.mean - s.std, s.mean + s.std, s.samples], scale)
    finish_axes(ax, ch, unit)
    if legend:
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="lower center",
            bbox_to_anchor=(0.5, 0.012),
            ncol=4,
            fontsize=7,
            frameon=False,
        )


# -- time histories: one ship ----------------------------------------------------------------------
def ship_axes(fig, stats, ch, ax, unit, scale, th, legend):
    s = stats[ch]
    pred = stats.prediction
    x = s.samples[0] / scale
    covered = [np.abs(s.samples[0])]
    if pred is not None:
        m, sd = pred.mean(ch) / scale, pred.sigma(ch) / scale
        for k, alpha in ((3, 0.12), (2, 0.18), (1, 0.28)):
            ax.fill_between(
                th,
                m - k * sd,
                m + k * sd,
                color="tab:blue",
                alpha=alpha,
                lw=0,
                label=f"theory mean ± {k} sigma",
            )
        ax.plot(th, m, color="tab:blue", lw=1.0, label="theory mean")
        covered += [np.abs(pred.mean(ch)) + 3 * pred.sigma(ch)]
    ax.plot(th, x, color="k", lw=0.9, label=f"ship {stats.sample_ships[0]} (signed error)")
    set_limits(
        ax,
        covered,
        [s.samples[0]] + ([pred.mean(ch) - 3 * pred.sigma(ch)] if pred is not None else []),
        scale,
    )
    finish_axes(ax, ch, unit)
    if legend:
        fig.legend(
            *ax.get_legend_handles_labels(),
            loc="lower center",
            bbox_to_anchor=(0.5, 0.012),
            ncol=3,
            fontsize=7,
            frameon=False,
        )


def pooled_note(run) -> str:
    """A sweep's fleet pages pool ships of different models: said on each of them."""
    sweep = sweep_of(run)
    if sweep is None:
        return ""
    return (
        f"; POOLED over the {len(sweep.labels)} values of the sweep of {sweep.keys_text} (each "
        "value's own statistics: the cover, the sweep page and sweep.csv)"
    )


def history_page(title, channels, ncols):
    def draw(fig, run, stats) -> bool:
        shown = channels_shown(stats, channels)
        if not shown:
            return False
        th, tlabel, _ = time_axis(stats.t)
        unit, scale = display_unit(shown[0], peak(stats, shown))
        nrows = -(-len(shown) // ncols)
        axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
        one = one_ship(stats)
        for i, (ch, ax) in enumerate(zip(shown, axes)):
            (ship_axes if one else fleet_axes)(fig, stats, ch, ax, unit, scale, th, legend=i == 0)
        for ax in axes[len(shown) :]:
            ax.axis("off")
        for ax in axes[-ncols:]:
            ax.set_xlabel(tlabel, fontsize=8)
        who = (
            f"ship {stats.sample_ships[0]} against the linear theory"
            if one
            else f"fleet of {plural(stats.finite_ships, 'finite ship')}"
        )
        fig.suptitle(f"{title} ({unit}): {who}", fontsize=12)
        note = (
            ("" if one else short_fleet_note(stats.finite_ships))
            + held_note(stats, channels)
            + pooled_note(run)
        )
        plain(
            fig,
            0.5,
            0.958,
            textwrap.fill(note.lstrip("; "), 140),
            ha="center",
            va="top",
            fontsize=6.5,
            color="0.3",
        )
        fig.subplots_adjust(
            left=0.1,
            right=0.97,
            top=0.935,
            bottom=0.11 if len(shown) > 2 else 0.14,
            hspace=0.12,
            wspace=0.28,
        )
        return True

    draw.__name__ = f"{title.split()[0].lower()}_page"
    return draw


attitude_page = history_page("Attitude error", ATTITUDE, 2)


velocity_page = history_page("Velocity error", VELOCITY, 1)


# -- position --------------------------------------------------------------------------------------
def radial_statistics(stats) -> dict:
    """CEP, R95, DRMS and 2DRMS of the fleet against time (m)."""
    drms = np.sqrt(stats["pos_n"].rms ** 2 + stats["pos_e"].rms ** 2)
    return {
        "CEP (p50)": stats["horiz"].p50,
        "R95 (p95)": stats["horiz"].p95,
        "DRMS": drms,
        "2DRMS": 2 * drms,
    }


def position_page(fig, run, stats) -> bool:
    shown = channels_shown(stats, POSITION)
    th, tlabel, per_unit = time_axis(stats.t)
    one = one_ship(stats)
    grid = fig.add_gridspec(
        1 + len(shown),
        1,
        height_ratios=[1.6] + [1] * len(shown),
        left=0.1,
        right=0.97,
        top=0.93,
        bottom=0.11,
        hspace=0.16,
    )
    ax = fig.add_subplot(grid[0])
    pred = stats.prediction
    radial = radial_statistics(stats)
    unit, scale = display_unit(
        "horiz", max(float(np.nanmax(np.append(radial["2DRMS"], 0))), peak(stats, ["horiz"]))
    )
    idx = curve_index(stats.t.size)
    if one:
        ax.plot(
            th,
            stats["horiz"].samples[0] / scale,
            color="k",
            lw=1.0,
            label=f"ship {stats.sample_ships[0]}: radial error",
        )
        if pred is not None:
            ax.fill_between(
                th[idx],
                pred.radial_percentile("pos", 0.05, index=idx) / scale,
                pred.radial_percentile("pos", 0.95, index=idx) / scale,
                color="tab:blue",
                alpha=0.2,
                lw=0,
                label="theory p5..p95 of the radial error",
            )
            ax.plot(
                th[idx],
                pred.radial_percentile("pos", 0.5, index=idx) / scale,
                color="tab:blue",
                lw=1.0,
                label="theory p50",
            )
    else:
        colors = {
            "CEP (p50)": "tab:blue",
            "R95 (p95)": "tab:red",
            "DRMS": "tab:green",
            "2DRMS": "tab:olive",
        }
        for name, values in radial.items():
            ax.plot(th, values / scale, color=colors[name], lw=1.2, label=name)
        h = stats["horiz"]
        if np.isfinite(h.p50_lo).any():
            ax.fill_between(
                th,
                h.p50_lo / scale,
                h.p50_hi / scale,
                color="tab:blue",
                alpha=0.25,
                lw=0,
                label=f"CEP {100 * CI_LEVEL:g}% CI",
            )
        if np.isfinite(h.p95_hi).any():
            ax.fill_between(
                th,
                h.p95_lo / scale,
                h.p95_hi / scale,
                color="tab:red",
                alpha=0.2,
                lw=0,
                label=f"R95 {100 * CI_LEVEL:g}% CI",
            )
        if pred is not None:
            ax.plot(
                th[idx],
                pred.radial_percentile("pos", 0.5, index=idx) / scale,
                color="tab:blue",
                lw=0.9,
                ls="--",
                label="theory CEP",
            )
            ax.plot(
                th[idx],
                pred.radial_percentile("pos", 0.95, index=idx) / scale,
                color="tab:red",
                lw=0.9,
                ls="--",
                label="theory R95",
            )
            ax.plot(
                th,
                2 * pred.radial_rms("pos") / scale,
                color="tab:olive",
                lw=0.9,
                ls="--",
                label="theory 2DRMS",
            )
    mark_schuler(ax, float(stats.t[-1]), per_unit)
    ax.set_ylabel(f"radial position error ({unit})", fontsize=8)
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6.5, ncol=3, loc="upper left")
    rate = position_rate(stats.t, stats["horiz"].p50 if not one else stats["horiz"].samples[0])
    words = (
        f"position-error rate {fmt(rate.rate_nmi_per_h, 3)} nmi/h ({rate.reason})"
        if np.isfinite(rate.rate_nmi_per_h)
        else f"position-error rate: {rate.reason}"
    )
    plain(
        ax, 0.99, 0.03, words, transform=ax.transAxes, ha="right", fontsize=6.8, color="tab:purple"
    )
    axes = [ax]
    for k, ch in enumerate(shown):
        sub = fig.add_subplot(grid[1 + k], sharex=ax)
        u, sc = display_unit(ch, peak(stats, shown))
        (ship_axes if one else fleet_axes)(fig, stats, ch, sub, u, sc, th, legend=k == 0)
        axes.append(sub)
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    axes[-1].set_xlabel(tlabel, fontsize=8)
    who = (
        f"ship {stats.sample_ships[0]}"
        if one
        else f"fleet of {plural(stats.finite_ships, 'finite ship')}"
    )
    fig.suptitle(f"Position error: {who}", fontsize=12)
    words = (
        "radial error sqrt(pos_n² + pos_e²) of the ship against the linear theory's distribution "
        "of it"
        if one
        else "CEP and R95: p50 and p95 of the radial error; DRMS = sqrt(rms_n² + rms_e²)"
    )
    plain(
        fig,
        0.5,
        0.955,
        textwrap.fill(words + held_note(stats, POSITION) + pooled_note(run), 140),
        ha="center",
        va="top",
        fontsize=6.5,
        color="0.3",
    )
    return True


# -- final-error distribution ----------------------------------------------------------------------
def histogram_axes(ax, values, ch, unit, scale, strip):
    v = values[np.isfinite(values)] / scale
    ax.set_title(f"{ch} ({unit})", fontsize=8)
    ax.tick_params(labelsize=7)
    if v.size == 0:
        plain(ax, 0.5, 0.5, "no finite ships", transform=ax.transAxes, ha="center")
        return
    if strip:
        ax.plot(v, np.zeros_like(v), "|", color="tab:blue", ms=14, mew=1.2)
        ax.set_yticks([])
        ax.set_xlabel(f"one mark per ship, n = {v.size}", fontsize=6)
        if np.ptp(v) == 0:
            ax.set_xlim(v[0] - 1, v[0] + 1)
        ax.locator_params(axis="x", nbins=5)
        return
    lo, hi = np.percentile(v, [0.5, 99.5])
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    outside = int(((v < lo) | (v > hi)).sum())
    counts, edges = np.histogram(v, bins=50, range=(lo, hi))
    ax.stairs(
        counts, edges, fill=True, color="tab:blue", alpha=0.8
    )  # one artist, not 50 bar patches
    ax.locator_params(axis="x", nbins=5)
    ax.set_xlabel(
        f"n = {v.size}" + (f"; {outside} outside the 0.5-99.5% range shown" if outside else ""),
        fontsize=6,
    )


def histogram_page(fig, run, stats) -> bool:
    if one_ship(stats):
        return False
    shown = [ch for ch in CHANNELS if ch not in stats.held]
    ncols = 3
    axes = fig.subplots(-(-len(shown) // ncols), ncols).ravel()
    units = {
        group: display_unit(group[0], peak(stats, group, signed=True))
        for group in (ATTITUDE, VELOCITY, POSITION + ("horiz",))
    }
    strip = stats.finite_ships < STRIP_SHIPS
    for ch, ax in zip(shown, axes):
        group = next(g for g in units if ch in g)
        unit, scale = units[group]
        histogram_axes(ax, stats[ch].final[stats.finite], ch, unit, scale, strip)
    for ax in axes[len(shown) :]:
        ax.axis("off")
    kind = "ship by ship" if strip else "histograms"
    fig.suptitle(
        f"Final errors at t = {stats.t[-1]:g} s, {kind} (signed; horiz radial)"
        + ("" if not stats.held else f"; {', '.join(stats.held)} {HELD_TEXT}"),
        fontsize=11,
    )
    fig.subplots_adjust(left=0.07, right=0.97, top=0.93, bottom=0.05, hspace=0.6, wspace=0.3)
    return True


def scatter_page(fig, run, stats) -> bool:
    """North-east scatter of the final horizontal position errors with the fleet's CEP and R95
    circles (and the linear theory's, where it applies): the picture a CEP stands for."""
    if one_ship(stats):
        return False
    n = stats["pos_n"].final[stats.finite]
    e = stats["pos_e"].final[stats.finite]
    radial = np.hypot(n, e)
    if not radial.size or not np.isfinite(radial).all():
        return False
    unit, scale = display_unit("pos_n", float(radial.max()))
    ax = fig.add_axes([0.12, 0.3, 0.8, 0.58])
    ax.plot(e / scale, n / scale, ".", ms=3, color="tab:blue", label=f"{radial.size} ships")
    ring = np.linspace(0.0, 2.0 * np.pi, 181)
    circles = [
        ("fleet CEP (p50)", float(np.percentile(radial, 50)), "tab:green", "-"),
        ("fleet R95 (p95)", float(np.percentile(radial, 95)), "tab:red", "-"),
    ]
    pred = stats.prediction
    if pred is not None:
        for label, q, color in (("theory CEP", 0.5, "tab:green"), ("theory R95", 0.95, "tab:red")):
            r = float(pred.radial_percentile("pos", q, index=[-1])[0])
            circles.append((label, r, color, "--"))
    for label, r, color, ls in circles:
        ax.plot(
            r * np.sin(ring) / scale,
            r * np.cos(ring) / scale,
            ls=ls,
            color=color,
            lw=1.0,
            label=f"{label} {fmt(r / scale, 3)} {unit}",
        )
    ax.plot(0, 0, "+", color="k", ms=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"pos_e, east ({unit})", fontsize=8)
    ax.set_ylabel(f"pos_n, north ({unit})", fontsize=8)
    lean_axes(ax)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.09), ncol=2, frameon=False)
    plain(
        fig,
        0.05,
        0.955,
        f"Final horizontal position errors at t = {stats.t[-1]:g} s, north against east",
        fontsize=13,
        weight="bold",
    )
    paragraph(
        fig,
        0.05,
        0.935,
        "One dot per finite ship; circles about the truth (the cross) with the radius of the "
        "fleet's CEP and R95 (p50 and p95 of the radial error)"
        + (", dashed: the linear theory's" if pred is not None else "")
        + "."
        + pooled_note(run),
        width=125,
    )
    return True


# -- worst ships -----------------------------------------------------------------------------------
def worst_ship_ids(stats, count: int = WORST_SHIPS) -> np.ndarray:
    """Non-finite ships first (they are the broken ones), then the largest final horiz; ties by
    id."""
    final = stats["horiz"].final
    key = np.where(stats.finite, final, np.inf)
    return np.lexsort((np.arange(final.size), -key))[:count]


def sensor_label(column: str) -> str:
    """gyro_bias_x_deg_h -> 'gyro\nbias x\n(deg/h)'."""
    sensor, kind, axis, *unit = column.split("_")
    return f"{sensor}\n{kind} {axis}\n({'/'.join(unit)})"


SENSOR_COLUMNS = 8  # sensor constants per table on the portrait page


def worst_ships_page(fig, run, stats) -> bool:
    if one_ship(stats):
        return False
    ids = worst_ship_ids(stats)
    sensor_names = list(stats.sensors)
    horiz = stats["horiz"]
    plain(
        fig,
        0.05,
        0.955,
        f"Worst ships: the {len(ids)} largest final horizontal errors\n(non-finite ships "
        "first) and their sensor constants",
        fontsize=12,
        weight="bold",
        va="top",
    )
    header = ["ship", "final\nhoriz (m)", "max\nhoriz (m)", "diverged", "non-\nfinite"]
    rows = [
        [
            str(i),
            fmt(horiz.final[i]),
            fmt(horiz.maxabs[i]),
            "yes" if stats.diverged[i] else "no",
            "no" if stats.finite[i] else "yes",
        ]
        for i in ids
    ]
    y = text_table(
        fig, 0.05, 0.9, header, rows, [0.08, 0.13, 0.13, 0.1, 0.1], fontsize=7, header_lines=2
    )
    for k in range(0, len(sensor_names), SENSOR_COLUMNS):
        names = sensor_names[k : k + SENSOR_COLUMNS]
        rows = [[str(i)] + [fmt(stats.sensors[n][i], 3) for n in names] for i in ids]
        y = text_table(
            fig,
            0.05,
            y - 0.012,
            ["ship"] + [sensor_label(n) for n in names],
            rows,
            [0.08] + [0.105] * len(names),
            fontsize=6.5,
            header_lines=3,
        )
    nonfinite = np.flatnonzero(~stats.finite)
    notes = [
        f"Non-finite ships (excluded from the statistics, listed above first): {len(nonfinite)}"
        + (
            f"; ids {', '.join(map(str, nonfinite[:20]))}{' ...' if len(nonfinite) > 20 else ''}"
            if len(nonfinite)
            else ""
        ),
        f"Diverged ships (kept in the statistics): {int(stats.diverged.sum())}. Criteria: "
        f"{DIVERGED_WORDS}.",
        "Sensor constants as drawn for each ship: gyro bias deg/h, scale factors ppm, "
        "accelerometer bias ug "
        f"(1 ug = {G0:g}e-6 m/s²). Full table: ships.csv.",
    ]
    for line in notes:
        y = paragraph(fig, 0.05, y - 0.01, line, width=125, fontsize=8)
    return True
