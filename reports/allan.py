"""Allan deviation of inertial-sensor streams and the white-noise density / bias recovered from it (pure numpy).

For white rate noise of density N (rad/sqrt(s) or m/s/sqrt(s)) the Allan deviation is sigma(tau) = N/sqrt(tau)
(slope -1/2); a rate random walk gives slope +1/2.  The overlapping estimator (IEEE Std 952, Riley NIST SP 1065)
works on the integrated stream theta_j = sum_{i<j} y_i / rate (N+1 points):

    sigma^2(tau = m/rate) = sum_{j=0}^{N-2m} (theta_{j+2m} - 2 theta_{j+m} + theta_j)^2 / (2 tau^2 (N - 2m + 1)).
"""

from __future__ import annotations

import numpy as np

__all__ = ["overlapping_adev", "noise_and_bias", "octave_cluster_sizes"]


def octave_cluster_sizes(n_samples: int) -> np.ndarray:
    """m = 1, 2, 4, ... while at least two clusters fit."""
    if n_samples < 2:
        return np.zeros(0, dtype=np.int64)
    return 2 ** np.arange(int(np.floor(np.log2(n_samples // 2))) + 1)


def _cluster_sizes(taus, rate_hz, n_samples):
    if taus is None:
        return octave_cluster_sizes(n_samples)
    m = np.unique(np.maximum(np.round(np.asarray(taus, float) * rate_hz).astype(np.int64), 1))
    return m[2 * m <= n_samples]


def overlapping_adev(samples: np.ndarray, rate_hz: float, taus=None):
    """(taus, adev) of a rate stream `samples` (N,) or (N, k) sampled at `rate_hz`.

    taus: wanted averaging times in s, rounded to whole samples (default octave spacing); adev has shape
    (len(taus),) or (len(taus), k) in the units of `samples`.
    """
    y = np.asarray(samples, float)
    squeeze = y.ndim == 1
    y = y[:, None] if squeeze else y
    n = y.shape[0]
    theta = np.concatenate([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0)]) / rate_hz
    m = _cluster_sizes(taus, rate_hz, n)
    tau = m / rate_hz
    adev = np.empty((m.size, y.shape[1]))
    for i, mi in enumerate(m):
        d2 = theta[2 * mi:] - 2.0 * theta[mi:n + 1 - mi] + theta[:n + 1 - 2 * mi]
        adev[i] = np.sqrt(np.sum(d2 * d2, axis=0) / (2.0 * tau[i] ** 2 * (n - 2 * mi + 1)))
    return tau, (adev[:, 0] if squeeze else adev)


def noise_and_bias(increments: np.ndarray, interval: float) -> dict:
    """White-noise density and bias of a sensor from its increments (N, 3) over equal sub-intervals `interval` s.

    noise_density = sigma(tau) sqrt(tau) at tau = 1 s (rounded to whole sub-intervals; shorter records use the
    longest tau with two clusters), with 1-sigma uncertainty
    noise_density / sqrt(2 (K - 1)) for K = N // m independent clusters; bias = mean rate, with the white-noise
    standard error noise_density / sqrt(N interval) (it ignores any bias instability).
    Units: gyro increments rad -> density rad/sqrt(s), bias rad/s; accel m/s -> m/s/sqrt(s), m/s^2.
    """
    inc = np.asarray(increments, float)
    rate = inc / interval
    n = inc.shape[0]
    if n < 2:
        raise ValueError(f"need at least 2 increments, got {n}")
    # a record shorter than 2 s falls back to the longest tau with two clusters (reported as "tau")
    m = min(max(int(round(1.0 / interval)), 1), n // 2)
    tau, adev = overlapping_adev(rate, 1.0 / interval, taus=[m * interval])
    density = adev[0] * np.sqrt(tau[0])
    clusters = n // m
    duration = n * interval
    return {
        "noise_density": density,
        "noise_density_sigma": density / np.sqrt(2.0 * (clusters - 1)),
        "bias": rate.mean(axis=0),
        "bias_sigma": density / np.sqrt(duration),
        "tau": float(tau[0]),
        "clusters": int(clusters),
    }
