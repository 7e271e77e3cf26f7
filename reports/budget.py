"""Error budget: the linear-theory contribution of each error source to the final position,
velocity, heading and tilt error (linear_error.propagate_sources), as a table and a stacked bar.

Contributions are mean squares, E[e^2] = (fixed part)^2 + (variance of the random part), so that
they add: the random parts of independent sources add in variance exactly; the fixed parts add as
signed values, and the cross terms between them (2 m_i . m_j, which can be negative: fixed errors
can cancel) are one more row, "interaction of the fixed errors". The rows then add to the
all-sources mean square, 100%."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleetins.engine.physics.linear_error import SOURCE_NAMES

__all__ = ["Budget", "error_budget", "QUANTITIES", "INTERACTION", "SOURCE_LABELS", "SOURCE_COLORS"]


SOURCE_LABELS = {
    "gyro_bias": "gyro bias",
    "gyro_scale": "gyro scale factor",
    "gyro_noise": "gyro white noise (ARW)",
    "accel_bias": "accelerometer bias",
    "accel_scale": "accelerometer scale factor",
    "accel_noise": "accelerometer white noise (VRW)",
    "vertical_hold": "held vertical channel (h = h(0))",
    "datasheet_terms": "datasheet terms (bias instability, random walks, asymmetry, "
    "misalignment, g-sensitivity)",
}


SOURCE_COLORS = {
    "gyro_bias": "tab:blue",
    "gyro_scale": "tab:cyan",
    "gyro_noise": "tab:purple",
    "accel_bias": "tab:red",
    "accel_scale": "tab:orange",
    "accel_noise": "tab:pink",
    "vertical_hold": "tab:brown",
    "datasheet_terms": "tab:olive",
}


# quantity label, channels (radial for two), unit of the table
QUANTITIES = (
    ("horizontal position", ("pos_n", "pos_e")),
    ("horizontal velocity", ("vel_n", "vel_e")),
    ("heading", ("heading",)),
    ("tilt (level attitude)", ("att_n", "att_e")),
)


INTERACTION = "interaction of the fixed errors"


@dataclass
class Budget:
    t: float
    sources: list[str]
    ms: dict  # quantity -> {source: mean square (SI^2)}, plus INTERACTION
    total: dict  # quantity -> all-sources mean square
    simulated: dict  # quantity -> the run's mean square (fleet rms^2, or the one ship's square)

    def share(self, quantity: str, row: str) -> float:
        total = self.total[quantity]
        return self.ms[quantity][row] / total if total > 0 else np.nan


def quantity_moments(prediction, source, channels, index=-1):
    """(mean vector, summed variance) of a quantity for one source (or the total) at one epoch."""
    mean = np.array([prediction.mean(ch, source)[index] for ch in channels])
    var = float(sum(prediction.sigma(ch, source)[index] ** 2 for ch in channels))
    return mean, var


def error_budget(prediction, stats, index: int = -1) -> Budget:
    sources = [
        s for s in SOURCE_NAMES + ("datasheet_terms", "vertical_hold") if s in prediction.sources
    ]
    ms, total, simulated = {}, {}, {}
    for quantity, channels in QUANTITIES:
        rows, means = {}, []
        for source in sources:
            mean, var = quantity_moments(prediction, source, channels, index)
            rows[source] = float(mean @ mean + var)
            means.append(mean)
        m_all = np.sum(means, axis=0)
        rows[INTERACTION] = float(m_all @ m_all - sum(m @ m for m in means))
        mean, var = quantity_moments(prediction, None, channels, index)
        ms[quantity], total[quantity] = rows, float(mean @ mean + var)
        finite = stats.finite
        simulated[quantity] = float(sum(np.mean(stats[ch].final[finite] ** 2) for ch in channels))
    return Budget(
        t=float(prediction.t[index]), sources=sources, ms=ms, total=total, simulated=simulated
    )
