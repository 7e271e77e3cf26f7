"""The linear-theory prediction of a stored run, computed once per report: every error channel's
mean and sigma and each error source's share (linear_error.propagate_sources along the stored truth
profile of ship 0), and the fleet percentiles it implies.

The prediction treats the fleet's error in a channel at an epoch as normal, N(mean, sigma^2): the
mean from the fixed sensor errors, the sigma from the per-ship random constants and the white noise.
Percentiles of |error| are those of the folded normal; the radial percentiles (CEP, R95 of the
horizontal position, the same of the horizontal velocity) those of |x| for a 2-D normal x, by
quadrature."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, roots_legendre

from fleetins.engine.physics.linear_error import (
    CHANNELS,
    SOURCE_NAMES,
    propagate_sources,
    sensors_from_scenario,
)

from .stored import scenario_of
from .validation import applicable, profile_index

ROW = {ch: i for i, ch in enumerate(CHANNELS)}
BISECTIONS = 40  # halvings of the bracket: 2^-40 relative
QUADRATURE_NODES = 128
FLAT_RATIO = (
    1e-3  # a 2-D normal whose minor sigma is below this fraction of its major one is taken as 1-D
)
SPAN = 9.0  # the radial quadrature covers the major axis within SPAN sigma of its mean


@dataclass
class Prediction:
    """Linear theory at the run's epochs. `sources[name]` and `total` hold "mean" (E, 12), "var" (E,
    12) and the north-east covariances "cov_vel_ne", "cov_pos_ne" (E,), SI, channels in
    covariance.CHANNELS order."""

    t: np.ndarray
    sources: dict
    total: dict
    sensors: dict  # the SI sensor statistics propagated (validation.sensors_from_scenario)
    vertical_channel: str

    def mean(self, ch: str, source: str | None = None) -> np.ndarray:
        return (self.total if source is None else self.sources[source])["mean"][:, ROW[ch]]

    def sigma(self, ch: str, source: str | None = None) -> np.ndarray:
        return np.sqrt((self.total if source is None else self.sources[source])["var"][:, ROW[ch]])

    def sigma_dict(self) -> dict:
        return {ch: self.sigma(ch) for ch in CHANNELS}

    def mean_dict(self) -> dict:
        return {ch: self.mean(ch) for ch in CHANNELS}

    def abs_percentile(self, ch: str, q: float, index=slice(None)) -> np.ndarray:
        """q-quantile (0 < q < 1) of |error| per epoch."""
        return folded_normal_quantile(self.mean(ch)[index], self.sigma(ch)[index], q)

    def radial(self, kind: str, source: str | None = None, index=slice(None)):
        """(mean (E, 2), covariance (E, 2, 2)) of the horizontal position ("pos") or velocity
        ("vel")."""
        m = self.total if source is None else self.sources[source]
        n, e = ROW[f"{kind}_n"], ROW[f"{kind}_e"]
        mean = np.stack([m["mean"][index, n], m["mean"][index, e]], -1)
        cov = np.empty(mean.shape[:-1] + (2, 2))
        cov[..., 0, 0], cov[..., 1, 1] = m["var"][index, n], m["var"][index, e]
        cov[..., 0, 1] = cov[..., 1, 0] = m[f"cov_{kind}_ne"][index]
        return mean, cov

    def radial_percentile(self, kind: str, q: float, index=slice(None)) -> np.ndarray:
        mean, cov = self.radial(kind, index=index)
        return radial_quantile(mean, cov, q)

    def radial_rms(self, kind: str, source: str | None = None, index=slice(None)) -> np.ndarray:
        """sqrt(E |x|^2) of the horizontal position or velocity (DRMS for the position)."""
        mean, cov = self.radial(kind, source, index)
        return np.sqrt(np.sum(mean**2, axis=-1) + cov[..., 0, 0] + cov[..., 1, 1])


def build_prediction(run) -> Prediction | None:
    """The prediction at the run's epochs, or None when it does not apply (validation.applicable
    says why)."""
    if applicable(run) is not None:
        return None
    prof = {k: np.asarray(run.profile[k], dtype=np.float64) for k in run.profile}
    idx = profile_index(run, prof)
    if idx is None:
        return None
    sensors = sensors_from_scenario(scenario_of(run).raw, bool(run.meta.get("perfect_imu")))
    vertical = run.meta.get("vertical_channel", "truth")
    out = propagate_sources(prof, sensors, vertical_channel=vertical, output_index=idx)
    return Prediction(
        t=out["t"],
        sources=out["sources"],
        total=out["total"],
        sensors=sensors,
        vertical_channel=vertical,
    )


# -- percentiles of normal errors ------------------------------------------------------------------
def folded_normal_quantile(mean, sigma, q: float) -> np.ndarray:
    """a with P(|x| <= a) = q for x ~ N(mean, sigma^2), elementwise (sigma 0: |mean|)."""
    mean, sigma = np.abs(np.asarray(mean, float)), np.asarray(sigma, float)
    mean, sigma = np.broadcast_arrays(mean, sigma)
    lo, hi = np.zeros(mean.shape), mean + 10.0 * sigma
    random = sigma > 0
    s = np.where(random, sigma, 1.0)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        below = (ndtr((mid - mean) / s) - ndtr((-mid - mean) / s)) < q
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return np.where(random, 0.5 * (lo + hi), mean)


def folded_normal_cdf(mean, sigma, a) -> np.ndarray:
    """P(|x| <= a) for x ~ N(mean, sigma^2) (sigma 0: a step at |mean|)."""
    mean, sigma, a = np.abs(np.asarray(mean, float)), np.asarray(sigma, float), np.asarray(a, float)
    s = np.where(sigma > 0, sigma, 1.0)
    return np.where(
        sigma > 0, ndtr((a - mean) / s) - ndtr((-a - mean) / s), (a >= mean).astype(float)
    )


def _principal(mean, cov):
    mean, cov = np.asarray(mean, float).reshape(-1, 2), np.asarray(cov, float).reshape(-1, 2, 2)
    w, v = np.linalg.eigh(cov)  # ascending: axis 1 is the major one
    s2, s1 = np.sqrt(np.clip(w[:, 0], 0, None)), np.sqrt(np.clip(w[:, 1], 0, None))
    mu = np.einsum("kji,kj->ki", v, mean)  # principal-axis means
    return np.abs(mu[:, 1]), s1, np.abs(mu[:, 0]), s2


def radial_cdf(mean, cov, r) -> np.ndarray:
    """P(|x| <= r) for 2-D normal x ~ N(mean (..., 2), cov (..., 2, 2)), r (...,) (see
    radial_quantile)."""
    r = np.asarray(r, float).reshape(-1)
    mu1, s1, mu2, s2 = _principal(mean, cov)
    out = (np.hypot(mu1, mu2) <= r).astype(float)
    flat = (s1 > 0) & (s2 < FLAT_RATIO * s1)
    if flat.any():
        inside = np.sqrt(np.clip(r[flat] ** 2 - mu2[flat] ** 2, 0.0, None))
        out[flat] = np.where(
            r[flat] >= mu2[flat], folded_normal_cdf(mu1[flat], s1[flat], inside), 0.0
        )
    full = (s1 > 0) & ~flat
    if full.any():
        out[full] = _radial_cdf(mu1[full], s1[full], mu2[full], s2[full])(r[full])
    return out


def radial_quantile(mean, cov, q: float) -> np.ndarray:
    """r with P(|x| <= r) = q for 2-D normal x ~ N(mean (..., 2), cov (..., 2, 2)).

    In the principal axes (sigma_1 >= sigma_2, means mu_1, mu_2), with x_1 = r sin(a): P(|x| <= r) =
    int_{-pi/2}^{pi/2} phi_1(r sin a) [Phi((r cos a - mu_2)/s_2) - Phi((-r cos a - mu_2)/s_2)] r cos
    a da by QUADRATURE_NODES-point Gauss-Legendre, and r by bisection. A flat normal (s_2 <
    FLAT_RATIO s_1) is taken as 1-D: x_1^2 <= r^2 - mu_2^2; a degenerate one (s_1 = 0) gives |mean|.
    """
    shape = np.asarray(mean).shape[:-1]
    mu1, s1, mu2, s2 = _principal(mean, cov)
    out = np.hypot(mu1, mu2)  # degenerate: deterministic error
    flat = (s1 > 0) & (s2 < FLAT_RATIO * s1)
    if flat.any():
        core = folded_normal_quantile(mu1[flat], s1[flat], q)
        out[flat] = np.sqrt(core**2 + mu2[flat] ** 2)
    full = (s1 > 0) & ~flat
    if full.any():
        cdf = _radial_cdf(mu1[full], s1[full], mu2[full], s2[full])
        lo = np.zeros(int(full.sum()))
        hi = np.hypot(mu1[full], mu2[full]) + 10.0 * s1[full]
        for _ in range(BISECTIONS):
            mid = 0.5 * (lo + hi)
            below = cdf(mid) < q
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        out[full] = 0.5 * (lo + hi)
    return out.reshape(shape)


def _radial_cdf(mu1, s1, mu2, s2):
    """r -> P(|x| <= r) for principal-axis parameters (K,) each, by Gauss-Legendre over x_1 = r
    sin(a), a limited to where x_1 is within SPAN sigma_1 of its mean (the rest holds < 1e-18 of the
    probability): the nodes then resolve a narrow peak (mean >> sigma) and the sqrt-shaped edge of
    the disc at x_1 = +-r alike."""
    x, wq = roots_legendre(QUADRATURE_NODES)
    mu1, s1, mu2, s2 = (v[:, None] for v in (mu1, s1, mu2, s2))

    def cdf(r):
        r = np.asarray(r, float)[:, None]
        safe = np.where(r > 0, r, 1.0)
        lo = np.arcsin(np.clip((mu1 - SPAN * s1) / safe, -1.0, 1.0))
        hi = np.arcsin(np.clip((mu1 + SPAN * s1) / safe, -1.0, 1.0))
        half = 0.5 * (hi - lo)
        a = lo + half * (x + 1.0)
        x1, c = r * np.sin(a), r * np.cos(a)
        dens = np.exp(-0.5 * ((x1 - mu1) / s1) ** 2) / (np.sqrt(2.0 * np.pi) * s1)
        band = ndtr((c - mu2) / s2) - ndtr((-c - mu2) / s2)
        value = np.sum(wq * dens * band * c, axis=1) * half[:, 0]
        return np.where(r[:, 0] > 0, value, 0.0)

    return cdf


__all__ = [
    "Prediction",
    "build_prediction",
    "folded_normal_quantile",
    "folded_normal_cdf",
    "radial_quantile",
    "radial_cdf",
    "SOURCE_NAMES",
]
