"""Theory vs simulation inside the report: predicted sigma from the linear error model along the
stored truth profile, the chi-square comparison page, and the Allan-deviation page of recorded IMU
streams.

Pure numpy over the stored run (the profile group holds ship 0's truth at a fine interval), so the
report still never touches Warp."""

from __future__ import annotations

import numpy as np

from fleetins.engine.physics.linear_error import CHANNELS, propagate, sensors_from_scenario


def applicable(run) -> str | None:
    """None when the prediction applies to this run, else why not (shown in the report)."""
    sc = run.meta.get("scenario", {})
    sweep = run.meta.get("sweep")
    if sweep is not None:
        return (
            f"the fleet is a sweep of {' + '.join(sweep['keys'])} over {len(sweep['labels'])} "
            "values, so its ships "
            "do not share one model; each value's own linear theory is on the sweep page and in "
            "sweep.csv"
        )
    if "t" not in run.profile:
        return "the run store holds no truth profile"
    if sc.get("filter"):
        return "the ships are aided by a Kalman filter; the free-inertial prediction does not apply (aided pages)"
    if sc.get("damping"):
        return (
            "the INS is damped by the log and / or depth ([damping]); the free-inertial "
            "prediction does not "
            "apply"
        )
    if sc.get("initial_error"):
        return (
            "the INS starts with drawn initial errors; the per-source prediction covers sensor "
            "errors from an "
            "exact start (`fleetins covariance` includes the initial errors)"
        )
    if sc.get("course_sigma", 0) or sc.get("position_sigma", 0):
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
    sensors = sensors_from_scenario(run.meta["scenario"], bool(run.meta.get("perfect_imu")))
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


def theory_page(fig, run, stats=None) -> bool:
    """Monte Carlo sample sigma against the linear theory's sigma with its chi-square band (fleets
    of >= 2)."""
    from .theory import draw_theory_page

    if stats is None or stats.finite_ships < 2:
        return False
    pred = stats.prediction
    if pred is None:
        return False
    channels = [ch for ch in CHANNELS if ch not in stats.held]
    draw_theory_page(
        fig,
        run.t,
        sample_sigma(run, stats),
        pred.sigma_dict(),
        stats.finite_ships,
        channels=channels,
    )
    return True


def allan_page(fig, run, stats=None) -> bool:
    """Allan deviation and white-noise check of the first recorded ship (see
    theory.draw_allan_page)."""
    from .theory import draw_allan_page

    imu = getattr(stats, "imu", None) if stats is not None else None
    if imu is None or imu.analysis is None:
        return False
    draw_allan_page(
        fig,
        imu.streams,
        imu.configured,
        ship=imu.ship,
        analysis=imu.analysis,
        truncated=imu.truncated,
    )
    return True


def full_report(run_dir, out_dir=None, log=None, memory_budget=None, progress=True) -> dict:
    """The product report (`generate.generate_report`): statistics, bounds, linear theory, truth,
    sensor, error budget, Allan and (for the seed scenario) seed-paper pages, PDF and CSV, wherever
    they apply."""
    from .generate import generate_report

    return generate_report(
        run_dir, out_dir, log=log, memory_budget=memory_budget, progress=progress
    )
