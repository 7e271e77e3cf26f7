"""Host side of the full sensor model (kernels/imu.py): which terms a triad uses, and the exact
discrete coefficients of its stochastic bias states. Pure Python/numpy, shared by the engine and the
linear error model.

Over a sub-interval h a linear Gaussian state x (Gauss-Markov b' = -b/tau + w with stationary sigma,
or random walk b' = w with density K) and its integral I = int x dt satisfy, given x_k,

    x_{k+1} = phi x_k + e1,   I_k = c x_k + e2,   (e1, e2) ~ N(0, S),

    Gauss-Markov (u = h/tau, phi = exp(-u)):  c = tau (1 - phi),
        S11 = sigma^2 (1 - phi^2),  S12 = sigma^2 tau (1 - phi)^2, S22 = 2 sigma^2 tau^2 (u - 2 (1 -
                                    phi) + (1 - phi^2)/2)
    random walk:  phi = 1, c = h,  S11 = K^2 h,  S12 = K^2 h^2 / 2,  S22 = K^2 h^3 / 3.

(From the noise parts e1 = int_0^h e^{-(h-s)/tau} q dW(s), e2 = int_0^h tau (1 - e^{-(h-s)/tau}) q
dW(s) with q^2 = 2 sigma^2 / tau, by the Ito isometry.) The kernels draw (e1, e2) = L (z1, z2) with
L = [[s11, 0], [s21, s22]] the Cholesky factor of S. For h << tau, S22 is a difference of nearly
equal terms (it is ~ 2/3 sigma^2 h^3 / tau): it is evaluated with 40 significant digits (`decimal`),
then rounded once to float64."""

from __future__ import annotations

import decimal
from typing import NamedTuple

import numpy as np

_DIGITS = 40


class ProcessCoefficients(NamedTuple):
    """Per axis (3,) arrays: x_{k+1} = phi x_k + s11 z1, integral = c x_k + s21 z1 + s22 z2."""

    phi: np.ndarray
    c: np.ndarray
    s11: np.ndarray
    s21: np.ndarray
    s22: np.ndarray


def _gm_axis(sigma: float, tau: float, h: float) -> tuple[float, ...]:
    if sigma == 0.0:
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    D = decimal.Decimal
    with decimal.localcontext() as ctx:
        ctx.prec = _DIGITS
        s2, t, hh = D(sigma) ** 2, D(tau), D(h)
        u = hh / t
        phi = (-u).exp()
        one_m = 1 - phi
        S11 = s2 * (1 - phi * phi)
        S12 = s2 * t * one_m * one_m
        S22 = 2 * s2 * t * t * (u - 2 * one_m + (1 - phi * phi) / 2)
        s11 = S11.sqrt()
        s21 = S12 / s11
        s22 = (S22 - s21 * s21).sqrt()
        return tuple(float(v) for v in (phi, t * one_m, s11, s21, s22))


def gauss_markov_coefficients(sigma, tau, h: float) -> ProcessCoefficients:
    """First-order Gauss-Markov bias of stationary 1-sigma `sigma` and correlation time `tau` (per
    axis) over h."""
    rows = [
        _gm_axis(float(s), float(t), float(h))
        for s, t in zip(np.broadcast_to(sigma, 3), np.broadcast_to(tau, 3))
    ]
    return ProcessCoefficients(*(np.array(col) for col in zip(*rows)))


def random_walk_coefficients(density, h: float) -> ProcessCoefficients:
    """Random walk of density K (rad/s/sqrt(s) or m/s^2/sqrt(s), per axis) over h."""
    K = np.broadcast_to(np.asarray(density, float), 3).copy()
    h = float(h)
    return ProcessCoefficients(
        np.ones(3), np.full(3, h), K * np.sqrt(h), K * h**1.5 / 2.0, K * h**1.5 / np.sqrt(12.0)
    )


def _nonzero(*values) -> bool:
    return any(np.any(np.asarray(v, float) != 0.0) for v in values)


def active_terms(spec) -> dict[str, bool]:
    """Which full-model terms a SensorSpec (or its to_dict() summary) uses."""
    get = (
        spec.get
        if isinstance(spec, dict)
        else lambda name, default=None: getattr(spec, name, default)
    )
    zero3, zero33 = np.zeros(3), np.zeros((3, 3))
    return {
        "gauss_markov": _nonzero(get("bias_instability", zero3)),
        "random_walk": _nonzero(get("random_walk", zero3)),
        "asymmetry": _nonzero(
            get("scale_factor_asymmetry", zero3), get("scale_factor_asymmetry_sigma", zero3)
        ),
        "misalignment": _nonzero(get("misalignment", zero33), get("misalignment_sigma", zero33)),
        "g_sensitivity": _nonzero(get("g_sensitivity", zero33), get("g_sensitivity_sigma", zero33)),
        "quantization": _nonzero(get("resolution", zero3)),
    }


def uses_full_model(gyro, accel) -> bool:
    """True when either triad uses a term beyond bias, scale factor and white noise."""
    return any(active_terms(gyro).values()) or any(active_terms(accel).values())
