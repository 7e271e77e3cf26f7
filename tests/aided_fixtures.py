"""The aided tests' shared fixtures (test_aided*.py): the cruise scenario text and its GNSS, DVL
and initial-error tables, a whole run's epoch buffer, the filter's channels of it, the chi-square
band of a fleet-mean NEES, and an exact rotation."""

import numpy as np

from fleetins.engine.fleet import Fleet
from fleetins.engine.scenario import parse_scenario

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
    return parse_scenario(
        CRUISE.format(
            ships=ships, duration=duration, dt=dt, output=output, vertical=vertical, extra=extra
        ),
        "cruise.toml",
    )


def run_epochs(sc, device="cpu"):
    """(channels, epochs, ships) of a whole run in one Fleet."""
    fleet = Fleet(sc, 0, sc.ships, device, truth="per-ship", chunk_epochs=sc.epochs)
    fleet.start()
    first = fleet.output.epochs.numpy()[:, :1].copy()
    fleet.advance(0, sc.steps)
    return np.concatenate([first, fleet.output.epochs.numpy()[:, : sc.epochs - 1]], axis=1)


LINEAR_GAUSSIAN = """
[initial_error]
attitude = ["20 arcsec", "20 arcsec", "2 arcmin"]
velocity = ["0.05 m/s", "0.05 m/s", "0 m/s"]
position = ["3 m", "3 m", "0 m"]
[[aiding]]
kind = "gnss"
rate = "1 Hz"
position_noise = "2 m"
velocity_noise = "0.05 m/s"
{outage}
[filter]
[imu.gyro]
bias_sigma = "0.01 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
noise = "20 ug/sqrt(Hz)"
"""


def aided_buffers(buf):
    from fleetins.engine.physics.channels import AIDED_CHANNELS, N_OUTPUT_CHANNELS

    return {f"{c.group}/{c.name}": buf[N_OUTPUT_CHANNELS + k] for k, c in enumerate(AIDED_CHANNELS)}


def nees_band(ships: int, dof: int, level: float = 0.99):
    """Central `level` interval of the fleet-mean NEES of `ships` independent chi-square(dof)
    draws."""
    from scipy.stats import chi2

    tail = 0.5 * (1.0 - level)
    return chi2.ppf(tail, ships * dof) / ships, chi2.ppf(1.0 - tail, ships * dof) / ships


DVL_AIDED = """
[initial_error]
attitude = ["20 arcsec", "20 arcsec", "2 arcmin"]
velocity = ["0.05 m/s", "0.05 m/s", "0.02 m/s"]
position = ["3 m", "3 m", "1 m"]
[[aiding]]
kind = "dvl"
rate = "1 Hz"
velocity_noise = "0.01 m/s"
lever_arm = ["5 m", "1 m", "3 m"]
{errors}
[[aiding]]
kind = "depth"
rate = "1 Hz"
depth_noise = "0.1 m"
[filter]
[imu.gyro]
bias_sigma = "0.01 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
noise = "20 ug/sqrt(Hz)"
"""


def dvl_cruise(errors="", **kw):
    kw.setdefault("vertical", "free")
    return cruise(DVL_AIDED.format(errors=errors), **kw)


def rot(axis_angle):
    """Exact rotation matrix exp([a x]) (Rodrigues)."""
    a = np.asarray(axis_angle, float)
    t = np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    if t == 0.0:
        return np.eye(3)
    return np.eye(3) + np.sin(t) / t * k + (1 - np.cos(t)) / t**2 * k @ k
