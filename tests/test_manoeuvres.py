"""Manoeuvres: the segment kinds of motion-definition tables, their smooth (C2) transitions, and the
lever arm.

Checked against things the kernels do not compute: the blended acceleration profile integrated by
scipy quad (the speed and course), finite differences of the stored truth (continuity, lever-arm
velocity and specific force from the IMU point's Earth-fixed positions), and the strapdown floors of
tests/test_floors.py."""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from reference import A_WGS, E2, OMEGA_E, gamma, qrot, radii

from fleetins.engine.fleet import truth_blocks
from fleetins.engine.build.motion import piece_table
from fleetins.engine.physics.choices import MeanMotion
from fleetins.engine.build.motion import mean_model
from fleetins.engine.scenario import ScenarioError, parse_scenario
from test_floors import error_free_errors

BASE = """
[run]
duration = "{duration} s"
dt = "2 ms"
algorithm = "{algorithm}"
[initial]
latitude = "55 deg"
longitude = "5 deg"
course = "45 deg"
speed = "8 m/s"
[motion]
{motion}
{segments}
[oscillation]
{oscillation}
[imu]
lever_arm = [{lever}]
"""
SEA = """roll = [ { amplitude = "6 deg", period = "10 s" } ]
pitch = [ { amplitude = "2 deg", period = "7 s" } ]
yaw = [ { amplitude = "1.5 deg", period = "12 s" } ]
heave = [ { amplitude = "1 m", period = "8 s" } ]"""
TURN = """[[motion.segment]]
kind = "straight"
duration = "20 s"
[[motion.segment]]
kind = "turn"
turn = "90 deg"
turn_rate = "3 deg/s"
[[motion.segment]]
kind = "speed"
speed = "4 m/s"
duration = "20 s"
"""
ZIGZAG = """[[motion.segment]]
kind = "straight"
duration = "20 s"
[[motion.segment]]
kind = "zigzag"
angle = "10 deg"
turn_rate = "1 deg/s"
legs = 4
"""
NO_LEVER = '"0 m", "0 m", "0 m"'
LEVER = '"10 m", "-3 m", "-8 m"'  # forward, port, up from the centre of rotation: a mast-top IMU


def scenario(
    segments,
    duration=60.0,
    algorithm="high-order",
    transition="10 s",
    oscillation=SEA,
    lever=NO_LEVER,
):
    motion = f'transition = "{transition}"' if transition else ""
    text = BASE.format(
        duration=duration,
        algorithm=algorithm,
        motion=motion,
        segments=segments,
        oscillation=oscillation,
        lever=lever,
    )
    return parse_scenario(text, "manoeuvre.toml")


def truth(sc, every=1):
    return next(truth_blocks(sc, every=every, block=10**7))


# -------------------------------------------------------------------------------------------
# segment kinds
def test_segment_kinds_reach_their_values():
    sc = scenario(
        TURN
        + """[[motion.segment]]
kind = "turn"
to_course = "0 deg"
direction = "port"
duration = "30 s"
[[motion.segment]]
kind = "speed"
speed = "12 kn"
acceleration = "0.05 m/s^2"
""",
        transition="",
    )
    kinds = [(s.kind, s.duration) for s in sc.segments]
    # 90 deg at 3 deg/s: 30 s; 12 kn from 4 m/s at 0.05 m/s^2: 43.466 s, a whole number of 2 ms
    # updates
    assert kinds == [
        ("straight", 20.0),
        ("turn", 30.0),
        ("speed", 20.0),
        ("turn", 30.0),
        ("speed", 43.466),
    ]
    speed, course = 8.0, math.radians(45.0)
    ends = []
    for s in sc.segments:
        speed += s.acceleration * s.duration
        course += s.turn_rate * s.duration
        ends.append((speed, math.degrees(course)))
    assert ends[1][1] == pytest.approx(135.0) and ends[2][0] == pytest.approx(4.0)
    assert ends[3][1] == pytest.approx(
        0.0 + 360.0 * round(ends[3][1] / 360.0)
    )  # to 000 turning to port
    assert sc.segments[3].turn_rate < 0.0
    assert ends[4][0] == pytest.approx(12 * 1852 / 3600)  # 12 kn exactly, over whole updates


def test_zigzag_legs_swing_the_heading_about_the_base_course():
    sc = scenario(ZIGZAG, transition="")
    legs = [s for s in sc.segments if s.kind == "zigzag"]
    assert len(legs) == 5 and [s.duration for s in legs] == [10.0, 20.0, 20.0, 20.0, 10.0]
    heading = np.cumsum([0.0] + [s.turn_rate * s.duration for s in legs])
    assert np.degrees(heading) == pytest.approx([0, 10, -10, 10, -10, 0])


# ------------------------------------------------------------------------------- smooth transitions
def blended_rates(sc):
    """The blended acceleration and turn rate as functions of t, written from the definition
    (quintic smoothstep over [b - T/2, b + T/2] around each boundary b where they change, over [0,
    T] at t = 0)."""
    T = sc.transition
    smooth = lambda x: 10 * x**3 - 15 * x**4 + 6 * x**5 if 0 < x < 1 else float(x >= 1)  # noqa: E731
    changes, t, prev = [], 0.0, (0.0, 0.0)
    for s in sc.segments:
        if (s.acceleration, s.turn_rate) != prev:
            start = 0.0 if t == 0.0 else t - T / 2
            changes.append((start, s.acceleration - prev[0], s.turn_rate - prev[1]))
            prev = (s.acceleration, s.turn_rate)
        t += s.duration
    if prev != (0.0, 0.0):
        changes.append((t - T / 2, -prev[0], -prev[1]))
    accel = lambda u: sum(da * smooth((u - s) / T) for s, da, _ in changes)  # noqa: E731
    rate = lambda u: sum(dr * smooth((u - s) / T) for s, _, dr in changes)  # noqa: E731
    return accel, rate


def test_smooth_speed_and_course_are_the_integrals_of_the_blended_profile():
    sc = scenario(TURN, duration=110.0, oscillation="")
    assert mean_model(sc) == MeanMotion.SMOOTH
    accel, rate = blended_rates(sc)
    prof = truth(sc, every=500)  # every 0.5 s
    v = prof["vel_ned"]
    for k in range(0, len(prof["t"]), 7):
        t = prof["t"][k]
        speed = 8.0 + quad(accel, 0.0, t, limit=200, points=[15, 25, 45, 55, 65, 75])[0]
        course = (
            math.radians(45) + quad(rate, 0.0, t, limit=200, points=[15, 25, 45, 55, 65, 75])[0]
        )
        assert np.hypot(v[k, 0], v[k, 1]) == pytest.approx(speed, abs=1e-9), t
        assert prof["rpy"][k, 2] == pytest.approx(course, abs=1e-12), t
    # after the last transition the speed and course are those of the step profile
    assert prof["rpy"][-1, 2] == pytest.approx(math.radians(135.0), abs=1e-13)
    assert np.hypot(v[-1, 0], v[-1, 1]) == pytest.approx(4.0, abs=1e-12)


@pytest.mark.parametrize("segments", [TURN, ZIGZAG], ids=["turn", "zigzag"])
def test_transitions_keep_body_rate_and_specific_force_continuous(segments):
    """Largest change of f^b and w_ib^b between consecutive 1 ms truth samples (no sea), step
    profile against smooth: the steps jump by the turn's centripetal acceleration and rate (turn
    0.42 m/s^2 and 0.052 rad/s, zig-zag 0.28 and 0.035); with 10 s transitions the largest change
    per ms is 8.0e-5 m/s^2 and 9.8e-6 rad/s (turn), 5.2e-5 and 6.5e-6 (zig-zag), the smoothstep's
    peak slope 1.875 / T times the change."""
    jumps = {}
    for transition in ("", "10 s"):
        p = truth(scenario(segments, duration=60.0, oscillation="", transition=transition))
        jumps[transition] = (
            np.abs(np.diff(p["f_b"], axis=0)).max(),
            np.abs(np.diff(p["omega_ib_b"], axis=0)).max(),
        )
    assert jumps[""][1] > 1e-2  # the turn rate steps (0.0175 to 0.052 rad/s)
    smooth_f, smooth_w = jumps["10 s"]
    # ramp of 10 s: the largest rate of change of the turn rate is 1.875 r / T; over 1 ms
    # sub-intervals
    assert smooth_w < 1.875 * math.radians(3.0) / 10.0 * 1e-3 * 1.01
    # and the centripetal acceleration 8 m/s x r changes at most at 1.875 (8 m/s r) / T
    assert smooth_f < 1.875 * 8.0 * math.radians(3.0) / 10.0 * 1e-3 * 1.05 and jumps[""][0] > 0.2, (
        jumps
    )


# Error-free floors (CPU, 1 ship, 2 ms, 240 s: straight 20 s, then the manoeuvre, then straight; sea
# of cruise-moderate-sea; transitions of 10 s), largest error over the run, horizontal position m,
# velocity m/s, attitude rad:
#   turn (90 deg at 3 deg/s, then 8 -> 4 m/s)   two-sample 1.7e-5, 1.1e-7, 2.7e-12;  high-order
#       5.1e-11, 6.9e-14, 1.7e-15
#   zig-zag 10 deg / 1 deg/s, 4 legs           two-sample 1.2e-6, 4.8e-8, 2.2e-12;  high-order
#       7.1e-10, 1.2e-13, 1.4e-15
#   turn with the lever arm (10, -3, -8) m     two-sample 1.8e-5, 1.1e-7, 3.0e-12;  high-order
#       5.1e-11, 6.9e-14, 1.7e-15
# The same manoeuvres as steps (transition 0): turn two-sample 2.3e-5, 1.3e-7, 3.6e-12, high-order
# 2.4e-8, 2.3e-10, 1.2e-13; zig-zag two-sample 1.1e-6, 5.3e-8, 2.2e-12, high-order 2.0e-9, 2.0e-11,
# 3.8e-14: the smooth joins take the high-order floor down to its straight-line level. Asserted:
# 10x.
FLOORS = {
    ("turn", "two-sample"): (1.7e-4, 1.1e-6, 2.7e-11),
    ("turn", "high-order"): (5.1e-10, 6.9e-13, 1.7e-14),
    ("zigzag", "two-sample"): (1.2e-5, 4.8e-7, 2.2e-11),
    ("zigzag", "high-order"): (7.1e-9, 1.2e-12, 1.4e-14),
    ("lever", "two-sample"): (1.8e-4, 1.1e-6, 3.0e-11),
    ("lever", "high-order"): (5.1e-10, 6.9e-13, 1.7e-14),
}


@pytest.mark.parametrize("name,algorithm", list(FLOORS))
def test_error_free_floor_on_manoeuvres(tmp_path, name, algorithm):
    segments = ZIGZAG if name == "zigzag" else TURN
    sc = scenario(
        segments, duration=240.0, algorithm=algorithm, lever=LEVER if name == "lever" else NO_LEVER
    )
    pos, vel, att = error_free_errors(sc, tmp_path / "run")
    limit = FLOORS[name, algorithm]
    assert pos.max() < limit[0] and vel.max() < limit[1] and att.max() < limit[2], (
        pos.max(),
        vel.max(),
        att.max(),
    )


# ------------------------------------------------------------------------------------------------
# lever arm
def ecef(lat, lon, h):
    rn = A_WGS / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    return np.stack(
        [
            (rn + h) * np.cos(lat) * np.cos(lon),
            (rn + h) * np.cos(lat) * np.sin(lon),
            (rn * (1.0 - E2) + h) * np.sin(lat),
        ],
        axis=-1,
    )


def ned_from_ecef(lat, lon):
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    zero = np.zeros_like(lat)
    return np.stack(
        [
            np.stack([-sl * co, -sl * so, cl], -1),
            np.stack([-so, co, zero], -1),
            np.stack([-cl * co, -cl * so, -sl], -1),
        ],
        -2,
    )


# central differences of order 8 (Fornberg): first and second derivative, offsets -4..4
D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])


def stencil(x, coeffs, stride):
    n = len(x) - 8 * stride
    return sum(c * x[(j * stride) : (j * stride) + n] for j, c in enumerate(coeffs))


SEA_STATE = (
    SEA
    + """
[sea]
sea_state = 4
ship = "frigate"
relative_heading = "135 deg"
components = 16"""
)


@pytest.mark.parametrize("waves", ["sinusoids", "sea state 4"])
def test_lever_arm_velocity_and_specific_force_match_finite_differences_of_the_imu_point(waves):
    """The IMU point's stored truth position, as Earth-fixed (ECEF) and inertial coordinates,
    differentiated numerically (order-8 central differences, 0.05 s for the velocity, 0.25 s for the
    acceleration, stencils that straddle a transition's end left out: the profile is C2 there, not
    smooth): its velocity against the stored velocity, and its inertial acceleration minus
    gravitation (normal gravity plus the centrifugal term, the truth's own gravity model) against
    the stored specific force. Nothing here uses the lever-arm formula. Measured (turn with
    transitions, cruise sea, lever arm (10, -3, -8) m): velocity 5.2e-8 m/s, specific force 1.1e-7
    m/s^2 (the differences' rounding and truncation), where the lever arm's own share reaches 0.44
    m/s^2."""
    oscillation = (
        SEA if waves == "sinusoids" else SEA_STATE
    )  # the sea's spline: its angle accelerations too
    sc = scenario(TURN, duration=60.0, lever=LEVER, oscillation=oscillation)
    h_step = 0.05
    p = truth(sc, every=int(round(h_step / (0.5 * sc.dt))))
    t, lat, lon, h = p["t"], p["lat"], p["lon"], p["h"]
    knots = piece_table(sc)["t0"]
    r_e = ecef(lat, lon, h)

    def clear(stride):  # samples whose stencil lies inside one piece
        centre = t[4 * stride : len(t) - 4 * stride]
        return np.all(np.abs(centre[:, None] - knots[None, :]) > 4 * stride * h_step + 1e-9, axis=1)

    inner = slice(4, len(t) - 4)
    v_e = stencil(r_e, D1, 1) / h_step
    v_n = np.einsum("nij,nj->ni", ned_from_ecef(lat[inner], lon[inner]), v_e)
    ok = clear(1)
    err_v = np.abs(v_n - p["vel_ned"][inner])[ok].max()
    assert err_v < 2e-7, err_v

    stride = 5
    big = slice(4 * stride, len(t) - 4 * stride)
    rot = OMEGA_E * t
    c, s = np.cos(rot), np.sin(rot)
    r_i = np.stack([c * r_e[:, 0] - s * r_e[:, 1], s * r_e[:, 0] + c * r_e[:, 1], r_e[:, 2]], -1)
    a_i = stencil(r_i, D2, stride) / (stride * h_step) ** 2
    cb, sb = c[big], s[big]
    a_e = np.stack(
        [cb * a_i[:, 0] + sb * a_i[:, 1], -sb * a_i[:, 0] + cb * a_i[:, 1], a_i[:, 2]], -1
    )
    omega = np.array([0.0, 0.0, OMEGA_E])
    c_ne = ned_from_ecef(lat[big], lon[big])
    zero = np.zeros_like(t[big])
    gravitation_e = np.einsum(
        "nji,nj->ni", c_ne, np.stack([zero, zero, gamma(lat[big], h[big])], -1)
    ) + np.cross(omega, np.cross(omega, r_e[big]))
    f_n = np.einsum("nij,nj->ni", c_ne, a_e - gravitation_e)
    f_b = qrot(p["quat"][big] * np.array([-1, -1, -1, 1]), f_n)
    ok = clear(stride)
    err_f = np.abs(f_b - p["f_b"][big])[ok].max()
    # the sea's content up to ~2 rad/s leaves the 0.25 s stencil a truncation floor of 4.8e-6 m/s^2
    # without any lever arm (measured); a lever arm missing the sea's angular acceleration would be
    # off by ~0.1 m/s^2
    assert err_f < (1e-6 if waves == "sinusoids" else 2e-5), err_f
    # and the lever arm's share is large: the centre of rotation's specific force differs by far
    # more
    p0 = truth(
        scenario(TURN, duration=60.0, oscillation=oscillation),
        every=int(round(h_step / (0.5 * sc.dt))),
    )
    assert np.abs(p0["f_b"] - p["f_b"]).max() > 0.1
    print(
        f"velocity {err_v:.2g} m/s, specific force {err_f:.2g} m/s^2, lever share "
        f"{np.abs(p0['f_b'] - p['f_b']).max():.2g} m/s^2"
    )


def test_lever_arm_offsets_the_imu_point_from_the_centre_of_rotation():
    """The IMU point stays at C_b^n l from the centre of rotation's path (the run without a lever
    arm), to the local-level approximation of the lever-arm velocity (|w_en| |l| t, 1e-4 m here)."""
    lever = np.array([10.0, -3.0, -8.0])
    sc, sc0 = scenario(TURN, duration=60.0, lever=LEVER), scenario(TURN, duration=60.0)
    p, p0 = truth(sc, every=1000), truth(sc0, every=1000)
    rm, rn = radii(p0["lat"], p0["h"])
    d = np.stack(
        [
            (p["lat"] - p0["lat"]) * rm,
            (p["lon"] - p0["lon"]) * rn * np.cos(p0["lat"]),
            p0["h"] - p["h"],
        ],
        -1,
    )
    expected = qrot(p["quat"], np.broadcast_to(lever, d.shape))
    assert np.abs(d - expected).max() < 1e-3, np.abs(d - expected).max()
    assert np.abs(p["rpy"] - p0["rpy"]).max() == 0.0  # the attitude is the body's, the same


# --------------------------------------------------------------------------------------------------
# bad input
BAD = {
    "transition-not-whole-updates": (
        'transition = "10.001 s"',
        TURN,
        NO_LEVER,
        "motion.transition",
    ),
    "segment-too-short-for-transition": (
        'transition = "50 s"',
        TURN,
        NO_LEVER,
        "motion.segment[0].duration",
    ),
    "lever-arm-on-a-step-turn": ("", TURN, LEVER, "imu.lever_arm"),
    "lever-arm-too-long": ('transition = "10 s"', TURN, '"600 m", "0 m", "0 m"', "imu.lever_arm"),
    "zigzag-angle": (
        'transition = "10 s"',
        ZIGZAG.replace('"10 deg"', '"95 deg"'),
        NO_LEVER,
        "motion.segment[1].angle",
    ),
    "turn-all-three": (
        "",
        TURN.replace('turn_rate = "3 deg/s"', 'turn_rate = "3 deg/s"\nduration = "30 s"'),
        NO_LEVER,
        "motion.segment[1].turn",
    ),
    "speed-no-rate": (
        "",
        '[[motion.segment]]\nkind = "speed"\nspeed = "4 m/s"\n',
        NO_LEVER,
        "motion.segment[0].duration",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_manoeuvres_name_the_key(case, tmp_path):
    motion, segments, lever, key = BAD[case]
    text = BASE.format(
        duration=60,
        algorithm="high-order",
        motion=motion,
        segments=segments,
        oscillation=SEA,
        lever=lever,
    )
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "bad.toml")
    assert err.value.key == key, str(err.value)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and out.stdout == "" and len(out.stderr.strip().splitlines()) == 1, (
        out.stderr
    )
    assert key in out.stderr and "bad.toml" in out.stderr


def test_scenarios_without_the_new_keys_keep_the_step_profile():
    from pathlib import Path

    from fleetins.engine.scenario import load_scenario

    for path in sorted((Path(__file__).resolve().parent.parent / "scenarios").glob("*.toml")):
        sc = load_scenario(path)
        if sc.transition == 0.0 and sc.track is None:
            assert mean_model(sc) == MeanMotion.STEP
            poly = piece_table(sc)["poly"]
            assert not np.any(poly[:, :, 2:]) and not np.any(
                poly[:, 2]
            )  # start value and constant rate
