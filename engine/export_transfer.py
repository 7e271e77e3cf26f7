"""Export a recorded ship's transfer-alignment data for research tools: what a real
transfer-alignment link carries (the master's messages at the link rate), the slave's increments
at the IMU rate (measured and error-free), and the truth the filter is judged against (the
constant misalignment, the dynamic flexure angle and rate at every update), as CSV or NPZ, every
column named with its unit and described in the side JSON.

Files for `--out F.csv`:
    F.csv          one row per slave sub-sample k = 1 .. 2*steps: t_s (end of the sub-interval),
                   measured dtheta_{x,y,z}_rad, dv_{x,y,z}_m_s, then the error-free
                   dtheta_true_*, dv_true_* (slave axes)
    F.link.csv     one row per master message: t_s, then engine/store.py TRANSFER_LINK_COLUMNS
                   (message 0 at t = 0 is the start message the slave INS starts from; then one
                   message every link interval)
    F.flexure.csv  one row per update end: t_s, flexure_angle_{x,y,z}_rad, flexure_rate_*_rad_s
                   (the true dynamic deck flexure, slave axes)
    F.csv.json     the columns and units, the frames, the slave's lever arm and the true constant
                   misalignment, and how to replay the filter on these files
`--out F.npz`: the same arrays in one archive (t, dtheta, dv, dtheta_true, dv_true, link_t, link,
flexure_t, flexure_angle, flexure_rate, dt), plus F.npz.json.

The replay: engine/transfer.py `replay_transfer(scenario, slave, link[None], dtheta[None],
dv[None])` runs the same filter on the data and returns its estimates and sigmas; on a run's own
export it gives the stored filter channels bit for bit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .export import COLUMNS, _NpzWriter, _write_csv
from .store import (
    IMU_ARRAYS,
    TRANSFER_LINK_COLUMNS,
    StoreError,
    atomic_file,
    check_outside_run_tree,
    load_run,
)

LINK_COLUMNS = ("t_s", *TRANSFER_LINK_COLUMNS)
FLEXURE_COLUMNS = (
    "t_s",
    *(f"flexure_angle_{a}_rad" for a in "xyz"),
    *(f"flexure_rate_{a}_rad_s" for a in "xyz"),
)


def export_transfer(run_dir, ship: int, slave: str, out) -> list[Path]:
    """Write the transfer export of one recorded ship and slave; returns the paths (the JSON
    last)."""
    out = Path(out)
    if out.suffix not in (".csv", ".npz"):
        raise StoreError(f"{out}: --out must end in .csv or .npz")
    if out.is_dir():
        raise StoreError(f"{out}: --out is a directory")
    for path in (out, out.parent):
        check_outside_run_tree(path)
    run = load_run(run_dir)
    if not run.meta.get("transfer"):
        raise StoreError(f"{run_dir}: not a transfer-alignment run (no [transfer] slaves)")
    if not run.meta.get("transfer_link_every") or "transfer/link/message" not in run.root:
        raise StoreError(
            f"{run_dir}: no recorded transfer data; re-run with --record-imu {ship} (same seed: "
            "the ship's numbers are the same)"
        )
    d = run.transfer_data(slave, ship)
    dt = float(run.meta["dt"])
    every = int(run.meta["transfer_link_every"])
    n = d["dtheta"].shape[0]
    t = np.arange(1, n + 1) * 0.5 * dt
    link_t = np.arange(d["link"].shape[0]) * every * dt
    flex_t = np.arange(1, d["flexure_angle"].shape[0] + 1) * dt
    inc = np.column_stack([t] + [d[name] for name, _ in IMU_ARRAYS])
    out.parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if out.suffix == ".npz":
        arrays = {
            "t": t,
            **{name: d[name] for name, _ in IMU_ARRAYS},
            "link_t": link_t,
            "link": d["link"],
            "flexure_t": flex_t,
            "flexure_angle": d["flexure_angle"],
            "flexure_rate": d["flexure_rate"],
            "dt": np.float64(dt),
        }
        with atomic_file(out, "wb") as f:
            npz = _NpzWriter(f)
            for name, value in arrays.items():
                npz.array(name, np.shape(value), [value])
            npz.close()
        written.append(out)
        files = {"arrays": list(arrays), "link_columns": list(TRANSFER_LINK_COLUMNS)}
    else:
        link_path = out.with_name(out.stem + ".link.csv")
        flex_path = out.with_name(out.stem + ".flexure.csv")
        _write_csv(out, COLUMNS, [inc])
        _write_csv(link_path, LINK_COLUMNS, [np.column_stack([link_t, d["link"]])])
        _write_csv(
            flex_path,
            FLEXURE_COLUMNS,
            [np.column_stack([flex_t, d["flexure_angle"], d["flexure_rate"]])],
        )
        written += [out, link_path, flex_path]
        files = {
            out.name: list(COLUMNS),
            link_path.name: list(LINK_COLUMNS),
            flex_path.name: list(FLEXURE_COLUMNS),
        }
    info = _describe(run, ship, slave, files, every)
    side = out.parent / (out.name + ".json")
    with atomic_file(side, "w") as f:
        f.write(json.dumps(info, indent=2, sort_keys=True) + "\n")
    return written + [side]


def _describe(run, ship: int, slave: str, files: dict, every: int) -> dict:
    from .runner import scenario_for

    sc = scenario_for(run.meta)
    spec = next(s for s in sc.transfer.slaves if s.name == slave)
    mis = [float(run.read(f"transfer/{slave}/truth/mis_{a}", (ship, 0))) for a in "xyz"]
    return {
        "ship": ship,
        "slave": slave,
        "dt": sc.dt,
        "sub_interval": 0.5 * sc.dt,
        "link_interval": sc.transfer.interval,
        "link_every_updates": every,
        "files": files,
        "frames": {
            "slave": "the slave's axes: the ship's FRD body axes turned by C_s^b = C(mu) "
            "C(theta_static) R(theta(t)) (rotation vectors)",
            "navigation": "NED (the master's messages)",
            "quaternion": "q_x, q_y, q_z, q_w: Hamilton, body to NED (C_b^n of the master)",
        },
        "units": {
            "t_s": "s (increments: end of each sub-interval; link: the message time; flexure: "
            "end of each update)",
            "*_rad": "rad",
            "*_m_s": "m/s",
            "*_rad_s": "rad/s",
            "h_m": "m above the WGS-84 ellipsoid",
        },
        "increments": "measured = with the slave's sensor errors; true = error-free integrals of "
        "the slave point's body rate and specific force over each sub-interval",
        "link": "the master's solution as sent (matching: "
        f"{sc.transfer.matching}; master: {sc.transfer.master}), with the link's white noise; "
        "message 0 is the noise-free start the slave INS starts from",
        "lever_arm_m": list(spec.lever_arm),
        "arm_factor": spec.arm_factor,
        "true_constant_misalignment_rad": mis,
        "static_flexure_rad": list(spec.static_flexure),
        "flexure": {
            "sigma_rad": list(spec.flexure.sigma),
            "correlation_time_s": list(spec.flexure.correlation_time),
            "model": "critically damped second-order Gauss-Markov, beta = 2.146 / tau",
        },
        "seed": run.meta.get("seed"),
        "scenario": run.meta.get("scenario", {}).get("name"),
        "replay": "fleetins.engine.transfer.replay_transfer(scenario, slave, link[None], "
        "dtheta[None], dv[None]) with the run's scenario (fleetins.engine.runner.scenario_for("
        "run.json)): the filter's estimates and sigmas at every output epoch",
    }
