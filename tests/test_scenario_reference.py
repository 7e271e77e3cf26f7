"""The scenario reference cannot drift from the parser: it is generated from the keys the parser
reads."""

import re
import tomllib
from pathlib import Path

import pytest

from fleetins.engine.scenario import ROOT, parse_scenario, schema
from fleetins.engine.scenario.keys import Invalid, Table, walk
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


# --- the reference against the declarations and the reader
# ---------------------------------------------------------------------------------------------


def _documented() -> set[str]:
    """Every key docs/SCENARIOS.md lists, dotted ([] for array items), aliases spelled out: read
    from its headings (## a table or [[array]], ### an array of tables) and table rows."""
    keys, table, array = set(), None, False
    for line in DOC.read_text().splitlines():
        heading = re.fullmatch(r"(#{2,3}) `(.+)`", line)
        if heading:
            name = heading.group(2)
            array = heading.group(1) == "###" or name.startswith("[[")
            table = name.strip("[]")
            keys.add(table)
            continue
        row = re.match(r"\| (`[^|]*) \|", line)
        if row and table is not None:
            prefix = table + ("[]." if array else ".")
            keys.update(prefix + name for name in re.findall(r"`([^`]+)`", row.group(1)))
    return keys


def _declared() -> set[str]:
    out = set()
    for dotted, key in walk(ROOT):
        out.add(dotted)
        parent = dotted.rsplit(".", 1)[0] + "." if "." in dotted else ""
        out.update(parent + alias for alias in key.aliases)
    return out


def test_reference_lists_exactly_the_declared_keys():
    documented, declared = _documented(), _declared()
    assert documented == declared, (
        sorted(documented - declared),
        sorted(declared - documented),
    )


def _place(dotted: str) -> tuple[dict, list[str]]:
    """A TOML document holding the dotted key (a string value), and the path to its table."""
    parts = re.findall(r"([^.\[\]]+)(\[\])?", dotted)
    data: dict = {}
    node = data
    for name, array in parts[:-1]:
        child: dict = {}
        node[name] = [child] if array else child
        node = child
    node[parts[-1][0]] = [{}] if parts[-1][1] else "x"
    return data, [(name, bool(array)) for name, array in parts[:-1]]


def test_every_documented_key_is_accepted_by_the_reader():
    """Each documented key, placed in its table, passes the reader's unknown-key check on the way
    down from the root; a misspelt neighbour in the same table is refused naming it."""
    for dotted in sorted(_documented()):
        data, path = _place(dotted)
        table = Table(data, "", ROOT)
        for name, array in path:
            table = table.tables(name)[0] if array else table.table(name)
        wrong = f"{dotted.rsplit('.', 1)[-1].removesuffix('[]')}_not_a_key"
        with pytest.raises(Invalid) as err:
            table.with_data({**table.data, wrong: "x"})
        assert err.value.key == table.child(wrong) and "unknown key" in err.value.message


def test_every_key_of_the_shipped_scenarios_is_documented():
    def keys(node, prefix=""):
        for name, value in node.items():
            dotted = prefix + name
            if isinstance(value, dict):
                yield dotted
                yield from keys(value, dotted + ".")
            elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
                yield dotted
                for item in value:
                    yield from keys(item, dotted + "[].")
            else:
                yield dotted

    documented = _documented()
    for path in sorted((DOC.parents[1] / "scenarios").glob("*.toml")):
        used = set(keys(tomllib.loads(path.read_text())))
        assert used <= documented, (path.name, sorted(used - documented))
