"""[sweep]: a parameter swept across the fleet.

A ``[sweep]`` table (``key`` a dotted scenario key such as ``imu.gyro.bias_instability`` or
``oscillation.roll[0].amplitude``, or an array of keys swept together; ``values``; optional
``ships_per_value``) splits the fleet into contiguous ship blocks, one per value. Each block is the
file with that value written in at the key (in place of any other spelling of the same sensor term),
parsed and validated as the file itself is, so a bad value is reported as ``sweep.values[i]`` and a
key the parser does not know as ``sweep.key``. The ``Scenario`` then has the first value's fields
and ``sweep`` (a ``Sweep``) with every value's ``Scenario``; ``Scenario.for_ships`` gives the one a
range of ships runs. What all ships of a run share (``SWEEP_FIXED``: the timing, the fleet's size
and seed, the run's name) cannot be swept."""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from typing import Any

from .. import units
from ..units import UnitError
from . import keys as k
from .fleet import check_ships, override_ships, ships_per_value
from .imu import SENSOR_TERMS
from .keys import MISSING, Invalid, Table

MAX_SWEEP_VALUES = 1000
# what every ship of one run shares: the store's epochs (timing), the fleet's size and seed, the
# run's name
SWEEP_FIXED = (
    "run.dt",
    "run.duration",
    "run.output_interval",
    "run.name",
    "run.description",
    "fleet.ships",
    "fleet.seed",
)
_KEY_SYNTAX = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[\d+\])?)*")

SWEEP = k.table(
    "sweep",
    "a parameter swept across the fleet: the ships split into contiguous blocks, one per value "
    "(ships [i n, (i + 1) n) run values[i], n = ships_per_value), each block the scenario with the "
    "key(s) set to that value and validated as if written in the file; every ship keeps the "
    "randomness of its own ship id, so its results are those of a run of that value alone that "
    "holds the same ship id. The report adds a sweep page and sweep.csv (each value's final CEP, "
    "R95 and other headline errors, and its own linear theory)",
    [
        k.Key(
            "key",
            "string or array of strings",
            (
                "the dotted scenario key swept (`imu.gyro.bias_instability`, `imu.grade`, "
                "`initial.speed`, `oscillation.roll[0].amplitude`, any value key of the tables "
                "above, or a whole array of tables such as `motion.segment`: each value is then"
                " the array), or an array of keys swept together (zipped); not "
                + ", ".join(SWEEP_FIXED)
                + " (every ship of a run shares them)"
            ),
            required=True,
            example='"imu.gyro.bias_instability"',
        ),
        k.Key(
            "values",
            "array",
            (
                "the values, each written as the key itself takes it (a quantity string, a "
                "string choice, an array of three...); with an array of keys each value is an "
                "array of one value per key"
            ),
            required=True,
            example='["0.001 deg/h", "0.003 deg/h", "0.01 deg/h"]',
        ),
        k.integer(
            "ships_per_value",
            (
                "ships of each value's block; fleet.ships (or `--ships`, which replaces it) "
                "must then be this times the number of values, or is set to it where not "
                "written"
            ),
            default=None,
            default_text="fleet.ships / number of values",
            example=100,
        ),
    ],
)


@dataclass(frozen=True)
class Sweep:
    """A parameter swept across the fleet: value i is run by the contiguous ship block [i n, (i + 1)
    n) of n = ships_per_value ships, each block the scenario with ``keys`` set to ``values[i]``
    (parsed and validated like the file itself). Per-ship randomness stays keyed by the global ship
    id, so a ship's results are those of a run of its value alone that holds the same ship id."""

    keys: tuple[str, ...]
    """dotted scenario keys, zipped (one value of each per sweep value)"""
    values: tuple[tuple, ...]
    """per sweep value, the TOML value of each key as written"""
    labels: tuple[str, ...]
    """per sweep value, as the report shows it ("0.01 deg/h"; "a, b" for zipped keys)"""
    numeric: tuple[float, ...] | None
    """SI value per sweep value (one quantity key of one dimension), else None"""
    dimension: str | None
    """the dimension of `numeric`"""
    ships_per_value: int
    scenarios: tuple = dataclasses.field(repr=False, compare=False)
    """each value's Scenario"""

    def ranges(self) -> list[tuple[int, int]]:
        n = self.ships_per_value
        return [(i * n, (i + 1) * n) for i in range(len(self.labels))]

    def value_of(self, ship: int) -> int:
        return int(ship) // self.ships_per_value

    def pieces(self, ship0: int, ship1: int) -> list[tuple[int, int, Any]]:
        """[ship0, ship1) cut at the block boundaries: (first ship, end, that block's scenario)."""
        out, a = [], int(ship0)
        while a < ship1:
            i = self.value_of(a)
            b = min(int(ship1), (i + 1) * self.ships_per_value)
            out.append((a, b, self.scenarios[i]))
            a = b
        return out

    def summary(self) -> dict:
        """JSON-serialisable: keys, values (as written), labels, SI values, ships per value and ship
        ranges."""
        return {
            "keys": list(self.keys),
            "values": [list(v) for v in self.values],
            "labels": list(self.labels),
            "numeric": None if self.numeric is None else list(self.numeric),
            "dimension": self.dimension,
            "ships_per_value": self.ships_per_value,
            "ranges": [list(r) for r in self.ranges()],
        }


def labels(values: tuple[tuple, ...]) -> tuple[str, ...]:
    return tuple(", ".join(_label(v) for v in value) for value in values)


def listed_key(key: str, index: int, listed: bool) -> str:
    return f"{key}[{index}]" if listed else key


def read_keys(sweep: Table, tables: tuple[str, ...]) -> tuple[tuple[str, ...], bool]:
    """The swept keys (``tables``: the scenario's tables), and whether they were given as an
    array."""
    raw = sweep.raw("key", required=True)
    listed = isinstance(raw, list)
    names = raw if listed else [raw]
    if not names:
        raise Invalid(sweep.child("key"), "empty array: name at least one scenario key")
    keys: list[str] = []
    for j, name in enumerate(names):
        where = listed_key(sweep.child("key"), j, listed)
        if not isinstance(name, str):
            raise Invalid(
                where,
                'a dotted scenario key expected (e.g. "imu.gyro.bias_sigma"), got '
                f"{k.toml_type(name)}",
            )
        if not _KEY_SYNTAX.fullmatch(name):
            raise Invalid(
                where,
                f'{name!r} is not a dotted scenario key (e.g. "oscillation.roll[0].amplitude")',
            )
        table = name.split(".")[0].split("[")[0]
        if table not in tables or table == "sweep":
            raise Invalid(
                where,
                f"{name}: no table {table!r} to sweep; "
                + k.unknown_key_message(table, tuple(t for t in tables if t != "sweep")),
            )
        if re.sub(r"\[\d+\]", "", name) in SWEEP_FIXED:
            raise Invalid(
                where,
                f"{name} cannot be swept: the ships of one run share its timing (run.dt, "
                "run.duration, run.output_interval), the fleet's size and seed and the run's name; "
                "make separate runs",
            )
        if name in keys:
            raise Invalid(where, f"{name} is named twice")
        keys.append(name)
    return tuple(keys), listed


def read_values(sweep: Table, keys: tuple[str, ...], listed: bool) -> tuple[tuple, ...]:
    raw = sweep.raw("values", required=True)
    where = sweep.child("values")
    if not isinstance(raw, list):
        raise Invalid(
            where, f"array expected (one value per block of ships), got {k.toml_type(raw)}"
        )
    if not raw:
        raise Invalid(where, "empty array: give at least one value")
    if len(raw) > MAX_SWEEP_VALUES:
        raise Invalid(where, f"at most {MAX_SWEEP_VALUES} values, got {len(raw)}")
    out: list[tuple] = []
    for i, value in enumerate(raw):
        if listed:
            if not isinstance(value, list) or len(value) != len(keys):
                raise Invalid(
                    f"{where}[{i}]",
                    f"an array of {len(keys)} value(s) expected, one for each sweep.key "
                    f"({', '.join(keys)})",
                )
            entry = tuple(value)
        else:
            entry = (value,)
        if entry in out:
            raise Invalid(f"{where}[{i}]", f"repeats sweep.values[{out.index(entry)}]")
        out.append(entry)
    return tuple(out)


def read_ships(sweep: Table, fleet: Table, count: int, ships) -> int:
    """The fleet's ship count: --ships, else ships_per_value x values, else fleet.ships; a whole
    number per value."""
    given = sweep.raw("ships_per_value")
    key = sweep.child("ships_per_value")
    if ships is not None:
        ships = override_ships(ships)
        ships_per_value(ships, count, "--ships")
        return ships
    if given is MISSING:
        ships = check_ships(fleet.integer("ships"), fleet.child("ships"))
        ships_per_value(ships, count, fleet.child("ships"))
        return ships
    per_value = k.integer_value(given, key)
    if per_value < 1:
        raise Invalid(key, f"must be >= 1, got {per_value}")
    ships = check_ships(per_value * count, key)
    if fleet.has("ships") and fleet.integer("ships") != ships:
        raise Invalid(
            key,
            f"{per_value} ships x {count} value{'s' * (count > 1)} is {ships} ships, but "
            "fleet.ships = "
            f"{fleet.raw('ships')}: give one of the two, or make them agree",
        )
    return ships


def set_key(data: dict, key: str, value, where: str) -> None:
    """Write `value` at the dotted `key` (tables made where missing; an item of an array must exist)
    in place of the term under any of its spellings."""
    node: Any = data
    done = ""
    parts = key.split(".")
    for n, part in enumerate(parts):
        match = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        name, index = match.group(1), match.group(2)
        last = n == len(parts) - 1
        parent, done = done, f"{done}.{name}" if done else name
        if index is None:
            if last:
                if parent in ("imu.gyro", "imu.accel"):
                    for term, aliases in SENSOR_TERMS.items():
                        if name in (term, *aliases):
                            for spelling in (term, *aliases):
                                node.pop(spelling, None)
                node[name] = value
                return
            node = node.setdefault(name, {})
        else:
            items, i = node.get(name), int(index)
            if not isinstance(items, list) or i >= len(items):
                given = len(items) if isinstance(items, list) else 0
                raise Invalid(where, f"{key}: the scenario has no {done}[{i}] ({given} given)")
            done = f"{done}[{i}]"
            if last:
                items[i] = value
                return
            node = items[i]
        if not isinstance(node, dict):
            raise Invalid(where, f"{key}: {done} is not a table in the scenario")


def block_error(
    err: Invalid, sweep: Table, keys: tuple[str, ...], listed: bool, value: tuple, i: int
) -> Invalid:
    """A block's parse error as one line naming the sweep: sweep.key when the key itself is not a
    scenario value, else sweep.values[i] with the key and value."""
    for j, key in enumerate(keys):
        inside = key == err.key or key.startswith(err.key + ".") or key.startswith(err.key + "[")
        if inside and err.message.startswith("unknown key"):
            shown = key if key == err.key else f"{key}: {err.key}"
            return Invalid(listed_key(sweep.child("key"), j, listed), f"{shown}: {err.message}")
        if key == err.key and err.message.endswith("expected") and "table" in err.message:
            return Invalid(
                listed_key(sweep.child("key"), j, listed),
                f"{key} is a table, not a value: name one of its keys",
            )
    where = f"{sweep.child('values')}[{i}]"
    if err.key in keys:
        j = keys.index(err.key)
        return Invalid(
            listed_key(where, j, listed), f"{err.key} = {_shown(value[j])}: {err.message}"
        )
    written = ", ".join(f"{key} = {_shown(v)}" for key, v in zip(keys, value))
    return Invalid(where, f"with {written}: {err.key}: {err.message}")


def _shown(value) -> str:
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _label(value) -> str:
    return value if isinstance(value, str) else _shown(value)


def numeric(
    keys: tuple[str, ...], values: tuple[tuple, ...]
) -> tuple[tuple[float, ...] | None, str | None]:
    """The SI value of each sweep value where one key is swept with quantities of one dimension, or
    with plain numbers (an integer code such as a sea state: dimension "number"); the report plots
    against it. Else (None, None)."""
    if len(keys) != 1:
        return None, None
    if all(isinstance(v[0], (int, float)) and not isinstance(v[0], bool) for v in values):
        return tuple(float(v[0]) for v in values), "number"
    if not all(isinstance(v[0], str) for v in values):
        return None, None
    for dimension in units.DIMENSIONS:
        try:
            return tuple(units.parse_quantity(v[0], dimension) for v in values), dimension
        except UnitError:
            continue
    return None, None
