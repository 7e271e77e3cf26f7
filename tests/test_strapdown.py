"""Strapdown solver (`fleetins.engine.mechanize`) against independent references.

Every reference here is written in this file from the textbook equations, in float64 numpy, and shares no code
with the kernels: exact attitude of classical coning, exact (closed-form) trajectories whose IMU increments are
integrated by Gauss-Legendre quadrature, a stationary ship, and a plain numpy two-/three-sample update.

Conventions (docs/CONVENTIONS.md): NED / FRD, C_b^n = Rz(heading) Ry(pitch) Rx(roll), Hamilton quaternions
body-to-NED stored (x, y, z, w), WGS-84, Somigliana gravity with the height term.
"""

import math

import numpy as np
import pytest

from fleetins.engine import mechanize
from fleetins.engine.runner import RunError

# ------------------------------------------------------------------------------------------ reference algebra
A_WGS = 6378137.0
F_WGS = 1.0 / 298.257223563
E2 = F_WGS * (2.0 - F_WGS)
OMEGA_E = 7.292115e-5
GM_RATIO = 0.00344978650684   # m = w^2 a^2 b / GM


def qmul(a, b):
    """Hamilton product of (x, y, z, w) quaternions, broadcasting over leading axes."""
    a, b = np.asarray(a), np.asarray(b)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([v, w], axis=-1)


def qconj(q):
    q = np.asarray(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def qexp(phi):
    """Unit quaternion of rotation vector phi (rotation by |phi| about phi)."""
    phi = np.asarray(phi, dtype=float)
    n = np.linalg.norm(phi, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(n > 0, np.sin(0.5 * n) / np.where(n > 0, n, 1.0), 0.5)
    return np.concatenate([s * phi, np.cos(0.5 * n)], axis=-1)


def qlog(q):
    """Rotation vector of a unit quaternion (shorter rotation)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:] < 0, -q, q)
    v = q[..., :3]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    k = np.where(n > 1e-300, 2.0 * np.arctan2(n, q[..., 3:]) / np.where(n > 1e-300, n, 1.0), 2.0)
    return k * v


def qrot(q, v):
    """q (x) v (x) q*: the body vector v in navigation axes."""
    v = np.asarray(v, dtype=float)
    qv = np.concatenate([v, np.zeros(v.shape[:-1] + (1,))], axis=-1)
    return qmul(qmul(q, qv), qconj(q))[..., :3]


def dcm(q):
    """C_b^n of a body-to-nav quaternion, built column by column from rotated unit vectors."""
    q = np.asarray(q, dtype=float)
    cols = [qrot(q, np.broadcast_to(e, q.shape[:-1] + (3,))) for e in np.eye(3)]
    return np.stack(cols, axis=-1)


def quat_from_rpy(roll, pitch, heading):
    """C_b^n = Rz(heading) Ry(pitch) Rx(roll) as the product of the three elementary quaternions."""
    ex, ey, ez = np.eye(3)
    return qmul(qmul(qexp(heading * ez), qexp(pitch * ey)), qexp(roll * ex))


def radii(lat, h):
    """(R_M + h, R_N + h)."""
    w = 1.0 - E2 * np.sin(lat) ** 2
    rn = A_WGS / np.sqrt(w)
    return A_WGS * (1.0 - E2) / w ** 1.5 + h, rn + h


def gamma(lat, h):
    """Somigliana normal gravity with the second-order height term (docs/CONVENTIONS.md)."""
    s2 = np.sin(lat) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 * h / A_WGS * (1.0 + F_WGS + GM_RATIO - 2.0 * F_WGS * s2) + 3.0 * h * h / A_WGS ** 2)


def earth_rate(lat):
    lat = np.asarray(lat, dtype=float)
    return OMEGA_E * np.stack([np.cos(lat), np.zeros_like(lat), -np.sin(lat)], axis=-1)


def transport_rate(lat, h, v):
    rm, rn = radii(lat, h)
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1] / rn, -v[..., 0] / rm, -v[..., 1] * np.tan(lat) / rn], axis=-1)


GL8_X, GL8_W = np.polynomial.legendre.leggauss(8)


def gauss_legendre(fun, t0, t1):
    """8-point Gauss-Legendre integral of the vector function fun(t) (t of shape (..., 8)) over each [t0, t1]."""
    t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
    half = 0.5 * (t1 - t0)
    nodes = (0.5 * (t0 + t1))[..., None] + half[..., None] * GL8_X
    values = fun(nodes)                                     # (..., 8, 3)
    return half[..., None] * np.einsum("...kj,k->...j", values, GL8_W)


def drift_rate(t, y, W, skip=0.25):
    """Least-squares slope of y(t) after the first `skip` fraction of the run, fitted together with the first
    three harmonics of W so that the zero-mean oscillating errors (e.g. the Coriolis term of the mid-interval
    velocity extrapolation) do not leak into the drift estimate."""
    k = int(len(t) * skip)
    t = np.asarray(t[k:], dtype=float)
    cols = [np.ones_like(t), t]
    for m in (1, 2, 3):
        cols += [np.cos(m * W * t), np.sin(m * W * t)]
    coef = np.linalg.lstsq(np.stack(cols, axis=1), np.asarray(y[k:], dtype=float), rcond=None)[0]
    return coef[1]


# ------------------------------------------------------------------------------------------------ 1. coning
def q_cone(t, W, a):
    """Exact attitude of classical coning: rotation by the half-cone angle a about the axis (0, cos Wt, sin Wt)
    that precesses at W in the y-z plane,  q(t) = (0, sin(a/2) cos Wt, sin(a/2) sin Wt, cos(a/2))  (x, y, z, w).

    With q* (x) dq/dt = (sin(a/2) cos(a/2) u' - sin^2(a/2) u x u', 0) and u x u' = W e_x, the body rate
    w = 2 q* (x) dq/dt is  (-2 W sin^2(a/2), -W sin a sin Wt, W sin a cos Wt): the x axis traces a cone of half
    angle a about the reference x axis (the cone axis)."""
    t = np.asarray(t, dtype=float)
    s = math.sin(0.5 * a)
    return np.stack([np.zeros_like(t), s * np.cos(W * t), s * np.sin(W * t), np.full_like(t, math.cos(0.5 * a))],
                    axis=-1)


def w_cone(t, W, a):
    t = np.asarray(t, dtype=float)
    return np.stack([np.full_like(t, -2.0 * W * math.sin(0.5 * a) ** 2), -W * math.sin(a) * np.sin(W * t),
                     W * math.sin(a) * np.cos(W * t)], axis=-1)


def int_w_cone(t0, t1, W, a):
    """Closed-form integral of w_cone over [t0, t1]."""
    return np.stack([-2.0 * W * math.sin(0.5 * a) ** 2 * (t1 - t0),
                     math.sin(a) * (np.cos(W * t1) - np.cos(W * t0)),
                     math.sin(a) * (np.sin(W * t1) - np.sin(W * t0))], axis=-1)


def test_cone_attitude_closed_form_satisfies_kinematics():
    """dq/dt of the closed form equals 0.5 q (x) (w, 0) (6th-order central differences)."""
    W, a = 2 * np.pi * 17.0, math.radians(4.0)
    t = np.linspace(0.0, 0.3, 41)
    d = 1e-4 / W
    dq = (-q_cone(t - 3 * d, W, a) + 9 * q_cone(t - 2 * d, W, a) - 45 * q_cone(t - d, W, a)
          + 45 * q_cone(t + d, W, a) - 9 * q_cone(t + 2 * d, W, a) + q_cone(t + 3 * d, W, a)) / (60 * d)
    w = w_cone(t, W, a)
    rhs = 0.5 * qmul(q_cone(t, W, a), np.concatenate([w, np.zeros((len(t), 1))], axis=1))
    assert np.max(np.abs(dq - rhs)) < 1e-9 * W
    # and the increments' closed form is the integral of the rate
    ref = gauss_legendre(lambda s: w_cone(s, W, a), t[:-1], t[1:])
    assert np.max(np.abs(int_w_cone(t[:-1], t[1:], W, a) - ref)) < 1e-14


CONE_LAT, CONE_LON, CONE_H = math.radians(36.0), math.radians(120.0), 0.0
CONE_RPY = np.radians([10.0, 20.0, 30.0])


def coning_run(device, algorithm, hz, a_deg, T=0.002, duration=2.0, decimate=5):
    """Stationary ship whose body cones about a fixed axis relative to NED: q_nb(t) = Q0 (x) q_c(0)* (x) q_c(t)
    (so w_nb^b = w_cone exactly). The increments carry the full physics: w_ib^b = w_cone + C_n^b(t) w_ie^n
    (v = 0, no transport rate) and f^b = C_n^b(t) (0, 0, -gamma). Returns t, the attitude error along the
    cone axis (NED), and the closed-form drift rates (two-, three-sample)."""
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
    out = mechanize(dtheta, dv, T, CONE_LAT, CONE_LON, CONE_H, [0.0, 0.0, 0.0], CONE_RPY, algorithm=algorithm,
                    decimate=decimate, device=device, vertical="hold")
    t = out["t"]
    phi = -qlog(qmul(out["quaternion"][0], qconj(q_true(t))))     # C_nav = (I - [phi x]) C_true
    drift2 = W * math.sin(a) ** 2 * (W * T) ** 4 / 960.0
    drift3 = W * math.sin(a) ** 2 * (W * T) ** 6 / 17920.0
    return t, phi @ axis_n, W, drift2, drift3


# ---------------------------------------------------------------------------------------------- 2. sculling
def sculling_run(device, algorithm, hz, a_deg, B, lat_deg=36.0, T=0.002, duration=2.0, decimate=5):
    """Classical sculling: angular oscillation theta(t) = A sin Wt about body x (w_nb^b = (A W cos Wt, 0, 0)) in
    phase with a linear acceleration B sin Wt along body y.

    Set-up isolating the sculling term: body x points down (roll 0, pitch -90 deg, heading 0: body y = east,
    body z = south), so the oscillation axis is vertical, gravity stays on the rotation axis and does not scull.
    The truth is closed form: C_b^n(t) = C_b^n(0) Rx(A sin Wt), V^n(t) = (0, (B/W)(1 - cos Wt), 0) (acceleration
    B sin Wt east), latitude and height constant, longitude (B/W)(t - sin(Wt)/W)/((R_N + h) cos L). The body sees
    f^b = C_n^b (dV/dt + (2 w_ie + w_en) x V - g^n) = B sin Wt (0, cos theta, -sin theta) + gravity/Coriolis
    terms: the classical in-phase pair (w_x, f_y) of the sculling analysis, whose rectified algorithm error lies
    along body z (south); here the truth has no rectified acceleration, so the whole drift is algorithm error.
    Returns t, the velocity error along body z (the nominal south axis), and the closed-form drift rates."""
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

    def w_rest(t):   # w_ib^b - w_nb^b = C_n^b (w_ie + w_en)
        v = vel(t)
        return qrot(qconj(q_true(t)), wie + transport_rate(lat, h, v))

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
    out = mechanize(dtheta, dv, T, lat, lon, h, [0.0, 0.0, 0.0], rpy, algorithm=algorithm, decimate=decimate,
                    device=device, vertical="hold")
    t = out["t"]
    rm, rn = radii(lat, h)
    lon_true = lon + (B / W) * (t - np.sin(W * t) / W) / (rn * math.cos(lat))
    err = {"v": out["vel_ned"][0] - vel(t), "lat": out["lat"][0] - lat, "lon": out["lon"][0] - lon_true,
           "att": -qlog(qmul(out["quaternion"][0], qconj(q_true(t))))}
    drift2 = A * B * (W * T) ** 4 / 960.0
    drift3 = A * B * (W * T) ** 6 / 17920.0
    return t, err["v"] @ z_axis, W, drift2, drift3, err


# ------------------------------------------------------------------------- 4. numpy float64 reference update
def reference_update(state, inc, T, algorithm):
    """One strapdown update written from Savage (1998) / Titterton & Weston, in the conventions the solver's
    docstring states (two sub-samples per update; three-sample uses the previous update's second sub-sample).

    state: dict q (x,y,z,w), v (NED), lat, lon, h, dv_prev (velocity change of the previous update),
    prev (dtheta0, dv0) or None. inc: (dtheta1, dtheta2, dv1, dv2)."""
    d1, d2, v1, v2 = (np.asarray(x, dtype=float) for x in inc)
    q, v, lat, lon, h = state["q"], state["v"], state["lat"], state["lon"], state["h"]
    dth, dvel = d1 + d2, v1 + v2
    three = algorithm == "three-sample" and state["prev"] is not None
    # body rotation vector: increment + coning (Savage eq. 7.1.1.1-11; Ignagni's previous-sample variant)
    if three:
        d0, v0 = state["prev"]
        coning = 0.7 * np.cross(d1, d2) + (1.0 / 30.0) * np.cross(d0, d1 - d2)
        scull = 0.7 * (np.cross(d1, v2) + np.cross(v1, d2)) \
            + (1.0 / 30.0) * (np.cross(d0, v1 - v2) + np.cross(v0, d1 - d2))
    else:
        coning = (2.0 / 3.0) * np.cross(d1, d2)
        scull = (2.0 / 3.0) * (np.cross(d1, v2) + np.cross(v1, d2))
    phi = dth + coning
    # body-frame specific-force velocity change: rotation compensation + sculling (+ second order, three-sample)
    dv_b = dvel + 0.5 * np.cross(dth, dvel) + scull
    if algorithm == "three-sample":
        dv_b = dv_b + np.cross(dth, np.cross(dth, dvel)) / 6.0
    # mid-interval navigation quantities from the state extrapolated by half the last velocity change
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
    return {"q": q_new, "v": v_new, "lat": lat + T * v_avg[0] / rm, "lon": lon + T * v_avg[1] / (rn * math.cos(lat_m)),
            "h": h - T * v_avg[2], "dv_prev": v_new - v, "prev": (d2, v2)}


def reference_run(dtheta, dv, T, lat, lon, h, vel, rpy, algorithm, vertical="free"):
    """reference_update over all updates of one ship; returns the state after each update."""
    st = {"q": quat_from_rpy(*rpy), "v": np.asarray(vel, dtype=float), "lat": float(lat), "lon": float(lon),
          "h": float(h), "dv_prev": np.zeros(3), "prev": None}
    out = []
    for k in range(len(dtheta) // 2):
        st = reference_update(st, (dtheta[2 * k], dtheta[2 * k + 1], dv[2 * k], dv[2 * k + 1]), T, algorithm)
        if vertical == "hold":
            st["h"] = float(h)
            st["v"] = np.array([st["v"][0], st["v"][1], 0.0])
        out.append(dict(st))
    return out
