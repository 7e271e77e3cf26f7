"""Reading a scenario: a file or TOML text -> a validated ``Scenario`` (every problem one
``ScenarioError``), a ``[sweep]`` expanded into one validated scenario per value."""

from __future__ import annotations

import copy
import dataclasses
import tomllib

from . import sweep as sweeps
from .document import ROOT, Scenario, parse_fields
from .keys import Invalid, NotRegularFile, ScenarioError, Table, read_regular_file
from .overrides import Overrides

MAX_SCENARIO_BYTES = 1 << 20  # a scenario is a page of text; this refuses /dev/zero and the like


def load_scenario(path, *, ships=None, seed=None, duration=None) -> Scenario:
    """Read and validate a scenario file; any problem raises ScenarioError."""
    path = str(path)
    try:
        data = read_regular_file(path, MAX_SCENARIO_BYTES)
        if len(data) > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                path, "", f"larger than {MAX_SCENARIO_BYTES >> 20} MiB: not a scenario file"
            )
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            path, "", f"not UTF-8 text ({err.reason} at byte {err.start})"
        ) from None
    except NotRegularFile as err:
        raise ScenarioError(
            path,
            "",
            f"cannot read file: {err}: a scenario is a TOML text file of at most "
            f"{MAX_SCENARIO_BYTES >> 20} MiB",
        ) from None
    except OSError as err:
        raise ScenarioError(path, "", f"cannot read file: {err.strerror or err}") from None
    return parse_scenario(text, path, ships=ships, seed=seed, duration=duration)


def parse_scenario(
    text: str, path: str = "<string>", *, ships=None, seed=None, duration=None
) -> Scenario:
    """Validate scenario TOML source; ``path`` is used for the name default and in errors."""
    path = str(path)
    if len(text) > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            path, "", f"larger than {MAX_SCENARIO_BYTES >> 20} MiB: not a scenario file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(path, "", f"invalid TOML: {err}") from None
    except RecursionError:
        raise ScenarioError(path, "", "invalid TOML: arrays or tables nested too deeply") from None
    overrides = Overrides(ships, seed, duration)
    try:
        if "sweep" in data:
            return _sweep_scenario(data, path, text, overrides)
        fields = parse_fields(Table(data, "", ROOT), path, overrides)
    except Invalid as err:
        raise ScenarioError(path, err.key, err.message) from None
    return Scenario(path=path, text=text, **fields)


def _sweep_scenario(data: dict, path: str, text: str, overrides: Overrides) -> Scenario:
    """A scenario with a [sweep]: every value's block parsed as the file with that value written in
    (so each value is validated as the file's own would be); the result has the first block's fields
    and the Sweep."""
    root = Table(data, "", ROOT)
    sweep = root.table("sweep")
    if "transfer" in data:
        # the transfer pages and each slave's store layout are the fleet's whole: a sweep would
        # pool its values into one misalignment curve
        raise Invalid(
            "sweep",
            "a [sweep] with [transfer] is not supported yet: run one scenario file per value",
        )
    keys, listed = sweeps.read_keys(sweep, ROOT.allowed())
    values = sweeps.read_values(sweep, keys, listed)
    ships = sweeps.read_ships(sweep, root.table("fleet"), len(values), overrides.ships)
    base = {name: value for name, value in data.items() if name != "sweep"}
    blocks = []
    for i, value in enumerate(values):
        block = copy.deepcopy(base)
        for j, (key, v) in enumerate(zip(keys, value)):
            sweeps.set_key(block, key, v, sweeps.listed_key(sweep.child("key"), j, listed))
        try:
            fields = parse_fields(
                Table(block, "", ROOT), path, dataclasses.replace(overrides, ships=ships)
            )
        except Invalid as err:
            raise sweeps.block_error(err, sweep, keys, listed, value, i) from None
        blocks.append(Scenario(path=path, text=text, **fields))
    numeric, dimension = sweeps.numeric(keys, values)
    found = sweeps.Sweep(
        keys, values, sweeps.labels(values), numeric, dimension, ships // len(values), tuple(blocks)
    )
    return dataclasses.replace(blocks[0], sweep=found)
