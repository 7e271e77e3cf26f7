"""Optional scale-factor states of the per-ship filter ([filter] scale_factor_states;
kernels/estimator.py): F's scale-factor columns are checked against linear_error in
test_aided.py; here the closed-loop filter is judged on fleets against the scale factors each ship
was drawn (engine/physics/draws.py draw_sensors, the numpy Philox twin of the kernels' constants;
the log's from philox.normal_pair), by chi-square consistency and observability, and the store
and bad input."""

import subprocess
import sys

import numpy as np
import pytest

from fleetins.engine.physics.draws import draw_sensors
from fleetins.engine.physics import philox
from fleetins.engine.physics.channels import N_OUTPUT_CHANNELS, aided_channels
from fleetins.engine.scenario import ScenarioError, parse_scenario
from aided_fixtures import CRUISE, DVL_AIDED, LINEAR_GAUSSIAN, cruise, nees_band, run_epochs


def filter_buffers(sc, buf):
    """{group/name: (epochs, ships)} of every filter channel, the scale-factor ones included."""
    chans = aided_channels(sc.filter.scale_factor_states)
    return {f"{c.group}/{c.name}": buf[N_OUTPUT_CHANNELS + k] for k, c in enumerate(chans)}


def with_states(text: str, states: str) -> str:
    return text.replace(
        "[filter]", f"[filter]\nscale_factor_states = {states}" if states else "[filter]"
    )


def in_band(sc, nees) -> float:
    lo, hi = nees_band(sc.ships, sc.filter.n_states - (2 if sc.vertical_channel == "truth" else 0))
    mean = nees.mean(axis=1)
    return float(((mean >= lo) & (mean <= hi)).mean())


def tracks(est, true):
    """(correlation, least-squares slope) of the fleet's estimates against the drawn values."""
    return float(np.corrcoef(est, true)[0, 1]), float(np.polyfit(true, est, 1)[0])


# --- (a) the z accelerometer scale factor of a free vertical channel
# ----------------------------------------

DVL_SCALED = DVL_AIDED.replace("{errors}", "").replace(
    'bias_sigma = "50 ug"', 'bias_sigma = "50 ug"\nscale_factor_sigma = "100 ppm"'
)


def test_accel_scale_factor_states_make_the_dvl_depth_case_consistent():
    """cruise-dvl-aided's inconsistency in small (DVL + depth, free vertical channel, 100 ppm
    accelerometer scale factors, 40 ships, 300 s): without scale-factor states the z bias state
    takes up s_z g and the fleet NEES grows to thousands (measured 15 -> 7.6e3, 3% of the epochs in
    the 99% band); with "accel" the 18-state NEES stays in its band (measured 16.4..18.2 in [15.7,
    20.5], every epoch) and the z scale factor, which the depth fixes observe through g, is
    estimated (measured corr 0.94, slope 0.90 against the drawn ones)."""
    runs = {}
    for states in ("", '["accel"]'):
        sc = cruise(
            with_states(DVL_SCALED, states),
            ships=40,
            duration="300 s",
            output="10 s",
            vertical="free",
        )
        runs[states] = sc, filter_buffers(sc, run_epochs(sc))
    sc0, aid0 = runs[""]
    sc1, aid1 = runs['["accel"]']
    assert sc0.filter.n_states == 15 and sc1.filter.n_states == 18
    assert (
        in_band(sc0, aid0["consistency/nees"]) < 0.1 and aid0["consistency/nees"][-1].mean() > 1e3
    )
    assert in_band(sc1, aid1["consistency/nees"]) >= 0.9
    assert np.isfinite(aid1["consistency/nees"]).all()
    true = draw_sensors(sc1, np.arange(sc1.ships))["accel_scale"][:, 2]
    corr, slope = tracks(aid1["estimate/accel_scale_z"][-1], true)
    assert corr > 0.85 and 0.75 < slope < 1.1, (corr, slope)
    assert aid1["sigma/accel_scale_z"][-1].mean() < 0.6 * 100e-6


# --- (b) horizontal accelerometer scale factors of a rolling, pitching ship
# ----------------------------------


def rolling(roll: str, pitch: str, ships: int = 30, duration: str = "600 s"):
    extra = with_states(
        DVL_AIDED.replace("{errors}", "").replace(
            'bias_sigma = "50 ug"', 'bias_sigma = "50 ug"\nscale_factor_sigma = "1000 ppm"'
        ),
        '["accel"]',
    )
    text = CRUISE.format(
        ships=ships, duration=duration, dt="10 ms", output="10 s", vertical="free", extra=extra
    )
    text = text.replace(
        'amplitude = "2 deg", period = "9 s"', f'amplitude = "{roll}", period = "9 s"'
    )
    text = text.replace(
        'amplitude = "1 deg", period = "7 s"', f'amplitude = "{pitch}", period = "7 s"'
    )
    return parse_scenario(text, "rolling.toml")


def test_roll_and_pitch_make_the_horizontal_accel_scale_factors_observable():
    """A body axis tilted by roll (pitch) senses g sin(roll) (g sin(pitch)): its scale-factor error,
    against the z one's, shows as a horizontal velocity error at the sway period, which the DVL
    sees. With 15 deg roll and 8 deg pitch (1000 ppm scale factors, 30 ships, 600 s) the y (x) sigma
    falls to 0.16 (0.35) of the prior and the estimates track the drawn values (measured corr 0.97
    (0.91), slope 0.91 (0.86)); with the calm 2 deg / 1 deg sway they stay near the prior (0.76,
    0.95) and do not (corr 0.27, 0.23); NEES in band at every epoch in both."""
    out = {}
    for label, (roll, pitch) in (("rolling", ("15 deg", "8 deg")), ("calm", ("2 deg", "1 deg"))):
        sc = rolling(roll, pitch)
        aid = filter_buffers(sc, run_epochs(sc))
        true = draw_sensors(sc, np.arange(sc.ships))["accel_scale"]
        out[label] = {
            ax: (
                aid[f"sigma/accel_scale_{ax}"][-1].mean() / 1000e-6,
                *tracks(aid[f"estimate/accel_scale_{ax}"][-1], true[:, a]),
            )
            for a, ax in enumerate("xy")
        }
        assert in_band(sc, aid["consistency/nees"]) >= 0.9, label
    r, c = out["rolling"], out["calm"]
    assert r["y"][0] < 0.25 and r["x"][0] < 0.5, r
    assert (
        r["y"][1] > 0.9 and r["x"][1] > 0.8 and 0.75 < r["y"][2] < 1.1 and 0.6 < r["x"][2] < 1.1
    ), r
    assert c["y"][0] > 0.6 and c["x"][0] > 0.8 and c["y"][1] < 0.7 and c["x"][1] < 0.7, c


# --- (c) the gyro z scale factor in turns
# -------------------------------------------------------------------


def test_gyro_z_scale_factor_is_observed_in_turns():
    """A full turn at 3 deg/s with a gyro z scale-factor error s leaves a heading error of s x 360
    deg, which the GNSS-aided filter sees in the next turn's acceleration: 4 alternating 360 deg
    turns (1000 ppm, 30 ships) bring the z sigma to < 0.15 of the prior (measured 0.07) and the
    estimates onto the drawn values (corr 0.998, slope 1.00); the x and y, which see only the small
    sway rates, stay above 0.6 of it."""
    turns = "".join(
        '[[motion.segment]]\nkind = "straight"\nduration = "40 s"\n[[motion.segment]]\nkind = '
        '"turn"\n'
        f'duration = "120 s"\nturn = "{360 if k % 2 == 0 else -360} deg"\n'
        for k in range(4)
    )
    extra = (
        LINEAR_GAUSSIAN.format(outage="")
        .replace('"2 arcmin"', '"10 arcmin"')
        .replace(
            'bias_sigma = "0.01 deg/h"',
            'bias_sigma = "0.01 deg/h"\nscale_factor_sigma = "1000 ppm"',
        )
    )
    text = CRUISE.format(
        ships=30,
        duration="680 s",
        dt="10 ms",
        output="10 s",
        vertical="truth",
        extra=with_states(extra, '["gyro"]'),
    )
    text = text.replace('[[motion.segment]]\nkind = "straight"\nduration = "680 s"\n', turns)
    sc = parse_scenario(text, "turns.toml")
    assert sc.filter.n_states == 18
    aid = filter_buffers(sc, run_epochs(sc))
    true = draw_sensors(sc, np.arange(sc.ships))["gyro_scale"]
    sigma = {ax: aid[f"sigma/gyro_scale_{ax}"][-1].mean() / 1000e-6 for ax in "xyz"}
    assert sigma["z"] < 0.15 and sigma["x"] > 0.6 and sigma["y"] > 0.6, sigma
    corr, slope = tracks(aid["estimate/gyro_scale_z"][-1], true[:, 2])
    assert corr > 0.98 and 0.9 < slope < 1.1, (corr, slope)
    assert in_band(sc, aid["consistency/nees"]) >= 0.9


# --- (d) the log scale factor with GNSS
# ---------------------------------------------------------------------

LOG_GNSS = (
    DVL_AIDED.replace('kind = "dvl"', 'kind = "log"')
    .replace("{errors}", 'scale_factor_sigma = "1 %"')
    .replace(
        "[filter]",
        '[[aiding]]\nkind = "gnss"\nrate = "1 Hz"\nposition_noise = "2 m"\n'
        'velocity_noise = "0.05 m/s"\n[filter]',
    )
)


def test_log_scale_factor_state_tracks_the_drawn_one():
    """A forward log (1 % scale factor per ship, white noise 0.01 m/s) with GNSS at 10 m/s: the
    log's reading is off by s v = 0.1 m/s per 1 %, the GNSS velocity tells it, so with "log" the
    filter's estimate is each ship's drawn scale factor (the draw taken independently from the numpy
    Philox twin, domain 7, draw 6, counter 0): its sigma at 0.014 of the 1 % prior after 300 s (30
    ships), estimates against the drawn values corr 0.99994, slope 0.9995, RMS residual 0.94 sigma;
    the NEES over 16 states in band at every epoch (16.0..17.8)."""
    sc = cruise(
        with_states(LOG_GNSS, '["log"]'), ships=30, duration="300 s", output="10 s", vertical="free"
    )
    assert sc.filter.n_states == 16 and sc.filter.log_scale_factor_sigma == pytest.approx(0.01)
    aid = filter_buffers(sc, run_epochs(sc))
    drawn = (
        0.01
        * philox.normal_pair(
            sc.seed, np.arange(sc.ships), 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
        )[0]
    )
    est = aid["estimate/log_scale"][-1]
    corr, slope = tracks(est, drawn)
    assert corr > 0.99 and 0.95 < slope < 1.05, (corr, slope)
    assert aid["sigma/log_scale"][-1].mean() < 0.1 * 0.01
    assert np.sqrt(np.mean((est - drawn) ** 2)) < 3.0 * aid["sigma/log_scale"][-1].mean()
    assert in_band(sc, aid["consistency/nees"]) >= 0.9


# --- store
# -------------------------------------------------------------------------------------------------


def test_scale_factor_channels_are_stored_only_when_states(tmp_path):
    """`run_fleet` stores estimate/ and sigma/ of the scale-factor states next to the 15's (the
    buffer's values; the sigmas at t = 0 the filter.*_scale_factor_sigma given), and no such channel
    when none is a state; the report still draws its aided pages."""
    from fleetins.engine import load_run, runner
    from fleetins.reports.generate import generate_report

    text = with_states(LOG_GNSS, '["log", "accel", "gyro"]').replace(
        "[filter]",
        '[filter]\ngyro_scale_factor_sigma = "100 ppm"\n'
        'accel_scale_factor_sigma = ["100 ppm", "100 ppm", "200 ppm"]\nlog_scale_factor_sigma = '
        '"0.5 %"',
    )
    sc = cruise(text, ships=3, duration="20 s", output="2 s", vertical="free")
    assert sc.filter.n_states == 22 and sc.filter.scale_factor_states == ("gyro", "accel", "log")
    runner.run_fleet(sc, tmp_path / "run", device="cpu", progress=False)
    run = load_run(tmp_path / "run")
    aid = filter_buffers(sc, run_epochs(sc))
    for name in ("gyro_scale_x", "accel_scale_z", "log_scale"):
        np.testing.assert_array_equal(run.estimate[name], aid[f"estimate/{name}"].T)
        np.testing.assert_array_equal(run.sigma[name], aid[f"sigma/{name}"].T)
    assert (
        run.sigma["gyro_scale_y"][0, 0] == pytest.approx(100e-6)
        and run.sigma["log_scale"][0, 0] == 0.005
    )
    assert run.sigma["accel_scale_z"][0, 0] == pytest.approx(200e-6)
    np.testing.assert_array_equal(run.sigma["accel_bias_z"], aid["sigma/accel_bias_z"].T)
    assert np.isfinite(run.consistency["nees"][...]).all()
    names = generate_report(tmp_path / "run", tmp_path / "report", progress=False)["summary"][
        "page_names"
    ]
    assert {"consistency_page", "nees_page"} <= set(names)
    plain = cruise(LOG_GNSS, ships=2, duration="4 s", output="2 s", vertical="free")
    runner.run_fleet(plain, tmp_path / "plain", device="cpu", progress=False)
    run = load_run(tmp_path / "plain")
    assert (
        "log_scale" not in run.sigma
        and "accel_scale_x" not in run.estimate
        and "accel_bias_x" in run.estimate
    )


# --- (e) bad input
# ----------------------------------------------------------------------------------------

BAD = [
    (LOG_GNSS, '["gyro", "temperature"]', "filter.scale_factor_states[1]", "not one of"),
    (LOG_GNSS, '["accel", "accel"]', "filter.scale_factor_states[1]", "given twice"),
    (LOG_GNSS, '"accel"', "filter.scale_factor_states", "array of strings"),
    (
        LINEAR_GAUSSIAN.format(outage=""),
        '["log"]',
        "filter.scale_factor_states",
        "needs a log or dvl",
    ),
    (
        LINEAR_GAUSSIAN.format(outage=""),
        '["log_misalignment"]',
        "filter.scale_factor_states",
        "needs a log or dvl",
    ),
    (LOG_GNSS, '["log_misalignment"]', "filter.log_misalignment_sigma", "must be > 0"),
    (
        LINEAR_GAUSSIAN.format(outage=""),
        '["accel"]',
        "filter.accel_scale_factor_sigma",
        "must be > 0",
    ),
]


@pytest.mark.parametrize("text, states, key, words", BAD)
def test_bad_scale_factor_input_names_file_and_key(text, states, key, words):
    with pytest.raises(ScenarioError) as err:
        cruise(with_states(text, states), duration="60 s", vertical="free")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("cruise.toml: " + key)


def test_cli_rejects_log_state_without_a_log_with_one_line_and_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        CRUISE.format(
            ships=2,
            duration="60 s",
            dt="10 ms",
            output="10 s",
            vertical="truth",
            extra=with_states(LINEAR_GAUSSIAN.format(outage=""), '["log"]'),
        )
    )
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "filter.scale_factor_states" in lines[0], (
        out.stderr
    )
    assert "Traceback" not in out.stderr


def test_scale_factor_run_is_independent_of_chunking():
    """With every optional state (25), the same ships advanced in one launch and in launches of one
    50 ms epoch each (half a propagation interval: the summed angle increments, the scale-factor
    estimates and P cross launches) give bit-identical epochs, every filter channel included."""
    from fleetins.engine.fleet import Fleet

    text = with_states(LOG_GNSS, '["gyro", "accel", "log", "log_misalignment"]').replace(
        "[filter]",
        '[filter]\ngyro_scale_factor_sigma = "100 ppm"\naccel_scale_factor_sigma = "100 ppm"\n'
        'log_misalignment_sigma = "1 mrad"',
    )
    sc = cruise(text, ships=4, duration="6 s", output="50 ms", vertical="free")
    assert sc.filter.n_states == 25
    whole = run_epochs(sc)
    fleet = Fleet(sc, 0, sc.ships, "cpu", chunk_epochs=1)
    fleet.start()
    parts = [fleet.output.epochs.numpy()[:, :1].copy()]
    for e in range(1, sc.epochs):
        fleet.advance((e - 1) * sc.output_every, sc.output_every)
        parts.append(fleet.output.epochs.numpy()[:, :1].copy())
    assert whole.shape[0] == N_OUTPUT_CHANNELS + len(aided_channels(sc.filter.scale_factor_states))
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)


# --- the log / DVL misalignment
# ----------------------------------------------------------------------------


def test_dvl_misalignment_states_track_the_drawn_ones():
    """A DVL misaligned by mu (2 mrad per axis per ship) reads (I - [mu x]) of the body velocity: at
    10 m/s the yaw angle mu_z shows on the starboard axis and the pitch angle mu_y on the down axis
    (mu_z v, -mu_y v), which GNSS velocity tells once heading is known, i.e. after turns (heading
    error and mu_z look alike on a straight course). 4 alternating 360 deg turns, 30 ships, with
    "log" and "log_misalignment": the y and z estimates track the drawn misalignment (numpy Philox
    twin, domain 7, draws 6-7 at counter 0; measured sigma 0.019 and 0.026 of the prior, corr 0.9998
    and 0.9997, slope 1.00), the roll angle mu_x (seen only through the small sway and heave
    velocities) much less (0.59 of the prior, corr 0.86); NEES over 19 states in band
    (18.2..19.8)."""
    turns = "".join(
        '[[motion.segment]]\nkind = "straight"\nduration = "40 s"\n[[motion.segment]]\nkind = '
        '"turn"\n'
        f'duration = "120 s"\nturn = "{360 if k % 2 == 0 else -360} deg"\n'
        for k in range(4)
    )
    extra = with_states(
        LOG_GNSS.replace('kind = "log"', 'kind = "dvl"\naxes = "xyz"').replace(
            'scale_factor_sigma = "1 %"',
            'scale_factor_sigma = "0.5 %"\nmisalignment_sigma = "2 mrad"',
        ),
        '["log", "log_misalignment"]',
    )
    text = CRUISE.format(
        ships=30, duration="680 s", dt="10 ms", output="10 s", vertical="free", extra=extra
    )
    text = text.replace('[[motion.segment]]\nkind = "straight"\nduration = "680 s"\n', turns)
    sc = parse_scenario(text, "dvl-turns.toml")
    assert sc.filter.n_states == 19 and sc.filter.log_misalignment_sigma == pytest.approx(2e-3)
    aid = filter_buffers(sc, run_epochs(sc))
    stream = philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
    e1 = philox.normal_pair(sc.seed, np.arange(sc.ships), 0, stream)
    e2 = philox.normal_pair(sc.seed, np.arange(sc.ships), 0, stream + 1)
    drawn = 2e-3 * np.stack([e1[1], e2[0], e2[1]], axis=1)
    out = {
        ax: (
            aid[f"sigma/log_misalignment_{ax}"][-1].mean() / 2e-3,
            *tracks(aid[f"estimate/log_misalignment_{ax}"][-1], drawn[:, a]),
        )
        for a, ax in enumerate("xyz")
    }
    assert out["y"][0] < 0.3 and out["z"][0] < 0.3, out
    assert out["y"][1] > 0.95 and out["z"][1] > 0.95 and 0.85 < out["z"][2] < 1.1, out
    assert in_band(sc, aid["consistency/nees"]) >= 0.9


def test_scale_factor_states_on_a_straight_course_warn():
    """Scale-factor states on straight and moored segments only: a warning naming
    filter.scale_factor_states (the run is legal: large sway observes them,
    test_roll_and_pitch_make_the_horizontal_accel_scale_factors_observable); a turn removes it."""
    text = LINEAR_GAUSSIAN.format(outage="").replace(
        "[filter]",
        '[filter]\nscale_factor_states = ["accel"]\naccel_scale_factor_sigma = "100 ppm"',
    )
    sc = cruise(text)
    assert [k for k, _ in sc.warnings] == ["filter.states", "filter.scale_factor_states"]
    assert "'accel'" in dict(sc.warnings)["filter.scale_factor_states"]
    turning = sc.text.replace(
        '[[motion.segment]]\nkind = "straight"\nduration = "600 s"',
        '[[motion.segment]]\nkind = "turn"\nduration = "60 s"\nturn = "90 deg"',
    )
    assert parse_scenario(turning, "turn.toml").warnings == ()
