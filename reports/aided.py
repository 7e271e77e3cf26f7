"""The statistics of an aided run (a [filter] in the scenario; kernels/estimator.py): is the
filter's covariance the truth?

* consistency: per channel, the fleet's RMS of the true estimation error (navigation error after
  feedback, bias and scale-factor estimates minus the drawn ones) against the RMS of the filter's
  sigma;
* NEES: the fleet-mean normalized estimation error squared (computed in the kernel from the full P)
  against the chi-square 99% band of a consistent filter;
* outages: horizontal position error through each GNSS outage against time since it began, with
  the free-inertial prediction of linear_error.propagate started from the sample covariance of the
  fleet's true filter-state errors at the outage start (independent of the filter's own P) and the
  IMU's white noise and scale factors.

Pure numpy/scipy over the store, channel by channel (ships x epochs at a time); the pages that
draw them: pages/aided.py.
"""

from __future__ import annotations

import numpy as np

from fleetins.engine.physics import philox
from fleetins.engine.physics.channels import SCALE_FACTOR_BLOCKS
from fleetins.engine.physics.constants import EARTH_RATE
from fleetins.engine.physics.draws import draw_outages
from fleetins.engine.physics.earth import earth_model
from fleetins.engine.physics.linear_error import propagate, sensors_from_scenario

from .stored import scenario_of


NAV = ("att_n", "att_e", "att_d", "vel_n", "vel_e", "vel_d", "pos_n", "pos_e", "pos_d")


BIASES = tuple(f"{k}_bias_{a}" for k in ("gyro", "accel") for a in "xyz")


UNITS = {
    **{c: "rad" for c in NAV[:3]},
    **{c: "m/s" for c in NAV[3:6]},
    **{c: "m" for c in NAV[6:]},
    **{c: "rad/s" for c in BIASES[:3]},
    **{c: "m/s^2" for c in BIASES[3:]},
}


def is_aided(run) -> bool:
    return bool(run.meta.get("aided")) and run.sigma is not None


def free_vertical(run) -> bool:
    return run.meta.get("vertical_channel") == "free"


def scale_factor_channels(run) -> tuple[str, ...]:
    """The run's scale-factor state channels ([filter] scale_factor_states), in state order."""
    states = run.meta.get("scale_factor_states") or ()
    return tuple(
        name for b in SCALE_FACTOR_BLOCKS if b in states for name, _ in SCALE_FACTOR_BLOCKS[b]
    )


def filter_dof(run) -> int:
    """States with a variance: 15, or 13 when the vertical channel is replaced by the truth, and the
    scale-factor states."""
    return (15 if free_vertical(run) else 13) + len(scale_factor_channels(run))


def drawn_log_scale(run) -> np.ndarray:
    """Each ship's log / DVL scale-factor error, from the numpy twin of the kernel's draw (domain 7,
    draw 6, counter 0, first normal)."""
    sc = scenario_of(run)
    body = next(a for a in sc.aiding if a.velocity)
    z = philox.normal_pair(
        int(sc.seed), np.arange(run.ships), 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
    )[0]
    return body.scale_factor_sigma * z


def drawn_log_misalignment(run) -> np.ndarray:
    """(ships, 3) each ship's log / DVL misalignment, from the numpy twin of the kernel's draws
    (domain 7, draws 6 (second normal) and 7, counter 0)."""
    sc = scenario_of(run)
    body = next(a for a in sc.aiding if a.velocity)
    ships = np.arange(run.ships)
    stream = philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
    e1, e2 = (
        philox.normal_pair(int(sc.seed), ships, 0, stream),
        philox.normal_pair(int(sc.seed), ships, 0, stream + 1),
    )
    return body.misalignment_sigma * np.stack([e1[1], e2[0], e2[1]], axis=1)


def estimation_error(run, ch: str) -> np.ndarray:
    """(ships, epochs) true estimation error of one filter channel."""
    if ch == "log_scale":
        return np.asarray(run.estimate[ch][...], float) - drawn_log_scale(run)[:, None]
    if ch.startswith("log_misalignment_"):
        true = drawn_log_misalignment(run)[:, "xyz".index(ch[-1])]
        return np.asarray(run.estimate[ch][...], float) - true[:, None]
    if ch in BIASES or ch in scale_factor_channels(run):
        kind, axis = ch.rsplit("_", 1)
        true = np.asarray(run.sensors[kind][:, "xyz".index(axis)], float)
        return np.asarray(run.estimate[ch][...], float) - true[:, None]
    return np.asarray(run.error[ch][...], float)


def channel_statistics(run) -> dict:
    """{channel: (rms true error per epoch, rms filter sigma per epoch)} over the finite ships."""
    out = {}
    channels = [
        c
        for c in NAV + BIASES + scale_factor_channels(run)
        if free_vertical(run) or c not in ("vel_d", "pos_d")
    ]
    for ch in channels:
        err = estimation_error(run, ch)
        sig = np.asarray(run.sigma[ch][...], float)
        ok = np.all(np.isfinite(err), axis=1) & np.all(np.isfinite(sig), axis=1)
        out[ch] = (np.sqrt(np.mean(err[ok] ** 2, axis=0)), np.sqrt(np.mean(sig[ok] ** 2, axis=0)))
    return out


def nees_statistics(run, level: float = 0.99) -> dict:
    from scipy.stats import chi2

    nees = np.asarray(run.consistency["nees"][...], float)
    ok = np.all(np.isfinite(nees), axis=1)
    n, dof = int(ok.sum()), filter_dof(run)
    tail = 0.5 * (1.0 - level)
    mean = nees[ok].mean(axis=0) if n else np.full(nees.shape[1], np.nan)
    lo, hi = (
        (chi2.ppf(tail, n * dof) / n, chi2.ppf(1.0 - tail, n * dof) / n) if n else (np.nan, np.nan)
    )
    inside = (mean >= lo) & (mean <= hi)
    return {
        "mean": mean,
        "lo": lo,
        "hi": hi,
        "dof": dof,
        "ships": n,
        "inside": float(inside[1:].mean()) if mean.size > 1 else float(inside.mean()),
        "not_pd": int((~ok).sum()),
    }


def outages(run) -> list[dict]:
    """The GNSS outages the navigation spends free-inertial, each {"start", "stop": its envelope
    (s), "starts", "stops": each ship's own window (ships,)}: a fixed window is every ship's, a
    drawn one (start_within, duration_within) each ship's draw (engine/physics/draws.py draw_outages
    from the stored scenario's seed, global ship ids 0..ships-1). One that a log or DVL aids in part
    is left out (the free-inertial prediction does not apply to it)."""
    sc = scenario_of(run)
    velocity_aided = [(a.start, a.stop) for a in sc.aiding if a.velocity]
    out = []
    for source in sc.aiding:
        windows = source.outages
        if not windows:
            continue
        starts, stops = draw_outages(int(sc.seed), np.arange(run.ships), windows)
        for o, w in enumerate(windows):
            start, stop = w.start, w.stop
            if not any(a0 < stop and a1 >= start for a0, a1 in velocity_aided):
                out.append({"start": start, "stop": stop, "starts": starts[o], "stops": stops[o]})
    return out


def _per_ship(arr, k: np.ndarray, n: int = 1) -> np.ndarray:
    """(ships, n) values of a stored (ships, epochs) array at epochs k[s] .. k[s] + n - 1 of each
    ship s."""
    k = np.asarray(k, dtype=np.int64)
    k_min = int(k.min())
    block = np.asarray(arr[:, k_min : int(k.max()) + n], float)
    return block[np.arange(len(k))[:, None], (k - k_min)[:, None] + np.arange(n)[None, :]]


def state_errors_at(run, k, lat: float, h: float) -> np.ndarray:
    """(ships, 15) true errors of the filter states at epoch k (one for all ships, or each ship's
    own), in the states of linear_error (dL, dlam, dh)."""
    k = np.broadcast_to(np.asarray(k, dtype=np.int64), (run.ships,))
    e = earth_model(np.asarray([lat]), np.asarray([h]))
    at = lambda arr: _per_ship(arr, k)[:, 0]  # noqa: E731
    cols = [at(run.error[c]) for c in NAV[:6]]
    cols += [
        at(run.error["pos_n"]) / (e["R_M"][0] + h),
        at(run.error["pos_e"]) / ((e["R_N"][0] + h) * np.cos(lat)),
        -at(run.error["pos_d"]),
    ]
    for ch in BIASES:  # residual bias = drawn bias - estimate
        kind, axis = ch.rsplit("_", 1)
        cols.append(
            np.asarray(run.sensors[kind][:, "xyz".index(axis)], float) - at(run.estimate[ch])
        )
    return np.stack(cols, axis=1)


def outage_prediction(run, window: dict) -> dict | None:
    """Through one outage, each ship from its own start (`outages`): time since it began, fleet RMS
    and median (CEP) horizontal error over the part every ship spends in it, and the free-inertial
    prediction's RMS horizontal sigma (and CEP ~ 0.589 (sigma_n + sigma_e), the usual
    approximation), started from the sample covariance of the ships' true filter-state errors each
    at its own start, along the truth profile from the median start (the motion differs little
    between starts on a steady course)."""
    prof = {k: np.asarray(run.profile[k]) for k in run.profile}
    if "t" not in prof or run.ships < 3:
        return None
    t = run.t
    k0 = np.searchsorted(t, np.asarray(window["starts"], float) - 1e-9)
    k1 = np.searchsorted(
        t, np.asarray(window["stops"], float) - 1e-9
    )  # the fix at the outage end is excluded
    n = int((k1 - k0).min())
    if n < 2:
        return None
    k_mid = int(np.median(k0))
    dt_prof = float(prof["t"][1] - prof["t"][0])
    i0 = int(round(t[k_mid] / dt_prof))
    sub = {k: v[i0:] for k, v in prof.items()}
    sub["t"] = sub["t"] - sub["t"][0]
    E = state_errors_at(run, k0, float(sub["lat"][0]), float(sub["h"][0]))
    E = E[np.all(np.isfinite(E), axis=1)]
    P0 = np.cov(E, rowvar=False)
    sensors = sensors_from_scenario(scenario_of(run).raw, bool(run.meta.get("perfect_imu")))
    for s in ("gyro", "accel"):
        sensors[f"{s}_bias"] = np.zeros(3)
        sensors[f"{s}_bias_sigma"] = np.zeros(3)
    since = t[k_mid : k_mid + n] - t[k_mid]
    idx = np.rint(since / dt_prof).astype(int)
    pred = propagate(
        sub,
        sensors,
        vertical_channel=run.meta.get("vertical_channel", "truth"),
        output_index=idx,
        initial_cov=P0,
    )
    horiz = np.hypot(_per_ship(run.error["pos_n"], k0, n), _per_ship(run.error["pos_e"], k0, n))
    sn, se = pred["sigma"]["pos_n"], pred["sigma"]["pos_e"]
    return {
        "t": since,
        "rms": np.sqrt(np.mean(horiz**2, axis=0)),
        "cep": np.median(horiz, axis=0),
        "pred_rms": np.hypot(sn, se),
        "pred_cep": 0.589 * (sn + se),
    }


def alignment_limits(run) -> dict | None:
    """Per ship: the true attitude errors at the end of the fine alignment and the steady state of
    the phi-angle error model at rest with the drawn biases in NED (mean heading course + yaw_mean,
    level): phi_N = nabla_E / g, phi_E = -nabla_N / g, phi_D = eps_E / (W cos L) - tan L nabla_E /
    g."""
    sc = scenario_of(run)
    if sc.alignment is None or sc.motion is None:
        return None
    k = int(np.searchsorted(run.t, sc.alignment.duration - 1e-9))
    if k >= run.epochs:
        return None
    psi = sc.motion.course + sc.motion.yaw_mean
    lat = sc.motion.latitude
    Rz = np.array(
        [[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]]
    )
    eps_n = np.asarray(run.sensors["gyro_bias"], float) @ Rz.T
    nabla_n = np.asarray(run.sensors["accel_bias"], float) @ Rz.T
    g = float(earth_model(np.asarray(lat), np.asarray(sc.motion.height))["gamma"])
    limits = {
        "att_n": nabla_n[:, 1] / g,
        "att_e": -nabla_n[:, 0] / g,
        "att_d": eps_n[:, 1] / (EARTH_RATE * np.cos(lat)) - np.tan(lat) * nabla_n[:, 1] / g,
    }
    return {
        "t": float(run.t[k]),
        "limits": limits,
        "errors": {ch: np.asarray(run.error[ch][:, k], float) for ch in limits},
    }
