"""Initial errors, aiding and the per-ship Kalman filter (kernels/estimator.py, aiding.py) against
independent references: the linear SINS error model of engine/physics/linear_error.py (numpy, no
code shared with the kernels) and chi-square statistics of the fleet."""

import numpy as np
import pytest

from fleetins.engine.fleet import Fleet, truth_profile
from fleetins.engine.physics.channels import row
from fleetins.engine.physics.linear_error import propagate, sensors_from_scenario
from fleetins.engine.scenario import parse_scenario
from fleetins.engine.theory import initial_covariance
from fleetins.reports.theory import chi2_band
from aided_fixtures import (
    INITIAL_ERROR,
    LINEAR_GAUSSIAN,
    aided_buffers,
    cruise,
    nees_band,
    run_epochs,
)


def test_initial_errors_are_the_drawn_ones(device):
    """Epoch 0 of the stored errors is each ship's draw from DOMAIN_INITIAL_ERROR (sigma x N(0,
    1))."""
    from fleetins.engine.physics.draws import draw_initial_errors, ship_ids

    sc = cruise(INITIAL_ERROR, ships=64, duration="1 s", output="1 s", vertical="free")
    fleet = Fleet(sc, 0, sc.ships, device, chunk_epochs=1)
    fleet.start()
    e0 = fleet.output.epochs.numpy()[:, 0]
    drawn = draw_initial_errors(sc, ship_ids(0, sc.ships))
    for k, ch in enumerate(
        ("att_n", "att_e", "att_d", "vel_n", "vel_e", "vel_d", "pos_n", "pos_e", "pos_d")
    ):
        np.testing.assert_allclose(
            e0[row("error", ch)], drawn[:, k], rtol=1e-6, atol=1e-12, err_msg=ch
        )
    z = drawn / np.asarray(
        sc.initial_error.attitude + sc.initial_error.velocity + sc.initial_error.position
    )
    assert abs(z.mean()) < 4.0 / np.sqrt(z.size) and abs(z.std() - 1.0) < 0.1


def test_initial_error_growth_matches_linear_theory():
    """An error-free IMU started with drawn attitude, velocity and position errors: the fleet's
    sample sigma of every horizontal channel follows linear_error.propagate from the same P0
    (Schuler and Earth-rate coupling of the initial errors) inside the chi-square 99% band at >= 90%
    of the epochs, and at the end."""
    sc = cruise(INITIAL_ERROR)
    buf = run_epochs(sc)
    prof = truth_profile(sc, 0.1)
    t_out = np.arange(sc.epochs) * sc.output_interval
    idx = np.rint(t_out / 0.1).astype(int)
    pred = propagate(
        prof,
        sensors_from_scenario(sc.to_dict()),
        vertical_channel=sc.vertical_channel,
        output_index=idx,
        initial_cov=initial_covariance(sc),
    )
    for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e", "pos_n", "pos_e"):
        e = buf[row("error", ch)].T
        sample = e.std(axis=0, ddof=1)
        lo, hi = chi2_band(sc.ships, pred["sigma"][ch], level=0.99)
        inside = (sample >= lo) & (sample <= hi)
        assert inside.mean() >= 0.9 and inside[-1], (ch, sample[-1], pred["sigma"][ch][-1])
    # the errors grow (the test is not passed by the initial draw alone)
    assert pred["sigma"]["pos_n"][-1] > 3 * pred["sigma"]["pos_n"][0]


# --- the kernel's error model against the host's linear_error (independent code) ---

import warp as wp  # noqa: E402

from fleetins.kernels.estimator import (  # noqa: E402
    N_ENTRIES,
    N_MAX,
    EstimatorModel,
    FilterArrays,
    FilterState,
    propagate_covariance,
    write_error_model,
)
from fleetins.kernels.strapdown import NavState  # noqa: E402


@wp.kernel
def _error_model(
    lat: wp.array(dtype=wp.float64),
    h: wp.array(dtype=wp.float64),
    v: wp.array(dtype=wp.vec3d),
    q: wp.array(dtype=wp.quatd),
    f_b: wp.array(dtype=wp.vec3d),
    w_b: wp.array(dtype=wp.vec3d),
    free: wp.int32,
    n: wp.int32,
    sf_gyro: wp.int32,
    sf_accel: wp.int32,
    F: wp.array2d(dtype=wp.float64),
):
    i = wp.tid()
    from_quat = wp.quat_to_matrix(q[i])
    write_error_model(
        F, i, lat[i], h[i], v[i], from_quat, f_b[i], w_b[i], free, n, sf_gyro, sf_accel
    )


@wp.kernel
def _one_propagation(
    lat: wp.array(dtype=wp.float64),
    h: wp.array(dtype=wp.float64),
    v: wp.array(dtype=wp.vec3d),
    q: wp.array(dtype=wp.quatd),
    f_b: wp.array(dtype=wp.vec3d),
    w_b: wp.array(dtype=wp.vec3d),
    model: EstimatorModel,
    arr: FilterArrays,
):
    i = wp.tid()
    nav = NavState()
    nav.lat = lat[i]
    nav.h = h[i]
    nav.v = v[i]
    nav.q = q[i]
    propagate_covariance(arr, i, model, nav, wp.quat_to_matrix(q[i]), f_b[i], w_b[i])


def _random_states(K=16, seed=3):
    rng = np.random.default_rng(seed)
    lat = rng.uniform(-1.2, 1.2, K)
    h = rng.uniform(-100.0, 3000.0, K)
    vel = rng.normal(0.0, 20.0, (K, 3))
    quat = rng.normal(size=(K, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    f_b = rng.normal(0.0, 1.0, (K, 3)) + np.array([0.0, 0.0, -9.8])
    return {
        "lat": lat,
        "h": h,
        "vel_ned": vel,
        "quat": quat,
        "f_b": f_b,
        "omega_ib_b": rng.normal(0, 0.1, (K, 3)),
        "t": np.arange(K, dtype=float),
    }


def _kernel_inputs(prof, device):
    return [
        wp.array(prof["lat"], dtype=wp.float64, device=device),
        wp.array(prof["h"], dtype=wp.float64, device=device),
        wp.array(prof["vel_ned"], dtype=wp.vec3d, device=device),
        wp.array(prof["quat"], dtype=wp.quatd, device=device),
        wp.array(prof["f_b"], dtype=wp.vec3d, device=device),
        wp.array(prof["omega_ib_b"], dtype=wp.vec3d, device=device),
    ]


def strided(P):
    """(K, n, n) matrices in the kernels' layout [N_MAX * r + c, ship]."""
    K, n = P.shape[0], P.shape[1]
    out = np.zeros((K, N_MAX, N_MAX))
    out[:, :n, :n] = P
    return out.reshape(K, -1).T.copy()


def unstrided(a, n):
    """The leading n x n of each ship's matrix in the kernels' layout."""
    return a.numpy().T.reshape(-1, N_MAX, N_MAX)[:, :n, :n]


@pytest.mark.parametrize(
    "vertical, scale_factors",
    [("free", ""), ("truth", ""), ("free", "accel"), ("free", "gyro"), ("truth", "gyro accel")],
)
def test_kernel_error_model_is_linear_errors_F(vertical, scale_factors):
    """kernels/estimator.py write_error_model equals linear_error.system_matrices at random
    navigation states (latitude, height, velocity, attitude, specific force, body rate), entry by
    entry: its first 15 x 15, and with the scale-factor states its DKG (-C diag(w_ib^b)) and DKA
    (C diag(f^b)) columns where the filter puts them."""
    from fleetins.engine.physics.linear_error import DKA, DKG, system_matrices

    prof = _random_states()
    K = len(prof["lat"])
    blocks = [b for b in ("gyro", "accel") if b in scale_factors.split()]
    n = 15 + 3 * len(blocks)
    at = {b: 15 + 3 * k for k, b in enumerate(blocks)}
    F = wp.zeros((N_ENTRIES, K), dtype=wp.float64, device="cpu")
    wp.launch(
        _error_model,
        dim=K,
        device="cpu",
        inputs=_kernel_inputs(prof, "cpu")
        + [int(vertical == "free"), n, at.get("gyro", 0), at.get("accel", 0), F],
    )
    Fk = unstrided(F, n)
    full, _ = system_matrices(prof, {}, vertical_channel=vertical)
    cols = list(range(15)) + [
        c for b in blocks for c in range(*{"gyro": DKG, "accel": DKA}[b].indices(21))
    ]
    ref = full[:, cols][:, :, cols]
    if blocks:
        assert np.count_nonzero(ref[:, :, 15:]) >= 9 * len(blocks) * K - 3 * len(blocks) * K * (
            vertical != "free"
        )
    scale = np.abs(ref).max(axis=(1, 2), keepdims=True)
    np.testing.assert_allclose(Fk, ref, rtol=1e-11, atol=0.0 + 1e-15 * scale.min())
    assert np.count_nonzero(ref) > 40 * K


def test_propagation_matches_matrix_exponential():
    """One 0.1 s propagation without process noise: P1 = Phi P0 Phi^T with the kernel's second-order
    Phi equals expm(F T) P0 expm(F T)^T (linear_error.expm_batched) to 1e-9 relative, for a dense
    random SPD P0."""
    from fleetins.engine.physics.linear_error import expm_batched, system_matrices

    prof = _random_states(8, seed=11)
    K = 8
    rng = np.random.default_rng(5)
    scales = np.array([1e-4] * 3 + [0.1] * 3 + [1e-6, 1e-6, 3.0] + [1e-7] * 3 + [1e-4] * 3)
    P0 = np.empty((K, 15, 15))
    for k in range(K):
        G = rng.normal(size=(15, 15))
        P0[k] = (G @ G.T / 15 + np.eye(15)) * np.outer(scales, scales)
    model = EstimatorModel()
    model.n_states, model.prop_dt, model.vertical_free = 15, 0.1, 1
    for name in ("q_gyro", "q_accel", "q_gyro_bias", "q_accel_bias"):
        setattr(model, name, wp.vec3d(0.0, 0.0, 0.0))
    arr = FilterArrays()
    arr.state = wp.zeros(K, dtype=FilterState)
    arr.cov = wp.array(strided(P0), dtype=wp.float64)
    arr.work_a = wp.zeros((N_ENTRIES, K), dtype=wp.float64)
    arr.work_b = wp.zeros((N_ENTRIES, K), dtype=wp.float64)
    wp.launch(
        _one_propagation, dim=K, device="cpu", inputs=_kernel_inputs(prof, "cpu") + [model, arr]
    )
    P1 = unstrided(arr.cov, 15)
    F, _ = system_matrices(prof, {}, vertical_channel="free")
    Phi = expm_batched(F[:, :15, :15] * 0.1)
    ref = Phi @ P0 @ np.swapaxes(Phi, 1, 2)
    d = np.sqrt(np.einsum("kii->ki", ref))
    np.testing.assert_allclose(
        P1 / (d[:, :, None] * d[:, None, :]), ref / (d[:, :, None] * d[:, None, :]), atol=1e-9
    )


# --- consistency of the filter on a linear-Gaussian case
# --------------------------------------------------------


@pytest.fixture(scope="module")
def consistent_fleet():
    sc = cruise(LINEAR_GAUSSIAN.format(outage=""), ships=200, duration="300 s", output="10 s")
    return sc, run_epochs(sc)


def test_fleet_nees_inside_chi_square_band(consistent_fleet):
    """Exact models, small errors: the fleet-mean NEES over the 13 states the filter keeps (vertical
    channel from the truth) lies inside the chi-square 99% band at >= 90% of the epochs; every NEES
    is finite (P stays positive definite)."""
    sc, buf = consistent_fleet
    nees = aided_buffers(buf)["consistency/nees"]
    assert np.isfinite(nees).all()
    lo, hi = nees_band(sc.ships, 13)
    mean = nees.mean(axis=1)
    inside = (mean >= lo) & (mean <= hi)
    assert inside.mean() >= 0.9, (lo, hi, mean)


def test_sample_covariance_matches_filter_sigma(consistent_fleet):
    """The fleet's sample sigma of each estimation error (navigation errors after feedback; bias
    estimate minus the drawn bias) lies in the chi-square band of the filter's sigma at >= 90% of
    the epochs. The band is 99.9% per channel: 13 channels are tested, and a bias the motion hardly
    observes keeps its one initial draw at every epoch (here the gyro x sample sigma sits at 0.87 of
    the prior from t = 0), so the epochs are no independent retries."""
    from fleetins.engine.physics.draws import draw_sensors, ship_ids

    sc, buf = consistent_fleet
    aid = aided_buffers(buf)
    checked = {
        ch: buf[row("error", ch)]
        for ch in ("att_n", "att_e", "att_d", "vel_n", "vel_e", "pos_n", "pos_e")
    }
    sensors = draw_sensors(sc, ship_ids(0, sc.ships))
    for a, axis in enumerate("xyz"):
        for kind in ("gyro", "accel"):
            name = f"{kind}_bias_{axis}"
            checked[name] = aid[f"estimate/{name}"] - sensors[f"{kind}_bias"][:, a][None, :]
    for ch, err in checked.items():
        sigma = aid[f"sigma/{ch}"]
        pred = np.sqrt((sigma**2).mean(axis=1))
        lo, hi = chi2_band(sc.ships, pred, level=0.999)
        sample = err.std(axis=1, ddof=1)
        inside = (sample >= lo) & (sample <= hi)
        assert inside.mean() >= 0.9, (ch, np.c_[sample, pred][::5])


# --- determinism and bad input
# ------------------------------------------------------------------------------


def test_aided_run_is_independent_of_chunking():
    """The same aided ships advanced in one launch and in launches of one 50 ms epoch each (half a
    propagation interval: the accumulated specific force, P and the estimates cross launches) give
    bit-identical epochs, filter channels included."""
    sc = cruise(LINEAR_GAUSSIAN.format(outage=""), ships=6, duration="12 s", output="50 ms")
    whole = run_epochs(sc)
    fleet = Fleet(sc, 0, sc.ships, "cpu", chunk_epochs=1)
    fleet.start()
    parts = [fleet.output.epochs.numpy()[:, :1].copy()]
    for e in range(1, sc.epochs):
        fleet.advance((e - 1) * sc.output_every, sc.output_every)
        parts.append(fleet.output.epochs.numpy()[:, :1].copy())
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)


def test_ships_of_another_shard_are_the_same():
    """Ships 3..5 computed alone equal ships 3..5 of the whole fleet (noise, fixes and initial
    errors keyed by global ship id)."""
    sc = cruise(LINEAR_GAUSSIAN.format(outage=""), ships=6, duration="10 s", output="5 s")
    whole = run_epochs(sc)
    fleet = Fleet(sc, 3, 6, "cpu", chunk_epochs=sc.epochs)
    fleet.start()
    first = fleet.output.epochs.numpy()[:, :1].copy()
    fleet.advance(0, sc.steps)
    part = np.concatenate([first, fleet.output.epochs.numpy()[:, : sc.epochs - 1]], axis=1)
    np.testing.assert_array_equal(part, whole[:, :, 3:])


BAD_AIDING = [
    ('rate = "1 Hz"', 'rate = "3 Hz"', "aiding[0].rate", "whole multiple of run.dt"),
    ('rate = "1 Hz"', 'rate = "25 Hz"', "aiding[0].rate", "propagation interval"),
    ('position_noise = "2 m"', 'position_noise = "-2 m"', "aiding[0].position_noise", ">= 0"),
    ('position_noise = "2 m"', 'position_noise = "0 m"', "aiding[0].position_noise", "> 0"),
    (
        "{outage}",
        'outage = [ { start = "250 s", duration = "100 s" } ]',
        "aiding[0].outage[0]",
        "outside the run",
    ),
    ("{outage}", 'stop = "400 s"', "aiding[0].stop", "after the end of the run"),
    ('kind = "gnss"', 'kind = "loran"', "aiding[0].kind", "not one of"),
    ("[filter]", "[filter]\nstates = 9", "filter.states", "not one of"),
    ("[filter]", '[filter]\nrate = "7 Hz"', "filter.rate", "whole multiple of run.dt"),
    ("[filter]", '[filter]\ngyro_noise = "-1 deg/sqrt(h)"', "filter.gyro_noise", ">= 0"),
]


@pytest.mark.parametrize("old, new, key, words", BAD_AIDING)
def test_bad_aiding_input_names_file_and_key(old, new, key, words):
    from fleetins.engine.scenario import ScenarioError

    text = LINEAR_GAUSSIAN.replace(old, new)
    with pytest.raises(ScenarioError) as err:
        cruise(text.replace("{outage}", ""), duration="300 s")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("cruise.toml: " + key)


def test_aiding_without_filter_and_hold_vertical_are_refused():
    from fleetins.engine.scenario import ScenarioError

    no_filter = LINEAR_GAUSSIAN.format(outage="").replace("[filter]\n", "")
    with pytest.raises(ScenarioError, match="filter: missing table"):
        cruise(no_filter)
    with pytest.raises(ScenarioError, match="run.vertical_channel: 'hold'"):
        cruise(LINEAR_GAUSSIAN.format(outage=""), vertical="hold")


def test_unobservable_states_warn_and_the_cli_prints_one_line(tmp_path):
    """A straight cruise: heading and horizontal accelerometer biases are unobservable -> a warning,
    not an error; `fleetins check` prints it as one stderr line naming the file and key and still
    exits 0."""
    import subprocess
    import sys

    sc = cruise(LINEAR_GAUSSIAN.format(outage=""))
    assert [k for k, _ in sc.warnings] == ["filter.states"]
    path = tmp_path / "straight.toml"
    path.write_text(sc.text)
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("warning:")]
    assert len(lines) == 1 and lines[0].startswith(f"warning: {path}: filter.states: "), out.stderr
    turning = sc.text.replace(
        '[[motion.segment]]\nkind = "straight"\nduration = "600 s"',
        '[[motion.segment]]\nkind = "turn"\nduration = "60 s"\nturn = "90 deg"',
    )
    assert parse_scenario(turning, "turn.toml").warnings == ()


# --- an outage: free-inertial growth from the filter's P
# ---------------------------------------------------------


@pytest.mark.slow
def test_outage_growth_matches_free_inertial_covariance_from_filter_P():
    """GNSS lost at 200 s for 200 s: the fleet's sample sigma of the horizontal velocity and
    position errors through the outage follows linear_error.propagate started from the filter's P at
    the outage (fleet mean of the 15 x 15 P, no GNSS, the IMU's white noise) inside the chi-square
    99% band at >= 90% of the epochs, and the error grows several-fold over the outage."""
    outage = 'outage = [ { start = "200 s", duration = "200 s" } ]'
    sc = cruise(LINEAR_GAUSSIAN.format(outage=outage), ships=200, duration="400 s", output="10 s")
    start = int(round(200.0 / sc.dt))
    fleet = Fleet(sc, 0, sc.ships, "cpu", chunk_epochs=sc.epochs)
    fleet.start()
    fleet.advance(0, start)
    P = unstrided(fleet.filter.cov, 15).mean(axis=0)
    k0 = start // sc.output_every
    at_start = fleet.output.epochs.numpy()[:, k0 - 1 : k0].copy()  # the epoch at 200 s
    fleet.advance(start, sc.steps - start)
    errors = np.concatenate(
        [at_start, fleet.output.epochs.numpy()[:, : sc.epochs - 1 - k0]], axis=1
    )
    prof = truth_profile(sc, 0.1)
    i0 = int(round(200.0 / 0.1))
    sub = {k: np.asarray(v)[i0:] for k, v in prof.items()}
    sub["t"] = sub["t"] - sub["t"][0]
    sensors = {
        "gyro_noise": np.asarray(sc.gyro.noise_density),
        "accel_noise": np.asarray(sc.accel.noise_density),
    }
    idx = np.rint(np.arange(errors.shape[1]) * sc.output_interval / 0.1).astype(int)
    pred = propagate(
        sub, sensors, vertical_channel=sc.vertical_channel, output_index=idx, initial_cov=P
    )
    for ch in ("vel_n", "vel_e", "pos_n", "pos_e"):
        sample = errors[row("error", ch)].std(axis=1, ddof=1)
        lo, hi = chi2_band(sc.ships, pred["sigma"][ch], level=0.99)
        inside = (sample >= lo) & (sample <= hi)
        assert inside.mean() >= 0.9, (ch, np.c_[sample, pred["sigma"][ch]])
    assert pred["sigma"]["pos_n"][-1] > 5 * pred["sigma"]["pos_n"][0]


# --- observability
# ---------------------------------------------------------------------------------------------

MANOEUVRES = """
[[motion.segment]]
kind = "straight"
duration = "100 s"
[[motion.segment]]
kind = "turn"
duration = "30 s"
turn = "90 deg"
[[motion.segment]]
kind = "straight"
duration = "70 s"
[[motion.segment]]
kind = "turn"
duration = "30 s"
turn = "-90 deg"
[[motion.segment]]
kind = "accelerate"
duration = "20 s"
acceleration = "0.25 m/s^2"
[[motion.segment]]
kind = "turn"
duration = "30 s"
turn = "90 deg"
"""


def test_heading_and_accelerometer_biases_converge_only_with_manoeuvres():
    """Observability of GNSS-aided INS: on a straight line the horizontal specific force is nil, so
    the horizontal accelerometer biases (which a tilt mimics) keep most of their prior sigma, and
    heading is reached only through the slow gyrocompass coupling of the Earth rate (minutes); turns
    and an acceleration make both observable within a manoeuvre. Checked on the filter's sigma and
    on the fleet's true errors, 60 s after the first turn (160 s) and at the end (400 s)."""
    base = LINEAR_GAUSSIAN.format(outage="").replace('"2 arcmin"', '"10 arcmin"')
    straight = cruise(base, ships=60, duration="400 s", output="20 s")
    turning = parse_scenario(
        straight.text.replace(
            '[[motion.segment]]\nkind = "straight"\nduration = "400 s"\n', MANOEUVRES
        ),
        "turning.toml",
    )
    assert straight.warnings and not turning.warnings
    out = {}
    for label, sc in (("straight", straight), ("turning", turning)):
        buf = run_epochs(sc)
        aid = aided_buffers(buf)
        head0 = sc.filter.attitude_sigma[2]
        acc0 = sc.filter.accel_bias_sigma[0]
        k = int(round(160.0 / sc.output_interval))
        out[label] = {
            "sigma_heading": aid["sigma/att_d"][k].mean() / head0,
            "true_heading": np.sqrt((buf[row("error", "att_d")][k] ** 2).mean()) / head0,
            "sigma_accel": max(
                aid["sigma/accel_bias_x"][-1].mean(), aid["sigma/accel_bias_y"][-1].mean()
            )
            / acc0,
        }
    s, t = out["straight"], out["turning"]
    assert s["sigma_heading"] > 0.85 and s["sigma_accel"] > 0.8, s
    assert t["sigma_heading"] < 0.5 and t["sigma_accel"] < 0.3, t
    assert t["true_heading"] < 0.55 < 0.7 < s["true_heading"], (s, t)


# --- store and report
# ------------------------------------------------------------------------------------------


def test_aided_run_stores_filter_groups_and_draws_its_pages(tmp_path):
    """`run_fleet` of an aided scenario stores estimate/sigma/consistency next to the errors (the
    same values as the Fleet's buffer) and the report draws the consistency, NEES and outage
    pages."""
    from fleetins.engine import load_run, runner
    from fleetins.reports.generate import generate_report

    outage = 'outage = [ { start = "20 s", duration = "20 s" } ]'
    sc = cruise(LINEAR_GAUSSIAN.format(outage=outage), ships=5, duration="60 s", output="2 s")
    runner.run_fleet(sc, tmp_path / "run", device="cpu", progress=False)
    run = load_run(tmp_path / "run")
    buf = aided_buffers(run_epochs(sc))
    np.testing.assert_array_equal(run.sigma["pos_n"], buf["sigma/pos_n"].T)
    np.testing.assert_array_equal(run.consistency["nees"], buf["consistency/nees"].T)
    np.testing.assert_array_equal(run.estimate["accel_bias_y"], buf["estimate/accel_bias_y"].T)
    result = generate_report(tmp_path / "run", tmp_path / "report", progress=False)
    names = result["summary"]["page_names"]
    assert {"consistency_page", "nees_page", "outage_page"} <= set(names), names


# --- alignment at the mooring
# -------------------------------------------------------------------------------

MOORED_ALIGNMENT = """
[run]
duration = "{duration}"
dt = "10 ms"
output_interval = "10 s"
vertical_channel = "truth"
[fleet]
ships = {ships}
seed = 77
[initial]
latitude = "45 deg"
longitude = "10 deg"
course = "60 deg"
[[motion.segment]]
kind = "moored"
duration = "{duration}"
[oscillation]
roll = [ {{ amplitude = "2 deg", period = "9 s" }} ]
pitch = [ {{ amplitude = "1 deg", period = "7 s" }} ]
yaw = [ {{ amplitude = "0.5 deg", period = "11 s" }} ]
[imu.gyro]
bias_sigma = "0.05 deg/h"
noise = "0.002 deg/sqrt(h)"
[imu.accel]
bias_sigma = "100 ug"
noise = "20 ug/sqrt(Hz)"
[filter]
[alignment]
duration = "{duration}"
coarse = "60 s"
"""


@pytest.mark.slow
def test_moored_alignment_reaches_the_gyrocompass_limit():
    """A swaying moored fleet (roll, pitch, yaw sway; 100 ships) aligned 60 s coarse (inertial
    frame) + 840 s fine (zero velocity, known position): the steady state of the phi-angle error
    model at rest (dv' = 0, phi' = 0) gives phi_N = nabla_E / g, phi_E = -nabla_N / g and phi_D =
    eps_E / (W cos L) - tan L nabla_E / g with the drawn biases in NED (the moored heading, the
    sway's mean attitude level). Per ship, the true errors follow these limits: regression slope 1
    within 3 standard errors (+0.01: the filter keeps a share of each bias, its prior's fraction of
    the observed combination, 0.3% for the level), correlation > 0.98. The heading's mean residual
    is within 3 standard errors of zero; the north tilt shows a common offset of 7e-6 rad (1.4
    arcsec, 7% of the spread of its limit; present without the yaw sway too, growing from 1e-6 at
    100 s) that this model does not explain, so the level's mean residual is only held to 10% of the
    limit's spread. What the offset is not (aiding2, /tmp experiments on this fleet, 100 ships, 900
    s): not the accelerometer bias / g limit nor the sway's kinematics (a noise-free IMU without
    biases, with or without the filter's process noise, ends within 1e-10 rad; with the biases but
    no white noise, told the same process noise:
    -5e-9); it comes with the IMU's white noise, gyro or accelerometer alone (6.8e-6, 7.9e-6; both
    6.7e-6), is the same at twice the accelerometer noise (7.8e-6), falls to 5e-7 at a hundredth,
    and does not depend on the sway phase or the seed (6.8e-6 random phases, 8.1e-6 another seed);
    east tilt and heading show none. It is the filter's linearisation point: with the error model
    (F's [f_n x] and +-C bias couplings, the rotated process noise) evaluated at the true attitude
    instead of the navigation attitude (a kernel experiment, not a fix: the filter has no truth) the
    offset is gone (-1.1e-6, standard error 0.5e-6) and each ship's residual spread halves (9.7e-6
    to 4.6e-6); at the true specific force but the navigation attitude it stays (8.1e-6). The
    navigation attitude carries the noise-driven error the same fixes correct, so the gains
    correlate with the innovations: an EKF effect at second order, not a wrong formula (F is tested
    entry by entry against linear_error)."""
    from fleetins.engine.physics.draws import draw_sensors, ship_ids
    from fleetins.engine.physics.constants import EARTH_RATE
    from fleetins.engine.physics.earth import earth_model

    sc = parse_scenario(
        MOORED_ALIGNMENT.format(duration="900 s", ships=100), "moored-alignment.toml"
    )
    buf = run_epochs(sc)
    s = draw_sensors(sc, ship_ids(0, sc.ships))
    psi, lat = sc.course, sc.latitude
    Rz = np.array(
        [[np.cos(psi), -np.sin(psi), 0.0], [np.sin(psi), np.cos(psi), 0.0], [0.0, 0.0, 1.0]]
    )
    eps_n, nabla_n = s["gyro_bias"] @ Rz.T, s["accel_bias"] @ Rz.T
    g = float(earth_model(np.asarray(lat), np.asarray(0.0))["gamma"])
    limits = {
        "att_n": nabla_n[:, 1] / g,
        "att_e": -nabla_n[:, 0] / g,
        "att_d": eps_n[:, 1] / (EARTH_RATE * np.cos(lat)) - np.tan(lat) * nabla_n[:, 1] / g,
    }
    for ch, limit in limits.items():
        e = buf[row("error", ch)][-1]
        slope, icpt = np.polyfit(limit, e, 1)
        resid = e - limit
        stderr = np.std(e - (slope * limit + icpt), ddof=2) / (np.std(limit) * np.sqrt(sc.ships))
        assert abs(slope - 1.0) < 3 * stderr + 0.01, (ch, slope, stderr)
        assert np.corrcoef(e, limit)[0, 1] > 0.98, ch
        if ch == "att_d":
            assert abs(resid.mean()) < 3 * resid.std(ddof=1) / np.sqrt(sc.ships), (ch, resid.mean())
        else:
            assert abs(resid.mean()) < 0.1 * np.std(limit), (ch, resid.mean())


def test_alignment_input_is_checked():
    from fleetins.engine.scenario import ScenarioError

    text = MOORED_ALIGNMENT.format(duration="300 s", ships=2)
    with pytest.raises(ScenarioError, match="alignment.coarse: must be shorter"):
        parse_scenario(text.replace('coarse = "60 s"', 'coarse = "300 s"'), "a.toml")
    with pytest.raises(ScenarioError, match="alignment.duration: the ship must be moored"):
        parse_scenario(
            text.replace('duration = "300 s"\n[oscillation]', 'duration = "100 s"\n[oscillation]'),
            "a.toml",
        )
    with pytest.raises(ScenarioError, match="initial_error: give"):
        parse_scenario(text + '[initial_error]\nattitude = "1 arcmin"\n', "a.toml")
    with pytest.raises(ScenarioError, match="filter: missing table"):
        parse_scenario(text.replace("[filter]\n", ""), "a.toml")


def test_moored_alignment_run_draws_the_alignment_page(tmp_path):
    """A short aligned run through run_fleet: the report draws the alignment page (and the aided
    pages)."""
    from fleetins.engine import runner
    from fleetins.reports.generate import generate_report

    text = MOORED_ALIGNMENT.format(duration="120 s", ships=4).replace(
        'coarse = "60 s"', 'coarse = "30 s"'
    )
    sc = parse_scenario(text, "moored-alignment.toml")
    runner.run_fleet(sc, tmp_path / "run", device="cpu", progress=False)
    names = generate_report(tmp_path / "run", tmp_path / "report", progress=False)["summary"][
        "page_names"
    ]
    assert {"alignment_page", "consistency_page", "nees_page"} <= set(names), names


def test_covariance_stays_symmetric_positive_definite_for_hours():
    """Two hours of 1 Hz GNSS updates (7200 fixes, 72 000 propagations) on 4 ships: P is exactly
    symmetric, its eigenvalues positive, every NEES finite, and the position sigma settles at its
    steady state."""
    sc = cruise(LINEAR_GAUSSIAN.format(outage=""), ships=4, duration="7200 s", output="600 s")
    buf = run_epochs(sc)
    fleet_nees = aided_buffers(buf)["consistency/nees"]
    assert np.isfinite(fleet_nees).all()
    fleet = Fleet(sc, 0, sc.ships, "cpu", chunk_epochs=sc.epochs)
    fleet.start()
    fleet.advance(0, sc.steps)
    P = unstrided(fleet.filter.cov, 15)
    np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
    keep = [k for k in range(15) if k not in (5, 8)]  # dv_D, dh: replaced by the truth
    d = np.sqrt(np.einsum("kii->ki", P[:, keep][:, :, keep]))
    corr = P[:, keep][:, :, keep] / (d[:, :, None] * d[:, None, :])
    assert np.linalg.eigvalsh(corr).min() > 0.0
    sigma = aided_buffers(buf)["sigma/pos_n"]
    np.testing.assert_allclose(sigma[-1], sigma[-2], rtol=0.02)


def test_mis_tuned_filter_is_caught_by_the_nees():
    """The same fleet with the filter told gyro biases 10x smaller than the drawn ones
    (overconfident): its NEES lies far above the chi-square band at every epoch (the report's NEES
    page shows the inconsistency). A GNSS position noise told 4x too large, or an accelerometer
    noise 10x too small, move the fleet NEES by under 20% here: the NEES is a consistency check of
    the states the errors are dominated by, not of every assumed term."""
    text = LINEAR_GAUSSIAN.format(outage="").replace(
        "[filter]", '[filter]\ngyro_bias_sigma = "0.001 deg/h"'
    )
    sc = cruise(text, ships=50, duration="200 s", output="10 s")
    nees = aided_buffers(run_epochs(sc))["consistency/nees"]
    lo, hi = nees_band(sc.ships, 13)
    assert np.mean(nees.mean(axis=1)[5:] > hi) > 0.9, nees.mean(axis=1)
