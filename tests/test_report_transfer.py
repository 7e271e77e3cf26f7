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
from fleetins.reports import transfer as tr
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


def test_a_ship_without_a_finite_nees_leaves_that_epoch_only():
    ships, epochs = 4, 3
    nees = np.full((ships, epochs), 3.0)
    nees[:, 0] = NAN  # every ship at t = 0
    nees[1, 2] = NAN  # one ship at t = 2 s
    run = SimpleNamespace(
        t=np.arange(float(epochs)),
        meta={},
        read=lambda path: nees if path.endswith("consistency/nees_mis") else 2 * nees,
    )
    st = tr.nees_statistics(run, "s", False)["nees_mis"]
    np.testing.assert_array_equal(st["ships_at"], [0, 4, 3])
    np.testing.assert_array_equal(st["mean"], [NAN, 3.0, 3.0])
    lo3, hi3 = (chi2.ppf(q, 3 * 3) / 3 for q in (0.005, 0.995))
    assert st["lo_at"][2] == pytest.approx(lo3, rel=1e-12)
    assert st["hi_at"][2] == pytest.approx(hi3, rel=1e-12)
    assert math.isnan(st["lo_at"][0]) and st["lo"] == pytest.approx(tr.chi2_band(4, 3)[0])
    assert st["nonfinite"] == 5 and list(st["nonfinite_t"]) == [0.0, 2.0]
    assert st["bands"]["transient"]["epochs"] == 2  # t = 0 is neither counted nor drawn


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
    assert "21 filter states" in text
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
