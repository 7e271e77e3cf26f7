"""GNSS antenna lever arm, GNSS position bias (Gauss-Markov / random walk), per-ship drawn outages
and the heading reference of the per-ship Kalman filter (kernels/aiding.py antenna_update,
gnss_bias_advance, fix_due, heading_fix): measurement Jacobians against finite differences of the
exact measurement functions (float64 numpy, exact rotations, no code shared with the kernel), the
fleet's consistency (NEES against its chi-square band) with the lever arm modelled and ignored, the
bias sequence against its numpy twin, the drawn outage starts against their uniform law, and the
heading error of a moored fleet with and without a heading reference."""

import numpy as np
import pytest

from fleetins.engine.physics import philox
from fleetins.engine.physics.channels import row
from fleetins.engine.scenario import ScenarioError, parse_scenario
from aided_fixtures import aided_buffers, cruise, nees_band, rot as _rot, run_epochs

GNSS = """
[initial_error]
attitude = ["20 arcsec", "20 arcsec", "2 arcmin"]
velocity = ["0.05 m/s", "0.05 m/s", "0 m/s"]
position = ["3 m", "3 m", "0 m"]
[[aiding]]
kind = "gnss"
rate = "1 Hz"
position_noise = "2 m"
velocity_noise = "0.05 m/s"
{source}
[filter]
{filter}
[imu.gyro]
bias_sigma = "0.01 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
noise = "20 ug/sqrt(Hz)"
"""


def gnss_cruise(source="", filt="", **kw):
    return cruise(GNSS.format(source=source, filter=filt), **kw)


def fraction_inside(sc, buf, dof=13):
    nees = aided_buffers(buf)["consistency/nees"]
    assert np.isfinite(nees).all()
    lo, hi = nees_band(sc.ships, dof)
    mean = nees.mean(axis=1)
    return float(((mean >= lo) & (mean <= hi)).mean()), mean, hi


# --- measurement Jacobians
# ---------------------------------------------------------------------------------------


def _kernel_rows(C, lever, w_eb, r_m, to_east):
    import warp as wp

    from fleetins.kernels.aiding import (
        antenna_position_jacobian,
        antenna_velocity_jacobian,
        heading_jacobian,
    )

    @wp.kernel
    def rows(
        C: wp.array(dtype=wp.mat33d),
        lever: wp.array(dtype=wp.vec3d),
        w: wp.array(dtype=wp.vec3d),
        r_m: wp.float64,
        to_east: wp.float64,
        out: wp.array2d(dtype=wp.float64),
    ):
        a = wp.tid()
        hp = antenna_position_jacobian(C[0], lever[0], a, r_m, to_east)
        hv = antenna_velocity_jacobian(C[0], w[0], lever[0], a)
        hh = heading_jacobian(C[0])
        for k in range(15):
            out[a, k] = hp[k]
            out[3 + a, k] = hv[k]
            if a == 0:
                out[6, k] = hh[k]

    out = wp.zeros((7, 15), dtype=wp.float64, device="cpu")
    arr = lambda x, t: wp.array([x], dtype=t, device="cpu")  # noqa: E731
    wp.launch(
        rows,
        dim=3,
        device="cpu",
        inputs=[arr(C, wp.mat33d), arr(lever, wp.vec3d), arr(w_eb, wp.vec3d), r_m, to_east, out],
    )
    return out.numpy()


def _measured(x, C, lever, w_eb, r_m, to_east):
    """The exact antenna position offset (N, E, D, m), antenna velocity and heading the filter
    predicts with the error state x (phi, dv, dL, dlam, dh up, eps, nabla): C_b^n(nav) = exp(-[phi
    x]) C_b^n, the body rate seen with the gyro-bias residual eps."""
    C_nav = _rot(-x[:3]) @ C
    pos = np.array([r_m * x[6], to_east * x[7], -x[8]]) + C_nav @ lever
    vel = x[3:6] + C_nav @ np.cross(w_eb + x[9:12], lever)
    return np.concatenate([pos, vel, [np.arctan2(C_nav[1, 0], C_nav[0, 0])]])


def test_antenna_and_heading_jacobians_match_finite_differences():
    """The rows of the antenna position (N, E, D), antenna velocity and heading measurements equal
    central differences of the exact measurement functions in all 15 error states to 1e-7 relative,
    at random attitudes (pitch up to ~60 deg, where the heading row's tilt terms are large), lever
    arms and body rates."""
    rng = np.random.default_rng(7)
    r_m, to_east = 6.37e6, 4.9e6
    for _ in range(5):
        C = _rot(rng.normal(size=3))
        lever = rng.normal(scale=10.0, size=3)
        w_eb = rng.normal(scale=0.2, size=3)
        H = _kernel_rows(C, lever, w_eb, r_m, to_east)
        scales = np.array([1e-6] * 3 + [1e-4] * 3 + [1e-9, 1e-9, 1e-3] + [1e-8] * 3 + [1e-6] * 3)
        fd = np.zeros((7, 15))
        for k in range(15):
            e = np.zeros(15)
            e[k] = scales[k]
            fd[:, k] = (
                _measured(e, C, lever, w_eb, r_m, to_east)
                - _measured(-e, C, lever, w_eb, r_m, to_east)
            ) / (2 * scales[k])
        for r in range(7):
            np.testing.assert_allclose(
                H[r], fd[r], rtol=1e-6, atol=1e-7 * np.abs(fd[r]).max(), err_msg=str(r)
            )


# --- lever arm
# --------------------------------------------------------------------------------------------------

MAST = 'lever_arm = ["5 m", "0 m", "-20 m"]'


@pytest.mark.slow
def test_mast_lever_arm_modelled_is_consistent_and_ignored_is_biased():
    """A 20 m mast (antenna 20 m above and 5 m forward of the IMU) on a ship rolling 2 deg / 9 s and
    pitching 1 deg / 7 s: the antenna sways at up to 0.5 m/s, ten times the fix's 0.05 m/s noise.
    Modelled (the filter told the lever arm): the fleet-mean NEES over the 13 states lies in the
    chi-square 99% band at >= 90% of the epochs (measured: 31 of 31 epochs, NEES / dof 0.92..1.02
    after the first minute, 120 ships, 300 s). Ignored (filter.gnss_lever_arm = 0): the NEES is
    above the band's top (1.09 dof) at every epoch after the first minute (measured 30..63 x dof),
    and the INS position is pulled onto the antenna: the fleet-mean horizontal position error at the
    end is the lever arm's horizontal projection C_b^n l = 5 m along the course (30 deg: 4.33 m N,
    2.5 m E; measured 4.33, 2.27) within 0.5 m, where the modelled fleet's is within 0.5 m of zero
    (measured 0.02, 0.05)."""
    modelled = gnss_cruise(MAST, ships=120, duration="300 s", output="10 s")
    ignored = gnss_cruise(
        MAST, 'gnss_lever_arm = "0 m"', ships=120, duration="300 s", output="10 s"
    )
    assert (
        modelled.filter.gnss_lever_arm == (5.0, 0.0, -20.0)
        and ignored.filter.gnss_lever_arm == (0.0,) * 3
    )
    buf = run_epochs(modelled)
    inside, mean, hi = fraction_inside(modelled, buf)
    assert inside >= 0.9, mean
    end = np.array([buf[row("error", c)][-1].mean() for c in ("pos_n", "pos_e")])
    assert np.abs(end).max() < 0.5, end
    buf = run_epochs(ignored)
    _, mean, hi = fraction_inside(ignored, buf)
    assert (mean[6:] > hi).all(), mean
    end = np.array([buf[row("error", c)][-1].mean() for c in ("pos_n", "pos_e")])
    expected = 5.0 * np.array([np.cos(np.radians(30.0)), np.sin(np.radians(30.0))])
    np.testing.assert_allclose(end, expected, atol=0.5)


# --- GNSS position bias
# ------------------------------------------------------------------------------------------


def bias_twin(sc, ships, k_end):
    """The numpy twin of kernels/aiding.py gnss_bias_advance: each ship's bias (ships, fix slots, 3)
    at the fix slots k = fix_every .. k_end, from the Philox draws 8-9 (start) and 10-11 (driving
    noise) of domain 7."""
    import math

    g = next(a for a in sc.aiding if a.kind == "gnss")
    ships = np.asarray(ships)
    z1 = philox.normal_pair(sc.seed, ships, 0, philox.stream_id(7, 8))
    z2 = philox.normal_pair(sc.seed, ships, 0, philox.stream_id(7, 9))
    b = np.stack([z1[0], z1[1], z2[0]], axis=1) * np.asarray(g.position_bias_sigma)
    tau = g.position_bias_correlation_time
    a = math.exp(-g.interval / tau) if tau > 0 else 1.0
    step = (
        np.asarray(g.position_bias_sigma) * math.sqrt(1 - a * a)
        if tau > 0
        else np.asarray(g.position_bias_random_walk) * math.sqrt(g.interval)
    )
    out = []
    for k in range(g.every, k_end + 1, g.every):
        w1 = philox.normal_pair(sc.seed, ships, k, philox.stream_id(7, 10))
        w2 = philox.normal_pair(sc.seed, ships, k, philox.stream_id(7, 11))
        b = a * b + np.stack([w1[0], w1[1], w2[0]], axis=1) * step
        out.append(b)
    return np.stack(out, axis=1)


@pytest.mark.slow
def test_gnss_bias_enters_the_fixes_and_inflated_r_is_inconsistent_when_correlated():
    """A per-ship Gauss-Markov GNSS position bias (sigma 3 m, the filter told R = 2^2 + 3^2 m^2 per
    axis, white), 100 ships, 300 s:
    * correlation time 0.2 s (five times shorter than the 1 s fix interval: the fixes' errors are
      independent, the inflated R is the truth): the fleet NEES lies in the chi-square 99% band at
      >= 90% of the epochs (measured 31 of 31, NEES / dof 0.96..1.02);
    * correlation time 3000 s (ten times the run): the bias is a near-constant per ship that no
      averaging of fixes removes, but the filter's position sigma shrinks as if it did: the NEES is
      above the band's top (1.10 dof) at every epoch after the first minute (measured 7.6..20 x
      dof), and each ship's horizontal position error at the end follows its own bias as the numpy
      twin of the Philox draws gives it, averaged over the last 100 fixes (a velocity-aided filter
      averages the fixes, recent ones weighted more): regression slope within 0.85..1.15 and
      correlation > 0.95 (whole-run mean, measured: 0.98 / 0.99 N, 1.01 / 0.99 E);
    * a random walk (correlation time "inf", 0.1 m/sqrt(s) from a 1 m start) through the same twin
      (a = 1): the same (measured 1.01 / 0.99 N and E; against the whole-run mean 1.15 / 0.92: the
      walk moves within the run and the filter forgets the early fixes); NEES 3.4..13 x dof."""
    source = 'position_bias_sigma = ["3 m", "3 m", "3 m"]\nposition_bias_correlation_time = "{tau}"'
    white = gnss_cruise(source.format(tau="0.2 s"), ships=100, duration="300 s", output="10 s")
    assert white.filter.position_noise == pytest.approx((np.hypot(2, 3),) * 3)
    inside, mean, _ = fraction_inside(white, run_epochs(white))
    assert inside >= 0.9, mean
    slow = gnss_cruise(source.format(tau="3000 s"), ships=100, duration="300 s", output="10 s")
    walk = gnss_cruise(
        'position_bias_sigma = "1 m"\nposition_bias_correlation_time = "inf"\n'
        'position_bias_random_walk = "0.1 m/sqrt(s)"',
        ships=100,
        duration="300 s",
        output="10 s",
    )
    for sc in (slow, walk):
        buf = run_epochs(sc)
        if sc is slow:
            _, mean, hi = fraction_inside(slow, buf)
            assert (mean[6:] > hi).all(), mean
        bias = bias_twin(sc, np.arange(sc.ships), sc.steps)[:, -100:].mean(axis=1)
        for a, ch in enumerate(("pos_n", "pos_e")):
            err = buf[row("error", ch)][-1]
            slope = np.polyfit(bias[:, a], err, 1)[0]
            assert 0.85 < slope < 1.15 and np.corrcoef(bias[:, a], err)[0, 1] > 0.95, (ch, slope)


# --- drawn outages
# -----------------------------------------------------------------------------------------------

DRAWN = 'outage = [ { start_within = ["8 s", "16 s"], duration = "4 s" } ]'


def test_drawn_outage_starts_are_uniform_and_keyed_by_ship():
    """Drawn starts (start_within = [1800 s, 2400 s]) of 4000 ships pass a Kolmogorov-Smirnov test
    against U(1800, 2400) (p > 0.01); drawn durations ([200 s, 400 s]) against U(200, 400); a ship's
    window is the same drawn alone or in any block of ships (keyed by the global ship id)."""
    from scipy.stats import kstest

    from fleetins.engine.physics.draws import draw_outages

    sc = gnss_cruise(
        'outage = [ { start_within = ["1800 s", "2400 s"], duration_within = ["200 s", "400 s"] '
        "} ]",
        duration="3600 s",
    )
    o = next(a for a in sc.aiding if a.kind == "gnss").outages
    ships = np.arange(4000)
    start, stop = draw_outages(sc.seed, ships, o)
    assert kstest(start[0], "uniform", args=(1800.0, 600.0)).pvalue > 0.01
    assert kstest(stop[0] - start[0], "uniform", args=(200.0, 200.0)).pvalue > 0.01
    alone = draw_outages(sc.seed, ships[1234:1240], o)
    np.testing.assert_array_equal(alone[0], start[:, 1234:1240])
    np.testing.assert_array_equal(alone[1], stop[:, 1234:1240])


def test_drawn_outages_drop_each_ships_own_fixes_whatever_the_chunking():
    """8 ships with an outage drawn in [8 s, 16 s] for 4 s: the epochs (1 s, each a fix instant)
    whose filter position sigma grows instead of shrinking are exactly each ship's fix instants
    inside its own drawn window (engine/physics/draws.py draw_outages); the run advanced one epoch
    per launch is bit-identical to one launch."""
    from fleetins.engine.fleet import Fleet
    from fleetins.engine.physics.draws import draw_outages

    sc = gnss_cruise(DRAWN, ships=8, duration="30 s", output="1 s")
    whole = run_epochs(sc)
    fleet = Fleet(sc, 0, sc.ships, "cpu", chunk_epochs=1)
    fleet.start()
    parts = [fleet.output.epochs.numpy()[:, :1].copy()]
    for e in range(1, sc.epochs):
        fleet.advance((e - 1) * sc.output_every, sc.output_every)
        parts.append(fleet.output.epochs.numpy()[:, :1].copy())
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    sigma = aided_buffers(whole)["sigma/pos_n"]
    grows = sigma[1:] > sigma[:-1]
    start, stop = draw_outages(sc.seed, np.arange(sc.ships), next(a for a in sc.aiding).outages)
    t = np.arange(1, sc.epochs)[:, None] * 1.0
    k = np.rint(t / sc.dt)
    missing = (k >= np.ceil(start[0] / sc.dt - 1e-9)) & (k < np.ceil(stop[0] / sc.dt - 1e-9))
    np.testing.assert_array_equal(grows, missing)
    assert len({tuple(m) for m in missing.T}) > 4  # the ships' windows differ


# --- heading reference
# -------------------------------------------------------------------------------------------

MOORED_HEADING = """
[run]
duration = "600 s"
dt = "10 ms"
output_interval = "10 s"
vertical_channel = "truth"
[fleet]
ships = 64
seed = 78
[initial]
latitude = "45 deg"
longitude = "10 deg"
course = "60 deg"
[[motion.segment]]
kind = "moored"
duration = "600 s"
[oscillation]
roll = [ { amplitude = "2 deg", period = "9 s" } ]
pitch = [ { amplitude = "1 deg", period = "7 s" } ]
yaw = [ { amplitude = "0.5 deg", period = "11 s" } ]
[imu.gyro]
bias_sigma = "0.05 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "100 ug"
noise = "20 ug/sqrt(Hz)"
[filter]
[alignment]
duration = "600 s"
coarse = "60 s"
"""

HEADING = """
[[aiding]]
kind = "heading"
rate = "1 Hz"
heading_noise = "0.1 deg"
heading_bias_sigma = "0.03 deg"
"""


@pytest.mark.slow
def test_heading_reference_brings_heading_to_the_reference_level():
    """A swaying moored fleet aligned 60 s coarse + 540 s fine (64 ships, gyro bias sigma 0.05
    deg/h): alone, its heading error is the gyrocompass limit eps_E / (Omega cos L) (fleet RMS
    measured 0.254 deg; the limit of the drawn biases 0.255 deg, correlation 0.99; sigma_eps /
    (Omega cos 45) = 0.27 deg). With a 1 Hz heading reference (white 0.1 deg, per-ship constant bias
    sigma 0.03 deg, the filter told their rss as white noise) the heading follows the reference:
    each ship's phi_D is minus its drawn reference bias (phi_D = -d psi; the numpy twin of draw 13)
    within the white noise averaged over the fixes, RMS residual < 0.01 deg (measured 0.005 deg; 0.1
    deg / sqrt(540) = 0.004 deg), and the fleet RMS is within 25% of the bias sigma (measured 0.029
    deg), nearly ten times below the gyrocompass limit."""
    alone = parse_scenario(MOORED_HEADING, "moored.toml")
    aided = parse_scenario(MOORED_HEADING + HEADING, "moored.toml")
    deg = np.pi / 180.0
    err_alone = run_epochs(alone)[row("error", "att_d")][-1]
    err = run_epochs(aided)[row("error", "att_d")][-1]
    z = philox.normal_pair(aided.seed, np.arange(aided.ships), 0, philox.stream_id(7, 13))[0]
    bias = 0.03 * deg * z
    assert np.sqrt(np.mean(err_alone**2)) > 0.2 * deg
    assert np.sqrt(np.mean((err + bias) ** 2)) < 0.01 * deg, (err + bias) / deg
    assert abs(np.sqrt(np.mean(err**2)) / (0.03 * deg) - 1.0) < 0.25
    assert np.sqrt(np.mean(err_alone**2)) > 5 * np.sqrt(np.mean(err**2))


# --- bad input
# --------------------------------------------------------------------------------------------------

BAD = [
    ('lever_arm = ["5 m", "-20 m"]', "", "aiding[0].lever_arm", "array of 3"),
    (
        'position_bias_sigma = "-1 m"\nposition_bias_correlation_time = "60 s"',
        "",
        "aiding[0].position_bias_sigma",
        ">= 0",
    ),
    (
        'position_bias_sigma = "1 m"\nposition_bias_correlation_time = "-60 s"',
        "",
        "aiding[0].position_bias_correlation_time",
        "> 0",
    ),
    ('position_bias_correlation_time = "60 s"', "", "aiding[0].position_bias_sigma", "missing"),
    (
        'position_bias_sigma = "1 m"\nposition_bias_correlation_time = "60 '
        's"\nposition_bias_random_walk = "1 m/sqrt(h)"',
        "",
        "aiding[0].position_bias_random_walk",
        '"inf"',
    ),
    (
        'position_bias_random_walk = "-1 m/sqrt(h)"',
        "",
        "aiding[0].position_bias_random_walk",
        ">= 0",
    ),
    (
        'outage = [ { start_within = ["250 s", "400 s"], duration = "10 s" } ]',
        "",
        "aiding[0].outage[0]",
        "outside the run",
    ),
    (
        'outage = [ { start_within = ["200 s", "100 s"], duration = "10 s" } ]',
        "",
        "aiding[0].outage[0].start_within",
        "reversed",
    ),
    (
        'outage = [ { start_within = ["100 s"], duration = "10 s" } ]',
        "",
        "aiding[0].outage[0].start_within",
        "array of 2",
    ),
    (
        'outage = [ { start = "100 s", start_within = ["100 s", "120 s"], duration = "10 s" } ]',
        "",
        "aiding[0].outage[0].start",
        "one of them",
    ),
    (
        'outage = [ { start_within = ["100 s", "120 s"], duration_within = ["0 s", "10 s"] } ]',
        "",
        "aiding[0].outage[0].duration_within",
        "> 0",
    ),
    (
        'outage = [ { start_within = ["100 s", "120 s"] } ]',
        "",
        "aiding[0].outage[0].duration",
        "missing",
    ),
    ("", 'gnss_lever_arm = ["1 m", "2 m"]', "filter.gnss_lever_arm", "array of 3"),
    ('heading_noise = "0.1 deg"', "", "aiding[0].heading_noise", "not a key of kind 'gnss'"),
]


@pytest.mark.parametrize("source, filt, key, words", BAD)
def test_bad_gnss_input_names_file_and_key(source, filt, key, words):
    with pytest.raises(ScenarioError) as err:
        gnss_cruise(source, filt, duration="300 s")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("cruise.toml: " + key)


BAD_HEADING = [
    ('heading_noise = "0.1 deg"', 'heading_noise = "-0.1 deg"', "aiding[0].heading_noise", "> 0"),
    (
        'heading_bias_sigma = "0.03 deg"',
        'heading_bias_sigma = "-0.03 deg"',
        "aiding[0].heading_bias_sigma",
        ">= 0",
    ),
    (
        'heading_noise = "0.1 deg"',
        'heading_noise = "0.1 deg"\nposition_noise = "1 m"',
        "aiding[0].position_noise",
        "not a key of kind 'heading'",
    ),
    (
        'heading_noise = "0.1 deg"',
        'heading_noise = "0.1 deg"\nlever_arm = "1 m"',
        "aiding[0].lever_arm",
        "not a key of kind 'heading'",
    ),
    (
        'rate = "1 Hz"',
        'rate = "1 Hz"\noutage = [ { start = "1 s", duration = "1 s" } ]',
        "aiding[0].outage",
        "not a key of kind 'heading'",
    ),
    ("[filter]", '[filter]\nheading_noise = "-1 deg"', "filter.heading_noise", ">= 0"),
    ("[filter]", '[filter]\nheading_noise = "0 deg"', "filter.heading_noise", "> 0"),
]


@pytest.mark.parametrize("old, new, key, words", BAD_HEADING)
def test_bad_heading_input_names_file_and_key(old, new, key, words):
    text = (MOORED_HEADING + HEADING).replace(old, new, 1)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "moored.toml")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("moored.toml: " + key)


def test_bad_input_exits_2_with_one_line(tmp_path):
    """`fleetins check` of a reversed start_within: exit 2 and one stderr line naming the file and
    key."""
    import subprocess
    import sys

    sc_text = gnss_cruise(DRAWN, duration="30 s", output="1 s").text.replace(
        '["8 s", "16 s"]', '["16 s", "8 s"]'
    )
    path = tmp_path / "bad.toml"
    path.write_text(sc_text)
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}: aiding[0].outage[0].start_within: reversed" in lines[0], (
        out.stderr
    )


def test_outage_report_follows_each_ships_own_drawn_start(tmp_path):
    """reports/aided.py through a stored run whose outage is drawn per ship (start in [60 s, 100 s],
    60 s long, 40 ships): `outages` gives each ship its draw, and `outage_prediction` starts each
    ship's error at its own start, so the fleet RMS horizontal error follows the free-inertial
    prediction started from the errors at those starts: within 0.7..1.4 of it at the end (measured
    0.99). A common start at the envelope's 60 s (as the report had it) mixes ships still aided for
    up to 40 s: the same ratio is then below 0.75 (measured 0.53)."""
    from fleetins.engine import load_run, runner
    from fleetins.engine.physics.draws import draw_outages
    from fleetins.reports.aided import outage_prediction, outages

    sc = gnss_cruise(
        'outage = [ { start_within = ["60 s", "100 s"], duration = "60 s" } ]',
        ships=40,
        duration="200 s",
        output="2 s",
    )
    runner.run_fleet(sc, tmp_path / "run", device="cpu", progress=False)
    run = load_run(tmp_path / "run")
    (w,) = outages(run)
    start, stop = draw_outages(sc.seed, np.arange(sc.ships), next(a for a in sc.aiding).outages)
    np.testing.assert_array_equal(w["starts"], start[0])
    r = outage_prediction(run, w)
    assert len(r["t"]) == 30 and r["t"][-1] == 58.0
    ratio = r["rms"][-1] / r["pred_rms"][-1]
    common = outage_prediction(
        run, {**w, "starts": np.full(sc.ships, 60.0), "stops": np.full(sc.ships, 120.0)}
    )
    assert 0.7 < ratio < 1.4, (r["rms"], r["pred_rms"])
    assert common["rms"][-1] / common["pred_rms"][-1] < 0.75
