import json
import math
import pickle
from pathlib import Path

import pytest

from fleetins.engine.scenario import (
    MAX_SEGMENTS,
    MAX_TERMS,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from fleetins.engine.physics.constants import G0
from fleetins.engine.units import UnitError, parse_quantity

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
DEG = math.pi / 180.0


# --- units
# -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, dimension, expected",
    [
        ("0.01 deg/h", "rate", 4.8481368e-8),
        ("0.01 deg/hr", "rate", 4.8481368e-8),
        ("1 deg/s", "rate", DEG),
        ("0.001 deg/sqrt(h)", "arw", 2.9088821e-7),
        ("0.001 deg/√h", "arw", 2.9088821e-7),
        ("0.06 deg/h/sqrt(Hz)", "arw", 2.9088821e-7),
        ("1e-4 g", "accel", 9.80665e-4),
        ("100 µg", "accel", 9.80665e-4),
        ("1 m/s²", "accel", 1.0),
        ("1 m/s2", "accel", 1.0),
        ("1e-5 g*sqrt(s)", "vrw", 9.80665e-5),
        ("10 ug/sqrt(Hz)", "vrw", 9.80665e-5),
        ("10 µg/√Hz", "vrw", 9.80665e-5),
        ("60 m/s/sqrt(h)", "vrw", 1.0),
        ("16 kn", "speed", 16 * 1852 / 3600),
        ("36 km/h", "speed", 10.0),
        ("2 ms", "time", 0.002),
        ("2ms", "time", 0.002),
        ("1.5 h", "time", 5400.0),
        ("3 us", "time", 3e-6),
        ("1 nmi", "length", 1852.0),
        ("10 ft", "length", 3.048),
        ("5 ppm", "ratio", 5e-6),
        ("2 %", "ratio", 0.02),
        ("0.5 1", "ratio", 0.5),
        ("0.5 Hz", "frequency", math.pi),
        ("60 arcmin", "angle", DEG),
        ("pi/7 rad", "angle", math.pi / 7),
        ("2*pi/3 rad", "angle", 2 * math.pi / 3),
        ("-pi/4 rad", "angle", -math.pi / 4),
        ("  2 * pi / 3   rad ", "angle", 2 * math.pi / 3),
        ("0.001 deg / sqrt( h )", "arw", 2.9088821e-7),
    ],
)
def test_parse_quantity(text, dimension, expected):
    assert parse_quantity(text, dimension) == pytest.approx(expected, rel=1e-7)


@pytest.mark.parametrize(
    "value, dimension, fragment",
    [
        (2, "time", 'give a unit, e.g. "2 ms"'),
        ("2", "time", "give a unit"),
        ("2 parsecs", "time", "s, ms, us, min, h"),
        ("36 m", "angle", "rad, mrad, deg, arcmin, arcsec"),
        ("1 deg/h", "arw", "deg/sqrt(h)"),
        ("pi/0 rad", "angle", "division by zero"),
        ("2pi rad", "angle", "2*pi rad"),
        ("abc m", "length", "number"),
        ("1e999 m", "length", "finite"),
        (True, "length", "quantity string"),
    ],
)
def test_parse_quantity_errors(value, dimension, fragment):
    with pytest.raises(UnitError) as info:
        parse_quantity(value, dimension)
    assert fragment in str(info.value)


# --- shipped scenarios
# -------------------------------------------------------------------------------------


def test_seed_paper():
    s = load_scenario(SCENARIOS / "seed-paper.toml")
    assert s.name == "seed-paper"
    assert s.path == str(SCENARIOS / "seed-paper.toml")
    assert (s.latitude, s.longitude, s.height) == pytest.approx((36 * DEG, 120 * DEG, 0.0))
    assert (s.course, s.speed) == pytest.approx((90 * DEG, 10.0))
    assert (
        s.velocity_model == "course" and s.algorithm == "two-sample" and s.ships == 1
    )  # the straight line
    assert (s.dt, s.duration, s.output_interval) == pytest.approx((0.002, 1450.0, 1.0))
    assert (s.steps, s.output_every, s.epochs) == (725000, 500, 1451)
    assert len(s.segments) == 1
    seg = s.segments[0]
    assert (seg.kind, seg.duration, seg.acceleration, seg.turn_rate) == (
        "accelerate",
        1450.0,
        1.5,
        0.0,
    )
    assert s.roll_mean == pytest.approx(30 * DEG) and s.pitch_mean == 0.0 and s.yaw_mean == 0.0
    (yaw,), (pitch,), (roll,) = s.yaw, s.pitch, s.roll
    assert (yaw.amplitude, yaw.omega, yaw.phase) == pytest.approx(
        (10 * DEG, math.pi / 3, math.pi / 4)
    )
    assert (pitch.amplitude, pitch.omega, pitch.phase) == pytest.approx(
        (15 * DEG, math.pi / 6, math.pi / 7)
    )
    assert (roll.amplitude, roll.omega, roll.phase) == pytest.approx(
        (5 * DEG, math.pi / 4, math.pi / 3)
    )
    assert s.surge == s.sway == s.heave == ()
    assert s.gyro.bias == pytest.approx((4.8481368e-8,) * 3)
    assert s.gyro.noise_density == pytest.approx((2.9088821e-7,) * 3)
    assert s.accel.bias == pytest.approx((1e-4 * G0,) * 3)
    assert s.accel.noise_density == pytest.approx((1e-5 * G0,) * 3)
    assert s.gyro.scale_factor == s.accel.scale_factor == (0.0, 0.0, 0.0)
    final_speed = s.speed + seg.acceleration * seg.duration
    assert 2100 < final_speed < 2300


def test_seed_paper_eq4_literal_is_the_seed_case_with_the_body_velocity_model():
    """The literal reading of eq. 4: the same case in every key but the velocity model (and
    name/description)."""
    lit = load_scenario(SCENARIOS / "seed-paper-eq4-literal.toml")
    seed = load_scenario(SCENARIOS / "seed-paper.toml")
    assert lit.name == "seed-paper-eq4-literal" and lit.velocity_model == "body"
    same = (
        "dt",
        "duration",
        "output_interval",
        "algorithm",
        "vertical_channel",
        "ships",
        "seed",
        "latitude",
        "longitude",
        "height",
        "course",
        "speed",
        "segments",
        "roll_mean",
        "pitch_mean",
        "yaw_mean",
        "roll",
        "pitch",
        "yaw",
        "surge",
        "sway",
        "heave",
        "gyro",
        "accel",
    )
    for key in same:
        assert getattr(lit, key) == getattr(seed, key), key


@pytest.mark.parametrize(
    "name,expected",
    [("high-order", "high-order"), ("three-sample", "high-order"), ("two-sample", "two-sample")],
)
def test_algorithm_names_and_the_three_sample_alias(name, expected):
    s = parse_scenario(BASE.replace("[run]", f'[run]\nalgorithm = "{name}"', 1), "base.toml")
    assert s.algorithm == expected


def test_cruise_moderate_sea():
    s = load_scenario(SCENARIOS / "cruise-moderate-sea.toml")
    assert s.ships == 100 and s.sway_phase == "random" and s.velocity_model == "course"
    assert s.speed == pytest.approx(16 * 1852 / 3600)
    assert s.course == pytest.approx(45 * DEG)
    assert [seg.kind for seg in s.segments] == ["straight", "turn", "straight"]
    assert sum(seg.duration for seg in s.segments) == pytest.approx(s.duration)
    assert s.segments[1].turn_rate * s.segments[1].duration == pytest.approx(90 * DEG)
    assert s.roll[0].omega == pytest.approx(2 * math.pi / 10)
    assert s.heave[0].amplitude == 1.0
    assert s.gyro.bias == (0.0, 0.0, 0.0)
    assert s.gyro.bias_sigma == pytest.approx((0.005 * DEG / 3600,) * 3)
    assert s.gyro.scale_factor_sigma == pytest.approx((5e-6,) * 3)
    assert s.accel.bias_sigma == pytest.approx((25e-6 * G0,) * 3)
    assert s.accel.noise_density == pytest.approx((9.80665e-5,) * 3)


def test_moored():
    s = load_scenario(SCENARIOS / "moored.toml")
    assert s.ships == 400 and s.speed == 0.0 and s.duration == 3600.0
    assert [seg.kind for seg in s.segments] == ["moored"]
    assert s.gyro.bias == s.accel.bias == (0.0, 0.0, 0.0)
    assert min(s.gyro.bias_sigma) > 0 and min(s.accel.bias_sigma) > 0
    assert min(s.gyro.noise_density) > 0 and min(s.accel.noise_density) > 0


# --- API
# --------------------------------------------------------------------------------------------------

BASE = """\
[run]
duration = "60 s"
dt = "10 ms"
output_interval = "1 s"

[fleet]
ships = 4
seed = 7

[initial]
latitude = "36 deg"
longitude = "120 deg"
speed = "5 m/s"

[motion]
[[motion.segment]]
kind = "straight"
duration = "10 s"

[oscillation]
roll = [ { amplitude = "5 deg", period = "8 s" } ]
pitch = [ { amplitude = "2 deg", period = "6 s" } ]

[imu.gyro]
bias = "0.01 deg/h"
bias_sigma = "0.01 deg/h"
[imu.accel]
noise = "1e-5 g*sqrt(s)"
"""


def test_defaults_and_api():
    s = parse_scenario(BASE, "base.toml")
    assert s.name == "base" and s.description == "" and s.text == BASE
    assert (s.algorithm, s.vertical_channel, s.velocity_model, s.sway_phase) == (
        "two-sample",
        "truth",
        "course",
        "fixed",
    )
    assert (s.steps, s.output_every, s.epochs) == (6000, 100, 61)
    assert s.height == 0.0 and s.course == 0.0 and s.course_sigma == 0.0 and s.position_sigma == 0.0

    short = s.with_overrides(ships=10, seed=2**64 - 1, duration="30 s")
    assert (short.ships, short.seed, short.duration, short.steps, short.epochs) == (
        10,
        2**64 - 1,
        30.0,
        3000,
        31,
    )
    assert s.with_overrides(duration=20).steps == 2000
    assert s.with_overrides() == s

    perfect = s.perfect()
    for spec in (perfect.gyro, perfect.accel):
        for field in ("bias", "bias_sigma", "scale_factor", "scale_factor_sigma", "noise_density"):
            assert getattr(spec, field) == (0.0, 0.0, 0.0)
    assert perfect.roll == s.roll

    summary = s.to_dict()
    assert "text" not in summary and summary["roll"][0]["omega"] == pytest.approx(2 * math.pi / 8)
    assert json.loads(json.dumps(summary)) == summary

    overridden = parse_scenario(BASE, "base.toml", ships=2, seed=3, duration="2 s")
    assert (overridden.ships, overridden.seed, overridden.epochs) == (2, 3, 3)


def test_frozen_and_picklable_error():
    s = parse_scenario(BASE)
    with pytest.raises(AttributeError):
        s.ships = 3
    err = pickle.loads(pickle.dumps(ScenarioError("a.toml", "run.dt", "must be > 0")))
    assert str(err) == "a.toml: run.dt: must be > 0" and err.key == "run.dt"


def test_triad_array_and_turn_rate():
    text = BASE.replace('bias = "0.01 deg/h"', 'bias = ["1 deg/h", "2 deg/h", "-3 deg/h"]').replace(
        'kind = "straight"\nduration = "10 s"',
        'kind = "turn"\nduration = "10 s"\nturn_rate = "0.5 deg/s"\nacceleration = "0.1 m/s^2"',
    )
    s = parse_scenario(text)
    assert s.gyro.bias == pytest.approx((DEG / 3600, 2 * DEG / 3600, -3 * DEG / 3600))
    assert s.segments[0].turn_rate == pytest.approx(0.5 * DEG) and s.segments[0].acceleration == 0.1


# --- bad inputs: one case per rule
# -------------------------------------------------------------------------

SEG = 'kind = "straight"\nduration = "10 s"'
ROLL = 'roll = [ { amplitude = "5 deg", period = "8 s" } ]'


def segments(*bodies):
    return "\n".join(f"[[motion.segment]]\n{body}\n" for body in bodies)


BAD = {
    # id: (list of (old, new) edits of BASE, expected key)
    "toml-syntax": ([("[run]", "[run")], ""),
    "unknown-table": ([("[fleet]", "[extra]\nx = 1\n[fleet]")], "extra"),
    "unknown-key": ([("[run]", '[run]\ndurration = "1 s"')], "run.durration"),
    "unknown-key-term": (
        [('period = "8 s" }', 'period = "8 s", phse = "0 rad" }')],
        "oscillation.roll[0].phse",
    ),
    "unknown-key-segment": ([(SEG, SEG + '\nspeed = "1 m/s"')], "motion.segment[0].speed"),
    "unknown-key-imu": (
        [("[imu.accel]", '[imu.accel]\nbias_stability = "1 ug"')],
        "imu.accel.bias_stability",
    ),
    "string-expected": ([("[run]", "[run]\nname = 3")], "run.name"),
    "string-expected-enum": ([("[run]", "[run]\nalgorithm = 2")], "run.algorithm"),
    "integer-expected": ([("ships = 4", 'ships = "4"')], "fleet.ships"),
    "integer-float": ([("ships = 4", "ships = 4.0")], "fleet.ships"),
    "boolean-not-integer": ([("ships = 4", "ships = true")], "fleet.ships"),
    "table-expected": (
        [("[fleet]\nships = 4\nseed = 7\n", ""), ("[run]", "fleet = 3\n[run]")],
        "fleet",
    ),
    "array-of-tables-expected": (
        [(ROLL, 'roll = { amplitude = "5 deg", period = "8 s" }')],
        "oscillation.roll",
    ),
    "term-table-expected": ([(ROLL, 'roll = [ "5 deg" ]')], "oscillation.roll[0]"),
    "array-of-3-expected": (
        [('bias = "0.01 deg/h"', 'bias = ["1 deg/h", "2 deg/h"]')],
        "imu.gyro.bias",
    ),
    "array-element-unit": (
        [('bias = "0.01 deg/h"', 'bias = ["1 deg/h", "2 deg/h", "3 m"]')],
        "imu.gyro.bias[2]",
    ),
    "bare-number": ([('latitude = "36 deg"', "latitude = 36")], "initial.latitude"),
    "boolean-quantity": ([('duration = "60 s"', "duration = true")], "run.duration"),
    "unknown-unit": ([('latitude = "36 deg"', 'latitude = "36 degrees"')], "initial.latitude"),
    "wrong-dimension": ([('latitude = "36 deg"', 'latitude = "36 m"')], "initial.latitude"),
    "bad-number": (
        [('period = "8 s" }', 'period = "8 s", phase = "2pi rad" }')],
        "oscillation.roll[0].phase",
    ),
    "missing-duration": ([('duration = "60 s"\n', "")], "run.duration"),
    "missing-latitude": ([('latitude = "36 deg"\n', "")], "initial.latitude"),
    "missing-longitude": ([('longitude = "120 deg"\n', "")], "initial.longitude"),
    "missing-run": (
        [('[run]\nduration = "60 s"\ndt = "10 ms"\noutput_interval = "1 s"\n', "")],
        "run.duration",
    ),
    "latitude-range": ([('latitude = "36 deg"', 'latitude = "91 deg"')], "initial.latitude"),
    "latitude-pole": ([('latitude = "36 deg"', 'latitude = "89.5 deg"')], "initial.latitude"),
    "latitude-pole-south": (
        [('latitude = "36 deg"', 'latitude = "-89.5 deg"')],
        "initial.latitude",
    ),
    "longitude-high": ([('longitude = "120 deg"', 'longitude = "361 deg"')], "initial.longitude"),
    "longitude-low": ([('longitude = "120 deg"', 'longitude = "-181 deg"')], "initial.longitude"),
    "height-range": ([('speed = "5 m/s"', 'speed = "5 m/s"\nheight = "11 km"')], "initial.height"),
    "dt-zero": ([('dt = "10 ms"', 'dt = "0 s"')], "run.dt"),
    "dt-negative": ([('dt = "10 ms"', 'dt = "-1 ms"')], "run.dt"),
    "dt-too-large": ([('dt = "10 ms"', 'dt = "0.2 s"')], "run.dt"),
    "duration-zero": ([('duration = "60 s"', 'duration = "0 s"')], "run.duration"),
    "duration-negative": ([('duration = "60 s"', 'duration = "-60 s"')], "run.duration"),
    "output-interval-zero": (
        [('output_interval = "1 s"', 'output_interval = "0 s"')],
        "run.output_interval",
    ),
    "duration-not-multiple-of-dt": (
        [('duration = "60 s"', 'duration = "60.005 s"')],
        "run.duration",
    ),
    "output-not-multiple-of-dt": (
        [('output_interval = "1 s"', 'output_interval = "1.005 s"')],
        "run.output_interval",
    ),
    "duration-not-multiple-of-output": (
        [('duration = "60 s"', 'duration = "60.5 s"')],
        "run.duration",
    ),
    "segment-not-multiple-of-dt": (
        [(SEG, 'kind = "straight"\nduration = "10.005 s"')],
        "motion.segment[0].duration",
    ),
    "too-many-steps": ([('duration = "60 s"', 'duration = "5e7 s"')], "run.duration"),
    "ships-zero": ([("ships = 4", "ships = 0")], "fleet.ships"),
    "ships-too-many": ([("ships = 4", f"ships = {2**31}")], "fleet.ships"),
    "seed-negative": ([("seed = 7", "seed = -1")], "fleet.seed"),
    "course-sigma-negative": (
        [("seed = 7", 'seed = 7\ncourse_sigma = "-1 deg"')],
        "fleet.course_sigma",
    ),
    "position-sigma-negative": (
        [("seed = 7", 'seed = 7\nposition_sigma = "-1 m"')],
        "fleet.position_sigma",
    ),
    "bias-sigma-negative": (
        [('bias_sigma = "0.01 deg/h"', 'bias_sigma = "-0.01 deg/h"')],
        "imu.gyro.bias_sigma",
    ),
    "scale-sigma-negative": (
        [("[imu.accel]", '[imu.accel]\nscale_factor_sigma = ["1 ppm", "-1 ppm", "1 ppm"]')],
        "imu.accel.scale_factor_sigma[1]",
    ),
    "noise-negative": (
        [('noise = "1e-5 g*sqrt(s)"', 'noise = "-1e-5 g*sqrt(s)"')],
        "imu.accel.noise",
    ),
    "noise-wrong-dimension": (
        [('noise = "1e-5 g*sqrt(s)"', 'noise = "1e-5 g"')],
        "imu.accel.noise",
    ),
    "amplitude-negative": (
        [('amplitude = "5 deg"', 'amplitude = "-5 deg"')],
        "oscillation.roll[0].amplitude",
    ),
    "amplitude-missing": ([('amplitude = "5 deg", ', "")], "oscillation.roll[0].amplitude"),
    "linear-amplitude-unit": (
        [(ROLL, ROLL + '\nheave = [ { amplitude = "1 deg", period = "8 s" } ]')],
        "oscillation.heave[0].amplitude",
    ),
    "period-zero": ([('period = "8 s"', 'period = "0 s"')], "oscillation.roll[0].period"),
    "frequency-zero": ([('period = "8 s"', 'frequency = "0 Hz"')], "oscillation.roll[0].frequency"),
    "period-and-frequency": (
        [('period = "8 s"', 'period = "8 s", frequency = "0.125 Hz"')],
        "oscillation.roll[0].frequency",
    ),
    "period-missing": ([(', period = "8 s"', "")], "oscillation.roll[0].period"),
    "too-many-terms": (
        [
            (
                ROLL,
                "roll = ["
                + ", ".join(['{ amplitude = "1 deg", period = "8 s" }'] * (MAX_TERMS + 1))
                + "]",
            )
        ],
        "oscillation.roll",
    ),
    "pitch-singularity": (
        [("[oscillation]", '[oscillation]\npitch_mean = "89 deg"')],
        "oscillation.pitch",
    ),
    "speed-negative": ([('speed = "5 m/s"', 'speed = "-5 m/s"')], "initial.speed"),
    "speed-goes-negative": (
        [
            (
                SEG,
                SEG
                + "\n"
                + segments('kind = "accelerate"\nduration = "10 s"\nacceleration = "-0.6 m/s^2"'),
            )
        ],
        "motion.segment[1].acceleration",
    ),
    "moored-while-moving": (
        [(SEG, 'kind = "moored"\nduration = "10 s"')],
        "motion.segment[0].kind",
    ),
    "moored-acceleration": (
        [
            ('speed = "5 m/s"', 'speed = "0 m/s"'),
            (SEG, 'kind = "moored"\nduration = "10 s"\nacceleration = "1 m/s^2"'),
        ],
        "motion.segment[0].acceleration",
    ),
    "segment-kind": ([(SEG, 'kind = "drift"\nduration = "10 s"')], "motion.segment[0].kind"),
    "segment-kind-missing": ([(SEG, 'duration = "10 s"')], "motion.segment[0].kind"),
    "segment-duration-missing": ([(SEG, 'kind = "straight"')], "motion.segment[0].duration"),
    "segment-duration-zero": (
        [(SEG, 'kind = "straight"\nduration = "0 s"')],
        "motion.segment[0].duration",
    ),
    "accelerate-needs-acceleration": (
        [(SEG, 'kind = "accelerate"\nduration = "10 s"')],
        "motion.segment[0].acceleration",
    ),
    "turn-needs-rate": ([(SEG, 'kind = "turn"\nduration = "10 s"')], "motion.segment[0].turn_rate"),
    "turn-rate-and-turn": (
        [(SEG, 'kind = "turn"\nduration = "10 s"\nturn_rate = "1 deg/s"\nturn = "10 deg"')],
        "motion.segment[0].turn",
    ),
    "turn-rate-on-straight": (
        [(SEG, SEG + '\nturn_rate = "1 deg/s"')],
        "motion.segment[0].turn_rate",
    ),
    "turn-rate-unit": (
        [(SEG, 'kind = "turn"\nduration = "10 s"\nturn_rate = "1 deg"')],
        "motion.segment[0].turn_rate",
    ),
    "too-many-segments": (
        [(f"[[motion.segment]]\n{SEG}", segments(*[SEG] * (MAX_SEGMENTS + 1)))],
        "motion.segment",
    ),
    "algorithm": ([("[run]", '[run]\nalgorithm = "four-sample"')], "run.algorithm"),
    "vertical-channel": ([("[run]", '[run]\nvertical_channel = "baro"')], "run.vertical_channel"),
    "velocity-model": (
        [("[motion]", '[motion]\nvelocity_model = "ground"')],
        "motion.velocity_model",
    ),
    "sway-phase": ([("seed = 7", 'seed = 7\nsway_phase = "chaotic"')], "fleet.sway_phase"),
}


def _edit(edits):
    text = BASE
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("edits, key", BAD.values(), ids=BAD.keys())
def test_bad_input(tmp_path, edits, key):
    path = tmp_path / "bad.toml"
    path.write_text(_edit(edits), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.path == str(path) and err.key == key, str(err)
    assert str(path) in str(err)
    assert (f"{path}: {key}: " if key else f"{path}: ") in str(err)


def test_toml_error_reports_position(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(_edit([("[run]", "[run")]), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"line 1, column 5"):
        load_scenario(path)


def test_bare_number_message():
    with pytest.raises(ScenarioError, match='give a unit, e.g. "36 deg"'):
        parse_scenario(_edit([('latitude = "36 deg"', "latitude = 36")]))


def test_unknown_unit_message_lists_accepted_units():
    with pytest.raises(ScenarioError, match="rad, mrad, deg, arcmin, arcsec"):
        parse_scenario(_edit([('latitude = "36 deg"', 'latitude = "36 degrees"')]))


@pytest.mark.parametrize("name", ["missing.toml", "not-utf8.toml"])
def test_unreadable_file(tmp_path, name):
    path = tmp_path / name
    if name == "not-utf8.toml":
        path.write_bytes(b'[run]\nname = "\xff"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key == "" and str(info.value).startswith(f"{path}: ")


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"ships": 0}, "--ships"),
        ({"ships": 2**31}, "--ships"),
        ({"ships": True}, "--ships"),
        ({"ships": 2.0}, "--ships"),
        ({"seed": -1}, "--seed"),
        ({"seed": 2**64}, "--seed"),
        ({"duration": "0 s"}, "--duration"),
        ({"duration": -5.0}, "--duration"),
        ({"duration": float("inf")}, "--duration"),
        ({"duration": "60.005 s"}, "--duration"),
        ({"duration": "60.5 s"}, "--duration"),
        ({"duration": "60 m"}, "--duration"),
        ({"duration": "60"}, "--duration"),
        ({"duration": "5e7 s"}, "--duration"),
    ],
)
def test_bad_overrides(tmp_path, overrides, key):
    path = tmp_path / "base.toml"
    path.write_text(BASE, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **overrides)
    assert info.value.key == key and str(info.value).startswith(f"{path}: {key}: ")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path).with_overrides(**overrides)
    assert info.value.key == key and str(path) in str(info.value)


def test_override_replaces_missing_file_duration():
    s = parse_scenario(_edit([('duration = "60 s"\n', "")]), duration="5 s")
    assert s.steps == 500


def test_free_inertial_run_is_not_held_to_the_filters_defaults():
    """Without a [filter], its default 10 Hz propagation need not be a multiple of run.dt (the old
    parser read every filter key for its reference and refused 30 ms updates)."""
    s = parse_scenario(
        '[run]\nduration = "3 s"\ndt = "30 ms"\noutput_interval = "300 ms"\n'
        '[initial]\nlatitude = "10 deg"\nlongitude = "0 deg"\n'
    )
    assert s.steps == 100 and s.filter is None
