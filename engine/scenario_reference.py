"""The scenario reference (docs/SCENARIOS.md), generated from the key declarations of
engine/scenario/ (each table's keys, with kind, dimension, default, aliases, description and
example, declared once in the module of its section); the suite checks that the committed file
equals the generated one and lists exactly the declared keys.

    python -m fleetins.engine.scenario_reference > docs/SCENARIOS.md
"""

from __future__ import annotations

from . import units
from .scenario import ROOT, schema
from .scenario.keys import walk

# dotted key -> description, of every declared key and table
DESCRIPTIONS = {dotted: key.doc for dotted, key in walk(ROOT)}
EXAMPLES = {dotted: key.example for dotted, key in walk(ROOT) if key.example is not None}

_DIMENSION_NAMES = {
    "time": "time",
    "angle": "angle",
    "rate": "angular rate",
    "arw": "angle random walk",
    "rrw": "rate random walk",
    "length": "length",
    "speed": "speed",
    "velocity_increment": "velocity increment",
    "accel": "acceleration",
    "vrw": "velocity random walk",
    "accel_rw": "acceleration random walk",
    "ratio": "ratio",
    "small_angle": "small angle",
    "g_sensitivity": "rate per specific force",
    "length_rw": "position random walk",
    "frequency": "frequency",
}


def _default(entry: dict) -> str:
    if entry.get("required"):
        return "required"
    if entry.get("default_text"):
        return entry["default_text"]
    if entry["kind"] in ("triad", "matrix"):
        return "0"
    if entry["kind"] == "strings":
        return "`[]`"
    default = entry.get("default")
    return (
        "none"
        if default is None
        else f"`{default}`"
        if not isinstance(default, str) or default
        else '`""`'
    )


def _value(entry: dict) -> tuple[str, str]:
    """(dimension or type, example)"""
    kind, given = entry["kind"], EXAMPLES.get(entry["key"])
    if kind in ("quantity", "triad", "matrix"):
        dim = entry["dimension"]
        units_list = ", ".join(f"`{u}`" for u in units.accepted_units(dim))
        described = f"{_DIMENSION_NAMES[dim]} ({units_list})"
        if entry.get("per_second"):
            other = entry["per_second"]
            described += (
                f", or {_DIMENSION_NAMES[other]} per LSB "
                f"({', '.join(f'`{u}`' for u in units.accepted_units(other))}) times T/2"
            )
        q = f'"{given or units.example(dim)}"'
        zero = f'"0 {units.example(dim).split(" ", 1)[1]}"'
        if kind == "triad":
            example = f"{q}, or one per axis: [{q}, {q}, {q}]"
        elif entry.get("short") == "diagonal":
            example = (
                f"{q} (diagonal), or [[{q}, {zero}, {zero}], [{zero}, {q}, {zero}], "
                f"[{zero}, {zero}, {q}]]"
            )
        elif entry.get("short") == "off-diagonal":
            example = f"{q} (every off-diagonal entry), or a 3x3 array"
        elif kind == "matrix":
            example = f"[[{zero}, {q}, {zero}], [{zero}, {zero}, {zero}], [{zero}, {zero}, {zero}]]"
        else:
            example = q
        return described, example
    if kind == "pair":
        dim = entry["dimension"]
        units_list = ", ".join(f"`{u}`" for u in units.accepted_units(dim))
        q = f'"{units.example(dim)}"'
        return f"pair of {_DIMENSION_NAMES[dim]} ({units_list})", str(given or f"[{q}, {q}]")
    if kind == "strings":
        return "array of strings, each one of " + ", ".join(
            f'`"{c}"`' for c in entry["choices"]
        ), str(given)
    if kind == "string":
        choices = entry.get("choices")
        if choices:
            return "one of " + ", ".join(f'`"{c}"`' for c in choices), f'"{given or choices[-1]}"'
        return "string", f'"{given}"'
    return kind, str(given)


def reference_markdown() -> str:
    lines = [
        "# Scenario reference",
        "",
        "Generated from the scenario key declarations (`python -m "
        "fleetins.engine.scenario_reference`): every key the parser reads, with its dimension and "
        'accepted units, default and an example. Quantities are strings with a unit ("2 ms", '
        '"0.01 deg/h"; `pi` may appear in the number: "pi/7 rad"); a bare number is an error, and '
        "so is an unknown key. `[]` marks an array of tables (`[[motion.segment]]`, or `roll = [ "
        "{ ... } ]`).",
        "",
    ]
    for entry in schema():
        key, kind = entry["key"], entry["kind"]
        if kind in ("table", "array of tables"):
            header = (
                f"[[{key}]]"
                if kind == "array of tables" and "." in key and key.startswith("motion")
                else key
            )
            lines += [
                "",
                f"## `{header}`" if kind == "table" or key.startswith("motion") else f"### `{key}`",
                "",
                DESCRIPTIONS[key][0].upper() + DESCRIPTIONS[key][1:] + ".",
                "",
                "| key | dimension / type | default | example | meaning |",
                "| --- | --- | --- | --- | --- |",
            ]
            continue
        dim, example = _value(entry)
        name = f"`{key.rsplit('.', 1)[-1]}`"
        if entry.get("aliases"):
            name += " (alias " + ", ".join(f"`{a}`" for a in entry["aliases"]) + ")"
        text = DESCRIPTIONS[key].replace("|", "\\|")
        lines.append(f"| {name} | {dim} | {_default(entry)} | `{example}` | {text} |")
    return "\n".join(lines).replace("\n\n\n", "\n\n") + "\n"


if __name__ == "__main__":
    print(reference_markdown(), end="")
