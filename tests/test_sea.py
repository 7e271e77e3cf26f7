"""The [sea]: spectra, sea-state codes, response operators, the realised fleet's statistics, the
kernels' spline truth, the error-free floor on a sea, determinism, shared truth and bad input.

Independent references: the spectra's closed-form moments (m0 = Hs^2 / 16) and DNV's JONSWAP
normalisation; the roll RAO against a numerical integration of the oscillator ODE (scipy DOP853);
heave and pitch against a direct numerical average / least-squares fit of the wave surface over the
hull; the fleet's mean channel variance against the continuous spectrum-times-RAO(-times-spreading)
integral, by a quadrature written here (its own spectra, spreading and panels around the roll
resonance), within the fleet's sampling band; the realised values against the sampling distribution
of a random-phase sum (E X^2 = sum A^2 / 2, Var X^2 = 2 (sum A^2/2)^2 - 3/8 sum A^4); the kernels'
truth against the host-side exact sinusoid sum of each ship, within the quintic Hermite error
bound."""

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
    """The bins cut the spectrum below omega_c (above it TAIL_FRACTION of m0, left out of the
    realised sea) into n bins of equal energy; the amplitude carries that energy: a^2 / 2 = (1 -
    TAIL_FRACTION) m0 / n (before, the bins ran to 50 wp and a^2 / 2 was m0 / n)."""
    hs, tp, n = 3.25, 9.7, 32
    w = np.linspace(1e-6, 60 * 2 * math.pi / tp, 600_001)
    m0 = np.trapezoid(sea.spectrum(name, w, hs, tp), w)
    assert m0 == pytest.approx(hs**2 / 16, rel=1e-5)  # Hs = 4 sqrt(m0)
    omega, a, edges = sea.equal_energy_bins(name, hs, tp, n)
    kept = 1.0 - sea.TAIL_FRACTION
    assert a == pytest.approx(hs * math.sqrt(kept / (8 * n)))
    for lo, hi, centre in zip(edges[:-1], edges[1:], omega):
        energy = quad(lambda x: sea.spectrum(name, x, hs, tp), lo, hi, limit=200)[0]
        assert energy == pytest.approx(kept * m0 / n, rel=2e-3)
        assert lo < centre < hi
    tail = quad(lambda x: sea.spectrum(name, x, hs, tp), edges[-1], np.inf, limit=200)[0]
    assert tail == pytest.approx(sea.TAIL_FRACTION * m0, rel=2e-3)
    if name == "pierson-moskowitz":
        # its closed-form CDF m0 exp(-5/4 (wp / omega)^4); TAIL_FRACTION is of the energy to 50 wp,
        # beyond which 2e-7 of m0 lies: 2e-3 of the tail
        wp = 2 * math.pi / tp
        assert -math.expm1(-1.25 * (wp / edges[-1]) ** 4) == pytest.approx(
            sea.TAIL_FRACTION, rel=3e-3
        )
    assert edges[-1] == sea.cutoff_frequency(name, tp)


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
def _moment_bounds(comps, sigmas=4.0):
    """Expected fleet-mean square of each channel over random phases, given each ship's drawn
    components (a leading ship axis), and its sampling tolerance: per ship E X^2 = sum A^2 / 2 and
    Var X^2 = 2 (sum A^2 / 2)^2 - 3/8 sum A^4."""
    a = comps.amplitude  # (ships, 6, n)
    var = (a**2).sum(axis=2) / 2
    spread = np.sqrt((2 * var**2 - 3 / 8 * (a**4).sum(axis=2)).sum(axis=0)) / len(a)
    return var.mean(axis=0), sigmas * spread


def _gauss_legendre_panels(breaks, nodes=16):
    x, w = np.polynomial.legendre.leggauss(nodes)
    lo, hi = breaks[:-1, None], breaks[1:, None]
    return (0.5 * (hi - lo) * x + 0.5 * (hi + lo)).ravel(), (0.5 * (hi - lo) * w).ravel()


def continuous_variance(spec):
    """The continuous integral of S(omega) D(theta) |RAO(omega, beta + theta)|^2 over omega in (0,
    60 wp) and the spreading's directions, written independently of engine/physics/sea.py's
    discretisation: the spectra from their DNV-RP-C205 formulas (JONSWAP normalised here to Hs^2 /
    16), the spreading functions normalised here, Gauss-Legendre panels with breaks on the roll
    resonance (every omega with |omega_e| = w_n within +-20 half-widths) and 32 Gauss-Legendre
    panels of directions (the roll integral over frequency turns sharply with the direction where
    the encounter frequency's maximum in a following sea, 1 / (4 c), passes w_n). The RAOs are
    the module's, proven against their own references above."""
    wp = 2 * math.pi / spec.tp
    ship = spec.ship
    wn = 2 * math.pi / ship.roll_period
    if spec.spreading == "none":
        thetas, dweights = np.zeros(1), np.ones(1)
    else:
        half = math.pi / 2 if spec.spreading == "cos2" else math.pi
        thetas, dweights = _gauss_legendre_panels(np.linspace(-half, half, 33), 8)
        if spec.spreading == "cos2":
            density = np.cos(thetas) ** 2
        else:
            density = np.cos(thetas / 2) ** (2 * spec.spreading_s)
        dweights = dweights * density / (dweights * density).sum()
    total = np.zeros(6)
    for theta, dw in zip(thetas, dweights):
        beta = spec.relative_heading + theta
        c = spec.speed * math.cos(beta) / G0
        breaks = [np.linspace(0.0, 60 * wp, 601)]
        for sign in (1.0, -1.0):  # omega - c omega^2 = +-w_n
            roots = np.roots([-c, 1.0, -sign * wn]) if c != 0.0 else np.array([sign * wn])
            for r in roots[np.isreal(roots)].real:
                if 0.0 < r < 60 * wp:
                    slope = abs(1.0 - 2.0 * c * r)
                    width = ship.roll_damping * wn / max(slope, 1e-3)
                    breaks.append(r + width * np.linspace(-20, 20, 81))
        breaks = np.unique(np.clip(np.concatenate(breaks), 0.0, 60 * wp))
        omega, weight = _gauss_legendre_panels(breaks, 8)
        pm = 5 / 16 * wp**4 * omega**-5.0 * np.exp(-1.25 * (wp / omega) ** 4)  # unit Hs
        if spec.spectrum == "jonswap":
            sigma = np.where(omega <= wp, 0.07, 0.09)
            shape = pm * spec.gamma ** np.exp(-((omega - wp) ** 2) / (2 * sigma**2 * wp**2))
            s = shape * (1 / 16) / (weight * shape).sum()
        else:
            s = pm
        s = s * spec.hs**2
        _, rao = sea.response_coefficients(omega, np.full_like(omega, beta), spec.speed, ship)
        total += dw * (weight * s * np.abs(rao) ** 2).sum(axis=1)
    return total


SEAS = {
    "jonswap-head-quartering": dict(relative_heading=math.radians(135.0)),
    "pm-following-quartering": dict(
        spectrum="pierson-moskowitz", relative_heading=math.radians(45.0)
    ),
    "cos-2s-spread": dict(
        relative_heading=math.radians(120.0),
        spreading="cos-2s",
        spreading_s=2.0,
        ship=sea.ship_preset("small"),
    ),
    "cos2-near-head": dict(relative_heading=math.radians(160.0), spreading="cos2"),
}


def sea_spec(name, **kw):
    return sea.SeaSpec(hs=3.25, tp=9.7, speed=16 * 1852 / 3600, **{**SEAS[name], **kw})


def test_own_quadrature_agrees_with_the_modules_integral():
    """The reference integral written here and sea.channel_variance (trapezoidal, 20001 points,
    181 directions) agree: two quadratures of one integral."""
    for name in SEAS:
        spec = sea_spec(name)
        assert np.allclose(continuous_variance(spec), sea.channel_variance(spec), rtol=2e-4), name


@pytest.mark.parametrize("name", list(SEAS))
def test_fleet_mean_variance_is_the_spectrum_times_rao_integral(name):
    """256 ships of 32 components: the fleet mean of each ship's channel variance (sum A^2 / 2 of
    its drawn components, the variance of its sea over random phases) lies within 4 standard errors
    of the continuous integral for all six channels. Before, every ship shared the 32 equal-energy
    centroid frequencies (and one direction each), a fleet-wide bias more ships did not reduce:
    roll +5.9 % (JONSWAP head-quartering), -11.5 % (PM following-quartering), 0.37 of the integral
    (cos2 near-head); here a fixed-frequency sum at the bins' centroids is shown outside the band
    where that bias is (roll)."""
    spec = sea_spec(name)
    reference = continuous_variance(spec)
    comps = sea.ship_components(spec, 11, np.arange(256))
    v = (comps.amplitude**2).sum(axis=2) / 2  # (ships, 6)
    mean, band = v.mean(axis=0), 4 * v.std(axis=0, ddof=1) / math.sqrt(len(v))
    # the tail above omega_c (1e-4 of m0) is left out: far inside the band
    assert np.all(np.abs(mean - reference) < band + 1e-4 * reference), (mean / reference, band)
    # the band is narrower than the biases before (roll 4 standard errors: 0.6-1.6 % long-crested,
    # 8-10 % spread, where the fleet's roll scatters most), so the test can fail
    assert np.all(band < 0.12 * reference), band / reference
    omega, a, _ = sea.equal_energy_bins(spec.spectrum, spec.hs, spec.tp, 32, spec.gamma)
    if spec.spreading == "none":
        _, c = sea.response_coefficients(
            omega, np.full(32, spec.relative_heading), spec.speed, spec.ship
        )
        fixed = a**2 / 2 * (np.abs(c) ** 2).sum(axis=1)
        assert abs(fixed[0] - reference[0]) > band[0], (fixed[0] / reference[0], band[0])


@pytest.mark.parametrize("components", [1, 3, 8])
@pytest.mark.parametrize("name", ["jonswap-head-quartering", "cos2-near-head"])
def test_fleet_mean_variance_is_unbiased_at_any_component_count(name, components):
    """Few components (even one): each ship's variance scatters more, the fleet mean still lies on
    the integral (4096 ships, 4 standard errors)."""
    spec = sea_spec(name, components=components)
    reference = continuous_variance(spec)
    comps = sea.ship_components(spec, 3, np.arange(4096))
    v = (comps.amplitude**2).sum(axis=2) / 2
    mean, band = v.mean(axis=0), 4 * v.std(axis=0, ddof=1) / math.sqrt(len(v))
    assert np.all(np.abs(mean - reference) < band + 1e-4 * reference), (mean / reference, band)


def test_each_ship_draws_its_components_within_their_bins_and_strata():
    """Component j's frequency lies in equal-energy bin j; a spread sea's directions take every
    one of the n equal-probability direction strata once per ship; the draws are keyed by global
    ship id (any subset of ships gives the same rows) and the phases are those of step 0 (the
    layout before: the frequencies and directions use steps 1 and 2 of the same domain)."""
    spec = sea_spec("cos2-near-head")
    n = spec.components
    _, _, edges = sea.equal_energy_bins(spec.spectrum, spec.hs, spec.tp, n, spec.gamma)
    omega, theta = sea.ship_frequencies_directions(spec, 5, np.arange(64))
    assert np.all((edges[:-1] <= omega) & (omega <= edges[1:]))
    theta_grid = np.linspace(-math.pi / 2, math.pi / 2, 200_001)
    d = np.cos(theta_grid) ** 2
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (d[1:] + d[:-1]) * np.diff(theta_grid))])
    p = np.interp(theta, theta_grid, cdf / cdf[-1])  # D(theta), the spreading's own CDF
    stratum = np.floor(p * n).astype(int)
    assert np.all(np.sort(stratum, axis=1) == np.arange(n))
    sub = sea.ship_components(spec, 5, [7, 40, 3])
    whole = sea.ship_components(spec, 5, np.arange(64))
    for k, ship in enumerate([7, 40, 3]):
        assert np.array_equal(sub.cos_coef[k], whole.cos_coef[ship])
        assert np.array_equal(sub.encounter[k], whole.encounter[ship])
    from fleetins.engine.physics import philox

    ctr = philox.draw_counter(
        np.arange(4)[:, None], 0, philox.stream_id(philox.DOMAIN_SEA_PHASE, np.arange(n))[None, :]
    )
    w = philox.philox4x32_10(ctr, philox.seed_key(5))
    expected = 2 * math.pi * philox.uniform_open01(w[..., 0], w[..., 1])
    assert np.array_equal(sea.phases(5, np.arange(4), n), expected)


@pytest.mark.parametrize("name", ["jonswap-head-quartering", "cos2-near-head"])
def test_every_ships_draw_lies_within_the_validation_bounds(name):
    """sea.envelope, which scenario validation checks the knot interval, rates and amplitudes with:
    no ship's encounter frequency exceeds its component's bound (exact), nor a channel amplitude
    (a maximum on a grid: 1e-4 long-crested, 1 % spread)."""
    spec = sea_spec(name)
    env = sea.envelope(spec)
    comps = sea.ship_components(spec, 2, np.arange(2000))
    assert np.all(comps.encounter <= env.encounter * (1 + 1e-12))
    slack = 1e-4 if spec.spreading == "none" else 1e-2
    assert np.all(comps.amplitude <= env.amplitude * (1 + slack))


def test_host_realisation_over_a_fleet_matches_the_variance():
    ships = np.arange(256)
    spec = sea_scenario().sea
    comps = sea.ship_components(spec, 7, ships)
    phases = sea.phases(7, ships, spec.components)
    assert phases.shape == (256, 32) and phases.min() > 0 and phases.max() < 2 * math.pi
    var, tol = _moment_bounds(comps)
    for t in (0.0, 113.7):
        values = np.stack(
            [sea.realise(comps.ship(i), p, [t])[0][:, 0] for i, p in enumerate(phases)]
        )
        assert np.all(np.abs((values**2).mean(axis=0) - var) < tol), (
            (values**2).mean(axis=0),
            var,
            tol,
        )


def test_kernel_truth_over_a_fleet_follows_each_ships_sea(tmp_path):
    """64 ships of the stored truth: each ship's roll, pitch, heading - course and down velocity
    (heave rate) are its own drawn sea (the host twin, sea.ship_components and sea.phases), within
    the spline's Hermite bound; and the fleet's mean squares within the random-phase sampling band
    of those ships' variances."""
    sc = sea_scenario(ships=64, duration=3.0)
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", perfect_imu=True, progress=False))
    comps = sea.ship_components(sc.sea, sc.seed, np.arange(64))
    phases = sea.phases(sc.seed, np.arange(64), sc.sea.components)
    t = np.asarray(run.t)
    truth = {k: np.asarray(run.truth[k]) for k in ("roll", "pitch", "heading", "vel_d")}
    truth["heading"] = np.angle(np.exp(1j * (truth["heading"] - sc.course)))
    twin = np.zeros((64, 4, len(t)))
    for i in range(64):
        comp = comps.ship(i)
        value, rate, _ = sea.realise(comp, phases[i], t)
        bound = sea.hermite_error_bound(comp, sc.sea.knot_interval)
        twin[i] = value[0], value[1], value[2], rate[5]
        for k, name in enumerate(("roll", "pitch", "heading")):
            assert np.max(np.abs(truth[name][i] - value[k])) <= bound[0, k] + 1e-13, (i, name)
        assert np.max(np.abs(truth["vel_d"][i] - rate[5])) <= bound[1, 5] + 1e-11, i
    var, tol = _moment_bounds(comps)
    rate_comps = sea.SeaComponents(
        comps.omega,
        comps.encounter,
        comps.direction,
        comps.wave_amplitude,
        comps.cos_coef * comps.encounter[:, None, :],
        comps.sin_coef * comps.encounter[:, None, :],
    )
    var_rate, tol_rate = _moment_bounds(rate_comps)
    for e in range(len(t)):
        for k, name in enumerate(("roll", "pitch", "heading")):
            assert abs((truth[name][:, e] ** 2).mean() - var[k]) < tol[k], (name, e)
        assert abs((truth["vel_d"][:, e] ** 2).mean() - var_rate[5]) < tol_rate[5], e


# --------------------------------------------------------------------------------- the spline truth
def test_spline_truth_matches_the_exact_sum_within_the_hermite_bound():
    sc = sea_scenario(duration=12.0)
    for ship in (0, 3):
        comp = sea.ship_components(sc.sea, sc.seed, [ship]).ship(0)
        bound = sea.hermite_error_bound(comp, sc.sea.knot_interval)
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
    comp = sea.ship_components(sc.sea, sc.seed, [1]).ship(0)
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
    1.1e-5 m, 6.4e-8 m/s, 2.5e-12 rad; high-order 7.1e-10 m, 1.1e-13 m/s, 1.0e-15 rad (the rounding
    floor of the truth). Ship 0's own drawn sea and a 0.026 s knot interval; with the fleet's fixed
    frequencies and 0.1 s knots before: 9.6e-6 m, 7.9e-8 m/s, 2.3e-12 rad and 7.1e-10 m, 4.5e-13
    m/s, 1.1e-15 rad. The sea's increments are quadratures of the spline truth (sub-intervals never
    straddle a knot), so only the algorithm remains."""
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
    """phases = "fleet": every ship takes ship 0's whole sea (frequencies, directions, phases), so
    the shared truth runs and gives the per-ship bits."""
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
    # the knot interval: the largest multiple of dt within 1/8 of the shortest encounter period any
    # ship can draw (the cut-off omega_c = 9.5 wp met at 16 kn from 45 deg off the bow: 0.219 s),
    # 0.026 s; before, with fixed component frequencies (the top one at its bin's centroid), 0.1 s
    shortest = 2 * math.pi / sea.envelope(sc.sea).encounter.max()
    assert shortest == pytest.approx(0.219, abs=1e-3)
    assert sc.sea.knot_interval == pytest.approx(math.floor(shortest / 8 / sc.dt) * sc.dt)
    assert sc.sea.knot_interval == pytest.approx(0.026)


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
    comp = sea.ship_components(sc.sea, sc.seed, [2]).ship(0)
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
