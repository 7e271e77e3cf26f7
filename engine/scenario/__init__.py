"""Scenario files: TOML -> validated, frozen dataclasses in SI units.

A scenario file has the tables ``[run]``, ``[fleet]``, ``[initial]``, ``[motion]`` (with
``[[motion.segment]]`` entries, or a track), ``[oscillation]`` and ``[imu]`` with ``[imu.gyro]`` /
``[imu.accel]``, and optionally ``[sea]``, the navigation tables (``[initial_error]``,
``[[aiding]]``, ``[filter]``, ``[alignment]``, ``[damping]``) and ``[sweep]``. Every physical value
is a quantity string with a unit ("2 ms", "0.01 deg/h", see ``engine/units.py``); a bare number is
an error. Unknown keys anywhere are errors. Only ``run.duration``, ``initial.latitude`` and
``initial.longitude`` are required.

Each table is declared once, key by key (``keys.Key``: kind, dimension, default, aliases,
description, example), in the module of its section: run, fleet (with initial), motion, track,
oscillation, sea, imu, aiding, estimator ([filter]), damping, navigation (initial_error, alignment
and how the navigation tables go together), sweep; ``document.ROOT`` is the whole file. The reader
(``keys.Table``) reads a table by its declaration and the reference (docs/SCENARIOS.md,
engine/scenario_reference.py) is generated from it.

Limits: a scenario file is at most ``MAX_SCENARIO_BYTES`` and a regular file; ``run.name`` (by
default the file's stem) names the run's directory, so it is one plain directory name; values that
no vessel reaches are refused (engine/scenario/limits.py: speeds, accelerations, angular rates,
lever arms, oscillations shorter than ``MIN_UPDATES_PER_PERIOD`` updates; sensor errors beyond
``SENSOR_LIMITS`` and ``MAX_RESOLUTION``), and so are dispersed starts that could reach past
``POLE_LIMIT_DEG`` (``DISPERSION_SIGMAS`` sigma).

Every problem raises ``ScenarioError(path, key, message)`` where ``key`` is the dotted name of the
offending key (``oscillation.roll[0].period``, ``imu.gyro.bias[2]``), or ``--ships`` / ``--seed`` /
``--duration`` for command-line overrides.
"""

from __future__ import annotations

from .aiding import AIDING_KINDS, BODY_VELOCITY_AXES, MAX_DRAWN_OUTAGES, Aiding, Outage
from .damping import DAMPING_ORDERS, MAX_DAMPING_STEP, DampingSpec
from .document import ROOT, Scenario
from .estimator import FILTER_STATES, SCALE_FACTOR_STATES, FilterSpec, InitialError
from .fleet import DISPERSION_SIGMAS, MAX_SHIPS, SEED_LIMIT, SWAY_PHASES
from .imu import BIAS_STARTS, MAX_MISALIGNMENT, MAX_RESOLUTION, SENSOR_LIMITS, SensorSpec
from .keys import MULTIPLE_RTOL, Key, ScenarioError, entry, walk
from .limits import (
    MAX_ACCELERATION,
    MAX_HEIGHT,
    MAX_LEVER_ARM,
    MAX_RATE,
    MAX_SPEED,
    MIN_UPDATES_PER_PERIOD,
    POLE_LIMIT_DEG,
)
from .load import MAX_SCENARIO_BYTES, load_scenario, parse_scenario
from .motion import MAX_PIECES, MAX_SEGMENTS, SEGMENT_KINDS, SIDES, TURN_DIRECTIONS, Segment
from .navigation import Alignment
from .oscillation import MAX_TERMS, Sinusoid
from .run import MAX_DT, MAX_NAME_LENGTH, STEP_LIMIT
from .sea import MAX_KNOT_INTERVAL, MAX_SEA_COMPONENTS, SEA_PHASES
from .sweep import MAX_SWEEP_VALUES, SWEEP_FIXED, Sweep
from .track import Track

__all__ = [
    "AIDING_KINDS",
    "BIAS_STARTS",
    "BODY_VELOCITY_AXES",
    "DAMPING_ORDERS",
    "DISPERSION_SIGMAS",
    "FILTER_STATES",
    "MAX_ACCELERATION",
    "MAX_DAMPING_STEP",
    "MAX_DRAWN_OUTAGES",
    "MAX_DT",
    "MAX_HEIGHT",
    "MAX_KNOT_INTERVAL",
    "MAX_LEVER_ARM",
    "MAX_MISALIGNMENT",
    "MAX_NAME_LENGTH",
    "MAX_PIECES",
    "MAX_RATE",
    "MAX_RESOLUTION",
    "MAX_SCENARIO_BYTES",
    "MAX_SEA_COMPONENTS",
    "MAX_SEGMENTS",
    "MAX_SHIPS",
    "MAX_SPEED",
    "MAX_SWEEP_VALUES",
    "MAX_TERMS",
    "MIN_UPDATES_PER_PERIOD",
    "MULTIPLE_RTOL",
    "POLE_LIMIT_DEG",
    "ROOT",
    "SCALE_FACTOR_STATES",
    "SEA_PHASES",
    "SEED_LIMIT",
    "SEGMENT_KINDS",
    "SENSOR_LIMITS",
    "SIDES",
    "STEP_LIMIT",
    "SWAY_PHASES",
    "SWEEP_FIXED",
    "TURN_DIRECTIONS",
    "Aiding",
    "Alignment",
    "DampingSpec",
    "FilterSpec",
    "InitialError",
    "Key",
    "Outage",
    "Scenario",
    "ScenarioError",
    "Segment",
    "SensorSpec",
    "Sinusoid",
    "Sweep",
    "Track",
    "load_scenario",
    "parse_scenario",
    "schema",
]


def schema() -> list[dict]:
    """Every declared key, as the reference lists them: dotted key ([] for array items), kind, and
    for values the dimension or choices, default and whether required."""
    return [entry(dotted, key) for dotted, key in walk(ROOT)]
