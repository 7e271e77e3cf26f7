"""WGS-84 Earth model in numpy: the host twin of `kernels/earth.py`, with the derivatives the error
model needs."""

from __future__ import annotations

import numpy as np

from .constants import GAMMA_E, GRAVITY_M, SOMIGLIANA_K, WGS84_A, WGS84_E2, WGS84_F


def earth_model(lat, h) -> dict:
    """WGS-84 radii, normal gravity and their derivatives: R_M, R_N, dR_M/dL, dR_N/dL, gamma,
    dgamma/dL, dgamma/dh."""
    lat, h = np.asarray(lat, float), np.asarray(h, float)
    s, c = np.sin(lat), np.cos(lat)
    den = 1.0 - WGS84_E2 * s * s
    a, e2, f = WGS84_A, WGS84_E2, WGS84_F
    gamma0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s * s) / np.sqrt(den)
    dgamma0 = GAMMA_E * (
        2.0 * SOMIGLIANA_K * s * c / np.sqrt(den)
        + (1.0 + SOMIGLIANA_K * s * s) * e2 * s * c / den**1.5
    )
    height = 1.0 - 2.0 * h / a * (1.0 + f + GRAVITY_M - 2.0 * f * s * s) + 3.0 * h * h / a**2
    return {
        "R_M": a * (1.0 - e2) / den**1.5,
        "R_N": a / np.sqrt(den),
        "dR_M": 3.0 * a * (1.0 - e2) * e2 * s * c / den**2.5,
        "dR_N": a * e2 * s * c / den**1.5,
        "gamma": gamma0 * height,
        "dgamma_dL": dgamma0 * height + gamma0 * 8.0 * f * h * s * c / a,
        "dgamma_dh": gamma0 * (-2.0 / a * (1.0 + f + GRAVITY_M - 2.0 * f * s * s) + 6.0 * h / a**2),
    }
