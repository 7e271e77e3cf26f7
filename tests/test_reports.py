"""Accuracy reports (fleetins.reports): statistics, bounds, CSV files, PDF, CLI hook. Synthetic
stored runs only."""

from __future__ import annotations

import csv
import re
import hashlib

import numpy as np
import pytest

from fleetins.engine.physics.channels import ERROR_CHANNELS
from fleetins.engine.store import RunWriter, load_run
from fleetins.reports import generate_report, main
from fleetins.reports.bench_report import synthetic_sensors
from fleetins.reports.bounds import BASIS_NAMES, SCHULER_RATE, fit_bound
from fleetins.reports.stats import CHANNELS, CI_FIELDS, EPOCH_STATS, order_statistic_ranks

CREATED = "2026-12-14T12:00:00+00:00"
SCENARIO_TEXT = "\n".join(
    [
        "# synthetic scenario for the report tests",
        "[scenario]",
        'name = "report-test"',
        'description = "synthetic fleet: Schuler + drift + noise"',
        "[fleet]",
        "ships = 37",
        "seed = 11",
    ]
    + [f'# filler line {i} to force a second listing page, cost = "$5"' for i in range(90)]
)
STAT_SUFFIXES = EPOCH_STATS + CI_FIELDS + ("bound",)


# -- synthetic runs --------------------------------------------------------------------------------
def meta_for(ships: int, t: np.ndarray, seed: int = 11, name: str = "report-test") -> dict:
    return {
        "ships": ships,
        "seed": seed,
        "dt": 0.002,
        "duration": float(t[-1]),
        "scenario": {"name": name, "description": "synthetic fleet for the report tests"},
        "scenario_text": SCENARIO_TEXT,
        "device": "cpu",
        "algorithm": "two-sample",
        "created": CREATED,
        "versions": {"fleetins": "0.1.0", "numpy": np.__version__},
    }


def write_run(run_dir, t, errors: dict, *, sensors=None, shard_ships=10, seed=11, finish=True):
    """Store a run with every error channel (missing ones zero) for every shard."""
    ships = next(iter(errors.values())).shape[0]
    writer = RunWriter.create(
        run_dir,
        meta_for(ships, t, seed),
        t=t,
        shard_ships=shard_ships,
        epoch_chunk=max(1, t.size // 2),
    )
    errors = {ch: errors.get(ch, np.zeros((ships, t.size))) for ch in ERROR_CHANNELS}
    rng = np.random.default_rng(seed)
    sensors = sensors or synthetic_sensors(rng, ships)
    for shard, (a, b) in enumerate(writer.shards):
        writer.write_epochs(a, 0, {"error": {ch: v[a:b] for ch, v in errors.items()}})
        writer.write_sensors(a, {name: v[a:b] for name, v in sensors.items()})
        writer.mark_done(shard, {"ships": [a, b]})
    if finish:
        writer.finish()
    return run_dir


def schuler_fleet(ships: int, t: np.ndarray, seed: int = 11) -> dict:
    """Schuler oscillation + drift + noise with per-ship random amplitudes; vertical channels zero
    (marine)."""
    rng = np.random.default_rng(seed)
    scales = {"att": 2e-5, "rol": 2e-5, "pit": 2e-5, "hea": 1e-4, "vel": 0.05, "pos": 200.0}
    schuler, drift = 1.0 - np.cos(SCHULER_RATE * t), t / t[-1]
    errors = {}
    for ch in ERROR_CHANNELS:
        s = scales[ch[:3]]
        a, b = rng.standard_normal((2, ships, 1)) * s
        errors[ch] = a * schuler + b * drift + 0.05 * s * rng.standard_normal((ships, t.size))
    errors["vel_d"] = np.zeros((ships, t.size))
    errors["pos_d"] = np.zeros((ships, t.size))
    return errors


UNIT = re.compile(r"_(rad|m_s|m|s)$")


def read_csv(path) -> dict[str, np.ndarray]:
    """Columns by name, the unit suffix of the report's column names (att_n_p95_rad, t_s)
    dropped."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {UNIT.sub("", name): np.array([row[i] for row in body]) for i, name in enumerate(header)}


def numeric(columns: dict) -> dict[str, np.ndarray]:
    out = {}
    for name, values in columns.items():
        try:
            out[name] = values.astype(np.float64)
        except ValueError:
            out[name] = values
    return out


def errors_with_horiz(run) -> dict[str, np.ndarray]:
    errors = {ch: run.error[ch] for ch in ERROR_CHANNELS}
    errors["horiz"] = np.sqrt(errors["pos_n"] ** 2 + errors["pos_e"] ** 2)
    return errors


def reference_statistics(x: np.ndarray) -> dict[str, np.ndarray]:
    a = np.abs(x)
    ordered = np.sort(a, axis=0)
    n = x.shape[0]
    ranks = order_statistic_ranks(n, 0.5) + order_statistic_ranks(n, 0.95)
    ci = {
        name: ordered[r - 1] if r else np.full(x.shape[1], np.nan)
        for name, r in zip(CI_FIELDS, ranks)
    }
    return {
        "mean": x.mean(axis=0),
        "std": x.std(axis=0, ddof=1),
        "rms": np.sqrt(np.mean(x**2, axis=0)),
        "p50": np.percentile(a, 50, axis=0, method="linear"),
        "p95": np.percentile(a, 95, axis=0, method="linear"),
        "p99": np.percentile(a, 99, axis=0, method="linear"),
        "max": a.max(axis=0),
        **ci,
    }


def theory_page(fig, run, stats) -> bool:
    fig.text(0.1, 0.9, "Theory page hook")
    return True


def skipped_page(fig, run, stats) -> bool:
    return False


def sigma_columns(run, stats) -> dict:
    return {"pos_n_sigma_pred": 2.0 * stats["pos_n"].std}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A 37-ship, 121-epoch run (4 shards) and its report, generated with the page/column hooks."""
    root = tmp_path_factory.mktemp("base")
    t = np.arange(121) * 30.0
    run_dir = write_run(root / "run", t, schuler_fleet(37, t))
    result = generate_report(
        run_dir,
        root / "out",
        extra_pages=(theory_page, skipped_page),
        extra_columns=sigma_columns,
        log=lambda msg: None,
    )
    return run_dir, root, result


# -- statistics ------------------------------------------------------------------------------------
def test_epoch_statistics_equal_numpy(base):
    run_dir, _, result = base
    run = load_run(run_dir)
    epochs = numeric(read_csv(result["epochs_csv"]))
    expected_columns = (
        ["t"] + [f"{ch}_{s}" for ch in CHANNELS for s in STAT_SUFFIXES] + ["pos_n_sigma_pred"]
    )
    assert list(epochs) == expected_columns
    np.testing.assert_array_equal(epochs["t"], run.t)
    for ch, x in errors_with_horiz(run).items():
        for name, values in reference_statistics(x).items():
            np.testing.assert_allclose(
                epochs[f"{ch}_{name}"], values, rtol=1e-12, atol=0, err_msg=f"{ch}_{name}"
            )
    # 37 ships: the p50 interval is ships ranked 13..25, p95 has a lower limit (rank 32) and no
    # upper one
    assert order_statistic_ranks(37, 0.5) == (13, 25) and order_statistic_ranks(37, 0.95) == (
        32,
        None,
    )
    assert (
        np.isnan(epochs["horiz_p95_hi"]).all()
        and (epochs["horiz_p95_lo"] <= epochs["horiz_p95"]).all()
    )
    np.testing.assert_allclose(
        epochs["pos_n_sigma_pred"], 2 * run.error["pos_n"].std(axis=0, ddof=1), rtol=1e-12
    )


def test_ship_table(base):
    run_dir, _, result = base
    run = load_run(run_dir)
    ships = numeric(read_csv(result["ships_csv"]))
    np.testing.assert_array_equal(ships["ship"], np.arange(37))
    for ch, x in errors_with_horiz(run).items():
        np.testing.assert_allclose(ships[f"{ch}_final"], x[:, -1], rtol=1e-12, atol=0)
        np.testing.assert_allclose(ships[f"{ch}_maxabs"], np.abs(x).max(axis=1), rtol=1e-12, atol=0)
    np.testing.assert_allclose(
        ships["gyro_bias_y_deg_h"], run.sensors["gyro_bias"][:, 1] * 180 / np.pi * 3600, rtol=1e-12
    )
    np.testing.assert_allclose(
        ships["gyro_scale_z_ppm"], run.sensors["gyro_scale"][:, 2] * 1e6, rtol=1e-12
    )
    np.testing.assert_allclose(
        ships["accel_bias_x_ug"], run.sensors["accel_bias"][:, 0] / 9.80665 * 1e6, rtol=1e-12
    )
    np.testing.assert_allclose(
        ships["accel_scale_y_ppm"], run.sensors["accel_scale"][:, 1] * 1e6, rtol=1e-12
    )
    assert not ships["diverged"].any() and not ships["nonfinite"].any()


def test_cep_of_gaussian_fleet(tmp_path):
    sigma, ships = 50.0, 20_000
    t = np.array([0.0, 60.0, 120.0])
    rng = np.random.default_rng(5)
    errors = {ch: sigma * rng.standard_normal((ships, t.size)) for ch in ("pos_n", "pos_e")}
    result = generate_report(
        write_run(tmp_path / "run", t, errors, shard_ships=5000), log=lambda m: None
    )
    epochs = numeric(read_csv(result["epochs_csv"]))
    # sd of the sample median of a Rayleigh(sigma) over n ships: sqrt(0.25/n)/f(CEP) = 0.0060 sigma;
    # allow 4 sd
    np.testing.assert_allclose(epochs["horiz_p50"] / sigma, np.sqrt(2 * np.log(2)), atol=0.024)
    # R95 = sigma sqrt(-2 ln 0.05); its sampling sd is 0.0137 sigma
    np.testing.assert_allclose(epochs["horiz_p95"] / sigma, np.sqrt(-2 * np.log(0.05)), atol=0.055)
    assert result["summary"]["final_cep_m"] == epochs["horiz_p50"][-1]


# -- bounds ----------------------------------------------------------------------------------------
def test_bounds_cover_p95(base):
    _, _, result = base
    epochs = numeric(read_csv(result["epochs_csv"]))
    bounds = {row["channel"]: row for row in csv.DictReader(open(result["bounds_csv"]))}
    assert list(bounds) == list(CHANNELS)
    for ch in CHANNELS:
        row = bounds[ch]
        if ch in (
            "vel_d",
            "pos_d",
        ):  # zero in the synthetic fleet (no vertical channel in run.json)
            assert row["status"] == "identically zero" and row["fit"] == "identically zero"
            assert np.isnan(epochs[f"{ch}_bound"]).all()
            continue
        assert row["status"] == "optimal" and row["solver"] == "HIGHS", (ch, row["status"])
        assert (epochs[f"{ch}_bound"] >= epochs[f"{ch}_p95"]).all(), ch
        assert float(row["violation"]) <= 0.0
        assert (
            float(row["violation_solver"]) <= float(row["margin"]) == 1e-9 * float(row["max_p95"])
        )
        coefficients = [float(row[f"c_{n}"]) for n in BASIS_NAMES]
        assert min(coefficients) >= 0.0
        assert row["fit"].startswith("covers p95 at all 121 epochs; within ")
    # 60 min is shorter than one Schuler period (84.4 min): no position-error rate
    assert np.isnan(float(bounds["horiz"]["cep_rate_nmi_per_h"]))
    assert np.isnan(result["summary"]["cep_rate_nmi_per_h"])
    assert "shorter than one Schuler period" in result["summary"]["cep_rate_note"]
    assert np.isnan(float(bounds["pos_n"]["cep_rate_nmi_per_h"]))


def test_bound_tight_for_schuler_plus_linear(tmp_path):
    """p95 = (1 + 40 (1 - cos ws t) + 0.02 t) x p95(|s|) lies in the basis span: mean excess < 1e-6
    of max p95."""
    t = np.arange(241) * 30.0
    shape = 1.0 + 40.0 * (1.0 - np.cos(SCHULER_RATE * t)) + 0.02 * t
    s = np.random.default_rng(2).standard_normal((400, 1))
    result = generate_report(
        write_run(tmp_path / "run", t, {"pos_n": s * shape}, shard_ships=100), log=lambda m: None
    )
    row = next(r for r in csv.DictReader(open(result["bounds_csv"])) if r["channel"] == "pos_n")
    assert row["status"] == "optimal"
    assert 0.0 <= float(row["mean_excess_rel"]) < 1e-6
    epochs = numeric(read_csv(result["epochs_csv"]))
    assert (epochs["pos_n_bound"] >= epochs["pos_n_p95"]).all()


def test_bound_lift_is_exact_and_unfittable_cases():
    t = np.linspace(0.0, 7200.0, 500)
    p95 = np.abs(np.sin(SCHULER_RATE * t)) * 3.0 + 1e-3 * np.random.default_rng(1).random(t.size)
    bound = fit_bound(t, p95)
    assert bound.status == "optimal" and (bound.values >= p95).all() and bound.violation <= 0
    assert fit_bound(t[:2], p95[:2]).status.startswith("unfittable: 2 epochs")
    assert fit_bound(t, np.zeros_like(t)).status == "identically zero"
    assert fit_bound(t, np.full_like(t, np.nan)).status == "unfittable: non-finite p95"


# -- PDF -------------------------------------------------------------------------------------------
PAGE_TEXT = [
    [
        "fleetins accuracy report",
        "report-test",
        "This run: 37 ships, 3600 s (60.0 min)",
        "two-sample",
        "CEP (p50 of the radial position error)",
        "R95",
        "2DRMS",
        "heading error, p95",
        "Linear theory: not available (the run store holds no truth profile)",
        "not meaningful: the run (60.0 min) is shorter than one Schuler period",
        "needs >= 72 ships",
        "seed 11",
        "2026-12-14T12:00:00+00:00",
        "The scenario file's own description",
    ],
    [
        "Position error: fleet of 37 finite ships",
        "CEP (p50)",
        "2DRMS",
        "pos_n (m)",
        "identically zero",
    ],
    ["Velocity error (m/s)", "p50 95% CI"],
    ["Attitude error (arcsec)"],
    [
        "Final-epoch statistics",
        "ships ranked 13 and 25 of 37",
        "identically zero",
        "covers p95 at all 121 epochs",
    ],
    ["Final errors at t = 3600 s", "one mark per ship, n = 37"],
    ["Final horizontal position errors at t = 3600 s, north against east", "fleet R95 (p95)"],
    ["Worst ships", "gyro bias x"],
    ["Theory page hook"],
    ["Scenario listing (1/2)", 'name = "report-test"'],
    ["Scenario listing (2/2)", 'cost = "$5"'],
]


def flat(text: str) -> str:
    return " ".join(text.split())


def test_pdf_pages_fonts_and_reproducible_bytes(base):
    import pypdf

    run_dir, root, result = base
    reader = pypdf.PdfReader(result["pdf"])
    assert len(reader.pages) == len(PAGE_TEXT) == result["summary"]["pdf_pages"]
    for number, (page, expected) in enumerate(zip(reader.pages, PAGE_TEXT), start=1):
        text = flat(page.extract_text())
        for fragment in expected:
            assert fragment in text, (number, fragment)
    assert "1 ships" not in flat(reader.pages[0].extract_text())
    assert reader.metadata["/CreationDate"] == reader.metadata["/ModDate"] == "D:20261214120000Z"
    for page in reader.pages:
        for font in page["/Resources"]["/Font"].values():
            font = font.get_object()
            descendant = (
                font["/DescendantFonts"][0].get_object() if "/DescendantFonts" in font else font
            )
            assert "/FontFile2" in descendant["/FontDescriptor"], font["/BaseFont"]
    again = generate_report(
        run_dir,
        root / "again",
        extra_pages=(theory_page, skipped_page),
        extra_columns=sigma_columns,
        log=lambda m: None,
    )
    for key in ("pdf", "epochs_csv", "ships_csv", "bounds_csv"):
        assert digest(again[key]) == digest(result[key]), key


def digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


# -- damaged fleets and unfittable runs ------------------------------------------------------------
def test_diverged_and_nonfinite_ships_are_flagged(tmp_path):
    t = np.arange(61) * 60.0
    errors = schuler_fleet(30, t, seed=4)
    errors["pos_n"][3, 30:] = 1e9  # diverged: horiz > 1e7 m
    errors["att_d"][7] = 0.5  # diverged: attitude > 0.1 rad
    errors["vel_e"][5, 20] = np.nan  # non-finite in one channel only
    errors["heading"][9, -1] = np.inf
    notes = []
    result = generate_report(write_run(tmp_path / "run", t, errors), log=notes.append)
    ships = numeric(read_csv(result["ships_csv"]))
    assert len(ships["ship"]) == 30
    assert np.flatnonzero(ships["diverged"]).tolist() == [
        3,
        7,
        9,
    ]  # an inf is beyond every threshold
    assert np.flatnonzero(ships["nonfinite"]).tolist() == [5, 9]
    assert result["summary"]["nonfinite_ships"] == 2 and result["summary"]["diverged_ships"] == 3
    assert any("non-finite" in n for n in notes) and any("diverged" in n for n in notes)
    keep = np.setdiff1d(np.arange(30), [5, 9])
    epochs = numeric(read_csv(result["epochs_csv"]))
    run = load_run(tmp_path / "run")
    for ch, x in errors_with_horiz(run).items():
        for name, values in reference_statistics(x[keep]).items():
            np.testing.assert_allclose(
                epochs[f"{ch}_{name}"], values, rtol=1e-12, atol=0, err_msg=f"{ch}_{name}"
            )
    import pypdf

    page = result["summary"]["page_names"].index("worst_ships_page")
    worst = pypdf.PdfReader(result["pdf"]).pages[page].extract_text()
    assert "Worst ships" in worst and "Non-finite ships" in worst
    table = worst[worst.index("finite") :]
    first_column = [
        line.split()[0] for line in table.splitlines() if line.split() and line.split()[0].isdigit()
    ]
    assert first_column[:3] == ["5", "9", "3"]  # non-finite ships by id, then the diverged one


def test_unfittable_runs_still_report(tmp_path, capsys):
    t2 = np.array([0.0, 10.0])
    rng = np.random.default_rng(0)
    run_dir = write_run(
        tmp_path / "two", t2, {ch: rng.standard_normal((4, 2)) for ch in ERROR_CHANNELS}
    )
    assert main([str(run_dir), "--out", str(tmp_path / "two-report")]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert [p.rsplit("/", 1)[-1] for p in printed] == [
        "epochs.csv",
        "ships.csv",
        "bounds.csv",
        "report.pdf",
    ]
    statuses = {r["status"] for r in csv.DictReader(open(tmp_path / "two-report" / "bounds.csv"))}
    assert statuses == {"unfittable: 2 epochs (needs >= 3)"}

    t = np.arange(20) * 10.0
    result = generate_report(
        write_run(tmp_path / "zero", t, {"pos_n": np.zeros((4, 20))}), log=lambda m: None
    )
    assert set(result["summary"]["bound_status"].values()) == {"identically zero"}
    import pypdf

    page = result["summary"]["page_names"].index("summary_page")
    summary_text = pypdf.PdfReader(result["pdf"]).pages[page].extract_text()
    assert "No channel has a bound: identically zero" in summary_text


def test_main_reports_missing_or_incomplete_runs(tmp_path, capsys):
    assert main([str(tmp_path / "missing")]) == 2
    captured = capsys.readouterr()
    assert (
        captured.out == ""
        and len(captured.err.splitlines()) == 1
        and captured.err.startswith("error: ")
    )
    t = np.arange(5) * 10.0
    write_run(tmp_path / "partial", t, {"pos_n": np.ones((4, 5))}, finish=False)
    assert main([str(tmp_path / "partial")]) == 2
    captured = capsys.readouterr()
    assert len(captured.err.splitlines()) == 1 and "incomplete" in captured.err
