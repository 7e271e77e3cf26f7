"""Every page of a representative set of reports (free, aided with an outage, sea, sweep, one ship
with its IMU recorded) is drawn and checked: no text artist beyond its figure, no two text
artists overlapping (matplotlib window extents, tests/layout.py). And what those pages say: the
cover's IMU table and [sea], initial errors, per-value sweep headline, the truth page's words on
per-ship phases, no bound on an aided run, no divergence flag and no Allan flag on correct runs."""

from __future__ import annotations

import csv
import functools
from pathlib import Path

import numpy as np
import pytest
from layout import faults
from test_aided import LINEAR_GAUSSIAN, cruise
from test_reports import schuler_fleet, write_run

import fleetins.reports.pdf as pdf_mod
from fleetins.engine import runner
from fleetins.engine.scenario import load_scenario, parse_scenario
from fleetins.reports.generate import generate_report

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def navigation_moored(ships: int, duration: str) -> str:
    text = (SCENARIOS / "moored.toml").read_text()
    text = text[: text.index("[imu.gyro]")] + '[imu]\ngrade = "navigation"\n'
    return text.replace('duration = "3600 s"', f'duration = "{duration}"').replace(
        "ships = 400", f"ships = {ships}"
    )


def make_run(kind: str, root: Path) -> Path:
    out = root / kind
    if kind == "free":
        t = np.arange(61) * 60.0
        return write_run(out, t, schuler_fleet(12, t))
    if kind == "aided":
        outage = 'outage = [ { start = "20 s", duration = "20 s" } ]'
        sc = cruise(LINEAR_GAUSSIAN.format(outage=outage), ships=5, duration="60 s", output="2 s")
        record = ()
    elif kind == "sea":
        sc = load_scenario(SCENARIOS / "cruise-sea-state-5.toml", ships=3, duration=30)
        record = ()
    elif kind == "sweep":
        sc = load_scenario(SCENARIOS / "sweep-gyro-grade.toml", ships=6, duration=20)
        record = ()
    else:  # one ship, navigation-grade preset, its IMU recorded: sensor and Allan pages
        sc = parse_scenario(navigation_moored(1, "200 s"), "moored-navigation.toml")
        record = (0,)
    runner.run_fleet(sc, out, device="cpu", progress=False, record_imu=record)
    return out


KINDS = ("free", "aided", "sea", "sweep", "one")


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """kind -> (generate_report result, {page name: [its texts]}, layout faults)."""
    root = tmp_path_factory.mktemp("layout")
    out = {}
    original = pdf_mod.write_pdf
    try:
        for kind in KINDS:
            texts, found = {}, []

            def inspect(name, fig, texts=texts, found=found):
                found.extend(faults(name, fig))
                texts[name] = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]

            pdf_mod.write_pdf = functools.partial(original, inspect=inspect)
            run = make_run(kind, root)
            result = generate_report(run, root / f"{kind}-report", progress=False, log=lambda m: 0)
            out[kind] = (result, texts, found)
    finally:
        pdf_mod.write_pdf = original
    return out


def page_text(texts: dict, name: str) -> str:
    return "\n".join(texts[name])


@pytest.mark.parametrize("kind", KINDS)
def test_no_text_beyond_its_page_or_over_another(reports, kind):
    result, texts, found = reports[kind]
    assert len(texts) >= 5, sorted(texts)
    assert not found, "\n".join(found)


def test_the_cover_lists_the_configured_terms_and_the_sea(reports):
    _, texts, _ = reports["sea"]
    cover = page_text(texts, "title_page")
    assert "grade preset (fills the terms not written)" in cover and "navigation" in cover
    assert "bias instability (Gauss-Markov sigma)" in cover
    assert "Sea ([sea]): jonswap spectrum" in cover and "Oscillation: none" not in cover
    truth = page_text(texts, "trajectory_page")
    assert "all follow this trajectory" not in truth and "wave phases drawn per ship" in truth
    assert "on bearing" in truth


def test_an_aided_run_has_no_bound_and_names_its_initial_errors(reports):
    result, texts, _ = reports["aided"]
    cover = page_text(texts, "title_page")
    assert "Initial navigation errors ([initial_error], 1 sigma per ship)" in cover
    assert "95% error-growth bounds: not fitted: the ships are aided" in cover
    with open(result["bounds_csv"]) as f:
        statuses = {row["channel"]: row["status"] for row in csv.DictReader(f)}
    assert all(s.startswith("not fitted") or s.startswith("held") for s in statuses.values())
    assert not any("fitted 95% bound" in page_text(texts, p) for p in texts)
    assert result["summary"]["diverged_ships"] == 0


def test_a_sweep_cover_gives_each_value_its_own_row(reports):
    result, texts, _ = reports["sweep"]
    cover = page_text(texts, "title_page")
    for label in ("strategic", "navigation", "tactical"):
        assert label in cover
    assert "imu.gyro.grade =" in cover and "one row per value" in cover


def test_a_correct_navigation_grade_run_raises_no_allan_flag(reports):
    _, texts, _ = reports["one"]
    allan = page_text(texts, "allan_page")
    assert "noise check: every axis within 3 sigma of what the configured model predicts" in allan
