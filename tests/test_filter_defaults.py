"""The filter's defaults from a datasheet IMU (issue 23): the bias random walk the filter assumes
follows the configured Gauss-Markov bias instability, the NEES judges the filter against the world's
bias as it wanders (constant + Gauss-Markov + random walk), and `check` names the datasheet terms
the filter has no states for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from fleetins.engine import load_run
from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import parse_scenario
from fleetins.engine.scenario.estimator import bias_drift

GM_GNSS = """
[run]
duration = "400 s"
dt = "2 ms"
output_interval = "1 s"
vertical_channel = "truth"
[fleet]
ships = 10
seed = 78
[initial]
latitude = "55 deg"
longitude = "5 deg"
course = "45 deg"
speed = "16 kn"
[[motion.segment]]
kind = "straight"
duration = "150 s"
[[motion.segment]]
kind = "turn"
duration = "60 s"
turn = "90 deg"
[[motion.segment]]
kind = "straight"
duration = "190 s"
[oscillation]
roll = [ { amplitude = "4 deg", period = "10 s" } ]
pitch = [ { amplitude = "2 deg", period = "7 s" } ]
[imu.gyro]
bias_sigma = "0.1 deg/h"
bias_instability = "3 deg/h"
bias_correlation_time = "200 s"
noise = "0.15 deg/sqrt(h)"
[imu.accel]
bias_sigma = "0.1 mg"
bias_instability = "1 mg"
bias_correlation_time = "200 s"
noise = "0.06 m/s/sqrt(h)"
[initial_error]
attitude = ["0.1 deg", "0.1 deg", "1 deg"]
velocity = ["0.1 m/s", "0.1 m/s", "0 m/s"]
position = ["3 m", "3 m", "0 m"]
[[aiding]]
kind = "gnss"
rate = "1 Hz"
position_noise = "2 m"
velocity_noise = "0.05 m/s"
[filter]
rate = "10 Hz"
"""


def test_default_bias_drift_matches_the_gauss_markov_short_time_wander():
    """The Gauss-Markov increment over dt << tau has variance 2 sigma^2 dt / tau (from its
    autocovariance sigma^2 exp(-|t|/tau): Var[b(dt) - b(0)] = 2 sigma^2 (1 - exp(-dt/tau))), which
    a random walk of density q matches with q^2 = 2 sigma^2 / tau; the sensor's own rate random walk
    adds in variance."""
    sc = parse_scenario(GM_GNSS)
    sigma, tau = math.radians(3.0) / 3600.0, 200.0
    dt = 1e-3 * tau
    wander = 2.0 * sigma**2 * (1.0 - math.exp(-dt / tau))  # exact GM increment variance
    q = sc.filter.gyro_bias_drift[0]
    assert q**2 * dt == pytest.approx(wander, rel=1e-3)
    assert bias_drift(sc.gyro) == sc.filter.gyro_bias_drift
    explicit = parse_scenario(
        GM_GNSS.replace('rate = "10 Hz"', 'rate = "10 Hz"\ngyro_bias_drift = "0 deg/h/sqrt(h)"')
    )
    assert explicit.filter.gyro_bias_drift == (0.0, 0.0, 0.0)  # a written value wins


def test_fleet_nees_in_band_with_a_wandering_bias(tmp_path):
    """Gauss-Markov biases dominate the IMU (3 deg/h, 1 mg, tau 200 s): with the defaults the fleet
    NEES lies in (or, the random walk being the conservative model of a bounded Gauss-Markov bias
    over t > tau, below) its chi-square band, judged against the world's wandering bias. Measured
    on the same IMU with 12 ships over 600 s: fleet NEES median 226 with a zero drift, 44 with the
    drift but judged against the constant part of the bias only, 10.0 with both (band 9.5-17.1)."""
    sc = parse_scenario(GM_GNSS)
    run = load_run(run_fleet(sc, tmp_path / "r", device="cpu", progress=False))
    nees = np.asarray(run.consistency["nees"][...], float)
    t = np.asarray(run.t)
    dof, ships = 13, nees.shape[0]
    lo, hi = chi2.ppf([0.005, 0.995], dof * ships) / ships
    fleet = nees.mean(axis=0)[t >= 60.0]
    assert np.median(fleet) < hi, (np.median(fleet), lo, hi)
    assert np.mean(fleet > hi) < 0.05, np.mean(fleet > hi)


def test_check_names_the_terms_the_filter_has_no_states_for():
    tactical = GM_GNSS.replace("[imu.gyro]", '[imu]\ngrade = "tactical"\n[imu.gyro]')
    sc = parse_scenario(tactical)
    keys = [key for key, _ in sc.warnings]
    text = " ".join(message for _, message in sc.warnings)
    assert "imu" in keys
    for term in ("imu.gyro.misalignment", "imu.gyro.g_sensitivity", "imu.accel.misalignment"):
        assert term in text
    assert "imu" not in [key for key, _ in parse_scenario(GM_GNSS).warnings]
