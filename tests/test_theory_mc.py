"""Monte Carlo against the linear SINS error theory: a moored fleet with random-constant biases and
white noise.

The fused kernels and the covariance propagator share no code (Warp mechanization vs numpy phi-angle
model), so agreement of the fleet's sample sigma with the predicted sigma, within the chi-square
band of the fleet size, checks both."""

import numpy as np
import pytest

from fleetins.engine import load_run, runner
from fleetins.engine.scenario import parse_scenario
from fleetins.reports.theory import chi2_band
from fleetins.reports.validation import predicted, sample_sigma

MOORED = """
[run]
name = "moored-mc"
duration = "300 s"
dt = "2 ms"
output_interval = "5 s"
vertical_channel = "truth"
[fleet]
ships = 400
seed = 4242
[initial]
latitude = "36 deg"
longitude = "120 deg"
course = "270 deg"
[motion]
[[motion.segment]]
kind = "moored"
duration = "300 s"
[oscillation]
roll  = [ { amplitude = "1.5 deg", period = "9 s", phase = "0.3 rad" } ]
pitch = [ { amplitude = "0.5 deg", period = "7 s", phase = "1.1 rad" } ]
heave = [ { amplitude = "0.2 m", period = "8 s" } ]
[imu.gyro]
bias_sigma = "0.01 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
noise = "20 ug/sqrt(Hz)"
"""
CHECKED = ("att_n", "att_e", "att_d", "vel_n", "vel_e", "pos_n", "pos_e")


@pytest.fixture(scope="module")
def moored_run(tmp_path_factory):
    sc = parse_scenario(MOORED, "moored-mc.toml")
    out = tmp_path_factory.mktemp("mc") / "run"
    runner.run_fleet(sc, out, device="cpu", progress=False, record_imu=(0,))
    return load_run(out)


def test_final_sample_sigma_inside_chi2_band(moored_run):
    pred = predicted(moored_run)
    assert pred is not None
    sample = sample_sigma(moored_run)
    n = moored_run.ships
    for ch in CHECKED:
        lo, hi = chi2_band(n, pred["sigma"][ch][-1:], level=0.99)
        s = sample[ch][-1]
        assert lo[0] <= s <= hi[0], f"{ch}: sample {s:.4g} outside [{lo[0]:.4g}, {hi[0]:.4g}]"


def test_sigma_history_follows_theory(moored_run):
    """Over the whole run (t > 20 s), at least 90% of the epochs lie inside the 99% band per channel
    (epochs are correlated, so this is a loose but honest check of the shape, not only the end
    point)."""
    pred = predicted(moored_run)
    sample = sample_sigma(moored_run)
    t = moored_run.t
    late = t > 20.0
    for ch in CHECKED:
        lo, hi = chi2_band(moored_run.ships, pred["sigma"][ch][late], level=0.99)
        inside = np.mean((sample[ch][late] >= lo) & (sample[ch][late] <= hi))
        assert inside >= 0.9, f"{ch}: only {inside:.0%} of epochs inside"


def test_allan_recovers_configured_noise_and_drawn_bias(moored_run):
    """Overlapping Allan deviation of ship 0's recorded sensor errors (measured minus true
    increments)."""
    from fleetins.reports.allan import noise_and_bias

    sc = moored_run.meta["scenario"]
    hs = 0.5 * moored_run.meta["dt"]
    for sensor, (meas, true) in (
        ("gyro", (moored_run.imu(0)[0], moored_run.imu(0, true=True)[0])),
        ("accel", (moored_run.imu(0)[1], moored_run.imu(0, true=True)[1])),
    ):
        est = noise_and_bias(meas - true, hs)
        density = np.asarray(sc[sensor]["noise_density"])
        bias = np.asarray(moored_run.sensors[f"{sensor}_bias"][0])
        assert np.all(np.abs(est["noise_density"] - density) <= 3 * est["noise_density_sigma"]), (
            sensor
        )
        assert np.all(np.abs(est["bias"] - bias) <= 3 * est["bias_sigma"]), sensor
