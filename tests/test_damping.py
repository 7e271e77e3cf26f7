"""Classical marine damping ([damping], kernels/damping.py) against independent closed forms: the
damped Schuler loop's second-order response (natural frequency r sqrt(g / R), the configured damping
ratio) fitted to the stored velocity error, the undamped Schuler oscillation of the free INS, the
loop's steady state under a constant log scale-factor error (drawn per ship, taken from the numpy
Philox twin), the vertical loop's static gain under an accelerometer bias against the exponential
divergence of the free vertical channel, the off window, and bad input. Sensors are error-free
unless a case says otherwise; the equator keeps the Earth-rate (Foucault) coupling of the north and
east channels out of the single-channel closed forms."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from fleetins.engine.fleet import Fleet
from fleetins.engine.physics.channels import row
from fleetins.engine.physics.earth import earth_model
from fleetins.engine.scenario import ScenarioError, parse_scenario

SHIP = """
[run]
duration = "{duration}"
dt = "{dt}"
output_interval = "{output}"
vertical_channel = "{vertical}"
[fleet]
ships = {ships}
seed = 2718
[initial]
latitude = "{latitude}"
longitude = "10 deg"
course = "{course}"
speed = "10 m/s"
[[motion.segment]]
kind = "straight"
duration = "{duration}"
{extra}
"""

LOG = """
[[aiding]]
kind = "log"
rate = "1 Hz"
velocity_noise = "1e-6 m/s"
{log}
"""

DEPTH = """
[[aiding]]
kind = "depth"
rate = "1 Hz"
depth_noise = "1e-6 m"
"""

VELOCITY_ERROR = """
[initial_error]
velocity = ["0.1 m/s", "0.1 m/s", "0 m/s"]
"""


def ship(
    extra="",
    *,
    ships=2,
    duration="5000 s",
    dt="50 ms",
    output="20 s",
    vertical="truth",
    latitude="0 deg",
    course="0 deg",
):
    return parse_scenario(
        SHIP.format(
            ships=ships,
            duration=duration,
            dt=dt,
            output=output,
            vertical=vertical,
            latitude=latitude,
            course=course,
            extra=extra,
        ),
        "ship.toml",
    )


def damping(**keys):
    return "[damping]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in keys.items())


def run_epochs(sc, chunks=1):
    """(channels, epochs, ships) of a whole run, the time loop in `chunks` launches."""
    per = sc.epochs // chunks
    fleet = Fleet(sc, 0, sc.ships, "cpu", truth="per-ship", chunk_epochs=per)
    fleet.start()
    out = [fleet.output.epochs.numpy()[:, :1].copy()]
    steps = per * sc.output_every
    for c in range(chunks):
        fleet.advance(c * steps, steps)
        out.append(fleet.output.epochs.numpy().copy())
    return np.concatenate(out, axis=1)[:, : sc.epochs]


def schuler(sc):
    e = earth_model(sc.latitude, sc.height)
    return np.sqrt(e["gamma"] / e["R_M"]), np.sqrt(e["gamma"] / e["R_N"])


def fit_second_order(t, y):
    """zeta and omega_n of y = e^(-s t) (a cos(w t) + b sin(w t)) fitted by least squares (s, w
    free)."""

    def resid(p):
        s, w, a, b = p
        return np.exp(-s * t) * (a * np.cos(w * t) + b * np.sin(w * t)) - y

    p = least_squares(resid, [1e-4, 1.2e-3, y[0], 0.0], x_scale=[1e-4, 1e-3, 0.1, 0.1]).x
    s, w = p[0], abs(p[1])
    wn = np.hypot(s, w)
    return s / wn, wn, np.max(np.abs(resid(p))) / np.max(np.abs(y))


# --- horizontal: the damped Schuler loop
# ------------------------------------------------------------------------

SWAYING_DVL = (
    LOG.replace('kind = "log"', 'kind = "dvl"').format(log='lever_arm = ["10 m", "2 m", "6 m"]')
    + """
[oscillation]
roll = [ { amplitude = "5 deg", period = "10 s" } ]
pitch = [ { amplitude = "2 deg", period = "7 s" } ]
"""
)


@pytest.mark.parametrize(
    "reference, zeta, ratio, dt",
    [
        (LOG.format(log=""), 0.5, 1.0, "50 ms"),
        (LOG.format(log=""), 0.3, 1.5, "50 ms"),
        (SWAYING_DVL, 0.5, 1.0, "20 ms"),
    ],
    ids=["log", "log-faster-loop", "dvl-lever-arm-sway"],
)
def test_damped_schuler_loop_is_the_closed_form_second_order(reference, zeta, ratio, dt):
    """An initial velocity error (0.1 m/s N and E drawn per ship), error-free IMU and log (or a DVL
    10 m forward, 6 m below the IMU on a rolling and pitching hull, its lever-arm velocity w x l up
    to 0.5 m/s): the stored north and east velocity errors are e^(-zeta w_n t) sinusoids with w_n =
    r sqrt(g / R_M) (north), r sqrt(g / R_N) (east) and the configured zeta, fitted within 1 %
    (zeta; measured < 0.15 %) and 0.5 % (w_n; measured < 0.1 %) with a residual below 1 % of the
    peak."""
    sc = ship(
        VELOCITY_ERROR + reference + damping(damping_ratio=zeta, frequency_ratio=ratio), dt=dt
    )
    buf = run_epochs(sc)
    t = np.arange(sc.epochs) * sc.output_interval
    w_n, w_e = schuler(sc)
    for ch, w_s in (("vel_n", w_n), ("vel_e", w_e)):
        for s in range(sc.ships):
            fz, fw, res = fit_second_order(t, buf[row("error", ch)][:, s])
            assert (
                abs(fz - zeta) < 0.01 * zeta and abs(fw / (ratio * w_s) - 1.0) < 5e-3 and res < 0.01
            ), (ch, s, fz, fw, ratio * w_s, res)


def test_free_inertial_schuler_oscillation_is_undamped():
    """The same ships without [damping] (and its log): the velocity error oscillates at sqrt(g / R)
    with a fitted damping ratio below 2e-3 (the free Schuler loop; measured < 8e-4, against 0.3 and
    0.5 damped)."""
    sc = ship(VELOCITY_ERROR)
    buf = run_epochs(sc)
    t = np.arange(sc.epochs) * sc.output_interval
    w_n, w_e = schuler(sc)
    for ch, w_s in (("vel_n", w_n), ("vel_e", w_e)):
        for s in range(sc.ships):
            fz, fw, res = fit_second_order(t, buf[row("error", ch)][:, s])
            assert abs(fz) < 2e-3 and abs(fw / w_s - 1.0) < 5e-3 and res < 0.01, (
                ch,
                s,
                fz,
                fw,
                w_s,
                res,
            )


@pytest.mark.parametrize("ratio", [1.0, 2.0])
def test_constant_log_scale_factor_gives_the_closed_form_steady_state(ratio):
    """A log with a 1 % per-ship scale factor (the draw from the numpy Philox twin, domain 7 draw
    6), error-free IMU, course east at the equator (so the growing position error does not reach the
    heading through the Earth rate), zeta = 0.7: the loop's steady state under the reference error
    dv_r = s v (module docstring of kernels/damping.py, from s^2 + k_v s + r^2 w_s^2 = 0 with
    forcing (k_v s + k_p w_s^2) dv_r): east velocity error (1 - 1/r^2) dv_r, north tilt phi_N = k_v
    dv_r / (g r^2), and the position error dv_r ((1 - 1/r^2) t + 2 zeta / (r^3 w_s)): bounded at 2
    zeta dv_r / w_s for r = 1, drifting at 3/4 dv_r for r = 2."""
    from fleetins.engine.physics import philox

    zeta = 0.7
    sc = ship(
        LOG.format(log='scale_factor_sigma = "1 %"')
        + damping(damping_ratio=zeta, frequency_ratio=ratio),
        ships=4,
        duration="7000 s",
        course="90 deg",
    )
    buf = run_epochs(sc)
    scale, _ = philox.normal_pair(
        sc.seed, np.arange(sc.ships), 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
    )
    dv_r = 0.01 * scale * 10.0
    _, w_s = schuler(sc)
    g = earth_model(sc.latitude, sc.height)["gamma"]
    k_v = 2.0 * zeta * ratio * w_s
    t_end = sc.duration
    vel, att, pos = (buf[row("error", c)][-1] for c in ("vel_e", "att_n", "pos_e"))
    np.testing.assert_allclose(
        vel, (1.0 - 1.0 / ratio**2) * dv_r, atol=3e-3 * np.abs(dv_r).max() + 1e-6
    )
    np.testing.assert_allclose(att, k_v * dv_r / (g * ratio**2), rtol=2e-3)
    expected_pos = dv_r * ((1.0 - 1.0 / ratio**2) * t_end + 2.0 * zeta / (ratio**3 * w_s))
    np.testing.assert_allclose(pos, expected_pos, rtol=1e-2)
    assert np.abs(buf[row("error", "vel_n")][-1]).max() < 1e-9  # the north channel is not excited


# --- vertical channel
# --------------------------------------------------------------------------------------------

Z_BIAS = """
[imu.accel]
bias = ["0 m/s^2", "0 m/s^2", "1e-4 m/s^2"]
"""
DEPTH_10HZ = DEPTH.replace('rate = "1 Hz"', 'rate = "10 Hz"')


def vertical_run(extra):
    """A level ship at 70 deg (small Coriolis coupling of the vertical and east channels, 2 Omega
    cos L) with a 1e-4 m/s^2 z accelerometer bias: the up-acceleration error nabla_U = -1e-4
    m/s^2."""
    sc = ship(Z_BIAS + extra, duration="2000 s", output="10 s", vertical="free", latitude="70 deg")
    buf = run_epochs(sc)
    return (
        sc,
        np.arange(sc.epochs) * sc.output_interval,
        -buf[row("error", "pos_d")],
        -buf[row("error", "vel_d")],
    )


def test_free_vertical_channel_diverges_as_cosh():
    """No damping: dh = nabla_U / w_v^2 (cosh(w_v t) - 1), w_v^2 = -d(gamma)/dh of earth_model (the
    unstable gravity feedback), within 1 % of the peak over 2000 s (-511 m at the end)."""
    sc, t, dh, _ = vertical_run("")
    w_v = np.sqrt(-earth_model(sc.latitude, sc.height)["dgamma_dh"])
    ref = -1e-4 / w_v**2 * (np.cosh(w_v * t) - 1.0)
    for s in range(sc.ships):
        assert np.max(np.abs(dh[:, s] - ref)) < 0.01 * np.max(np.abs(ref)), (dh[-1, s], ref[-1])
    assert ref[-1] < -500.0


def test_second_order_vertical_damping_holds_the_static_gain():
    """Depth-damped, second order, tau = 100 s: the height error settles at the loop's static gain
    nabla_U tau^2 = -1 m and the up-velocity error at 2 nabla_U tau = -0.02 m/s, within 0.5 % (the
    stored height is the one just after a 10 Hz correction, (1 - k1 T) = 0.998 of the reading's)."""
    sc, t, dh, dv_up = vertical_run(
        DEPTH_10HZ
        + damping(horizontal="off", vertical="on", vertical_order=2, vertical_time_constant="100 s")
    )
    np.testing.assert_allclose(dh[-1], -1e-4 * 100.0**2, rtol=5e-3)
    np.testing.assert_allclose(dv_up[-1], 2.0 * -1e-4 * 100.0, rtol=5e-3)
    assert np.abs(dh).max() < 1.5  # bounded all along (free: -511 m)


def test_third_order_vertical_damping_removes_the_bias():
    """Third order (the integral takes up nabla_U): height and up-velocity errors tend to 0, below
    1e-4 of the second-order loop's -1 m and 5e-4 of its -0.02 m/s at 2000 s (20 tau; measured 9e-6
    m, 4.7e-6 m/s, what the Coriolis coupling with the slowly varying east error leaves)."""
    sc, t, dh, dv_up = vertical_run(
        DEPTH_10HZ + damping(horizontal="off", vertical="on", vertical_time_constant="100 s")
    )
    assert np.abs(dh[-1]).max() < 1e-4 and np.abs(dv_up[-1]).max() < 1e-5, (dh[-1], dv_up[-1])
    assert np.abs(dh).max() < 1.0


# --- off windows, chunking
# ---------------------------------------------------------------------------------------


def test_damping_off_window_is_free_inertial_then_damps():
    """Horizontal damping off for the first 2000 s: the errors there are the free INS's bit for bit
    (the free-inertial kernel), and once it is on the Schuler oscillation decays (|dv| at the end <
    10 % of the free's amplitude, whose oscillation goes on)."""
    free = run_epochs(ship(VELOCITY_ERROR, duration="7000 s"))
    sc = ship(
        VELOCITY_ERROR
        + LOG.format(log="")
        + damping()
        + 'horizontal_off = [ { start = "0 s", duration = "2000 s" } ]\n',
        duration="7000 s",
    )
    damped = run_epochs(sc)
    n = int(2000 / sc.output_interval)  # epochs before t = 2000 s, where the first correction lands
    for ch in ("vel_n", "vel_e", "att_n", "att_e", "pos_n", "pos_e"):
        np.testing.assert_array_equal(damped[row("error", ch)][:n], free[row("error", ch)][:n])
    amp = np.abs(free[row("error", "vel_n")]).max()
    assert (
        np.abs(damped[row("error", "vel_n")][-1]).max() < 0.1 * amp
    )  # envelope e^(-zeta w_s 5000 s) = 0.045
    assert np.abs(free[row("error", "vel_n")][-25:]).max() > 0.3 * amp


def test_damped_run_is_chunking_invariant():
    """Both loops carried across launches: one launch or five give the same bits."""
    sc = ship(
        VELOCITY_ERROR
        + Z_BIAS
        + LOG.format(log='scale_factor_sigma = "0.5 %"')
        + DEPTH
        + damping(vertical="on"),
        duration="1000 s",
        vertical="free",
    )
    np.testing.assert_array_equal(run_epochs(sc, 1), run_epochs(sc, 5))


# --- bad input ---

BAD = [
    (LOG.format(log="") + "[damping]\n[filter]\n", "damping", "not both"),
    (LOG.format(log="") + "[damping]\ndamping_rate = 0.5\n", "damping.damping_rate", "unknown key"),
    (
        LOG.format(log="") + "[damping]\ndamping_ratio = -0.5\n",
        "damping.damping_ratio",
        "must be > 0",
    ),
    (
        LOG.format(log="") + "[damping]\nfrequency_ratio = 0\n",
        "damping.frequency_ratio",
        "must be > 0",
    ),
    ("[damping]\n", "damping.horizontal", "needs an [[aiding]] of kind 'log' or 'dvl'"),
    (
        LOG.format(log="") + '[damping]\nvertical = "on"\n',
        "damping.vertical",
        "needs an [[aiding]] of kind 'depth'",
    ),
    (
        LOG.format(log="") + DEPTH + '[damping]\nvertical = "on"\nvertical_order = 4\n',
        "damping.vertical_order",
        "not one of 2, 3",
    ),
    (
        LOG.format(log="") + DEPTH + '[damping]\nvertical = "on"\nvertical_time_constant = "5 s"\n',
        "damping.vertical_time_constant",
        "too short",
    ),
    (
        LOG.format(log="")
        + '[damping]\nhorizontal_off = [ { start = "900 s", duration = "200 s" } ]\n',
        "damping.horizontal_off[0]",
        "outside the run",
    ),
    (
        LOG.format(log="") + '[damping]\nhorizontal = "off"\n',
        "damping.horizontal",
        "both loops are off",
    ),
    (
        '[[aiding]]\nkind = "gnss"\nrate = "1 Hz"\nposition_noise = "1 m"\n'
        + LOG.format(log="")
        + "[damping]\n",
        "aiding[0].kind",
        "not a [damping] reference",
    ),
]


@pytest.mark.parametrize("extra, key, words", BAD)
def test_bad_damping_input_names_file_and_key(extra, key, words):
    with pytest.raises(ScenarioError) as err:
        ship(extra, duration="1000 s", vertical="free")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("ship.toml: " + key)


def test_vertical_damping_needs_a_free_vertical_channel():
    with pytest.raises(ScenarioError) as err:
        ship(
            DEPTH + '[damping]\nhorizontal = "off"\nvertical = "on"\n',
            duration="1000 s",
            vertical="truth",
        )
    assert err.value.key == "run.vertical_channel"


def test_cli_rejects_damping_with_a_filter_in_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "bad.toml"
    path.write_text(
        SHIP.format(
            ships=2,
            duration="60 s",
            dt="10 ms",
            output="10 s",
            vertical="truth",
            latitude="0 deg",
            course="0 deg",
            extra=LOG.format(log="") + "[damping]\n[filter]\n",
        )
    )
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert (
        len(lines) == 1
        and str(path) in lines[0]
        and "damping" in lines[0]
        and "Traceback" not in out.stderr
    ), out.stderr
