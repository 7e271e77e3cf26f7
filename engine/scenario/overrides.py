"""Command-line overrides (`--ships`, `--seed`, `--duration`) of a parsed scenario, validated like
the file's values and reported under the option's name."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .aiding import check_window
from .damping import check_windows
from .fleet import override_seed, override_ships, ships_per_value
from .keys import Invalid, ScenarioError
from .run import override_duration, timing


@dataclass(frozen=True)
class Overrides:
    """Command-line values that replace the file's (which are then neither read nor required)."""

    ships: Any = None
    seed: Any = None
    duration: Any = None


def with_overrides(sc, *, ships=None, seed=None, duration=None):
    """A copy of Scenario ``sc`` with the overrides, each validated like the file's value."""
    changes: dict[str, Any] = {}
    try:
        if ships is not None:
            changes["ships"] = override_ships(ships)
        if seed is not None:
            changes["seed"] = override_seed(seed)
        if duration is not None:
            changes["duration"] = override_duration(duration)
            changes.update(timing(sc.dt, sc.output_interval, changes["duration"], "--duration"))
            for i, a in enumerate(sc.aiding):
                check_window(a, changes["duration"], f"aiding[{i}]", "--duration")
            if sc.damping is not None:
                check_windows(
                    sc.damping.off, changes["duration"], "damping.horizontal_off", "--duration"
                )
            if sc.track is not None and changes["duration"] > sc.track.t[-1] + 1e-9 * sc.dt:
                raise Invalid(
                    "--duration",
                    f"{changes['duration']:g} s is longer than the track ({sc.track.t[-1]:g} s)",
                )
        if sc.sweep is not None:
            per_value = (
                ships_per_value(changes["ships"], len(sc.sweep.labels), "--ships")
                if "ships" in changes
                else sc.sweep.ships_per_value
            )
            changes["sweep"] = dataclasses.replace(
                sc.sweep,
                ships_per_value=per_value,
                scenarios=tuple(
                    dataclasses.replace(block, **changes) for block in sc.sweep.scenarios
                ),
            )
    except Invalid as err:
        raise ScenarioError(sc.path, err.key, err.message) from None
    return dataclasses.replace(sc, **changes)
