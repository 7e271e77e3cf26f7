"""The scenario reference cannot drift from the parser: it is generated from the keys the parser
reads."""

from pathlib import Path

from fleetins.engine.scenario import parse_scenario, schema
from fleetins.engine.scenario_reference import DESCRIPTIONS, reference_markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "SCENARIOS.md"


def test_every_key_the_parser_reads_is_described_and_nothing_else():
    keys = {e["key"] for e in schema()}
    assert keys == set(DESCRIPTIONS), (
        sorted(keys - set(DESCRIPTIONS)),
        sorted(set(DESCRIPTIONS) - keys),
    )


def test_committed_reference_is_the_generated_one():
    assert DOC.read_text() == reference_markdown(), (
        "regenerate: python -m fleetins.engine.scenario_reference"
    )


def test_schema_defaults_are_what_the_parser_applies():
    minimal = parse_scenario(
        '[run]\nduration = "2 s"\n[initial]\nlatitude = "10 deg"\nlongitude = "0 deg"\n', "x"
    )
    by_key = {e["key"]: e for e in schema()}
    assert by_key["run.dt"]["default"] == "2 ms" and minimal.dt == 0.002
    assert by_key["run.algorithm"]["default"] == minimal.algorithm
    assert by_key["run.vertical_channel"]["default"] == minimal.vertical_channel
    assert by_key["motion.velocity_model"]["default"] == minimal.velocity_model
    assert (
        by_key["fleet.ships"]["default"] == minimal.ships
        and by_key["fleet.seed"]["default"] == minimal.seed
    )
    assert by_key["run.duration"]["required"] and by_key["initial.latitude"]["required"]
