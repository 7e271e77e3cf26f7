"""Scenario keys, declared once, and the typed reader that reads a TOML table by them.

A ``Key`` is everything the format says about one key: its name, what it holds (``kind``: a quantity
of a ``dimension``, a triad, a string choice, a table of further keys...), its default, whether it
is required, its aliases, its description and an example. The section modules (run, fleet, motion,
...) declare their tables as trees of keys; ``Table`` reads a TOML table by its declaration, so the
parser accepts exactly the declared names (an unknown key is refused with a did-you-mean) and takes
dimension, default and aliases from the declaration; docs/SCENARIOS.md is generated from the same
tree (engine/scenario_reference.py).

A reader call may narrow a declared ``default`` or ``required`` where it depends on another key (a
segment's acceleration is required for kind "accelerate" only); the declaration states the general
rule and its ``doc`` the dependence.

Every problem is raised as ``Invalid(key, message)`` with the dotted key (``aiding[0].rate``) and
turned into ``ScenarioError(path, key, message)`` at the API boundary.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import stat
from dataclasses import dataclass
from typing import Any

from .. import units
from ..units import UnitError

MULTIPLE_RTOL = 1e-9  # a time "is" a whole multiple of dt within this relative tolerance
ZERO3 = (0.0, 0.0, 0.0)
ZERO33 = (ZERO3, ZERO3, ZERO3)
MISSING = object()
_DECLARED = object()  # a reader argument left to the declaration


class ScenarioError(Exception):
    """An unreadable or invalid scenario; ``key`` is "" for file-level problems."""

    def __init__(self, path: str, key: str, message: str):
        # args carry the parts so the exception pickles (e.g. across dask workers).
        super().__init__(str(path), key, message)
        self.path = str(path)
        self.key = key
        self.message = message

    def __str__(self) -> str:
        return (
            f"{self.path}: {self.key}: {self.message}"
            if self.key
            else f"{self.path}: {self.message}"
        )


class Invalid(Exception):
    """Raised while parsing; turned into ScenarioError (which also knows the path) at the API
    boundary."""

    def __init__(self, key: str, message: str):
        super().__init__(key, message)
        self.key = key
        self.message = message


@dataclass(frozen=True)
class Key:
    """One scenario key (or table of keys) as the format defines it.

    ``kind`` is the reader that takes it: "quantity" (a quantity string of ``dimension``), "triad"
    (one quantity or three), "matrix" (3x3, or the ``short`` form), "pair" ([lo, hi]), "string"
    (one of ``choices`` when given), "strings" (distinct choices), "number" (plain float),
    "integer", "table" or "array of tables" (with ``keys``), or a kind read by hand (the sweep's
    "string or array of strings", "array")."""

    name: str  # the key in its table (no dots)
    kind: str
    doc: str  # the reference's description, lower case, no final full stop
    dimension: str | None = None  # units.DIMENSIONS
    default: Any = None  # as written in TOML ("2 ms"); None: none
    required: bool = False
    choices: tuple | None = None
    aliases: tuple[str, ...] = ()  # other spellings of the same key
    example: Any = None  # the reference's example value (default: one of the dimension's)
    minimum: float | None = None  # triad and matrix entries: refused below it
    per_second: str | None = None  # triad: also given per LSB in this dimension (times T/2)
    short: str | None = None  # matrix: "diagonal", "off-diagonal" or "none"
    default_text: str | None = None  # the reference's default where it is not a value
    keys: tuple[Key, ...] = ()  # a table's keys, in the order of the format

    def allowed(self) -> tuple[str, ...]:
        """Every spelling the table takes, in declaration order."""
        return tuple(n for k in self.keys for n in (k.name, *k.aliases))

    def key(self, name: str) -> Key:
        for k in self.keys:
            if k.name == name:
                return k
        raise KeyError(f"{self.name}: {name} is not declared")


def quantity(name, dimension, doc, *, default=None, required=False, example=None, **extra) -> Key:
    return Key(name, "quantity", doc, dimension, default, required, example=example, **extra)


def triad(name, dimension, doc, *, minimum=None, aliases=(), per_second=None, example=None) -> Key:
    return Key(
        name,
        "triad",
        doc,
        dimension,
        aliases=tuple(aliases),
        minimum=minimum,
        per_second=per_second,
        example=example,
    )


def matrix(name, dimension, doc, *, minimum=None, aliases=(), short="diagonal", example=None):
    return Key(
        name,
        "matrix",
        doc,
        dimension,
        aliases=tuple(aliases),
        minimum=minimum,
        short=short,
        example=example,
    )


def pair(name, dimension, doc, *, example=None) -> Key:
    return Key(name, "pair", doc, dimension, example=example)


def string(name, doc, *, default=None, choices=None, required=False, example=None, **extra):
    choices = tuple(choices) if choices else None
    return Key(name, "string", doc, None, default, required, choices, example=example, **extra)


def strings(name, choices, doc, *, example=None) -> Key:
    return Key(name, "strings", doc, choices=tuple(choices), example=example)


def number(name, doc, *, default, example=None) -> Key:
    return Key(name, "number", doc, default=default, example=example)


def integer(name, doc, *, default, example=None, **extra) -> Key:
    return Key(name, "integer", doc, default=default, example=example, **extra)


def table(name, doc, keys) -> Key:
    return Key(name, "table", doc, keys=tuple(keys))


def tables(name, doc, keys) -> Key:
    return Key(name, "array of tables", doc, keys=tuple(keys))


TABLE_KINDS = ("table", "array of tables")


def walk(decl: Key, prefix: str = ""):
    """(dotted key, Key) of every key under ``decl``, array items as ``[]``: the table's values
    first, then its tables (each followed by its own keys), as the reference lists them."""
    values = [k for k in decl.keys if k.kind not in TABLE_KINDS]
    subtables = [k for k in decl.keys if k.kind in TABLE_KINDS]
    for k in values:
        yield f"{prefix}{k.name}", k
    for k in subtables:
        dotted = f"{prefix}{k.name}"
        yield dotted, k
        yield from walk(k, dotted + ("[]." if k.kind == "array of tables" else "."))


def entry(dotted: str, k: Key) -> dict:
    """The schema entry of one key: its dotted name, kind and what its kind declares."""
    out = {"key": dotted, "kind": k.kind}
    if k.kind in TABLE_KINDS:
        return out
    fields = {
        "quantity": ("dimension", "default", "required", "default_text"),
        "triad": ("dimension", "minimum", "aliases", "per_second"),
        "matrix": ("dimension", "minimum", "aliases", "short"),
        "pair": ("dimension",),
        "string": ("default", "choices", "required", "default_text"),
        "strings": ("choices",),
        "number": ("default",),
        "integer": ("default", "default_text"),
    }.get(k.kind, ("required", "default_text"))
    for name in fields:
        value = getattr(k, name)
        out[name] = list(value) if isinstance(value, tuple) else value
    return out


# --- the reader
# -------------------------------------------------------------------------------------------


class Table:
    """A TOML table with its dotted key, read by its declaration; unknown keys are refused up
    front."""

    def __init__(self, data: dict, key: str, decl: Key):
        self.data = data
        self.key = key
        self.decl = decl
        allowed = decl.allowed()
        for name in data:
            if name not in allowed:
                raise Invalid(self.child(name), unknown_key_message(name, allowed))

    def child(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, required: bool = False):
        if required and name not in self.data:
            raise Invalid(self.child(name), "missing required key")
        return self.data.get(name, MISSING)

    def with_data(self, data: dict) -> Table:
        """The same table (key and declaration) holding other values."""
        return Table(data, self.key, self.decl)

    def table(self, name: str) -> Table:
        decl = self.decl.key(name)
        value = self.data.get(name, {})
        if not isinstance(value, dict):
            raise Invalid(self.child(name), "table expected")
        return Table(value, self.child(name), decl)

    def tables(self, name: str) -> list[Table]:
        decl = self.decl.key(name)
        value = self.data.get(name, [])
        if not isinstance(value, list):
            raise Invalid(self.child(name), "array of tables expected, e.g. [ { ... } ]")
        key = self.child(name)
        items = []
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise Invalid(f"{key}[{i}]", "table expected")
            items.append(Table(item, f"{key}[{i}]", decl))
        return items

    def resolve(self, name: str) -> str:
        """The one spelling of a key present in the table (the declared name when none is)."""
        present = [n for n in (name, *self.decl.key(name).aliases) if n in self.data]
        if len(present) > 1:
            raise Invalid(
                self.child(present[1]),
                f"give {present[0]} or {present[1]} (the same term), not both",
            )
        return present[0] if present else name

    def _declared(self, name: str, default, required) -> tuple[Key, Any, bool]:
        k = self.decl.key(name)
        return (
            k,
            k.default if default is _DECLARED else default,
            k.required if required is None else required,
        )

    def quantity(self, name: str, *, default=_DECLARED, required=None) -> float | None:
        """The quantity in SI, its default where absent; None for an optional key without a default
        (the caller decides)."""
        k, default, required = self._declared(name, default, required)
        value = self.raw(name, required)
        if value is MISSING and default is None:
            return None
        return parse(default if value is MISSING else value, self.child(name), k.dimension)

    def time_or_infinite(self, name: str) -> float:
        """A time, or the string "inf" (math.inf)."""
        k = self.decl.key(name)
        value = self.raw(name)
        value = k.default if value is MISSING else value
        if value == "inf":
            return math.inf
        return parse(value, self.child(name), k.dimension)

    def string(self, name: str, *, default=_DECLARED, required=None) -> str | None:
        k, default, required = self._declared(name, default, required)
        value = self.raw(name, required)
        if value is MISSING:
            return default
        if not isinstance(value, str):
            raise Invalid(self.child(name), "string expected")
        if k.choices is not None and value not in k.choices:
            raise Invalid(
                self.child(name), f"{value!r} is not one of {', '.join(map(repr, k.choices))}"
            )
        return value

    def strings(self, name: str) -> tuple[str, ...]:
        """An array of distinct strings, each one of the choices (absent: empty), returned in the
        order of the choices."""
        choices = self.decl.key(name).choices
        value = self.raw(name)
        if value is MISSING:
            return ()
        key = self.child(name)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise Invalid(key, f"array of strings expected, e.g. [{', '.join(map(repr, choices))}]")
        for i, v in enumerate(value):
            if v not in choices:
                raise Invalid(f"{key}[{i}]", f"{v!r} is not one of {', '.join(map(repr, choices))}")
            if value.index(v) != i:
                raise Invalid(f"{key}[{i}]", f"{v!r} is given twice")
        return tuple(c for c in choices if c in value)

    def number(self, name: str) -> float | None:
        """A plain dimensionless TOML number (integer or float)."""
        default = self.decl.key(name).default
        value = self.raw(name)
        if value is MISSING:
            return default
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise Invalid(self.child(name), f"finite number expected, got {toml_type(value)}")
        return float(value)

    def integer(self, name: str) -> int | None:
        default = self.decl.key(name).default
        value = self.raw(name)
        return default if value is MISSING else integer_value(value, self.child(name))

    def pair(self, name: str) -> tuple[float, float] | None:
        """An array of two quantities [lo, hi] with lo <= hi, or None when absent."""
        dimension = self.decl.key(name).dimension
        value = self.raw(name)
        if value is MISSING:
            return None
        key = self.child(name)
        if not isinstance(value, list) or len(value) != 2:
            raise Invalid(
                key,
                f'array of 2 expected [lo, hi], e.g. ["{units.example(dimension)}", '
                f'"{units.example(dimension)}"]',
            )
        lo, hi = (parse(v, f"{key}[{i}]", dimension) for i, v in enumerate(value))
        if hi < lo:
            raise Invalid(key, f"reversed: {lo:g} to {hi:g} (give [lo, hi] with lo <= hi)")
        return lo, hi

    def triad(self, name: str, h: float | None = None) -> tuple[float, float, float]:
        """One quantity for all three axes, or an array of three (absent: zeros). A key declared
        ``per_second`` also takes values in that dimension, multiplied by ``h`` (a rate LSB to the
        LSB of an increment over h)."""
        k = self.decl.key(name)
        per_second = (k.per_second, h) if k.per_second else None
        name = self.resolve(name)
        value = self.raw(name)
        key = self.child(name)
        if value is MISSING:
            return ZERO3
        if not isinstance(value, list):
            return (bounded(value, key, k.dimension, k.minimum, per_second),) * 3
        if len(value) != 3:
            raise Invalid(key, f"array of 3 expected (x, y, z), got {len(value)} values")
        return tuple(
            bounded(v, f"{key}[{i}]", k.dimension, k.minimum, per_second)
            for i, v in enumerate(value)
        )

    def matrix(self, name: str) -> tuple[str, tuple]:
        """A 3x3 array of quantities (row: sensor axis, column: body axis), or the declared short
        form: one quantity (or, for "diagonal", an array of three) meaning the diagonal, or for
        "off-diagonal" every off-diagonal entry. Returns (the spelling used, the matrix)."""
        k = self.decl.key(name)
        dimension, minimum = k.dimension, k.minimum
        name = self.resolve(name)
        value = self.raw(name)
        key = self.child(name)
        if value is MISSING:
            return name, ZERO33
        shape_hint = "a 3x3 array of quantities [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]]"
        if not isinstance(value, list):
            if k.short == "none":
                raise Invalid(key, f"{shape_hint} expected")
            q = bounded(value, key, dimension, minimum)
            if k.short == "diagonal":
                return name, tuple(tuple(q if i == j else 0.0 for j in range(3)) for i in range(3))
            return name, tuple(tuple(0.0 if i == j else q for j in range(3)) for i in range(3))
        if (
            k.short == "diagonal"
            and len(value) == 3
            and not any(isinstance(v, list) for v in value)
        ):
            d = [bounded(v, f"{key}[{i}]", dimension, minimum) for i, v in enumerate(value)]
            return name, tuple(tuple(d[i] if i == j else 0.0 for j in range(3)) for i in range(3))
        if len(value) != 3 or not all(isinstance(row, list) and len(row) == 3 for row in value):
            raise Invalid(key, f"{shape_hint} expected")
        return name, tuple(
            tuple(bounded(v, f"{key}[{i}][{j}]", dimension, minimum) for j, v in enumerate(row))
            for i, row in enumerate(value)
        )


# --- values
# ----------------------------------------------------------------------------------------------


def parse(value, key: str, dimension: str) -> float:
    try:
        return units.parse_quantity(value, dimension)
    except UnitError as err:
        raise Invalid(key, str(err)) from None


def bounded(
    value,
    key: str,
    dimension: str,
    minimum: float | None,
    per_second: tuple[str, float] | None = None,
) -> float:
    try:
        quantity = units.parse_quantity(value, dimension)
    except UnitError as err:
        if per_second is None:
            raise Invalid(key, str(err)) from None
        try:
            quantity = units.parse_quantity(value, per_second[0]) * per_second[1]
        except UnitError:
            raise Invalid(
                key,
                f"{err}; or a {per_second[0]} per LSB (accepted: "
                f"{', '.join(units.accepted_units(per_second[0]))})",
            ) from None
    return quantity if minimum is None else at_least(quantity, minimum, key)


def integer_value(value, key: str) -> int:
    # bool is an int subclass in Python; TOML true/false is not an integer.
    if isinstance(value, bool) or not isinstance(value, int):
        raise Invalid(key, f"integer expected, got {toml_type(value)}")
    return value


def toml_type(value) -> str:
    names = {
        bool: "boolean",
        str: "string",
        float: "float",
        int: "integer",
        list: "array",
        dict: "table",
    }
    return next((n for t, n in names.items() if isinstance(value, t)), type(value).__name__)


def unknown_key_message(name: str, allowed) -> str:
    close = difflib.get_close_matches(name, allowed, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"unknown key; {hint}allowed: {', '.join(allowed)}"


def at_least(value: float, minimum: float, key: str) -> float:
    if value < minimum:
        raise Invalid(key, f"must be >= {minimum:g}")
    return value


def at_most(value: float, limit: float, key: str, unit: str, why: str) -> float:
    if not abs(value) <= limit:
        raise Invalid(key, f"{value:.6g} {unit} is {why} (|value| <= {limit:g} {unit})")
    return value


def positive(value: float, key: str) -> float:
    if not value > 0.0:
        raise Invalid(key, "must be > 0")
    return value


def multiple(value: float, step: float) -> int | None:
    """``value / step`` if it is a whole number >= 1 (within MULTIPLE_RTOL), else None."""
    ratio = value / step
    count = round(ratio)
    return count if count >= 1 and abs(ratio - count) <= MULTIPLE_RTOL * count else None


def plain(value):
    """A dataclass tree as JSON-serialisable dicts and lists."""
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    return value


_FILE_TYPES = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


class NotRegularFile(OSError):
    """A path that is not a regular file (a FIFO, a device, a directory): nothing to read."""


def read_regular_file(path, limit: int) -> bytes:
    """At most ``limit + 1`` bytes of a regular file; anything else (a FIFO, a device, a directory)
    raises NotRegularFile naming what it is. Opened without blocking (a FIFO with no writer would
    otherwise wait forever in open) and checked on the open descriptor, so the file cannot be
    swapped between the check and the read."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            what = next((name for test, name in _FILE_TYPES if test(mode)), "not a plain file")
            raise NotRegularFile(f"not a regular file ({what})")
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read(limit + 1)
    finally:
        os.close(fd)
