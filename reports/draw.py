"""Drawing primitives of the report pages, on matplotlib Figures (no pyplot state): units and
their choice by magnitude, number and word formatting, text tables and paragraphs at figure
coordinates, and axes helpers. Nothing here reads a run: the pages (reports/pages/) do.

All text that comes from the run (scenario name, TOML listing) is drawn with parse_math=False so
that a `$` in it is printed, not typeset. Tables are drawn as one text object per cell
(`text_table`), which costs a third of matplotlib's Table in the PDF writer."""

from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from fleetins.engine.physics.constants import G0

from .stats import (
    CI_LEVEL,
    SCHULER_PERIOD_S,
    UNITS,
    min_ships_for_p95_upper_limit,
    order_statistic_ranks,
)


A4_PORTRAIT = (8.27, 11.69)


A4_LANDSCAPE = (11.69, 8.27)


UG = G0 * 1e-6


ARCSEC = np.pi / 180.0 / 3600.0


DEG = np.pi / 180.0


NMI = 1852.0


KNOT = NMI / 3600.0


ARCSEC_LIMIT = 1800.0  # above 30 arcmin attitude is shown in arcmin


METRE_LIMIT = 2 * NMI  # above 2 nmi position is shown in nmi


CURVE_POINTS = 150  # theory curves that need a root-finding per epoch are drawn at this many epochs


LABELS = {
    "att_n": "att_n (tilt about north)",
    "att_e": "att_e (tilt about east)",
    "att_d": "att_d (azimuth)",
    "roll": "roll",
    "pitch": "pitch",
    "heading": "heading",
    "vel_n": "vel_n (north)",
    "vel_e": "vel_e (east)",
    "vel_d": "vel_d (down)",
    "pos_n": "pos_n (north)",
    "pos_e": "pos_e (east)",
    "pos_d": "pos_d (down)",
    "horiz": "horiz (radial, sqrt(pos_n² + pos_e²))",
}


ATTITUDE = ("att_n", "roll", "att_e", "pitch", "att_d", "heading")  # row-major on a 3 x 2 grid


VELOCITY = ("vel_n", "vel_e", "vel_d")


POSITION = ("pos_n", "pos_e", "pos_d")


HELD_TEXT = "held at the truth reference"


VERTICAL_WORDS = {
    "truth": "vertical channel held at the truth reference (external height)",
    "free": "free (pure inertial) vertical channel",
    "hold": "vertical channel held at the initial height",
}


# -- words and numbers -----------------------------------------------------------------------------
def plural(n: int, word: str, many: str | None = None) -> str:
    return f"{n} {word if n == 1 else (many or word + 's')}"


def fmt(value: float, digits: int = 4) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.{digits}g}"


def duration_words(seconds: float) -> str:
    if seconds >= 7200:
        return f"{seconds:g} s ({seconds / 3600:.2f} h)"
    if seconds >= 120:
        return f"{seconds:g} s ({seconds / 60:.1f} min)"
    return f"{seconds:g} s"


def one_ship(stats) -> bool:
    return stats.finite_ships == 1


def channels_shown(stats, channels) -> list[str]:
    return [ch for ch in channels if ch not in stats.held]


def short_fleet_note(n: int) -> str:
    need = min_ships_for_p95_upper_limit()
    if n >= need:
        return f"{100 * CI_LEVEL:g}% confidence intervals of p50 and p95 from order statistics"
    return (
        f"{n} ships: p50 {100 * CI_LEVEL:g}% CI from order statistics; the p95 of fewer than "
        f"{need} ships has no "
        "upper confidence limit (not a fleet statistic)"
    )


def fleet_size_note(n: int) -> str:
    """Plain words on what percentiles of n ships mean."""
    need = min_ships_for_p95_upper_limit()
    if n == 1:
        return (
            "One ship: its errors are shown against the linear theory's mean and 1/2/3-sigma "
            "band; percentiles "
            "and bounds are not fleet statistics for one ship and are not shown."
        )
    lo50, hi50 = order_statistic_ranks(n, 0.5)
    text = (
        f"{n} ships: {100 * CI_LEVEL:g}% confidence intervals of the percentiles are order "
        "statistics "
        f"(p50: ships ranked {lo50} and {hi50} of {n})."
        if lo50
        else f"{n} ships: too few for a {100 * CI_LEVEL:g}% confidence interval of even the "
        "median (needs >= 6)."
    )
    if n < need:
        text += (
            f" The p95 of {n} ships is not a fleet statistic: its upper confidence limit needs "
            f">= {need} "
            f"ships, so the p95 and the bound fitted to it describe these {n} ships only ('> x' "
            "in a CI column: its lower limit, the only one there is)."
        )
    return text


# -- units -----------------------------------------------------------------------------------------
def peak(stats, channels, signed: bool = False) -> float:
    """Largest p95 or bound of the channels (what the plots must show; p99 would let a few diverged
    ships of a small fleet set the scale), 0 if none is finite; for one ship its largest |error|."""
    if one_ship(stats) or signed:
        values = [np.abs(stats[ch].samples) for ch in channels]
    else:
        values = [stats[ch].p95 for ch in channels] + [
            stats.bounds[ch].values for ch in channels if ch in stats.bounds
        ]
    finite = np.concatenate([np.ravel(v)[np.isfinite(np.ravel(v))] for v in values] + [np.zeros(1)])
    return float(finite.max())


def display_unit(channel: str, peak_value: float) -> tuple[str, float]:
    """(label, SI value of one display unit) chosen by magnitude."""
    units = UNITS[channel]
    if units == "rad":
        return (
            ("arcsec", ARCSEC) if peak_value <= ARCSEC_LIMIT * ARCSEC else ("arcmin", 60 * ARCSEC)
        )
    if units == "m":
        return ("m", 1.0) if peak_value <= METRE_LIMIT else ("nmi", NMI)
    return units, 1.0


def time_axis(t: np.ndarray) -> tuple[np.ndarray, str, float]:
    """(time in display units, label, seconds per display unit)."""
    span = float(t[-1]) if t.size else 0.0
    if span >= 7200:
        return t / 3600.0, "time (h)", 3600.0
    if span >= 120:
        return t / 60.0, "time (min)", 60.0
    return t, "time (s)", 1.0


def plain(fig_or_ax, x, y, s, **kw):
    return fig_or_ax.text(x, y, s, parse_math=False, **kw)


def text_table(
    fig,
    x,
    y,
    header,
    rows,
    widths,
    fontsize=8.0,
    aligns=None,
    line=1.45,
    shade=True,
    header_lines=None,
) -> float:
    """A table at figure coordinates (x, y top-left): one text per cell, the header bold over a
    rule, every other row shaded. `aligns` is a string of l/r/c per column; a cell given as (text,
    align) overrides it. Returns the y below the table."""
    aligns = aligns or "l" + "r" * (len(header) - 1)
    step = fontsize * line / 72.0 / fig.get_figheight()
    head = header_lines or max(str(h).count("\n") + 1 for h in header)
    edges = np.concatenate([[x], x + np.cumsum(widths)])
    ha = {"l": "left", "r": "right", "c": "center"}

    def cell_x(j, align=None):
        align = align or aligns[j]
        return {
            "l": edges[j] + 0.004,
            "r": edges[j + 1] - 0.004,
            "c": 0.5 * (edges[j] + edges[j + 1]),
        }[align]

    for j, text in enumerate(header):
        plain(
            fig,
            cell_x(j),
            y,
            str(text),
            fontsize=fontsize,
            weight="bold",
            va="top",
            ha=ha[aligns[j]],
            linespacing=1.1,
        )
    top = y - step * head - 0.2 * step
    fig.add_artist(
        Line2D(
            [edges[0], edges[-1]],
            [top + 0.1 * step] * 2,
            lw=0.6,
            color="0.3",
            transform=fig.transFigure,
        )
    )
    for i, row in enumerate(rows):
        yy = top - i * step
        if shade and i % 2 == 1:
            fig.add_artist(
                Rectangle(
                    (edges[0], yy - step),
                    edges[-1] - edges[0],
                    step,
                    lw=0,
                    color="0.93",
                    transform=fig.transFigure,
                    zorder=0,
                )
            )
        for j, text in enumerate(row):
            text, align = text if isinstance(text, tuple) else (text, aligns[j])
            plain(
                fig,
                cell_x(j, align),
                yy - 0.5 * step,
                str(text),
                fontsize=fontsize,
                va="center",
                ha=ha[align],
            )
    bottom = top - len(rows) * step
    fig.add_artist(
        Line2D([edges[0], edges[-1]], [bottom] * 2, lw=0.6, color="0.3", transform=fig.transFigure)
    )
    return bottom - 0.3 * step


def paragraph(fig, x, y, text, width=110, fontsize=8.0, color="0.15", **kw) -> float:
    """Wrapped text at (x, y top); returns the y below it."""
    lines = textwrap.fill(text, width).splitlines()
    plain(
        fig, x, y, "\n".join(lines), fontsize=fontsize, va="top", color=color, linespacing=1.3, **kw
    )
    return y - len(lines) * fontsize * 1.3 * 1.0 / 72.0 / fig.get_figheight() - 0.005


def mark_schuler(ax, t_end, seconds_per_unit):
    k = 1
    while k * SCHULER_PERIOD_S <= t_end:
        ax.axvline(k * SCHULER_PERIOD_S / seconds_per_unit, color="tab:purple", lw=0.8, ls="-.")
        ax.text(  # above the axes, off the curves
            k * SCHULER_PERIOD_S / seconds_per_unit,
            1.0,
            f"{k} x 84.4 min",
            color="tab:purple",
            fontsize=6.5,
            ha="center",
            va="bottom",
            transform=ax.get_xaxis_transform(),
        )
        k += 1


def ci_text(lo, hi, scale=1.0, digits=3) -> str:
    if np.isfinite(lo) and np.isfinite(hi):
        return f"{lo / scale:.{digits}g} - {hi / scale:.{digits}g}"
    if np.isfinite(lo):  # too few ships for an upper limit (the pages say so in words)
        return f"> {lo / scale:.{digits}g}"
    return "too few ships"


def set_limits(ax, covered, signed, scale):
    """Show `covered` in full; signed curves (which diverged ships stretch) are clipped to 1.5 x
    that span."""

    def extreme(arrays, fn):
        values = np.concatenate(
            [np.ravel(v)[np.isfinite(np.ravel(v))] for v in arrays] + [np.zeros(1)]
        )
        return float(fn(values)) / scale

    top = extreme(covered, np.max)
    low_signed, high_signed = extreme(signed, np.min), extreme(signed, np.max)
    if top <= 0:
        top = max(high_signed, -low_signed)
    top = max(top, min(high_signed, 1.5 * top))
    low = max(low_signed, -1.5 * top)
    if top <= 0:
        ax.set_ylim(-1, 1)
        plain(ax, 0.5, 0.5, "identically zero", transform=ax.transAxes, ha="center", color="0.4")
        return
    ax.set_ylim(low * 1.08 if low < 0 else 0.0, top * 1.08)


def finish_axes(ax, ch, unit):
    ax.set_ylabel(f"{ch} ({unit})", fontsize=8)
    plain(ax, 0.01, 0.97, LABELS[ch], transform=ax.transAxes, fontsize=7.5, va="top")
    lean_axes(ax)


def lean_axes(ax, nbins: int = 5):
    """Grid, small tick labels and at most ~nbins ticks per axis (every tick is several artists in
    the PDF)."""
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.tick_params(labelsize=7)
    ax.locator_params(nbins=nbins)


def held_note(stats, channels) -> str:
    held = [ch for ch in channels if ch in stats.held]
    return f"; {', '.join(held)} {HELD_TEXT} (identically zero, not shown)" if held else ""


def curve_index(epochs: int) -> np.ndarray:
    return np.unique(np.linspace(0, epochs - 1, min(epochs, CURVE_POINTS)).round().astype(int))


ENVELOPE_BINS = (
    700  # an oscillating channel longer than 2 x this many samples is drawn as its min/max band
)


AXIS_COLORS = ("tab:blue", "tab:orange", "tab:green")


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS):
    """(t, low, high, mean) per bin of a long series, or (t, y, y, y) for a short one."""
    if t.size <= 2 * bins:
        return t, y, y, y
    edges = np.linspace(0, t.size, bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    mean = np.add.reduceat(y, edges[:-1]) / np.diff(edges)
    mid = t[(edges[:-1] + edges[1:] - 1) // 2]
    return mid, lo, hi, mean


def plot_series(ax, t, y, color, label=None, lw=0.8):
    tt, lo, hi, mean = envelope(t, y)
    if tt.size == t.size:
        ax.plot(tt, y, color=color, lw=lw, label=label)
    else:
        ax.fill_between(tt, lo, hi, color=color, alpha=0.35, lw=0, label=label)
        ax.plot(tt, mean, color=color, lw=0.5)


def style(ax, ylabel, nbins: int = 5):
    ax.set_ylabel(ylabel, fontsize=7.5)
    lean_axes(ax, nbins)
