"""The cover page: the run in one sentence, the headline errors against the linear theory, where
they come from, the motion, the IMU as configured and the provenance."""

from __future__ import annotations


import numpy as np

from fleetins.engine.physics.constants import G0


from ..draw import (
    UG,
    DEG,
    NMI,
    KNOT,
    METRE_LIMIT,
    VERTICAL_WORDS,
    plural,
    fmt,
    duration_words,
    one_ship,
    fleet_size_note,
    display_unit,
    plain,
    text_table,
    paragraph,
    ci_text,
)
from ..budget import INTERACTION, SOURCE_LABELS, error_budget
from ..prediction import folded_normal_cdf, radial_cdf
from ..stats import (
    CI_LEVEL,
    position_rate,
    percentile_ci,
)
from ..stored import scenario_of, sweep_of
from ..validation import applicable


# -- scenario facts --------------------------------------------------------------------------------
def scenario_name(run) -> str:
    return scenario_of(run).name or run.path.name


def run_sentence(run, stats) -> str:
    meta, sc = run.meta, scenario_of(run)
    duration = float(meta.get("duration", stats.t[-1] if stats.t.size else 0.0))
    parts = [plural(stats.ships, "ship"), duration_words(duration)]
    if "dt" in meta:
        parts.append(f"{float(meta['dt']) * 1e3:g} ms updates")
    if meta.get("algorithm"):
        parts.append(f"{meta['algorithm']} strapdown")
    vertical = meta.get("vertical_channel", sc.vertical_channel)
    if vertical:
        parts.append(VERTICAL_WORDS.get(vertical, f"vertical channel {vertical}"))
    if meta.get("perfect_imu"):
        parts.append("error-free IMU (--perfect-imu)")
    return ", ".join(parts)


def sinusoid_words(terms, unit: str, factor: float) -> str:
    return (
        " + ".join(
            f"{t.amplitude / factor:.3g} {unit} ({2 * np.pi / t.omega:.3g} s)"
            for t in terms
            if t.omega
        )
        or "none"
    )


def motion_sentences(run) -> list[str]:
    sc = scenario_of(run)
    m = sc.motion
    if m is None:
        return []
    lat, lon = np.degrees(m.latitude), np.degrees(m.longitude)
    start = (
        f"Start {abs(lat):.4g} {'N' if lat >= 0 else 'S'} {abs(lon):.4g} "
        f"{'E' if lon >= 0 else 'W'}, "
        f"{m.speed:.3g} m/s ({m.speed / KNOT:.3g} kn) on course "
        f"{np.degrees(m.course) % 360:03.0f} deg, {m.velocity_model} velocity model"
    )
    if m.course_sigma or m.position_sigma:
        start += (
            f"; per ship dispersed by {np.degrees(m.course_sigma):.3g} deg course and "
            f"{m.position_sigma:.3g} m position (1 sigma)"
        )
    duration = float(run.meta.get("duration", sc.duration))
    segs, elapsed = [], 0.0
    for seg in m.segments:
        if elapsed >= duration:
            break
        length = min(seg.duration, duration - elapsed)
        words = f"{seg.kind} {length:g} s"
        if seg.acceleration:
            words += f" at {seg.acceleration:.3g} m/s²"
        if seg.turn_rate:
            words += f" turning {np.degrees(seg.turn_rate):.3g} deg/s"
        if length < seg.duration:
            words += f" (of {seg.duration:g} s in the file: cut at the run's end)"
        segs.append(words)
        elapsed += seg.duration
    if segs and elapsed < duration:
        segs.append(f"straight to the end ({duration - elapsed:g} s)")
    osc = [
        f"{name} {np.degrees(getattr(m, name + '_mean')):.3g} deg mean + "
        f"{sinusoid_words(getattr(m, name), 'deg', DEG)}"
        for name in ("roll", "pitch", "yaw")
    ]
    osc += [
        f"{name} {sinusoid_words(getattr(m, name), 'm', 1.0)}"
        for name in ("surge", "sway", "heave")
    ]
    lines = [start, "Motion: " + ("; ".join(segs) if segs else "none")]
    if m.oscillates or sc.sea is None:
        phase = m.sway_phase
        lines.append("Oscillation: " + "; ".join(osc) + (f"; phases {phase}" if phase else ""))
    if sc.sea is not None:
        lines.append(sea_words(sc))
    return lines


DEG_H = 180 / np.pi * 3600  # rad/s -> deg/h
ARCSEC_PER_RAD = 180 / np.pi * 3600
# IMU error terms: (Triad field, row label, factor from SI, unit, always shown); the datasheet
# terms are listed where configured (non-zero)
GYRO_TERMS = (
    ("bias", "bias (fixed)", DEG_H, "deg/h", True),
    ("bias_sigma", "bias, per-ship 1 sigma", DEG_H, "deg/h", True),
    ("scale_factor", "scale factor (fixed)", 1e6, "ppm", True),
    ("scale_factor_sigma", "scale factor, per-ship 1 sigma", 1e6, "ppm", True),
    ("noise_density", "white noise (ARW)", 180 / np.pi * 60, "deg/sqrt(h)", True),
    ("bias_instability", "bias instability (Gauss-Markov sigma)", DEG_H, "deg/h", False),
    ("bias_correlation_time", "its correlation time", 1.0, "s", False),
    ("random_walk", "rate random walk", DEG_H * 60, "deg/h/sqrt(h)", False),
    ("scale_factor_asymmetry", "scale-factor asymmetry", 1e6, "ppm", False),
    ("scale_factor_asymmetry_sigma", "asymmetry, per-ship 1 sigma", 1e6, "ppm", False),
    ("misalignment", "misalignment (off-diagonal)", ARCSEC_PER_RAD, "arcsec", False),
    ("misalignment_sigma", "misalignment, per-ship 1 sigma", ARCSEC_PER_RAD, "arcsec", False),
    ("g_sensitivity", "g-sensitivity", DEG_H * G0, "deg/h/g", False),
    ("g_sensitivity_sigma", "g-sensitivity, per-ship 1 sigma", DEG_H * G0, "deg/h/g", False),
    ("resolution", "quantization (increment LSB)", ARCSEC_PER_RAD, "arcsec", False),
)
ACCEL_TERMS = (
    ("bias", "bias (fixed)", 1 / UG, "ug", True),
    ("bias_sigma", "bias, per-ship 1 sigma", 1 / UG, "ug", True),
    ("scale_factor", "scale factor (fixed)", 1e6, "ppm", True),
    ("scale_factor_sigma", "scale factor, per-ship 1 sigma", 1e6, "ppm", True),
    ("noise_density", "white noise (VRW)", 1 / UG, "ug/sqrt(Hz)", True),
    ("bias_instability", "bias instability (Gauss-Markov sigma)", 1 / UG, "ug", False),
    ("bias_correlation_time", "its correlation time", 1.0, "s", False),
    ("random_walk", "acceleration random walk", 60 / UG, "ug/sqrt(h)", False),
    ("scale_factor_asymmetry", "scale-factor asymmetry", 1e6, "ppm", False),
    ("scale_factor_asymmetry_sigma", "asymmetry, per-ship 1 sigma", 1e6, "ppm", False),
    ("misalignment", "misalignment (off-diagonal)", ARCSEC_PER_RAD, "arcsec", False),
    ("misalignment_sigma", "misalignment, per-ship 1 sigma", ARCSEC_PER_RAD, "arcsec", False),
    ("resolution", "quantization (increment LSB)", 1e3, "mm/s", False),
)


def axes_value(values, factor) -> str:
    v = np.asarray(values, float)
    if v.ndim == 2:  # a 3 x 3 matrix: its off-diagonal elements (the diagonal is a scale factor)
        v = v[~np.eye(3, dtype=bool)]
    v = v * factor
    if np.all(v == v[0]):
        return f"{v[0]:.4g}"
    if v.size == 6:
        return " / ".join(f"{x:.3g}" for x in v) + " (xy xz yx yz zx zy)"
    return " / ".join(f"{x:.4g}" for x in v) + " (x/y/z)"


def imu_rows(run) -> list[list[str]]:
    """Every configured term of both triads (the five of the seed model always, the datasheet
    terms where non-zero), and the grade preset that filled the terms a table left out."""
    sc = scenario_of(run)
    rows = []
    for sensor, terms in (("gyro", GYRO_TERMS), ("accel", ACCEL_TERMS)):
        spec = getattr(sc, sensor)
        if spec is None:
            continue
        first = len(rows)
        for key, label, factor, unit, always in terms:
            value = getattr(spec, key)
            if not always and not np.any(np.asarray(value, float)):
                continue
            rows.append(["", label, axes_value(value, factor), unit])
            if key == "noise_density" and sensor == "accel":
                rows.append(
                    ["", "white noise (VRW), the same", axes_value(value, 60.0), "m/s/sqrt(h)"]
                )
        if spec.grade:
            rows.insert(first, ["", "grade preset (fills the terms not written)", spec.grade, ""])
        rows[first][0] = "gyro" if sensor == "gyro" else "accel"
    return rows


def initial_words(run) -> str:
    sc = scenario_of(run)
    e = sc.initial_error
    words = (
        "Initial navigation errors: none ([initial_error] not set; navigation starts at the truth)."
        if e is None
        else "Initial navigation errors ([initial_error], 1 sigma per ship): attitude "
        f"{axes_value(e.attitude, ARCSEC_PER_RAD)} arcsec (N/E/D), velocity "
        f"{axes_value(e.velocity, 1.0)} m/s, position {axes_value(e.position, 1.0)} m."
    )
    if sc.alignment is not None:
        words += (
            f" The INS aligns first ([alignment]): coarse to {sc.alignment.coarse:g} s, fine "
            f"alignment to {sc.alignment.duration:g} s."
        )
    return words


def sea_words(sc) -> str:
    sea = sc.sea
    if sea is None:
        return ""
    hull = sea.ship
    return (
        f"Sea ([sea]): {sea.spectrum} spectrum, Hs {sea.hs:.3g} m, Tp {sea.tp:.3g} s, waves "
        f"travelling {np.degrees(sea.relative_heading):.0f} deg from the bow, "
        f"{sea.components} components, phases {sea.phases}; hull {hull.length:g} x "
        f"{hull.beam:g} x {hull.draft:g} m (L x B x T), GM {hull.gm:g} m, natural roll period "
        f"{hull.roll_period:.3g} s."
    )


# -- headline numbers ------------------------------------------------------------------------------
def final_abs(stats, ch: str) -> np.ndarray:
    return np.abs(stats[ch].final[stats.finite])


def final_radial(stats, kind: str) -> np.ndarray:
    return np.hypot(stats[f"{kind}_n"].final[stats.finite], stats[f"{kind}_e"].final[stats.finite])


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
    return applicable(run) or "the stored truth profile does not sample the run's epochs"


# -- cover -----------------------------------------------------------------------------------------
def sweep_headline(sweep, groups) -> tuple[list, list, list]:
    """The cover's table for a sweep: each value's own final CEP, R95, velocity and heading p95
    with its own linear theory's CEP (never the values pooled)."""
    pos = max([g.values["r95"] for g in groups if np.isfinite(g.values["r95"])] + [0.0])
    unit_pos, scale_pos = ("m", 1.0) if pos <= METRE_LIMIT else ("nmi", NMI)
    heading = max([g.values["heading_p95"] for g in groups if np.isfinite(g.values["heading_p95"])])
    unit_head, scale_head = display_unit("heading", heading if np.isfinite(heading) else 0.0)
    header = [
        f"{sweep.keys_text} =",
        "ships",
        f"CEP\n({unit_pos})",
        f"R95\n({unit_pos})",
        "velocity\np95 (m/s)",
        f"heading\np95 ({unit_head})",
        f"theory\nCEP ({unit_pos})",
    ]
    rows = [
        [
            g.label,
            f"{g.finite_ships}/{g.ships}",
            fmt(g.values["cep"] / scale_pos),
            fmt(g.values["r95"] / scale_pos),
            fmt(g.values["vel_p95"]),
            fmt(g.values["heading_p95"] / scale_head),
            fmt(g.theory.get("cep", np.nan) / scale_pos),
        ]
        for g in groups[:12]
    ]
    return header, rows, [0.22, 0.07, 0.1, 0.1, 0.11, 0.13, 0.13]


def title_page(fig, run, stats) -> bool:
    meta, sc = run.meta, scenario_of(run)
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
    sweep = sweep_of(run)
    groups = getattr(stats, "sweep", None)
    if sweep is not None and groups:
        header, rows, widths = sweep_headline(sweep, groups)
    y = text_table(
        fig, 0.06, y, header, rows, widths, fontsize=8.5, aligns="l" + "r" * (len(header) - 1)
    )
    notes = []
    if sweep is not None and groups:
        notes.append(
            f"A sweep of {sweep.keys_text} over {len(sweep.labels)} values, "
            f"{plural(sweep.ships_per_value, 'ship')} each: one row per value (its own ships and "
            "its own linear theory; CIs and the 2DRMS on the sweep page and in sweep.csv). The "
            "position, velocity and attitude pages pool every value; the IMU and motion below "
            f"are those of the first value ({sweep.labels[0]})."
        )
    elif sweep is not None:
        notes.append(
            f"A sweep of {sweep.keys_text} over {len(sweep.labels)} values "
            f"({', '.join(sweep.labels)}), {plural(sweep.ships_per_value, 'ship')} each: "
            "the numbers "
            "above and on the fleet pages pool every value; the sweep page and sweep.csv give "
            "each value's "
            f"own. The IMU and motion below are those of the first value ({sweep.labels[0]})."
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
        ""
        if sweep is not None
        else f"Position-error rate: {fmt(rate.rate_nmi_per_h, 3)} nmi/h ({rate.reason})."
        if np.isfinite(rate.rate_nmi_per_h)
        else f"Position-error rate: {rate.reason}."
    )
    notes.append(fleet_size_note(stats.finite_ships))
    bounds = getattr(stats, "bounds", None) or {}
    reasons = {b.status for ch, b in bounds.items() if ch not in stats.held and not b.fitted}
    if len(reasons) == 1 and not any(b.fitted for b in bounds.values()) and not one_ship(stats):
        notes.append(f"95% error-growth bounds: {reasons.pop()}.")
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
            "IMU as configured (every ship draws its random constants)",
            fontsize=10.5,
            weight="bold",
            va="top",
        )
        starts = [i for i, row in enumerate(rows) if row[0]] + [len(rows)]
        bottom = y - 0.02
        for k, (a, b) in enumerate(zip(starts[:-1], starts[1:])):
            triad = [row[1:] for row in rows[a:b]]
            x = 0.06 + 0.45 * k
            bottom = min(
                bottom,
                text_table(
                    fig,
                    x,
                    y - 0.02,
                    [rows[a][0], "value", "unit"],
                    triad,
                    [0.2, 0.15, 0.08],
                    fontsize=6.6,
                    aligns="lrl",
                ),
            )
        y = bottom
    y = paragraph(fig, 0.06, y, initial_words(run), width=130, fontsize=7.2, color="0.3")
    description = sc.description.strip()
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
