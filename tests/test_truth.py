"""Trajectory truth (kernels/trajectory.py through `run_fleet`) against an independent model written
here.

The independent model starts from the Scenario fields only (means, sinusoid terms, segments, initial
state, the ship's drawn phase offsets) and shares no formula with the kernel:
  * attitude: q(t) = q_z(heading) (x) q_y(pitch) (x) q_x(roll) from the Euler angles;
  * body rate w_nb^b = 2 vec(q* (x) dq/dt) with dq/dt by complex-step differentiation of q(t)
    (not the Euler-rate formula, seed eq. 6);
  * velocity V^n(t) from the velocity model ("body": C_b^n (u + surge', sway', heave'), seed eq. 4;
    "course": Rz(course) (u + surge', sway', heave')), its derivative by complex step;
  * position by scipy DOP853 (rtol 1e-13) of d(lat, lon, h)/dt = (v_N/(R_M+h), v_E/((R_N+h) cos
    lat), -v_D);
  * w_ib^b = w_nb^b + C_n^b (w_ie^n + w_en^n), f^b = C_n^b (dV/dt + (2 w_ie + w_en) x V - g^n),
    integrated over each sub-interval by 16-point Gauss-Legendre.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import DEVICES
from reference import A_WGS, E2, OMEGA_E, gamma, q_axis, qconj, qmul, radii
from reference import qrot as rotate

from fleetins.engine.physics.draws import draw_dispersion
from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import load_scenario, parse_scenario
from fleetins.engine.store import load_run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

E_WGS = math.sqrt(E2)
CSTEP = 1e-20  # complex-step size (s): derivative exact to rounding, no cancellation


# ---------------------------------------------------------------------- algebra (complex-step safe)


GL16_X, GL16_W = np.polynomial.legendre.leggauss(16)


# ---------------------------------------------------------------------------- the independent model
class IndependentTruth:
    """Truth of one ship from the Scenario fields, valid inside the first motion segment."""

    def __init__(self, sc, ship=0, t_end=None):
        t_end = sc.duration if t_end is None else t_end
        seg = sc.segments[0]
        assert t_end <= seg.duration + 1e-9, "the model covers the first segment only"
        disp = draw_dispersion(sc, np.array([ship], dtype=np.int64))
        self.lat0, self.lon0, self.h0 = disp["lat0"][0], disp["lon0"][0], disp["h0"][0]
        self.course0 = disp["course0"][0]
        self.moored = seg.kind == "moored"
        self.accel = 0.0 if self.moored else seg.acceleration
        self.turn = 0.0 if self.moored else seg.turn_rate
        self.speed0 = sc.speed
        self.body = sc.velocity_model == "body"
        self.means = {"roll": sc.roll_mean, "pitch": sc.pitch_mean, "yaw": sc.yaw_mean}
        # terms with the ship's phase offsets, in the scenario's channel order roll pitch yaw surge
        # sway heave
        self.terms = {}
        k = 0
        for name in ("roll", "pitch", "yaw", "surge", "sway", "heave"):
            self.terms[name] = []
            for s in getattr(sc, name):
                self.terms[name].append((s.amplitude, s.omega, s.phase + disp["phase"][0, k]))
                k += 1
        self.position = self._integrate_position(t_end)

    # -- motion in t (numpy, complex-safe)
    # ----------------------------------------------------------------
    def _sum(self, name, t):
        out = self.means.get(name, 0.0) + 0.0 * t
        for a, w, p in self.terms[name]:
            out = out + a * np.cos(w * t + p)
        return out

    def _rate(self, name, t):  # d/dt of a displacement channel (surge, sway, heave)
        out = 0.0 * t
        for a, w, p in self.terms[name]:
            out = out - a * w * np.sin(w * t + p)
        return out

    def course(self, t):
        return self.course0 + self.turn * t

    def euler(self, t):
        return self._sum("roll", t), self._sum("pitch", t), self.course(t) + self._sum("yaw", t)

    def quat(self, t):
        roll, pitch, heading = self.euler(t)
        return qmul(qmul(q_axis(heading, 2), q_axis(pitch, 1)), q_axis(roll, 0))

    def velocity(self, t):
        t = np.asarray(t)
        u = self.speed0 + self.accel * t + self._rate("surge", t)
        local = np.stack([u, self._rate("sway", t), self._rate("heave", t)], axis=-1)
        if self.body:
            return rotate(self.quat(t), local)
        return rotate(q_axis(self.course(t), 2), local)

    def _cstep(self, fun, t):
        return np.imag(fun(np.asarray(t, dtype=float) + 1j * CSTEP)) / CSTEP

    def w_nb_b(self, t):
        q = self.quat(np.asarray(t, dtype=float))
        return 2.0 * qmul(qconj(q), self._cstep(self.quat, t))[..., :3]

    def acceleration(self, t):
        return self._cstep(self.velocity, t)

    # -- position
    # ---------------------------------------------------------------------------------------------
    def _integrate_position(self, t_end):
        def rhs(t, y):
            v = self.velocity(np.asarray(t, dtype=float))
            lat, h = self.lat0 + y[0], self.h0 + y[2]
            rm, rn = radii(lat, h)
            return [v[0] / rm, v[1] / (rn * np.cos(lat)), -v[2]]

        # state = offsets from the start, so that rtol applies to the displacement, not to |lat| ~
        # 0.6 rad
        sol = solve_ivp(
            rhs,
            (0.0, t_end),
            [0.0, 0.0, 0.0],
            method="DOP853",
            rtol=1e-13,
            atol=1e-20,
            dense_output=True,
        )
        assert sol.success
        return sol.sol

    def llh(self, t):
        y = self.position(np.asarray(t, dtype=float))
        return self.lat0 + y[0], self.lon0 + y[1], self.h0 + y[2]

    # -- IMU truth
    # ------------------------------------------------------------------------------------------
    def rates_and_forces(self, t):
        """w_ib^b and f^b at times t (any shape)."""
        t = np.asarray(t, dtype=float)
        lat, _, h = self.llh(t.ravel())
        lat, h = lat.reshape(t.shape), h.reshape(t.shape)
        v = self.velocity(t)
        rm, rn = radii(lat, h)
        w_ie = OMEGA_E * np.stack([np.cos(lat), 0 * lat, -np.sin(lat)], axis=-1)
        w_en = np.stack([v[..., 1] / rn, -v[..., 0] / rm, -v[..., 1] * np.tan(lat) / rn], axis=-1)
        g_n = np.stack([0 * lat, 0 * lat, gamma(lat, h)], axis=-1)
        q_bn = qconj(self.quat(t))  # nav-to-body
        w_ib = self.w_nb_b(t) + rotate(q_bn, w_ie + w_en)
        f_n = self.acceleration(t) + np.cross(2.0 * w_ie + w_en, v) - g_n
        return w_ib, rotate(q_bn, f_n)

    def increments(self, index, hs):
        """(dtheta, dv) over sub-intervals [k hs, (k+1) hs] for the given k, by 16-point
        Gauss-Legendre."""
        t0 = np.asarray(index, dtype=float) * hs
        nodes = (t0 + 0.5 * hs)[:, None] + 0.5 * hs * GL16_X
        w, f = self.rates_and_forces(nodes)
        return (
            0.5 * hs * np.einsum("nkj,k->nj", w, GL16_W),
            0.5 * hs * np.einsum("nkj,k->nj", f, GL16_W),
        )


# -----------------------------------------------------------------------------------------------
# runs
CASES = {  # scenario file, simulated duration (s)
    "seed-paper": ("seed-paper.toml", 60.0),
    "seed-paper-eq4-literal": ("seed-paper-eq4-literal.toml", 60.0),
    "cruise": ("cruise-moderate-sea.toml", 20.0),
    "moored": ("moored.toml", 20.0),
    "eleven-sinusoids": (
        None,
        20.0,
    ),  # more terms than kernels/trajectory.py PHASOR_TERMS: its other path
}

# the seed case with ten attitude sinusoids and a surge term (terms 8-10 take each their own sin/cos
# in the sums)
ELEVEN_SINUSOIDS = (
    (SCENARIOS / "seed-paper.toml")
    .read_text()
    .replace(
        'roll = [ { amplitude = "5 deg", period = "8 s", phase = "pi/3 rad" } ]',
        'roll = [ { amplitude = "5 deg", period = "8 s", phase = "pi/3 rad" }, '
        '{ amplitude = "1 deg", period = "5 s", phase = "0.3 rad" }, { amplitude = "0.5 deg", '
        'period = "3 s", phase = "1 rad" }, '
        '{ amplitude = "0.2 deg", period = "11 s", phase = "2 rad" } ]',
    )
    .replace(
        'pitch = [ { amplitude = "15 deg", period = "12 s", phase = "pi/7 rad" } ]',
        'pitch = [ { amplitude = "15 deg", period = "12 s", phase = "pi/7 rad" }, '
        '{ amplitude = "2 deg", period = "7 s", phase = "0.5 rad" }, { amplitude = "0.3 deg", '
        'period = "4 s", phase = "2.5 rad" } ]',
    )
    .replace(
        'yaw = [ { amplitude = "10 deg", period = "6 s", phase = "pi/4 rad" } ]',
        'yaw = [ { amplitude = "10 deg", period = "6 s", phase = "pi/4 rad" }, '
        '{ amplitude = "1 deg", period = "9 s", phase = "1.5 rad" }, { amplitude = "0.4 deg", '
        'period = "5.5 s", phase = "3 rad" } ]',
    )
    .replace("surge = []", 'surge = [ { amplitude = "0.3 m", period = "7 s", phase = "0.7 rad" } ]')
)


@pytest.fixture(scope="module", params=DEVICES)
def truth_device(request):
    return request.param


@pytest.fixture(scope="module")
def runs(truth_device, tmp_path_factory):
    """Perfect-IMU runs of ship 0 with recorded increments, and the independent model of the same
    ship."""
    out = {}
    for key, (fname, duration) in CASES.items():
        if fname is None:
            sc = parse_scenario(
                ELEVEN_SINUSOIDS, "eleven-sinusoids.toml", ships=1, duration=duration
            )
        else:
            sc = load_scenario(SCENARIOS / fname, ships=1, duration=duration)
        path = run_fleet(
            sc,
            tmp_path_factory.mktemp(key) / "run",
            device=truth_device,
            perfect_imu=True,
            record_imu=(0,),
            progress=False,
        )
        out[key] = (sc, load_run(path), IndependentTruth(sc))
    return out


def sample_indices(n, count=300, seed=7):
    rng = np.random.default_rng(seed)
    return np.unique(np.concatenate([[0, 1, 2, n // 2, n - 2, n - 1], rng.integers(0, n, count)]))


# -------------------------------------------------------------- 1. increments vs analytic integrals
# Measured (CPU), 300+ sub-intervals spread over the run, per-sample relative error |d - d_ref| /
# |d_ref|:   dtheta: seed 5.6e-14, seed eq4-literal 5.6e-14, cruise 1.3e-14, moored 3.3e-14;   dv:
# seed 1.3e-15, seed eq4-literal 1.7e-14, cruise 1.1e-15, moored 1.4e-15 (the Lobatto quadrature of
# the kernel and the Gauss-Legendre here agree to rounding). Asserted: 1e-12.
@pytest.mark.parametrize("key", list(CASES))
def test_recorded_increments_equal_independent_integrals(runs, key):
    sc, run, model = runs[key]
    dtheta, dv = run.imu(0)
    assert dtheta.shape == dv.shape == (2 * sc.steps, 3)
    idx = sample_indices(len(dtheta))
    ref_theta, ref_dv = model.increments(idx, 0.5 * sc.dt)
    rel_theta = np.linalg.norm(dtheta[idx] - ref_theta, axis=1) / np.linalg.norm(ref_theta, axis=1)
    rel_dv = np.linalg.norm(dv[idx] - ref_dv, axis=1) / np.linalg.norm(ref_dv, axis=1)
    assert np.max(rel_theta) < 1e-12, (np.max(rel_theta), idx[np.argmax(rel_theta)])
    assert np.max(rel_dv) < 1e-12, (np.max(rel_dv), idx[np.argmax(rel_dv)])


def test_perfect_imu_records_the_true_increments(runs):
    """With an error-free IMU the measured increments are the true ones, bit for bit."""
    for sc, run, _ in runs.values():
        measured, true = run.imu(0), run.imu(0, true=True)
        assert np.array_equal(measured[0], true[0]) and np.array_equal(measured[1], true[1])
        assert np.all(np.isfinite(measured[0])) and np.all(np.isfinite(measured[1]))


# Profile of ship 0 at 0.1 s (stored for the covariance analysis) against the independent model at
# the same instants: position (m), velocity, attitude, specific force and inertial body rate.
# Measured (CPU, seed eq4-literal 60 s; the straight seed case, cruise and moored are lower):
# horizontal position 2.3e-9 m (1 ulp of longitude), height 1.8e-12 m, velocity 2.3e-13 m/s,
# attitude 1.5e-15 rad, w_ib 3.0e-14 and f_b 3.8e-14 relative.
@pytest.mark.parametrize("key", list(CASES))
def test_profile_equals_independent_truth(runs, key):
    sc, run, model = runs[key]
    p = {k: np.asarray(v) for k, v in run.profile.items()}
    t = p["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(sc.duration) and np.allclose(np.diff(t), 0.1)
    lat, lon, h = model.llh(t)
    rm, rn = radii(lat, h)
    assert np.max(np.abs(p["lat"] - lat) * rm) < 1e-6
    assert np.max(np.abs(p["lon"] - lon) * rn * np.cos(lat)) < 1e-6
    assert np.max(np.abs(p["h"] - h)) < 1e-6
    assert np.max(np.abs(p["vel_ned"] - model.velocity(t))) < 1e-10
    dq = qmul(p["quat"], qconj(model.quat(t)))
    assert np.max(np.linalg.norm(dq[:, :3], axis=1)) < 1e-13
    w_ib, f_b = model.rates_and_forces(t)
    assert p["omega_ib_b"].shape == w_ib.shape
    assert (
        np.max(np.linalg.norm(p["omega_ib_b"] - w_ib, axis=1) / np.linalg.norm(w_ib, axis=1))
        < 1e-11
    )
    assert np.max(np.linalg.norm(p["f_b"] - f_b, axis=1) / np.linalg.norm(f_b, axis=1)) < 1e-11


# -------------------------------------------------------------------------------- 2. position truth
# Stored truth lat/lon/h at the 1 s epochs against DOP853 (rtol 1e-13) of the position rates with
# the independent V^n(t). Measured (CPU): horizontal 0.0 m (the same rounded latitudes/longitudes),
# height 6.4e-13 m (seed eq4-literal, 60 s, up to 100 m/s, climbing and diving); the straight seed
# case, cruise and moored the same or lower. Asserted: 1e-6 m.
@pytest.mark.parametrize("key", list(CASES))
def test_stored_position_truth_equals_ode_integration(runs, key):
    sc, run, model = runs[key]
    lat, lon, h = model.llh(run.t)
    rm, rn = radii(lat, h)
    truth = run.truth
    err_n = (truth["lat"][0] - lat) * rm
    err_e = (truth["lon"][0] - lon) * rn * np.cos(lat)
    assert run.t[-1] == pytest.approx(sc.duration)
    assert np.max(np.hypot(err_n, err_e)) < 1e-6
    assert np.max(np.abs(truth["h"][0] - h)) < 1e-6
    # and the stored truth velocity and Euler angles are the model's
    v = model.velocity(run.t)
    for k, ch in enumerate(("vel_n", "vel_e", "vel_d")):
        assert np.max(np.abs(truth[ch][0] - v[:, k])) < 1e-10
    roll, pitch, heading = model.euler(run.t)
    assert np.max(np.abs(truth["roll"][0] - roll)) < 1e-13
    assert np.max(np.abs(truth["pitch"][0] - pitch)) < 1e-13
    wrapped = np.angle(np.exp(1j * (truth["heading"][0] - heading)))
    assert np.max(np.abs(wrapped)) < 1e-13


RHUMB = """
[run]
duration = "600 s"
dt = "2 ms"
output_interval = "5 s"
[fleet]
ships = 1
[initial]
latitude = "36 deg"
longitude = "-20 deg"
height = "0 m"
course = "45 deg"
speed = "10 m/s"
[motion]
velocity_model = "course"
[[motion.segment]]
kind = "straight"
duration = "600 s"
"""


def meridian_arc(lat0, lat1):
    """Meridian arc length from lat0 to lat1 on the ellipsoid, integral of R_M (32-point
    Gauss-Legendre, exact to rounding over the few-km arcs used here)."""
    x, w = np.polynomial.legendre.leggauss(32)
    lat0, lat1 = np.asarray(lat0, dtype=float), np.asarray(lat1, dtype=float)
    mid, half = 0.5 * (lat0 + lat1), 0.5 * (lat1 - lat0)
    nodes = mid[..., None] + half[..., None] * x
    return half * np.sum(w * (A_WGS * (1.0 - E2) / (1.0 - E2 * np.sin(nodes) ** 2) ** 1.5), axis=-1)


def isometric_latitude(lat):
    s = np.sin(lat)
    return np.arctanh(s) - E_WGS * np.arctanh(E_WGS * s)


def rhumb_line(lat0, lon0, course, speed, t):
    """Constant course at constant speed on the ellipsoid at h = 0: the meridian arc grows as speed
    cos(course) t (solved for the latitude by Newton), and lon - lon0 = tan(course) (psi(lat) -
    psi(lat0)) with psi the isometric latitude (dlon = tan(course) R_M / (R_N cos lat) dlat)."""
    target = speed * math.cos(course) * np.asarray(t, dtype=float)
    lat = lat0 + target / radii(lat0, 0.0)[0]
    for _ in range(6):
        lat = lat - (meridian_arc(lat0, lat) - target) / radii(lat, 0.0)[0]
    lon = lon0 + math.tan(course) * (isometric_latitude(lat) - isometric_latitude(lat0))
    return lat, lon


# Course 045 at 10 m/s for 600 s (4.2 km north, 4.2 km east) without oscillation: the stored truth
# is the rhumb line. Measured (CPU): 0.0 m north, 1.1e-9 m east (the closed form's own rounding), h
# exactly 0.
def test_constant_course_truth_is_the_rhumb_line(truth_device, tmp_path):
    sc = parse_scenario(RHUMB, "rhumb.toml")
    run = load_run(
        run_fleet(sc, tmp_path / "run", device=truth_device, perfect_imu=True, progress=False)
    )
    lat, lon = rhumb_line(sc.latitude, sc.longitude, sc.course, sc.speed, run.t)
    rm, rn = radii(lat, 0.0)
    truth = run.truth
    assert np.max(np.abs(truth["lat"][0] - lat) * rm) < 1e-6
    assert np.max(np.abs(truth["lon"][0] - lon) * rn * np.cos(lat)) < 1e-6
    assert np.all(truth["h"][0] == 0.0)
    assert np.allclose(truth["vel_n"][0], 10 * math.cos(sc.course), rtol=0, atol=1e-14)
    assert np.allclose(truth["vel_e"][0], 10 * math.sin(sc.course), rtol=0, atol=1e-14)
    # the travelled meridian arc is the north distance: 600 s x 10 m/s x cos 45
    assert meridian_arc(sc.latitude, truth["lat"][0][-1]) == pytest.approx(
        6000 * math.cos(sc.course), abs=1e-6
    )


# -------------------------------------------------------------- 3. error-free floors (fused kernel)
def final_errors(run):
    e = run.error
    pos = np.hypot(e["pos_n"][0], e["pos_e"][0])
    vel = np.hypot(e["vel_n"][0], e["vel_e"][0])
    att = np.sqrt(e["att_n"][0] ** 2 + e["att_e"][0] ** 2 + e["att_d"][0] ** 2)
    return pos, vel, att


# Perfect-IMU runs, one ship, CPU, 1450 s, the scenario's own algorithm (two-sample) and vertical
# channel (truth): the algorithm's own share of the error. Measured final values (horizontal
# position m, horizontal velocity m/s, attitude rad), asserted with a 10x margin:
#   seed-paper 2.12e-2 m, 2.22e-5 m/s, 4.10e-9 rad  (the paper's straight line due east, 10 m/s +
#       1.5 m/s^2 to
#              2185 m/s, eq. 2's sway on the attitude: the two-sample truncation, O(T^2) (see the dt
# test below),
#              equal to its closed-loop theory in tests/test_floors.py)
#   seed-paper-eq4-literal 5.07e-2 m, 7.55e-5 m/s, 8.69e-9 rad  (eq. 4 literal: the track swings
#       with the hull,
#              +-1.1 km climbs and dives at up to 46 g, which adds the O(T^2) of the mid-interval
# extrapolation
#              and of the trapezoid to the same truncation)
#   moored     0.0 m, 1.07e-10 m/s, 3.47e-13 rad     (the nav latitude/longitude never move: with no
#       true horizontal
#              velocity, a velocity error below ~1.8e-7 m/s moves the latitude by less than half an
# ulp per 2 ms
#              update, so the position error reads exactly 0; the 1e-10 m/s would be ~1e-7 m of
# position)
#   cruise     6.90e-6 m, 2.87e-8 m/s, 1.80e-11 rad
FLOORS = {
    "seed-paper": (0.22, 2.3e-4, 4.2e-8),
    "seed-paper-eq4-literal": (0.51, 7.6e-4, 8.7e-8),
    "moored": (1e-6, 1.1e-9, 3.5e-12),
    "cruise-moderate-sea": (6.9e-5, 2.9e-7, 1.8e-10),
}


@pytest.mark.parametrize("name", list(FLOORS))
def test_error_free_floor(name, tmp_path):
    sc = load_scenario(SCENARIOS / f"{name}.toml", ships=1, duration=1450)
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", perfect_imu=True, progress=False))
    pos, vel, att = final_errors(run)
    floor_pos, floor_vel, floor_att = FLOORS[name]
    assert run.t[-1] == 1450.0
    assert pos[-1] < floor_pos and vel[-1] < floor_vel and att[-1] < floor_att, (
        pos[-1],
        vel[-1],
        att[-1],
    )
    # vertical channel "truth": no vertical error at all
    assert np.all(run.error["vel_d"][0] == 0.0) and np.all(run.error["pos_d"][0] == 0.0)


# The seed floors are the two-sample algorithm's truncation error, not a defect: over 300 s, halving
# dt divides the position, velocity and attitude errors by 4 (measured 4.00, 4.00, 3.99 on the
# straight seed case, 4.00, 4.01, 3.98 on the literal one; O(T^2) as the omitted 1/6 dtheta x
# (dtheta x dv) term predicts), and the high-order algorithm, which carries that term and integrates
# the navigation frame by Simpson's rule, is far lower at 2 ms (measured 5e5x, 2.6e6x, 2.7e4x on the
# straight case; tests/test_floors.py has its own floors and order).
@pytest.mark.parametrize("name", ["seed-paper", "seed-paper-eq4-literal"])
def test_seed_floor_is_second_order_truncation(tmp_path, name):
    text = (SCENARIOS / f"{name}.toml").read_text()
    errors = {}
    for dt, algorithm in (("2 ms", "two-sample"), ("1 ms", "two-sample"), ("2 ms", "high-order")):
        src = text.replace('dt = "2 ms"', f'dt = "{dt}"').replace(
            'algorithm = "two-sample"', f'algorithm = "{algorithm}"'
        )
        sc = parse_scenario(src, f"{name}.toml", duration=300)
        assert (sc.dt, sc.algorithm) == (float(dt.split()[0]) * 1e-3, algorithm)
        run = load_run(
            run_fleet(
                sc,
                tmp_path / f"{algorithm}-{dt.replace(' ', '')}",
                device="cpu",
                perfect_imu=True,
                progress=False,
            )
        )
        errors[dt, algorithm] = np.array([x[-1] for x in final_errors(run)])
    ratio = errors["2 ms", "two-sample"] / errors["1 ms", "two-sample"]
    assert np.all((ratio > 3.7) & (ratio < 4.3)), ratio
    assert np.all(errors["2 ms", "high-order"] * 1e4 < errors["2 ms", "two-sample"])
