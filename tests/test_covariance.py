"""Linear error model (engine/physics/linear_error.py) against closed forms and a nonlinear numpy
mechanization."""

import time

import numpy as np
import pytest
from scipy.linalg import expm

from reference import OMEGA_E, gamma, qmul, radii, rpy_dcm, transport_rate

from fleetins.engine.physics.attitude import (
    dcm_from_quat,
    euler_error_jacobian,
    euler_from_dcm,
    skew,
)
from fleetins.engine.physics.linear_error import CHANNELS, expm_batched, propagate

W_IE = OMEGA_E
LAT0 = np.radians(45.0)


def zeros3():
    return np.zeros(3)


def stationary_profile(duration, dt, *, lat=LAT0, h=0.0, earth_rate=0.0):
    """Level ship at rest, heading north: v = 0, f_b = C_n^b (0,0,-gamma), omega_ib_b = C_n^b
    w_ie^n."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    K = t.size
    g = gamma(lat, h)
    w_ie = earth_rate * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    return {
        "t": t,
        "lat": np.full(K, lat),
        "lon": np.zeros(K),
        "h": np.full(K, h),
        "vel_ned": np.zeros((K, 3)),
        "quat": np.tile([0.0, 0.0, 0.0, 1.0], (K, 1)),
        "f_b": np.tile([0.0, 0.0, -g], (K, 1)),
        "omega_ib_b": np.tile(w_ie, (K, 1)),
    }


def dgamma_dh(lat):
    """Central difference of the reference gravity over +-1 m: exact, gravity is quadratic in h."""
    return 0.5 * (gamma(lat, 1.0) - gamma(lat, -1.0))


def schuler(prof):
    g, rm = gamma(LAT0, 0.0), radii(LAT0, 0.0)[0]
    return g, rm, np.sqrt(g / rm)


def assert_curve(actual, expected, rtol=1e-3):
    scale = np.max(np.abs(expected))
    assert scale > 0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


# -- closed-form single-channel Schuler
# ---------------------------------------------------------------------------
def test_north_accel_bias_schuler():
    prof = stationary_profile(6000.0, 2.0)
    g, R, ws = schuler(prof)
    sa = 1e-3
    out = propagate(
        prof,
        {"accel_bias_sigma": np.array([sa, 0, 0]), "accel_bias": np.array([sa, 0, 0])},
        earth_rate=0.0,
    )
    t = out["t"]
    assert_curve(out["sigma"]["vel_n"], sa * np.abs(np.sin(ws * t)) / ws)
    assert_curve(out["sigma"]["pos_n"], sa * (1 - np.cos(ws * t)) / ws**2)
    assert_curve(out["sigma"]["att_e"], sa * (1 - np.cos(ws * t)) / g)
    assert_curve(out["mean"]["vel_n"], sa * np.sin(ws * t) / ws)
    assert_curve(out["mean"]["pos_n"], sa * (1 - np.cos(ws * t)) / ws**2)
    assert_curve(
        out["mean"]["att_e"], -sa * (1 - np.cos(ws * t)) / g
    )  # tilt that cancels the bias on average
    assert_curve(
        out["mean"]["pitch"], sa * (1 - np.cos(ws * t)) / g
    )  # heading north: d pitch = -phi_E
    for ch in ("vel_e", "pos_e", "att_n", "vel_d", "pos_d"):
        assert np.max(np.abs(out["mean"][ch])) < 1e-12 * max(
            1.0, np.max(np.abs(out["mean"]["pos_n"]))
        )


def test_east_gyro_bias_schuler():
    prof = stationary_profile(6000.0, 2.0)
    g, R, ws = schuler(prof)
    eps = np.radians(0.01) / 3600.0
    out = propagate(
        prof,
        {"gyro_bias_sigma": np.array([0, eps, 0]), "gyro_bias": np.array([0, eps, 0])},
        earth_rate=0.0,
    )
    t = out["t"]
    assert_curve(out["mean"]["att_e"], -eps * np.sin(ws * t) / ws)
    assert_curve(out["mean"]["vel_n"], -eps * R * (1 - np.cos(ws * t)))
    assert_curve(out["mean"]["pos_n"], -eps * R * (t - np.sin(ws * t) / ws))
    assert_curve(out["sigma"]["att_e"], eps * np.abs(np.sin(ws * t)) / ws)
    assert_curve(out["sigma"]["vel_n"], eps * R * (1 - np.cos(ws * t)))
    assert_curve(out["sigma"]["pos_n"], eps * R * (t - np.sin(ws * t) / ws))


def test_gyro_white_noise_random_walk():
    """t << Schuler period: the tilt feedback through dv lowers sigma by (w_s t)^2/6 (2.3e-4 at 30
    s)."""
    prof = stationary_profile(30.0, 0.1)
    N = np.radians(0.005) / 60.0  # 0.005 deg/sqrt(h)
    out = propagate(prof, {"gyro_noise": np.full(3, N)}, earth_rate=0.0)
    t = out["t"]
    for ch in ("att_n", "att_e", "att_d"):
        assert_curve(out["sigma"][ch], N * np.sqrt(t))
        assert np.max(np.abs(out["mean"][ch])) == 0.0


def test_gyro_white_noise_schuler_modulated():
    """Over a Schuler period: var phi_E = N^2 (t/2 + sin(2 ws t)/(4 ws)), var dv_N = (g N/ws)^2 (t/2
    - sin(2 ws t)/(4 ws))."""
    prof = stationary_profile(5000.0, 1.0)
    g, R, ws = schuler(prof)
    N = np.radians(0.005) / 60.0
    out = propagate(prof, {"gyro_noise": np.full(3, N)}, earth_rate=0.0)
    t = out["t"]
    assert_curve(out["sigma"]["att_e"], N * np.sqrt(t / 2 + np.sin(2 * ws * t) / (4 * ws)))
    assert_curve(out["sigma"]["vel_n"], g * N / ws * np.sqrt(t / 2 - np.sin(2 * ws * t) / (4 * ws)))


def test_accel_white_noise_velocity_random_walk():
    """Short time: horizontal dv ~ N sqrt(t); free vertical: var dv_D = N^2 (t/2 + sinh(2kt)/(4k)),
    k^2 = -dgamma/dh."""
    prof = stationary_profile(60.0, 0.1)
    N = 1e-4
    out = propagate(prof, {"accel_noise": np.full(3, N)}, earth_rate=0.0, vertical_channel="free")
    t = out["t"]
    k = np.sqrt(-dgamma_dh(LAT0))
    for ch in ("vel_n", "vel_e"):
        assert_curve(out["sigma"][ch], N * np.sqrt(t))
    assert_curve(
        out["sigma"]["vel_d"], N * np.sqrt(t / 2 + np.sinh(2 * k * t) / (4 * k)), rtol=1e-6
    )


def test_sigma_of_single_constant_equals_mean_response():
    """A lone random constant with sigma s gives sigma(t) = |response to a fixed error of size
    s|."""
    prof = moving_profile(300.0, 0.4)
    for axis, (name, value) in enumerate(
        (("gyro_bias", 1e-7), ("accel_bias", 2e-4), ("gyro_scale", 3e-4), ("accel_scale", 1e-4))
    ):
        v = np.zeros(3)
        v[(axis + 1) % 3] = value
        out = propagate(prof, {name: v, name + "_sigma": v}, vertical_channel="free")
        for ch in CHANNELS:
            # sqrt of a variance near a zero crossing amplifies float64 rounding to ~1e-8 of the
            # peak
            np.testing.assert_allclose(
                out["sigma"][ch],
                np.abs(out["mean"][ch]),
                rtol=1e-6,
                atol=1e-7 * np.max(np.abs(out["mean"][ch])) + 1e-300,
            )


def test_vertical_modes():
    prof = stationary_profile(600.0, 1.0, earth_rate=W_IE)
    sens = {"accel_bias_sigma": np.full(3, 1e-4), "accel_noise": np.full(3, 1e-4)}
    free = propagate(prof, sens, vertical_channel="free", earth_rate=W_IE)
    truth = propagate(prof, sens, vertical_channel="truth", earth_rate=W_IE)
    hold = propagate(prof, sens, vertical_channel="hold", earth_rate=W_IE)
    for out in (truth, hold):
        assert np.all(out["sigma"]["vel_d"] == 0) and np.all(out["sigma"]["pos_d"] == 0)
    # unstable vertical: dh'' = (2 gamma/R) dh + nabla_D grows faster than the t^2/2 of a pure
    # double integrator
    t = free["t"]
    assert free["sigma"]["pos_d"][-1] > 1.05 * 1e-4 * t[-1] ** 2 / 2
    k = np.sqrt(-dgamma_dh(LAT0))
    np.testing.assert_allclose(
        free["sigma"]["pos_d"][-1],
        np.hypot(
            1e-4 * (np.cosh(k * t[-1]) - 1) / k**2,
            1e-4 * np.sqrt((np.sinh(2 * k * t[-1]) / (2 * k) - t[-1]) / 2) / k,
        ),
        rtol=1e-3,
    )
    np.testing.assert_allclose(truth["sigma"]["vel_n"], hold["sigma"]["vel_n"], rtol=1e-12)


def test_substeps_converge():
    prof = moving_profile(200.0, 0.4)
    sens = {"gyro_scale": np.full(3, 2e-4), "accel_bias": np.full(3, 1e-4)}
    a = propagate(prof, sens, substeps=1)["mean"]
    b = propagate(prof, sens, substeps=4)["mean"]
    for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e"):
        np.testing.assert_allclose(a[ch], b[ch], atol=2e-3 * np.max(np.abs(b[ch])))


def test_expm_batched_matches_scipy():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 0.3, 20.0):  # the last needs scaling and squaring
        A = scale * rng.normal(size=(5, 21, 21)) / np.sqrt(21)
        ref = np.stack([expm(a) for a in A])
        np.testing.assert_allclose(expm_batched(A), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


# -- Euler-angle linearization
# -------------------------------------------------------------------------------------
def rotation(r):
    """Rodrigues: exp([r x])."""
    angle = np.linalg.norm(r)
    K = skew(r / angle)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_euler_linearization_against_exact_differences():
    rng = np.random.default_rng(7)
    for _ in range(200):
        rpy = rng.uniform([-np.pi, -1.3, -np.pi], [np.pi, 1.3, np.pi])
        C = rpy_dcm(*rpy)
        np.testing.assert_allclose(euler_from_dcm(C), rpy, atol=1e-12)
        phi = rng.normal(size=3) * 1e-5
        C_nav = rotation(-phi) @ C
        exact = (euler_from_dcm(C_nav) - rpy + np.pi) % (2 * np.pi) - np.pi
        linear = euler_error_jacobian(rpy[1], rpy[2]) @ phi
        scale = np.linalg.norm(phi) / np.cos(rpy[1])
        np.testing.assert_allclose(linear, exact, atol=1e-3 * scale)


def test_quaternion_convention():
    rpy = np.array([0.1, -0.2, 2.0])
    C = rpy_dcm(*rpy)
    q_heading = np.array([0, 0, np.sin(rpy[2] / 2), np.cos(rpy[2] / 2)])
    q_pitch = np.array([0, np.sin(rpy[1] / 2), 0, np.cos(rpy[1] / 2)])
    q_roll = np.array([np.sin(rpy[0] / 2), 0, 0, np.cos(rpy[0] / 2)])
    q = qmul(qmul(q_heading, q_pitch), q_roll)
    np.testing.assert_allclose(dcm_from_quat(q), C, atol=1e-14)


# -- nonlinear reference mechanization
# -----------------------------------------------------------------------------
def nav_rates(lat, h, v, earth_rate):
    """Gravity, radii, w_ie and w_en from the independent references (tests/reference.py)."""
    rm, rn = radii(lat, h)
    w_ie = earth_rate * np.stack([np.cos(lat), 0 * lat, -np.sin(lat)], -1)
    return {"gamma": gamma(lat, h)}, rm, rn, w_ie, transport_rate(lat, h, v)


def design_inputs(t, earth_rate):
    """f_b, omega_ib_b of a ship at 10 m/s turning by 90 deg, rolling and pitching and heaving
    (design trajectory)."""
    U, turn = 10.0, np.radians(90.0) / 300.0
    heading = np.radians(30.0) + turn * np.clip(t - 150.0, 0.0, 300.0)
    heading_rate = np.where((t > 150.0) & (t < 450.0), turn, 0.0)
    wr, wp, wh = 2 * np.pi / 9.0, 2 * np.pi / 7.0, 2 * np.pi / 11.0
    roll, roll_rate = np.radians(5) * np.sin(wr * t), np.radians(5) * wr * np.cos(wr * t)
    pitch, pitch_rate = np.radians(2) * np.sin(wp * t), np.radians(2) * wp * np.cos(wp * t)
    h = 1.0 * np.sin(wh * t)
    v = np.stack([U * np.cos(heading), U * np.sin(heading), -1.0 * wh * np.cos(wh * t)], -1)
    vdot = np.stack(
        [
            -U * np.sin(heading) * heading_rate,
            U * np.cos(heading) * heading_rate,
            1.0 * wh**2 * np.sin(wh * t),
        ],
        -1,
    )
    lat = (
        LAT0
        + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:, 0] + v[:-1, 0]) * np.diff(t))]) / 6.37e6
    )
    e, rm, rn, w_ie, w_en = nav_rates(lat, h, v, earth_rate)
    f_n = vdot + np.cross(2 * w_ie + w_en, v) - np.stack([0 * t, 0 * t, e["gamma"]], -1)
    C = np.stack([rpy_dcm(*a) for a in np.stack([roll, pitch, heading], -1)])
    sr, cr, st, ct = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    w_nb = np.stack(
        [
            roll_rate - heading_rate * st,
            pitch_rate * cr + heading_rate * ct * sr,
            -pitch_rate * sr + heading_rate * ct * cr,
        ],
        -1,
    )
    f_b = np.einsum("kji,kj->ki", C, f_n)
    w_b = w_nb + np.einsum("kji,kj->ki", C, w_ie + w_en)
    q0 = qmul(
        qmul(
            np.array([0, 0, np.sin(heading[0] / 2), np.cos(heading[0] / 2)]),
            np.array([0, np.sin(pitch[0] / 2), 0, np.cos(pitch[0] / 2)]),
        ),
        np.array([np.sin(roll[0] / 2), 0, 0, np.cos(roll[0] / 2)]),
    )
    return f_b, w_b, {"q": q0, "v": v[0], "lat": lat[0], "h": h[0]}


def mechanization_rates(state, f_b, w_b, earth_rate, modes):
    """d/dt of (q, v, lat, lon, h) for a batch of mechanizations; row 0 is the error-free truth
    (free vertical).

    modes[i] is the vertical channel of row i: "truth" rows take h and v_D (and their rates) from
    row 0, "hold" rows keep h and v_D = 0 fixed."""
    q, v, lat, lon, h = (x.copy() for x in state)
    aided = np.array([m == "truth" for m in modes])
    held = np.array([m == "hold" for m in modes])
    v[aided, 2], h[aided] = v[0, 2], h[0]
    e, rm, rn, w_ie, w_en = nav_rates(lat, h, v, earth_rate)
    C = dcm_from_quat(q)
    w_in = w_ie + w_en
    zero = np.zeros((q.shape[0], 1))
    qdot = 0.5 * (
        qmul(q, np.concatenate([w_b, zero], -1)) - qmul(np.concatenate([w_in, zero], -1), q)
    )
    vdot = np.einsum("kij,kj->ki", C, f_b) - np.cross(2 * w_ie + w_en, v)
    vdot[:, 2] += e["gamma"]
    hdot = -v[:, 2]
    vdot[aided, 2], hdot[aided] = vdot[0, 2], hdot[0]
    vdot[held, 2], hdot[held] = 0.0, 0.0
    return [qdot, vdot, v[:, 0] / rm, v[:, 1] / (rn * np.cos(lat)), hdot]


def sensed(f_b, w_b, errors):
    """Body-axis measurements of the truth row (no error) and of one row per error set."""
    fb, wb = [f_b], [w_b]
    for e in errors:
        wb.append((1 + e.get("gyro_scale", zeros3())) * (w_b + e.get("gyro_bias", zeros3())))
        fb.append((1 + e.get("accel_scale", zeros3())) * (f_b + e.get("accel_bias", zeros3())))
    return np.stack(fb, 1), np.stack(wb, 1)


def rk4_fleet(t, f_b, w_b, errors, modes, earth_rate, start):
    """RK4 of the truth and of mechanizations fed each error set (inputs linear between samples)."""
    modes = ["free"] + list(modes)
    n = len(modes)
    fb, wb = sensed(f_b, w_b, errors)
    state = [
        np.tile(start["q"], (n, 1)),
        np.tile(start["v"], (n, 1)),
        np.full(n, start["lat"]),
        np.zeros(n),
        np.full(n, start["h"]),
    ]
    state[1][[m == "hold" for m in modes], 2] = 0.0
    out = [[x] for x in state]
    for k in range(t.size - 1):
        dt = t[k + 1] - t[k]
        a, b = (fb[k], wb[k]), (fb[k + 1], wb[k + 1])
        m = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
        k1 = mechanization_rates(state, *a, earth_rate, modes)
        k2 = mechanization_rates(
            [x + 0.5 * dt * d for x, d in zip(state, k1)], *m, earth_rate, modes
        )
        k3 = mechanization_rates(
            [x + 0.5 * dt * d for x, d in zip(state, k2)], *m, earth_rate, modes
        )
        k4 = mechanization_rates([x + dt * d for x, d in zip(state, k3)], *b, earth_rate, modes)
        state = [
            x + dt / 6 * (d1 + 2 * d2 + 2 * d3 + d4)
            for x, d1, d2, d3, d4 in zip(state, k1, k2, k3, k4)
        ]
        state[0] = state[0] / np.linalg.norm(state[0], axis=-1, keepdims=True)
        for o, x in zip(out, state):
            o.append(x)
    return [np.stack(o) for o in out]


def errors_from_states(states, i):
    q, v, lat, lon, h = states
    C_t, C_n = dcm_from_quat(q[:, 0]), dcm_from_quat(q[:, i])
    D = C_n @ np.swapaxes(C_t, 1, 2)
    A = 0.5 * (np.swapaxes(D, 1, 2) - D)
    phi = np.stack([A[:, 2, 1], A[:, 0, 2], A[:, 1, 0]], -1)
    rm, rn = radii(lat[:, 0], h[:, 0])
    rpy_t, rpy_n = euler_from_dcm(C_t), euler_from_dcm(C_n)
    drpy = (rpy_n - rpy_t + np.pi) % (2 * np.pi) - np.pi
    dv = v[:, i] - v[:, 0]
    out = {
        "att_n": phi[:, 0],
        "att_e": phi[:, 1],
        "att_d": phi[:, 2],
        "roll": drpy[:, 0],
        "pitch": drpy[:, 1],
        "heading": drpy[:, 2],
        "vel_n": dv[:, 0],
        "vel_e": dv[:, 1],
        "vel_d": dv[:, 2],
        "pos_n": (lat[:, i] - lat[:, 0]) * rm,
        "pos_e": (lon[:, i] - lon[:, 0]) * rn * np.cos(lat[:, 0]),
        "pos_d": -(h[:, i] - h[:, 0]),
    }
    return out


def truth_profile(t, states, f_b, w_b):
    q, v, lat, lon, h = states
    return {
        "t": t,
        "lat": lat[:, 0],
        "lon": lon[:, 0],
        "h": h[:, 0],
        "vel_ned": v[:, 0],
        "quat": q[:, 0],
        "f_b": f_b,
        "omega_ib_b": w_b,
    }


VERTICAL = ("truth", "hold", "free")
MC_SHIPS = 100
MC_SIGMAS = {
    "gyro_bias_sigma": np.radians([0.02, 0.02, 0.03]) / 3600.0,
    "accel_bias_sigma": 9.80665e-6 * np.array([50.0, 50.0, 80.0]),
    "gyro_scale_sigma": np.full(3, 100e-6),
    "accel_scale_sigma": np.full(3, 100e-6),
}
_MOVING = {}


def moving_run(duration=600.0, dt=0.2):
    """Truth profile, the nonlinear errors of FIXED_ERRORS under each vertical channel and of a
    small fleet of ships drawing MC_SIGMAS (truth vertical channel), all integrated in one batch
    (cached)."""
    if not _MOVING:
        t = np.arange(int(round(duration / dt)) + 1) * dt
        f_b, w_b, start = design_inputs(t, W_IE)
        rng = np.random.default_rng(20240611)
        fleet = [
            {k.removesuffix("_sigma"): v * rng.standard_normal(3) for k, v in MC_SIGMAS.items()}
            for _ in range(MC_SHIPS)
        ]
        states = rk4_fleet(
            t, f_b, w_b, [FIXED_ERRORS] * 3 + fleet, VERTICAL + ("truth",) * MC_SHIPS, W_IE, start
        )
        _MOVING["profile"] = truth_profile(t, states, f_b, w_b)
        for i, mode in enumerate(VERTICAL, 1):
            _MOVING[mode] = errors_from_states(states, i)
        ships = [errors_from_states(states, i) for i in range(4, 4 + MC_SHIPS)]
        _MOVING["fleet_sigma"] = {
            ch: np.std([e[ch] for e in ships], axis=0, ddof=1) for ch in CHANNELS
        }
    return _MOVING


def moving_profile(duration, dt):
    prof = moving_run()["profile"]
    step = int(round(dt / (prof["t"][1] - prof["t"][0])))
    n = int(round(duration / dt)) + 1
    return {k: v[: (n - 1) * step + 1 : step] for k, v in prof.items()}


FIXED_ERRORS = {
    "gyro_bias": np.radians([0.02, -0.03, 0.05]) / 3600.0,
    "accel_bias": 9.80665e-6 * np.array([60.0, -40.0, 80.0]),
    "gyro_scale": np.array([150e-6, -100e-6, 200e-6]),
    "accel_scale": np.array([-120e-6, 80e-6, 100e-6]),
}


@pytest.mark.parametrize("vertical", VERTICAL)
def test_mean_matches_nonlinear_mechanization(vertical):
    """Error of a nonlinear mechanization fed the fixed sensor errors on a turning, rolling, heaving
    ship."""
    run = moving_run()
    prof, nonlinear = run["profile"], run[vertical]
    linear = propagate(prof, FIXED_ERRORS, vertical_channel=vertical, earth_rate=W_IE)["mean"]
    for ch in CHANNELS:
        scale = np.max(np.abs(nonlinear[ch]))
        if vertical == "truth" and ch in ("vel_d", "pos_d"):
            assert scale < 1e-9 and np.max(np.abs(linear[ch])) == 0.0
            continue
        worst = np.max(np.abs(linear[ch] - nonlinear[ch])) / scale
        assert worst < 2e-3, (
            ch,
            worst,
            scale,
        )  # residual is second order: it halves with the errors


def test_fleet_sample_sigma_inside_chi2_band():
    """Nonlinear Monte Carlo of 100 ships with random biases and scale factors against the
    propagated sigma."""
    from fleetins.reports.theory import compare

    run = moving_run()
    prof = run["profile"]
    pred = propagate(prof, MC_SIGMAS, vertical_channel="truth", earth_rate=W_IE)["sigma"]
    result = compare(run["fleet_sigma"], pred, MC_SHIPS, level=0.99, t=prof["t"])
    for ch, r in result.items():
        assert r["inside_at_final"], (ch, r)
        if ch in ("vel_d", "pos_d"):
            assert r["epochs"] == 0
        else:  # epochs are strongly correlated, so the fraction is a coarse statistic
            assert r["fraction_inside"] > 0.8 and abs(r["final_ratio"] - 1) < 0.2, (ch, r)


def test_runtime_14500_intervals():
    t = np.arange(14501) * 0.1
    rng = np.random.default_rng(1)
    K = t.size
    prof = {
        "t": t,
        "lat": LAT0 + 1e-6 * t,
        "lon": 1e-6 * t,
        "h": np.sin(t),
        "vel_ned": rng.normal(size=(K, 3)),
        "quat": np.tile([0.01, 0.02, 0.3, 0.95], (K, 1)),
        "f_b": rng.normal(size=(K, 3)) + [0, 0, -9.8],
        "omega_ib_b": 0.01 * rng.normal(size=(K, 3)),
    }
    sens = {
        k: np.full(3, 1e-5)
        for k in (
            "gyro_bias_sigma",
            "gyro_scale_sigma",
            "gyro_noise",
            "accel_bias_sigma",
            "accel_scale_sigma",
            "accel_noise",
            "gyro_bias",
            "accel_bias",
        )
    }
    t0 = time.perf_counter()
    out = propagate(prof, sens, vertical_channel="free", output_index=slice(None, None, 10))
    elapsed = time.perf_counter() - t0
    assert out["sigma"]["pos_n"].shape == (1451,) and np.all(np.isfinite(out["sigma"]["pos_n"]))
    assert elapsed < 10.0, elapsed  # target ~5 s; margin for loaded CI hosts
