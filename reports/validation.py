"""Theory vs simulation inside the report: predicted sigma from the linear error model along the
stored truth profile and the Monte Carlo sample sigma beside it (their pages:
pages/theory.py).

Pure numpy over the stored run (the profile group holds ship 0's truth at a fine interval), so the
report still never touches Warp."""

from __future__ import annotations

import numpy as np

from fleetins.engine.physics.linear_error import CHANNELS, propagate, sensors_from_scenario

from .stored import scenario_of, sweep_of


def applicable(run) -> str | None:
    """None when the prediction applies to this run, else why not (shown in the report)."""
    sc = scenario_of(run)
    sweep = sweep_of(run)
    if sweep is not None:
        return (
            f"the fleet is a sweep of {sweep.keys_text} over {len(sweep.labels)} "
            "values, so its ships "
            "do not share one model; each value's own linear theory is on the sweep page and in "
            "sweep.csv"
        )
    if "t" not in run.profile:
        return "the run store holds no truth profile"
    if sc.filter is not None:
        return (
            "the ships are aided by a Kalman filter; the free-inertial prediction does not apply "
            "(aided pages)"
        )
    if sc.damping is not None:
        return (
            "the INS is damped by the log and / or depth ([damping]); the free-inertial "
            "prediction does not "
            "apply"
        )
    if sc.initial_error is not None:
        return (
            "the INS starts with drawn initial errors; the per-source prediction covers sensor "
            "errors from an "
            "exact start (`fleetins covariance` includes the initial errors)"
        )
    if sc.dispersed:
        return (
            "ships start from dispersed positions or courses; the prediction follows one trajectory"
        )
    # random oscillation phases change the trajectories only by the sway itself: the prediction
    # along ship 0's trajectory holds to the extent that the sway's projection of the sensor errors
    # averages alike
    return None


def profile_index(run, prof: dict | None = None):
    """Indices of the run's epochs in the truth profile, or None if the profile does not sample
    them."""
    prof = prof if prof is not None else {"t": np.asarray(run.profile["t"])}
    t_prof = np.asarray(prof["t"], dtype=np.float64)
    if t_prof.size < 2:
        return None
    dt_prof = float(t_prof[1] - t_prof[0])
    idx = np.rint(run.t / dt_prof).astype(int)
    if idx.max() >= len(t_prof) or not np.allclose(t_prof[idx], run.t, atol=1e-9):
        return None
    return idx


def predicted(run) -> dict | None:
    """Predicted 1-sigma per error channel at the run's epochs (None when not applicable)."""
    if applicable(run) is not None:
        return None
    prof = {k: np.asarray(run.profile[k]) for k in run.profile}
    idx = profile_index(run, prof)
    if idx is None:
        return None
    sensors = sensors_from_scenario(scenario_of(run).raw, bool(run.meta.get("perfect_imu")))
    return propagate(
        prof, sensors, vertical_channel=run.meta.get("vertical_channel", "truth"), output_index=idx
    )


def prediction_columns(prediction) -> dict:
    """epochs.csv columns <ch>_sigma_pred and <ch>_mean_pred (the fixed sensor errors' response)."""
    if prediction is None:
        return {}
    cols = {f"{ch}_sigma_pred": prediction.sigma(ch) for ch in CHANNELS}
    cols.update({f"{ch}_mean_pred": prediction.mean(ch) for ch in CHANNELS})
    return cols


def sigma_columns(run, stats=None) -> dict:
    """epochs.csv columns <ch>_sigma_pred (and <ch>_mean_pred from the fixed sensor errors)."""
    if stats is not None and getattr(stats, "prediction", None) is not None:
        return prediction_columns(stats.prediction)
    pred = predicted(run)
    if pred is None:
        return {}
    cols = {f"{ch}_sigma_pred": pred["sigma"][ch] for ch in CHANNELS}
    cols.update({f"{ch}_mean_pred": pred["mean"][ch] for ch in CHANNELS})
    return cols


def sample_sigma(run, stats=None) -> dict:
    """Monte Carlo sample sigma (ddof=1, finite ships) per channel: the report's statistics when
    given, else read channel by channel (never all channels at once)."""
    if stats is not None:
        return {ch: np.asarray(stats[ch].std) for ch in CHANNELS}
    out = {}
    for ch in CHANNELS:
        e = np.asarray(run.root[f"error/{ch}"][...], dtype=float)
        e = e[np.all(np.isfinite(e), axis=1)]
        out[ch] = e.std(axis=0, ddof=1) if e.shape[0] > 1 else np.zeros(e.shape[1])
    return out
