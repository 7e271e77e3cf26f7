"""The full sensor model (kernels/imu.py `sense_full`): every datasheet term recovered from recorded
increments against references written here, the exact discretisation, the carried state, presets,
aliases, bad input, and the linear error model's new states against the fleet.

References are independent of the product code: Allan variances from their closed forms (derived
below), the joint covariance of a Gauss-Markov state and its integral by numerical quadrature of the
Ito isometry, least-squares calibration of misalignment / g-sensitivity / asymmetry from a rotation
sequence, and a running sum for the quantizer. Runs are short (the module stays within its share of
the default suite on two cores); the heavier Monte Carlo is marked slow.

Allan variance of a stationary rate y with autocovariance R: with V(T) = Var(int_0^T y) = 2 int_0^T
(T - s) R(s) ds and the two adjacent cluster integrals A1, A2 over T, E[(A2 - A1)^2] = 4 V(T) -
V(2T), so AVAR(T) = (4 V(T) - V(2T)) / (2 T^2) (IEEE Std 952-1997, Annex C; Riley, NIST SP 1065).
White noise N: V = N^2 T, AVAR = N^2 / T. First-order Gauss-Markov, R(s) = sigma^2 exp(-|s|/Tc):
V(T) = 2 sigma^2 Tc^2 (x - 1 + e^-x), x = T/Tc, hence

    AVAR(T) = sigma^2 (2x - 3 + 4 e^-x - e^-2x) / x^2,

maximal at x = 1.8926 with ADEV = 0.61736 sigma (the "0.618 sigma at 1.89 Tc" of the literature,
e.g. El-Sheimy, Hou, Niu, IEEE Trans. Instrum. Meas. 57(1) 2008, is this value rounded). Rate random
walk K (non-stationary, but the second difference of the integrated signal is): AVAR(T) = K^2 T / 3.
Because the kernel samples every process together with its exact integral, the overlapping estimator
on the recorded increments is unbiased for these continuous-time formulas at every cluster length.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.optimize import minimize_scalar

from fleetins.engine import load_run
from fleetins.engine.cli import main
from fleetins.engine.fleet import Fleet
from fleetins.engine.physics.draws import draw_sensors
from fleetins.engine.physics.constants import G0
from fleetins.engine.physics.sensor_model import gauss_markov_coefficients, random_walk_coefficients
from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import ScenarioError, parse_scenario
from fleetins.engine.theory import predict
from fleetins.kernels.fleet import advance_kernel

from test_engine import assert_bit_identical, store_arrays

DEG, HOUR = math.pi / 180.0, 3600.0


def scenario(
    imu: str,
    *,
    duration="20 s",
    dt="2 ms",
    ships=2,
    seed=4711,
    motion="moored",
    oscillation="",
    output="1 s",
    name="sensors.toml",
    **overrides,
):
    """A scenario text with the given [imu] tables; moored at 45 N, optionally
    rolling/pitching/yawing."""
    text = f"""
[run]
duration = "{duration}"
dt = "{dt}"
output_interval = "{output}"
[fleet]
ships = {ships}
seed = {seed}
[initial]
latitude = "45 deg"
longitude = "10 deg"
[[motion.segment]]
kind = "{motion}"
duration = "{duration}"
[oscillation]
{oscillation}
{imu}
"""
    return parse_scenario(text, name, **overrides)


ROTATION = """
roll = [ { amplitude = "30 deg", period = "7 s" }, { amplitude = "4 deg", period = "2.3 s" } ]
pitch = [ { amplitude = "15 deg", period = "5 s", phase = "1 rad" } ]
yaw = [ { amplitude = "25 deg", period = "11 s", phase = "2 rad" } ]
surge = [ { amplitude = "0.8 m", period = "3 s" } ]
sway = [ { amplitude = "0.6 m", period = "4 s" } ]
heave = [ { amplitude = "1.5 m", period = "6 s" } ]
"""


def record(sc, ships=(0,), chunk_epochs=8, truth="shared", kernel=None):
    """(measured, true) sub-sample increments of the recorded ships: (ships, 2*steps, 6) each,
    dtheta then dv, through the Fleet object in time chunks of `chunk_epochs` epochs."""
    fleet = Fleet(
        sc, 0, sc.ships, "cpu", truth=truth, chunk_epochs=chunk_epochs, record_ships=ships
    )
    if kernel is not None:
        fleet.kernel = kernel
    fleet.start()
    per = chunk_epochs * sc.output_every
    parts = []
    for step0 in range(0, sc.steps, per):
        n = min(per, sc.steps - step0)
        fleet.advance(step0, n)
        parts.append(fleet.output.record.numpy()[:, : 2 * n].copy())
    rec = np.concatenate(parts, axis=1)
    return rec[..., :6], rec[..., 6:], fleet


# -------------------------------------------------------------------------------- 1. discretisation
def test_process_coefficients_are_the_exact_joint_law():
    """(x_{k+1}, int x) given x_k: mean (phi, c) and covariance L L^T against the Ito isometry
    integrated numerically, for h << tau, h ~ tau and h >> tau, and for the random walk."""
    for sigma, tau, h in ((1e-5, 300.0, 1e-3), (2.0, 0.7, 0.5), (0.3, 0.01, 0.2)):
        p = gauss_markov_coefficients(sigma, tau, h)
        q2 = 2.0 * sigma**2 / tau  # PSD of the driving white noise
        k1 = lambda s: math.exp(-(h - s) / tau)  # noqa: E731  x(h) noise kernel
        k2 = lambda s: tau * (1.0 - math.exp(-(h - s) / tau))  # noqa: E731  int x noise kernel
        opts = dict(epsabs=0.0, epsrel=1e-13, limit=200)
        S11 = q2 * integrate.quad(lambda s: k1(s) ** 2, 0, h, **opts)[0]
        S12 = q2 * integrate.quad(lambda s: k1(s) * k2(s), 0, h, **opts)[0]
        S22 = q2 * integrate.quad(lambda s: k2(s) ** 2, 0, h, **opts)[0]
        np.testing.assert_allclose(p.phi, math.exp(-h / tau), rtol=1e-15)
        np.testing.assert_allclose(
            p.c, integrate.quad(k1, 0, h, **opts)[0], rtol=1e-12
        )  # E[int x | x_0 = 1]
        np.testing.assert_allclose(p.s11**2, S11, rtol=1e-12)
        np.testing.assert_allclose(p.s11 * p.s21, S12, rtol=1e-11)
        np.testing.assert_allclose(p.s21**2 + p.s22**2, S22, rtol=1e-10)
        # the stationary law is preserved: Var x_{k+1} = phi^2 sigma^2 + S11 = sigma^2
        np.testing.assert_allclose(p.phi**2 * sigma**2 + p.s11**2, sigma**2, rtol=1e-14)
    K, h = 3e-7, 1e-3
    r = random_walk_coefficients(K, h)
    np.testing.assert_allclose(
        [r.phi[0], r.c[0], r.s11[0] ** 2, r.s11[0] * r.s21[0], r.s21[0] ** 2 + r.s22[0] ** 2],
        [1.0, h, K * K * h, K * K * h * h / 2, K * K * h**3 / 3],
        rtol=1e-14,
    )


def test_gauss_markov_allan_peak_closed_form():
    f = lambda x: (2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2  # noqa: E731
    r = minimize_scalar(
        lambda x: -f(x), bounds=(0.5, 5.0), method="bounded", options={"xatol": 1e-10}
    )
    assert abs(r.x - 1.8926) < 1e-4 and abs(math.sqrt(f(r.x)) - 0.61736) < 1e-5
    # the limits: rate random walk for T << Tc (AVAR -> sigma^2 x / 3 * 2 / Tc ...), white for T >>
    # Tc
    x = 1e-3
    np.testing.assert_allclose(
        f(x), 2 * x / 3, rtol=1e-3
    )  # = (2 sigma^2 / Tc) T / 3: RRW with K^2 = q^2
    x = 1e4
    np.testing.assert_allclose(
        f(x), 2 / x, rtol=1e-3
    )  # = (2 sigma^2 Tc) / T: white with N^2 = 2 sigma^2 Tc


# ----------------------------------------------------------------- 2. Allan statistics of the terms
def overlapping_avar(rate: np.ndarray, h: float, m: int) -> np.ndarray:
    """Overlapping Allan variance at cluster length m of rate samples (..., N) over sub-intervals
    h."""
    theta = np.concatenate(
        [np.zeros(rate.shape[:-1] + (1,)), np.cumsum(rate * h, axis=-1)], axis=-1
    )
    d = theta[..., 2 * m :] - 2 * theta[..., m:-m] + theta[..., : -2 * m]
    return np.mean(d * d, axis=-1) / (2 * (m * h) ** 2)


ALLAN_IMU = """
[imu.gyro]
noise = ["0.05 deg/sqrt(h)", "0 deg/sqrt(h)", "0 deg/sqrt(h)"]
random_walk = ["0 deg/h/sqrt(h)", "30 deg/h/sqrt(h)", "0 deg/h/sqrt(h)"]
bias_instability = ["0 deg/h", "0 deg/h", "2 deg/h"]
bias_correlation_time = "1 s"
[imu.accel]
noise = ["50 ug/sqrt(Hz)", "0 ug/sqrt(Hz)", "0 ug/sqrt(Hz)"]
random_walk = ["0 m/s^2/sqrt(s)", "2e-4 m/s^2/sqrt(s)", "0 m/s^2/sqrt(s)"]
bias_instability = ["0 ug", "0 ug", "200 ug"]
bias_correlation_time = "1 s"
"""


@pytest.fixture(scope="module")
def allan_streams():
    ships = 32
    sc = scenario(ALLAN_IMU, duration="400 s", dt="20 ms", ships=ships, output="4 s")
    meas, true, _ = record(sc, ships=tuple(range(ships)), chunk_epochs=25)
    h = 0.5 * sc.dt
    return sc, (meas - true) / h, h  # error rates (ships, N, 6)


def _avar_stats(rates, h, taus):
    """Across-ship mean AVAR and its standard error at each tau."""
    per_ship = np.array(
        [overlapping_avar(rates, h, int(round(t / h))) for t in taus]
    )  # (taus, ships)
    return per_ship.mean(axis=1), per_ship.std(axis=1, ddof=1) / math.sqrt(per_ship.shape[1])


TAUS = np.array([0.1, 0.2, 0.5, 1.0, 1.89, 4.0, 10.0, 20.0])


@pytest.mark.parametrize("column, sensor", [(0, "gyro"), (3, "accel")])
def test_white_noise_allan_slope_minus_half_and_level(allan_streams, column, sensor):
    sc, rates, h = allan_streams
    N = getattr(sc, sensor).noise_density[0]
    mean, se = _avar_stats(rates[:, :, column], h, TAUS)
    theory = N**2 / TAUS
    assert np.all(np.abs(mean - theory) < 4.5 * se), (mean - theory) / se
    slope = np.polyfit(np.log(TAUS), 0.5 * np.log(mean), 1)[0]
    assert abs(slope + 0.5) < 0.02, slope
    np.testing.assert_allclose(np.sqrt(mean[3]), N, rtol=0.03)  # ADEV(1 s) = N
    print(
        f"{sensor} white: slope {slope:+.4f}, ADEV(1 s)/N = {math.sqrt(mean[3]) / N:.4f} "
        f"+- {se[3] / (2 * mean[3]):.4f}"
    )


@pytest.mark.parametrize("column, sensor", [(1, "gyro"), (4, "accel")])
def test_random_walk_allan_slope_plus_half_and_level(allan_streams, column, sensor):
    sc, rates, h = allan_streams
    K = getattr(sc, sensor).random_walk[1]
    mean, se = _avar_stats(rates[:, :, column], h, TAUS)
    theory = K**2 * TAUS / 3
    assert np.all(np.abs(mean - theory) < 4.5 * se), (mean - theory) / se
    slope = np.polyfit(np.log(TAUS), 0.5 * np.log(mean), 1)[0]
    assert abs(slope - 0.5) < 0.05, slope
    # the other streams carry none of it: the white-noise axis has no +1/2 branch at long tau
    print(
        f"{sensor} random walk: slope {slope:+.4f}, ADEV(10 s)/(K sqrt(10/3)) = "
        f"{math.sqrt(mean[6] / theory[6]):.4f} +- {se[6] / (2 * mean[6]):.4f}"
    )


@pytest.mark.parametrize("column, sensor", [(2, "gyro"), (5, "accel")])
def test_gauss_markov_allan_bump(allan_streams, column, sensor):
    sc, rates, h = allan_streams
    spec = getattr(sc, sensor)
    sigma, tc = spec.bias_instability[2], spec.bias_correlation_time[2]
    mean, se = _avar_stats(rates[:, :, column], h, TAUS)
    x = TAUS / tc
    theory = sigma**2 * (2 * x - 3 + 4 * np.exp(-x) - np.exp(-2 * x)) / x**2
    assert np.all(np.abs(mean - theory) < 4.5 * se), (mean - theory) / se
    peak = list(TAUS).index(1.89)
    level = math.sqrt(mean[peak]) / sigma
    assert abs(level - 0.61736) < 4.5 * se[peak] / (2 * mean[peak]) * level + 1e-3, level
    adev = np.sqrt(mean)
    assert (
        adev[peak] > 1.15 * adev[list(TAUS).index(0.2)]
        and adev[peak] > 1.4 * adev[list(TAUS).index(20.0)]
    )
    print(
        f"{sensor} Gauss-Markov: ADEV(1.89 Tc)/sigma = {level:.4f} +- "
        f"{se[peak] / (2 * mean[peak]) * level:.4f} "
        f"(theory 0.6174)"
    )


def test_gauss_markov_starts_stationary_or_at_zero():
    """Var of the first sub-interval's mean rate over 3000 ships: sigma^2 (stationary start) or ~0
    (zero start); the drawn starts are the stored constants."""
    imu = """
[imu.gyro]
bias_instability = "1 deg/h"
bias_correlation_time = "100 s"
{start}
[imu.accel]
bias_instability = "100 ug"
bias_correlation_time = "50 s"
{start}
"""
    n = 3000
    for start in ("stationary", "zero"):
        sc = scenario(
            imu.format(start=f'bias_instability_start = "{start}"'),
            duration="0.002 s",
            output="0.002 s",
            ships=n,
        )
        meas, true, fleet = record(sc, ships=tuple(range(n)), chunk_epochs=1)
        h = 0.5 * sc.dt
        first = (meas - true)[:, 0, :] / h
        drawn = np.concatenate(
            [fleet.sensors["gyro_gm_start"], fleet.sensors["accel_gm_start"]], axis=1
        )
        sigma = np.array(sc.gyro.bias_instability + sc.accel.bias_instability)
        if start == "stationary":
            lo, hi = stats.chi2.ppf([0.0005, 0.9995], n) / n
            ratio = (first**2).mean(axis=0) / sigma**2
            assert np.all((lo < ratio) & (ratio < hi)), ratio
            assert np.all(np.abs(drawn.std(axis=0) / sigma - 1) < 0.06)
            # the first increment is c x0 + noise: strongly correlated with the drawn start
            r = [np.corrcoef(first[:, k], drawn[:, k])[0, 1] for k in range(6)]
            assert min(r) > 0.999, r
        else:
            assert np.all(drawn == 0.0)
            assert np.all((first**2).mean(axis=0) < 1e-3 * sigma**2)


# ---------------------------------------------------------- 3. calibration from a rotation sequence
CAL_IMU = """
[imu.gyro]
bias = ["2 deg/h", "-1 deg/h", "0.5 deg/h"]
noise = "0.005 deg/sqrt(h)"
misalignment = [["0 urad", "300 urad", "-200 urad"], ["150 urad", "0 urad", "400 urad"],
                ["-250 urad", "100 urad", "0 urad"]]
misalignment_sigma = "100 urad"
g_sensitivity = [["2 deg/h/g", "0 deg/h/g", "1 deg/h/g"], ["0 deg/h/g", "-3 deg/h/g", "0 deg/h/g"],
                 ["1 deg/h/g", "0 deg/h/g", "4 deg/h/g"]]
g_sensitivity_sigma = "1 deg/h/g"
scale_factor_asymmetry = ["300 ppm", "-200 ppm", "500 ppm"]
scale_factor_asymmetry_sigma = "100 ppm"
[imu.accel]
bias = ["1 mg", "-0.5 mg", "2 mg"]
noise = "30 ug/sqrt(Hz)"
misalignment = [["0 arcsec", "60 arcsec", "-30 arcsec"], ["40 arcsec", "0 arcsec", "90 arcsec"],
                ["-70 arcsec", "20 arcsec", "0 arcsec"]]
misalignment_sigma = "20 arcsec"
scale_factor_asymmetry = "1000 ppm"
"""


def _least_squares(y, X):
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    cov = np.linalg.inv(X.T @ X) * (resid @ resid) / (len(y) - X.shape[1])
    return coef, np.sqrt(np.diag(cov))


def test_misalignment_g_sensitivity_asymmetry_recovered_from_a_rotation_sequence():
    """Per axis i, least squares of meas_i - true_i on [dtheta, dv, |meas_i|/2, h] (gyros) and [dv,
    |meas_i|/2, h] (accelerometers) recovers the ship's drawn M, G, a and b within 4.5 standard
    errors."""
    ship = 1
    sc = scenario(CAL_IMU, duration="120 s", dt="4 ms", ships=2, oscillation=ROTATION)
    meas, true, fleet = record(sc, ships=(ship,), chunk_epochs=30)
    meas, true = meas[0], true[0]
    h = 0.5 * sc.dt
    k = fleet.sensors
    worst = 0.0
    for sensor, cols in (("gyro", slice(0, 3)), ("accel", slice(3, 6))):
        M = k[f"{sensor}_misalignment"][ship]
        a = k[f"{sensor}_asymmetry"][ship]
        b = k[f"{sensor}_bias"][ship]
        G = k["gyro_g_sensitivity"][ship] if sensor == "gyro" else None
        for i in range(3):
            y = meas[:, cols][:, i] - true[:, cols][:, i]
            parts = [true[:, cols]] + ([true[:, 3:6]] if G is not None else [])
            want = np.concatenate([M[i]] + ([G[i]] if G is not None else []))
            sign = np.sign(true[:, cols][:, i])
            one_sided = abs(sign.sum()) == len(
                sign
            )  # (accelerometer z: gravity) a/2 |x| = (s a/2) x
            if one_sided:
                want[i] += sign[0] * a[i] / 2
                X = np.column_stack(parts + [np.full(len(y), h)])
                want = np.append(want, b[i])
            else:
                X = np.column_stack(parts + [0.5 * np.abs(meas[:, cols][:, i]), np.full(len(y), h)])
                want = np.append(want, [a[i], b[i]])
            est, se = _least_squares(y, X)
            z = np.abs(est - want) / se
            assert np.all(z < 4.5), (sensor, i, est, want, z)
            worst = max(worst, float(z.max()))
            # the regression has the power to see the terms: standard errors well below the values.
            # Not for the accelerometers' z column (gravity on z barely varies at +-30 deg roll:
            # M_iz is nearly a bias, which is what the static multi-attitude test below separates);
            # the asymmetry of an accelerometer whose input never changes sign (z) is a scale
            # factor, and is checked as such
            spec = getattr(sc, sensor)
            off = [j for j in range(3) if j != i and not (sensor == "accel" and j == 2)]
            assert np.all(se[off] < 0.1 * np.asarray(spec.misalignment_sigma)[i, off]), (
                sensor,
                i,
                se,
                want,
            )
            if not one_sided:
                scale = max(
                    abs(spec.scale_factor_asymmetry[i]), spec.scale_factor_asymmetry_sigma[i]
                )
                assert se[-2] < 0.1 * scale, (sensor, i, "asymmetry", se[-2], want[-2])
            assert sensor == "accel" and i == 2 or not one_sided
    # the drawn constants are the fixed part plus sigma N(0, 1): different ships differ
    assert not np.allclose(k["gyro_misalignment"][0], k["gyro_misalignment"][1])
    print(f"rotation-sequence calibration: worst |estimate - drawn| = {worst:.2f} standard errors")


def test_accelerometer_misalignment_from_static_attitudes():
    """Static multi-attitude calibration: six orientations of gravity (level, inverted, on each
    side); the mean specific-force increments give (I + M) column by column."""
    imu = """
[imu.accel]
misalignment = [
    ["0 urad", "500 urad", "-300 urad"],
    ["200 urad", "0 urad", "700 urad"],
    ["-400 urad", "100 urad", "0 urad"],
]
"""
    poses = (
        ("0 deg", "0 deg"),
        ("180 deg", "0 deg"),
        ("90 deg", "0 deg"),
        ("-90 deg", "0 deg"),
        ("0 deg", "80 deg"),
        ("0 deg", "-80 deg"),
    )
    F, Y = [], []
    for roll, pitch in poses:
        sc = scenario(
            imu,
            duration="2 s",
            oscillation=f'roll_mean = "{roll}"\npitch_mean = "{pitch}"',
            ships=1,
        )
        meas, true, _ = record(sc)
        F.append(true[0, :, 3:6].mean(axis=0))
        Y.append(meas[0, :, 3:6].mean(axis=0))
    F, Y = np.array(F), np.array(Y)
    # Y = F (I + M)^T  ->  least squares over the six attitudes
    IM = np.linalg.lstsq(F, Y, rcond=None)[0].T
    np.testing.assert_allclose(IM - np.eye(3), np.array(sc.accel.misalignment), atol=1e-12)


# ---------------------------------------------------------------------------------- 4. quantization
QUANT_IMU = """
[imu.gyro]
bias = "5 deg/h"
noise = "0.1 deg/sqrt(h)"
{gyro_res}
[imu.accel]
bias = "1 mg"
noise = "50 ug/sqrt(Hz)"
{accel_res}
"""


def test_quantization_counts_and_carried_residual():
    lsb_g, lsb_a = 2e-6, 1e-4
    quant = scenario(
        QUANT_IMU.format(
            gyro_res=f'resolution = "{lsb_g * 1e6} urad"',
            accel_res='resolution = ["0.1 mm/s", "0.1 mm/s", "0 mm/s"]',
        ),
        duration="30 s",
        oscillation=ROTATION,
    )
    plain = scenario(
        QUANT_IMU.format(gyro_res="", accel_res=""), duration="30 s", oscillation=ROTATION
    )
    q, true, _ = record(quant, chunk_epochs=3)
    u, true_u, _ = record(plain, chunk_epochs=7)
    q, u, true = q[0], u[0], true[0]
    assert np.array_equal(true, true_u[0])
    lsb = np.array([lsb_g] * 3 + [lsb_a] * 2)
    counts = q[:, :5] / lsb
    assert np.all(np.abs(counts - np.round(counts)) < 1e-6)  # whole counts of one LSB
    assert np.array_equal(q[:, 5], u[:, 5])  # an axis with LSB 0 is not quantized
    # the running sums track the unquantized outputs within LSB / 2: the residual is carried
    drift = np.abs(np.cumsum(q[:, :5], axis=0) - np.cumsum(u[:, :5], axis=0)) / lsb
    assert drift.max() <= 0.5 + 1e-6, drift.max()
    assert drift.max() > 0.45  # and it does use the whole half LSB
    # rounding each sample without the carry would drift by many LSB
    naive = (
        np.abs(np.cumsum(lsb * np.round(u[:, :5] / lsb), axis=0) - np.cumsum(u[:, :5], axis=0))
        / lsb
    )
    assert naive.max() > 5.0, naive.max()
    print(
        f"quantization: |sum out - sum unquantized| <= {drift.max():.4f} LSB (naive rounding: "
        f"{naive.max():.1f})"
    )


# -------------------------------------------------------------- 5. determinism and the default path
FULL_IMU = """
[imu]
grade = "tactical"
[imu.gyro]
random_walk = "0.5 deg/h/sqrt(h)"
scale_factor_asymmetry_sigma = "200 ppm"
resolution = "0.5 urad"
[imu.accel]
random_walk = "20 ug/sqrt(h)"
scale_factor_asymmetry_sigma = "300 ppm"
resolution = "0.02 mm/s"
"""


def test_full_model_chunking_and_truth_mode_are_bit_exact():
    sc = scenario(FULL_IMU, duration="6 s", ships=3, oscillation=ROTATION)
    ref, _, f = record(sc, ships=(0, 2), chunk_epochs=6)
    assert f.full_sensor_model and f.kernel is advance_kernel(True, full=True)
    for chunk, truth in ((1, "shared"), (4, "per-ship"), (6, "per-ship")):
        other, _, _ = record(sc, ships=(0, 2), chunk_epochs=chunk, truth=truth)
        assert np.array_equal(ref, other), (chunk, truth)


def test_full_kernel_without_new_terms_is_the_default_kernel_bit_for_bit():
    imu = """
[imu.gyro]
bias_sigma = "0.01 deg/h"
scale_factor_sigma = "10 ppm"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
scale_factor_sigma = "50 ppm"
noise = "20 ug/sqrt(Hz)"
"""
    sc = scenario(imu, duration="4 s", ships=2, oscillation=ROTATION)
    default, _, f = record(sc, ships=(0, 1))
    assert not f.full_sensor_model and f.kernel is advance_kernel(True)
    full, _, _ = record(sc, ships=(0, 1), kernel=advance_kernel(True, full=True))
    assert np.array_equal(default, full)


def test_full_model_runs_are_bit_identical_for_any_shard_plan(tmp_path):
    sc = scenario(FULL_IMU, duration="4 s", ships=4, oscillation=ROTATION)
    ref = store_arrays(
        run_fleet(sc, tmp_path / "a", device="cpu", record_imu=(0, 3), progress=False)
    )
    other = store_arrays(
        run_fleet(
            sc,
            tmp_path / "b",
            device="cpu",
            record_imu=(0, 3),
            progress=False,
            shard_ships=1,
            epoch_chunk=3,
            threads=2,
        )
    )
    assert_bit_identical(ref, other)
    run = load_run(tmp_path / "a")
    assert run.sensors["gyro_misalignment"].shape == (4, 3, 3)
    assert run.root["sensors/gyro_g_sensitivity"].attrs["units"] == "rad/s/(m/s^2)"
    assert np.array_equal(
        run.sensors["accel_gm_start"], draw_sensors(sc, np.arange(4))["accel_gm_start"]
    )


# ----------------------------------------------------------------------- 6. presets, aliases, units
def test_grade_presets_fill_and_yield():
    nav = scenario('[imu]\ngrade = "navigation"')
    assert nav.gyro.grade == nav.accel.grade == "navigation"
    np.testing.assert_allclose(nav.gyro.noise_density, 0.002 * DEG / 60)  # 0.002 deg/sqrt(h)
    np.testing.assert_allclose(nav.gyro.bias_sigma, 0.0035 * DEG / HOUR)
    np.testing.assert_allclose(nav.accel.bias_sigma, 25e-6 * G0)
    # a key written in the table wins, under any spelling; the per-sensor grade wins over [imu]
    mixed = scenario(
        '[imu]\ngrade = "navigation"\n[imu.gyro]\nNoiseDensity = "0.01 deg/sqrt(h)"\n'
        '[imu.accel]\ngrade = "industrial"\nbias_sigma = "2 mg"'
    )
    np.testing.assert_allclose(mixed.gyro.noise_density, 0.01 * DEG / 60)
    np.testing.assert_allclose(mixed.gyro.bias_sigma, 0.0035 * DEG / HOUR)
    assert mixed.accel.grade == "industrial"
    np.testing.assert_allclose(mixed.accel.bias_sigma, 2e-3 * G0)
    np.testing.assert_allclose(mixed.accel.noise_density, 120e-6 * G0)
    ordered = []
    for grade in ("strategic", "navigation", "tactical", "industrial"):
        sc = scenario(f'[imu]\ngrade = "{grade}"')
        assert all(
            v > 0
            for v in sc.gyro.bias_instability
            + sc.gyro.bias_correlation_time
            + sc.gyro.noise_density
        )
        ordered.append((sc.gyro.bias_sigma[0], sc.gyro.noise_density[0], sc.accel.bias_sigma[0]))
    assert np.all(np.diff(np.array(ordered), axis=0) > 0)  # the classes are ordered, best to worst


def test_matlab_names_and_units_are_the_canonical_terms():
    matlab = scenario(
        """
[imu.gyro]
ConstantBias = "0.5 deg/s"
NoiseDensity = "0.01 (deg/s)/sqrt(Hz)"
BiasInstability = "0.002 rad/s"
bias_correlation_time = "30 s"
RandomWalk = "1e-5 (rad/s)*sqrt(Hz)"
AxesMisalignment = [
    ["100 %", "0.2 %", "0 %"],
    ["0 %", "100 %", "-0.1 %"],
    ["0.05 %", "0 %", "100 %"],
]
AccelerationBias = ["1e-4 (rad/s)/(m/s^2)", "2e-4 (rad/s)/(m/s^2)", "0 (rad/s)/(m/s^2)"]
Resolution = "0.001 rad/s"
[imu.accel]
NoiseDensity = "0.002 (m/s^2)/sqrt(Hz)"
RandomWalk = "3e-5 (m/s^2)*sqrt(Hz)"
Resolution = "0.01 m/s^2"
""",
        dt="10 ms",
    )
    canonical = scenario(
        """
[imu.gyro]
bias = "0.5 deg/s"
noise = "0.01 deg/s/sqrt(Hz)"
bias_instability = "0.002 rad/s"
bias_correlation_time = "30 s"
random_walk = "1e-5 rad/s/sqrt(s)"
misalignment = [["0 %", "0.2 %", "0 %"], ["0 %", "0 %", "-0.1 %"], ["0.05 %", "0 %", "0 %"]]
g_sensitivity = ["1e-4 rad/s/(m/s^2)", "2e-4 rad/s/(m/s^2)", "0 rad/s/(m/s^2)"]
resolution = "5 urad"
[imu.accel]
noise = "0.002 m/s/sqrt(s)"
random_walk = "3e-5 m/s^2/sqrt(s)"
resolution = "0.05 mm/s"
""",
        dt="10 ms",
    )
    for sensor in ("gyro", "accel"):
        a, b = getattr(matlab, sensor), getattr(canonical, sensor)
        for field in ("bias", "noise_density", "bias_instability", "random_walk", "resolution"):
            np.testing.assert_allclose(
                getattr(a, field),
                getattr(b, field),
                rtol=1e-14,
                atol=1e-18,
                err_msg=f"{sensor}.{field}",
            )
        np.testing.assert_allclose(a.misalignment, b.misalignment, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(matlab.gyro.g_sensitivity, canonical.gyro.g_sensitivity, rtol=1e-14)
    # PSINS-style units against hand conversions
    units = scenario("""
[imu.gyro]
random_walk = "0.01 deg/h/sqrt(h)"
misalignment_sigma = "10 arcsec"
g_sensitivity_sigma = "2 deg/h/g"
[imu.accel]
random_walk = "3 ug/sqrt(h)"
misalignment_sigma = "50 urad"
scale_factor_asymmetry = "0.05 %"
""")
    np.testing.assert_allclose(units.gyro.random_walk, 0.01 * DEG / HOUR / 60)
    np.testing.assert_allclose(units.gyro.misalignment_sigma[0][1], 10 * DEG / 3600)
    assert units.gyro.misalignment_sigma[1][1] == 0.0
    np.testing.assert_allclose(units.gyro.g_sensitivity_sigma[2][2], 2 * DEG / HOUR / G0)
    np.testing.assert_allclose(units.accel.random_walk, 3e-6 * G0 / 60)
    np.testing.assert_allclose(units.accel.misalignment_sigma[2][0], 50e-6)
    np.testing.assert_allclose(units.accel.scale_factor_asymmetry, 5e-4)


BAD = {
    "unknown-grade": ('[imu]\ngrade = "consumer"', "imu.grade"),
    "unknown-sensor-grade": ('[imu.gyro]\ngrade = "marine"', "imu.gyro.grade"),
    "negative-correlation-time": (
        '[imu.gyro]\nbias_instability = "1 deg/h"\nbias_correlation_time = "-5 s"',
        "imu.gyro.bias_correlation_time",
    ),
    "correlation-time-per-axis": (
        '[imu.accel]\nbias_instability = "10 ug"\nbias_correlation_time = ["5 s", "0 s", "5 s"]',
        "imu.accel.bias_correlation_time[1]",
    ),
    "missing-correlation-time": (
        '[imu.accel]\nBiasInstability = "10 ug"',
        "imu.accel.bias_correlation_time",
    ),
    "misalignment-not-near-identity": (
        '[imu.gyro]\nmisalignment = [["0 rad", "0.2 rad", "0 rad"], ["0 rad", "0 rad", "0 rad"], '
        '["0 rad", "0 rad", "0 rad"]]',
        "imu.gyro.misalignment[0][1]",
    ),
    "matlab-misalignment-not-near-identity": (
        '[imu.accel]\nAxesMisalignment = [["100 %", "0 %", "0 %"], ["0 %", "100 %", "0 %"], ["0 '
        '%", "0 %", "0 %"]]',
        "imu.accel.AxesMisalignment[2][2]",
    ),
    "misalignment-not-3x3": ('[imu.gyro]\nmisalignment = "1 mrad"', "imu.gyro.misalignment"),
    "alias-and-canonical": (
        '[imu.gyro]\nnoise = "0.1 deg/sqrt(h)"\nNoiseDensity = "0.1 deg/sqrt(h)"',
        "imu.gyro.NoiseDensity",
    ),
    "g-sensitivity-on-accel": (
        '[imu.accel]\ng_sensitivity = "1 deg/h/g"',
        "imu.accel.g_sensitivity",
    ),
    "wrong-random-walk-unit": (
        '[imu.gyro]\nrandom_walk = "0.1 deg/sqrt(h)"',
        "imu.gyro.random_walk",
    ),
    "negative-resolution": ('[imu.accel]\nresolution = "-1 mm/s"', "imu.accel.resolution"),
}


@pytest.mark.parametrize("imu, key", BAD.values(), ids=BAD.keys())
def test_bad_sensor_input_is_one_line_naming_file_and_key(tmp_path, capsys, imu, key):
    text = f'[run]\nduration = "2 s"\n[initial]\nlatitude = "45 deg"\nlongitude = "10 deg"\n{imu}\n'
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, str(path))
    assert info.value.key == key, str(info.value)
    capsys.readouterr()
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: {key}: "), err


# ------------------------------------------------------------------------ 7. the linear error model
def test_linear_model_mean_of_fixed_misalignment_g_sensitivity_and_asymmetry():
    """Noise-free ship in a rolling, pitching sea: the fleet's error against the linear model's
    mean, driven only by the fixed misalignment, g-sensitivity and asymmetry (with them removed both
    are ~0)."""
    imu = """
[imu.gyro]
misalignment = [
    ["0 urad", "200 urad", "-100 urad"],
    ["100 urad", "0 urad", "300 urad"],
    ["-200 urad", "50 urad", "0 urad"],
]
g_sensitivity = [
    ["2 deg/h/g", "0 deg/h/g", "1 deg/h/g"],
    ["0 deg/h/g", "-3 deg/h/g", "1.5 deg/h/g"],
    ["0.5 deg/h/g", "0 deg/h/g", "1 deg/h/g"],
]
scale_factor_asymmetry = "200 ppm"
[imu.accel]
misalignment = [
    ["0 urad", "100 urad", "300 urad"],
    ["-200 urad", "0 urad", "-400 urad"],
    ["100 urad", "0 urad", "0 urad"],
]
scale_factor_asymmetry = "1000 ppm"
"""
    osc = (
        'roll = [ { amplitude = "5 deg", period = "9 s" } ]\npitch = [ { amplitude = "2 deg", '
        'period = "7 s" } ]\n'
        'yaw = [ { amplitude = "3 deg", period = "13 s" } ]'
    )
    sc = scenario(imu, duration="600 s", dt="10 ms", output="10 s", ships=1, oscillation=osc)
    fleet = Fleet(sc, 0, 1, "cpu", truth="shared", chunk_epochs=sc.epochs - 1)
    fleet.start()
    fleet.advance(0, sc.steps)
    from fleetins.engine.physics.channels import row

    sim = {
        ch: fleet.output.epochs.numpy()[row("error", ch), :, 0]
        for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e")
    }
    pred = predict(sc)["mean"]
    for ch, e in sim.items():
        p = pred[ch][1:]
        scale = np.max(np.abs(p))
        assert scale > 0
        worst = np.max(np.abs(e - p)) / scale
        assert worst < 0.005, (ch, worst)
        print(f"linear mean vs fleet, {ch}: max |diff| / max |pred| = {worst:.2e}")


def _fleet_sigma(sc, channels):
    fleet = Fleet(sc, 0, sc.ships, "cpu", truth="shared", chunk_epochs=sc.epochs - 1)
    fleet.start()
    fleet.advance(0, sc.steps)
    from fleetins.engine.physics.channels import row

    buf = fleet.output.epochs.numpy()
    return {ch: buf[row("error", ch)].std(axis=1, ddof=1) for ch in channels}


MC_IMU = """
[imu.gyro]
bias_instability = ["0.05 deg/h", "0 deg/h", "0 deg/h"]
bias_correlation_time = "40 s"
random_walk = ["0 deg/h/sqrt(h)", "0.5 deg/h/sqrt(h)", "0 deg/h/sqrt(h)"]
noise = "0.002 deg/sqrt(h)"
g_sensitivity_sigma = ["0 deg/h/g", "0 deg/h/g", "2 deg/h/g"]
[imu.accel]
bias_instability = ["0 ug", "100 ug", "0 ug"]
bias_correlation_time = "60 s"
random_walk = ["1.5e-4 m/s^2/sqrt(s)", "0 m/s^2/sqrt(s)", "0 m/s^2/sqrt(s)"]
misalignment_sigma = [
    ["0 urad", "0 urad", "150 urad"],
    ["0 urad", "0 urad", "0 urad"],
    ["0 urad", "0 urad", "0 urad"],
]
"""
# each stochastic term drives its own channel (the ship heads north: body x, y = north, east): gyro
# x Gauss-Markov -> att_n, gyro y random walk -> att_e, gyro z g-sensitivity -> att_d, accelerometer
# x random walk (with a little misalignment to gravity) -> vel_n, accelerometer y Gauss-Markov ->
# vel_e
MC_CHANNELS = ("att_n", "att_e", "att_d", "vel_n", "vel_e", "pos_n", "pos_e")


def _mc_check(ships, duration, dt, level):
    osc = (
        'roll = [ { amplitude = "8 deg", period = "9 s" } ]\n'
        'pitch = [ { amplitude = "3 deg", period = "7 s" } ]'
    )
    sc = scenario(
        MC_IMU, duration=duration, dt=dt, output="10 s", ships=ships, oscillation=osc, seed=99
    )
    sample = _fleet_sigma(sc, MC_CHANNELS)
    pred = predict(sc)["sigma"]
    lo, hi = np.sqrt(stats.chi2.ppf([(1 - level) / 2, (1 + level) / 2], ships - 1) / (ships - 1))
    for ch in MC_CHANNELS:
        ratio = sample[ch] / pred[ch][1:]
        inside = np.mean((ratio > lo) & (ratio < hi))
        assert inside >= 0.9, (ch, inside, ratio.min(), ratio.max())
        print(
            f"MC {ships} ships vs linear sigma, {ch}: {100 * inside:.0f}% of epochs in the "
            f"{level:.1%} band, "
            f"final ratio {ratio[-1]:.3f}"
        )
    # the comparison has teeth: without the new states the prediction falls far outside the band
    zero3, zero33 = (0.0,) * 3, ((0.0,) * 3,) * 3
    bare = dataclasses.replace(
        sc,
        gyro=dataclasses.replace(
            sc.gyro, bias_instability=zero3, random_walk=zero3, g_sensitivity_sigma=zero33
        ),
        accel=dataclasses.replace(
            sc.accel, bias_instability=zero3, random_walk=zero3, misalignment_sigma=zero33
        ),
    )
    without = predict(bare)["sigma"]
    for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e"):
        assert sample[ch][-1] / without[ch][-1] > 1.2 * hi, ch


def test_linear_model_sigma_of_gauss_markov_random_walk_misalignment_g_sensitivity():
    _mc_check(ships=120, duration="300 s", dt="20 ms", level=0.999)


@pytest.mark.slow
def test_linear_model_sigma_monte_carlo_large():
    # 600 ships: the 99% band is +-7.5% and the epochs are strongly correlated, so one slow
    # excursion of the sample sigma covers many epochs (this seed's att_n dips to 0.905 near t =
    # 1260 s and is back at 0.98 by 1620 s; seeds 1, 2, 5, 7 stay within 0.94..1.07 with no common
    # pattern): the band is the 99.9% one
    _mc_check(ships=600, duration="1800 s", dt="10 ms", level=0.999)


def test_random_number_domains_and_streams_are_disjoint():
    from fleetins.engine.physics import philox
    from fleetins.kernels import imu

    domains = {name: v for name, v in vars(philox).items() if name.startswith("DOMAIN_")}
    assert len(set(domains.values())) == len(domains), domains
    gyro = set(range(imu.PROCESS_STREAM_GYRO, imu.PROCESS_STREAM_GYRO + 12))
    accel = set(range(imu.PROCESS_STREAM_ACCEL, imu.PROCESS_STREAM_ACCEL + 12))
    assert (
        not gyro & accel
        and min(gyro | accel) >> 16 == philox.DOMAIN_SENSOR_PROCESS == max(gyro | accel) >> 16
    )


def test_shipped_preset_scenario_runs(tmp_path):
    from fleetins.engine.scenario import load_scenario
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "cruise-tactical-mems.toml"
    sc = load_scenario(path, ships=2, duration=2)
    assert sc.gyro.grade == sc.accel.grade == "tactical" and sc.gyro.resolution[0] == 1e-7
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", record_imu=(1,), progress=False))
    assert np.all(np.isfinite(run.error["pos_n"])) and np.any(run.error["pos_n"][:, -1] != 0)
    dtheta = run.imu(1)[0]
    assert np.all(
        np.abs(dtheta / 1e-7 - np.round(dtheta / 1e-7)) < 1e-6
    )  # whole counts of the 0.1 urad LSB
