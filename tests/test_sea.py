"""The [sea]: spectra, sea-state codes, response operators, the realised fleet's statistics, the
kernels' spline truth, the error-free floor on a sea, determinism, shared truth and bad input.

Independent references: the spectra's closed-form moments (m0 = Hs^2 / 16) and DNV's JONSWAP
normalisation; the roll RAO against a numerical integration of the oscillator ODE (scipy DOP853);
heave and pitch against a direct numerical average / least-squares fit of the wave surface over the
hull; the realised variance against the sampling distribution of a random-phase sum (E X^2 = sum A^2
/ 2, Var X^2 = 2 (sum A^2/2)^2 - 3/8 sum A^4); the kernels' truth against the host-side exact
sinusoid sum, within the quintic Hermite error bound."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from fleetins.engine.fleet import truth_blocks
from fleetins.engine.physics import sea
from fleetins.engine.physics.constants import G0
from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import ScenarioError, load_scenario, parse_scenario
from fleetins.engine.store import load_run
from test_engine import assert_bit_identical, store_arrays

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "scenarios" / "cruise-sea-state-5.toml"

BASE = """
[run]
duration = "20 s"
dt = "2 ms"
output_interval = "1 s"
[fleet]
ships = 4
seed = 7
[initial]
latitude = "55 deg"
longitude = "5 deg"
course = "45 deg"
speed = "16 kn"
[sea]
sea_state = 5
relative_heading = "135 deg"
"""


def sea_scenario(extra: str = "", text: str = BASE, **overrides):
    return parse_scenario(text.replace("[sea]", "[sea]\n" + extra), "sea.toml", **overrides)


# -------------------------------------------------------------------------------------------
# spectra, codes
@pytest.mark.parametrize("name", sea.SPECTRA)
def test_spectrum_zeroth_moment_and_equal_energy_bins(name):
    hs, tp, n = 3.25, 9.7, 32
    w = np.linspace(1e-6, 60 * 2 * math.pi / tp, 600_001)
    m0 = np.trapezoid(sea.spectrum(name, w, hs, tp), w)
    assert m0 == pytest.approx(hs**2 / 16, rel=1e-5)  # Hs = 4 sqrt(m0)
    omega, a, edges = sea.equal_energy_bins(name, hs, tp, n)
    assert a == pytest.approx(hs / math.sqrt(8 * n))
    for lo, hi, centre in zip(edges[:-1], edges[1:], omega):
        hi_ = min(hi, w[-1])
        energy = quad(lambda x: sea.spectrum(name, x, hs, tp), lo, hi_, limit=200)[0]
        assert energy == pytest.approx(m0 / n, rel=2e-3)
        assert lo < centre < hi


def test_jonswap_normalisation_is_dnvs_to_one_percent():
    for gamma in (1.0, 2.0, 3.3, 5.0):
        assert sea.jonswap_normalisation(9.7, gamma) == pytest.approx(
            1 - 0.287 * math.log(gamma), rel=0.012
        )
    w = np.linspace(0.3, 3.0, 5)  # gamma = 1 is Pierson-Moskowitz
    assert np.allclose(sea.jonswap(w, 2.0, 8.0, 1.0), sea.pierson_moskowitz(w, 2.0, 8.0), rtol=1e-9)


def test_wmo_sea_state_codes():
    assert sea.sea_state(5) == (3.25, 9.7)
    assert sea.sea_state(4) == (1.875, 8.8)
    assert sea.sea_state(8) == (11.5, 16.4)
    assert sea.sea_state(0)[0] == 0.0
    hs, tp = sea.sea_state(1)
    u = math.sqrt(hs * G0 / 0.21)  # fully developed PM: Hs = 0.21 U^2 / g, wp = 0.877 g / U
    assert (hs, tp) == (0.05, pytest.approx(2 * math.pi / (0.877 * G0 / u)))
    for code in range(9):
        lo, hi = sea.WMO_HS_RANGE[code]
        assert lo <= sea.sea_state(code)[0] <= hi


def test_imo_roll_periods_of_the_presets():
    assert sea.ship_preset("frigate").roll_period == pytest.approx(
        2 * (0.373 + 0.023 * 14 / 4.5 - 0.043 * 1.2) * 14 / math.sqrt(1.2)
    )
    assert 9.0 < sea.ship_preset("frigate").roll_period < 12.0
    assert 5.0 < sea.ship_preset("small").roll_period < 8.0
    assert sea.ship_preset("frigate", roll_period=12.0).roll_period == 12.0


# -------------------------------------------------------------------------------------------
# response (RAOs)
@pytest.mark.parametrize(
    "period, zeta, omega", [(10.0, 0.1, 0.4), (10.0, 0.1, 2 * math.pi / 10), (6.4, 0.05, 1.5)]
)
def test_roll_rao_matches_the_damped_oscillator(period, zeta, omega):
    """Steady state of phi'' + 2 zeta wn phi' + wn^2 phi = wn^2 cos(omega t), integrated
    numerically."""
    wn = 2 * math.pi / period

    def rhs(t, y):
        return [y[1], wn**2 * math.cos(omega * t) - 2 * zeta * wn * y[1] - wn**2 * y[0]]

    t_settle = 25 / (zeta * wn)  # the transient decays as exp(-zeta wn t): e^-25
    t = np.linspace(t_settle, t_settle + 4 * math.pi / omega, 2001)
    sol = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], method="DOP853", t_eval=t, rtol=1e-11, atol=1e-13)
    h = sea.roll_response(omega, period, zeta)
    expected = np.real(h * np.exp(1j * omega * t))
    assert np.max(np.abs(sol.y[0] - expected)) < 1e-7 * max(1.0, abs(h))


@pytest.mark.parametrize("beta_deg", [180.0, 135.0, 30.0])
@pytest.mark.parametrize("wave_period", [4.0, 9.7, 20.0])
def test_heave_pitch_surge_yaw_are_the_hull_averages_of_the_wave(beta_deg, wave_period):
    """Quasi-static operators against a direct numerical fit of the wave over the hull length at t =
    0: heave = mean of the surface, pitch = least-squares slope, surge/sway = mean particle
    displacement, yaw = slope of the sway displacement (unit wave, phase 0.3 at the reference point;
    Smith factor included)."""
    ship = sea.ship_preset("frigate")
    omega = 2 * math.pi / wave_period
    k, beta, phase = omega**2 / G0, math.radians(beta_deg), 0.3
    kappa, half = math.exp(-k * ship.draft), 0.5 * ship.length
    big_omega, c = sea.response_coefficients(np.array([omega]), np.array([beta]), 0.0, ship)
    channel = np.real(c[:, 0] * np.exp(1j * phase))  # channel values at t = 0
    # wave phase theta(x) = phase' + k_x x with zeta = cos(theta); at U = 0, theta(t) = -(omega t +
    # phase)
    theta = lambda x: -phase + k * math.cos(beta) * x  # noqa: E731
    mean = lambda f: quad(f, -half, half)[0] / ship.length  # noqa: E731
    slope = lambda f: (
        quad(lambda x: x * f(x), -half, half)[0] / quad(lambda x: x * x, -half, half)[0]
    )  # noqa: E731
    heave_up = kappa * mean(lambda x: math.cos(theta(x)))
    pitch = kappa * slope(lambda x: math.cos(theta(x)))
    along = lambda x: -kappa * math.sin(theta(x))  # noqa: E731  particle displacement along the wave's travel
    assert channel[5] == pytest.approx(-heave_up, abs=1e-12)
    assert channel[1] == pytest.approx(pitch, abs=1e-12)
    assert channel[3] == pytest.approx(math.cos(beta) * mean(along), abs=1e-12)
    assert channel[4] == pytest.approx(math.sin(beta) * mean(along), abs=1e-12)
    assert channel[2] == pytest.approx(math.sin(beta) * slope(along), abs=1e-12)
    assert big_omega[0] == pytest.approx(omega)
    # roll: the damped oscillator driven by the static heel on the transverse slope fitted over the
    # beam (the deck lies on the surface: the surface rising to starboard heels the ship to port,
    # negative roll)
    half_b = 0.5 * ship.beam
    theta_y = lambda y: -phase + k * math.sin(beta) * y  # noqa: E731
    slope_y = (
        quad(lambda y: y * math.cos(theta_y(y)), -half_b, half_b)[0]
        / quad(lambda y: y * y, -half_b, half_b)[0]
    )
    heel = (
        -kappa * slope_y
    )  # at t = 0; as a phasor its time dependence is that of sin(omega t + phase)
    h = sea.roll_response(omega, ship.roll_period, ship.roll_damping)
    # heel(t) = H0 sin(omega t + phase) with H0 = heel / sin(phase); the response is Re(h H0 (-i)
    # e^{i(...)})
    h0 = heel / math.sin(phase)
    assert channel[0] == pytest.approx(np.real(h * h0 * -1j * np.exp(1j * phase)), abs=1e-12)


def test_encounter_frequency_of_a_ship_under_way():
    """The wave elevation seen at a ship moving at U on relative heading beta oscillates at
    |omega_e|."""
    ship = sea.ship_preset("small")
    omega, u = 0.9, 8.0
    for beta in (0.0, 0.6, math.pi / 2, 2.5, math.pi):
        k = omega**2 / G0
        seen_rate = abs(omega - k * u * math.cos(beta))  # d/dt (k x(t) cos beta - omega t), x = U t
        big_omega, _ = sea.response_coefficients(np.array([omega]), np.array([beta]), u, ship)
        assert big_omega[0] == pytest.approx(seen_rate)
    assert sea.response_coefficients(np.array([omega]), np.array([math.pi]), u, ship)[0][0] > omega


# ------------------------------------------------------------------------ realised fleet statistics
def _moment_bounds(comp, n, sigmas=4.0):
    """Expected second moment of each channel over random phases and its sampling tolerance for n
    ships."""
    a = comp.amplitude
    var = (a**2).sum(axis=1) / 2
    spread = np.sqrt((2 * var**2 - 3 / 8 * (a**4).sum(axis=1)) / n)
    return var, sigmas * spread


@pytest.mark.parametrize(
    "heading, ship, spreading, components",
    [
        (135.0, "frigate", "none", 32),
        (90.0, "small", "none", 32),
        (160.0, "frigate", "cos2", 512),
        (120.0, "small", "cos-2s", 512),
    ],
)
def test_discrete_variance_matches_the_spectrum_times_rao_integral(
    heading, ship, spreading, components
):
    """sum A^2/2 of the equal-energy components against the integral of S |RAO|^2 over frequency
    (and direction): the bins' discretisation, within 8 % per channel at sea state 5 (long-crested
    at 32 components: measured within 6 %; a spread sea, one direction per component, needs more
    components: 512 here, within 3.5 %)."""
    spec = sea.SeaSpec(
        hs=3.25,
        tp=9.7,
        relative_heading=math.radians(heading),
        speed=16 * 1852 / 3600,
        ship=sea.ship_preset(ship),
        spreading=spreading,
        spreading_s=2.0,
        components=components,
    )
    comp = sea.components(spec)
    ratio = (comp.amplitude**2).sum(axis=1) / 2 / sea.channel_variance(spec)
    assert np.all(np.abs(ratio - 1) < 0.08), ratio


def test_host_realisation_over_a_fleet_matches_the_variance():
    ships = np.arange(256)
    spec = sea_scenario().sea
    comp = sea.components(spec)
    phases = sea.phases(7, ships, spec.components)
    assert phases.shape == (256, 32) and phases.min() > 0 and phases.max() < 2 * math.pi
    var, tol = _moment_bounds(comp, len(ships))
    for t in (0.0, 113.7):
        values = np.stack([sea.realise(comp, p, [t])[0][:, 0] for p in phases])
        assert np.all(np.abs((values**2).mean(axis=0) - var) < tol), (
            (values**2).mean(axis=0),
            var,
            tol,
        )


def test_kernel_truth_over_a_fleet_matches_the_variance(tmp_path):
    """256 ships of the stored truth: roll, pitch, heading - course and the down velocity (heave
    rate)."""
    sc = sea_scenario(ships=256, duration=3.0)
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", perfect_imu=True, progress=False))
    comp = sea.components(sc.sea)
    var, tol = _moment_bounds(comp, 256)
    rate = sea.SeaComponents(
        comp.omega,
        comp.encounter,
        comp.direction,
        comp.wave_amplitude,
        comp.cos_coef * comp.encounter,
        comp.sin_coef * comp.encounter,
    )
    var_rate, tol_rate = _moment_bounds(rate, 256)
    for e in (0, 3):
        roll = np.asarray(run.truth["roll"])[:, e]
        pitch = np.asarray(run.truth["pitch"])[:, e]
        yaw = np.angle(np.exp(1j * (np.asarray(run.truth["heading"])[:, e] - sc.course)))
        v_d = np.asarray(run.truth["vel_d"])[:, e]
        for i, x in ((0, roll), (1, pitch), (2, yaw)):
            assert abs((x**2).mean() - var[i]) < tol[i], (i, e)
        assert abs((v_d**2).mean() - var_rate[5]) < tol_rate[5]


# --------------------------------------------------------------------------------- the spline truth
def test_spline_truth_matches_the_exact_sum_within_the_hermite_bound():
    sc = sea_scenario(duration=12.0)
    comp = sea.components(sc.sea)
    bound = sea.hermite_error_bound(comp, sc.sea.knot_interval)
    for ship in (0, 3):
        b = next(truth_blocks(sc, ship=ship, every=1))
        phase = sea.phases(sc.seed, [ship], sc.sea.components)[0]
        value, rate, _ = sea.realise(comp, phase, b["t"])
        rounding = 1e-13
        assert np.max(np.abs(b["rpy"][:, 0] - value[0])) <= bound[0, 0] + rounding
        assert np.max(np.abs(b["rpy"][:, 1] - value[1])) <= bound[0, 1] + rounding
        yaw = np.angle(np.exp(1j * (b["rpy"][:, 2] - sc.course)))
        assert np.max(np.abs(yaw - value[2])) <= bound[0, 2] + rounding
        # course-over-ground velocity: level frame (along course, starboard, down) rotated by the
        # course
        c, s = math.cos(sc.course), math.sin(sc.course)
        along, star = sc.speed + rate[3], rate[4]
        vel = np.stack([c * along - s * star, s * along + c * star, rate[5]], axis=1)
        assert np.max(np.abs(b["vel_ned"] - vel)) <= bound[1, 3:].max() + 1e-11
        # the realised differences are far below the bound's physics scale: 1e-9 of the motion
        assert np.max(np.abs(b["rpy"][:, 0] - value[0])) < 1e-9 * np.abs(value[0]).max()


def test_spline_knots_are_exact_and_c2():
    """At the knots the spline truth equals the exact sum to rounding (value and rate)."""
    sc = sea_scenario(duration=2.0)
    comp = sea.components(sc.sea)
    every = round(sc.sea.knot_interval / (0.5 * sc.dt))
    b = next(truth_blocks(sc, ship=1, every=every))
    value, rate, _ = sea.realise(comp, sea.phases(sc.seed, [1], sc.sea.components)[0], b["t"])
    assert np.max(np.abs(b["rpy"][:, 0] - value[0])) < 1e-14
    assert np.max(np.abs(b["vel_ned"][:, 2] - rate[5])) < 1e-13


# ------------------------------------------------------------------------------ floors, determinism
@pytest.mark.parametrize(
    "algorithm, limit", [("two-sample", (2e-5, 2e-7, 1e-11)), ("high-order", (1e-8, 1e-11, 1e-14))]
)
def test_error_free_floor_on_a_sea(tmp_path, algorithm, limit):
    """Error-free IMU, sea state 5, 300 s (frigate, 16 kn, bow sea): the two-sample floor measured
    9.6e-6 m, 7.9e-8 m/s, 2.3e-12 rad; high-order 7.1e-10 m, 4.1e-13 m/s, 1.2e-15 rad (the rounding
    floor of the truth). The sea's increments are quadratures of the spline truth (sub-intervals
    never straddle a knot), so only the algorithm remains."""
    sc = sea_scenario(
        text=BASE.replace("[run]", f'[run]\nalgorithm = "{algorithm}"'), ships=1, duration=300.0
    )
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", perfect_imu=True, progress=False))
    e = {k: np.asarray(v)[0] for k, v in run.error.items()}
    pos = np.hypot(e["pos_n"], e["pos_e"]).max()
    vel = np.hypot(e["vel_n"], e["vel_e"]).max()
    att = np.sqrt(e["att_n"] ** 2 + e["att_e"] ** 2 + e["att_d"] ** 2).max()
    assert pos < limit[0] and vel < limit[1] and att < limit[2], (pos, vel, att)


def test_chunking_and_shards_give_identical_stores(tmp_path):
    """The knot interval's cache is a pure function of (ship, knot): chunking (including chunks that
    end inside a knot interval, and knots that fall inside a chunk) and sharding change no bit."""
    sc = sea_scenario(
        text=BASE.replace('output_interval = "1 s"', 'output_interval = "0.05 s"'), duration=3.0
    )
    a = store_arrays(
        run_fleet(sc, tmp_path / "a", device="cpu", record_imu=(1,), progress=False, epoch_chunk=60)
    )
    b = store_arrays(
        run_fleet(
            sc,
            tmp_path / "b",
            device="cpu",
            record_imu=(1,),
            progress=False,
            epoch_chunk=7,
            shard_ships=3,
        )
    )
    assert_bit_identical(a, b)


def test_fleet_phases_share_the_truth(tmp_path):
    """phases = "fleet": every ship takes ship 0's phases, so the shared truth runs and gives the
    per-ship bits."""
    sc = sea_scenario('phases = "fleet"', duration=2.0)
    a = store_arrays(run_fleet(sc, tmp_path / "a", device="cpu", progress=False, truth="per-ship"))
    b = store_arrays(run_fleet(sc, tmp_path / "b", device="cpu", progress=False))
    assert load_run(tmp_path / "b").meta["truth_mode"] == "shared"
    assert_bit_identical(a, b)
    roll = a["truth/roll"]
    assert np.all(roll == roll[:1]) and np.ptp(roll[0]) > 0.0


def test_per_ship_phases_differ_between_ships():
    sc = sea_scenario()
    from fleetins.engine.fleet import truth_mode

    assert truth_mode(sc) == "per-ship"
    with pytest.raises(Exception, match="different trajectories"):
        truth_mode(sc, "shared")


def test_shipped_scenario():
    sc = load_scenario(SHIPPED)
    assert sc.sea.hs == 3.25 and sc.sea.tp == 9.7 and sc.sea.spectrum == "jonswap"
    assert sc.sea.ship.length == 120.0 and sc.sea.components == 32
    assert sc.gyro.grade == "navigation" and sc.accel.grade == "navigation"
    assert sc.sea.knot_interval == pytest.approx(0.1)


# ---------------------------------------------------------------------------------------- bad input
NO_SEA = BASE[: BASE.index("[sea]")]


@pytest.mark.parametrize(
    "body, key, message",
    [
        (
            'significant_wave_height = "-1 m"\npeak_period = "8 s"',
            "sea.significant_wave_height",
            ">= 0",
        ),
        ("sea_state = 9", "sea.sea_state", "0 to 8"),
        ("sea_state = 5\ncomponents = 0", "sea.components", "between 1"),
        (
            'sea_state = 5\nsignificant_wave_height = "2 m"',
            "sea.significant_wave_height",
            "not both",
        ),
        ('significant_wave_height = "2 m"\npeak_period = "0 s"', "sea.peak_period", "> 0"),
        ("sea_state = 5\ngamma = 0.5", "sea.gamma", "between 1 and 10"),
        ('sea_state = 5\nspectrum = "pierson-moskowitz"\ngamma = 2.0', "sea.gamma", "jonswap"),
        ("sea_state = 5\nspreading_exponent = 2", "sea.spreading_exponent", "cos-2s"),
        ('sea_state = 5\nship = "tanker"', "sea.ship", "not one of"),
        ("sea_state = 5\nroll_damping = 0", "sea.roll_damping", "> 0"),
        ('sea_state = 5\nlength = "-3 m"', "sea.length", "> 0"),
        ('sea_state = 5\nknot_interval = "0.003 s"', "sea.knot_interval", "whole multiple"),
        (
            'sea_state = 5\nknot_interval = "0.5 s"',
            "sea.knot_interval",
            "1/8 of the sea's shortest",
        ),
        ('sea_state = 5\nphases = "random"', "sea.phases", "not one of"),
        ('sea_state = 5\nwave_height = "2 m"', "sea.wave_height", "unknown key"),
        ('sea_state = 5\ngamma = "3.3"', "sea.gamma", "number expected"),
        ('sea_state = "5"', "sea.sea_state", "integer expected"),
        ('significant_wave_height = "3 m"', "sea.peak_period", "missing required key"),
        ('peak_period = "8 s"', "sea.significant_wave_height", "missing required key"),
        (
            'significant_wave_height = "12 m"\npeak_period = "8 s"',
            "sea.significant_wave_height",
            "steepness",
        ),
        ('sea_state = 8\npeak_period = "9 s"', "sea.sea_state", "steepness"),
    ],
)
def test_bad_sea_input(body, key, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(NO_SEA + "[sea]\n" + body + "\n", "bad.toml")
    assert err.value.key == key and message in str(err.value), str(err.value)


def test_bad_sea_on_the_command_line_is_one_line_exit_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace("sea_state = 5", "sea_state = 12"))
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    lines = (out.stdout + out.stderr).strip().splitlines()
    assert len(lines) == 1 and "sea.sea_state" in lines[0] and str(path) in lines[0], lines


def test_sea_adds_to_the_explicit_oscillation():
    """[oscillation] (a mean and a sinusoid) and [sea] coexist: the truth roll is their sum."""
    text = BASE.replace(
        "[sea]",
        '[oscillation]\nroll_mean = "2 deg"\n'
        'roll = [ { amplitude = "3 deg", period = "9 s", phase = "0.5 rad" } ]\n[sea]',
    )
    sc = parse_scenario(text, "both.toml", duration=4.0)
    comp = sea.components(sc.sea)
    b = next(truth_blocks(sc, ship=2, every=10))
    value, _, _ = sea.realise(comp, sea.phases(sc.seed, [2], sc.sea.components)[0], b["t"])
    explicit = math.radians(2) + math.radians(3) * np.cos(2 * math.pi / 9 * b["t"] + 0.5)
    bound = sea.hermite_error_bound(comp, sc.sea.knot_interval)[0, 0]
    assert np.max(np.abs(b["rpy"][:, 0] - explicit - value[0])) <= bound + 1e-13


def test_calm_sea_state_zero_is_no_motion():
    sc = sea_scenario(text=BASE.replace("sea_state = 5", "sea_state = 0"), duration=2.0)
    assert sc.sea.hs == 0.0
    b = next(truth_blocks(sc, ship=0, every=100))
    assert np.all(b["rpy"][:, :2] == 0.0) and np.all(b["vel_ned"][:, 2] == 0.0)
