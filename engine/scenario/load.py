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
    and the Sweep. With [transfer], every value keeps the first one's store layout
    (`_same_transfer_layout`)."""
    root = Table(data, "", ROOT)
    sweep = root.table("sweep")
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
    if blocks[0].transfer is not None:
        _same_transfer_layout(blocks, sweep, keys, values)
    numeric, dimension = sweeps.numeric(keys, values)
    found = sweeps.Sweep(
        keys, values, sweeps.labels(values), numeric, dimension, ships // len(values), tuple(blocks)
    )
    return dataclasses.replace(blocks[0], sweep=found)


def transfer_layout(sc: Scenario) -> tuple:
    """What a [transfer] scenario's store holds of its slaves, one run.json for every ship: per
    slave its name and flexure states, the master's velocity states, and the link interval in
    updates (the recorded link messages)."""
    t = sc.transfer
    return (
        tuple((s.name, s.flexure_states) for s in t.slaves),
        t.master_states,
        t.every,
    )


def _same_transfer_layout(blocks: list, sweep: Table, keys: tuple, values: tuple) -> None:
    """Every value's slaves as the first value's (engine/runner.py writes one run.json "transfer"
    for the fleet): else Invalid, one line naming the value and what differs, at sweep.key where
    one key is swept (that key changes the layout), else at sweep.values[i]."""
    names0, states0, every0 = transfer_layout(blocks[0])
    for i, block in enumerate(blocks[1:], start=1):
        names, states, every = transfer_layout(block)
        if [n for n, _ in names] != [n for n, _ in names0]:
            what = (
                f"slaves {', '.join(n for n, _ in names)} against "
                f"{', '.join(n for n, _ in names0)} in sweep.values[0]"
            )
        elif names != names0:
            j = next(j for j, (a, b) in enumerate(zip(names, names0)) if a != b)
            what = (
                f"transfer.slave[{j}] flexure states {'on' if names[j][1] else 'off'} against "
                f"{'on' if names0[j][1] else 'off'} in sweep.values[0]"
            )
        elif states != states0:
            what = (
                f"the master's velocity error states {'on' if states else 'off'} against "
                f"{'on' if states0 else 'off'} in sweep.values[0]"
            )
        elif every != every0:
            what = (
                f"a link interval of {block.transfer.interval:g} s against "
                f"{blocks[0].transfer.interval:g} s in sweep.values[0]"
            )
        else:
            continue
        written = ", ".join(f"{key} = {sweeps._shown(v)}" for key, v in zip(keys, values[i]))
        raise Invalid(
            sweep.child("key") if len(keys) == 1 else f"{sweep.child('values')}[{i}]",
            f"{written} gives {what}: every value of a sweep with [transfer] must keep the "
            "slaves' store layout (their names, flexure states, the master's states, link rate)",
        )
