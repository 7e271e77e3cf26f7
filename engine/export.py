"""Export a recorded ship for other tools: its measured and error-free increments and the truth
trajectory at IMU rate, as CSV, NPZ or the pyins layout, streamed block by block (memory bounded by
the block, not the run).

Files for `--out F.csv` (layout "fleetins"):
    F.csv          one row per sub-sample k = 1 .. 2*steps: t_s (end of the sub-interval), the
                   measured increments dtheta_{x,y,z}_rad, dv_{x,y,z}_m_s, and the error-free ones
                   dtheta_true_*, dv_true_* (FRD body)
    F.truth.csv    the truth at t = 0 and at every `truth_every`-th sub-sample end: t_s, lat_rad,
                   lon_rad, h_m, vel_{n,e,d}_m_s, roll_rad, pitch_rad, heading_rad
    F.csv.json     what the columns mean, units, frames, the initial state and how to replay the
                   increments
`--out F.npz`: the same arrays in one NumPy archive (t, dtheta, dv, dtheta_true, dv_true, truth_t,
and truth: (samples, 9) in the column order of F.truth.csv), plus F.npz.json. Layout "pyins": F.csv
holds `time, theta_x, theta_y, theta_z, dv_x, dv_y, dv_z` (measured increments, rad and m/s) and
F.trajectory.csv `time, lat, lon, alt, VN, VE, VD, roll, pitch, heading` (degrees, m, m/s): the
column names and units of pyins' IMU increments and Trajectory tables.

Values are written with the shortest representation that round-trips float64 (0.003, not
0.0030000000000000001). The truth is recomputed from the stored scenario by the same trajectory
kernel the run used, bit for bit."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from .physics.channels import STATE_CHANNELS
from .store import StoreError, atomic_file, check_outside_run_tree, load_run

LAYOUTS = ("fleetins", "pyins")
CSV_BLOCK = 1 << 16  # sub-samples per written block (CSV, NPZ and the truth)
AXES = ("x", "y", "z")
COLUMNS = (
    "t_s",
    *(f"dtheta_{a}_rad" for a in AXES),
    *(f"dv_{a}_m_s" for a in AXES),
    *(f"dtheta_true_{a}_rad" for a in AXES),
    *(f"dv_true_{a}_m_s" for a in AXES),
)
TRUTH_COLUMNS = (
    "t_s",
    "lat_rad",
    "lon_rad",
    "h_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "roll_rad",
    "pitch_rad",
    "heading_rad",
)
INCREMENT_ARRAYS = ("t", "dtheta", "dv", "dtheta_true", "dv_true")
PYINS_IMU_COLUMNS = ("time", "theta_x", "theta_y", "theta_z", "dv_x", "dv_y", "dv_z")
PYINS_TRAJECTORY_COLUMNS = (
    "time",
    "lat",
    "lon",
    "alt",
    "VN",
    "VE",
    "VD",
    "roll",
    "pitch",
    "heading",
)


def initial_state(run, ship: int) -> dict:
    """Truth at t = 0 of one ship: lat, lon (rad), h (m), vel_n/e/d (m/s), roll, pitch, heading
    (rad)."""
    return {ch: float(run.read(f"truth/{ch}", (ship, 0))) for ch in STATE_CHANNELS}


def _csv_rows(block: np.ndarray) -> str:
    return "".join(",".join(map(repr, row)) + "\n" for row in block.tolist())


def _increment_blocks(run, ship: int):
    """(t, measured dtheta, dv, true dtheta, dv) per block of sub-samples."""
    n = int(run.root["imu/dtheta"].shape[1])
    hs = 0.5 * float(run.meta["dt"])
    for k0 in range(0, n, CSV_BLOCK):
        k1 = min(n, k0 + CSV_BLOCK)
        measured, true = (
            run.imu(ship, samples=slice(k0, k1)),
            run.imu(ship, true=True, samples=slice(k0, k1)),
        )
        yield (np.arange(k0 + 1, k1 + 1) * hs, *measured, *true)


def _truth_blocks(run, ship: int, every: int):
    from .fleet import truth_blocks
    from .runner import scenario_for

    for b in truth_blocks(scenario_for(run.meta), ship, every, block=CSV_BLOCK):
        yield b["t"], np.column_stack([b["lat"], b["lon"], b["h"], b["vel_ned"], b["rpy"]])


def _wrap_degrees(rpy: np.ndarray) -> np.ndarray:
    deg = np.degrees(rpy)
    deg[:, 2] = np.mod(deg[:, 2], 360.0)  # pyins headings in [0, 360)
    return deg


def _write_csv(path: Path, header, blocks) -> int:
    rows = 0
    with atomic_file(path, "w") as f:
        f.write(",".join(header) + "\n")
        for block in blocks:
            f.write(_csv_rows(block))
            rows += len(block)
    return rows


class _NpzWriter:
    """An .npz archive written array by array and block by block (no array is held whole in
    memory)."""

    def __init__(self, f):
        self.zip = zipfile.ZipFile(f, mode="w", compression=zipfile.ZIP_STORED, allowZip64=True)

    def array(self, name: str, shape: tuple, blocks) -> None:
        with self.zip.open(f"{name}.npy", mode="w", force_zip64=True) as out:
            np.lib.format.write_array_header_1_0(
                out, {"descr": "<f8", "fortran_order": False, "shape": shape}
            )
            for block in blocks:
                out.write(np.ascontiguousarray(block, dtype="<f8").tobytes())

    def close(self) -> None:
        self.zip.close()


def export_imu(
    run_dir, ship: int, out, *, truth_every: int = 1, layout: str = "fleetins"
) -> list[Path]:
    """Write the export files of one recorded ship; returns their paths (the JSON description
    last)."""
    out = Path(out)
    if out.suffix not in (".csv", ".npz"):
        raise StoreError(f"{out}: --out must end in .csv or .npz")
    if layout not in LAYOUTS:
        raise StoreError(f"--layout {layout}: expected one of {', '.join(LAYOUTS)}")
    if layout == "pyins" and out.suffix != ".csv":
        raise StoreError(f"{out}: the pyins layout is CSV (--out FILE.csv)")
    if out.is_dir():
        raise StoreError(f"{out}: --out is a directory")
    for path in (out, out.parent):  # its side files go beside it
        check_outside_run_tree(path)
    if int(truth_every) < 1:
        raise StoreError(
            f"--truth-every {truth_every}: must be >= 1 (sub-samples between truth rows)"
        )
    run = load_run(run_dir)
    if ship not in run.recorded_ships:
        recorded = ",".join(map(str, run.recorded_ships)) or "none"
        raise StoreError(
            f"{run_dir}: ship {ship} was not recorded (recorded: {recorded}); re-run the scenario "
            f"with --record-imu {ship} (same seed: the ship's numbers are the same)"
        )
    dt = float(run.meta["dt"])
    n = int(run.root["imu/dtheta"].shape[1])
    n_truth = n // truth_every + 1
    init = initial_state(run, ship)
    out.parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if out.suffix == ".npz":
        with atomic_file(out, "wb") as f:
            npz = _NpzWriter(f)
            for j, name in enumerate(INCREMENT_ARRAYS):
                npz.array(
                    name,
                    (n,) if name == "t" else (n, 3),
                    (b[j] for b in _increment_blocks(run, ship)),
                )
            # the times are known; the truth itself is computed once, all nine channels a row
            npz.array("truth_t", (n_truth,), [np.arange(n_truth) * (truth_every * 0.5 * dt)])
            npz.array(
                "truth",
                (n_truth, len(STATE_CHANNELS)),
                (v for _, v in _truth_blocks(run, ship, truth_every)),
            )
            npz.array("dt", (), [np.float64(dt)])
            npz.close()
        written.append(out)
        files = {
            "arrays": [*INCREMENT_ARRAYS, "truth_t", "truth", "dt"],
            "truth_columns": list(STATE_CHANNELS),
        }
    elif layout == "pyins":
        traj = out.with_name(out.stem + ".trajectory.csv")
        _write_csv(
            out,
            PYINS_IMU_COLUMNS,
            (np.column_stack([t, th, v]) for t, th, v, _, _ in _increment_blocks(run, ship)),
        )
        _write_csv(
            traj,
            PYINS_TRAJECTORY_COLUMNS,
            (
                np.column_stack([t, np.degrees(s[:, :2]), s[:, 2:6], _wrap_degrees(s[:, 6:9])])
                for t, s in _truth_blocks(run, ship, truth_every)
            ),
        )
        written += [out, traj]
        files = {out.name: list(PYINS_IMU_COLUMNS), traj.name: list(PYINS_TRAJECTORY_COLUMNS)}
    else:
        truth = out.with_name(out.stem + ".truth.csv")
        _write_csv(out, COLUMNS, (np.column_stack(b) for b in _increment_blocks(run, ship)))
        _write_csv(
            truth,
            TRUTH_COLUMNS,
            (np.column_stack([t, s]) for t, s in _truth_blocks(run, ship, truth_every)),
        )
        written += [out, truth]
        files = {out.name: list(COLUMNS), truth.name: list(TRUTH_COLUMNS)}
    info = describe(run, ship, layout, truth_every, n, n_truth, init, files)
    side = out.parent / (out.name + ".json")
    with atomic_file(side, "w") as f:
        f.write(json.dumps(info, indent=2, sort_keys=True) + "\n")
    return written + [side]


def describe(run, ship, layout, truth_every, n, n_truth, init, files) -> dict:
    dt = float(run.meta["dt"])
    pyins = layout == "pyins"
    own = run.meta  # a sweep: the algorithm and vertical channel of the ship's own value
    sweep = run.meta.get("sweep")
    if sweep is not None:
        own = sweep["scenarios"][int(ship) // int(sweep["ships_per_value"])]
    extra = (
        {}
        if sweep is None
        else {
            "sweep_value": sweep["labels"][int(ship) // int(sweep["ships_per_value"])],
            "sweep_keys": sweep["keys"],
        }
    )
    return {
        "ship": ship,
        "dt": dt,
        "sub_interval": 0.5 * dt,
        "sub_samples": n,
        "truth_every": truth_every,
        "truth_samples": n_truth,
        "layout": layout,
        "files": files,
        "frames": {
            "body": "FRD (x bow, y starboard, z down)",
            "navigation": "NED",
            "euler": "ZYX: C_b^n = Rz(heading) Ry(pitch) Rx(roll)",
        },
        "units": (
            {
                "time": "s (end of each sub-interval)",
                "theta": "rad",
                "dv": "m/s",
                "lat/lon": "deg",
                "alt": "m",
                "VN/VE/VD": "m/s",
                "roll/pitch/heading": "deg, heading in [0, 360)",
            }
            if pyins
            else {
                "t_s": "s (end of each sub-interval; truth rows: at that instant)",
                "*_rad": "rad",
                "*_m_s": "m/s",
                "h_m": "m above the WGS-84 ellipsoid",
            }
        ),
        "increments": "measured = with this ship's sensor errors; true = error-free integrals of "
        "the truth's body "
        "rate and specific force over each sub-interval",
        "initial_state": init,
        "algorithm": own.get("algorithm"),
        "vertical_channel": own.get("vertical_channel"),
        "seed": run.meta.get("seed"),
        **extra,
        "scenario": run.meta.get("scenario", {}).get("name"),
        "replay": "fleetins.engine.mechanize(dtheta, dv, dt, *initial lat lon h, vel, rpy, "
        "algorithm=..., "
        "vertical=..., decimate=output_every); for vertical 'truth' pass h_ref and vd_ref, the "
        "truth "
        "h and vel_d at the end of every update (truth rows 2, 4, ... with truth_every = 1)",
        "output_every": run.meta.get("output_every"),
    }
