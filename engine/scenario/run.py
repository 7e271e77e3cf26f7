"""[run]: how the run is timed and integrated (name, duration, update interval, stored epochs,
strapdown algorithm, vertical channel)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..physics.choices import Algorithm, VerticalChannel
from . import keys as k
from .keys import Invalid, Table

MAX_DT = 0.1  # s
STEP_LIMIT = 2**32  # exclusive
MAX_NAME_LENGTH = 128  # run.name is a directory name

RUN = k.table(
    "run",
    "how the run is timed and integrated",
    [
        k.string(
            "name",
            (
                "name of the run (default: the file name without .toml); default run directory "
                "runs/<name>"
            ),
            default_text="file name",
            example="seed-paper",
        ),
        k.string(
            "description",
            "free text shown as the scenario's own description",
            default="",
            example="Moored in a light swell",
        ),
        k.quantity(
            "duration",
            "time",
            ("simulated time (a whole multiple of output_interval); `--duration` overrides it"),
            required=True,
            example="1450 s",
        ),
        k.quantity(
            "dt",
            "time",
            (
                "strapdown update interval T; the IMU delivers two sub-sample increments of T/2"
                " per update"
            ),
            default="2 ms",
        ),
        k.quantity(
            "output_interval",
            "time",
            "interval of the stored epochs (a whole multiple of dt)",
            default="1 s",
            example="1 s",
        ),
        k.string(
            "algorithm",
            (
                "strapdown algorithm: the seed's two-sample coning/sculling, or high-order "
                "(fourth order in the body and navigation-frame terms; `three-sample`, its "
                "former name, is accepted)"
            ),
            default=Algorithm.TWO_SAMPLE.label,
            choices=Algorithm.accepted(),
        ),
        k.string(
            "vertical_channel",
            (
                "height channel: replaced by the truth each update (an external height "
                "reference, marine practice), free (pure inertial, unstable) or held at the "
                "initial height"
            ),
            default=VerticalChannel.TRUTH.label,
            choices=VerticalChannel.labels(),
        ),
    ],
)


def read_run(run: Table, path: str, duration_override) -> dict[str, Any]:
    """The [run] fields; ``duration_override`` (`--duration`) replaces run.duration, which is then
    neither read nor required."""
    dt = run.quantity("dt")
    k.positive(dt, run.child("dt"))
    if dt > MAX_DT:
        raise Invalid(run.child("dt"), f"must be <= {MAX_DT:g} s")
    output_interval = k.positive(run.quantity("output_interval"), run.child("output_interval"))
    if duration_override is None:
        duration, duration_key = run.quantity("duration"), run.child("duration")
    else:
        duration, duration_key = override_duration(duration_override), "--duration"
    return {
        "name": _run_name(run, path),
        "description": run.string("description"),
        "dt": dt,
        "output_interval": output_interval,
        "duration": duration,
        **timing(dt, output_interval, duration, duration_key),
        "algorithm": Algorithm.from_label(run.string("algorithm")).label,
        "vertical_channel": run.string("vertical_channel"),
    }


def timing(dt: float, output_interval: float, duration: float, duration_key: str) -> dict:
    """Update and epoch counts: the duration a whole multiple of the output interval, itself one
    of dt."""
    output_every = k.multiple(output_interval, dt)
    if output_every is None:
        raise Invalid("run.output_interval", f"must be a whole multiple of run.dt ({dt:g} s)")
    k.positive(duration, duration_key)
    steps = k.multiple(duration, dt)
    if steps is None:
        raise Invalid(duration_key, f"must be a whole multiple of run.dt ({dt:g} s)")
    if steps >= STEP_LIMIT:
        raise Invalid(duration_key, f"{steps} steps of run.dt is too many (limit 2**32 - 1)")
    if steps % output_every:
        raise Invalid(
            duration_key, f"must be a whole multiple of run.output_interval ({output_interval:g} s)"
        )
    return {"steps": steps, "output_every": output_every, "epochs": steps // output_every + 1}


def override_duration(duration) -> float:
    """`--duration`: a quantity string ("600 s"), or a plain number already in seconds (Python
    callers)."""
    if isinstance(duration, (int, float)) and not isinstance(duration, bool):
        if not math.isfinite(duration):
            raise Invalid("--duration", "must be a finite number of seconds")
        return float(duration)
    return k.parse(duration, "--duration", "time")


def name_problem(name: str) -> str | None:
    """Why `name` cannot name a run directory, or None."""
    if name == "":
        return "empty"
    if name in (".", ".."):
        return f"{name!r} is not a name"
    if "/" in name or "\\" in name:
        return "contains a path separator (a run name is one directory name, not a path)"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "contains a control character"
    if name != name.strip():
        return "has leading or trailing whitespace"
    if name[0] in ".-":
        return f"starts with {name[0]!r}"
    if len(name) > MAX_NAME_LENGTH or len(name.encode("utf-8")) > 255:
        return f"longer than {MAX_NAME_LENGTH} characters"
    return None


def _run_name(run: Table, path: str) -> str:
    given = run.has("name")
    name = run.string("name", default=Path(path).stem)
    problem = name_problem(name)
    if problem:
        shown = name if len(name) <= 40 else name[:37] + "..."
        where = (
            ""
            if given
            else f" (the file name {Path(path).name!r} gives no usable run name: set run.name)"
        )
        raise Invalid(run.child("name"), f"{shown!r} {problem}{where}")
    return name
