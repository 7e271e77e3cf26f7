"""Host side of the deck-flexure process of transfer alignment (kernels/flexure.py): its spec, the
exact discrete form over a knot interval, closed forms of its spectrum and autocovariance, and the
numpy twin of the kernel's knots. Pure Python/numpy/scipy (no Warp).

Per slave axis a the flexure angle theta (rad) is a second-order Gauss-Markov process

    theta'' + 2 zeta w0 theta' + w0^2 theta = w(t),   E[w(t) w(s)] = q delta(t - s),

i.e. x = (theta, theta'), x' = A x + (0, 1) w, A = [[0, 1], [-w0^2, -2 zeta w0]]. With q the
two-sided density (PSD of w equal to q at every omega, -inf < omega < inf) the PSD of theta is the
two-sided

    S(omega) = q / ((w0^2 - omega^2)^2 + (2 zeta w0 omega)^2),   Var = (1 / 2 pi) int S d omega,

(the one-sided density per Hz, what scipy.signal.welch returns, is 2 S(2 pi f)); the stationary
variances are sigma^2 = q / (4 zeta w0^3) of the angle and q / (4 zeta w0) = sigma^2 w0^2 of the
rate, uncorrelated. A spec gives sigma, w0, zeta per axis and q = 4 zeta w0^3 sigma^2 follows.

The classical transfer-alignment flexure model (Kain & Cloutier 1989, "Rapid transfer alignment for
tactical weapon applications", AIAA GNC conference; this citation is from memory) is the critically
damped case zeta = 1, w0 = beta = 2.146 / tau, q = 4 beta^3 sigma^2, with autocorrelation R(t) =
sigma^2 (1 + beta |t|) e^{-beta |t|}. The 2.146 makes tau the 1/e time of R: (1 + x) e^{-x} = e^{-1}
has the root x = 2.14619322... (scipy brentq, tests/test_flexure.py), so R(tau) = sigma^2 / e.
`FlexureSpec.from_correlation_time` builds that case; any zeta > 0 (under-, critically or
over-damped) and w0 > 0 are supported.

Discretization over the knot interval T (exact, no approximation of any order): x_{k+1} = Phi x_k +
e_k, e_k ~ N(0, Qd), Phi = expm(A T), Qd = int_0^T e^{A s} G q G^T e^{A^T s} ds by Van Loan's block
exponential (scipy.linalg.expm); e_k = L_d n_k with L_d the lower Cholesky factor of Qd.

Draws (engine/physics/streams.py, domain "transfer"; unit: the slave's unit id, int64): knot 0 is
stationary, x_0 = L_stat n with L_stat = diag(sigma, sigma w0) and n the normals of stream
"flexure_start" at step 0; knot k + 1 is Phi x_k + L_d n_k with n_k the normals of stream
"flexure_drive" at step k. In both streams axis a takes draw a (stream word + a): its normal_pair
(z0, z1), normals 2a and 2a + 1 of the stream, is that axis's (angle, rate) pair:

    angle = L00 z0,   rate = L10 z0 + L11 z1.

`knots` computes them with engine/physics/philox.normal_pair, in the order of operations of the
kernel (kernels/flexure.py), whose normals differ from numpy's by a few units in the last place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import philox, streams

# beta tau of the critically damped model: the root of (1 + x) e^{-x} = e^{-1}, 2.14619322062...
KAIN_CLOUTIER_BETA_TAU = 2.146


def _triple(name: str, value) -> tuple[float, float, float]:
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), 3)
    except (TypeError, ValueError):
        raise ValueError(f"flexure {name}: one value or three (x, y, z), got {value!r}") from None
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class FlexureSpec:
    """Per-axis (slave axes x, y, z) deck flexure: stationary angle sigma (rad), natural frequency
    w0 (rad/s), damping ratio zeta; knot_interval T (s) of the discrete knots. sigma 0 on an axis:
    no flexure on it."""

    sigma: tuple[float, float, float]
    w0: tuple[float, float, float]
    zeta: tuple[float, float, float]
    knot_interval: float

    def __post_init__(self):
        for name in ("sigma", "w0", "zeta"):
            object.__setattr__(self, name, _triple(name, getattr(self, name)))
        object.__setattr__(self, "knot_interval", float(self.knot_interval))

    @classmethod
    def from_correlation_time(cls, sigma, tau, knot_interval: float) -> FlexureSpec:
        """The critically damped model of Kain & Cloutier (module docstring): zeta = 1, w0 = 2.146 /
        tau (per axis)."""
        tau = np.broadcast_to(np.asarray(tau, dtype=float), 3)
        if np.any(~np.isfinite(tau)) or np.any(tau <= 0.0):
            raise ValueError(f"flexure tau: correlation time must be > 0 s, got {tuple(tau)}")
        return cls(sigma, tuple(KAIN_CLOUTIER_BETA_TAU / tau), (1.0, 1.0, 1.0), knot_interval)

    def validate(self) -> FlexureSpec:
        """Raise ValueError naming the field: sigma >= 0 (0: that axis off), w0 > 0, zeta > 0,
        knot_interval > 0, all finite."""
        checks = (
            ("sigma", self.sigma, lambda v: v >= 0.0, ">= 0 rad"),
            ("w0", self.w0, lambda v: v > 0.0, "> 0 rad/s"),
            ("zeta", self.zeta, lambda v: v > 0.0, "> 0"),
            ("knot_interval", (self.knot_interval,), lambda v: v > 0.0, "> 0 s"),
        )
        for name, values, ok, what in checks:
            for v in values:
                if not (math.isfinite(v) and ok(v)):
                    raise ValueError(f"flexure {name}: must be finite and {what}, got {values}")
        return self

    @property
    def q(self) -> np.ndarray:
        """White-noise density per axis, q = 4 zeta w0^3 sigma^2 (rad^2/s^3, two-sided)."""
        s, w, z = (np.array(v) for v in (self.sigma, self.w0, self.zeta))
        return 4.0 * z * w**3 * s**2


@dataclass(frozen=True)
class Discretization:
    """Per axis (3, 2, 2): Phi = expm(A T), Qd and its lower Cholesky factor L_d; the stationary
    covariance diag(sigma^2, sigma^2 w0^2) and its factor L_stat."""

    T: float
    phi: np.ndarray
    qd: np.ndarray
    l_drive: np.ndarray
    p_stat: np.ndarray
    l_stat: np.ndarray


def _system(w0: float, zeta: float) -> np.ndarray:
    return np.array([[0.0, 1.0], [-(w0**2), -2.0 * zeta * w0]])


def _chol2(m: np.ndarray) -> np.ndarray:
    """Lower factor of a 2x2 covariance; 0 where it is 0 (an axis without flexure)."""
    out = np.zeros((2, 2))
    if m[0, 0] <= 0.0:
        return out
    out[0, 0] = math.sqrt(m[0, 0])
    out[1, 0] = m[1, 0] / out[0, 0]
    out[1, 1] = math.sqrt(max(m[1, 1] - out[1, 0] ** 2, 0.0))
    return out


def discretize(spec: FlexureSpec) -> Discretization:
    """Exact discrete form of each axis over T = spec.knot_interval (module docstring)."""
    spec.validate()
    T = spec.knot_interval
    phi, qd, ld, ps, ls = (np.zeros((3, 2, 2)) for _ in range(5))
    for a, (s, w, z, q) in enumerate(zip(spec.sigma, spec.w0, spec.zeta, spec.q)):
        A = _system(w, z)
        # Van Loan: expm([[-A, G q G^T], [0, A^T]] T) = [[., F12], [0, F22]], Phi = F22^T, Qd =
        # Phi F12
        M = np.zeros((4, 4))
        M[:2, :2] = -A
        M[1, 3] = q
        M[2:, 2:] = A.T
        F = scipy.linalg.expm(M * T)
        phi[a] = F[2:, 2:].T
        Q = phi[a] @ F[:2, 2:]
        qd[a] = 0.5 * (Q + Q.T)
        ld[a] = _chol2(qd[a])
        ps[a] = np.diag([s**2, (s * w) ** 2])
        ls[a] = np.diag([s, s * w])
    return Discretization(T, phi, qd, ld, ps, ls)


def psd(spec: FlexureSpec, omega) -> np.ndarray:
    """Two-sided PSD of the angle, S(omega) = q / ((w0^2 - omega^2)^2 + (2 zeta w0 omega)^2), per
    axis: shape omega.shape + (3,) (rad^2 / (rad/s); Var = (1/2pi) int_-inf^inf S d omega)."""
    om = np.asarray(omega, dtype=float)[..., None]
    w0, z = np.array(spec.w0), np.array(spec.zeta)
    return spec.q / ((w0**2 - om**2) ** 2 + (2.0 * z * w0 * om) ** 2)


def autocovariance(spec: FlexureSpec, lag) -> tuple[np.ndarray, np.ndarray]:
    """Stationary covariance of x(t + lag) with x(t), e^{A |lag|} P_stat for lag >= 0: (angle-angle,
    rate-rate) autocovariances per axis, shape lag.shape + (3,)."""
    lag = np.abs(np.asarray(lag, dtype=float))
    aa = np.zeros(lag.shape + (3,))
    rr = np.zeros(lag.shape + (3,))
    for a, (s, w, z) in enumerate(zip(spec.sigma, spec.w0, spec.zeta)):
        A = _system(w, z)
        P = np.diag([s**2, (s * w) ** 2])
        for i, t in np.ndenumerate(lag):
            C = scipy.linalg.expm(A * t) @ P
            aa[i + (a,)] = C[0, 0]
            rr[i + (a,)] = C[1, 1]
    return aa, rr


def flexure_model(spec: FlexureSpec, dt: float) -> dict:
    """Values of kernels/flexure.py FlexureModel for strapdown updates of dt: knot_every = T / dt
    (an integer, else ValueError), knot_dt = T, and the per-axis entries of Phi, L_d, L_stat as (3,)
    arrays (kernels/flexure.py model_struct fills the struct)."""
    d = discretize(spec)
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"flexure dt: must be > 0 s, got {dt}")
    every = round(d.T / dt)
    if every < 1 or abs(every * dt - d.T) > 1e-9 * d.T:
        raise ValueError(
            f"flexure knot_interval: {d.T} s must be a whole number of updates of {dt} s"
        )
    return {
        "on": int(any(s > 0.0 for s in spec.sigma)),
        "knot_every": int(every),
        "knot_dt": d.T,
        "phi00": d.phi[:, 0, 0].copy(),
        "phi01": d.phi[:, 0, 1].copy(),
        "phi10": d.phi[:, 1, 0].copy(),
        "phi11": d.phi[:, 1, 1].copy(),
        "l00": d.l_drive[:, 0, 0].copy(),
        "l10": d.l_drive[:, 1, 0].copy(),
        "l11": d.l_drive[:, 1, 1].copy(),
        "s_angle": d.l_stat[:, 0, 0].copy(),
        "s_rate": d.l_stat[:, 1, 1].copy(),
    }


def _stream_normals(seed: int, units: np.ndarray, step: int, name: str):
    """(z0, z1), each [unit, axis]: normal_pair of draw a of the stream for axis a."""
    words = np.array([streams.word(name, a) for a in range(3)], dtype=np.uint32)
    return philox.normal_pair(seed, units[:, None], step, words[None, :])


def knots(spec: FlexureSpec, seed: int, units, n_knots: int) -> tuple[np.ndarray, np.ndarray]:
    """Knot angles and rates, each [unit, knot, axis] (knots 0 .. n_knots - 1), as the kernel draws
    them (module docstring)."""
    d = discretize(spec)
    units = np.asarray(units, dtype=np.int64).reshape(-1)
    n_knots = int(n_knots)
    theta = np.zeros((len(units), n_knots, 3))
    rate = np.zeros((len(units), n_knots, 3))
    if n_knots == 0:
        return theta, rate
    p00, p01 = d.phi[:, 0, 0], d.phi[:, 0, 1]
    p10, p11 = d.phi[:, 1, 0], d.phi[:, 1, 1]
    l00, l10, l11 = d.l_drive[:, 0, 0], d.l_drive[:, 1, 0], d.l_drive[:, 1, 1]
    z0, z1 = _stream_normals(seed, units, 0, "flexure_start")
    a = d.l_stat[:, 0, 0] * z0
    r = d.l_stat[:, 1, 1] * z1
    theta[:, 0], rate[:, 0] = a, r
    for k in range(n_knots - 1):
        z0, z1 = _stream_normals(seed, units, k, "flexure_drive")
        a, r = (p00 * a + p01 * r) + l00 * z0, (p10 * a + p11 * r) + (l10 * z0 + l11 * z1)
        theta[:, k + 1], rate[:, k + 1] = a, r
    return theta, rate
