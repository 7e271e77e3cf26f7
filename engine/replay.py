"""Replay of user increments through the strapdown kernels (the same two-sample and high-order
updates the fleet kernels are built with)."""

from __future__ import annotations

import numpy as np

from .devices import resolve_devices, warp
from .errors import RunError
from .physics.attitude import quat_from_euler
from .physics.choices import Algorithm, VerticalChannel


def _per_ship(value, ships: int, width: int | None, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    shape = (ships,) if width is None else (ships, width)
    if a.shape == shape[1:]:
        a = np.broadcast_to(a, shape)
    if a.shape != shape:
        raise RunError(
            f"mechanize: {name} must have shape {shape[1:] or '()'} or {shape}, got {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise RunError(f"mechanize: {name} is not finite")
    return np.ascontiguousarray(a)


def mechanize(
    dtheta,
    dv,
    dt,
    lat,
    lon,
    h,
    vel_ned,
    rpy,
    *,
    algorithm="two-sample",
    decimate=1,
    device=None,
    vertical="free",
    h_ref=None,
    vd_ref=None,
):
    """Strapdown navigation from sub-sample increments.

    dtheta, dv: (ships, 2*updates, 3) body-axis (FRD) increments, rad and m/s, two sub-samples per
    update of `dt`. lat, lon (rad), h (m): (ships,) or scalars; vel_ned (m/s) and rpy (roll, pitch,
    heading rad): (ships, 3) or (3,). vertical: "free" (pure inertial), "hold" (h held at its
    initial value, v_D = 0), or "truth" (the fleet's default: h and v_D replaced after every update
    by a reference, given as h_ref (m) and vd_ref (m/s), each (ships, updates) or (updates,), the
    reference at the end of each update; `fleetins export-imu` writes the stored run's truth for
    this). Returns a dict of arrays at t = 0 and every `decimate`-th update: t (E,), lat, lon, h
    (ships, E), vel_ned, rpy (ships, E, 3), quaternion (ships, E, 4) body-to-NED (x, y, z, w)."""
    wp = warp()
    from fleetins.kernels.fleet import ReplayInput, ReplayOutput, mechanize_replay
    from fleetins.kernels.strapdown import NavState

    dtheta = np.asarray(dtheta, dtype=np.float64)
    dv = np.asarray(dv, dtype=np.float64)
    if dtheta.ndim == 2:
        dtheta, dv = dtheta[None], dv[None]
    if dtheta.ndim != 3 or dtheta.shape[2] != 3 or dtheta.shape != dv.shape or dtheta.shape[1] % 2:
        raise RunError(
            f"mechanize: dtheta and dv must both be (ships, 2*updates, 3), got {dtheta.shape}, "
            f"{dv.shape}"
        )
    if algorithm not in Algorithm.accepted():
        raise RunError(
            f"mechanize: algorithm {algorithm!r} is not one of {', '.join(Algorithm.accepted())}"
        )
    if vertical not in VerticalChannel.labels():
        raise RunError(
            f"mechanize: vertical {vertical!r} is not one of {', '.join(VerticalChannel.labels())}"
        )
    truth_vertical = vertical == VerticalChannel.TRUTH.label
    if truth_vertical != (h_ref is not None and vd_ref is not None) or (h_ref is None) != (
        vd_ref is None
    ):
        raise RunError(
            'mechanize: h_ref and vd_ref are given together, and only with vertical="truth"'
        )
    if not float(dt) > 0:
        raise RunError("mechanize: dt must be > 0")
    decimate = int(decimate)
    if decimate < 1:
        raise RunError("mechanize: decimate must be >= 1")
    ships, updates = dtheta.shape[0], dtheta.shape[1] // 2
    lat = _per_ship(lat, ships, None, "lat")
    lon = _per_ship(lon, ships, None, "lon")
    h = _per_ship(h, ships, None, "h")
    vel = _per_ship(vel_ned, ships, 3, "vel_ned")
    rpy = _per_ship(rpy, ships, 3, "rpy")
    if truth_vertical:
        h_ref = _per_ship(h_ref, ships, updates, "h_ref")
        vd_ref = _per_ship(vd_ref, ships, updates, "vd_ref")
    else:
        h_ref = vd_ref = np.zeros((1, 1))
    device = resolve_devices(device or "cpu")[0]
    epochs = updates // decimate + 1

    q0 = quat_from_euler(rpy)
    states = np.zeros(ships, dtype=NavState.numpy_dtype())
    states["q"] = q0
    states["v"] = vel
    states["lat"], states["lon"], states["h"], states["h_hold"] = lat, lon, h, h
    with wp.ScopedDevice(device):
        nav = wp.array(states, dtype=NavState)
        inp = ReplayInput()
        inp.dtheta = wp.array(dtheta, dtype=wp.float64)
        inp.dv = wp.array(dv, dtype=wp.float64)
        inp.h_ref = wp.array(h_ref, dtype=wp.float64)
        inp.vd_ref = wp.array(vd_ref, dtype=wp.float64)
        out = ReplayOutput()
        out.pos = wp.empty((ships, epochs, 3), dtype=wp.float64)
        out.vel = wp.empty((ships, epochs, 3), dtype=wp.float64)
        out.q = wp.empty((ships, epochs, 4), dtype=wp.float64)
        out.rpy = wp.empty((ships, epochs, 3), dtype=wp.float64)
        wp.launch(
            mechanize_replay,
            dim=ships,
            inputs=[
                inp,
                nav,
                0,
                updates,
                float(dt),
                int(Algorithm.from_label(algorithm)),
                int(VerticalChannel.from_label(vertical)),
                decimate,
                out,
            ],
        )
        pos, v_out, q_out, rpy_out = (
            out.pos.numpy(),
            out.vel.numpy(),
            out.q.numpy(),
            out.rpy.numpy(),
        )
    pos[:, 0] = np.stack([lat, lon, h], axis=1)
    v_out[:, 0], q_out[:, 0], rpy_out[:, 0] = vel, q0, rpy
    return {
        "t": np.arange(epochs) * decimate * float(dt),
        "lat": pos[..., 0],
        "lon": pos[..., 1],
        "h": pos[..., 2],
        "vel_ned": v_out,
        "quaternion": q_out,
        "rpy": rpy_out,
    }
