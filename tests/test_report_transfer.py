"""The transfer-alignment pages (reports/transfer.py, reports/pages/transfer.py): the time to
accuracy and the chi-square band against hand-made expectations, and one small transfer run
end to end (CLI-equivalent engine run, report, PDF text, layout, CSV)."""

from __future__ import annotations

import csv
import functools
import math
from types import SimpleNamespace

import numpy as np
import pytest
from layout import faults
from scipy.stats import chi2

import fleetins.reports.pdf as pdf_mod
from fleetins.engine import runner
from fleetins.engine.scenario import parse_scenario
from fleetins.engine.store import load_run
from fleetins.reports import stored
from fleetins.reports import transfer as tr
from fleetins.reports.pages import transfer as pages
from fleetins.reports.generate import generate_report

ARCMIN = math.radians(1.0 / 60.0)
NAN = float("nan")


# -- time to accuracy ------------------------------------------------------------------------------
def test_time_to_accuracy_is_the_first_epoch_of_the_final_stay_below():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    magnitude = np.array(
        [
            [5.0, 0.5, 0.5, 2.0, 0.5, 0.5],  # below at 1 s, above again at 3 s, below from 4 s
            [5.0, 4.0, 3.0, 2.0, 1.5, 1.2],  # never below
            [0.1, 0.2, 0.3, 0.2, 0.1, 0.1],  # below from the start
            [5.0, 5.0, 5.0, 5.0, 5.0, 0.5],  # below at the last epoch only
            [5.0, 0.5, NAN, 0.5, 0.5, 0.5],  # a non-finite value is not below
            [2.0, 1.0, 0.5, 0.5, 0.5, 0.5],  # equal to the threshold is not below it
            [0.5, 0.5, 0.5, 0.5, 0.5, 3.0],  # above at the end: never within the run
        ]
    )
    got = tr.time_to_accuracy(t, magnitude, 1.0)
    np.testing.assert_array_equal(got, [4.0, NAN, 0.0, 5.0, 3.0, 2.0, NAN])


def test_time_to_accuracy_of_the_norm_and_of_each_axis():
    t = np.arange(4.0) * 10.0
    ships, epochs = 3, t.size
    err = np.zeros((3, ships, epochs))
    err[:, 0, :] = 0.7 * ARCMIN  # each axis below 1 arcmin, the norm (1.21 arcmin) never
    err[0, 1, :] = [-2, 0.5, -3, 0.9]  # x back above 1 arcmin at 20 s, below again from 30 s
    err[0, 1, :] *= ARCMIN
    err[2, 2, :] = [40, 2, 0.5, 0.5]  # z below 1 arcmin from 20 s and below 1 mrad from 10 s
    err[2, 2, :] *= ARCMIN
    acc = tr.accuracy(SimpleNamespace(t=t), "slave", errors=err)
    arcmin = {p: acc.times[("1 arcmin", p)] for p in tr.PARTS}
    np.testing.assert_array_equal(arcmin["norm"], [NAN, 30.0, 20.0])
    np.testing.assert_array_equal(arcmin["x"], [0.0, 30.0, 0.0])
    np.testing.assert_array_equal(arcmin["y"], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(arcmin["z"], [0.0, 0.0, 20.0])
    np.testing.assert_array_equal(acc.times[("1 mrad", "norm")], [0.0, 0.0, 10.0])
    row = acc.row("1 arcmin", "norm")
    assert (row["ships"], row["reached"], row["never"]) == (3, 2, 1)
    assert row["p50"] == 30.0 and math.isnan(row["p95"])  # 2 of 3 reach it: not 95% of them


def test_quantiles_rank_the_ships_that_never_reach_it_last():
    assert tr.quantile_reached(np.array([3.0, 1.0, NAN, 2.0]), 0.5) == 2.0  # 2nd of 4
    assert math.isnan(tr.quantile_reached(np.array([3.0, 1.0, NAN, 2.0]), 0.95))  # 4th of 4
    twenty = np.arange(1.0, 21.0)
    assert tr.quantile_reached(twenty, 0.95) == 19.0  # 19 of 20 ships by 19 s
    assert tr.quantile_reached(twenty, 0.5) == 10.0
    assert math.isnan(tr.quantile_reached(np.array([NAN, NAN, 1.0]), 0.5))


# -- chi-square band -------------------------------------------------------------------------------
@pytest.mark.parametrize("ships, dof", [(1, 3), (8, 15), (8, 21), (32, 3), (500, 21)])
def test_band_of_the_fleet_mean_is_chi_square_of_ships_times_dof(ships, dof):
    lo, hi = tr.chi2_band(ships, dof)
    assert lo == pytest.approx(chi2.ppf(0.005, ships * dof) / ships, rel=1e-12)
    assert hi == pytest.approx(chi2.ppf(0.995, ships * dof) / ships, rel=1e-12)
    assert lo < dof < hi
    lo_at, hi_at = tr.chi2_band(np.array([ships, 0]), dof)  # per epoch: as many ships as finite
    assert (lo_at[0], hi_at[0]) == (lo, hi) and np.isnan(lo_at[1]) and np.isnan(hi_at[1])


def test_band_holds_the_mean_of_consistent_ships_99_percent_of_the_time():
    rng = np.random.default_rng(26)
    ships, dof, draws = 8, 21, 40_000
    e = rng.standard_normal((draws, ships, dof))
    mean = np.mean(np.sum(e**2, axis=2), axis=1)  # e^T P^-1 e with P = I
    lo, hi = tr.chi2_band(ships, dof)
    se = math.sqrt(0.005 * 0.995 / draws)
    assert abs(np.mean(mean < lo) - 0.005) < 4 * se
    assert abs(np.mean(mean > hi) - 0.005) < 4 * se


def test_band_fractions_split_the_first_minute_from_the_rest():
    t = np.arange(0.0, 121.0, 10.0)  # 0, 10, ..., 120 s
    mean = np.array([0.0, 9, 9, 2, 2, 2, 2, 2, 0.1, 2, 2, 9, 2])
    got = tr.band_fractions(t, mean, 1.0, 3.0, 60.0)
    assert got["transient"] == {
        "epochs": 6,
        "inside": 4,
        "above": 2,
        "below": 0,
        "missing": 0,
        "fraction": 4 / 6,
    }  # t = 0 is not counted
    assert got["after"] == {
        "epochs": 6,
        "inside": 4,
        "above": 1,
        "below": 1,
        "missing": 0,
        "fraction": 4 / 6,
    }
    short = tr.band_fractions(t[:4], mean[:4], 1.0, 3.0, 60.0)
    assert short["after"]["epochs"] == 0 and math.isnan(short["after"]["fraction"])
    gaps = mean.copy()
    gaps[[2, 11]] = NAN  # an epoch without a finite mean is neither inside nor outside
    got = tr.band_fractions(t, gaps, 1.0, 3.0, 60.0)
    assert (got["transient"]["epochs"], got["transient"]["above"]) == (5, 1)
    assert (got["after"]["missing"], got["after"]["fraction"]) == (1, 4 / 5)


def _run(t, arrays: dict, meta: dict | None = None):
    """A stand-in run: transfer/NAME/<path> reads arrays[<path>] (sigma paths not named: 1)."""

    def read(path):
        key = path.split("/", 2)[2]
        if key in arrays:
            return arrays[key]
        assert key.startswith("sigma/"), key
        return np.ones_like(next(iter(arrays.values())))

    return SimpleNamespace(t=np.asarray(t, dtype=np.float64), meta=meta or {}, read=read)


def test_a_ship_without_a_finite_nees_leaves_that_epoch_only():
    ships, epochs = 4, 3
    nees = np.full((ships, epochs), 3.0)
    nees[:, 0] = NAN  # every ship at t = 0
    nees[1, 2] = NAN  # one ship at t = 2 s
    run = _run(
        np.arange(float(epochs)), {"consistency/nees_mis": nees, "consistency/nees": 2 * nees}
    )
    slave = {"name": "s", "flexure_states": False}
    st = tr.nees_statistics(run, slave)["nees_mis"]
    np.testing.assert_array_equal(st["ships_at"], [0, 4, 3])
    np.testing.assert_array_equal(st["mean"], [NAN, 3.0, 3.0])
    lo3, hi3 = (chi2.ppf(q, 3 * 3) / 3 for q in (0.005, 0.995))
    assert st["lo_at"][2] == pytest.approx(lo3, rel=1e-12)
    assert st["hi_at"][2] == pytest.approx(hi3, rel=1e-12)
    assert math.isnan(st["lo_at"][0]) and st["lo"] == pytest.approx(tr.chi2_band(4, 3)[0])
    assert st["nonfinite"] == 5 and list(st["nonfinite_t"]) == [0.0, 2.0]
    assert st["bands"]["transient"]["epochs"] == 2  # t = 0 is neither counted nor drawn


# -- the NEES's degrees of freedom -----------------------------------------------------------------
@pytest.mark.parametrize(
    "flexure, master, count",
    [(False, None, 15), (True, None, 21), (False, False, 15), (False, True, 18), (True, True, 24)],
)
def test_the_filter_has_15_states_plus_6_flexure_plus_3_master(flexure, master, count):
    slave = {"name": "s", "flexure_states": flexure}
    if master is not None:  # absent in runs from before the master's states: none
        slave["master_states"] = master
    names = tr.state_names(slave)
    assert tr.state_count(slave) == len(names) == count == len(set(names))
    assert names[:15] == tuple(
        f"{g}_{a}"
        for g, axes in (
            ("att", "ned"),
            ("vel", "ned"),
            ("gyro_bias", "xyz"),
            ("accel_bias", "xyz"),
            ("mis", "xyz"),
        )
        for a in axes
    )
    assert ("flex_y" in names, "flex_rate_z" in names) == (flexure, flexure)
    assert ("master_vel_d" in names) == bool(master)


def test_the_dof_is_the_count_of_states_of_nonzero_sigma():
    """24 states; master_vel_d of sigma 0 at every ship and epoch (a vertical channel held to the
    truth): 23 everywhere but for ship 2, whose flex_y sigma is 0 from t = 2 s (a flexure axis of
    model sigma 0) and ship 3, whose att_n sigma is nan at t = 3 s (not > 0: the kernel's NEES
    leaves a state out where its variance is not > 0)."""
    ships, t = 4, np.arange(5.0)
    shape = (ships, t.size)
    nees = np.full(shape, 23.0)
    nees[1, 4] = NAN  # a ship without a finite NEES: its dof leaves that epoch's band too
    flex_y = np.ones(shape)
    flex_y[2, 2:] = 0.0
    att_n = np.ones(shape)
    att_n[3, 3] = NAN
    run = _run(
        t,
        {
            "consistency/nees": nees,
            "consistency/nees_mis": np.full(shape, 3.0),
            "sigma/master_vel_d": np.zeros(shape),
            "sigma/flex_y": flex_y,
            "sigma/att_n": att_n,
        },
    )
    slave = {"name": "s", "flexure_states": True, "master_states": True}
    dof = tr.state_dof(run, slave)
    expected = np.full(shape, 23)
    expected[2, 2:] = 22
    expected[3, 3] = 22
    np.testing.assert_array_equal(dof, expected)
    assert tr.zero_variance_states(run, slave) == ("att_n", "flex_y", "master_vel_d")
    summary = tr.dof_summary(t, dof)
    assert summary == {"single": None, "range": (22, 23), "t0": (23, 23)}

    st = tr.nees_statistics(run, slave)["nees"]
    assert st["states"] == 24 and st["dof"] is None and st["dof_range"] == (22, 23)
    # each epoch's band: chi-square of the sum of its finite ships' dof, over those ships
    sums = [92, 92, 91, 90, 22 + 23 + 23]
    finite = [4, 4, 4, 4, 3]
    np.testing.assert_array_equal(st["ships_at"], finite)
    np.testing.assert_allclose(st["dof_at"], np.divide(sums, finite), rtol=1e-15)
    for k, (total, n) in enumerate(zip(sums, finite)):
        assert st["lo_at"][k] == pytest.approx(chi2.ppf(0.005, total) / n, rel=1e-12)
        assert st["hi_at"][k] == pytest.approx(chi2.ppf(0.995, total) / n, rel=1e-12)
    # the whole fleet's band at the last epoch, over all 4 ships: 23, 23, 22, 23
    assert st["dof_last"] == pytest.approx(91 / 4)
    assert st["lo"] == pytest.approx(chi2.ppf(0.005, 91) / 4, rel=1e-12)
    mis = tr.nees_statistics(run, slave)["nees_mis"]
    assert (mis["dof"], mis["states"]) == (3, 3)


def test_one_dof_for_the_fleet_when_every_ship_and_epoch_after_t0_has_it():
    """The master's down velocity sigma 0 after t = 0 only: 23 there, the t = 0 count told apart;
    the band is then that of 23 at every epoch after t = 0."""
    ships, t = 3, np.arange(4.0)
    shape = (ships, t.size)
    down = np.zeros(shape)
    down[:, 0] = 0.01
    run = _run(
        t,
        {
            "consistency/nees": np.full(shape, 23.0),
            "consistency/nees_mis": np.full(shape, 3.0),
            "sigma/master_vel_d": down,
        },
    )
    slave = {"name": "s", "flexure_states": True, "master_states": True}
    st = tr.nees_statistics(run, slave)["nees"]
    assert (st["dof"], st["dof_range"], st["dof_t0"]) == (23, (23, 23), (24, 24))
    assert (st["lo"], st["hi"]) == tr.chi2_band(ships, 23)
    assert st["lo_at"][0] == pytest.approx(tr.chi2_band(ships, 24)[0], rel=1e-12)
    assert st["lo_at"][1] == pytest.approx(tr.chi2_band(ships, 23)[0], rel=1e-12)
    assert tr.zero_variance_states(run, slave) == ("master_vel_d",)
    every = _run(t, {"consistency/nees": np.ones(shape), "consistency/nees_mis": np.ones(shape)})
    rigid = {"name": "s", "flexure_states": False}
    assert tr.nees_statistics(every, rigid)["nees"]["dof"] == 15
    assert tr.zero_variance_states(every, rigid) == ()


# -- the stored scenario and the header's words ----------------------------------------------------
def _stored_transfer(flexure: dict, **transfer):
    meta = {
        "scenario": {
            "name": "x",
            "seed": 1,
            "duration": 10.0,
            "transfer": {
                "matching": "velocity+attitude",
                "interval": 0.1,
                "master": "ins",
                "slaves": [
                    {
                        "name": "s",
                        "lever_arm": [40.0, 0.0, -5.0],
                        "mounting_sigma": [0.01] * 3,
                        "flexure_states": True,
                        "flexure": flexure,
                    }
                ],
                **transfer,
            },
        }
    }
    return stored.from_meta(meta)[0].transfer


def test_an_older_stored_flexure_reads_the_gauss_markov_part_as_the_filters_model():
    spec = _stored_transfer({"sigma": [0.001] * 3, "correlation_time": [2.0, 2.0, 1.0]})
    flex = spec.slaves[0].flexure
    assert (flex.sea_sigma, flex.bending_stiffness, flex.sea) == (0.0, 0.0, False)
    sigma, w0, zeta = flex.model()
    assert sigma == (0.001,) * 3 and w0 == (1.073, 1.073, 2.146) and zeta == (1.0,) * 3
    assert not spec.master_states and spec.master_velocity_correlation_time == 0.0


def test_the_new_stored_flexure_and_master_keys_are_read():
    spec = _stored_transfer(
        {
            "sigma": [0.0] * 3,
            "correlation_time": [0.0] * 3,
            "sea_sigma": 3 * ARCMIN,
            "bending_stiffness": 0.0,
            "model_sigma": [0.0, 3 * ARCMIN, 0.0],
            "model_frequency": [1.0, 0.93, 1.0],
            "model_damping_ratio": [1.0, 0.15, 1.0],
            "knot_interval": 0.02,
        },
        matching="velocity+rate",
        master_velocity_sigma=[0.007, 0.007, 0.0],
        master_velocity_correlation_time=60.0,
    )
    flex = spec.slaves[0].flexure
    assert flex.sea and not flex.gauss_markov
    assert flex.model() == ((0.0, 3 * ARCMIN, 0.0), (1.0, 0.93, 1.0), (1.0, 0.15, 1.0))
    assert spec.master_states and spec.matching == "velocity+rate"
    modelled = "; ".join(pages.flexure_words(spec.slaves[0], True))
    assert "sea-driven bend about y of 3 arcmin rms" in modelled
    assert "Gauss-Markov 0" not in modelled and "no dynamic flexure" not in modelled
    assert "sigma (0, 3, 0) arcmin, w0 (1, 0.93, 1) rad/s, zeta (1, 0.15, 1)" in modelled
    alone = "; ".join(pages.flexure_words(spec.slaves[0], False))
    assert "no dynamic flexure" not in alone and "not modelled by the filter" in alone
    assert "correlation time 60 s" in pages.master_state_words(spec)


def _master_run(**transfer):
    flexure = {"sigma": [0.001] * 3, "correlation_time": [2.0] * 3}
    meta = {
        "scenario": {
            "name": "x",
            "seed": 1,
            "duration": 10.0,
            "transfer": {
                "interval": 0.1,
                "master": "ins",
                "link_velocity_noise": [0.01] * 3,
                "link_attitude_noise": [1e-4] * 3,
                "master_attitude_sigma": [10 * ARCMIN / 60] * 3,
                "slaves": [
                    {
                        "name": "s",
                        "lever_arm": [1.0, 0.0, 0.0],
                        "mounting_sigma": [0.01] * 3,
                        "flexure_states": True,
                        "flexure": flexure,
                    }
                ],
                **transfer,
            },
        }
    }
    return SimpleNamespace(
        t=np.array([0.0, 1.0]), meta=meta, read=lambda path, sel=None: np.full(4, 0.005)
    )


def test_the_master_note_tells_states_from_white_noise_and_the_matching():
    states = pages.master_words(
        _master_run(
            matching="velocity+attitude",
            master_velocity_sigma=[0.007, 0.007, 0.0],
            master_velocity_correlation_time=60.0,
        )
    )
    assert "as 3 first-order Gauss-Markov states" in states and "no part in the NEES" in states
    assert "white noise of the attitude rows" in states
    assert "only as white measurement noise" not in states
    white = pages.master_words(
        _master_run(matching="velocity+attitude", master_velocity_sigma=[0.007] * 3)
    )
    assert "only as white measurement noise, no states" in white and "Gauss-Markov" not in white
    rate = pages.master_words(
        _master_run(
            matching="velocity+rate",
            master_velocity_sigma=[0.007] * 3,
            master_velocity_correlation_time=60.0,
        )
    )
    assert "without attitude rows, only in the start's attitude variance" in rate
    assert "white noise of the attitude rows" not in rate and "no part in the NEES" not in rate
    assert "gyro's white noise in the rate rows" in rate
    velocity = pages.master_words(
        _master_run(matching="velocity", master_velocity_sigma=[0.007] * 3)
    )
    assert "rate rows" not in velocity and "without attitude rows" in velocity


# -- end to end ------------------------------------------------------------------------------------
SMALL = """
[run]
description = "a calm straight course, one slave, velocity+attitude"
duration = "30 s"
dt = "2 ms"
output_interval = "1 s"
vertical_channel = "truth"
[fleet]
ships = 8
seed = 7
[initial]
latitude = "30 deg"
longitude = "120 deg"
course = "0 deg"
speed = "10 kn"
[[motion.segment]]
kind = "straight"
duration = "30 s"
[oscillation]
roll = [{ amplitude = "5 deg", period = "10 s" }]
pitch = [{ amplitude = "2 deg", period = "7 s" }]
[imu]
grade = "navigation"
[transfer]
matching = "velocity+attitude"
rate = "10 Hz"
master = "perfect"
link_velocity_noise = "0.01 m/s"
link_attitude_noise = "0.1 mrad"
[[transfer.slave]]
name = "aircraft"
lever_arm = ["100 m", "0 m", "-10 m"]
mounting_sigma = "1 deg"
[transfer.slave.gyro]
bias_sigma = "1 deg/h"
noise = "0.05 deg/sqrt(h)"
[transfer.slave.accel]
bias_sigma = "100 ug"
noise = "50 ug/sqrt(Hz)"
[transfer.slave.flexure]
sigma = "2 arcmin"
correlation_time = "2 s"
"""


def test_a_transfer_run_has_its_pages_csv_and_a_clean_layout(tmp_path, monkeypatch):
    pypdf = pytest.importorskip("pypdf")
    sc = parse_scenario(SMALL, "transfer-small.toml")
    run_dir = tmp_path / "run"
    runner.run_fleet(sc, run_dir, device="cpu", progress=False)
    found, names = [], []

    def inspect(name, fig):
        names.append(name)
        found.extend(faults(name, fig))

    monkeypatch.setattr(pdf_mod, "write_pdf", functools.partial(pdf_mod.write_pdf, inspect=inspect))
    result = generate_report(run_dir, tmp_path / "report", progress=False, log=lambda m: None)
    assert not found, "\n".join(found)
    pages = [f"transfer_{k}_page_aircraft" for k in ("misalignment", "accuracy", "nees")]
    assert [n for n in names if n.startswith("transfer_")] == pages
    text = " ".join(
        " ".join(p.extract_text().split()) for p in pypdf.PdfReader(result["pdf"]).pages
    )  # whitespace as one space: a phrase may wrap
    assert "Transfer alignment of slave 'aircraft'" in text
    assert "velocity+attitude matching" in text and "master: perfect" in text
    assert "21 filter states" in text and "filter states, " not in text  # all 21 nonzero
    assert "here none: dof = the count of states whose stored sigma is > 0, 21 at every" in text
    assert "no dynamic flexure" not in text and "Gauss-Markov 2 arcmin per axis" in text
    assert "no epochs after it" in text  # a 30 s run has no epoch after the first minute
    assert "linearization transient" not in text  # ... so it claims nothing about it

    # the CSV: one row per ship, its times those of the store's errors (an independent loop)
    run = load_run(run_dir)
    err = np.stack([run.read(f"transfer/aircraft/error/mis_{a}") for a in "xyz"])
    with open(result["transfer_aircraft_csv"]) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 and set(rows[0]) == {
        "ship",
        "nonfinite",
        *(f"t_{tag}_{p}_s" for tag in ("1arcmin", "1mrad") for p in ("norm", "x", "y", "z")),
    }
    for ship, row in enumerate(rows):
        assert int(row["ship"]) == ship and row["nonfinite"] == "0"
        for tag, threshold in (("1arcmin", ARCMIN), ("1mrad", 1e-3)):
            for part, mag in (("norm", np.linalg.norm(err[:, ship], axis=0)),) + tuple(
                (a, np.abs(err[k, ship])) for k, a in enumerate("xyz")
            ):
                expected = NAN
                for k in range(run.epochs - 1, -1, -1):
                    if not mag[k] < threshold:
                        break
                    expected = run.t[k]
                value = float(row[f"t_{tag}_{part}_s"])
                assert value == expected or (math.isnan(value) and math.isnan(expected))


def test_a_sweep_run_has_the_pages_of_each_value_over_its_own_ships(tmp_path, monkeypatch):
    pypdf = pytest.importorskip("pypdf")
    text = SMALL + '[sweep]\nkey = "transfer.matching"\nvalues = ["velocity", "velocity+attitude"]'
    sc = parse_scenario(text, "transfer-sweep.toml", duration="20 s")
    assert sc.sweep.ships_per_value == 4
    run_dir = tmp_path / "run"
    runner.run_fleet(sc, run_dir, device="cpu", progress=False)
    found, names = [], []

    def inspect(name, fig):
        names.append(name)
        found.extend(faults(name, fig))

    monkeypatch.setattr(pdf_mod, "write_pdf", functools.partial(pdf_mod.write_pdf, inspect=inspect))
    result = generate_report(run_dir, tmp_path / "report", progress=False, log=lambda m: None)
    assert not found, "\n".join(found)
    assert [n for n in names if n.startswith("transfer_")] == [
        f"transfer_{k}_page_aircraft_value{i}"
        for i in range(2)
        for k in ("misalignment", "accuracy", "nees")
    ]
    text = " ".join(
        " ".join(p.extract_text().split()) for p in pypdf.PdfReader(result["pdf"]).pages
    )
    assert "misalignment · value 1 of 2" in text and "(NEES) · value 2 of 2" in text
    assert "transfer.matching = velocity, ships 0 to 3 alone" in text
    assert "transfer.matching = velocity+attitude, ships 4 to 7 alone" in text
    assert "velocity matching · master: perfect · 4 ships" in text
    assert "velocity+attitude matching · master: perfect · 4 ships" in text

    # each value's statistics are those of its own ships: the view reads its block alone
    run = load_run(run_dir)
    views = tr.value_runs(run)
    assert [(v.ship0, v.ship1, v.label) for v in views] == [
        (0, 4, "velocity"),
        (4, 8, "velocity+attitude"),
    ]
    err = run.read("transfer/aircraft/error/mis_x")
    sig = run.read("transfer/aircraft/sigma/mis_x")
    for v in views:
        st = tr.misalignment_statistics(v, "aircraft")
        block = err[v.ship0 : v.ship1]
        np.testing.assert_array_equal(st["x"]["rms"], np.sqrt(np.mean(block**2, axis=0)))
        np.testing.assert_array_equal(st["x"]["sigma"], np.median(sig[v.ship0 : v.ship1], axis=0))
        assert stored.scenario_of(v).transfer.matching == v.label
    # attitude matching finds the heading misalignment: its sigma ends below velocity matching's
    assert np.median(sig[4:, -1]) < np.median(sig[:4, -1])
    with open(result["transfer_aircraft_csv"]) as f:
        rows = list(csv.DictReader(f))
    assert [(int(r["sweep_value"]), int(r["ship"])) for r in rows] == [
        (s // 4, s) for s in range(8)
    ]
    for v in views:
        acc = tr.accuracy(v, "aircraft")
        for k, row in enumerate(rows[v.ship0 : v.ship1]):
            value = float(row["t_1mrad_norm_s"])
            expected = acc.times[("1 mrad", "norm")][k]
            assert value == expected or (math.isnan(value) and math.isnan(expected))
