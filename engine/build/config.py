"""RunConfig (kernels/fleet.py) and the one rule that turns a time in seconds into an update count
k (the update that ends at t = k dt)."""

from __future__ import annotations

import numpy as np

from ..physics.choices import VerticalChannel
from ..scenario import Scenario

# a time given in seconds may sit a rounding error off the update grid
GRID_TOLERANCE = 1e-9


def updates(seconds, dt: float, rule: str = "first"):
    """The update count of a time (scalar or array) on the grid k dt: "first" the first k with k dt
    >= t (a window's first update or an end that excludes it), "last" the last k with k dt <= t (a
    window's last update), "nearest" the nearest k (a duration); times within GRID_TOLERANCE
    updates of the grid count as on it. An int for a scalar, an int64 array otherwise."""
    x = np.asarray(seconds, dtype=np.float64) / dt
    if rule == "first":
        k = np.ceil(x - GRID_TOLERANCE)
    elif rule == "last":
        k = np.floor(x + GRID_TOLERANCE)
    elif rule == "nearest":
        k = np.rint(x)
    else:
        raise ValueError(f"updates: rule must be first, last or nearest, got {rule!r}")
    k = k.astype(np.int64)
    return int(k) if k.ndim == 0 else k


def window(source, dt: float) -> tuple[int, int]:
    """First and last update count of a source's [start, stop] window."""
    return updates(source.start, dt, "first"), updates(source.stop, dt, "last")


def build_config(sc: Scenario, ship0: int, recording: bool):
    from fleetins.kernels.fleet import RunConfig

    cfg = RunConfig()
    cfg.ship0 = int(ship0)
    cfg.dt = sc.dt
    cfg.vertical = int(VerticalChannel.from_label(sc.vertical_channel))
    cfg.output_every = sc.output_every
    cfg.record = int(recording)
    t = sc.transfer
    cfg.link_every = t.every if t is not None else 0
    cfg.link_perfect = int(t is not None and t.master == "perfect")
    zero = (0.0, 0.0, 0.0)
    cfg.link_sigma_vel = wp_vec(t.link_velocity_noise if t is not None else zero)
    cfg.link_sigma_att = wp_vec(t.link_attitude_noise if t is not None else zero)
    return cfg


def wp_vec(values):
    from ..devices import warp

    return warp().vec3d(*(float(v) for v in values))
