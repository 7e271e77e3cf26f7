"""The pyins-layout export holds what another integrator needs: re-integrating its error-free
increments with an independent numpy strapdown, in that layout's own units (degrees, pyins column
names), from its first trajectory row, ends on its last trajectory row within the algorithm floor.
pyins itself is not on the package index, so the integrator is written here from the textbook
(Savage 1998; Titterton & Weston ch. 11) on tests/reference.py."""

import math

import numpy as np

from reference import earth_rate, gamma, qexp, qmul, qrot, quat_from_rpy, radii, transport_rate

from fleetins.engine import load_run
from fleetins.engine.cli import main

SCENARIO = """
[run]
duration = "20 s"
vertical_channel = "free"
[fleet]
ships = 1
[initial]
latitude = "55 deg"
longitude = "5 deg"
course = "45 deg"
speed = "8 m/s"
[[motion.segment]]
kind = "turn"
duration = "20 s"
turn = "10 deg"
[oscillation]
roll = [ { amplitude = "6 deg", period = "10 s" } ]
pitch = [ { amplitude = "2 deg", period = "7 s" } ]
heave = [ { amplitude = "1 m", period = "8 s" } ]
"""


def read(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def integrate(theta, dv, T, lat, lon, h, v, rpy):
    """Two-sample strapdown (coning 2/3 th1 x th2, rotation + sculling compensation),
    navigation-frame terms at mid-interval by one predictor-corrector pass, trapezoidal position.
    Returns the final lat, lon, h, v, q."""
    q = quat_from_rpy(*rpy)
    v = np.asarray(v, float)
    for k in range(len(theta) // 2):
        t1, t2, v1, v2 = theta[2 * k], theta[2 * k + 1], dv[2 * k], dv[2 * k + 1]
        th, dvel = t1 + t2, v1 + v2
        phi = th + 2.0 / 3.0 * np.cross(t1, t2)
        dv_b = dvel + 0.5 * np.cross(th, dvel) + 2.0 / 3.0 * (np.cross(t1, v2) + np.cross(v1, t2))
        v_mid, lat_m, h_m = v, lat, h
        for _ in range(2):  # predictor, then corrector at the mid-interval state
            w_ie, w_en = earth_rate(lat_m), transport_rate(lat_m, h_m, v_mid)
            zeta = (w_ie + w_en) * T
            dv_n = qrot(q, dv_b)
            v_new = (
                v
                + dv_n
                - 0.5 * np.cross(zeta, dv_n)
                + (np.array([0.0, 0.0, gamma(lat_m, h_m)]) - np.cross(2.0 * w_ie + w_en, v_mid)) * T
            )
            v_mid = 0.5 * (v + v_new)
            rm, rn = radii(lat_m, h_m)
            lat_m, h_m = lat + 0.5 * T * v_mid[0] / rm, h - 0.5 * T * v_mid[2]
        q = qmul(qmul(qexp(-zeta), q), qexp(phi))
        q = q / np.linalg.norm(q)
        rm, rn = radii(lat_m, h_m)
        lat, lon, h = (
            lat + T * v_mid[0] / rm,
            lon + T * v_mid[1] / (rn * math.cos(lat_m)),
            h - T * v_mid[2],
        )
        v = v_new
    return lat, lon, h, v, q


def test_pyins_layout_reintegrates_to_the_truth(tmp_path, capsys):
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO)
    run_dir = tmp_path / "run"
    assert (
        main(
            [
                "run",
                str(scen),
                "--perfect-imu",
                "--record-imu",
                "0",
                "--device",
                "cpu",
                "--out",
                str(run_dir),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "export-imu",
                str(run_dir),
                "--ship",
                "0",
                "--out",
                str(tmp_path / "p.csv"),
                "--layout",
                "pyins",
            ]
        )
        == 0
    )
    capsys.readouterr()
    imu_cols, imu = read(tmp_path / "p.csv")
    traj_cols, traj = read(tmp_path / "p.trajectory.csv")
    col = {c: k for k, c in enumerate(traj_cols)}
    first, last = traj[0], traj[-1]
    rad = np.radians
    T = 2.0 * (imu[1, 0] - imu[0, 0])
    assert T == 0.002 and imu_cols[1:] == ["theta_x", "theta_y", "theta_z", "dv_x", "dv_y", "dv_z"]
    lat, lon, h, v, q = integrate(
        imu[:, 1:4],
        imu[:, 4:7],
        T,
        rad(first[col["lat"]]),
        rad(first[col["lon"]]),
        first[col["alt"]],
        first[[col["VN"], col["VE"], col["VD"]]],
        rad(first[[col["roll"], col["pitch"], col["heading"]]]),
    )
    rm, rn = radii(rad(last[col["lat"]]), last[col["alt"]])
    d_north = (lat - rad(last[col["lat"]])) * rm
    d_east = (lon - rad(last[col["lon"]])) * rn * math.cos(lat)
    d_vel = np.linalg.norm(v[:2] - last[[col["VN"], col["VE"]]])
    q_true = quat_from_rpy(*rad(last[[col["roll"], col["pitch"], col["heading"]]]))
    d_att = 2.0 * np.linalg.norm(qmul(q, q_true * np.array([-1, -1, -1, 1]))[:3])
    # the fleet's own error-free floor on the same run (two-sample algorithm): the re-integration
    # must land within a few times it, and far inside what a wrong frame, unit or sign would give
    # (metres, degrees). Measured: re-integration 1.0e-7 m, 2.2e-9 m/s after 20 s; the fleet's floor
    # 1.0e-7 m, 2.1e-9 m/s
    run = load_run(run_dir)
    floor_pos = math.hypot(run.error["pos_n"][0, -1], run.error["pos_e"][0, -1])
    floor_vel = math.hypot(run.error["vel_n"][0, -1], run.error["vel_e"][0, -1])
    assert math.hypot(d_north, d_east) < max(5 * floor_pos, 1e-4), (d_north, d_east, floor_pos)
    assert d_vel < max(5 * floor_vel, 1e-5), (d_vel, floor_vel)
    assert d_att < 1e-8, d_att
    assert 0.0 <= last[col["heading"]] < 360.0
