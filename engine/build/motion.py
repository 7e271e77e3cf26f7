"""The trajectory model of a shard's ships (kernels/trajectory.py Motion) and the MotionKind its
per-ship truth kernels are compiled for."""

from __future__ import annotations

import math

import numpy as np

from ..devices import warp
from ..physics import mean_motion, track as tracks
from ..physics.choices import MeanMotion, TruthRule, VelocityModel
from ..physics.draws import OSCILLATION_CHANNELS, oscillation_terms
from ..physics.earth import earth_model
from ..scenario import Scenario
from .sea import _set_sea


def segment_table(sc: Scenario) -> dict[str, np.ndarray]:
    """Segments as start time, start speed, accumulated course change, acceleration, turn rate; the
    last one extends past the run (a straight continuation when the scenario's segments end
    early)."""
    t0, speed0, course0, accel, rate = [], [], [], [], []
    t, speed, course = 0.0, sc.speed, 0.0
    for seg in sc.segments:
        if t >= sc.duration:
            break
        a = 0.0 if seg.kind == "moored" else seg.acceleration
        r = 0.0 if seg.kind == "moored" else seg.turn_rate
        t0.append(t), speed0.append(speed), course0.append(course), accel.append(a), rate.append(r)
        t, speed, course = t + seg.duration, speed + a * seg.duration, course + r * seg.duration
    if not t0 or t < sc.duration:
        (
            t0.append(t),
            speed0.append(speed),
            course0.append(course),
            accel.append(0.0),
            rate.append(0.0),
        )
    return {
        k: np.asarray(v, dtype=np.float64)
        for k, v in (
            ("t0", t0),
            ("speed0", speed0),
            ("course0", course0),
            ("accel", accel),
            ("rate", rate),
        )
    }


def mean_model(sc: Scenario) -> MeanMotion:
    if sc.track is not None:
        return MeanMotion.TRACK
    return MeanMotion.SMOOTH if sc.transition > 0.0 else MeanMotion.STEP


def piece_table(sc: Scenario) -> dict[str, np.ndarray]:
    """The mean motion's pieces for the kernel: start times t0 and the piece polynomials `poly`
    (pieces, 3, 7) in t - t0: STEP (the segment table) and SMOOTH speed and course change; TRACK
    latitude and longitude offsets and heading."""
    model = mean_model(sc)
    if model == MeanMotion.STEP:
        seg = segment_table(sc)
        poly = np.zeros((len(seg["t0"]), 3, mean_motion.POLY_COEFFS))
        poly[:, 0, 0], poly[:, 0, 1] = seg["speed0"], seg["accel"]
        poly[:, 1, 0], poly[:, 1, 1] = seg["course0"], seg["rate"]
        return {"t0": seg["t0"], "poly": poly}
    if model == MeanMotion.SMOOTH:
        p = mean_motion.smooth_pieces(sc.segments, sc.speed, sc.transition, sc.duration)
        poly = np.zeros((len(p["t0"]), 3, mean_motion.POLY_COEFFS))
        poly[:, 0], poly[:, 1] = p["speed"], p["course"]
        return {"t0": p["t0"], "poly": poly}
    tr = sc.track
    t, lat, lon = (np.asarray(v) for v in (tr.t, tr.lat, tr.lon))
    s_lat, s_lon, s_heading = tracks.splines(
        t, lat, lon, np.asarray(tr.heading) if tr.heading else None
    )
    poly = np.stack([tracks.piece_coefficients(s) for s in (s_lat, s_lon, s_heading)], axis=1)
    return {"t0": t[:-1].copy(), "poly": poly}


def lever_arm_start(sc: Scenario, dispersion: dict, pieces: dict) -> dict:
    """The start of each ship's IMU point: the centre of rotation's start
    (initial.latitude/longitude, or the track's first point) moved by the lever arm C_b^n(0) l in
    the attitude at t = 0."""
    from ..physics.attitude import dcm_from_quat, quat_from_euler

    terms = oscillation_terms(sc)
    n = len(dispersion["lat0"])
    rpy = np.tile([sc.roll_mean, sc.pitch_mean, sc.yaw_mean], (n, 1))
    for k, (channel, amplitude, _, phase) in enumerate(terms):
        if channel < 3:
            rpy[:, channel] += amplitude * np.cos(phase + dispersion["phase"][:, k])
    rpy[:, 2] += (
        pieces["poly"][0, 2, 0] if mean_model(sc) == MeanMotion.TRACK else dispersion["course0"]
    )
    d = dcm_from_quat(quat_from_euler(rpy)) @ np.asarray(sc.lever_arm)
    lat, h = dispersion["lat0"], dispersion["h0"]
    earth = earth_model(lat, h)
    return {
        **dispersion,
        "lat0": lat + d[:, 0] / (earth["R_M"] + h),
        "lon0": dispersion["lon0"] + d[:, 1] / ((earth["R_N"] + h) * np.cos(lat)),
        "h0": h - d[:, 2],
    }


def build_motion(sc: Scenario, dispersion: dict, device: str):
    """The trajectory model of the given ships (launch-local order) on a device."""
    wp = warp()
    from fleetins.kernels.trajectory import (
        TERM_AMPLITUDE,
        TERM_BACK_DISTANCES,
        TERM_COLUMNS,
        TERM_OMEGA,
        TERM_PHASE,
        CHANNEL_INDEX,
        Motion,
    )

    assert tuple(CHANNEL_INDEX) == OSCILLATION_CHANNELS  # the order of draws.oscillation_terms

    real_terms = oscillation_terms(sc)
    terms = real_terms or [(0, 0.0, 0.0, 0.0)]  # Warp arrays cannot be empty; n_terms = 0 skips it
    seg = piece_table(sc)
    if any(sc.lever_arm):
        dispersion = lever_arm_start(sc, dispersion, seg)
    f64 = lambda values, dtype=wp.float64: wp.array(values, dtype=dtype, device=device)  # noqa: E731
    m = Motion()
    m.velocity_model = int(VelocityModel.from_label(sc.velocity_model))
    m.truth_rule = int(truth_rule(sc))
    m.roll_mean, m.pitch_mean, m.yaw_mean = sc.roll_mean, sc.pitch_mean, sc.yaw_mean
    m.n_terms = len(real_terms)
    m.n_angle_terms = sum(1 for t in real_terms if t[0] < 3)  # oscillation_terms lists them first
    one_hot = np.eye(6)[[t[0] for t in terms]] if real_terms else np.zeros((1, 6))
    m.term_vec = f64(np.ascontiguousarray(one_hot.reshape(-1, 2, 3)), wp.vec3d)
    hs = 0.5 * sc.dt
    par = np.zeros((len(terms), TERM_COLUMNS))
    par[:, TERM_AMPLITUDE] = [t[1] for t in terms]
    par[:, TERM_OMEGA] = [t[2] for t in terms]
    par[:, TERM_PHASE] = [t[3] for t in terms]
    for col, d in TERM_BACK_DISTANCES.items():
        par[:, col : col + 2] = [[math.cos(t[2] * d * hs), math.sin(t[2] * d * hs)] for t in terms]
    m.term_par = f64(par)
    m.n_segments = len(seg["t0"])
    m.seg_t0 = f64(seg["t0"])
    m.mean_model = int(mean_model(sc))
    m.seg_poly = f64(seg["poly"])
    m.poly_degree = {
        MeanMotion.STEP: 1,
        MeanMotion.SMOOTH: mean_motion.POLY_COEFFS - 1,
        MeanMotion.TRACK: 3,
    }[mean_model(sc)]
    m.track_lat0 = sc.track.lat[0] if sc.track is not None else 0.0
    m.track_lon0 = sc.track.lon[0] if sc.track is not None else 0.0
    m.track_h = sc.height
    m.lever_on = int(any(sc.lever_arm))
    m.lever_arm = wp.vec3d(*sc.lever_arm)
    m.ship_start = f64(
        np.ascontiguousarray(
            np.stack([dispersion[k] for k in ("lat0", "lon0", "h0", "course0")], -1)
        )
    )
    m.ship_phase = f64(dispersion["phase"])
    _set_sea(m, sc, dispersion, f64, device)
    return m


def motion_kind(sc: Scenario):
    """The MotionKind the per-ship truth kernels are compiled for (kernels/trajectory.py
    `truth_model`): the same choices build_motion writes into the Motion struct, fixed at compile
    time."""
    from fleetins.kernels.trajectory import MotionKind

    return MotionKind(
        mean=mean_model(sc),
        velocity=VelocityModel.from_label(sc.velocity_model),
        sea=sc.sea is not None,
        lever=any(sc.lever_arm),
        rule=truth_rule(sc),
    )


# The 5-point rule's error in a half-update integral of A cos(w t + phase), relative to A dt / 2:
# about LOBATTO5_ERROR (w dt)^5 (numerically, 80-bit arithmetic, the exact integral in
# cancellation-free form: 6.2e-6 at w dt = 0.006, 0.012 and 0.03, any phase); the rule is taken
# where that is below LOBATTO5_LIMIT, a fifth of the float64 half-ulp.
LOBATTO5_ERROR = 6.3e-6


LOBATTO5_LIMIT = 2.0e-17


def fastest_rate(sc: Scenario) -> float:
    """An upper bound on the angular frequencies in the truth's integrands of a STEP motion without
    a sea: the sum of the sinusoids' (their products reach it) plus the fastest turn rate
    (rad/s)."""
    turn = np.abs(segment_table(sc)["rate"]).max(initial=0.0)
    return sum(abs(t[2]) for t in oscillation_terms(sc)) + float(turn)


def truth_rule(sc: Scenario) -> TruthRule:
    """The truth's quadrature (kernels/trajectory.py `truth_update`): the 5-point rule over each
    update where its error bound LOBATTO5_ERROR (W dt)^5, W = fastest_rate, is below LOBATTO5_LIMIT
    and the mean motion is STEP without a sea or a lever arm (whose spline knots, transitions and
    angular accelerations the bound does not cover); else the 4-point rule per sub-interval. Seed
    case: W = 2.36 rad/s, dt = 2 ms: 1.5e-17."""
    if sc.sea is not None or any(sc.lever_arm) or mean_model(sc) != MeanMotion.STEP:
        return TruthRule.LOBATTO4_PAIR
    if LOBATTO5_ERROR * (fastest_rate(sc) * sc.dt) ** 5 < LOBATTO5_LIMIT:
        return TruthRule.LOBATTO5
    return TruthRule.LOBATTO4_PAIR
