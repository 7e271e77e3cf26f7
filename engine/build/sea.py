"""The [sea] part of the trajectory model (kernels/trajectory.py Motion): the wave components, each
ship's phases and its cache of the current knot interval."""

from __future__ import annotations

import numpy as np

from ..devices import warp
from ..scenario import Scenario
from .config import updates


def sea_knot_subs(sc: Scenario) -> int:
    """Sub-intervals (T/2) per knot interval of the sea's spline truth."""
    return 2 * updates(sc.sea.knot_interval, sc.dt, "nearest")


def _set_sea(m, sc: Scenario, dispersion: dict, f64, device: str) -> None:
    """Each ship's sea components: encounter frequencies, response coefficients and phases, drawn
    per ship in draw_dispersion (one dummy component when there is no [sea])."""
    wp = warp()
    from fleetins.kernels.trajectory import vec6d

    m.sea_on = int(sc.sea is not None)
    if sc.sea is None:
        m.sea_n, m.sea_knot_subs, m.sea_hs, m.sea_knot_dt, m.sea_inv_knot_dt = 0, 1, 0.0, 0.0, 0.0
        m.sea_omega = f64(np.zeros((1, 1)))
        m.sea_wave = f64(np.zeros((1, 1, 2, 6)), vec6d)
        m.sea_phase = f64(np.zeros((1, 1)))
        _set_sea_cache(m, 1, device)
        return
    subs = sea_knot_subs(sc)
    hs = 0.5 * sc.dt
    m.sea_n = sc.sea.components
    m.sea_knot_subs = subs
    m.sea_hs = hs
    m.sea_knot_dt = float(subs) * hs
    m.sea_inv_knot_dt = 1.0 / m.sea_knot_dt
    m.sea_omega = f64(np.ascontiguousarray(dispersion["sea_encounter"]))
    m.sea_wave = f64(np.ascontiguousarray(dispersion["sea_wave"]), vec6d)
    m.sea_phase = f64(np.ascontiguousarray(dispersion["sea_phase"]), wp.float64)
    _set_sea_cache(m, len(dispersion["sea_phase"]), device)


def _set_sea_cache(m, ships: int, device: str) -> None:
    """Each ship's cache of its current knot interval, empty (knot -1)."""
    wp = warp()
    from fleetins.kernels.trajectory import vec6d

    m.sea_cache_knot = wp.full(ships, -1, dtype=wp.int64, device=device)
    m.sea_cache_t0 = wp.zeros(ships, dtype=wp.float64, device=device)
    m.sea_cache = wp.zeros((ships, 9), dtype=vec6d, device=device)
