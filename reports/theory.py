"""Monte Carlo against linear theory: chi-square bands for the fleet sample sigma.

If the n ships' errors in a channel are N(mu, sigma^2) at an epoch, the sample std s (ddof=1) obeys
s^2 (n-1)/sigma^2 ~ chi2(n-1); the band [lo, hi] holds s with probability `level` when the theory is
right. The page that draws it: pages/theory.py."""

from __future__ import annotations

import numpy as np

__all__ = ["chi2_band", "compare"]


def chi2_band(n_ships: int, sigma_pred: np.ndarray, level: float = 0.99):
    """(lo, hi): central `level` interval of the sample std of n_ships draws with true std
    sigma_pred."""
    from scipy.special import (
        chdtri,
    )  # inverse survival function of chi-square (scipy.stats is slow to import)

    if n_ships < 2:
        raise ValueError("a sample std needs at least 2 ships")
    dof = n_ships - 1
    tail = 0.5 * (1.0 - level)
    sigma = np.asarray(sigma_pred, float)
    lo = sigma * np.sqrt(chdtri(dof, 1.0 - tail) / dof)
    hi = sigma * np.sqrt(chdtri(dof, tail) / dof)
    return lo, hi


def compare(
    sample_sigma: dict, sigma_pred: dict, n_ships: int, level: float = 0.99, *, t=None
) -> dict:
    """Per channel in both dicts: fraction of epochs (pred > 0, and t > 0 if t is given) whose
    sample sigma lies in the band, the number of such epochs, the final-epoch ratio sample/pred and
    whether the final epoch is inside. A channel predicted exactly 0 (e.g. vel_d with the truth
    vertical channel) is inside only where the sample is 0."""
    out = {}
    for ch in (c for c in sample_sigma if c in sigma_pred):
        s, p = np.asarray(sample_sigma[ch], float), np.asarray(sigma_pred[ch], float)
        lo, hi = chi2_band(n_ships, p, level)
        inside = (s >= lo) & (s <= hi)
        valid = p > 0
        if t is not None:
            valid &= np.asarray(t, float) > 0
        count = int(valid.sum())
        out[ch] = {
            "fraction_inside": float(inside[valid].mean()) if count else float("nan"),
            "epochs": count,
            "final_ratio": float(s[-1] / p[-1]) if p[-1] > 0 else float("nan"),
            "inside_at_final": bool(inside[-1]),
        }
    return out
