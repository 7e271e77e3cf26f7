"""Allan deviation of inertial-sensor streams and the white-noise density / bias recovered from it
(pure numpy).

For white rate noise of density N (rad/sqrt(s) or m/s/sqrt(s)) the Allan deviation is sigma(tau) =
N/sqrt(tau)
(slope -1/2); a rate random walk gives slope +1/2.  The overlapping estimator (IEEE Std 952, Riley
                                                    NIST SP 1065)
works on the integrated stream theta_j = sum_{i<j} y_i / rate (N+1 points):

    sigma^2(tau = m/rate) = sum_{j=0}^{N-2m} (theta_{j+2m} - 2 theta_{j+m} + theta_j)^2 / (2 tau^2
    (N - 2m + 1)).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "overlapping_adev",
    "noise_and_bias",
    "octave_cluster_sizes",
    "noise_stream",
    "motion_regression",
    "triad_analysis",
]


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


def integrated(samples: np.ndarray, rate_hz: float) -> np.ndarray:
    """theta (N+1, k): theta_0 = 0, theta_j = sum_{i<j} y_i / rate of a rate stream (N,) or (N,
    k)."""
    y = np.asarray(samples, float)
    y = y[:, None] if y.ndim == 1 else y
    theta = np.empty((y.shape[0] + 1, y.shape[1]))
    theta[0] = 0.0
    np.cumsum(y, axis=0, out=theta[1:])
    theta /= rate_hz
    return theta


def adev_of_integrated(theta: np.ndarray, rate_hz: float, m, max_terms: int | None = None):
    """(tau, adev (len(m), k)) of the integrated stream for cluster sizes m (see overlapping_adev).

    With max_terms, a tau whose second differences outnumber max_terms uses the record decimated by
    the largest power of two D <= m that brings them near max_terms (theta at every D-th point: the
    estimator at every D-th start), then the first max_terms of those: contiguous arrays, a few
    memory passes per tau."""
    n = theta.shape[0] - 1
    tau = np.asarray(m, dtype=np.float64) / rate_hz
    adev = np.empty((len(m), theta.shape[1]))
    decimated = {1: theta}
    for i, mi in enumerate(m):
        mi = int(mi)
        th, mm = theta, mi
        if max_terms is not None and n - 2 * mi + 1 > max_terms:
            step = 1
            while 2 * step <= mi and (n - 2 * mi + 1) // (2 * step) >= max_terms:
                step *= 2
            if mi % step == 0 and step > 1:
                if step not in decimated:
                    decimated[step] = np.ascontiguousarray(theta[::step])
                th, mm = decimated[step], mi // step
        nn = th.shape[0] - 1
        terms = nn - 2 * mm + 1
        if max_terms is not None:
            terms = min(terms, int(max_terms))
        d2 = th[2 * mm : 2 * mm + terms] - th[mm : mm + terms]
        d2 -= th[mm : mm + terms]
        d2 += th[:terms]
        adev[i] = np.sqrt(np.einsum("ij,ij->j", d2, d2) / (2.0 * tau[i] ** 2 * terms))
    return tau, adev


def overlapping_adev(samples: np.ndarray, rate_hz: float, taus=None, max_terms: int | None = None):
    """(taus, adev) of a rate stream `samples` (N,) or (N, k) sampled at `rate_hz`.

    taus: wanted averaging times in s, rounded to whole samples (default octave spacing); adev has
    shape (len(taus),) or (len(taus), k) in the units of `samples`. max_terms: if given, each tau
    uses at most that many second differences (see adev_of_integrated; a partially overlapping
    estimator of the same expectation, with a relative standard error of about 1/sqrt(2 max_terms)
    where that exceeds the full one's) - for plots."""
    squeeze = np.ndim(samples) == 1
    theta = integrated(samples, rate_hz)
    m = _cluster_sizes(taus, rate_hz, theta.shape[0] - 1)
    tau, adev = adev_of_integrated(theta, rate_hz, m, max_terms)
    return tau, (adev[:, 0] if squeeze else adev)


def noise_and_bias(
    increments: np.ndarray, interval: float, theta: np.ndarray | None = None
) -> dict:
    """White-noise density and bias of a sensor from its increments (N, 3) over equal sub-intervals
    `interval` s.

    noise_density = sigma(tau) sqrt(tau) at tau = 1 s (rounded to whole sub-intervals; shorter
    records use the longest tau with two clusters), with 1-sigma uncertainty noise_density / sqrt(2
    (K - 1)) for K = N // m independent clusters; bias = mean rate, with the white-noise standard
    error noise_density / sqrt(N interval) (it ignores any bias instability). Units: gyro increments
    rad -> density rad/sqrt(s), bias rad/s; accel m/s -> m/s/sqrt(s), m/s^2. theta: the stream
    integrated (`integrated(increments / interval, 1 / interval)`), if already at hand."""
    inc = np.asarray(increments, float)
    n = inc.shape[0]
    if n < 2:
        raise ValueError(f"need at least 2 increments, got {n}")
    if theta is None:
        theta = integrated(inc / interval, 1.0 / interval)
    # a record shorter than 2 s falls back to the longest tau with two clusters (reported as "tau")
    m = min(max(int(round(1.0 / interval)), 1), n // 2)
    tau, adev = adev_of_integrated(theta, 1.0 / interval, [m])
    density = adev[0] * np.sqrt(tau[0])
    clusters = n // m
    duration = n * interval
    return {
        "noise_density": density,
        "noise_density_sigma": density / np.sqrt(2.0 * (clusters - 1)),
        "bias": inc.mean(axis=0) / interval,
        "bias_sigma": density / np.sqrt(duration),
        "tau": float(tau[0]),
        "clusters": int(clusters),
    }


# -- sensor errors of a moving ship ----------------------------------------------------------------
def noise_stream(measured, true, interval: float, bias, scale) -> np.ndarray:
    """The white noise n of the sensor model d~ = (I + dK)(d + b h + n) (kernels/imu.py): d~/(1 +
    dK) - d - b h, from the measured and true increments (N, 3) and the ship's stored constants b
    (3,) and dK (3,). Exact up to rounding: no motion term is left in it, whatever the ship does."""
    measured = np.asarray(measured, float)
    true = 0.0 if true is None else np.asarray(true, float)
    return measured / (1.0 + np.asarray(scale, float)) - true - np.asarray(bias, float) * interval


def motion_regression(errors, true, interval: float) -> dict:
    """Least squares per axis of the rate error e/h = c0 + c1 (d/h) + white noise, e = measured -
    true: c0 is the bias as measured, (1 + dK) b, and c1 the scale factor dK, the motion-correlated
    term. Standard errors from the residual variance. An axis whose true rate hardly varies cannot
    separate the two (`separable` False)."""
    e = np.asarray(errors, float) / interval
    w = np.asarray(true, float) / interval
    n, k = e.shape
    xm, ym = w.mean(axis=0), e.mean(axis=0)
    dx = w - xm
    sxx = np.einsum("ij,ij->j", dx, dx)
    separable = (sxx > (1e-12 * np.maximum(np.abs(xm), 1e-300)) ** 2 * n) & (n >= 3)
    c1 = np.where(separable, np.einsum("ij,ij->j", dx, e) / np.where(separable, sxx, 1.0), 0.0)
    c0 = ym - c1 * xm
    resid = e - c0 - c1 * w
    s2 = np.einsum("ij,ij->j", resid, resid) / max(n - 2, 1)
    safe = np.where(separable, sxx, 1.0)
    nan = np.full(k, np.nan)
    return {
        "bias": np.where(separable, c0, ym),
        "bias_sigma": np.where(separable, np.sqrt(s2 * (1.0 / n + xm * xm / safe)), nan),
        "scale": np.where(separable, c1, nan),
        "scale_sigma": np.where(separable, np.sqrt(s2 / safe), nan),
        "separable": separable,
    }


CURVE_TERMS = (
    1 << 17
)  # second differences per tau of the plotted curves (partially overlapping estimator)


def triad_analysis(measured, true, interval: float, bias, scale) -> dict:
    """White-noise check and motion-correlated terms of one sensor triad of a recorded ship.

    noise: noise_and_bias of the noise stream (the white-noise check: its density against the
    configured one); raw: noise_and_bias of measured - true, where scale factor x motion leaks in
    (shown, never used to judge the noise); regression: motion_regression of measured - true (bias
    and scale factor against the stored ones); curves: octave-spaced Allan deviations (rate units)
    of both streams for the plot."""
    measured = np.asarray(measured, float)
    true = np.zeros_like(measured) if true is None else np.asarray(true, float)
    raw = measured - true
    noise = noise_stream(measured, true, interval, bias, scale)
    out = {}
    for name, stream in (("noise", noise), ("raw", raw)):
        theta = integrated(stream / interval, 1.0 / interval)
        out[name] = noise_and_bias(stream, interval, theta)
        tau, out["curve_" + name] = adev_of_integrated(
            theta, 1.0 / interval, octave_cluster_sizes(stream.shape[0]), CURVE_TERMS
        )
    return {
        "noise": out["noise"],
        "raw": out["raw"],
        "regression": motion_regression(raw, true, interval),
        "curves": {"tau": tau, "noise": out["curve_noise"], "raw": out["curve_raw"]},
        "expected_bias": (1.0 + np.asarray(scale, float)) * np.asarray(bias, float),
        "expected_scale": np.asarray(scale, float),
    }


TRIADS = (("dtheta", "gyro"), ("dv", "accel"))  # (recorded stream, configured prefix)


def triad_inputs(streams: dict, configured: dict, key: str, prefix: str):
    inc = np.asarray(streams[key], float)
    true = streams.get(key + "_true")
    bias = np.asarray(configured.get(prefix + "_bias", np.zeros(3)), float)
    scale = np.asarray(configured.get(prefix + "_scale", np.zeros(3)), float)
    return inc, (None if true is None else np.asarray(true, float)), bias, scale


def analyse_streams(streams: dict, configured: dict) -> dict:
    """triad_analysis of each sensor in the streams (see allan.triad_analysis)."""
    interval = float(streams["interval"])
    out = {}
    for key, prefix in TRIADS:
        if key in streams:
            inc, true, bias, scale = triad_inputs(streams, configured, key, prefix)
            out[prefix] = triad_analysis(inc, true, interval, bias, scale)
    return out


# -- what the configured model predicts ------------------------------------------------------------
def model_allan_variance(
    tau, white, random_walk=0.0, gm_sigma=0.0, gm_time=0.0, resolution=0.0
) -> np.ndarray:
    """Allan variance at tau (s) of the rate error of a sensor axis with white noise of density
    `white`, a random walk of density `random_walk`, a first-order Gauss-Markov bias of stationary
    sigma `gm_sigma` and correlation time `gm_time`, and increment quantization of step
    `resolution` (residual carried: a uniform angle error). The terms are independent and add
    (IEEE Std 952-1997 annex C):
        white N:         N^2 / tau
        random walk K:   K^2 tau / 3
        Gauss-Markov:    (q T^2 / tau) [1 - T / (2 tau) (3 - 4 exp(-tau/T) + exp(-2 tau/T))],
                         q = 2 sigma^2 / T the density of its driving noise (Papoulis; El-Sheimy,
                         Hou and Niu, IEEE Trans. Instrum. Meas. 57 (2008) 140, eq. 14)
        quantization:    3 var(e) / tau^2 = step^2 / (4 tau^2), e uniform over one step."""
    tau = np.asarray(tau, float)
    avar = white**2 / tau + random_walk**2 * tau / 3.0 + resolution**2 / (4.0 * tau**2)
    if gm_sigma > 0 and gm_time > 0:
        x = tau / gm_time
        shape = 1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x)
        avar = avar + 2.0 * gm_sigma**2 * gm_time / tau * shape
    return avar


def wandering_mean_sigma(duration, random_walk=0.0, gm_sigma=0.0, gm_time=0.0) -> float:
    """1 sigma of the mean over a record of `duration` s of the bias that wanders: a random walk
    of density K from 0 (variance K^2 L / 3) and a stationary first-order Gauss-Markov process
    (variance 2 sigma^2 (T/L)^2 (L/T - 1 + exp(-L/T)), from its autocovariance sigma^2
    exp(-|t|/T)). The amount by which a record's bias may differ from the drawn constant."""
    var = random_walk**2 * duration / 3.0
    if gm_sigma > 0 and gm_time > 0:
        r = duration / gm_time
        var += 2.0 * gm_sigma**2 * (r - 1.0 + np.exp(-r)) / r**2
    return float(np.sqrt(var))


def model_expectation(triad, duration: float, true_mean, specific_force, tau: float):
    """What the configured terms of a triad (reports.stored.Triad) predict for the Allan page, per
    axis: the apparent white-noise density sqrt(AVAR(tau) tau) at the check's tau, the bias as
    measured beyond the drawn constant (the fixed misalignment times the triad's mean true input
    `true_mean`, the fixed g-sensitivity times the mean specific force) and the 1 sigma by which
    the record's bias may stray from it (the wandering bias; the per-ship misalignment,
    asymmetry and g-sensitivity times those means)."""
    w = np.asarray(true_mean, float)
    f = np.asarray(specific_force, float)
    out = {"density": np.zeros(3), "bias_offset": np.zeros(3), "bias_spread": np.zeros(3)}
    off = ~np.eye(3, dtype=bool)
    mis, mis_sigma = np.asarray(triad.misalignment) * off, np.asarray(triad.misalignment_sigma)
    g, g_sigma = np.asarray(triad.g_sensitivity), np.asarray(triad.g_sensitivity_sigma)
    offset = mis @ w + g @ f
    for axis in range(3):
        args = (
            float(triad.random_walk[axis]),
            float(triad.bias_instability[axis]),
            float(triad.bias_correlation_time[axis]),
        )
        avar = model_allan_variance(
            tau, float(triad.noise_density[axis]), *args, float(triad.resolution[axis])
        )
        out["density"][axis] = float(np.sqrt(avar * tau))
        asym = abs(triad.scale_factor_asymmetry[axis]) + triad.scale_factor_asymmetry_sigma[axis]
        spread = [
            wandering_mean_sigma(duration, *args),
            float(np.sqrt(np.sum((mis_sigma[axis] * off[axis] * w) ** 2))),
            float(np.sqrt(np.sum((g_sigma[axis] * f) ** 2))),
            asym * abs(w[axis]),
        ]
        out["bias_spread"][axis] = float(np.sqrt(np.sum(np.square(spread))))
        out["bias_offset"][axis] = float(offset[axis])
    return out
