"""Every per-ship draw of a run, on the host (numpy, no Warp): the sensors' random constants, the
fleet's dispersion and oscillation phases, the INS initialisation errors and the drawn outage
windows. Each is keyed by (seed, global ship id, stream) from the table of
engine/physics/streams.py, so a ship's numbers do not depend on the shard, thread, worker or launch
that computes it; the kernels draw the rest (noise, the aiding sources' per-ship errors) from the
same table."""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING

import numpy as np

from . import philox, streams
from . import sea as sea_physics
from .earth import earth_model
from .sensor_model import active_terms

if TYPE_CHECKING:
    from ..scenario import Scenario

# Per-ship constants of the full sensor model: name -> (first normal of the "sensor_terms"
# stream, shape, spec term, units). A fixed layout: whether a term is on never changes the
# numbers of another.
SENSOR_TERM_DRAWS = {
    "gyro_asymmetry": (0, (3,), "asymmetry", "1"),
    "accel_asymmetry": (3, (3,), "asymmetry", "1"),
    "gyro_misalignment": (6, (3, 3), "misalignment", "rad"),
    "accel_misalignment": (15, (3, 3), "misalignment", "rad"),
    "gyro_g_sensitivity": (24, (3, 3), "g_sensitivity", "rad/s/(m/s^2)"),
    "gyro_gm_start": (33, (3,), "gauss_markov", "rad/s"),
    "accel_gm_start": (36, (3,), "gauss_markov", "m/s^2"),
}
N_SENSOR_TERM_DRAWS = 39
assert streams.stream("sensor_terms").count == (N_SENSOR_TERM_DRAWS + 1) // 2
_TERM_FIELDS = {
    "asymmetry": "scale_factor_asymmetry",
    "misalignment": "misalignment",
    "g_sensitivity": "g_sensitivity",
}


def ship_ids(ship0: int, ship1: int) -> np.ndarray:
    return np.arange(ship0, ship1, dtype=np.int64)


DRAW_BLOCK = 16384  # ships per task when a large fleet's per-ship draws are spread over threads


def drawn_in_blocks(draw, sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """draw(sc, ships) computed over blocks of ships on a thread pool (numpy releases the GIL in the
    Philox rounds) and joined: the same values, since every draw is keyed by its ship alone."""
    if len(ships) <= DRAW_BLOCK:
        return draw(sc, ships)
    from concurrent.futures import ThreadPoolExecutor

    blocks = [ships[k : k + DRAW_BLOCK] for k in range(0, len(ships), DRAW_BLOCK)]
    with ThreadPoolExecutor(max_workers=min(len(blocks), os.cpu_count() or 1)) as pool:
        parts = list(pool.map(lambda b: draw(sc, b), blocks))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def draw_sensors(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Each ship's bias and scale-factor constants: fixed part + sigma N(0, 1), keyed by global ship
    id; and the constants of the full-model terms the scenario uses (`sensor_term_fields`)."""
    z = philox.standard_normals(sc.seed, ships, streams.domain("ship_constants"), 12)
    out = {}
    for j, (name, spec, field_) in enumerate(
        (
            ("gyro_bias", sc.gyro, "bias"),
            ("gyro_scale", sc.gyro, "scale_factor"),
            ("accel_bias", sc.accel, "bias"),
            ("accel_scale", sc.accel, "scale_factor"),
        )
    ):
        fixed = np.asarray(getattr(spec, field_), dtype=np.float64)
        sigma = np.asarray(getattr(spec, field_ + "_sigma"), dtype=np.float64)
        out[name] = fixed[None, :] + sigma[None, :] * z[:, 3 * j : 3 * j + 3]
    fields = sensor_term_fields(sc)
    if fields:
        zt = philox.standard_normals(
            sc.seed, ships, streams.domain("sensor_terms"), N_SENSOR_TERM_DRAWS
        )
        for name in fields:
            first, shape, term, _ = SENSOR_TERM_DRAWS[name]
            spec = sc.gyro if name.startswith("gyro") else sc.accel
            zn = zt[:, first : first + int(np.prod(shape))].reshape((len(ships),) + shape)
            if term == "gauss_markov":
                sigma = np.asarray(spec.bias_instability, dtype=np.float64)
                stationary = spec.bias_instability_start == "stationary"
                out[name] = sigma[None, :] * zn if stationary else np.zeros_like(zn)
            else:
                fixed = np.asarray(getattr(spec, _TERM_FIELDS[term]), dtype=np.float64)
                sigma = np.asarray(getattr(spec, _TERM_FIELDS[term] + "_sigma"), dtype=np.float64)
                out[name] = fixed[None] + sigma[None] * zn
    return out


def sensor_term_fields(sc: Scenario) -> dict[str, tuple[tuple[int, ...], str]]:
    """The full-model per-ship constants a scenario draws (and stores): name -> (shape per ship,
    units); for a sweep those of any value (a block whose model leaves a term off stores its
    constant, 0)."""
    if sc.sweep is not None:
        union = {}
        for block in sc.sweep.scenarios:
            union.update(sensor_term_fields(block))
        return {name: union[name] for name in SENSOR_TERM_DRAWS if name in union}
    active = {"gyro": active_terms(sc.gyro), "accel": active_terms(sc.accel)}
    return {
        name: (shape, units)
        for name, (_, shape, term, units) in SENSOR_TERM_DRAWS.items()
        if active[name.split("_", 1)[0]][term]
    }


def draw_dispersion(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Initial position/course of each ship, and its oscillation phase offsets."""
    n = len(ships)
    z = philox.standard_normals(sc.seed, ships, streams.domain("dispersion"), 4)
    earth = earth_model(sc.latitude, sc.height)
    lat0 = sc.latitude + sc.position_sigma * z[:, 0] / (earth["R_M"] + sc.height)
    lon0 = sc.longitude + sc.position_sigma * z[:, 1] / (
        (earth["R_N"] + sc.height) * math.cos(sc.latitude)
    )
    course0 = sc.course + sc.course_sigma * z[:, 2]
    terms = oscillation_terms(sc)
    phase = np.zeros((n, max(1, len(terms))))
    if sc.sway_phase == "random" and terms:
        draw = np.arange(len(terms), dtype=np.uint32)
        ctr = philox.draw_counter(
            ships[:, None],
            np.zeros((1, 1), dtype=np.int64),
            philox.stream_id(streams.domain("oscillation_phase"), draw)[None, :],
        )
        w = philox.philox4x32_10(ctr, philox.seed_key(sc.seed))
        phase[:, : len(terms)] = 2.0 * math.pi * philox.uniform_open01(w[..., 0], w[..., 1])
    out = {
        "lat0": lat0,
        "lon0": lon0,
        "h0": np.full(n, sc.height),
        "course0": course0,
        "phase": phase,
    }
    if sc.sea is not None:
        # "fleet": every ship the sea of ship 0 (one trajectory, so the truth can be shared)
        keyed = ships if sc.sea.phases == "per-ship" else np.zeros_like(ships)
        out.update(sea_physics.ship_draws(sc.sea, sc.seed, keyed))
    return out


# The oscillation channels in the kernels' order (kernels/trajectory.py CHANNEL_INDEX, asserted
# equal in engine/build/motion.py): the angles first, then the displacements.
OSCILLATION_CHANNELS = ("roll", "pitch", "yaw", "surge", "sway", "heave")


def oscillation_terms(sc: Scenario) -> list[tuple[int, float, float, float]]:
    """(channel index, amplitude, angular frequency, phase) of every sinusoid of the scenario."""
    terms = []
    for index, name in enumerate(OSCILLATION_CHANNELS):
        for s in getattr(sc, name):
            terms.append((index, s.amplitude, s.omega, s.phase))
    return terms


def draw_initial_errors(sc: Scenario, ships: np.ndarray) -> np.ndarray:
    """Each ship's INS initialisation error (ships, 9): phi N, E, D (rad), velocity N, E, D (m/s),
    position N, E, D (m), sigma N(0, 1) per axis from the "initial_error" stream (zeros without
    [initial_error])."""
    if sc.initial_error is None:
        return np.zeros((len(ships), 9))
    z = philox.standard_normals(sc.seed, ships, streams.domain("initial_error"), 9)
    e = sc.initial_error
    sigma = np.asarray(e.attitude + e.velocity + e.position, dtype=np.float64)
    return sigma[None, :] * z


def _field(o, name: str):
    return o.get(name) if isinstance(o, dict) else getattr(o, name)


def draw_outages(seed: int, ships: np.ndarray, outages) -> tuple[np.ndarray, np.ndarray]:
    """Each ship's GNSS outage windows (outages, ships), start and stop in seconds: a fixed window
    as given; a drawn one with its start uniform in start_within and its duration fixed or uniform
    in duration_within, the two uniforms of the "outage" stream's draw o. `outages`:
    scenario Outage objects or their to_dict() form (the report reads them from the store)."""
    ships = np.asarray(ships, dtype=np.int64).reshape(-1)
    start = np.empty((len(outages), len(ships)))
    stop = np.empty_like(start)
    for o, out in enumerate(outages):
        within, length_within = _field(out, "start_within"), _field(out, "duration_within")
        if within is None and length_within is None:
            start[o], stop[o] = float(_field(out, "start")), float(_field(out, "stop"))
            continue
        u_start, u_length = philox.uniform_pair(
            seed, ships, 0, np.uint32(streams.word("outage", o))
        )
        lo, hi = within if within is not None else (float(_field(out, "start")),) * 2
        start[o] = lo + (hi - lo) * u_start
        if length_within is not None:
            stop[o] = start[o] + length_within[0] + (length_within[1] - length_within[0]) * u_length
        else:
            stop[o] = start[o] + float(_field(out, "duration"))
    return start, stop
