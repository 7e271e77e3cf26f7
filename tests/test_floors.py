"""Error-free floors of the two strapdown algorithms (fused fleet kernel through `run_fleet`,
error-free IMU, CPU).

With an error-free IMU the increments are the exact integrals of the true body rate and specific
force (tests/test_truth.py checks them against an independent model to 1e-12), so what remains is
the algorithm:

* `two-sample` (the seed's algorithm, unchanged): on the straight seed case its floor is the linear
  SINS error model driven by the one term of the exact body-frame velocity increment it omits
  (closed-loop theory, below); on every track it is O(T^2).
* `high-order`: O(T^4) when dt halves (measured 16.0x), and at 2 ms it sits on the rounding floor of
  the truth itself on both seed cases, far below the targets of issue #11 (1e-10 rad, 1e-7 m/s, 1e-4
  m after 1450 s).

The shipped seed case `seed-paper` is the paper's straight line (velocity along the course over
ground); the literal reading of eq. 4, `seed-paper-eq4-literal`, swings the track with the hull
(+-1.1 km climbs and dives, up to 46 g). Runs of the full 1450 s at 2 ms are marked slow; the
default suite checks the same physics over 300 s (the two-sample theory is compared at the same
instant, whatever the duration; the high-order order test uses 20 and 10 ms updates, 15,000 and
30,000 of them)."""

import re
from pathlib import Path

import numpy as np
import pytest

from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import parse_scenario
from fleetins.engine.store import load_run
from fleetins.engine.physics.linear_error import expm_batched, system_matrices
from reference import qrot as rotate, radii
from test_truth import IndependentTruth

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
SEED_CASES = ("seed-paper", "seed-paper-eq4-literal")


def scenario(name, algorithm, dt_ms, duration, text=None):
    """A shipped scenario (or `text`) with its algorithm and update interval replaced, one ship."""
    text = (SCENARIOS / f"{name}.toml").read_text() if text is None else text
    text = re.sub(r"^dt = .*$", f'dt = "{dt_ms} ms"', text, flags=re.M)
    text = re.sub(r"^algorithm = .*$", "", text, flags=re.M).replace(
        "[run]", f'[run]\nalgorithm = "{algorithm}"', 1
    )
    sc = parse_scenario(text, f"{name}.toml", ships=1, duration=duration)
    assert sc.dt == pytest.approx(dt_ms * 1e-3) and sc.algorithm == algorithm
    return sc


def error_free_errors(sc, path):
    """Horizontal position (m), horizontal velocity (m/s) and attitude (rad) error of ship 0 at
    every epoch."""
    run = load_run(run_fleet(sc, path, device="cpu", perfect_imu=True, progress=False))
    e = {k: np.asarray(v)[0] for k, v in run.error.items()}
    assert run.t[-1] == pytest.approx(sc.duration)
    return (
        np.hypot(e["pos_n"], e["pos_e"]),
        np.hypot(e["vel_n"], e["vel_e"]),
        np.sqrt(e["att_n"] ** 2 + e["att_e"] ** 2 + e["att_d"] ** 2),
    )


# ---------------------------------------------------------------- 1. two-sample: closed-loop theory
def two_sample_theory(sc, step=0.05):
    """Final horizontal position, velocity and attitude error of the two-sample algorithm predicted
    by theory.

    Source: the exact body-frame velocity increment over an update is int_0^T C_b(t)^b(0) f dt with
    C = I + [alpha x] + 1/2 [alpha x]^2 + ..., alpha = int w; its second-order part 1/2 int alpha x
    (alpha x f) dt equals T^3/6 w x (w x f) for a rate w and specific force f constant over the
    update (Savage 1998, part 1, the second-order velocity rotation term). The two-sample update
    (rotation compensation 1/2 dtheta x dv and sculling, both first order in alpha) omits it, so it
    acts as a specific-force error df^b = -(T^2 / 6) w_ib x (w_ib x f^b). Its rectified part drives
    the Schuler loop.

    Everything else here is independent of the strapdown kernels: the truth (w_ib, f^b, attitude,
    velocity, position) from tests/test_truth.py's IndependentTruth (complex-step rates, DOP853
    position), and the linear phi-angle error model of engine/physics/linear_error.py
    (tests/test_covariance.py checks it against closed forms and a nonlinear mechanization), here
    with the forcing C_b^n df^b on the velocity error and the scenario's vertical channel.
    Propagation: exact (augmented matrix exponential) over each `step` with F and the forcing held
    at the step's mean value. The other two-sample terms vanish or are negligible on the straight
    track: its mid-interval extrapolation and trapezoidal position err by O(T^2) of the jerk (zero
    at constant acceleration), its coning drifts by W sin^2(a) (W T)^4 / 960, ~1e-15 rad/s at the
    sway rates."""
    model = IndependentTruth(sc)
    t = np.arange(int(round(sc.duration / step)) + 1) * step
    lat, lon, h = model.llh(t)
    w_ib, f_b = model.rates_and_forces(t)
    q = model.quat(t)
    profile = {
        "t": t,
        "lat": lat,
        "lon": lon,
        "h": h,
        "vel_ned": model.velocity(t),
        "quat": q,
        "f_b": f_b,
        "omega_ib_b": w_ib,
    }
    zeros = np.zeros(3)
    F = system_matrices(
        profile, {"gyro_noise": zeros, "accel_noise": zeros}, vertical_channel=sc.vertical_channel
    )[0][:, :9, :9]
    T = sc.dt
    forcing = rotate(q, -(T * T / 6.0) * np.cross(w_ib, np.cross(w_ib, f_b)))
    if sc.vertical_channel == "truth":
        forcing[:, 2] = 0.0
    A = np.zeros((len(t) - 1, 10, 10))
    A[:, :9, :9] = 0.5 * (F[:-1] + F[1:])
    A[:, 3:6, 9] = 0.5 * (forcing[:-1] + forcing[1:])
    Phi = expm_batched(A * step)
    x = np.zeros(10)
    x[9] = 1.0
    for P in Phi:
        x = P @ x
    rm, rn = radii(lat[-1], h[-1])
    pos = np.hypot(x[6] * rm, x[7] * rn * np.cos(lat[-1]))
    return pos, np.hypot(x[3], x[4]), np.linalg.norm(x[:3])


# Straight seed case, 2 ms. Measured (CPU) / theory:
#   300 s:  1.185e-3 m / 1.185e-3,  7.771e-6 m/s / 7.77e-6,  2.284e-10 rad / 2.28e-10
#   1450 s: 2.121e-2 m / 2.121e-2,  2.223e-5 m/s / 2.222e-5, 4.102e-9 rad / 4.101e-9   (agreement to
#       0.1%)
# The rectified forcing is mostly along the track: -(T^2/6) w x (w x f) has the part (T^2/6)
# |w_perp|^2 f, and f
# carries the 1.5 m/s^2 along the track: 2.6e-8 m/s^2 east, i.e. a Schuler response 2.6e-8/w_s =
# 2.1e-5 m/s and 2.6e-8 R/g (1 - cos w_s t) = 2.1 cm at 1450 s. (Issue #11 quoted 2.4e-9 rad, 2.3e-5
# m/s, 1.2 cm from another implementation; the figures here are this track's, measured and
# predicted.) Asserted: 5% (the issue asks 20%).
@pytest.mark.parametrize("duration", [300.0, pytest.param(1450.0, marks=pytest.mark.slow)])
def test_two_sample_straight_seed_floor_is_its_closed_loop_theory(tmp_path, duration):
    sc = scenario("seed-paper", "two-sample", 2, duration)
    pos, vel, att = (x[-1] for x in error_free_errors(sc, tmp_path / "run"))
    theory = two_sample_theory(sc)
    measured = np.array([pos, vel, att])
    assert np.all(np.abs(measured / np.array(theory) - 1.0) < 0.05), (measured, theory)


# ------------------------------------------------------------------------------------ 2. high-order
# Halving dt from 20 to 10 ms divides the error by 16 (fourth order: the body-frame increments are
# exact through T^4 per update, the navigation-frame terms by Simpson's rule). Measured (CPU), ratio
# 20 ms / 10 ms of the final horizontal position, velocity and attitude error:   300 s:  seed-paper
# 15.96, 15.99, 16.01;  seed-paper-eq4-literal 16.04, 15.99, 16.01   1450 s: seed-paper 15.99,
# 15.98, 15.95;  seed-paper-eq4-literal 15.93, 15.95, 15.96  (40 -> 20 ms: 15.85-15.92) (300 s at 20
# ms: 2.4e-6 m, 1.7e-8 m/s, 2.1e-11 rad on both cases.) At 2 ms the truncation is below the rounding
# floor of the truth (next test), so the order is measured where the truncation dominates. Asserted:
# 12x.
@pytest.mark.parametrize("name", SEED_CASES)
@pytest.mark.parametrize("duration", [300.0, pytest.param(1450.0, marks=pytest.mark.slow)])
def test_high_order_error_falls_sixteenfold_when_dt_halves(tmp_path, name, duration):
    coarse = np.array(
        [
            x[-1]
            for x in error_free_errors(scenario(name, "high-order", 20, duration), tmp_path / "a")
        ]
    )
    fine = np.array(
        [
            x[-1]
            for x in error_free_errors(scenario(name, "high-order", 10, duration), tmp_path / "b")
        ]
    )
    assert np.all(coarse > 0) and np.all(fine > 0)
    ratio = coarse / fine
    assert np.all(ratio > 12.0), ratio
    observed_order = np.log2(ratio)
    assert np.all((observed_order > 3.6) & (observed_order < 4.4)), observed_order


# Largest error over the run, 2 ms and 1 ms (CPU), horizontal position m, velocity m/s, attitude
# rad:
#   1450 s, 2 ms: seed-paper 3.1e-8, 6.2e-11, 3.7e-14;  seed-paper-eq4-literal 3.6e-8, 9.7e-11,
#       3.6e-14
#   1450 s, 1 ms: seed-paper 3.4e-8, 6.7e-11, 3.2e-14;  seed-paper-eq4-literal 3.5e-8, 8.4e-11,
#       3.2e-14
#   300 s,  2 ms: both 2.3e-9 (one ulp of the longitude), 3.0e-12 / 3.5e-12, 8.6e-15
# Halving dt does not lower these: they are the rounding floor of the truth, not truncation (the 10
# ms errors / 5^4 put the truncation at 2 ms near 1e-8 m, 2-3e-11 m/s, 1e-14 rad, and at 1 ms 16x
# lower). The truth's attitude is A cos(w t + p) with w t up to 1518 rad at 1450 s (314 rad at 300
# s), whose half-ulp is 1.1e-13 rad (2.8e-14): times the 0.26 rad pitch amplitude, 3e-14 rad (7e-15)
# of rounding in the true Euler angles themselves -- the measured attitude floors -- and the same
# relative rounding in the increments the navigation integrates; through the Schuler loop R phi =
# 6.4e6 m x 5e-15 rad is the few 1e-8 m of position. Asserted over 1450 s: the targets
# (1e-10 rad, 1e-7 m/s, 1e-4 m); over 300 s (default suite): 1e-13 rad, 1e-10 m/s, 1e-8 m.
TARGETS = {300.0: (1e-8, 1e-10, 1e-13), 1450.0: (1e-4, 1e-7, 1e-10)}


@pytest.mark.parametrize("name", SEED_CASES)
@pytest.mark.parametrize(
    "dt_ms,duration",
    [
        (2, 300.0),
        pytest.param(2, 1450.0, marks=pytest.mark.slow),
        pytest.param(1, 1450.0, marks=pytest.mark.slow),
    ],
)
def test_high_order_floor_on_the_seed_cases(tmp_path, name, dt_ms, duration):
    pos, vel, att = error_free_errors(
        scenario(name, "high-order", dt_ms, duration), tmp_path / "run"
    )
    floor_pos, floor_vel, floor_att = TARGETS[duration]
    assert np.max(pos) <= floor_pos and np.max(vel) <= floor_vel and np.max(att) <= floor_att, (
        np.max(pos),
        np.max(vel),
        np.max(att),
    )
    # far below the targets: within 10x of the measured rounding floor (stated above)
    if duration == 1450.0:
        assert np.max(pos) < 4e-7 and np.max(vel) < 1e-9 and np.max(att) < 4e-13


def test_high_order_two_sample_floor_ratio_on_the_seed_case(tmp_path):
    """Over 300 s at 2 ms the high-order floor is ~5e5 below two-sample in position (measured
    1.185e-3 m against 2.3e-9 m, the latter one ulp of longitude) and ~1e4 in attitude (2.28e-10 rad
    against 8.6e-15)."""
    two = [
        np.max(x)
        for x in error_free_errors(scenario("seed-paper", "two-sample", 2, 300.0), tmp_path / "a")
    ]
    high = [
        np.max(x)
        for x in error_free_errors(scenario("seed-paper", "high-order", 2, 300.0), tmp_path / "b")
    ]
    assert two[0] > 1e5 * high[0] and two[1] > 1e5 * high[1] and two[2] > 1e4 * high[2], (two, high)


# ---------------------------------------------------------------------- 3. a turn and a moored ship
TURN = (
    (SCENARIOS / "cruise-moderate-sea.toml")
    .read_text()
    .replace('kind = "straight"\nduration = "1800 s"', 'kind = "straight"\nduration = "300 s"')
    .replace('kind = "straight"\nduration = "1620 s"', 'kind = "straight"\nduration = "3120 s"')
)


# 16 kn in sea state ~4 with heave, surge and sway, a 90 deg starboard turn (180 s) from 300 s, and
# the moored ship; 600 s, 2 ms, largest error over the run (CPU), horizontal position m, velocity
# m/s, attitude rad:
#   turn     two-sample 8.1e-6, 4.9e-8, 4.9e-12;   high-order 2.3e-9, 1.2e-11, 9.7e-15
#   moored   two-sample 0.0, 1.9e-10, 2.0e-13;     high-order 0.0, 2.8e-13, 9.0e-16
# (two-sample bit-identical to every earlier version; the former three-sample read 1.6e-7 m, 1.7e-10
# m/s, 4.6e-12 rad on the turn and 0.0, 4.3e-11, 2.0e-13 moored). The segment changes (turn rate and
# centripetal acceleration jump at 300 s and 480 s) cost the high-order update nothing visible:
# besides Ignagni's coning and sculling (as in the former three-sample), only the curvature terms of
# its mid-interval velocity reach back to the previous sub-sample. The moored position reads 0: no
# true motion, and a velocity error this small moves it by less than half an ulp of the latitude.
# Asserted: 10x.
TURN_MOORED_FLOORS = {
    ("turn", "two-sample"): (8.1e-5, 4.9e-7, 4.9e-11),
    ("turn", "high-order"): (2.3e-8, 1.2e-10, 9.7e-14),
    ("moored", "two-sample"): (1e-9, 1.9e-9, 2.0e-12),
    ("moored", "high-order"): (1e-9, 2.8e-12, 9.0e-15),
}


@pytest.mark.parametrize("name,algorithm", list(TURN_MOORED_FLOORS))
def test_turn_and_moored_floors(tmp_path, name, algorithm):
    sc = scenario(
        "cruise-moderate-sea" if name == "turn" else "moored",
        algorithm,
        2,
        600.0,
        text=TURN if name == "turn" else None,
    )
    if name == "turn":  # the turn lies inside the run
        assert [(s.kind, s.duration) for s in sc.segments[:2]] == [
            ("straight", 300.0),
            ("turn", 180.0),
        ]
    pos, vel, att = error_free_errors(sc, tmp_path / "run")
    floor_pos, floor_vel, floor_att = TURN_MOORED_FLOORS[name, algorithm]
    assert np.max(pos) < floor_pos and np.max(vel) < floor_vel and np.max(att) < floor_att, (
        np.max(pos),
        np.max(vel),
        np.max(att),
    )


# ----------------------------------------------------------------- 4. the high-order state is exact
# The compensated-summation residues are part of the carried state: a high-order run is
# bit-identical whatever the time chunking, shard size and thread count, and between the shared and
# per-ship truth modes (on the CPU), as the two-sample runs are (tests/test_engine.py). Noisy IMU
# (cruise, 6 ships, random phases; seed, 4 ships, shared).
@pytest.mark.parametrize(
    "variant", [{"epoch_chunk": 7}, {"epoch_chunk": 1, "shard_ships": 1, "threads": 1}]
)
def test_high_order_runs_are_bit_identical_whatever_the_plan(tmp_path, variant):
    from test_engine import assert_bit_identical, store_arrays

    sc = scenario("cruise-moderate-sea", "high-order", 2, 20.0).with_overrides(ships=6)
    ref = store_arrays(
        run_fleet(sc, tmp_path / "ref", device="cpu", record_imu=(0, 4), progress=False)
    )
    other = store_arrays(
        run_fleet(sc, tmp_path / "run", device="cpu", record_imu=(0, 4), progress=False, **variant)
    )
    assert_bit_identical(ref, other)


def test_high_order_shared_and_per_ship_truth_give_the_same_bits(tmp_path):
    from test_engine import assert_bit_identical, store_arrays

    sc = scenario("seed-paper", "high-order", 2, 20.0).with_overrides(ships=4)
    shared = store_arrays(
        run_fleet(sc, tmp_path / "a", device="cpu", truth="shared", progress=False)
    )
    per_ship = store_arrays(
        run_fleet(sc, tmp_path / "b", device="cpu", truth="per-ship", progress=False)
    )
    assert_bit_identical(shared, per_ship)
