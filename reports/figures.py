"""Report pages drawn on matplotlib Figures (no pyplot state). Each page is `draw(fig, run, stats)
-> bool` (False: the page does not apply to this run and is left out).

All text that comes from the run (scenario name, TOML listing) is drawn with parse_math=False so
that a `$` in it is printed, not typeset. Tables are drawn as one text object per cell
(`text_table`), which costs a third of matplotlib's Table in the PDF writer."""

from __future__ import annotations

import textwrap

import numpy as np

from fleetins.engine.physics.constants import G0

from . import bounds as bounds_mod
from .prediction import folded_normal_cdf, radial_cdf
from .stats import (
    CHANNELS,
    CI_LEVEL,
    SCHULER_PERIOD_S,
    UNITS,
    min_ships_for_p95_upper_limit,
    order_statistic_ranks,
    position_rate,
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
WORST_SHIPS = 10
LISTING_LINES = 78
LISTING_WIDTH = 100
STRIP_SHIPS = (
    50  # below this many ships the final errors are shown ship by ship, not as a histogram
)
PLOTTED_SHIPS = 3  # signed error histories drawn on the fleet pages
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


# -- words and numbers
# -----------------------------------------------------------------------------------------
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


def ships_of(stats) -> int:
    return stats.finite_ships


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
            f"ships, so the p95 and the bound fitted to it describe these {n} ships only."
        )
    return text


# -- units
# -----------------------------------------------------------------------------------------------------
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
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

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


def segment_bounds(run) -> list[tuple[float, str]]:
    """(start time, kind) of the scenario's motion segments inside the run (overrides may cut the
    run short)."""
    scenario = run.meta.get("scenario") if isinstance(run.meta.get("scenario"), dict) else {}
    duration = float(run.meta.get("duration", scenario.get("duration", 0.0)) or 0.0)
    out, start = [], 0.0
    for seg in scenario.get("segments", []) or []:
        if start >= duration:
            break
        out.append((start, str(seg.get("kind", "?"))))
        start += float(seg.get("duration", 0.0))
    if out and start < duration:
        out.append((start, "straight (after the last segment)"))
    return out


def mark_segments(ax, run, seconds_per_unit, label=False):
    for k, (start, kind) in enumerate(segment_bounds(run)):
        if k > 0:
            ax.axvline(start / seconds_per_unit, color="0.45", lw=0.6, ls=":")
        if label:
            ax.text(
                start / seconds_per_unit,
                1.0,
                f" {kind}",
                transform=ax.get_xaxis_transform(),
                fontsize=6,
                va="bottom",
                ha="left",
                color="0.35",
                parse_math=False,
            )


def mark_schuler(ax, t_end, seconds_per_unit):
    k = 1
    while k * SCHULER_PERIOD_S <= t_end:
        ax.axvline(k * SCHULER_PERIOD_S / seconds_per_unit, color="tab:purple", lw=0.8, ls="-.")
        ax.text(
            k * SCHULER_PERIOD_S / seconds_per_unit,
            0.98,
            f" {k} x 84.4 min",
            color="tab:purple",
            fontsize=6.5,
            va="top",
            transform=ax.get_xaxis_transform(),
        )
        k += 1


# -- scenario facts
# --------------------------------------------------------------------------------------------
def scenario_name(run) -> str:
    scenario = run.meta.get("scenario") or {}
    return (
        str(scenario.get("name") or run.path.name) if isinstance(scenario, dict) else str(scenario)
    )


def scenario_dict(run) -> dict:
    scenario = run.meta.get("scenario")
    return scenario if isinstance(scenario, dict) else {}


def run_sentence(run, stats) -> str:
    meta, sc = run.meta, scenario_dict(run)
    duration = float(meta.get("duration", stats.t[-1] if stats.t.size else 0.0))
    parts = [plural(stats.ships, "ship"), duration_words(duration)]
    if "dt" in meta:
        parts.append(f"{float(meta['dt']) * 1e3:g} ms updates")
    if meta.get("algorithm"):
        parts.append(f"{meta['algorithm']} strapdown")
    vertical = meta.get("vertical_channel", sc.get("vertical_channel"))
    if vertical:
        parts.append(VERTICAL_WORDS.get(vertical, f"vertical channel {vertical}"))
    if meta.get("perfect_imu"):
        parts.append("error-free IMU (--perfect-imu)")
    return ", ".join(parts)


def sinusoid_words(terms, unit: str, factor: float) -> str:
    return (
        " + ".join(
            f"{t['amplitude'] / factor:.3g} {unit} ({2 * np.pi / t['omega']:.3g} s)"
            for t in terms
            if t.get("omega")
        )
        or "none"
    )


def motion_sentences(run) -> list[str]:
    sc = scenario_dict(run)
    if "latitude" not in sc:
        return []
    lat, lon = np.degrees(sc["latitude"]), np.degrees(sc["longitude"])
    start = (
        f"Start {abs(lat):.4g} {'N' if lat >= 0 else 'S'} {abs(lon):.4g} "
        f"{'E' if lon >= 0 else 'W'}, "
        f"{sc.get('speed', 0.0):.3g} m/s ({sc.get('speed', 0.0) / KNOT:.3g} kn) on course "
        f"{np.degrees(sc.get('course', 0.0)) % 360:03.0f} deg, {sc.get('velocity_model', '?')} "
        "velocity model"
    )
    if sc.get("course_sigma") or sc.get("position_sigma"):
        start += (
            f"; per ship dispersed by {np.degrees(sc.get('course_sigma', 0)):.3g} deg course and "
            f"{sc.get('position_sigma', 0):.3g} m position (1 sigma)"
        )
    duration = float(run.meta.get("duration", sc.get("duration", 0.0)))
    segs, elapsed = [], 0.0
    for seg in sc.get("segments", []) or []:
        if elapsed >= duration:
            break
        length = min(float(seg["duration"]), duration - elapsed)
        words = f"{seg['kind']} {length:g} s"
        if seg.get("acceleration"):
            words += f" at {seg['acceleration']:.3g} m/s²"
        if seg.get("turn_rate"):
            words += f" turning {np.degrees(seg['turn_rate']):.3g} deg/s"
        if length < float(seg["duration"]):
            words += f" (of {float(seg['duration']):g} s in the file: cut at the run's end)"
        segs.append(words)
        elapsed += float(seg["duration"])
    if segs and elapsed < duration:
        segs.append(f"straight to the end ({duration - elapsed:g} s)")
    osc = [
        f"{name} {np.degrees(sc.get(name + '_mean', 0.0)):.3g} deg mean + "
        f"{sinusoid_words(sc.get(name, []), 'deg', DEG)}"
        for name in ("roll", "pitch", "yaw")
    ]
    osc += [
        f"{name} {sinusoid_words(sc.get(name, []), 'm', 1.0)}"
        for name in ("surge", "sway", "heave")
    ]
    phase = sc.get("sway_phase")
    return [
        start,
        "Motion: " + ("; ".join(segs) if segs else "none"),
        "Oscillation: " + "; ".join(osc) + (f"; phases {phase}" if phase else ""),
    ]


# IMU error terms: (spec key, row label, factor from SI, unit)
GYRO_TERMS = (
    ("bias", "bias (fixed)", 180 / np.pi * 3600, "deg/h"),
    ("bias_sigma", "bias, per-ship 1 sigma", 180 / np.pi * 3600, "deg/h"),
    ("scale_factor", "scale factor (fixed)", 1e6, "ppm"),
    ("scale_factor_sigma", "scale factor, per-ship 1 sigma", 1e6, "ppm"),
    ("noise_density", "white noise (ARW)", 180 / np.pi * 60, "deg/sqrt(h)"),
)
ACCEL_TERMS = (
    ("bias", "bias (fixed)", 1 / UG, "ug"),
    ("bias_sigma", "bias, per-ship 1 sigma", 1 / UG, "ug"),
    ("scale_factor", "scale factor (fixed)", 1e6, "ppm"),
    ("scale_factor_sigma", "scale factor, per-ship 1 sigma", 1e6, "ppm"),
    ("noise_density", "white noise (VRW)", 1 / UG, "ug/sqrt(Hz)"),
)


def axes_value(values, factor) -> str:
    v = np.asarray(values, float) * factor
    if np.all(v == v[0]):
        return f"{v[0]:.4g}"
    return " / ".join(f"{x:.4g}" for x in v) + " (x/y/z)"


def imu_rows(run) -> list[list[str]]:
    sc = scenario_dict(run)
    rows = []
    for sensor, terms in (("gyro", GYRO_TERMS), ("accel", ACCEL_TERMS)):
        spec = sc.get(sensor)
        if not isinstance(spec, dict):
            continue
        for key, label, factor, unit in terms:
            if key in spec:
                rows.append(
                    [sensor if key == "bias" else "", label, axes_value(spec[key], factor), unit]
                )
                if key == "noise_density" and sensor == "accel":
                    rows.append(
                        [
                            "",
                            "white noise (VRW), the same",
                            axes_value(spec[key], 60.0),
                            "m/s/sqrt(h)",
                        ]
                    )
    return rows


# -- headline numbers
# ------------------------------------------------------------------------------------------
def final_abs(stats, ch: str) -> np.ndarray:
    return np.abs(stats[ch].final[stats.finite])


def final_radial(stats, kind: str) -> np.ndarray:
    return np.hypot(stats[f"{kind}_n"].final[stats.finite], stats[f"{kind}_e"].final[stats.finite])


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


def ci_text(lo, hi, scale=1.0, digits=3) -> str:
    if np.isfinite(lo) and np.isfinite(hi):
        return f"{lo / scale:.{digits}g} - {hi / scale:.{digits}g}"
    if np.isfinite(lo):
        return f"> {lo / scale:.{digits}g} (no upper limit)"
    return "too few ships"


def headline(stats) -> list[dict]:
    """The cover's results: final CEP, R95, 2DRMS, horizontal velocity and heading percentiles, each
    with the linear theory beside it (dicts: label, unit, scale, value, lo, hi, theory, note)."""
    pred, last = stats.prediction, -1
    out = []
    radial = final_radial(stats, "pos")
    velocity = final_radial(stats, "vel")
    heading = final_abs(stats, "heading")
    unit_pos, scale_pos = (
        ("m", 1.0) if np.nanmax(np.append(radial, 0)) <= METRE_LIMIT else ("nmi", NMI)
    )
    unit_head, scale_head = display_unit("heading", float(np.nanmax(np.append(heading, 0))))
    for label, values, q, kind, unit, scale in (
        ("CEP (p50 of the radial position error)", radial, 0.5, "pos", unit_pos, scale_pos),
        ("R95 (p95 of the radial position error)", radial, 0.95, "pos", unit_pos, scale_pos),
        ("horizontal velocity error, p50", velocity, 0.5, "vel", "m/s", 1.0),
        ("horizontal velocity error, p95", velocity, 0.95, "vel", "m/s", 1.0),
        ("heading error, p50", heading, 0.5, "heading", unit_head, scale_head),
        ("heading error, p95", heading, 0.95, "heading", unit_head, scale_head),
    ):
        value, lo, hi = percentile_ci(values, q)
        theory = theory95 = rank = np.nan
        if pred is not None:
            if kind == "heading":
                theory, theory95 = (
                    float(pred.abs_percentile("heading", p, index=[last])[0]) for p in (q, 0.95)
                )
                rank = float(
                    folded_normal_cdf(
                        pred.mean("heading")[last], pred.sigma("heading")[last], value
                    )
                )
            else:
                theory, theory95 = (
                    float(pred.radial_percentile(kind, p, index=[last])[0]) for p in (q, 0.95)
                )
                mean, cov = pred.radial(kind, index=[last])
                rank = float(radial_cdf(mean, cov, np.array([value]))[0])
            if theory95 == 0:  # an error-free IMU: the theory predicts no error, no distribution
                rank = np.nan
        out.append(
            dict(
                label=label,
                unit=unit,
                scale=scale,
                value=value,
                lo=lo,
                hi=hi,
                theory=theory,
                theory95=theory95,
                rank=rank,
                q=q,
            )
        )
        if kind == "pos" and q == 0.95:
            drms = np.sqrt(np.mean(radial**2)) if radial.size else np.nan
            out.append(
                dict(
                    label="2DRMS (2 x rms radial position error)",
                    unit=unit,
                    scale=scale,
                    value=2 * drms,
                    lo=np.nan,
                    hi=np.nan,
                    q=None,
                    theory95=np.nan,
                    rank=np.nan,
                    theory=2 * float(pred.radial_rms("pos", index=[last])[0]) if pred else np.nan,
                )
            )
    return out


def dominant_sources(stats) -> str:
    """Where the final error comes from, by linear theory: the largest shares of the mean square."""
    from .budget import INTERACTION, SOURCE_LABELS, error_budget

    budget = error_budget(stats.prediction, stats)
    parts = []
    for quantity in ("horizontal position", "heading"):
        shares = sorted(((budget.share(quantity, s), s) for s in budget.sources), reverse=True)
        top = [
            f"{SOURCE_LABELS[s]} {100 * v:.0f}%"
            for v, s in shares[:2]
            if np.isfinite(v) and v >= 0.05
        ]
        inter = budget.share(quantity, INTERACTION)
        if np.isfinite(inter) and abs(inter) >= 0.05:
            top.append(f"interaction of the fixed errors {100 * inter:+.0f}%")
        if top:
            parts.append(f"{quantity}: " + ", ".join(top))
    return (
        (
            "Where the final error comes from (share of the mean square, error-budget page): "
            + "; ".join(parts)
            + "."
        )
        if parts
        else ""
    )


def theory_reason(run) -> str:
    from .validation import applicable

    return applicable(run) or "the stored truth profile does not sample the run's epochs"


# -- cover
# -----------------------------------------------------------------------------------------------------
def title_page(fig, run, stats) -> bool:
    meta, sc = run.meta, scenario_dict(run)
    t_end = float(stats.t[-1]) if stats.t.size else 0.0
    plain(fig, 0.06, 0.955, "fleetins accuracy report", fontsize=20, weight="bold")
    plain(fig, 0.06, 0.925, scenario_name(run), fontsize=14)
    y = paragraph(
        fig,
        0.06,
        0.905,
        "This run: " + run_sentence(run, stats) + ".",
        width=105,
        fontsize=9,
        color="0.1",
    )
    ship_word = "this ship" if one_ship(stats) else "the fleet"
    question = (
        f"How large are the errors of {ship_word} after {duration_words(t_end)}, and what does "
        "linear "
        "theory expect?"
    )
    y = (
        paragraph(fig, 0.06, y - 0.004, question, width=80, fontsize=10.5, color="k", weight="bold")
        - 0.004
    )
    rows = []
    for item in headline(stats):
        s = item["scale"]
        if one_ship(stats):
            if item["q"] != 0.5:
                continue
            rows.append(
                [
                    item["label"]
                    .split(",")[0]
                    .replace("CEP (p50 of the radial position error)", "radial position error"),
                    item["unit"],
                    f"{item['value'] / s:.4g}",
                    fmt(item["theory"] / s),
                    fmt(item["theory95"] / s),
                    fmt(100 * item["rank"], 3),
                ]
            )
        else:
            rows.append(
                [
                    item["label"],
                    item["unit"],
                    f"{item['value'] / s:.4g}",
                    "-" if item["q"] is None else ci_text(item["lo"], item["hi"], s),
                    fmt(item["theory"] / s),
                ]
            )
    if one_ship(stats):
        header = [
            "at the final epoch",
            "unit",
            f"ship {int(np.flatnonzero(stats.finite)[0])}",
            "theory p50",
            "theory p95",
            "ship's percentile\nin the theory",
        ]
        widths = [0.30, 0.07, 0.12, 0.12, 0.12, 0.17]
    else:
        header = [
            f"at the final epoch, {plural(stats.finite_ships, 'ship')}",
            "unit",
            "simulation",
            f"{100 * CI_LEVEL:g}% CI",
            "linear theory",
        ]
        widths = [0.36, 0.07, 0.12, 0.21, 0.12]
    y = text_table(fig, 0.06, y, header, rows, widths, fontsize=8.5, aligns="lrrrrr"[: len(header)])
    notes = []
    sweep = meta.get("sweep")
    if sweep is not None:
        notes.append(
            f"A sweep of {' + '.join(sweep['keys'])} over {len(sweep['labels'])} values "
            f"({', '.join(sweep['labels'])}), {plural(sweep['ships_per_value'], 'ship')} each: "
            "the numbers "
            "above and on the fleet pages pool every value; the sweep page and sweep.csv give "
            "each value's "
            f"own. The IMU and motion below are those of the first value ({sweep['labels'][0]})."
        )
    if stats.prediction is None:
        notes.append(f"Linear theory: not available ({theory_reason(run)}).")
    else:
        notes.append(
            "Linear theory: the linear SINS error model (engine/physics/linear_error.py; 21 "
            "states and those of any datasheet terms) along ship 0's stored "
            "truth, the fleet's error taken as normal with the predicted mean and sigma."
        )
        if run.meta.get("perfect_imu"):
            notes.append(
                "Error-free IMU: the linear theory predicts no error; what the run shows is the "
                "strapdown "
                "algorithm's own error."
            )
        else:
            notes.append(dominant_sources(stats))
    rate = position_rate(stats.t, stats["horiz"].p50)
    notes.append(
        f"Position-error rate: {fmt(rate.rate_nmi_per_h, 3)} nmi/h ({rate.reason})."
        if np.isfinite(rate.rate_nmi_per_h)
        else f"Position-error rate: {rate.reason}."
    )
    notes.append(fleet_size_note(stats.finite_ships))
    bad = stats.ships - stats.finite_ships
    if bad or stats.diverged.any():
        notes.append(
            f"{plural(bad, 'ship')} non-finite (excluded), "
            f"{plural(int(stats.diverged.sum()), 'ship')} "
            "diverged (kept, flagged in ships.csv)."
        )
    for note in filter(None, notes):
        y = paragraph(fig, 0.06, y, note, width=118, fontsize=7.8)
    y -= 0.01
    plain(fig, 0.06, y, "The run", fontsize=10.5, weight="bold", va="top")
    y -= 0.02
    for line in motion_sentences(run):
        y = paragraph(fig, 0.06, y, line, width=118, fontsize=7.8)
    rows = imu_rows(run)
    if rows:
        y -= 0.008
        plain(
            fig,
            0.06,
            y,
            "IMU error budget (as configured; every ship draws its random constants)",
            fontsize=10.5,
            weight="bold",
            va="top",
        )
        y = text_table(
            fig,
            0.06,
            y - 0.02,
            ["sensor", "term", "value", "unit"],
            rows,
            [0.08, 0.28, 0.36, 0.12],
            fontsize=8,
            aligns="llrl",
        )
        plain(
            fig,
            0.06,
            y,
            "Initial navigation errors: none (the scenario format has none; navigation starts "
            "at the truth).",
            fontsize=7.5,
            va="top",
            color="0.3",
        )
        y -= 0.02
    description = str(sc.get("description", "")).strip()
    if description:
        y = paragraph(
            fig,
            0.06,
            y - 0.004,
            "The scenario file's own description (written for its default fleet "
            f'and duration; this run is described above): "{description}"',
            width=125,
            fontsize=7,
            color="0.4",
        )
    versions = meta.get("versions") or {}
    provenance = (
        f"seed {meta.get('seed', 'n/a')} · device {meta.get('device', 'n/a')} · created "
        f"{meta.get('created', 'n/a')} · run directory {run.path.name} · "
        + " · ".join(f"{k} {v}" for k, v in sorted(versions.items()))
    )
    paragraph(fig, 0.06, 0.045, provenance, width=140, fontsize=6.5, color="0.4")
    return True


# -- final-epoch table and bounds
# ------------------------------------------------------------------------------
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


# -- time histories: fleet
# -------------------------------------------------------------------------------------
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


# -- time histories: one ship
# ----------------------------------------------------------------------------------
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


def held_note(stats, channels) -> str:
    held = [ch for ch in channels if ch in stats.held]
    return f"; {', '.join(held)} {HELD_TEXT} (identically zero, not shown)" if held else ""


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
        note = ("" if one else short_fleet_note(stats.finite_ships)) + held_note(stats, channels)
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


# -- position
# --------------------------------------------------------------------------------------------------
def radial_statistics(stats) -> dict:
    """CEP, R95, DRMS and 2DRMS of the fleet against time (m)."""
    drms = np.sqrt(stats["pos_n"].rms ** 2 + stats["pos_e"].rms ** 2)
    return {
        "CEP (p50)": stats["horiz"].p50,
        "R95 (p95)": stats["horiz"].p95,
        "DRMS": drms,
        "2DRMS": 2 * drms,
    }


def curve_index(epochs: int) -> np.ndarray:
    return np.unique(np.linspace(0, epochs - 1, min(epochs, CURVE_POINTS)).round().astype(int))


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
        textwrap.fill(words + held_note(stats, POSITION), 140),
        ha="center",
        va="top",
        fontsize=6.5,
        color="0.3",
    )
    return True


# -- final-error distribution
# ----------------------------------------------------------------------------------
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


# -- worst ships
# -----------------------------------------------------------------------------------------------
def worst_ship_ids(stats, count: int = WORST_SHIPS) -> np.ndarray:
    """Non-finite ships first (they are the broken ones), then the largest final horiz; ties by
    id."""
    final = stats["horiz"].final
    key = np.where(stats.finite, final, np.inf)
    return np.lexsort((np.arange(final.size), -key))[:count]


def sensor_label(column: str) -> str:
    """gyro_bias_x_deg_h -> 'gyro bias x\n(deg/h)'."""
    sensor, kind, axis, *unit = column.split("_")
    return f"{sensor} {kind} {axis}\n({'/'.join(unit)})"


def worst_ships_page(fig, run, stats) -> bool:
    if one_ship(stats):
        return False
    ids = worst_ship_ids(stats)
    sensor_names = list(stats.sensors)
    header = ["ship", "final\nhoriz (m)", "max\nhoriz (m)", "diverged", "non-\nfinite"] + [
        sensor_label(name) for name in sensor_names
    ]
    horiz = stats["horiz"]
    rows = [
        [
            str(i),
            fmt(horiz.final[i]),
            fmt(horiz.maxabs[i]),
            "yes" if stats.diverged[i] else "no",
            "no" if stats.finite[i] else "yes",
        ]
        + [fmt(stats.sensors[n][i], 3) for n in sensor_names]
        for i in ids
    ]
    plain(
        fig,
        0.03,
        0.93,
        f"Worst ships: the {len(ids)} largest final horizontal errors (non-finite ships "
        "first) and their sensor constants",
        fontsize=13,
        weight="bold",
    )
    width = 0.94 / len(header)
    y = text_table(
        fig,
        0.03,
        0.87,
        header,
        rows,
        [width] * len(header),
        fontsize=6.5,
        aligns="r" * len(header),
        header_lines=2,
    )
    nonfinite = np.flatnonzero(~stats.finite)
    notes = [
        f"Non-finite ships (excluded from the statistics, listed above first): {len(nonfinite)}"
        + (
            f"; ids {', '.join(map(str, nonfinite[:20]))}{' ...' if len(nonfinite) > 20 else ''}"
            if len(nonfinite)
            else ""
        ),
        f"Diverged ships (kept in the statistics): {int(stats.diverged.sum())}. Criteria: at any "
        "epoch horiz > "
        "1000 x the fleet median final horiz, or horiz > 1e7 m, or |attitude error| > 0.1 rad.",
        "Sensor constants as drawn for each ship: gyro bias deg/h, scale factors ppm, "
        "accelerometer bias ug "
        f"(1 ug = {G0:g}e-6 m/s²). Full table: ships.csv.",
    ]
    for line in notes:
        y = paragraph(fig, 0.03, y - 0.01, line, width=150, fontsize=8)
    return True


# -- scenario listing
# ------------------------------------------------------------------------------------------
def listing_chunks(text: str) -> list[list[str]]:
    lines = []
    for line in (text or "").expandtabs(4).splitlines() or ["(no scenario text stored in the run)"]:
        lines += textwrap.wrap(
            line, LISTING_WIDTH, subsequent_indent="    ", drop_whitespace=False
        ) or [""]
    return [lines[i : i + LISTING_LINES] for i in range(0, len(lines), LISTING_LINES)]


def listing_page(lines: list[str], index: int, total: int):
    def draw(fig, run, stats) -> bool:
        plain(
            fig,
            0.06,
            0.955,
            f"Scenario listing ({index + 1}/{total}): the file as given; --ships, --seed and "
            "--duration override it",
            fontsize=12,
            weight="bold",
        )
        plain(
            fig,
            0.06,
            0.93,
            "\n".join(lines),
            family="monospace",
            fontsize=7.2,
            va="top",
            linespacing=1.3,
        )
        return True

    return draw


def scenario_pages(run) -> list:
    chunks = listing_chunks(str(run.meta.get("scenario_text") or ""))
    return [listing_page(chunk, i, len(chunks)) for i, chunk in enumerate(chunks)]
