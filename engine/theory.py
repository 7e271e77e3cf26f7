"""`fleetins covariance SCENARIO.toml`: predicted 1-sigma of every error channel from the linear
SINS error model along the scenario's truth trajectory (ship 0's truth profile from the trajectory
kernel)."""

from __future__ import annotations

import csv

import numpy as np

from .fleet import PROFILE_INTERVAL, truth_profile
from .physics.channels import CHANNEL_UNITS, DISPLAY_UNITS
from .physics.linear_error import initial_error_covariance, propagate, sensors_from_scenario
from .scenario import load_scenario
from .store import atomic_file


def predict(sc, ship: int = 0) -> dict:
    prof = truth_profile(sc, PROFILE_INTERVAL, ship=ship)
    t_out = np.arange(sc.epochs) * sc.output_interval
    idx = np.rint(t_out / (prof["t"][1] - prof["t"][0])).astype(int)
    return propagate(
        prof,
        sensors_from_scenario(sc.to_dict()),
        vertical_channel=sc.vertical_channel,
        output_index=idx,
        initial_cov=initial_covariance(sc),
    )


def initial_covariance(sc):
    """P0 of the navigation errors from [initial_error] (None: the INS starts at the truth)."""
    e = sc.initial_error
    if e is None:
        return None
    return initial_error_covariance(e.attitude, e.velocity, e.position, sc.latitude, sc.height)


def covariance_command(path, out=None) -> int:
    sc = load_scenario(path)
    if sc.aided:
        import sys

        print(
            f"note: {sc.path}: filter: the scenario is aided or aligned by a Kalman filter; this "
            "is the "
            "free-inertial prediction from an exact start (or [initial_error]), not the filter's",
            file=sys.stderr,
        )
    if sc.damping is not None:
        import sys

        print(
            f"note: {sc.path}: damping: the scenario's INS is damped ([damping]); this is the "
            "free-inertial "
            "prediction, not the damped loops'",
            file=sys.stderr,
        )
    # a sweep: each value's scenario along the truth of its own first ship
    values = (
        [
            (label, block, ship0)
            for label, block, (ship0, _) in zip(
                sc.sweep.labels, sc.sweep.scenarios, sc.sweep.ranges()
            )
        ]
        if sc.sweep is not None
        else [(None, sc, 0)]
    )
    preds = [(label, block, predict(block, ship0)) for label, block, ship0 in values]
    if out:
        with atomic_file(out, "w") as f:
            w = csv.writer(f)
            chans = list(preds[0][2]["sigma"])
            lead = ["value", "label"] if sc.sweep is not None else []
            w.writerow(
                lead
                + ["t"]
                + [f"{c}_sigma_pred" for c in chans]
                + [f"{c}_mean_pred" for c in chans]
            )
            for i, (label, _, pred) in enumerate(preds):
                first = [i, label] if sc.sweep is not None else []
                for k, t in enumerate(pred["t"]):
                    w.writerow(
                        first
                        + [repr(float(t))]
                        + [repr(float(pred["sigma"][c][k])) for c in chans]
                        + [repr(float(pred["mean"][c][k])) for c in chans]
                    )
        print(out)
    for label, block, pred in preds:
        value = "" if label is None else f", sweep {' + '.join(sc.sweep.keys)} = {label}"
        print(
            f"predicted error at t = {pred['t'][-1]:g} s ({sc.name}{value}, vertical channel "
            f"{block.vertical_channel})"
        )
        print(f"  {'channel':<9}{'unit':>8}{'1-sigma':>14}{'mean':>14}")
        for ch, sig in pred["sigma"].items():
            k, unit = DISPLAY_UNITS[CHANNEL_UNITS[ch]]
            print(f"  {ch:<9}{unit:>8}{sig[-1] * k:>14.5g}{pred['mean'][ch][-1] * k:>14.5g}")
    return 0
