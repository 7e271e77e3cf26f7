"""The aiding sources of a scenario for the kernels (kernels/aiding.py: one struct per source):
schedules as update counts (config.updates), each ship's outage windows, the simulated errors and,
with a [filter], the variances the filter assumes for each source (its R)."""

from __future__ import annotations

import math

import numpy as np

from ..devices import warp
from ..physics.choices import AidingKind
from ..physics.draws import draw_outages
from ..scenario import Scenario
from .config import updates, window


def source(sc: Scenario, *kinds: AidingKind):
    """The scenario's first aiding source of one of the kinds, or None."""
    return next((a for a in sc.aiding if AidingKind.from_label(a.kind) in kinds), None)


def _v3(values, power=1):
    wp = warp()
    return wp.vec3d(*(float(x) ** power for x in values))


def build_schedule(sc: Scenario, src):
    """Every `every` updates within the source's window; never (every 0) without a source."""
    from fleetins.kernels.aiding import Schedule

    s = Schedule()
    s.every = src.every if src else 0
    s.first, s.last = window(src, sc.dt) if src else (0, -1)
    return s


def build_gnss(sc: Scenario, device: str, ships: np.ndarray):
    """The GNSS receiver of the given global ship ids (their drawn outages); without one, a source
    due at every update that measures nothing (an [alignment] alone)."""
    wp = warp()
    from fleetins.kernels.aiding import GnssSource

    f = sc.filter
    gnss = source(sc, AidingKind.GNSS)
    if gnss is None:
        from ..scenario import Aiding

        gnss = Aiding("gnss", sc.dt, 1, (0.0,) * 3, (0.0,) * 3, False, False, sc.duration, 0.0, ())
    m = GnssSource()
    m.schedule = build_schedule(sc, gnss)
    o_start, o_stop = draw_outages(sc.seed, ships, gnss.outages)
    none = np.zeros((1, len(ships)), np.int64)
    first = updates(o_start, sc.dt) if gnss.outages else none
    end = updates(o_stop, sc.dt) if gnss.outages else none
    m.n_outages = len(gnss.outages)
    m.outage_first = wp.array(first, dtype=wp.int64, device=device)
    m.outage_end = wp.array(end, dtype=wp.int64, device=device)
    m.lever_arm, m.lever_arm_model = _v3(gnss.lever_arm), _v3(f.gnss_lever_arm)
    m.bias_on = int(gnss.position_bias)
    m.antenna = int(any(gnss.lever_arm) or any(f.gnss_lever_arm) or gnss.position_bias)
    m.bias_start = _v3(gnss.position_bias_sigma)
    tau = gnss.position_bias_correlation_time
    if tau > 0.0:  # Gauss-Markov: the stationary sigma is kept
        a = math.exp(-gnss.interval / tau)
        m.bias_decay = a
        m.bias_step = _v3(tuple(s * math.sqrt(1.0 - a * a) for s in gnss.position_bias_sigma))
    else:  # random walk
        m.bias_decay = 1.0
        m.bias_step = _v3(
            tuple(q * math.sqrt(gnss.interval) for q in gnss.position_bias_random_walk)
        )
    m.measure_position, m.measure_velocity = (
        int(gnss.measure_position),
        int(gnss.measure_velocity),
    )
    m.position_noise, m.velocity_noise = _v3(gnss.position_noise), _v3(gnss.velocity_noise)
    m.r_position, m.r_velocity = _v3(f.position_noise, 2), _v3(f.velocity_noise, 2)
    return m


def build_body_velocity(sc: Scenario):
    """The log or DVL (never due without one); its R from [filter] where a filter runs."""
    from fleetins.kernels.aiding import BodyVelocitySource

    zero = (0.0, 0.0, 0.0)
    body = source(sc, AidingKind.LOG, AidingKind.DVL)
    m = BodyVelocitySource()
    m.schedule = build_schedule(sc, body)
    m.axes = body.axes if body else 0
    m.noise = _v3(body.velocity_noise if body else zero)
    m.scale_factor_sigma = float(body.scale_factor_sigma) if body else 0.0
    m.misalignment_sigma = float(body.misalignment_sigma) if body else 0.0
    m.lever_arm = _v3(body.lever_arm if body else zero)
    m.r = _v3(sc.filter.body_velocity_noise if sc.filter else zero, 2)
    return m


def build_depth(sc: Scenario):
    """The depth sensor (never due without one); its R from [filter] where a filter runs."""
    from fleetins.kernels.aiding import DepthSource

    depth = source(sc, AidingKind.DEPTH)
    m = DepthSource()
    m.schedule = build_schedule(sc, depth)
    m.noise = float(depth.depth_noise) if depth else 0.0
    m.r = float(sc.filter.depth_noise) ** 2 if sc.filter else 0.0
    return m


def build_heading(sc: Scenario):
    """The heading reference (never due without one); its R from [filter]."""
    from fleetins.kernels.aiding import HeadingSource

    heading = source(sc, AidingKind.HEADING)
    m = HeadingSource()
    m.schedule = build_schedule(sc, heading)
    m.noise = float(heading.heading_noise) if heading else 0.0
    m.bias_sigma = float(heading.heading_bias_sigma) if heading else 0.0
    m.r = float(sc.filter.heading_noise) ** 2
    return m


def build_aiding(sc: Scenario, device: str, ships: np.ndarray | None = None):
    """Every source of a filtered scenario (kernels/aiding.py Aiding) for the global ship ids
    `ships` (default: the whole fleet)."""
    from fleetins.kernels.aiding import Aiding

    ships = (
        np.arange(sc.ships, dtype=np.int64) if ships is None else np.asarray(ships, dtype=np.int64)
    )
    m = Aiding()
    m.gnss = build_gnss(sc, device, ships)
    m.body_velocity = build_body_velocity(sc)
    m.depth = build_depth(sc)
    m.heading = build_heading(sc)
    return m
