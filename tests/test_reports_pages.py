"""The report's content (fleetins.reports): confidence intervals, error budget, Allan noise check,
bounds from t = 0, position rate, one-ship and small-fleet reports, truth/sensor/budget/seed-paper
pages, atomic writes, progress.

Real runs are short (60 s of the seed and cruise scenarios) so that the default suite stays fast.
"""

from __future__ import annotations

import hashlib
from types import SimpleNamespace

import numpy as np
import pytest

from fleetins.engine import load_run, runner
from fleetins.engine.scenario import load_scenario
from fleetins.reports.stats import UNITS
from fleetins.reports import generate_report
from fleetins.reports.allan import noise_and_bias, triad_analysis
from fleetins.reports.bounds import SCHULER_RATE, fit_bound
from fleetins.reports.budget import INTERACTION, QUANTITIES, error_budget
from fleetins.engine.physics.earth import earth_model
from fleetins.engine.physics.linear_error import (
    CHANNELS,
    SOURCE_NAMES,
    propagate,
    propagate_sources,
)
from fleetins.reports.prediction import (
    Prediction,
    folded_normal_quantile,
    radial_cdf,
    radial_quantile,
)
from fleetins.reports.stats import (
    SCHULER_PERIOD_S,
    epoch_statistics,
    order_statistic_coverage,
    order_statistic_ranks,
    position_rate,
)

from test_reports import schuler_fleet, write_run

SCENARIOS = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenarios"
QUIET = {"log": lambda msg: None, "progress": False}


def flat(text: str) -> str:
    return " ".join(text.split())


def pdf_pages(path) -> list[str]:
    import pypdf

    return [flat(page.extract_text()) for page in pypdf.PdfReader(path).pages]


def digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


# -- real runs -------------------------------------------------------------------------------------
def real_run(root, name, ships, duration, record=(0,)):
    sc = load_scenario(SCENARIOS / f"{name}.toml", ships=ships, duration=duration)
    return runner.run_fleet(
        sc, root / f"{name}-{ships}", device="cpu", progress=False, record_imu=record
    )


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Reports of 1 and 8 seed-paper ships over 60 s (ship 0 recorded)."""
    root = tmp_path_factory.mktemp("pages")
    out = {}
    for ships in (1, 8):
        run_dir = real_run(root, "seed-paper", ships, 60)
        out[ships] = (run_dir, generate_report(run_dir, root / f"report-{ships}", **QUIET))
    return out


def test_one_ship_report_has_no_percentile_pages(reports):
    run_dir, result = reports[1]
    names = result["summary"]["page_names"]
    assert names[:7] == [
        "title_page",
        "trajectory_page",
        "sensor_page",
        "position_page",
        "velocity_page",
        "attitude_page",
        "budget_page",
    ]
    for fleet_only in ("summary_page", "histogram_page", "worst_ships_page", "theory_page"):
        assert fleet_only not in names
    assert {"allan_page", "seed_paper_page"} <= set(names)
    pages = pdf_pages(result["pdf"])
    cover = pages[0]
    assert "This run: 1 ship, 60 s, 2 ms updates" in cover and "1 ships" not in cover
    assert "ship's percentile in the theory" in cover and "theory p50" in cover
    assert (
        "One ship: its errors are shown against the linear theory's mean and 1/2/3-sigma band"
        in cover
    )
    text = " ".join(pages)
    for absent in ("fitted 95% bound", "p50 95% CI", "|error| 0..p95", "histogram", "Worst ships"):
        assert absent not in text, absent
    position = pages[names.index("position_page")]
    assert "Position error: ship 0" in position and "theory p5..p95 of the radial error" in position
    attitude = pages[names.index("attitude_page")]
    assert "theory mean ± 3 sigma" in attitude and "theory mean ± 1 sigma" in attitude
    bounds = open(result["bounds_csv"]).read()
    assert "not fitted: one ship" in bounds and "optimal" not in bounds


def test_fleet_report_pages_and_words(reports):
    run_dir, result = reports[8]
    names = result["summary"]["page_names"]
    listing = len(names) - names.index(
        "draw"
    )  # the scenario listing: one page per 78 lines of TOML
    assert names[:-listing] == [
        "title_page",
        "trajectory_page",
        "sensor_page",
        "position_page",
        "velocity_page",
        "attitude_page",
        "budget_page",
        "theory_page",
        "summary_page",
        "histogram_page",
        "scatter_page",
        "worst_ships_page",
        "allan_page",
        "seed_paper_page",
    ]
    assert listing >= 1 and set(names[-listing:]) == {"draw"}
    pages = dict(zip(names, pdf_pages(result["pdf"])))
    cover = pages["title_page"]
    # the run as stored (8 ships, 60 s), not the scenario file's description text (1 ship, 1450 s)
    assert (
        "This run: 8 ships, 60 s, 2 ms updates, two-sample strapdown, vertical channel held at "
        "the truth" in cover
    )
    assert (
        "The scenario file's own description (written for its default fleet and duration" in cover
    )
    for fragment in (
        "CEP (p50 of the radial position error)",
        "R95 (p95 of the radial position error)",
        "2DRMS",
        "horizontal velocity error, p95",
        "heading error, p50",
        "linear theory",
        "95% CI",
        "its lower limit, the only one there is",
        "needs >= 72 ships",
        "bias (fixed) 0.01 deg/h",
        "white noise (ARW) 0.001 deg/sqrt(h)",
        "bias (fixed) 100 ug",
        "white noise (VRW) 10 ug/sqrt(Hz)",
        "Where the final error comes from",
        "Initial navigation errors: none",
    ):
        assert fragment in cover, fragment
    assert "Truth: trajectory and ship motion of ship 0" in pages["trajectory_page"]
    assert (
        "speed (kn)" in pages["trajectory_page"] and "roll, pitch (deg)" in pages["trajectory_page"]
    )
    sensor = pages["sensor_page"]
    assert (
        "Sensors: true and measured IMU output (ship 0" in sensor
        and "measured - true (deg/h)" in sensor
    )
    assert "measured - true (ug)" in sensor
    assert "vel_d held at the truth reference" in pages["velocity_page"]
    assert (
        "Error budget at t = 60 s" in pages["budget_page"] and INTERACTION in pages["budget_page"]
    )
    assert (
        "accelerometer bias" in pages["budget_page"]
        and "this simulation (fleet rms, 8 ships)" in pages["budget_page"]
    )
    final = pages["summary_page"]
    assert "held at the truth reference (identically zero)" in final and "within" in final
    assert "solver" not in final and "lift" not in final and "HIGHS" not in final
    allan = pages["allan_page"]
    assert (
        "Sensor errors of ship 0" in allan
        and "noise check: every axis" in allan
        and "ug/sqrt(Hz)" in allan
    )
    assert "mg" not in allan.replace("missing", "")
    seed = pages["seed_paper_page"]
    for fragment in (
        "seed paper's reported accuracy",
        "0.01 - 0.02",
        "0.0001 - 0.001",
        "Why they differ",
        "the paper's end point is 1450 s",
    ):
        assert fragment in seed, fragment
    assert "1 ships" not in " ".join(pages.values())
    bounds = {
        line.split(",")[0]: line for line in open(result["bounds_csv"]).read().splitlines()[1:]
    }
    assert (
        "held at the truth reference" in bounds["vel_d"]
        and "held at the truth reference" in bounds["pos_d"]
    )
    assert result["summary"]["held_channels"] == ["vel_d", "pos_d"]


def test_theory_columns_and_budget_of_a_real_run(reports):
    run_dir, result = reports[8]
    header = open(result["epochs_csv"]).readline().strip().split(",")
    unit = {"rad": "rad", "m/s": "m_s", "m": "m"}
    for ch in CHANNELS:
        u = unit[UNITS[ch]]
        assert f"{ch}_sigma_pred_{u}" in header and f"{ch}_mean_pred_{u}" in header
    assert "horiz_p50_lo_m" in header and "horiz_p95_hi_m" in header and header[0] == "t_s"
    ships = open(result["ships_csv"]).readline().strip().split(",")
    assert "horiz_final_m" in ships and "att_n_maxabs_rad" in ships and "gyro_bias_x_deg_h" in ships
    assert "accel_bias_z_ug" in ships and "gyro_scale_y_ppm" in ships and ships[0] == "ship"
    # values: the shortest text that reads back to the same float64
    import csv as _csv

    rows = list(_csv.reader(open(result["epochs_csv"])))
    assert rows[2][0] == repr(float(rows[2][0])) and all(c == repr(float(c)) for c in rows[-1][1:6])


def test_reports_regenerate_byte_identical(reports, tmp_path):
    run_dir, result = reports[8]
    again = generate_report(run_dir, tmp_path / "again", **QUIET)
    for key in ("pdf", "epochs_csv", "ships_csv", "bounds_csv"):
        assert digest(again[key]) == digest(result[key]), key


# -- confidence intervals --------------------------------------------------------------------------
@pytest.mark.parametrize("n", [8, 37, 100, 400])
@pytest.mark.parametrize("q", [0.5, 0.95])
def test_order_statistic_intervals_cover_at_the_stated_rate(n, q):
    """Fleets of n ships drawn from a known distribution (|N(0, 1)|, whose q-quantile is known): the
    interval [X_(l), X_(u)] holds the true quantile in the fraction of fleets the binomial law gives
    (>= 95% where both limits exist), within 4 standard errors of 4000 fleets."""
    from scipy.stats import norm

    rng = np.random.default_rng(int(1000 * q) + n)
    fleets = 4000
    truth = norm.ppf(0.5 + 0.5 * q)  # quantile of |N(0, 1)|
    errors = rng.standard_normal((n, fleets))  # ships x epochs, as the report reduces them
    stats = epoch_statistics(errors)
    lo, hi = (stats["p50_lo"], stats["p50_hi"]) if q == 0.5 else (stats["p95_lo"], stats["p95_hi"])
    ranks = order_statistic_ranks(n, q)
    covered = np.where(np.isnan(lo), True, lo <= truth) & np.where(np.isnan(hi), True, truth <= hi)
    exact = order_statistic_coverage(n, q, ranks)
    tolerance = 4 * np.sqrt(exact * (1 - exact) / fleets) + 1e-9
    assert abs(covered.mean() - exact) <= tolerance, (covered.mean(), exact)
    if ranks[0] and ranks[1]:
        assert exact >= 0.95
    else:  # one side missing: the other holds at 97.5%
        assert exact >= 0.975 and n < 72
    if n < 72 and q == 0.95:
        assert ranks[1] is None and np.isnan(hi).all()


def test_confidence_ranks_small_fleets():
    assert order_statistic_ranks(1, 0.5) == (None, None) and order_statistic_ranks(5, 0.5) == (
        None,
        None,
    )
    assert order_statistic_ranks(6, 0.5) == (1, 6) and order_statistic_ranks(8, 0.5) == (1, 8)
    assert order_statistic_ranks(71, 0.95)[1] is None and order_statistic_ranks(72, 0.95)[1] == 72


# -- normal-error percentiles ----------------------------------------------------------------------
def test_radial_and_folded_quantiles_against_closed_forms_and_sampling():
    s = 3.0
    assert radial_quantile(np.zeros(2), s * s * np.eye(2), 0.5) == pytest.approx(
        s * np.sqrt(2 * np.log(2)), rel=1e-9
    )
    assert radial_quantile(np.zeros(2), s * s * np.eye(2), 0.95) == pytest.approx(
        s * np.sqrt(-2 * np.log(0.05)), rel=1e-9
    )
    assert folded_normal_quantile(0.0, 1.0, 0.95) == pytest.approx(1.959963984540054, rel=1e-9)
    from scipy.stats import rice

    for mean in ((100.0, 0.0), (0.0, 100.0), (70.0, 70.0), (1000.0, 5.0), (3.0, 4.0), (0.1, 0.0)):
        for q in (0.05, 0.5, 0.95):  # isotropic: the radial error is Rice distributed
            assert radial_quantile(np.array(mean), np.eye(2), q) == pytest.approx(
                rice.ppf(q, np.hypot(*mean)), rel=1e-9
            ), (mean, q)
    assert folded_normal_quantile(2.0, 0.0, 0.5) == 2.0
    rng = np.random.default_rng(4)
    for mean, cov in (
        ((5.0, -2.0), ((4.0, 1.5), (1.5, 1.0))),
        ((0.0, 30.0), ((1.0, 0.0), (0.0, 1e-8))),
        ((100.0, 0.0), ((4.0, 0.0), (0.0, 1.0))),
        ((0.0, 100.0), ((4.0, 0.0), (0.0, 1.0))),
    ):
        mean, cov = np.array(mean), np.array(cov)
        r = np.hypot(*rng.multivariate_normal(mean, cov, size=400_000).T)
        for q in (0.5, 0.95):
            value = radial_quantile(mean, cov, q)
            assert value == pytest.approx(np.percentile(r, 100 * q), rel=3e-3)
            assert radial_cdf(mean, cov, np.array([value]))[0] == pytest.approx(q, abs=1e-6)


# -- error budget ----------------------------------------------------------------------------------
def moving_profile(duration=600.0, dt=0.5):
    """A ship at 36 N sailing north-east at 8 m/s, rolling 5 deg (10 s) and pitching 2 deg (7 s),
    turning slowly."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    lat0 = np.radians(36.0)
    roll = np.radians(5.0) * np.sin(2 * np.pi * t / 10)
    pitch = np.radians(2.0) * np.sin(2 * np.pi * t / 7)
    yaw = np.radians(45.0) + 1e-3 * t
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll / 2),
        np.sin(roll / 2),
        np.cos(pitch / 2),
        np.sin(pitch / 2),
        np.cos(yaw / 2),
        np.sin(yaw / 2),
    )
    quat = np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        -1,
    )
    vel = np.stack([8 * np.cos(yaw), 8 * np.sin(yaw), np.zeros_like(t)], -1)
    e = earth_model(lat0, 0.0)
    lat = lat0 + np.cumsum(vel[:, 0]) * dt / e["R_M"]
    lon = np.cumsum(vel[:, 1]) * dt / (e["R_N"] * np.cos(lat0))
    f_b = np.tile([0.0, 0.0, -9.8], (t.size, 1)) + 0.3 * np.stack([np.sin(t), np.cos(t), 0 * t], -1)
    w_b = np.stack(
        [
            np.radians(5.0) * 2 * np.pi / 10 * np.cos(2 * np.pi * t / 10),
            np.radians(2.0) * 2 * np.pi / 7 * np.cos(2 * np.pi * t / 7),
            np.full(t.size, 1e-3),
        ],
        -1,
    )
    return {
        "t": t,
        "lat": lat,
        "lon": lon,
        "h": np.zeros_like(t),
        "vel_ned": vel,
        "quat": quat,
        "f_b": f_b,
        "omega_ib_b": w_b,
    }


SENSORS = {
    "gyro_bias": np.radians([0.01, -0.02, 0.015]) / 3600,
    "gyro_bias_sigma": np.radians([0.005] * 3) / 3600,
    "gyro_scale": np.array([20e-6, 0, -10e-6]),
    "gyro_scale_sigma": np.full(3, 5e-6),
    "gyro_noise": np.radians([0.002] * 3) / 60,
    "accel_bias": 9.80665e-6 * np.array([50.0, -30.0, 10.0]),
    "accel_bias_sigma": np.full(3, 25 * 9.80665e-6),
    "accel_scale": np.array([0, 100e-6, 0]),
    "accel_scale_sigma": np.full(3, 50e-6),
    "accel_noise": np.full(3, 10 * 9.80665e-6),
}
ONE_SOURCE = {
    "gyro_bias": ("gyro_bias", "gyro_bias_sigma"),
    "gyro_scale": ("gyro_scale", "gyro_scale_sigma"),
    "gyro_noise": ("gyro_noise",),
    "accel_bias": ("accel_bias", "accel_bias_sigma"),
    "accel_scale": ("accel_scale", "accel_scale_sigma"),
    "accel_noise": ("accel_noise",),
}


@pytest.fixture(scope="module")
def sources():
    prof = moving_profile()
    idx = np.arange(0, prof["t"].size, 4)
    return prof, idx, propagate_sources(prof, SENSORS, output_index=idx)


def test_each_source_is_propagate_with_that_source_alone(sources):
    prof, idx, split = sources
    assert set(split["sources"]) == set(SOURCE_NAMES)
    for name, keys in ONE_SOURCE.items():
        alone = propagate(prof, {k: v for k, v in SENSORS.items() if k in keys}, output_index=idx)
        for c, ch in enumerate(CHANNELS):
            sigma, mean = (
                np.sqrt(split["sources"][name]["var"][:, c]),
                split["sources"][name]["mean"][:, c],
            )
            scale = max(np.max(alone["sigma"][ch]), np.max(np.abs(alone["mean"][ch])), 1e-300)
            assert np.max(np.abs(sigma - alone["sigma"][ch])) <= 1e-9 * scale, (name, ch)
            assert np.max(np.abs(mean - alone["mean"][ch])) <= 1e-9 * scale, (name, ch)


def test_contributions_add_in_variance_to_the_all_sources_prediction(sources):
    prof, idx, split = sources
    everything = propagate(prof, SENSORS, output_index=idx)
    var_sum = sum(s["var"] for s in split["sources"].values())
    mean_sum = sum(s["mean"] for s in split["sources"].values())
    for c, ch in enumerate(CHANNELS):
        scale = max(np.max(everything["sigma"][ch]) ** 2, 1e-300)
        # random parts: the sources' variances add to the all-sources variance
        assert np.max(np.abs(var_sum[:, c] - everything["sigma"][ch] ** 2)) <= 1e-9 * scale, ch
        assert np.max(np.abs(mean_sum[:, c] - everything["mean"][ch])) <= 1e-9 * max(
            np.max(np.abs(everything["mean"][ch])), 1e-300
        ), ch
    # the budget's rows (mean^2 + sigma^2 of each source, plus the fixed errors' interaction) add to
    # the all-sources mean square of each quantity
    pred = Prediction(
        t=split["t"],
        sources=split["sources"],
        total=split["total"],
        sensors=SENSORS,
        vertical_channel="truth",
    )
    budget = error_budget(
        pred, FakeStats({ch: SimpleNamespace(final=np.zeros(3)) for ch in CHANNELS})
    )
    for quantity, channels in QUANTITIES:
        rows = budget.ms[quantity]
        total = sum(
            everything["mean"][ch][-1] ** 2 + everything["sigma"][ch][-1] ** 2 for ch in channels
        )
        assert sum(rows.values()) == pytest.approx(total, rel=1e-9), quantity
        assert budget.total[quantity] == pytest.approx(total, rel=1e-9)
        assert sum(budget.share(quantity, row) for row in rows) == pytest.approx(1.0, rel=1e-9)
        assert all(rows[s] >= 0 for s in SOURCE_NAMES)


class FakeStats:
    def __init__(self, channels):
        self.channels, self.finite = channels, np.ones(3, bool)

    def __getitem__(self, ch):
        return self.channels[ch]


# -- Allan noise check -----------------------------------------------------------------------------
def test_allan_noise_check_does_not_flag_a_scale_factor_only_moving_ship():
    """A ship rolling 6 deg at 10 s and heaving: gyro and accelerometers with large scale factors,
    zero bias and the configured white noise. measured - true holds scale x motion and its density
    check fails; the noise stream (stored constants removed) passes, and the regression recovers the
    scale factor."""
    h, n = 1e-3, 600_000
    rng = np.random.default_rng(12)
    t = (np.arange(n) + 0.5) * h
    rate = np.stack(
        [
            np.radians(6) * 2 * np.pi / 10 * np.cos(2 * np.pi * t / 10),
            np.radians(2) * 2 * np.pi / 7 * np.cos(2 * np.pi * t / 7),
            np.radians(1.5) * 2 * np.pi / 12 * np.cos(2 * np.pi * t / 12),
        ],
        -1,
    )
    force = np.stack(
        [
            0.5 * np.sin(2 * np.pi * t / 9),
            0.7 * np.sin(2 * np.pi * t / 11),
            -9.8 + 0.6 * np.sin(2 * np.pi * t / 8),
        ],
        -1,
    )
    for true_rate, density, scale in (
        (rate, np.radians(0.002) / 60, np.array([3e-4, -2e-4, 4e-4])),
        (force, 10 * 9.80665e-6, np.array([5e-4, -4e-4, 3e-4])),
    ):
        true = true_rate * h
        noise = density * np.sqrt(h) * rng.standard_normal((n, 3))
        measured = (1.0 + scale) * (true + noise)
        naive = noise_and_bias(measured - true, h)
        naive_dev = (naive["noise_density"] - density) / naive["noise_density_sigma"]
        assert np.max(np.abs(naive_dev)) > 3, naive_dev  # the old check's false alarm
        result = triad_analysis(measured, true, h, np.zeros(3), scale)
        dev = (result["noise"]["noise_density"] - density) / result["noise"]["noise_density_sigma"]
        assert np.all(np.abs(dev) < 3), dev
        reg = result["regression"]
        assert np.all(np.abs(reg["scale"] - scale) < 4 * reg["scale_sigma"]), (reg["scale"], scale)
        assert np.all(np.abs(reg["bias"]) < 4 * reg["bias_sigma"])


def test_allan_page_of_a_real_moving_ship(tmp_path):
    """The cruise scenario (scale factors drawn per ship, a rolling and heaving ship): no
    white-noise flag."""
    run_dir = real_run(tmp_path, "cruise-moderate-sea", 1, 60)
    result = generate_report(run_dir, tmp_path / "report", **QUIET)
    pages = dict(zip(result["summary"]["page_names"], pdf_pages(result["pdf"])))
    assert (
        "noise check: every axis within 3 sigma of what the configured model predicts"
        in pages["allan_page"]
    )
    assert "Sensor errors of ship 0" in pages["allan_page"]
    assert "seed_paper_page" not in pages


# -- bounds ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", ["random walk + drift", "schuler velocity", "gyro-driven tilt"])
def test_bound_hugs_p95_from_t0(shape):
    t = np.arange(0, 3601, 5.0)
    ws = SCHULER_RATE
    p95 = {
        "random walk + drift": 2e-6 * np.sqrt(t) + 1e-8 * t,
        "schuler velocity": 0.3 * np.abs(np.sin(ws * t)) + 1e-3 * np.sqrt(t),
        "gyro-driven tilt": 1e-5 * (t - np.sin(ws * t) / ws) / t[-1] + 4e-6 * np.sqrt(t),
    }[shape]
    p95 = p95 * (1 + 0.02 * np.sin(0.05 * t) ** 2)  # a little structure the basis does not hold
    bound = fit_bound(t, p95)
    assert bound.status == "optimal" and (bound.values >= p95).all()
    assert bound.values[0] <= 0.01 * p95.max(), (
        bound.values[0] / p95.max()
    )  # starts at the p95 (0), not above
    assert bound.excess_max_rel < 0.15, bound.quality()
    assert bound.quality().startswith(f"covers p95 at all {t.size} epochs; within ")


def test_bound_of_a_fleet_starts_at_its_p95(tmp_path):
    from fleetins.reports.bounds import fit_bounds
    from fleetins.reports.stats import fleet_statistics

    t = np.arange(121) * 30.0
    stats = fleet_statistics(
        load_run(write_run(tmp_path / "run", t, schuler_fleet(200, t), shard_ships=100))
    )
    bounds = fit_bounds(t, {ch: stats[ch].p95 for ch in ("att_n", "vel_e", "pos_n", "horiz")})
    for ch, bound in bounds.items():
        p95 = stats[ch].p95
        assert (bound.values >= p95).all()
        assert bound.values[0] - p95[0] <= 0.05 * p95.max(), (
            ch,
            bound.values[0],
            p95[0],
            p95.max(),
        )


# -- position rate ---------------------------------------------------------------------------------
def test_position_rate_over_whole_schuler_periods():
    t = np.arange(0, 3 * SCHULER_PERIOD_S + 600, 10.0)
    growth = 1852.0 / 3600.0  # 1 nmi/h
    cep = growth * t + 500.0 * (1 - np.cos(2 * np.pi * t / SCHULER_PERIOD_S))
    rate = position_rate(t, cep)
    assert rate.periods == 3 and rate.rate_nmi_per_h == pytest.approx(1.0, rel=1e-4)
    assert "3 whole Schuler periods" in rate.reason
    short = position_rate(t[t < 1450], cep[t < 1450])
    assert (
        np.isnan(short.rate_nmi_per_h)
        and "shorter than one Schuler period (84.4 min)" in short.reason
    )


# -- output files and progress ---------------------------------------------------------------------
def test_outputs_are_written_atomically_and_progress_is_optional(tmp_path, monkeypatch, capsys):
    import fleetins.reports.pdf as pdf_mod

    t = np.arange(31) * 10.0
    run_dir = write_run(tmp_path / "run", t, schuler_fleet(12, t))
    out = tmp_path / "out"
    first = generate_report(run_dir, out, log=lambda m: None)
    lines = capsys.readouterr().err.strip().splitlines()  # progress: one line per stage on stderr
    assert all(line.startswith("report: ") for line in lines) and len(lines) >= 6, lines
    assert any("fleet statistics" in line for line in lines) and any(
        "report.pdf" in line for line in lines
    )
    before = {
        name: digest(out / name) for name in ("report.pdf", "epochs.csv", "ships.csv", "bounds.csv")
    }
    assert sorted(p.name for p in out.iterdir()) == sorted(before)  # no temporary file left behind

    def broken(f, *args, **kwargs):
        f.write(b"%PDF-1.4 half a page")
        raise RuntimeError("disk full")

    monkeypatch.setattr(pdf_mod, "write_pdf", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        generate_report(run_dir, out, **QUIET)
    assert capsys.readouterr().err == ""  # progress=False: silent
    assert {name: digest(out / name) for name in before} == before  # the old report is intact
    assert sorted(p.name for p in out.iterdir()) == sorted(before)
    assert first["summary"]["pdf_pages"] > 0
