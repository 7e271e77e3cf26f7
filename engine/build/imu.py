"""The sensor model of a shard's ships (kernels/imu.py ImuModel): the noise densities, each ship's
drawn constants (engine/physics/draws.py draw_sensors) and the full model's terms."""

from __future__ import annotations

import numpy as np

from ..devices import warp
from ..physics import philox
from ..physics.sensor_model import (
    active_terms,
    gauss_markov_coefficients,
    random_walk_coefficients,
    uses_full_model,
)
from ..scenario import Scenario


def build_imu(sc: Scenario, sensors: dict, device: str):
    """The sensor model of the given ships (their drawn constants) on a device."""
    wp = warp()
    from fleetins.kernels.imu import ImuModel

    key = philox.seed_key(sc.seed)
    imu = ImuModel()
    imu.key = wp.vec2ui(int(key[0]), int(key[1]))
    imu.gyro_noise = wp.vec3d(*sc.gyro.noise_density)
    imu.accel_noise = wp.vec3d(*sc.accel.noise_density)
    imu.gyro_noise_on = int(any(v > 0 for v in sc.gyro.noise_density))
    imu.accel_noise_on = int(any(v > 0 for v in sc.accel.noise_density))
    for name in ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale"):
        setattr(imu, name, wp.array(sensors[name], dtype=wp.vec3d, device=device))
    full = uses_full_model(sc.gyro, sc.accel)
    imu.gyro_terms = _sensor_terms(sc.gyro, "gyro", sensors, 0.5 * sc.dt, device, full)
    imu.accel_terms = _sensor_terms(sc.accel, "accel", sensors, 0.5 * sc.dt, device, full)
    return imu


def _sensor_terms(spec, kind: str, sensors: dict, h: float, device: str, full: bool):
    """One triad's SensorTerms: flags, exact process coefficients, LSBs and per-ship constants
    (arrays of length 1 where a term is off)."""
    wp = warp()
    from fleetins.kernels.imu import PROCESS_STREAM_ACCEL, PROCESS_STREAM_GYRO, Process, SensorTerms

    active = active_terms(spec)
    t = SensorTerms()
    gm = gauss_markov_coefficients(
        spec.bias_instability,
        np.where(np.asarray(spec.bias_instability) > 0, spec.bias_correlation_time, 1.0),
        h,
    )
    for name, coeffs in (("gm", gm), ("rw", random_walk_coefficients(spec.random_walk, h))):
        p = Process()
        for field_ in ("phi", "c", "s11", "s21", "s22"):
            setattr(p, field_, wp.vec3d(*(float(v) for v in getattr(coeffs, field_))))
        setattr(t, name, p)
    t.gm_on = int(full and active["gauss_markov"])
    t.rw_on = int(full and active["random_walk"])
    t.misalign_on = int(full and active["misalignment"])
    t.gsens_on = int(full and active["g_sensitivity"])
    t.asym_on = int(full and active["asymmetry"])
    t.quant_on = int(full and active["quantization"])
    t.lsb = wp.vec3d(*(float(v) for v in spec.resolution))
    t.stream = PROCESS_STREAM_GYRO if kind == "gyro" else PROCESS_STREAM_ACCEL
    one_ship = {
        "misalign": np.zeros((1, 3, 3)),
        "gsens": np.zeros((1, 3, 3)),
        "asym": np.zeros((1, 3)),
        "gm_start": np.zeros((1, 3)),
    }
    stored = {
        "misalign": f"{kind}_misalignment",
        "gsens": f"{kind}_g_sensitivity",
        "asym": f"{kind}_asymmetry",
        "gm_start": f"{kind}_gm_start",
    }
    for field_, name in stored.items():
        values = sensors.get(name, one_ship[field_])
        dtype = wp.mat33d if values.ndim == 3 else wp.vec3d
        setattr(t, field_, wp.array(np.ascontiguousarray(values), dtype=dtype, device=device))
    return t
