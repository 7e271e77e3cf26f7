"""Tracks: a logged voyage (CSV) and waypoints made into a smooth analytic track
(engine/physics/track.py).

The truth position is integrated by the kernel from the track's velocity; here it is compared with
the file's own points (latitude, longitude, heading at their times), and the error-free INS floors
are measured along it."""

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reference import qrot, radii

from fleetins.engine.fleet import truth_blocks
from fleetins.engine.build.motion import mean_model
from fleetins.engine.physics.choices import MeanMotion
from fleetins.engine.scenario import ScenarioError, load_scenario, parse_scenario
from test_floors import error_free_errors

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
VOYAGE = SCENARIOS / "logged-voyage.toml"
CSV = SCENARIOS / "logged-voyage.csv"


def voyage(duration=300.0, lever=True, sea=True, algorithm="two-sample", ships=1):
    text = VOYAGE.read_text()
    if not lever:
        text = re.sub(r"^lever_arm = .*$", "", text, flags=re.M)
    if not sea:
        text = re.sub(r"^(roll|pitch|yaw|surge|sway|heave) = .*$", "", text, flags=re.M)
    elif sea == "angular":
        text = re.sub(r"^(surge|sway|heave) = .*$", "", text, flags=re.M)
    text = text.replace('algorithm = "two-sample"', f'algorithm = "{algorithm}"')
    return parse_scenario(text, str(VOYAGE), ships=ships, duration=duration)


def csv_points():
    rows = [
        line.split(",")
        for line in CSV.read_text().splitlines()
        if line and not line.startswith("#")
    ][1:]
    v = np.array(rows, dtype=float)
    return v[:, 0], np.radians(v[:, 1]), np.radians(v[:, 2]), np.radians(v[:, 4])


def truth_at_points(sc):
    every = int(round(5.0 / (0.5 * sc.dt)))  # the file's 5 s fixes
    return next(truth_blocks(sc, every=every, block=10**6))


# Measured (CPU, the first 300 s, 61 fixes, no sea, no lever arm): the integrated truth lands on
# every fix to the last bit (0.0 m; Lobatto quadrature is exact on the spline's pieces and the sum
# is compensated), the heading on the file's heading column likewise (0.0 rad), the height stays
# 0.0. Asserted: 1e-7 m, 1e-12 rad, 1e-9 m. (With the sea's surge and sway on, the centre of
# rotation swings about the track by up to 0.85 m, as it should.)
def test_truth_passes_through_the_logged_points():
    sc = voyage(sea=False, lever=False)
    assert mean_model(sc) == MeanMotion.TRACK
    p = truth_at_points(sc)
    t, lat, lon, heading = csv_points()
    n = len(p["t"])
    assert p["t"] == pytest.approx(t[:n])
    rm, rn = radii(lat[:n], 0.0)
    dist = np.hypot((p["lat"] - lat[:n]) * rm, (p["lon"] - lon[:n]) * rn * np.cos(lat[:n]))
    assert dist.max() < 1e-7, dist.max()
    turn = np.angle(np.exp(1j * (p["rpy"][:, 2] - heading[:n])))
    assert np.abs(turn).max() < 1e-12
    assert np.abs(p["h"]).max() < 1e-9


def test_imu_point_on_the_track_is_offset_by_the_lever_arm():
    """With the angular sea on (roll, pitch, yaw) and no linear one, the centre of rotation is on
    the track and the IMU point at C_b^n l from it, to the local-level definition of the lever-arm
    velocity (d/dt of the NED components of C_b^n l, kernels/trajectory.py `lever_arm_point`): it
    leaves out the level frame's own turn over the arm, at most |w_en| |l| <= v / (R cos L) |l|, so
    the offset may drift by that times t (8.1e-3 m after 300 s here; measured 2.6e-3 m)."""
    sc = voyage(sea="angular", lever=True)
    p = truth_at_points(sc)
    t, lat, lon, _ = csv_points()
    n = len(p["t"])
    rm, rn = radii(lat[:n], 0.0)
    d = np.stack(
        [(p["lat"] - lat[:n]) * rm, (p["lon"] - lon[:n]) * rn * np.cos(lat[:n]), -p["h"]], -1
    )
    offset = np.abs(d - qrot(p["quat"], np.broadcast_to(np.asarray(sc.lever_arm), d.shape)))
    drift = 7.0 / (6.39e6 * math.cos(lat[0])) * np.linalg.norm(sc.lever_arm) * p["t"][:, None]
    assert np.abs(d).max() > 5.0 and np.all(offset <= drift + 1e-9), (offset.max(), drift.max())


# Error-free floors along the voyage (CPU, 1 ship, 2 ms, the first 300 s, sea and lever arm on),
# largest error over the run, horizontal position m, velocity m/s, attitude rad: two-sample 4.3e-6,
# 4.5e-8, 2.2e-12; high-order 7.2e-10, 1.5e-12, 2.5e-15 (the cruise's levels: tests/test_floors.py).
# Asserted: 10x.
TRACK_FLOORS = {"two-sample": (4.3e-5, 4.5e-7, 2.2e-11), "high-order": (7.2e-9, 1.5e-11, 2.5e-14)}


@pytest.mark.parametrize("algorithm", list(TRACK_FLOORS))
def test_error_free_floor_along_the_track(tmp_path, algorithm):
    pos, vel, att = error_free_errors(voyage(algorithm=algorithm), tmp_path / "run")
    limit = TRACK_FLOORS[algorithm]
    assert pos.max() < limit[0] and vel.max() < limit[1] and att.max() < limit[2], (
        pos.max(),
        vel.max(),
        att.max(),
    )


WAYPOINTS = """
[run]
duration = "{duration} s"
[[motion.waypoint]]
latitude = "55 deg"
longitude = "5 deg"
[[motion.waypoint]]
latitude = "55.01 deg"
longitude = "5 deg"
speed = "8 m/s"
[[motion.waypoint]]
latitude = "55.01 deg"
longitude = "5.02 deg"
speed = "6 m/s"
"""


def test_waypoint_track_flies_its_legs_and_rounds_the_corner():
    """Straight legs at the legs' speeds, the 90 deg corner an arc of radius (8 + 6) / 2 m/s / (1
    deg/s) = 401 m: measured (1 s truth samples, no sea): the speed half-way along the first leg
    within 1e-3 of its 8 m/s, the heading rate at the arc's middle (speed 7 m/s) within 1 % of 7 m/s
    / 401 m, the corner passed at r (sqrt(2) - 1) = 166 m inside the waypoint, the last waypoint
    reached at the track's end."""
    sc = parse_scenario(WAYPOINTS.format(duration=325), "waypoints.toml")
    assert mean_model(sc) == MeanMotion.TRACK
    r = 7.0 / math.radians(1.0)
    p = next(truth_blocks(sc, every=1000, block=10**7))  # every 1 s
    rm, rn = radii(p["lat"], 0.0)
    north = (p["lat"] - math.radians(55.0)) * rm
    east = (p["lon"] - math.radians(5.0)) * rn * math.cos(math.radians(55.0))
    speed = np.hypot(p["vel_ned"][:, 0], p["vel_ned"][:, 1])
    leg1 = math.radians(0.01) * radii(math.radians(55.005), 0.0)[0]
    half = int((leg1 - r) / 2 / 8.0)
    assert speed[half] == pytest.approx(8.0, rel=1e-3)
    corner = np.array([leg1, 0.0])
    dist = np.hypot(north - corner[0], east - corner[1])
    assert dist.min() == pytest.approx(r * (math.sqrt(2.0) - 1.0), rel=2e-3), dist.min()
    mid = int(np.argmin(dist))
    rate = np.gradient(np.unwrap(p["rpy"][:, 2]))[mid]
    assert rate == pytest.approx(speed[mid] / r, rel=1e-2) and speed[mid] == pytest.approx(
        7.0, rel=1e-2
    )
    assert math.degrees(p["lat"][0]) == pytest.approx(55.0, abs=1e-15)
    last = sc.track.t[-1]
    end = next(
        truth_blocks(
            sc.with_overrides(duration=last - last % sc.output_interval), every=1, block=10**7
        )
    )
    assert math.degrees(end["lat"][-1]) == pytest.approx(55.01, abs=1e-6)


# ------------------------------------------------------------------------------------------------
# bad input
GOOD_ROWS = [
    "time_s,latitude_deg,longitude_deg",
    "0,55,5",
    "10,55.0007,5",
    "20,55.0014,5",
    "30,55.0021,5",
    "40,55.0028,5",
]
BAD_TRACKS = {
    "non-monotonic time": (GOOD_ROWS[:3] + ["5,55.0014,5"] + GOOD_ROWS[4:], "line 4"),
    "NaN": (GOOD_ROWS[:3] + ["20,nan,5"] + GOOD_ROWS[4:], "line 4"),
    "1000 km jump": (GOOD_ROWS[:3] + ["20,64,5"] + GOOD_ROWS[4:], "line 4"),
    "missing column": (
        ["time_s,latitude_deg"] + [",".join(r.split(",")[:2]) for r in GOOD_ROWS[1:]],
        "line 1",
    ),
    "not a number": (GOOD_ROWS[:2] + ["10,55.0007,east"] + GOOD_ROWS[3:], "line 3"),
    "short row": (GOOD_ROWS[:2] + ["10,55.0007"] + GOOD_ROWS[3:], "line 3"),
    "too few points": (GOOD_ROWS[:3], "line 1"),
}
TRACK_SCENARIO = '[run]\nduration = "{duration} s"\n[motion]\ntrack = "{file}"\n'


def check(path):
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    return out.returncode, out.stdout, out.stderr.strip()


@pytest.mark.parametrize("case", list(BAD_TRACKS))
def test_bad_track_file_names_file_and_line(case, tmp_path):
    rows, where = BAD_TRACKS[case]
    (tmp_path / "track.csv").write_text("\n".join(rows) + "\n")
    path = tmp_path / "s.toml"
    path.write_text(TRACK_SCENARIO.format(duration=30, file="track.csv"))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.path == str(tmp_path / "track.csv") and err.value.key == where, str(err.value)
    code, out, msg = check(path)
    assert code == 2 and out == "" and len(msg.splitlines()) == 1, msg
    assert f"{tmp_path / 'track.csv'}: {where}:" in msg, msg


@pytest.mark.parametrize(
    "case,text,key",
    [
        (
            "file that does not exist",
            TRACK_SCENARIO.format(duration=30, file="nowhere.csv"),
            "motion.track",
        ),
        (
            "run longer than the track",
            TRACK_SCENARIO.format(duration=60, file="track.csv"),
            "run.duration",
        ),
        (
            "segments beside a track",
            TRACK_SCENARIO.format(duration=30, file="track.csv")
            + '[[motion.segment]]\nkind = "straight"\nduration = "10 s"\n',
            "motion.segment",
        ),
        (
            "start given twice",
            TRACK_SCENARIO.format(duration=30, file="track.csv")
            + '[initial]\nlatitude = "1 deg"\n',
            "initial.latitude",
        ),
        (
            "first waypoint with a speed",
            WAYPOINTS.format(duration=30).replace(
                'longitude = "5 deg"\n[[', 'longitude = "5 deg"\nspeed = "1 m/s"\n[[', 1
            ),
            "motion.waypoint[0].speed",
        ),
        (
            "corner too tight for the turn rate",
            WAYPOINTS.format(duration=30).replace(
                "[[motion.waypoint]]",
                '[motion]\nwaypoint_turn_rate = "0.1 deg/s"\n[[motion.waypoint]]',
                1,
            ),
            "motion.waypoint[1]",
        ),
    ],
)
def test_bad_track_scenario_names_the_key(case, text, key, tmp_path):
    (tmp_path / "track.csv").write_text("\n".join(GOOD_ROWS) + "\n")
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, out, msg = check(path)
    assert code == 2 and out == "" and len(msg.splitlines()) == 1, msg
    assert f"{path}: {key}:" in msg, msg


@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_track_with_a_byte_order_mark_reads_as_without(newline, tmp_path):
    """What a spreadsheet saves as "CSV UTF-8": a BOM before the header, CRLF or LF line ends."""
    plain = tmp_path / "plain"
    excel = tmp_path / "excel"
    for where, data in (
        (plain, ("\n".join(GOOD_ROWS) + "\n").encode()),
        (excel, b"\xef\xbb\xbf" + (newline.join(GOOD_ROWS) + newline).encode()),
    ):
        where.mkdir()
        (where / "track.csv").write_bytes(data)
        (where / "s.toml").write_text(TRACK_SCENARIO.format(duration=30, file="track.csv"))
    a, b = load_scenario(plain / "s.toml").track, load_scenario(excel / "s.toml").track
    assert (a.t, a.lat, a.lon, a.heading) == (b.t, b.lat, b.lon, b.heading)
    assert len(b.t) == len(GOOD_ROWS) - 1 and b.lat[-1] == pytest.approx(math.radians(55.0028))


def test_duration_override_beyond_the_track_is_refused():
    with pytest.raises(ScenarioError) as err:
        voyage(duration=60.0).with_overrides(duration=3600.0)
    assert err.value.key == "--duration" and "longer than the track" in err.value.message


def test_a_stored_run_refuses_a_changed_track_file(tmp_path):
    """--resume and --repair rebuild the scenario from its text, which reads the track file again: a
    file that changed since is refused (the stored run keeps the track's points)."""
    import json

    from fleetins.engine.runner import run_fleet, scenario_for
    from fleetins.engine.store import StoreError

    (tmp_path / "track.csv").write_text("\n".join(GOOD_ROWS) + "\n")
    path = tmp_path / "s.toml"
    path.write_text(TRACK_SCENARIO.format(duration=4, file="track.csv"))
    run = run_fleet(load_scenario(path), tmp_path / "run", device="cpu", progress=False)
    meta = json.loads((Path(run) / "run.json").read_text())
    assert scenario_for(meta, run).track == load_scenario(path).track
    (tmp_path / "track.csv").write_text("\n".join(GOOD_ROWS).replace("55.0028", "55.0029") + "\n")
    with pytest.raises(StoreError, match="the track file changed"):
        scenario_for(meta, run)
