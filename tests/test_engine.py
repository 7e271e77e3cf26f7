"""Engine-level guarantees of fleet runs: determinism, CPU/CUDA agreement, sensor statistics, the
record/export round trip with replay, and resuming interrupted runs (in-process and after a kill
-9).

Every run here is short (20 s of simulated time or less, a handful of ships) so that the module
stays well inside the default suite's budget on two CPU cores; the one subprocess kill -9 case is
the heaviest."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from fleetins.engine import load_run, mechanize
from fleetins.engine.cli import main
from fleetins.engine.export import COLUMNS, TRUTH_COLUMNS
from conftest import DEVICES
from reference import radii
from fleetins.engine.physics.draws import draw_sensors
from fleetins.engine.runner import (
    RunRequest,
    complete_run,
    create_run,
    run_fleet,
    run_shards,
    scenario_for,
)
from fleetins.engine.scenario import load_scenario, parse_scenario
from fleetins.engine.physics.channels import GROUP_CHANNELS
from fleetins.engine.store import SENSOR_FIELDS, StoreError

REPO = Path(__file__).resolve().parents[1]
CRUISE = REPO / "scenarios" / "cruise-moderate-sea.toml"
RECORD = (
    0,
    4,
)  # recorded ships of the determinism runs: one in the first shard, one in a later one


# -------------------------------------------------------------------------------------------------
# helpers
def store_arrays(run_dir) -> dict[str, np.ndarray]:
    """Every numeric array of a complete run: t, error/truth/nav channels, sensors, recorded
    increments, profile."""
    run = load_run(run_dir)
    out = {"t": np.asarray(run.t)}
    for group, channels in GROUP_CHANNELS.items():
        for ch in channels:
            out[f"{group}/{ch}"] = getattr(run, group)[ch]
    for name in SENSOR_FIELDS:
        out[f"sensors/{name}"] = run.sensors[name]
    for ship in run.recorded_ships:
        dtheta, dv = run.imu(ship)
        out[f"imu/{ship}/dtheta"], out[f"imu/{ship}/dv"] = dtheta, dv
        dtheta, dv = run.imu(ship, true=True)
        out[f"imu/{ship}/dtheta_true"], out[f"imu/{ship}/dv_true"] = dtheta, dv
    for name in run.profile:
        out[f"profile/{name}"] = run.profile[name]
    return out


def assert_bit_identical(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name].shape == b[name].shape, name
        assert np.all(np.isfinite(a[name])), f"{name}: NaN/inf in the store"
        assert np.all(np.isfinite(b[name])), f"{name}: NaN/inf in the store"
        assert np.array_equal(a[name], b[name]), (
            f"{name}: not bit-identical (max |diff| {np.max(np.abs(a[name] - b[name])):.3g})"
        )


def chi2_band(n: int, p: float = 0.999) -> tuple[float, float]:
    """Two-sided band of sample std / sigma for n samples (mean estimated):
    sqrt(chi2(n-1)/(n-1))."""
    lo, hi = stats.chi2.ppf([(1 - p) / 2, (1 + p) / 2], n - 1)
    return math.sqrt(lo / (n - 1)), math.sqrt(hi / (n - 1))


def cruise(**overrides):
    return load_scenario(CRUISE, **{"ships": 6, "duration": 20, **overrides})


def pinned(sc) -> dict:
    return {"ships": sc.ships, "seed": sc.seed, "duration": sc.duration}


def shard_chunks_mtimes(run_dir, ship0: int, ship1: int) -> dict:
    """mtime_ns of every zarr chunk file holding ships [ship0, ship1) (chunked one ship per shard
    row)."""
    root = Path(run_dir) / "data.zarr"
    files = [
        p for group in ("error", "truth", "nav", "sensors") for p in (root / group).glob("*/c/*/*")
    ]
    return {
        str(p): p.stat().st_mtime_ns
        for p in files
        if p.is_file() and ship0 <= int(p.parent.name) < ship1
    }


# ----------------------------------------------------------------------------------- 1. determinism
VARIANTS = {
    # name: run_fleet keyword arguments (the reference is the default plan)
    "repeat": {},
    "epoch_chunk_7": {"epoch_chunk": 7},
    "epoch_chunk_1": {"epoch_chunk": 1},
    "shard_ships_1": {"shard_ships": 1},
    "shard_ships_3": {"shard_ships": 3},
    "shard_ships_all": {"shard_ships": 6},
    "threads_1": {"shard_ships": 1, "threads": 1},
    "threads_2": {"shard_ships": 1, "threads": 2},
    "chunk_7_shard_1_threads_1": {"epoch_chunk": 7, "shard_ships": 1, "threads": 1},
}


@pytest.fixture(scope="module", params=DEVICES)
def det_device(request):
    return request.param


@pytest.fixture(scope="module")
def reference(det_device, tmp_path_factory):
    sc = cruise()
    path = run_fleet(
        sc,
        tmp_path_factory.mktemp("ref") / "run",
        device=det_device,
        record_imu=RECORD,
        progress=False,
    )
    return sc, store_arrays(path)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_same_seed_is_bit_identical_whatever_the_plan(reference, det_device, variant, tmp_path):
    sc, ref = reference
    path = run_fleet(
        sc,
        tmp_path / "run",
        device=det_device,
        record_imu=RECORD,
        progress=False,
        **VARIANTS[variant],
    )
    meta = load_run(path).meta
    if "shard_ships" in VARIANTS[variant]:
        assert meta["shard_ships"] == VARIANTS[variant]["shard_ships"]
    if "epoch_chunk" in VARIANTS[variant]:
        assert meta["epoch_chunk"] == VARIANTS[variant]["epoch_chunk"]
    assert_bit_identical(ref, store_arrays(path))


def test_reference_run_is_sane(reference):
    sc, ref = reference
    assert ref["t"][0] == 0.0 and ref["t"][-1] == 20.0 and len(ref["t"]) == sc.epochs == 21
    for name, a in ref.items():
        assert np.all(np.isfinite(a)), name
    # exact initialisation: zero error at t = 0, non-zero errors later (the IMU has errors)
    for ch in ("pos_n", "pos_e", "vel_n", "vel_e"):
        assert np.all(ref[f"error/{ch}"][:, 0] == 0.0)
        assert np.all(ref[f"error/{ch}"][:, -1] != 0.0)
    # the recorded increments cover the whole run, two sub-samples per update
    assert ref["imu/0/dtheta"].shape == (2 * sc.steps, 3)
    # ships differ from each other (own sensors, own phases)
    assert len({float(x) for x in ref["error/pos_n"][:, -1]}) == sc.ships


def test_different_seeds_differ(reference, det_device, tmp_path):
    sc, ref = reference
    other = store_arrays(
        run_fleet(
            cruise(seed=sc.seed + 1),
            tmp_path / "run",
            device=det_device,
            record_imu=RECORD,
            progress=False,
        )
    )
    for name in (
        "error/pos_n",
        "error/att_d",
        "nav/lat",
        "truth/roll",
        "sensors/gyro_bias",
        "sensors/accel_scale",
        "imu/0/dv",
    ):
        diff = np.abs(other[name] - ref[name])
        assert np.all(np.isfinite(diff))
        # per ship (or per sample), not just somewhere
        assert np.count_nonzero(diff) > 0.9 * diff.size, name
    assert np.array_equal(other["t"], ref["t"])


# ----------------------------------------------------------------------------------- 2. CPU vs CUDA
# Tolerances after 20 s of the cruise scenario (6 ships); the test prints the measured worst
# differences (-s). Not bit-identical: the counter-based Philox words are integer arithmetic and
# identical, but every transcendental (Box-Muller log/sqrt/sin/cos of the noise, the trajectory's
# sin/cos, atan2/asin of the Euler angles) comes from the host libm on the CPU and from CUDA's
# libdevice on the GPU; both are within ~1 ulp but round differently, and nvcc may contract a*b+c
# into FMAs. The ulp-level differences of each increment then accumulate through 10^4 strapdown
# updates (position integrates velocity twice). Sensor constants are drawn on the host:
# bit-identical.
CPU_CUDA_TOLERANCE = {"pos": 1e-6, "h": 1e-6, "vel": 1e-8, "att": 1e-12}


def _channel_kind(name: str) -> str:
    group, ch = name.split("/", 1)
    if group in ("sensors",):
        return "exact"
    if ch in ("pos_n", "pos_e", "pos_d", "h"):
        return "h" if ch == "h" else "pos"
    if ch in ("lat", "lon"):
        return "latlon"
    if ch.startswith("vel"):
        return "vel"
    return "att"


def test_cpu_and_cuda_agree(cuda_device, tmp_path):
    sc = cruise()
    cpu = store_arrays(
        run_fleet(sc, tmp_path / "cpu", device="cpu", record_imu=RECORD, progress=False)
    )
    gpu = store_arrays(
        run_fleet(sc, tmp_path / "gpu", device=cuda_device, record_imu=RECORD, progress=False)
    )
    assert sorted(cpu) == sorted(gpu)
    rm = radii(sc.latitude, 0.0)[0]
    worst = {}
    for name in cpu:
        if name == "t" or name.startswith("imu/") or name.startswith("profile/"):
            continue
        a, b = cpu[name], gpu[name]
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(b)), name
        kind = _channel_kind(name)
        diff = np.abs(a - b)
        if kind == "exact":
            assert np.array_equal(a, b), name
            continue
        if kind == "latlon":
            diff, kind = diff * rm, "pos"  # rad -> m (metres on the meridian; fine for a tolerance)
        if name.split("/")[1] in ("roll", "pitch", "heading"):
            diff = np.minimum(diff, 2 * np.pi - diff)
        worst[name] = float(diff.max())
        assert diff.max() <= CPU_CUDA_TOLERANCE[kind], (
            f"{name}: CPU/CUDA differ by {diff.max():.3g}"
        )
    print("max |cpu - cuda| after 20 s:", json.dumps(worst, indent=1))
    # increments: relative agreement (these feed the strapdown; 1e-12 relative is many ulps but far
    # below noise)
    for name in (n for n in cpu if n.startswith("imu/")):
        scale = np.max(np.abs(cpu[name]), axis=0)
        assert np.all(np.abs(cpu[name] - gpu[name]) <= 1e-12 * scale), name


# ----------------------------------------------------------------------- 3. fleet sensor statistics
SENSOR_TOML = """
[run]
duration = "2 s"
dt = "2 ms"
[fleet]
ships = 5
seed = 918273
[initial]
latitude = "36 deg"
longitude = "120 deg"
[imu.gyro]
bias = ["0.01 deg/h", "-0.02 deg/h", "0 deg/h"]
bias_sigma = ["0.005 deg/h", "0.001 deg/h", "0.02 deg/h"]
scale_factor = ["10 ppm", "0 ppm", "-30 ppm"]
scale_factor_sigma = ["5 ppm", "20 ppm", "1 ppm"]
[imu.accel]
bias = ["100 ug", "0 ug", "-50 ug"]
bias_sigma = ["25 ug", "50 ug", "10 ug"]
scale_factor = ["0 ppm", "200 ppm", "-100 ppm"]
scale_factor_sigma = ["50 ppm", "10 ppm", "100 ppm"]
"""


def _fixed_and_sigma(sc, name):
    spec = sc.gyro if name.startswith("gyro") else sc.accel
    if name.endswith("bias"):
        return np.array(spec.bias), np.array(spec.bias_sigma)
    return np.array(spec.scale_factor), np.array(spec.scale_factor_sigma)


def test_fleet_sensor_constants_have_the_configured_distribution():
    sc = parse_scenario(SENSOR_TOML, "sensors.toml")
    n = 20000
    drawn = draw_sensors(sc, np.arange(n))
    assert sorted(drawn) == sorted(SENSOR_FIELDS)
    lo, hi = chi2_band(n)
    columns = []
    for name in SENSOR_FIELDS:
        values = drawn[name]
        assert values.shape == (n, 3) and values.dtype == np.float64
        fixed, sigma = _fixed_and_sigma(sc, name)
        assert np.all(sigma > 0)
        mean, std = values.mean(axis=0), values.std(axis=0, ddof=1)
        assert np.all(np.abs(mean - fixed) <= 4 * sigma / math.sqrt(n)), (name, mean, fixed)
        assert np.all((lo * sigma <= std) & (std <= hi * sigma)), (name, std / sigma, (lo, hi))
        columns.append((values - fixed) / sigma)
    # 12 standardized columns: axes (and fields) uncorrelated
    r = np.corrcoef(np.concatenate(columns, axis=1).T)
    off = r[~np.eye(12, dtype=bool)]
    assert np.max(np.abs(off)) < 4 / math.sqrt(n), np.max(np.abs(off))
    # keyed by global ship id: a sub-range of the fleet draws the same values
    part = draw_sensors(sc, np.arange(12345, 12350))
    for name in SENSOR_FIELDS:
        assert np.array_equal(part[name], drawn[name][12345:12350])
    # a zero sigma gives the fixed part exactly
    zero = draw_sensors(
        parse_scenario(
            SENSOR_TOML.replace(
                'bias_sigma = ["0.005 deg/h", "0.001 deg/h", "0.02 deg/h"]',
                'bias_sigma = "0 deg/h"',
            ),
            "s.toml",
        ),
        np.arange(10),
    )
    assert np.all(zero["gyro_bias"] == np.array(sc.gyro.bias))


def test_stored_sensors_are_the_drawn_ones(tmp_path):
    sc = parse_scenario(SENSOR_TOML, "sensors.toml")
    run = load_run(run_fleet(sc, tmp_path / "run", device="cpu", shard_ships=2, progress=False))
    expected = draw_sensors(sc, np.arange(sc.ships))
    for name in SENSOR_FIELDS:
        assert np.array_equal(run.sensors[name], expected[name]), name
    assert run.root["sensors/gyro_bias"].attrs["units"] == "rad/s"
    assert run.root["sensors/accel_bias"].attrs["units"] == "m/s^2"


STATIONARY = """
[run]
duration = "20 s"
dt = "2 ms"
[fleet]
ships = 3
seed = 4242
[initial]
latitude = "36 deg"
longitude = "120 deg"
[motion]
[[motion.segment]]
kind = "moored"
duration = "20 s"
[imu.gyro]
{gyro}
[imu.accel]
{accel}
"""
NOISE_ONLY = STATIONARY.format(
    gyro='noise = ["0.002 deg/sqrt(h)", "0.004 deg/sqrt(h)", "0.001 deg/sqrt(h)"]',
    accel='noise = ["20 ug/sqrt(Hz)", "10 ug/sqrt(Hz)", "40 ug/sqrt(Hz)"]',
)
CONSTANTS_ONLY = STATIONARY.format(
    gyro='bias = "0.5 deg/h"\nbias_sigma = "0.1 deg/h"\nscale_factor = "300 '
    'ppm"\nscale_factor_sigma = "100 ppm"',
    accel='bias = "1 mg"\nbias_sigma = "0.5 mg"\nscale_factor = "-500 ppm"\nscale_factor_sigma = '
    '"200 ppm"',
)


def _recorded_pair(text, tmp_path, ships=(0, 1)):
    """Recorded increments of a run and of the same run with a perfect IMU."""
    sc = parse_scenario(text, "stationary.toml")
    real = load_run(
        run_fleet(sc, tmp_path / "real", device="cpu", record_imu=ships, progress=False)
    )
    perfect = load_run(
        run_fleet(
            sc,
            tmp_path / "perfect",
            device="cpu",
            record_imu=ships,
            perfect_imu=True,
            progress=False,
        )
    )
    assert perfect.meta["perfect_imu"] is True
    return sc, real, perfect


def test_white_noise_on_recorded_increments(tmp_path):
    sc, real, perfect = _recorded_pair(NOISE_ONLY, tmp_path)
    h = 0.5 * sc.dt
    sigma_g = np.array(sc.gyro.noise_density) * math.sqrt(h)  # ARW * sqrt(h), rad
    sigma_a = np.array(sc.accel.noise_density) * math.sqrt(h)  # VRW * sqrt(h), m/s
    per_ship = []
    for ship in real.recorded_ships:
        (th, dv), (th0, dv0) = real.imu(ship), perfect.imu(ship)
        assert th.shape == (2 * sc.steps, 3)
        # the perfect run measures exactly the true increments the noisy run recorded beside its
        # measurements
        th_true, dv_true = real.imu(ship, true=True)
        assert np.array_equal(th0, th_true) and np.array_equal(dv0, dv_true)
        noise = np.concatenate(
            [(th - th0) / sigma_g, (dv - dv0) / sigma_a], axis=1
        )  # standardized, 6 columns
        per_ship.append(noise)
        n = noise.shape[0]
        lo, hi = chi2_band(n)
        std = noise.std(axis=0, ddof=1)
        assert np.all((lo <= std) & (std <= hi)), (ship, std, (lo, hi))
        assert np.all(np.abs(noise.mean(axis=0)) <= 4 / math.sqrt(n)), (ship, noise.mean(axis=0))
        lag1 = np.array([np.corrcoef(noise[1:, k], noise[:-1, k])[0, 1] for k in range(6)])
        assert np.all(np.abs(lag1) < 4 / math.sqrt(n)), (ship, lag1)
        # consecutive updates too (lag 2 = same sub-sample of the next update)
        lag2 = np.array([np.corrcoef(noise[2:, k], noise[:-2, k])[0, 1] for k in range(6)])
        assert np.all(np.abs(lag2) < 4 / math.sqrt(n)), (ship, lag2)
        r = np.corrcoef(noise.T)[~np.eye(6, dtype=bool)]
        assert np.max(np.abs(r)) < 4 / math.sqrt(n), ("axes correlated", ship, r)
    # pooled over both ships, and the two ships' noise independent
    pooled = np.concatenate(per_ship)
    lo, hi = chi2_band(len(pooled))
    assert np.all((lo <= pooled.std(axis=0, ddof=1)) & (pooled.std(axis=0, ddof=1) <= hi))
    cross = [np.corrcoef(per_ship[0][:, k], per_ship[1][:, k])[0, 1] for k in range(6)]
    assert np.max(np.abs(cross)) < 4 / math.sqrt(len(per_ship[0])), cross


def test_recorded_increments_apply_the_stored_constants(tmp_path):
    """No noise: measured = (1 + dK)(true + b h) per axis, with the ship's stored bias and scale
    factor."""
    sc, real, perfect = _recorded_pair(CONSTANTS_ONLY, tmp_path, ships=(1, 2))
    h = 0.5 * sc.dt
    for ship in real.recorded_ships:
        (th, dv), (th0, dv0) = real.imu(ship), perfect.imu(ship)
        for meas, true, b, k in (
            (th, th0, "gyro_bias", "gyro_scale"),
            (dv, dv0, "accel_bias", "accel_scale"),
        ):
            bias, scale = real.sensors[b][ship], real.sensors[k][ship]
            model = (1.0 + scale) * (true + bias * h)
            np.testing.assert_allclose(meas, model, rtol=1e-14, atol=1e-14 * np.max(np.abs(true)))
            # and it is distinguishable from another ship's constants
            other = real.sensors[b][0]
            assert not np.allclose(
                meas,
                (1.0 + scale) * (true + other * h),
                rtol=1e-14,
                atol=1e-14 * np.max(np.abs(true)),
            )


# -------------------------------------------------------------------- 4. record / export round trip
REPLAY_TOML = """
[run]
name = "replay-{vertical}"
duration = "20 s"
dt = "2 ms"
output_interval = "1 s"
algorithm = "two-sample"
vertical_channel = "{vertical}"
[fleet]
ships = 3
seed = 77
sway_phase = "random"
[initial]
latitude = "55 deg"
longitude = "5 deg"
height = "12 m"
course = "45 deg"
speed = "8 m/s"
[motion]
velocity_model = "course"
[[motion.segment]]
kind = "turn"
duration = "20 s"
turn = "10 deg"
[oscillation]
roll = [ {{ amplitude = "6 deg", period = "10 s" }} ]
pitch = [ {{ amplitude = "2 deg", period = "7 s" }} ]
yaw = [ {{ amplitude = "1.5 deg", period = "12 s" }} ]
heave = [ {{ amplitude = "1 m", period = "8 s" }} ]
[imu.gyro]
bias_sigma = "0.01 deg/h"
scale_factor_sigma = "5 ppm"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "50 ug"
scale_factor_sigma = "50 ppm"
noise = "20 ug/sqrt(Hz)"
"""
# The replay runs the same strapdown_update on the same increments from the same state; the only
# difference is the initial quaternion (numpy quat_from_euler of the stored truth Euler angles vs
# the kernel's quat_from_euler), a few ulp. Measured: bit-identical (0.0) on CPU; tolerance 1e-9 m
# in position, 1e-11 m/s, 1e-12 rad.
REPLAY_TOL = {"pos": 1e-9, "vel": 1e-11, "att": 1e-12}


def _read_csv(path: Path):
    """A plain CSV (one header row, units in the column names), as a pandas or spreadsheet user
    reads it."""
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("vertical, ship", [("free", 0), ("hold", 2), ("truth", 1)])
def test_record_export_replay_round_trip(vertical, ship, tmp_path, capsys):
    scen = tmp_path / f"replay-{vertical}.toml"
    scen.write_text(REPLAY_TOML.format(vertical=vertical))
    run_dir = tmp_path / "run"
    assert (
        main(
            [
                "run",
                str(scen),
                "--record-imu",
                f"{ship}",
                "--shard-ships",
                "1",
                "--device",
                "cpu",
                "--out",
                str(run_dir),
                "--quiet",
            ]
        )
        == 0
    )
    csv, npz = tmp_path / "f.csv", tmp_path / "f.npz"
    assert main(["export-imu", str(run_dir), "--ship", str(ship), "--out", str(csv)]) == 0
    assert main(["export-imu", str(run_dir), "--ship", str(ship), "--out", str(npz)]) == 0
    capsys.readouterr()

    run = load_run(run_dir)
    assert run.recorded_ships == [ship]
    dtheta, dv = run.imu(ship)
    dtheta_true, dv_true = run.imu(ship, true=True)
    dt = run.meta["dt"]
    n = 2 * run.meta["steps"]
    assert (
        dtheta.shape == dv.shape == (n, 3)
        and np.all(np.isfinite(dtheta))
        and np.all(np.isfinite(dv))
    )
    truth0 = {ch: float(run.truth[ch][ship, 0]) for ch in GROUP_CHANNELS["truth"]}

    # CSV: columns with units, t at the end of each sub-interval printed short (0.001, not
    # 0.0010000000000000000208), values exact (shortest round-trip float64)
    columns, data = _read_csv(csv)
    assert columns == list(COLUMNS) and data.shape == (n, 13)
    assert csv.read_text().splitlines()[1].split(",")[0] == repr(0.5 * dt) == "0.001"
    assert np.array_equal(data[:, 0], np.arange(1, n + 1) * (0.5 * dt))
    assert np.array_equal(data[:, 1:4], dtheta) and np.array_equal(data[:, 4:7], dv)
    assert np.array_equal(data[:, 7:10], dtheta_true) and np.array_equal(data[:, 10:13], dv_true)
    side = json.loads((tmp_path / "f.csv.json").read_text())
    assert side["ship"] == ship and side["dt"] == dt and side["sub_interval"] == 0.5 * dt
    assert side["initial_state"] == truth0 and side["algorithm"] == "two-sample"

    # the truth at IMU rate is the run's own truth: at every output epoch it equals the stored truth
    # bit for bit
    truth_cols, truth = _read_csv(tmp_path / "f.truth.csv")
    assert truth_cols == list(TRUTH_COLUMNS) and truth.shape == (n + 1, 10)
    every = 2 * run.meta["output_every"]
    for k, ch in enumerate(GROUP_CHANNELS["truth"][:6]):
        assert np.array_equal(truth[::every, 1 + k], run.truth[ch][ship]), ch
    assert {ch: truth[0, 1 + k] for k, ch in enumerate(GROUP_CHANNELS["truth"][:6])} == {
        ch: truth0[ch] for ch in GROUP_CHANNELS["truth"][:6]
    }

    # NPZ: same arrays, same initial state
    with np.load(npz) as z:
        assert np.array_equal(z["t"], data[:, 0])
        assert np.array_equal(z["dtheta"], dtheta) and np.array_equal(z["dv"], dv)
        assert np.array_equal(z["dtheta_true"], dtheta_true) and np.array_equal(
            z["dv_true"], dv_true
        )
        assert np.array_equal(z["truth_t"], truth[:, 0]) and np.array_equal(
            z["truth"][:, 2], truth[:, 3]
        )
        assert float(z["dt"]) == dt
    assert json.loads((tmp_path / "f.npz.json").read_text())["initial_state"] == truth0
    # the truth at t = 0 is the INS's exact initial state
    assert truth0["h"] == 12.0
    for ch in ("lat", "lon", "h", "vel_n", "vel_e", "vel_d"):
        assert run.nav[ch][ship, 0] == truth0[ch]

    # replay the exported CSV increments from the exported initial state (and, for the fleet's
    # default vertical channel, its height reference: the exported truth h and v_D at the end of
    # every update)
    init = side["initial_state"]
    ref = {"h_ref": truth[2::2, 3], "vd_ref": truth[2::2, 6]} if vertical == "truth" else {}
    out = mechanize(
        data[:, 1:4],
        data[:, 4:7],
        dt,
        init["lat"],
        init["lon"],
        init["h"],
        [init["vel_n"], init["vel_e"], init["vel_d"]],
        [init["roll"], init["pitch"], init["heading"]],
        algorithm=run.meta["algorithm"],
        vertical=vertical,
        decimate=run.meta["output_every"],
        **ref,
    )
    assert np.array_equal(out["t"], run.t)
    lat = run.nav["lat"][ship]
    rm, rn = radii(lat, 0.0)
    d_pos = np.stack(
        [
            (out["lat"][0] - lat) * rm,
            (out["lon"][0] - run.nav["lon"][ship]) * rn * np.cos(lat),
            out["h"][0] - run.nav["h"][ship],
        ]
    )
    d_vel = out["vel_ned"][0] - np.stack(
        [run.nav[c][ship] for c in ("vel_n", "vel_e", "vel_d")], axis=1
    )
    d_att = out["rpy"][0] - np.stack(
        [run.nav[c][ship] for c in ("roll", "pitch", "heading")], axis=1
    )
    d_att = (d_att + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(d_pos)) <= REPLAY_TOL["pos"], np.max(np.abs(d_pos))
    assert np.max(np.abs(d_vel)) <= REPLAY_TOL["vel"], np.max(np.abs(d_vel))
    assert np.max(np.abs(d_att)) <= REPLAY_TOL["att"], np.max(np.abs(d_att))
    # the comparison has teeth: the solution drifts from the truth by far more than the tolerance
    assert np.max(np.abs(run.error["pos_n"][ship])) > 1e3 * REPLAY_TOL["pos"]
    if vertical == "hold":
        # h held; v_D zeroed from the first update on (epoch 0 is the exact initial state, heave
        # velocity included)
        assert np.all(out["h"][0] == 12.0) and np.all(out["vel_ned"][0][1:, 2] == 0.0)
    elif vertical == "truth":
        assert np.array_equal(
            out["h"][0], run.truth["h"][ship]
        )  # held at the truth, heave included
        assert np.ptp(out["h"][0]) > 1.0
    else:
        assert np.max(np.abs(run.error["pos_d"][ship])) > 1e-3  # the free vertical channel drifts


def test_export_pyins_layout_and_unrecorded_ship(tmp_path, capsys):
    scen = tmp_path / "replay.toml"
    scen.write_text(REPLAY_TOML.format(vertical="truth"))
    run_dir = tmp_path / "run"
    assert (
        main(
            [
                "run",
                str(scen),
                "--ships",
                "2",
                "--duration",
                "4",
                "--record-imu",
                "1",
                "--device",
                "cpu",
                "--out",
                str(run_dir),
                "--quiet",
            ]
        )
        == 0
    )
    out = tmp_path / "p.csv"
    assert (
        main(
            [
                "export-imu",
                str(run_dir),
                "--ship",
                "1",
                "--out",
                str(out),
                "--layout",
                "pyins",
                "--truth-every",
                "10",
            ]
        )
        == 0
    )
    run = load_run(run_dir)
    cols, imu = _read_csv(out)
    assert cols == ["time", "theta_x", "theta_y", "theta_z", "dv_x", "dv_y", "dv_z"]
    assert np.array_equal(imu[:, 1:4], run.imu(1)[0])
    cols, traj = _read_csv(tmp_path / "p.trajectory.csv")
    assert cols == ["time", "lat", "lon", "alt", "VN", "VE", "VD", "roll", "pitch", "heading"]
    assert traj.shape[0] == 2 * run.meta["steps"] // 10 + 1
    every = 2 * run.meta["output_every"] // 10
    np.testing.assert_array_equal(traj[::every, 1], np.degrees(run.truth["lat"][1]))
    np.testing.assert_array_equal(traj[::every, 3], run.truth["h"][1])
    assert np.all((traj[:, 9] >= 0) & (traj[:, 9] < 360))
    capsys.readouterr()
    assert main(["export-imu", str(run_dir), "--ship", "0", "--out", str(tmp_path / "q.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ship 0 was not recorded" in err[0] and "--record-imu 0" in err[0]
    assert not (tmp_path / "q.csv").exists()


# ------------------------------------------------------------------------------------------------
# 5. resume
def test_resume_completes_only_missing_shards(tmp_path, capsys):
    sc = cruise()
    run_dir = tmp_path / "run"
    writer = create_run(
        sc,
        run_dir,
        RunRequest(record_imu=RECORD, overrides=pinned(sc)),
        device="cpu",
        shard_ships=1,
    )
    assert len(writer.shards) == 6
    run_shards(writer, sc, "cpu", shards=[0, 2])  # "crash" after two shards
    assert writer.done_shards() == {0, 2}

    with pytest.raises(StoreError) as exc:
        load_run(run_dir)
    msg = str(exc.value)
    assert "\n" not in msg and "--resume" in msg and str(run_dir) in msg and "2 of 6" in msg
    # the CLI refuses it the same way
    assert main(["report", str(run_dir)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0]

    markers = {s: writer.marker(s) for s in (0, 2)}
    before = {s: (p.read_text(), p.stat().st_mtime_ns) for s, p in markers.items()}
    chunks_before = {s: shard_chunks_mtimes(run_dir, s, s + 1) for s in (0, 2)}
    assert all(chunks_before.values())
    time.sleep(0.05)

    assert main(["run", "--resume", str(run_dir), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "resuming, 2 of 6 shards already done" in out and "median" in out

    for s, p in markers.items():
        assert (p.read_text(), p.stat().st_mtime_ns) == before[s], (
            f"marker of done shard {s} was rewritten"
        )
        assert shard_chunks_mtimes(run_dir, s, s + 1) == chunks_before[s], (
            f"store region of shard {s} rewritten"
        )
    infos = {s: json.loads(writer.marker(s).read_text()) for s in range(6)}
    assert [infos[s]["ships"] for s in range(6)] == [[s, s + 1] for s in range(6)]
    for s in (1, 3, 4, 5):
        assert writer.marker(s).stat().st_mtime_ns > max(m for _, m in before.values())
    meta = load_run(run_dir).meta
    assert meta["complete"] is True and meta["shards_computed_last"] == 4

    ref = run_fleet(sc, tmp_path / "ref", device="cpu", record_imu=RECORD, progress=False)
    assert_bit_identical(store_arrays(ref), store_arrays(run_dir))

    # resuming a complete run does nothing
    assert main(["run", "--resume", str(run_dir), "--quiet"]) == 0
    assert "already complete" in capsys.readouterr().out


def test_create_run_without_explicit_overrides_resumes_the_given_scenario(tmp_path):
    sc = parse_scenario(SENSOR_TOML, "sensors.toml", seed=5, ships=3)
    writer = create_run(sc, tmp_path / "run", RunRequest(), device="cpu", shard_ships=2)
    assert writer.meta["seed"] == 5 and writer.meta["ships"] == 3
    rebuilt = scenario_for(writer.meta)
    complete_run(tmp_path / "run", progress=False)
    stored = load_run(tmp_path / "run").sensors["gyro_bias"]
    assert (rebuilt.seed, rebuilt.ships) == (sc.seed, sc.ships)
    assert np.array_equal(stored, draw_sensors(sc, np.arange(3))["gyro_bias"])


def _wait_for_marker(proc, shards_dir: Path, timeout: float) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if shards_dir.is_dir():
            done = len(list(shards_dir.glob("*.done")))
            if done:
                return done
        if proc.poll() is not None:
            return -1
        time.sleep(0.01)
    return 0


def test_resume_after_kill_9(tmp_path):
    """A real crash: SIGKILL a `fleetins run` subprocess after its first shard marker appears, then
    resume."""
    ships, duration = 8, 150
    sc = cruise(ships=ships, duration=duration)
    run_dir = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "fleetins.engine.cli",
        "run",
        str(CRUISE),
        "--ships",
        str(ships),
        "--duration",
        str(duration),
        "--shard-ships",
        "1",
        "--device",
        "cpu",
        "--record-imu",
        "0,5",
        "--out",
        str(run_dir),
        "--quiet",
    ]
    # one core for the child: one worker thread, so shards finish one after another whatever the
    # host's core count (on a many-core host all eight would otherwise finish together and leave
    # nothing to resume)
    cpu = min(os.sched_getaffinity(0))
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=dict(os.environ),
        preexec_fn=lambda: os.sched_setaffinity(0, {cpu}),
    )
    try:
        seen = _wait_for_marker(proc, run_dir / "shards", timeout=60)
        if seen > 0:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    out, err = proc.stdout.read().decode(), proc.stderr.read().decode()
    proc.stdout.close()
    proc.stderr.close()
    assert seen > 0, f"no shard marker appeared (rc {proc.returncode}): {err[-2000:]}"
    assert proc.returncode == -signal.SIGKILL
    assert "Traceback" not in out + err
    done = sorted(int(p.stem) for p in (run_dir / "shards").glob("*.done"))
    assert 0 < len(done) < ships, (
        f"the kill came too late to test anything ({len(done)} shards done)"
    )
    before = {s: (run_dir / "shards" / f"{s:06d}.done").read_text() for s in done}
    with pytest.raises(StoreError, match="--resume"):
        load_run(run_dir)

    assert main(["run", "--resume", str(run_dir), "--quiet"]) == 0
    for s, text in before.items():
        assert (run_dir / "shards" / f"{s:06d}.done").read_text() == text
    meta = load_run(run_dir).meta
    assert meta["shards_computed_last"] == ships - len(done)

    ref = run_fleet(sc, tmp_path / "ref", device="cpu", record_imu=(0, 5), progress=False)
    assert_bit_identical(store_arrays(ref), store_arrays(run_dir))
