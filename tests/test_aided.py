"""Initial errors, aiding and the per-ship Kalman filter (kernels/filter.py) against independent references: the
linear SINS error model of engine/physics/linear_error.py (numpy, no code shared with the kernels) and chi-square
statistics of the fleet."""

import numpy as np
import pytest

from fleetins.engine.fleet import Fleet, truth_profile
from fleetins.engine.physics.channels import ERROR_CHANNELS, row
from fleetins.engine.physics.linear_error import propagate, sensors_from_scenario
from fleetins.engine.scenario import parse_scenario
from fleetins.engine.theory import initial_covariance
from fleetins.reports.theory import chi2_band

CRUISE = """
[run]
duration = "{duration}"
dt = "{dt}"
output_interval = "{output}"
vertical_channel = "{vertical}"
[fleet]
ships = {ships}
seed = 915
[initial]
latitude = "40 deg"
longitude = "10 deg"
course = "30 deg"
speed = "10 m/s"
[[motion.segment]]
kind = "straight"
duration = "{duration}"
[oscillation]
roll = [ {{ amplitude = "2 deg", period = "9 s" }} ]
pitch = [ {{ amplitude = "1 deg", period = "7 s" }} ]
{extra}
"""

INITIAL_ERROR = """
[initial_error]
attitude = ["1 arcmin", "1 arcmin", "10 arcmin"]
velocity = ["0.1 m/s", "0.1 m/s", "0.1 m/s"]
position = ["10 m", "10 m", "5 m"]
"""


def cruise(extra="", *, ships=300, duration="600 s", dt="10 ms", output="20 s", vertical="truth"):
    return parse_scenario(CRUISE.format(ships=ships, duration=duration, dt=dt, output=output, vertical=vertical,
                                        extra=extra), "cruise.toml")


def run_epochs(sc, device="cpu"):
    """(channels, epochs, ships) of a whole run in one Fleet."""
    fleet = Fleet(sc, 0, sc.ships, device, truth="per-ship", chunk_epochs=sc.epochs)
    fleet.start()
    first = fleet.output.epochs.numpy()[:, :1].copy()
    fleet.advance(0, sc.steps)
    return np.concatenate([first, fleet.output.epochs.numpy()[:, :sc.epochs - 1]], axis=1)


def test_initial_errors_are_the_drawn_ones(device):
    """Epoch 0 of the stored errors is each ship's draw from DOMAIN_INITIAL_ERROR (sigma x N(0, 1))."""
    from fleetins.engine.parameters import draw_initial_errors, ship_ids

    sc = cruise(INITIAL_ERROR, ships=64, duration="1 s", output="1 s", vertical="free")
    fleet = Fleet(sc, 0, sc.ships, device, chunk_epochs=1)
    fleet.start()
    e0 = fleet.output.epochs.numpy()[:, 0]
    drawn = draw_initial_errors(sc, ship_ids(0, sc.ships))
    for k, ch in enumerate(("att_n", "att_e", "att_d", "vel_n", "vel_e", "vel_d", "pos_n", "pos_e", "pos_d")):
        np.testing.assert_allclose(e0[row("error", ch)], drawn[:, k], rtol=1e-6, atol=1e-12, err_msg=ch)
    z = drawn / np.asarray(sc.initial_error.attitude + sc.initial_error.velocity + sc.initial_error.position)
    assert abs(z.mean()) < 4.0 / np.sqrt(z.size) and abs(z.std() - 1.0) < 0.1


def test_initial_error_growth_matches_linear_theory():
    """An error-free IMU started with drawn attitude, velocity and position errors: the fleet's sample sigma of
    every horizontal channel follows linear_error.propagate from the same P0 (Schuler and Earth-rate coupling of
    the initial errors) inside the chi-square 99% band at >= 90% of the epochs, and at the end."""
    sc = cruise(INITIAL_ERROR)
    buf = run_epochs(sc)
    prof = truth_profile(sc, 0.1)
    t_out = np.arange(sc.epochs) * sc.output_interval
    idx = np.rint(t_out / 0.1).astype(int)
    pred = propagate(prof, sensors_from_scenario(sc.to_dict()), vertical_channel=sc.vertical_channel,
                     output_index=idx, initial_cov=initial_covariance(sc))
    for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e", "pos_n", "pos_e"):
        e = buf[row("error", ch)].T
        sample = e.std(axis=0, ddof=1)
        lo, hi = chi2_band(sc.ships, pred["sigma"][ch], level=0.99)
        inside = (sample >= lo) & (sample <= hi)
        assert inside.mean() >= 0.9 and inside[-1], (ch, sample[-1], pred["sigma"][ch][-1])
    # the errors grow (the test is not passed by the initial draw alone)
    assert pred["sigma"]["pos_n"][-1] > 3 * pred["sigma"]["pos_n"][0]
