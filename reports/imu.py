"""The recorded IMU increments of one ship (`--record-imu`), read once per report for the sensor
page and the Allan page: the first MAX_SAMPLES sub-samples, measured and true, and the ship's stored
sensor constants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .allan import analyse_streams
from .stored import scenario_of

MAX_SAMPLES = (
    1 << 20
)  # sub-samples analysed (17.5 min at 1 ms): bounds the time and memory of the analysis


@dataclass
class ImuRecord:
    ship: int
    interval: float  # s per sub-sample increment
    streams: dict  # dtheta, dv, dtheta_true, dv_true (N, 3) and interval, as allan/theory take them
    configured: dict  # SI: gyro_noise, accel_noise (scenario) and the ship's stored bias and scale
    analysis: dict | None  # allan.analyse_streams, None for an error-free IMU
    truncated: str  # "" or the words saying that only the first part of the record is analysed
    samples_recorded: int


def load_imu(run, max_samples: int = MAX_SAMPLES) -> ImuRecord | None:
    """The first recorded ship's increments, or None if the run recorded none."""
    ships = run.recorded_ships
    if not ships or "imu/dtheta" not in run.root:
        return None
    ship, slot = int(ships[0]), 0
    total = int(run.root["imu/dtheta"].shape[1])
    n = min(total, int(max_samples))
    streams = {
        name: np.asarray(run.root[f"imu/{name}"][slot, :n], dtype=np.float64)
        for name in ("dtheta", "dv", "dtheta_true", "dv_true")
    }
    interval = 0.5 * float(run.meta["dt"])
    streams["interval"] = interval
    sc = scenario_of(run)
    configured = {
        "gyro_noise": np.asarray(sc.gyro.noise_density, float),
        "accel_noise": np.asarray(sc.accel.noise_density, float),
        "gyro_model": sc.gyro,  # every configured term: what the Allan page compares against
        "accel_model": sc.accel,
    }
    for name in ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale"):
        configured[name] = (
            np.asarray(run.sensors[name][ship], float) if name in run.sensors else np.zeros(3)
        )
    analysis = None if run.meta.get("perfect_imu") else analyse_streams(streams, configured)
    truncated = (
        f"the first {n * interval:g} s of {total * interval:g} s recorded" if n < total else ""
    )
    return ImuRecord(
        ship=ship,
        interval=interval,
        streams=streams,
        configured=configured,
        analysis=analysis,
        truncated=truncated,
        samples_recorded=total,
    )
