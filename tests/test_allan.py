"""Allan deviation (reports/allan.py) and the chi-square band of reports/theory.py."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from fleetins.reports.allan import noise_and_bias, overlapping_adev
from fleetins.reports.pages.sensors import draw_allan_page
from fleetins.reports.pages.theory import draw_theory_page
from fleetins.reports.theory import chi2_band, compare

RATE = 100.0


def white_stream(rng, density, bias, n, interval):
    """Increments of a sensor with white rate noise `density` and a constant `bias` (per axis)."""
    return (bias + density / np.sqrt(interval) * rng.standard_normal((n, 3))) * interval


def test_white_noise_density_and_bias_recovered():
    rng = np.random.default_rng(2024)
    interval = 1.0 / RATE
    density = np.array([1e-4, 2e-4, 5e-5])
    bias = np.array([3e-5, -1e-5, 2e-6])
    est = noise_and_bias(white_stream(rng, density, bias, 200_000, interval), interval)
    assert np.all(np.abs(est["noise_density"] - density) < 3 * est["noise_density_sigma"])
    assert np.all(np.abs(est["bias"] - bias) < 3 * est["bias_sigma"])
    np.testing.assert_allclose(est["bias_sigma"], density / np.sqrt(2000.0), rtol=0.05)
    assert est["clusters"] == 2000 and est["tau"] == 1.0


def test_stated_density_uncertainty_is_honest():
    """Over repeated streams the density scatter is not larger than the stated 1-sigma (independent
    clusters)."""
    rng = np.random.default_rng(5)
    interval = 1.0 / RATE
    est = [
        noise_and_bias(white_stream(rng, np.full(3, 1e-3), 0.0, 20_000, interval), interval)
        for _ in range(60)
    ]
    scatter = np.std([e["noise_density"] for e in est], axis=0, ddof=1)
    stated = np.mean([e["noise_density_sigma"] for e in est], axis=0)
    assert np.all(scatter < 1.2 * stated)


def test_white_noise_adev_slope_and_level():
    rng = np.random.default_rng(1)
    N = 2e-4
    y = N * np.sqrt(RATE) * rng.standard_normal(400_000)
    tau, adev = overlapping_adev(y, RATE)
    np.testing.assert_allclose(tau[:3], [0.01, 0.02, 0.04])
    sel = (tau >= 0.1) & (tau <= 100)
    slope = np.polyfit(np.log(tau[sel]), np.log(adev[sel]), 1)[0]
    assert abs(slope + 0.5) < 0.03
    np.testing.assert_allclose(adev[sel], N / np.sqrt(tau[sel]), rtol=0.1)


def test_rate_random_walk_slope_plus_half():
    rng = np.random.default_rng(3)
    K = 1e-6  # rate random walk, rad/s/sqrt(s)
    y = np.cumsum(K / np.sqrt(RATE) * rng.standard_normal(400_000))
    tau, adev = overlapping_adev(y, RATE)
    sel = (tau >= 1.0) & (tau <= 200.0)
    slope = np.polyfit(np.log(tau[sel]), np.log(adev[sel]), 1)[0]
    assert abs(slope - 0.5) < 0.06
    np.testing.assert_allclose(adev[sel], K * np.sqrt(tau[sel] / 3.0), rtol=0.35)


def test_overlapping_estimator_matches_direct_definition():
    rng = np.random.default_rng(9)
    y = rng.standard_normal((257, 2))
    tau, adev = overlapping_adev(y, 10.0, taus=[0.3])
    m = 3
    avg = np.array([y[j : j + m].mean(axis=0) for j in range(257 - m + 1)])
    direct = np.sqrt(0.5 * np.mean((avg[m:] - avg[:-m]) ** 2, axis=0))
    np.testing.assert_allclose(adev[0], direct, rtol=1e-12)
    assert tau[0] == 0.3


# -- chi-square band of the Monte-Carlo sample sigma -----------------------------------------------
def test_chi2_band_coverage_by_simulation():
    rng = np.random.default_rng(11)
    trials, sigma = 20_000, 2.5
    for n, level in ((8, 0.99), (50, 0.95), (500, 0.9)):
        lo, hi = chi2_band(n, np.array(sigma), level)
        s = rng.normal(0.0, sigma, size=(trials, n)).std(axis=1, ddof=1)
        coverage = np.mean((s >= lo) & (s <= hi))
        assert abs(coverage - level) < 4 * np.sqrt(level * (1 - level) / trials), (
            n,
            level,
            coverage,
        )


def test_chi2_band_values_and_compare():
    lo, hi = chi2_band(101, np.array([0.0, 1.0]), 0.99)
    np.testing.assert_allclose(lo[1] ** 2 * 100, stats.chi2.ppf(0.005, 100))
    np.testing.assert_allclose(hi[1] ** 2 * 100, stats.chi2.ppf(0.995, 100))
    assert lo[0] == hi[0] == 0.0
    rng = np.random.default_rng(4)
    n, epochs = 200, 300
    pred = np.linspace(0.0, 3.0, epochs)
    runs = pred * rng.standard_normal((n, epochs))
    got = compare(
        {"vel_n": runs.std(axis=0, ddof=1), "vel_d": np.zeros(epochs)},
        {"vel_n": pred, "vel_d": np.zeros(epochs)},
        n,
        level=0.99,
    )
    assert got["vel_n"]["fraction_inside"] > 0.96 and got["vel_n"]["epochs"] == epochs - 1
    assert abs(got["vel_n"]["final_ratio"] - 1) < 0.2
    assert np.isnan(got["vel_d"]["fraction_inside"]) and got["vel_d"]["inside_at_final"]


def test_pages_draw():
    rng = np.random.default_rng(6)
    t = np.linspace(0, 100, 51)
    pred = {"att_n": 1e-5 * np.sqrt(t), "vel_n": 1e-3 * t, "pos_n": 1e-2 * t**1.5}
    sample = {k: v * (1 + 0.05 * rng.standard_normal(t.size)) for k, v in pred.items()}
    fig = draw_theory_page(Figure(figsize=(11, 8.5)), t, sample, pred, 100, channels=tuple(pred))
    titles = [ax.get_title() for ax in fig.axes]
    assert any("arcsec" in ax.get_ylabel() for ax in fig.axes) and all(
        "inside" in s for s in titles if s
    )
    interval = 0.01
    streams = {
        "dtheta": white_stream(rng, np.full(3, 1e-5), 1e-6, 20_000, interval),
        "dv": white_stream(rng, np.full(3, 1e-4), 1e-4, 20_000, interval),
        "interval": interval,
    }
    configured = {
        "gyro_noise": np.full(3, 1e-5),
        "accel_noise": np.full(3, 1e-4),
        "gyro_bias": np.full(3, 1e-6),
        "accel_bias": np.full(3, 1e-4),
    }
    fig = draw_allan_page(Figure(figsize=(11, 8.5)), streams, configured)
    fig.canvas.draw()
    assert len(fig.axes) >= 2


def test_model_allan_variance_matches_a_simulated_coloured_sensor():
    """White noise, a first-order Gauss-Markov bias and a random walk simulated here (exact
    discrete recursions, numpy): the overlapping Allan deviation of the stream lies on
    allan.model_allan_variance within its sampling scatter at every tau, across the GM's bump."""
    from fleetins.reports.allan import model_allan_variance

    rng = np.random.default_rng(77)
    h, n = 0.05, 400_000  # 20 Hz for 20000 s
    white, sigma, corr, walk = 2e-3, 5e-3, 30.0, 2e-5
    phi = np.exp(-h / corr)
    drive = sigma * np.sqrt(1.0 - phi**2) * rng.standard_normal(n)
    gm = np.empty(n)
    gm[0] = sigma * rng.standard_normal()
    for k in range(1, n):  # the recursion of a first-order Gauss-Markov process sampled at h
        gm[k] = phi * gm[k - 1] + drive[k]
    rw = np.cumsum(walk * np.sqrt(h) * rng.standard_normal(n))
    rate = white / np.sqrt(h) * rng.standard_normal(n) + gm + rw
    taus = np.array([0.5, 2.0, 10.0, 30.0, 100.0, 300.0])
    tau, adev = overlapping_adev(rate[:, None], 1.0 / h, taus)
    model = np.sqrt(model_allan_variance(tau, white, walk, sigma, corr))
    # the averaging of the rate over each sample h is the sampled process' own; relative scatter of
    # an overlapping estimate ~ 1/sqrt(n tau / h / tau-ish clusters): generous 4 sigma
    clusters = n * h / tau
    assert np.all(np.abs(adev[:, 0] / model - 1.0) < 4.0 / np.sqrt(clusters) + 0.03), (
        adev[:, 0] / model
    )


def test_wandering_mean_sigma_matches_simulated_records():
    """The scatter of a record's mean of a stationary Gauss-Markov bias over many records (numpy
    simulation) against allan.wandering_mean_sigma."""
    from fleetins.reports.allan import wandering_mean_sigma

    rng = np.random.default_rng(3)
    h, n, records, sigma, corr = 1.0, 600, 4000, 1.0, 100.0
    phi = np.exp(-h / corr)
    x = np.empty((records, n))
    x[:, 0] = sigma * rng.standard_normal(records)
    for k in range(1, n):
        x[:, k] = phi * x[:, k - 1] + sigma * np.sqrt(1 - phi**2) * rng.standard_normal(records)
    expected = wandering_mean_sigma(n * h, gm_sigma=sigma, gm_time=corr)
    assert abs(x.mean(axis=1).std() / expected - 1.0) < 0.05
