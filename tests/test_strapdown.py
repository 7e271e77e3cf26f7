"""Strapdown solver (`fleetins.engine.mechanize`) against independent references.

Every reference here is written in this file from the textbook equations, in float64 numpy, and
shares no code with the kernels: exact attitude of classical coning, exact (closed-form)
trajectories whose IMU increments are integrated by Gauss-Legendre quadrature, a stationary ship,
the Schuler response to a small velocity error, and a plain numpy two-sample / high-order update.

Conventions (docs/CONVENTIONS.md): NED / FRD, C_b^n = Rz(heading) Ry(pitch) Rx(roll), Hamilton
quaternions body-to-NED stored (x, y, z, w), WGS-84, Somigliana gravity with the height term."""

import math

import numpy as np
import pytest

from reference import (
    dcm,
    earth_rate,
    gamma,
    qconj,
    qexp,
    qlog,
    qmul,
    qrot,
    quat_from_rpy,
    radii,
    transport_rate,
)

from fleetins.engine import mechanize
from fleetins.engine.errors import RunError

# ------------------------------------------------------------------------------------------
# reference algebra
GL8_X, GL8_W = np.polynomial.legendre.leggauss(8)


def gauss_legendre(fun, t0, t1):
    """8-point Gauss-Legendre integral of the vector function fun(t) (t of shape (..., 8)) over each
    [t0, t1]."""
    t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
    half = 0.5 * (t1 - t0)
    nodes = (0.5 * (t0 + t1))[..., None] + half[..., None] * GL8_X
    values = fun(nodes)  # (..., 8, 3)
    return half[..., None] * np.einsum("...kj,k->...j", values, GL8_W)


def drift_rate(t, y, W, skip=0.25):
    """Least-squares slope of y(t) after the first `skip` fraction of the run, fitted together with
    the first three harmonics of W so that the zero-mean oscillating errors (e.g. the Coriolis term
    of the mid-interval velocity extrapolation) do not leak into the drift estimate."""
    k = int(len(t) * skip)
    t = np.asarray(t[k:], dtype=float)
    cols = [np.ones_like(t), t]
    for m in (1, 2, 3):
        cols += [np.cos(m * W * t), np.sin(m * W * t)]
    coef = np.linalg.lstsq(np.stack(cols, axis=1), np.asarray(y[k:], dtype=float), rcond=None)[0]
    return coef[1]


# ------------------------------------------------------------------------------------------------
# 1. coning
def q_cone(t, W, a):
    """Exact attitude of classical coning: rotation by the half-cone angle a about the unit axis
    u(t) = (0, cos Wt, sin Wt), which precesses at W in the y-z plane:

        q(t) = (0, sin(a/2) cos Wt, sin(a/2) sin Wt, cos(a/2))        (x, y, z, w)

    Derivation: q* (x) dq/dt = (sin(a/2) cos(a/2) u' - sin^2(a/2) u x u', 0) with u.u' = 0 and u x
    u' = W e_x, so the body rate w = 2 vec(q* (x) dq/dt) = (-2 W sin^2(a/2), -W sin a sin Wt, W sin
    a cos Wt): the body x axis sweeps a cone of half angle a about the reference x axis (the cone
    axis)."""
    t = np.asarray(t, dtype=float)
    s = math.sin(0.5 * a)
    return np.stack(
        [
            np.zeros_like(t),
            s * np.cos(W * t),
            s * np.sin(W * t),
            np.full_like(t, math.cos(0.5 * a)),
        ],
        axis=-1,
    )


def w_cone(t, W, a):
    t = np.asarray(t, dtype=float)
    return np.stack(
        [
            np.full_like(t, -2.0 * W * math.sin(0.5 * a) ** 2),
            -W * math.sin(a) * np.sin(W * t),
            W * math.sin(a) * np.cos(W * t),
        ],
        axis=-1,
    )


def int_w_cone(t0, t1, W, a):
    """Closed-form integral of w_cone over [t0, t1]."""
    return np.stack(
        [
            -2.0 * W * math.sin(0.5 * a) ** 2 * (t1 - t0),
            math.sin(a) * (np.cos(W * t1) - np.cos(W * t0)),
            math.sin(a) * (np.sin(W * t1) - np.sin(W * t0)),
        ],
        axis=-1,
    )


def test_cone_closed_form_satisfies_the_attitude_kinematics():
    """dq/dt of the closed form (6th-order central differences) equals 0.5 q (x) (w, 0), and the
    closed-form increments equal the Gauss-Legendre integral of w."""
    W, a = 2 * np.pi * 17.0, math.radians(4.0)
    t = np.linspace(0.0, 0.3, 41)
    d = 1e-3 / W
    dq = (
        -q_cone(t - 3 * d, W, a)
        + 9 * q_cone(t - 2 * d, W, a)
        - 45 * q_cone(t - d, W, a)
        + 45 * q_cone(t + d, W, a)
        - 9 * q_cone(t + 2 * d, W, a)
        + q_cone(t + 3 * d, W, a)
    ) / (60 * d)
    rhs = 0.5 * qmul(
        q_cone(t, W, a), np.concatenate([w_cone(t, W, a), np.zeros((len(t), 1))], axis=1)
    )
    assert (
        np.max(np.abs(dq - rhs)) < 1e-10 * W
    )  # measured 1e-13 W (difference truncation + rounding)
    ref = gauss_legendre(lambda s: w_cone(s, W, a), t[:-1], t[1:])
    assert np.max(np.abs(int_w_cone(t[:-1], t[1:], W, a) - ref)) < 1e-14


CONE_LAT, CONE_LON, CONE_H = math.radians(36.0), math.radians(120.0), 0.0
CONE_RPY = np.radians([10.0, 20.0, 30.0])


def coning_run(device, algorithm, hz, a_deg, T=0.002, duration=2.0, decimate=5):
    """Stationary ship whose body cones relative to NED: q_nb(t) = Q0 (x) q_c(0)* (x) q_c(t), so
    that w_nb^b = w_cone exactly and q_nb(0) = Q0 (the initial roll/pitch/heading). The increments
    carry the full physics of a ship at rest: w_ib^b = w_cone + C_n^b(t) w_ie^n (closed form +
    8-point Gauss-Legendre per sub-interval) and f^b = C_n^b(t) (0, 0, -gamma) (Gauss-Legendre);
    vertical hold. Returns t, the attitude error projected on the cone axis (NED), W, and the
    closed-form drifts."""
    W, a = 2 * np.pi * hz, math.radians(a_deg)
    q0 = quat_from_rpy(*CONE_RPY)
    base = qmul(q0, qconj(q_cone(0.0, W, a)))
    axis_n = qrot(base, [1.0, 0.0, 0.0])
    wie = earth_rate(CONE_LAT)
    g = gamma(CONE_LAT, CONE_H)

    def q_true(t):
        return qmul(np.broadcast_to(base, np.shape(t) + (4,)), q_cone(t, W, a))

    def earth_in_body(t):
        return qrot(qconj(q_true(t)), np.broadcast_to(wie, np.shape(t) + (3,)))

    def f_body(t):
        return qrot(qconj(q_true(t)), np.broadcast_to([0.0, 0.0, -g], np.shape(t) + (3,)))

    n_sub = 2 * int(round(duration / T))
    edges = np.arange(n_sub + 1) * (0.5 * T)
    t0, t1 = edges[:-1], edges[1:]
    dtheta = int_w_cone(t0, t1, W, a) + gauss_legendre(earth_in_body, t0, t1)
    dv = gauss_legendre(f_body, t0, t1)
    out = mechanize(
        dtheta,
        dv,
        T,
        CONE_LAT,
        CONE_LON,
        CONE_H,
        [0.0, 0.0, 0.0],
        CONE_RPY,
        algorithm=algorithm,
        decimate=decimate,
        device=device,
        vertical="hold",
    )
    t = out["t"]
    phi = -qlog(qmul(out["quaternion"][0], qconj(q_true(t))))  # C_nav = (I - [phi x]) C_true
    drift2 = W * math.sin(a) ** 2 * (W * T) ** 4 / 960.0
    drift3 = W * math.sin(a) ** 2 * (W * T) ** 6 / 17920.0
    return t, phi @ axis_n, W, drift2, drift3


# Two-sample classical coning drift W sin^2(a) (W T)^4 / 960 (the nav attitude runs ahead of the
# truth about the cone axis, phi . axis > 0). Measured drift / closed form with T = 2 ms over 2 s:
# 10 Hz 1 deg 0.9992, 10 Hz 5 deg 0.9943, 25 Hz 1 deg 0.9968, 25 Hz 5 deg 0.9923 (the residual: the
# next order in W T, the per-update error being -x^5/30 + x^7/252 with x = W T / 2, and a
# finite-cone-angle term; the same ratios come out of a plain numpy two-sample loop on exact
# coning).
@pytest.mark.parametrize("hz,a_deg", [(10, 1.0), (10, 5.0), (25, 1.0), (25, 5.0)])
def test_two_sample_coning_drift_matches_closed_form(device, hz, a_deg):
    t, err, W, drift2, _ = coning_run(device, "two-sample", hz, a_deg)
    rate = drift_rate(t, err, W)
    assert rate / drift2 == pytest.approx(1.0, abs=0.02)


# High-order (Ignagni's coning with the previous sub-sample, 7/10 and 1/30) coning drift W sin^2(a)
# (W T)^6 / 17920: 25 Hz, 1 deg: measured / closed form 0.9868 (0.9871 before the navigation-frame
# terms went to Simpson's rule; the closed form is the leading term in W T for small a; a
# finite-cone-angle term growing as a^4, which the bilinear coning correction cannot remove, takes
# over for larger cones: 0.963 at 2 deg, 0.795 at 5 deg, and -0.47 at 10 Hz 5 deg, where it
# dominates). Tolerance 3%.
def test_high_order_coning_drift_matches_closed_form(device):
    t, err, W, _, drift3 = coning_run(device, "high-order", 25, 1.0)
    rate = drift_rate(t, err, W)
    assert rate / drift3 == pytest.approx(1.0, abs=0.03)


# At the largest cones the high-order drift is still >= 100x below two-sample: measured 2522x (10
# Hz, 5 deg, where the high-order drift is of the opposite sign), 236x (25 Hz, 5 deg).
@pytest.mark.parametrize("hz", [10, 25])
def test_high_order_coning_is_far_below_two_sample(device, hz):
    t2, e2, W, _, _ = coning_run(device, "two-sample", hz, 5.0)
    t3, e3, _, _, _ = coning_run(device, "high-order", hz, 5.0)
    r2, r3 = drift_rate(t2, e2, W), drift_rate(t3, e3, W)
    assert r2 > 0
    assert abs(r3) * 100 < r2


# -------------------------------------------------------------------------------------- 2. sculling
def sculling_run(device, algorithm, hz, a_deg, B, lat_deg=36.0, T=0.002, duration=2.0, decimate=5):
    """Classical sculling: angular oscillation theta(t) = A sin Wt about body x (w_nb^b = (A W cos
    Wt, 0, 0)) in phase with a linear acceleration B sin Wt along body y.

    Set-up isolating the sculling term: body x points down (roll 0, pitch -90 deg, heading 0: body y
    = east, body z = south), so the oscillation axis is vertical and gravity, lying on the rotation
    axis, cannot scull. The truth is closed form: C_b^n(t) = C_b^n(0) Rx(A sin Wt), V^n(t) = (0,
    (B/W)(1 - cos Wt), 0), latitude and height constant, longitude lon0 + (B/W)(t - sin(Wt)/W)/((R_N
    + h) cos L). Its increments are dtheta = (A (sin Wt1 - sin Wt0), 0, 0) + GL8 of C_n^b (w_ie +
    w_en), dv = GL8 of C_n^b (dV/dt + (2 w_ie + w_en) x V - g^n) = B sin Wt (0, cos theta, -sin
    theta) + gravity and Coriolis terms: the in-phase pair (w_x, f_y) of the sculling analysis. Its
    rectified algorithm error lies along body z; the truth has no rectified acceleration, so the
    whole drift along body z is algorithm error.

    Closed form (derived for this test, first order in A, averaged over the oscillation phase): per
    update the two-sample body-frame velocity error along z is A B (-3x + 8 sin(x/2) - sin x) / (6
    W) with x = W T, i.e. a drift rate -A B (W T)^4 / 960 (1 - (W T)^2 / 33.6 + ...); three-sample
    (7/10, 1/30 with the previous sample): A B (-15x + 45 sin(x/2) - 9 sin x + sin(3x/2)) / (30 W),
    i.e. -A B (W T)^6 / 17920 (1 - (W T)^2 / 20.6 + ...). (The sculling analogue of the coning
    result: same coefficients, same error series.) Returns t, the velocity error along body z (the
    nominal south axis), W, the closed-form drift rates and the error record."""
    W, A = 2 * np.pi * hz, math.radians(a_deg)
    lat, lon, h = math.radians(lat_deg), math.radians(5.0), 20.0
    rpy = np.array([0.0, -0.5 * np.pi, 0.0])
    q0 = quat_from_rpy(*rpy)
    z_axis = qrot(q0, [0.0, 0.0, 1.0])
    wie = earth_rate(lat)
    g_n = np.array([0.0, 0.0, gamma(lat, h)])

    def q_true(t):
        t = np.asarray(t, dtype=float)
        rot = qexp(np.stack([A * np.sin(W * t), 0 * t, 0 * t], axis=-1))
        return qmul(np.broadcast_to(q0, t.shape + (4,)), rot)

    def vel(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0 * t, (B / W) * (1.0 - np.cos(W * t)), 0 * t], axis=-1)

    def acc(t):
        t = np.asarray(t, dtype=float)
        return np.stack([0 * t, B * np.sin(W * t), 0 * t], axis=-1)

    def w_rest(t):  # w_ib^b - w_nb^b = C_n^b (w_ie + w_en)
        return qrot(qconj(q_true(t)), wie + transport_rate(lat, h, vel(t)))

    def f_body(t):
        v = vel(t)
        f_n = acc(t) + np.cross(2.0 * wie + transport_rate(lat, h, v), v) - g_n
        return qrot(qconj(q_true(t)), f_n)

    n_sub = 2 * int(round(duration / T))
    edges = np.arange(n_sub + 1) * (0.5 * T)
    t0, t1 = edges[:-1], edges[1:]
    d_roll = A * (np.sin(W * t1) - np.sin(W * t0))
    dtheta = np.stack([d_roll, 0 * d_roll, 0 * d_roll], axis=-1) + gauss_legendre(w_rest, t0, t1)
    dv = gauss_legendre(f_body, t0, t1)
    out = mechanize(
        dtheta,
        dv,
        T,
        lat,
        lon,
        h,
        [0.0, 0.0, 0.0],
        rpy,
        algorithm=algorithm,
        decimate=decimate,
        device=device,
        vertical="hold",
    )
    t = out["t"]
    rm, rn = radii(lat, h)
    lon_true = lon + (B / W) * (t - np.sin(W * t) / W) / (rn * math.cos(lat))
    err = {
        "v": out["vel_ned"][0] - vel(t),
        "pos_n": (out["lat"][0] - lat) * rm,
        "pos_e": (out["lon"][0] - lon_true) * rn * math.cos(lat),
        "att": -qlog(qmul(out["quaternion"][0], qconj(q_true(t)))),
    }
    drift2 = -A * B * (W * T) ** 4 / 960.0
    drift3 = -A * B * (W * T) ** 6 / 17920.0
    return t, err["v"] @ z_axis, W, drift2, drift3, err


# Two-sample: measured drift / closed form -A B (W T)^4 / 960 over 2 s: 1.0030 (10 Hz, 1 deg, 1
# m/s^2) and 1.0006 (25 Hz, 1 deg); the same numbers at the equator. (Terms of order A^2 relative
# grow with the amplitude: 1.09 at 5 deg, reproduced by a plain numpy two-sample loop on the same
# motion, so the closed form is checked at 1 deg.)
@pytest.mark.parametrize("hz", [10, 25])
def test_two_sample_sculling_drift_matches_closed_form(device, hz):
    t, err, W, drift2, _, rec = sculling_run(device, "two-sample", hz, 1.0, 1.0)
    assert drift_rate(t, err, W) / drift2 == pytest.approx(1.0, abs=0.02)
    # the sculling error stays in the velocity: no attitude error beyond rounding, and no drift
    # across the track
    assert np.max(np.abs(rec["att"])) < 1e-10  # measured 8e-13 rad
    assert abs(drift_rate(t, rec["v"][:, 1], W)) < 1e-3 * abs(drift2)  # measured 2.3e-4, 7e-5


# High-order at 25 Hz: -A B (W T)^6 / 17920 needs A small enough that the terms of higher order in A
# (which the bilinear sculling correction cannot remove; they grow with A at fixed W T) stay small.
# Measured ratio with B = 4 m/s^2: 0.9945, 0.9924, 0.9841, 0.951 at A = 0.05, 0.1, 0.2, 0.4 deg
# (tending to the closed form's 1 - (W T)^2 / 20.6 = 0.995 as A -> 0), the same at the equator and
# for B = 1 or 16 m/s^2 to 2e-4 (the former three-sample, with its O(T^2) navigation-frame terms,
# read 1.0046 at 36 N and 1.0074 at the equator for A = 0.2 deg, and moved with B). Asserted at A =
# 0.1 deg, tolerance 2%. At A = 1 deg these terms give 0.72 and the high-order drift is still 263x
# below two-sample (asserted > 50x; 1572x at 10 Hz, of the opposite sign).
@pytest.mark.parametrize("lat_deg", [36.0, 0.0])
def test_high_order_sculling_drift_matches_closed_form(device, lat_deg):
    t, err, W, _, drift3, _ = sculling_run(device, "high-order", 25, 0.1, 4.0, lat_deg=lat_deg)
    assert drift_rate(t, err, W) / drift3 == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("hz", [10, 25])
def test_high_order_sculling_is_far_below_two_sample(device, hz):
    t, e2, W, _, _, _ = sculling_run(device, "two-sample", hz, 1.0, 1.0)
    _, e3, _, _, _, _ = sculling_run(device, "high-order", hz, 1.0, 1.0)
    r2, r3 = drift_rate(t, e2, W), drift_rate(t, e3, W)
    assert r2 < 0
    assert abs(r3) * 50 < abs(r2)


# (algorithm, bound on the drift, bound on the largest velocity error)
TRANSLATION_BOUNDS = {"two-sample": (2e-12, 1e-9), "high-order": (1e-14, 1e-13)}


@pytest.mark.parametrize("algorithm", list(TRANSLATION_BOUNDS))
def test_pure_translation_has_no_rectified_velocity_error(device, algorithm):
    """A = 0: the same oscillating east acceleration without rotation leaves no drift. Two-sample:
    measured 1.4e-13 m/s^2 at 36 N, 5e-16 at the equator, largest velocity error 1.5e-10 m/s (the
    mid-interval Coriolis extrapolation error oscillates at W, +-8e-9 m/s^2, and is removed by the
    harmonic fit). High-order, whose mid-interval velocity comes from the first sub-sample: drift
    6.7e-16 m/s^2, largest error 3.1e-15 m/s."""
    t, err, W, _, _, rec = sculling_run(device, algorithm, 10, 0.0, 1.0)
    drift_bound, vel_bound = TRANSLATION_BOUNDS[algorithm]
    assert abs(drift_rate(t, err, W)) < drift_bound
    assert np.max(np.abs(rec["v"])) < vel_bound


# ------------------------------------------------------------------------------------ 3. stationary
STAT_LAT, STAT_LON, STAT_H = math.radians(36.0), math.radians(120.0), 0.0
STAT_RPY = np.radians([5.0, -3.0, 30.0])  # roll, pitch, heading


# largest position (m), velocity (m/s) and attitude (rad) error over 1450 s at rest
STATIONARY_FLOORS = {"two-sample": (1e-6, 1.5e-6, 5e-10), "high-order": (1e-9, 5e-12, 5e-15)}


@pytest.mark.parametrize("algorithm", list(STATIONARY_FLOORS))
def test_stationary_ship_stays_at_rounding_level(device, algorithm):
    """Ship at rest at 36 N, heading 30, roll 5, pitch -3 deg, 1450 s, vertical hold, exact
    increments dtheta = C_n^b w_ie^n h, dv = C_n^b (0, 0, -gamma) h (h = T/2, gamma by Somigliana at
    36 N, 0 m).

    For this motion both algorithms are exact up to O(zeta^2) velocity terms (two-sample: the
    omitted 1/6 zeta x (zeta x f T), 2.5e-14 m/s^2; the high-order update carries it), so what
    remains is rounding. Two-sample, measured (CPU), largest over 1450 s: attitude 4.9e-11 rad,
    velocity 1.5e-7 m/s, position 0.0 m. (1) Its rounding is deterministic: the state hardly
    changes, so each quaternion update rounds the same way, an apparent drift of 2e-14 rad/s (4e-17
    rad per update, 1e-8 deg/h); through the Schuler loop it gives the 1.5e-7 m/s. (2) Its position
    reads exactly 0 because a velocity below ~1.8e-7 m/s moves the latitude by less than half an ulp
    per 2 ms update (ulp(0.63 rad) = 1.1e-16 rad = 0.7 nm), and the seed's position has no
    compensated summation. High-order: attitude 1.1e-16 rad, velocity 3.4e-13 m/s, position 0.0 m.
    It adds the small change of the quaternion, the velocity and the position to the state with
    compensated summation, so the per-update rounding of q (the two-sample drift above) never
    accumulates; its position reads 0 because the exact sum moves by at most 3.4e-13 m/s x 1450 s =
    5e-10 m, below half an ulp of the latitude (0.35 nm) -- the next test shows the compensated
    position resolving a 1e-8 m/s error. Floors asserted with a margin of 10 or more."""
    T, duration = 0.002, 1450.0
    n = int(round(duration / T))
    q = quat_from_rpy(*STAT_RPY)
    w_b = qrot(qconj(q), earth_rate(STAT_LAT))
    f_b = qrot(qconj(q), [0.0, 0.0, -gamma(STAT_LAT, STAT_H)])
    dtheta = np.broadcast_to(w_b * (0.5 * T), (2 * n, 3))
    dv = np.broadcast_to(f_b * (0.5 * T), (2 * n, 3))
    out = mechanize(
        dtheta,
        dv,
        T,
        STAT_LAT,
        STAT_LON,
        STAT_H,
        [0.0, 0.0, 0.0],
        STAT_RPY,
        algorithm=algorithm,
        decimate=500,
        device=device,
        vertical="hold",
    )
    rm, rn = radii(STAT_LAT, STAT_H)
    pos = np.hypot(
        (out["lat"][0] - STAT_LAT) * rm, (out["lon"][0] - STAT_LON) * rn * math.cos(STAT_LAT)
    )
    vel = np.linalg.norm(out["vel_ned"][0], axis=1)
    att = np.linalg.norm(-qlog(qmul(out["quaternion"][0], qconj(q))), axis=1)
    assert out["t"][-1] == pytest.approx(duration)
    floor_pos, floor_vel, floor_att = STATIONARY_FLOORS[algorithm]
    assert np.max(pos) < floor_pos
    assert np.max(vel) < floor_vel
    assert np.max(att) < floor_att
    assert np.all(out["h"][0] == STAT_H) and np.all(out["vel_ned"][0][:, 2] == 0.0)
    # the Euler-angle output is the attitude: roll, pitch, heading within the attitude floor (or an
    # ulp)
    assert np.max(np.abs(out["rpy"][0] - STAT_RPY)) < max(floor_att, 4e-16)


def test_stored_position_resolves_a_small_velocity_error(device):
    """The same ship at rest with an initial north velocity error dv0 = 1e-8 m/s, 100 s: the
    navigation position must follow the Schuler response written here from the textbook error
    equations, not stay put.

    Closed form: with the vertical held, the north channel obeys dv_N' = -g phi_E, phi_E' =
    -dv_N/(R_M + h) (phi-angle form, NED), so dv_N = dv0 cos(w_s t) and the position error is dp_N =
    dv0 sin(w_s t) / w_s, w_s = sqrt(g / (R_M + h)) (Titterton & Weston 2004, sec. 12.3). The
    Earth-rate couplings (Foucault rotation W sin L t = 4e-3 rad over 100 s) change dp_N by ~1e-5
    relative. dv0 moves the latitude by 3e-18 rad per 2 ms update, 1/40 of an ulp of 0.63 rad.
    High-order (compensated position): every 10 s, dp_N equals the closed form to within one ulp of
    the stored latitude (7.1e-10 m, i.e. 0.07% of the 1e-6 m at 100 s; measured largest difference
    0.5 ulp). The seed's two-sample position, summed without compensation, does not move at all
    (asserted)."""
    T, duration = 0.002, 100.0
    n = int(round(duration / T))
    q = quat_from_rpy(*STAT_RPY)
    w_b = qrot(qconj(q), earth_rate(STAT_LAT))
    f_b = qrot(qconj(q), [0.0, 0.0, -gamma(STAT_LAT, STAT_H)])
    dtheta = np.broadcast_to(w_b * (0.5 * T), (2 * n, 3))
    dv = np.broadcast_to(f_b * (0.5 * T), (2 * n, 3))
    dv0 = 1e-8
    rm, _ = radii(STAT_LAT, STAT_H)
    w_s = math.sqrt(gamma(STAT_LAT, STAT_H) / rm)
    out = {
        a: mechanize(
            dtheta,
            dv,
            T,
            STAT_LAT,
            STAT_LON,
            STAT_H,
            [dv0, 0.0, 0.0],
            STAT_RPY,
            algorithm=a,
            decimate=5000,
            device=device,
            vertical="hold",
        )
        for a in ("high-order", "two-sample")
    }
    t = out["high-order"]["t"]
    dp_n = (out["high-order"]["lat"][0] - STAT_LAT) * rm
    expected = dv0 * np.sin(w_s * t) / w_s
    assert t[-1] == pytest.approx(duration) and expected[-1] > 9.9e-7
    ulp = np.spacing(STAT_LAT) * rm  # the stored latitude's resolution, 7.1e-10 m
    assert np.max(np.abs(dp_n - expected)) < ulp, (dp_n - expected) / ulp
    assert np.all(out["two-sample"]["lat"][0] == STAT_LAT)


def test_three_sample_is_an_alias_of_high_order():
    """The former name runs the same kernel path: bit-identical output."""
    lat, lon, h, vel, rpy, dtheta, dv = random_fleet(7, 2, 20, REF_T)
    a, b = (
        mechanize(dtheta, dv, REF_T, lat, lon, h, vel, rpy, algorithm=name, decimate=4)
        for name in ("high-order", "three-sample")
    )
    for key in a:
        assert np.array_equal(a[key], b[key]), key


# ---------------------------------------------------------------- 4. numpy float64 reference update
def reference_update(state, inc, T):
    """One two-sample strapdown update written from Savage (1998, "Strapdown inertial navigation
    integration algorithm design", parts 1-2) and Titterton & Weston (2004, ch. 11), in the
    conventions stated by the solver's docstring: two sub-samples per update; coning + rotation +
    sculling compensation in the body frame; the navigation-frame rotation zeta = (w_ie + w_en) T at
    mid-interval applied as a separate quaternion, q_k = q(-zeta) (x) q_{k-1} (x) q(phi), and as
    -1/2 zeta x dv in the velocity; gravity and Coriolis at mid-interval from the state extrapolated
    by half the last velocity change; trapezoidal position with the mid-interval radii.

    state: dict q (x,y,z,w), v (NED), lat, lon, h, dv_prev, prev = (dtheta0, dv0) or None.
    inc: (dtheta1, dtheta2, dv1, dv2). Returns the new state."""
    d1, d2, v1, v2 = (np.asarray(x, dtype=float) for x in inc)
    q, v, lat, lon, h = state["q"], state["v"], state["lat"], state["lon"], state["h"]
    dth, dvel = d1 + d2, v1 + v2
    phi = dth + (2.0 / 3.0) * np.cross(d1, d2)
    dv_b = dvel + 0.5 * np.cross(dth, dvel) + (2.0 / 3.0) * (np.cross(d1, v2) + np.cross(v1, d2))
    v_mid = v + 0.5 * state["dv_prev"]
    rm0, _ = radii(lat, h)
    lat_m = lat + 0.5 * T * v_mid[0] / rm0
    h_m = h - 0.5 * T * v_mid[2]
    rm, rn = radii(lat_m, h_m)
    w_ie = earth_rate(lat_m)
    w_en = np.array([v_mid[1] / rn, -v_mid[0] / rm, -v_mid[1] * math.tan(lat_m) / rn])
    zeta = (w_ie + w_en) * T
    dv_n = qrot(q, dv_b)
    dv_sf = dv_n - 0.5 * np.cross(zeta, dv_n)
    g_n = np.array([0.0, 0.0, gamma(lat_m, h_m)])
    v_new = v + dv_sf + (g_n - np.cross(2.0 * w_ie + w_en, v_mid)) * T
    q_new = qmul(qmul(qexp(-zeta), q), qexp(phi))
    q_new = q_new / np.linalg.norm(q_new)
    v_avg = 0.5 * (v + v_new)
    return {
        "q": q_new,
        "v": v_new,
        "lat": lat + T * v_avg[0] / rm,
        "lon": lon + T * v_avg[1] / (rn * math.cos(lat_m)),
        "h": h - T * v_avg[2],
        "dv_prev": v_new - v,
        "prev": (d2, v2),
    }


def nav_terms(lat, h, v):
    """w_in = w_ie + w_en, gravity minus Coriolis g - (2 w_ie + w_en) x v, and d(lat, lon, h)/dt at
    one point."""
    rm, rn = radii(lat, h)
    w_ie = earth_rate(lat)
    w_en = np.array([v[1] / rn, -v[0] / rm, -v[1] * math.tan(lat) / rn])
    accel = np.array([0.0, 0.0, gamma(lat, h)]) - np.cross(2.0 * w_ie + w_en, v)
    return w_ie + w_en, accel, np.array([v[0] / rm, v[1] / (rn * math.cos(lat)), -v[2]])


def reference_update_high_order(state, inc, T):
    """One high-order update from its equations (kernels/strapdown.py docstring), written
    independently:

    body frame (a, b: rate and its slope, F, G: specific force and its slope from the sub-samples):
      phi  = dth + 7/10 d1 x d2 + 1/30 d0 x (d1 - d2) (Ignagni; 2/3 d1 x d2 without d0)
      dv_b = dv + 1/2 dth x dv + sculling(7/10, 1/30) + 1/6 dth x (dth x dv)
             + 1/6 dth x (dth x (v2 - v1)) - 1/6 (d2 - d1) x (dth x dv) - 1/24 |dth|^2 dth x dv (the
             last three: the T^4 terms of the exact series, T^4/24 [a x (a x G) - b x (a x F) -
             |a|^2 a x F])
      dv_b1 (first half) = v1 + 1/2 d1 x v1 + 1/12 (d1 x v2 + v1 x d2) + 1/6 d1 x (d1 x v1)
             + 1/24 [d1 x (d1 x (v2 - v1)) - |d1|^2 d1 x v1 - (d2 - d1) x (d1 x v1)]
             + 1/24 [(d2 - 2 d1 + d0) x v1 - d1 x (v2 - 2 v1 + v0)]                (with the
             previous sample)
    navigation frame: mid-interval velocity v + C dv_b1 - T/4 w_in0 x C dv_b1 + trapezoid of
    gravity-Coriolis over the half interval (one pass from the start value); the rotating-frame
    coupling of the whole increment by parts, -T/6 (w_in0 + 4 w_inm) x C dv_b + 2T/3 w_inm x C dv_b1
    + 1/6 zeta_m x (zeta_m x C dv_b); gravity and Coriolis, zeta and the position by Simpson's rule
    with a predicted end point; zeta = Simpson(w_in) + T^2/12 w_in0 x w_in1; q_k = exp(-zeta) q
    exp(phi)."""
    d1, d2, v1, v2 = (np.asarray(x, dtype=float) for x in inc)
    q, v, lat, lon, h = state["q"], state["v"], state["lat"], state["lon"], state["h"]
    dth, dvel = d1 + d2, v1 + v2
    x = np.cross
    if state["prev"] is not None:
        d0, v0 = state["prev"]
        coning = 0.7 * x(d1, d2) + x(d0, d1 - d2) / 30.0
        scull = (
            0.7 * (x(d1, v2) + x(v1, d2)) + (x(d0, v1) + x(v0, d1) - x(d0, v2) - x(v0, d2)) / 30.0
        )
    else:
        coning = (2.0 / 3.0) * x(d1, d2)
        scull = (2.0 / 3.0) * (x(d1, v2) + x(v1, d2))
    phi = dth + coning
    tv = x(dth, dvel)
    dv_b = (
        dvel
        + 0.5 * tv
        + scull
        + x(dth, tv) / 6.0
        + x(dth, x(dth, v2 - v1)) / 6.0
        - x(d2 - d1, tv) / 6.0
        - np.dot(dth, dth) * tv / 24.0
    )
    t1 = x(d1, v1)
    dv_b1 = (
        v1
        + 0.5 * t1
        + (x(d1, v2) + x(v1, d2)) / 12.0
        + x(d1, t1) / 6.0
        + (x(d1, x(d1, v2 - v1)) - np.dot(d1, d1) * t1 - x(d2 - d1, t1)) / 24.0
    )
    if state["prev"] is not None:
        dv_b1 = dv_b1 + (x(d2 - 2.0 * d1 + d0, v1) - x(d1, v2 - 2.0 * v1 + v0)) / 24.0
    C = dcm(q)
    dvt, dvh = C @ dv_b, C @ dv_b1
    w0, a0, r0 = nav_terms(lat, h, v)
    # mid-interval
    sf1 = dvh - 0.25 * T * x(w0, dvh)
    vm_pred = v + sf1 + 0.5 * T * a0
    rm0, rn0 = radii(lat, h)
    rate_pred = np.array([vm_pred[0] / rm0, 0.0, -vm_pred[2]])
    lat_m = lat + 0.25 * T * (r0[0] + rate_pred[0])
    h_m = h + 0.25 * T * (r0[2] + rate_pred[2])
    _, am_pred, _ = nav_terms(lat_m, h_m, vm_pred)
    vm = v + sf1 + 0.25 * T * (a0 + am_pred)
    wm, am, rmid = nav_terms(lat_m, h_m, vm)
    # whole interval
    zm = T * wm
    sf = (
        dvt
        - (T / 6.0) * x(w0 + 4.0 * wm, dvt)
        + (2.0 * T / 3.0) * x(wm, dvh)
        + x(zm, x(zm, dvt)) / 6.0
    )
    v_pred = v + sf + T * am
    _, _, r_pred = nav_terms(lat_m, h_m, v_pred)
    incr_pred = (T / 6.0) * (r0 + 4.0 * rmid + r_pred)
    lat_1, h_1 = lat + incr_pred[0], h + incr_pred[2]
    _, a1_pred, _ = nav_terms(lat_1, h_1, v_pred)
    v_new = v + sf + (T / 6.0) * (a0 + 4.0 * am + a1_pred)
    w1, _, r1 = nav_terms(lat_1, h_1, v_new)
    zeta = (T / 6.0) * (w0 + 4.0 * wm + w1) + (T * T / 12.0) * x(w0, w1)
    q_new = qmul(qmul(qexp(-zeta), q), qexp(phi))
    q_new = q_new / np.linalg.norm(q_new)
    incr = (T / 6.0) * (r0 + 4.0 * rmid + r1)
    return {
        "q": q_new,
        "v": v_new,
        "lat": lat + incr[0],
        "lon": lon + incr[1],
        "h": h + incr[2],
        "dv_prev": v_new - v,
        "prev": (d2, v2),
    }


def reference_run(dtheta, dv, T, lat, lon, h, vel, rpy, algorithm, vertical="free"):
    """The reference update over all updates of one ship: the list of states after each update."""
    update = reference_update_high_order if algorithm == "high-order" else reference_update
    st = {
        "q": quat_from_rpy(*rpy),
        "v": np.asarray(vel, dtype=float),
        "lat": float(lat),
        "lon": float(lon),
        "h": float(h),
        "dv_prev": np.zeros(3),
        "prev": None,
    }
    states = []
    for k in range(len(dtheta) // 2):
        st = update(st, (dtheta[2 * k], dtheta[2 * k + 1], dv[2 * k], dv[2 * k + 1]), T)
        if vertical == "hold":
            st["h"] = float(h)
            st["v"] = np.array([st["v"][0], st["v"][1], 0.0])
        states.append(dict(st))
    return states


def random_fleet(seed, ships, updates, T):
    """Random but physical initial states and increments: latitudes to +-70 deg, heights -50..3000
    m, speeds of tens of m/s with a vertical part, any attitude with |roll|, |pitch| <= 40 deg; body
    rates of a few tenths of rad/s that change between sub-samples (coning), specific forces of
    gravity plus a few m/s^2."""
    rng = np.random.default_rng(seed)
    lat = np.radians(rng.uniform(-70, 70, ships))
    lon = np.radians(rng.uniform(-180, 180, ships))
    h = rng.uniform(-50, 3000, ships)
    vel = np.concatenate([rng.normal(0, 15, (ships, 2)), rng.normal(0, 2, (ships, 1))], axis=1)
    rpy = np.stack(
        [
            np.radians(rng.uniform(-40, 40, ships)),
            np.radians(rng.uniform(-40, 40, ships)),
            np.radians(rng.uniform(-180, 180, ships)),
        ],
        axis=1,
    )
    hs = 0.5 * T
    w = rng.normal(0, 0.2, (ships, 1, 3)) + rng.normal(0, 0.3, (ships, 2 * updates, 3))
    f = rng.normal(0, 3, (ships, 2 * updates, 3))
    for i in range(ships):
        f[i] += qrot(qconj(quat_from_rpy(*rpy[i])), [0.0, 0.0, -9.8])
    return lat, lon, h, vel, rpy, w * hs, f * hs


CASES = [("two-sample", 1), ("two-sample", 2), ("high-order", 1), ("high-order", 3)]
REF_T = 0.01
ULP_LAT = np.spacing(
    math.pi / 2
)  # 2.2e-16 rad: an ulp of any latitude / an ulp of |lon| < pi is <= 4.4e-16


def compare_to_reference(device, algorithm, updates, vertical="free"):
    """Largest scaled differences (mechanize - numpy reference) over ships and updates; each must be
    <= 1."""
    lat, lon, h, vel, rpy, dtheta, dv = random_fleet(20260101 + updates, 6, updates, REF_T)
    out = mechanize(
        dtheta,
        dv,
        REF_T,
        lat,
        lon,
        h,
        vel,
        rpy,
        algorithm=algorithm,
        decimate=1,
        device=device,
        vertical=vertical,
    )
    assert out["lat"].shape == (6, updates + 1)
    worst = {"lat": 0.0, "lon": 0.0, "h": 0.0, "v": 0.0, "q": 0.0, "rpy": 0.0}
    for i in range(6):
        states = reference_run(
            dtheta[i], dv[i], REF_T, lat[i], lon[i], h[i], vel[i], rpy[i], algorithm, vertical
        )
        for k, ref in enumerate(states):
            e = k + 1
            worst["lat"] = max(worst["lat"], abs(out["lat"][i, e] - ref["lat"]) / (2 * ULP_LAT))
            worst["lon"] = max(worst["lon"], abs(out["lon"][i, e] - ref["lon"]) / (4 * ULP_LAT))
            dh = abs(ref["h"] - h[i])
            worst["h"] = max(
                worst["h"], abs(out["h"][i, e] - ref["h"]) / (1e-12 * dh + 2 * np.spacing(4096.0))
            )
            dvel = np.linalg.norm(ref["v"] - vel[i])
            worst["v"] = max(
                worst["v"], np.linalg.norm(out["vel_ned"][i, e] - ref["v"]) / (1e-12 * dvel)
            )
            rot = np.linalg.norm(np.sum(dtheta[i, : 2 * e], axis=0))
            dq = np.linalg.norm(qlog(qmul(out["quaternion"][i, e], qconj(ref["q"]))))
            worst["q"] = max(worst["q"], dq / (1e-12 * rot + 1e-16))
            # the Euler output of the same attitude (ZYX of C_b^n)
            c = dcm(ref["q"])
            ref_rpy = np.array(
                [math.atan2(c[2, 1], c[2, 2]), math.asin(-c[2, 0]), math.atan2(c[1, 0], c[0, 0])]
            )
            worst["rpy"] = max(
                worst["rpy"], np.max(np.abs(out["rpy"][i, e] - ref_rpy)) / (1e-12 * rot + 1e-15)
            )
    return worst


# Exact coefficients, tolerance 1e-12 relative to the update's own change (velocity change, rotation
# angle, height change), plus a couple of ulps where an absolute value is the limit (lat/lon within
# 2-4 ulp, ~1-3 nm: the per-update change of 3e-8 rad cannot carry 1e-12 relative in an absolute
# latitude). Vertical channel free, and held (h, v_D reset after every update). High-order over 3
# updates: the first without, the others with the previous sub-sample.
@pytest.mark.parametrize("vertical", ["free", "hold"])
@pytest.mark.parametrize("algorithm,updates", CASES)
def test_update_matches_numpy_reference(device, algorithm, updates, vertical):
    worst = compare_to_reference(device, algorithm, updates, vertical=vertical)
    assert max(worst.values()) <= 1.0, worst


# ------------------------------------------------------------------------------------ 5. bad inputs
def _good():
    z = np.zeros((1, 4, 3))
    return dict(
        dtheta=z,
        dv=z,
        dt=0.01,
        lat=0.5,
        lon=0.1,
        h=0.0,
        vel_ned=[0.0, 0.0, 0.0],
        rpy=[0.0, 0.0, 0.0],
    )


@pytest.mark.parametrize(
    "change",
    [
        {"dtheta": np.zeros((1, 3, 3)), "dv": np.zeros((1, 3, 3))},  # odd number of sub-samples
        {"dtheta": np.zeros((1, 4, 2)), "dv": np.zeros((1, 4, 2))},  # not 3 axes
        {"dv": np.zeros((1, 6, 3))},  # dtheta and dv disagree
        {"dtheta": np.zeros(12), "dv": np.zeros(12)},  # flat
        {"dtheta": np.zeros((1, 1, 4, 3)), "dv": np.zeros((1, 1, 4, 3))},  # too many axes
        {"lat": [0.5, 0.6]},  # two latitudes for one ship
        {"h": np.zeros((1, 1))},
        {"vel_ned": [0.0, 0.0]},
        {"rpy": np.zeros((2, 3))},
        {"lat": float("nan")},
        {"vel_ned": [0.0, float("inf"), 0.0]},
        {"dt": 0.0},
        {"dt": -0.01},
        {"dt": float("nan")},
    ],
    ids=lambda c: ",".join(c),
)
def test_bad_arrays_and_step_raise_run_error(change):
    args = dict(_good(), **change)
    with pytest.raises(RunError):
        mechanize(
            args.pop("dtheta"),
            args.pop("dv"),
            args.pop("dt"),
            args.pop("lat"),
            args.pop("lon"),
            args.pop("h"),
            args.pop("vel_ned"),
            args.pop("rpy"),
        )


@pytest.mark.parametrize(
    "option",
    [
        {"algorithm": "four-sample"},
        {"algorithm": "Two-Sample"},
        {"algorithm": ""},
        {"vertical": "truth"},
        {"vertical": "up"},
        {"decimate": 0},
    ],
)
def test_bad_options_raise_run_error(option):
    g = _good()
    with pytest.raises(RunError):
        mechanize(
            g["dtheta"],
            g["dv"],
            g["dt"],
            g["lat"],
            g["lon"],
            g["h"],
            g["vel_ned"],
            g["rpy"],
            **option,
        )


def test_good_inputs_are_accepted_and_shaped():
    """The baseline of the bad-input cases runs: 2 updates -> epochs t = 0, T, 2T, the documented
    shapes."""
    g = _good()
    out = mechanize(
        g["dtheta"], g["dv"], g["dt"], g["lat"], g["lon"], g["h"], g["vel_ned"], g["rpy"]
    )
    assert out["t"] == pytest.approx([0.0, 0.01, 0.02])
    assert (
        out["lat"].shape == (1, 3)
        and out["vel_ned"].shape == (1, 3, 3)
        and out["quaternion"].shape == (1, 3, 4)
    )
