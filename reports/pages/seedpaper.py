"""The seed paper's own numbers (Luo et al., Design of New Marine SINS Digital Simulator, section
5.2): its reported accuracy set beside what its stated sensor errors must produce by linear theory
and by this simulation, and why they differ. Drawn for the seed scenario
(`scenarios/seed-paper.toml`, name "seed-paper") only."""

from __future__ import annotations


import numpy as np

from fleetins.engine.physics.constants import G0

from ..budget import error_budget
from ..stored import scenario_of
from ..draw import (
    ARCSEC,
    plural,
    fmt,
    one_ship,
    plain,
    text_table,
    paragraph,
)


SEED_NAME = "seed-paper"


PAPER_DURATION_S = 1450.0


ARCMIN = 60.0 * ARCSEC


# section 5.2: "attitude angle errors between 1e-4 and 1e-3 arcmin, velocity errors between 0.01 and
# 0.02 m/s"
PAPER = {"attitude_arcmin": (1e-4, 1e-3), "velocity_mps": (0.01, 0.02)}


ROWS = (
    ("roll", "arcmin"),
    ("pitch", "arcmin"),
    ("heading", "arcmin"),
    ("vel_n", "m/s"),
    ("vel_e", "m/s"),
)


def is_seed_run(run) -> bool:
    return scenario_of(run).name == SEED_NAME


def simulated_p50(stats, ch: str) -> float:
    return float(np.median(np.abs(stats[ch].final[stats.finite])))


def seed_paper_page(fig, run, stats) -> bool:
    if not is_seed_run(run) or not stats.t.size:
        return False
    pred = stats.prediction
    t_end = float(stats.t[-1])
    plain(
        fig,
        0.05,
        0.962,
        "The seed paper's reported accuracy against its own sensor errors",
        fontsize=13,
        weight="bold",
    )
    y = paragraph(
        fig,
        0.05,
        0.94,
        "Luo et al., section 5.2 (figures 6-7), after 1450 s with a gyro drift of "
        "0.01 deg/h, ARW 0.001 deg/sqrt(h), accelerometer bias 1e-4 g and accelerometer noise "
        "1e-5 g sqrt(s): 'attitude angle errors between 1e-4 and 1e-3 arcmin, velocity errors "
        "between "
        "0.01 and 0.02 m/s'. Below: the same quantities at the end of this run "
        f"(t = {t_end:g} s"
        + (
            ""
            if abs(t_end - PAPER_DURATION_S) < 0.5
            else f"; the paper's end point is {PAPER_DURATION_S:g} s: run the scenario "
            "with its own duration to compare there"
        )
        + ").",
        width=120,
        fontsize=8,
    )
    who = (
        f"ship {stats.sample_ships[0]}"
        if one_ship(stats)
        else f"p50 of {plural(stats.finite_ships, 'ship')}"
    )
    header = [
        "quantity",
        "unit",
        "paper",
        "linear theory\n(p50 of |error|)",
        f"this simulation\n({who})",
        "simulation /\npaper's upper end",
    ]
    rows = []
    for ch, unit in ROWS:
        scale = ARCMIN if unit == "arcmin" else 1.0
        lo, hi = PAPER["attitude_arcmin"] if unit == "arcmin" else PAPER["velocity_mps"]
        theory = (
            float(pred.abs_percentile(ch, 0.5, index=[-1])[0]) / scale
            if pred is not None
            else np.nan
        )
        sim = simulated_p50(stats, ch) / scale
        rows.append([ch, unit, f"{lo:g} - {hi:g}", fmt(theory, 3), fmt(sim, 3), fmt(sim / hi, 3)])
    y = text_table(
        fig,
        0.05,
        y - 0.004,
        header,
        rows,
        [0.12, 0.08, 0.14, 0.19, 0.22, 0.17],
        fontsize=8,
        aligns="llrrrr",
        header_lines=2,
    )
    y -= 0.015
    plain(fig, 0.05, y, "Why they differ", fontsize=11, weight="bold", va="top")
    y -= 0.022
    bias = G0 * 1e-4
    tilt_eq = bias / G0
    drift = np.radians(0.01) / 3600.0
    reasons = [
        "1. Tilt. An accelerometer bias of 1e-4 g is balanced only by a platform tilt of bias/g "
        f"= {tilt_eq:.1e} "
        f"rad = {tilt_eq / ARCMIN:.3f} arcmin: the Schuler loop oscillates about that tilt, so "
        "no INS with the "
        f"paper's accelerometers can hold roll and pitch to 1e-3 arcmin ({1e-3 * ARCMIN:.1e} rad), "
        f"{tilt_eq / (1e-3 * ARCMIN):.0f} x smaller.",
        f"2. Heading. The gyro drift of 0.01 deg/h alone turns the heading by drift x t = "
        f"{drift * t_end / ARCMIN:.3f} arcmin in {t_end:g} s "
        f"({drift * PAPER_DURATION_S / ARCMIN:.3f} arcmin "
        f"in 1450 s), {drift * PAPER_DURATION_S / (1e-3 * ARCMIN):.0f} x the paper's upper end.",
    ]
    if pred is not None:
        budget = error_budget(pred, stats)
        vel_accel = np.sqrt(budget.ms["horizontal velocity"]["accel_bias"])
        vel_gyro = np.sqrt(budget.ms["horizontal velocity"]["gyro_bias"])
        tilt_accel = np.sqrt(budget.ms["tilt (level attitude)"]["accel_bias"])
        reasons[0] += (
            f" Linear theory with the accelerometer bias alone: {tilt_accel / ARCMIN:.3f} arcmin "
            "of tilt "
            f"at t = {t_end:g} s."
        )
        reasons.append(
            f"3. Velocity. By linear theory the accelerometer bias alone gives {vel_accel:.3g} "
            "m/s of horizontal "
            f"velocity error at t = {t_end:g} s (bias x sin(ws t)/ws in the Schuler loop) and "
            "the gyro drift "
            f"alone {vel_gyro:.3g} m/s, {vel_accel / PAPER['velocity_mps'][1]:.0f} x and "
            f"{vel_gyro / PAPER['velocity_mps'][1]:.1f} x the paper's 0.02 m/s. On this "
            "accelerating ship "
            "(1.5 m/s² to 2.2 km/s) the tilt also projects the specific force into the velocity "
            "(f x phi)."
        )
    reasons += [
        "4. Simulation and theory agree with each other (table, and the theory-vs-simulation "
        "page) and both lie "
        "far above the paper's ranges, so the difference is not this simulator's algorithm: with "
        "an error-free "
        "IMU its own error after 1450 s is 7.6e-5 m/s and 8.7e-9 rad = 3.0e-5 arcmin "
        "(tests/test_truth.py, "
        "error-free floors), below the paper's figures too. The paper's curves cannot be the "
        "error of its stated "
        "sensors; it does not say how they were computed.",
        "5. A reading that would fit the attitude range (not checkable from the paper): in "
        "radians, 1e-4 - 1e-3 "
        "rad = 0.34 - 3.4 arcmin, the size of the tilt (bias/g = 1e-4 rad) and heading errors "
        "above. No "
        "change of unit brings the velocity range to the 1e-1 - 1 m/s that its accelerometer "
        "bias produces.",
    ]
    for text in reasons:
        y = paragraph(fig, 0.05, y, text, width=118, fontsize=8) - 0.006
    return True
