"""Log, DVL and depth aiding of the per-ship Kalman filter (kernels/aiding.py body_velocity_fix,
depth_fix): the measurement Jacobian against finite differences of the measurement function (float64
numpy, exact rotations, no code shared with the kernel), the consistency of a fleet aided by DVL and
depth only, and bad input."""

import numpy as np
import pytest

from fleetins.engine.scenario import ScenarioError
from aided_fixtures import (
    DVL_AIDED,
    aided_buffers,
    cruise,
    dvl_cruise,
    nees_band,
    rot as _rot,
    run_epochs,
)

# --- measurement Jacobian
# --------------------------------------------------------------------------------------


def _predicted(C_true, v_true, phi, dv):
    """Body velocity the filter predicts with attitude error phi and velocity error dv, per the
    filter's error definition C_b^n(nav) = exp(-[phi x]) C_b^n(true) (to first order I - [phi x]),
    v_nav = v + dv."""
    C_nav = _rot(-np.asarray(phi)) @ C_true
    return C_nav.T @ (v_true + dv)


def _kernel_jacobian_rows(C, v):
    import warp as wp

    from fleetins.kernels.aiding import body_velocity_jacobian

    @wp.kernel
    def rows(
        C: wp.array(dtype=wp.mat33d), v: wp.array(dtype=wp.vec3d), out: wp.array2d(dtype=wp.float64)
    ):
        a = wp.tid()
        h = body_velocity_jacobian(C[0], v[0], a)
        for k in range(15):
            out[a, k] = h[k]

    out = wp.zeros((3, 15), dtype=wp.float64, device="cpu")
    wp.launch(
        rows,
        dim=3,
        inputs=[
            wp.array([C], dtype=wp.mat33d, device="cpu"),
            wp.array([v], dtype=wp.vec3d, device="cpu"),
            out,
        ],
        device="cpu",
    )
    return out.numpy()


def test_body_velocity_jacobian_matches_finite_differences():
    """H of the log / DVL (attitude-error and velocity-error columns; zero elsewhere) equals central
    differences of the exact measurement function C_n^b(nav) v_nav in phi and dv to 1e-7 relative,
    at random attitudes and velocities."""
    rng = np.random.default_rng(11)
    for _ in range(4):
        C = _rot(rng.normal(size=3))
        v = rng.normal(scale=6.0, size=3)
        H = _kernel_jacobian_rows(C, v)
        fd = np.zeros((3, 15))
        h = 1e-6
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            plus = _predicted(C, v, e[:3], e[3:])
            minus = _predicted(C, v, -e[:3], -e[3:])
            fd[:, k] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(H, fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())
        assert not H[:, 6:].any()


# --- consistency of a fleet aided by DVL and depth only
# ----------------------------------------------------------


@pytest.fixture(scope="module")
def dvl_fleet():
    sc = dvl_cruise(ships=200, duration="300 s", output="10 s")
    return sc, run_epochs(sc)


def test_dvl_aided_fleet_nees_inside_chi_square_band(dvl_fleet):
    """Exact models (no scale factor or misalignment), small errors, no GNSS: the fleet-mean NEES
    over the 15 states (vertical channel free, aided by depth) lies inside the chi-square 99% band
    at >= 90% of the epochs; every NEES is finite."""
    sc, buf = dvl_fleet
    nees = aided_buffers(buf)["consistency/nees"]
    assert np.isfinite(nees).all()
    lo, hi = nees_band(sc.ships, 15)
    mean = nees.mean(axis=1)
    assert ((mean >= lo) & (mean <= hi)).mean() >= 0.9, (lo, hi, mean)


def test_dvl_bounds_velocity_but_not_horizontal_position(dvl_fleet):
    """Theory of velocity aiding: the velocity error is observed directly (H_dv = C_n^b, full rank
    for a DVL), so after the first fixes its filter sigma stays below the DVL noise (0.01 m/s per
    axis, averaged over fixes) and the fleet's sample sigma of each velocity error lies in the
    chi-square 99.9% band of the filter's; the horizontal position error is not observed (no
    measurement depends on it): its filter sigma never falls below its initial value and the sample
    sigma does not shrink; depth bounds the down position below its noise (0.1 m)."""
    from fleetins.engine.physics.channels import row
    from fleetins.reports.theory import chi2_band

    sc, buf = dvl_fleet
    aid = aided_buffers(buf)
    for ch in ("vel_n", "vel_e", "vel_d"):
        sigma = aid[f"sigma/{ch}"]
        assert (sigma[1:] < 0.01).all(), (ch, sigma.mean(axis=1))
        pred = np.sqrt((sigma**2).mean(axis=1))
        lo, hi = chi2_band(sc.ships, pred, level=0.999)
        sample = buf[row("error", ch)].std(axis=1, ddof=1)
        assert ((sample >= lo) & (sample <= hi)).mean() >= 0.9, (ch, np.c_[sample, pred])
    for ch in ("pos_n", "pos_e"):
        sigma = aid[f"sigma/{ch}"].mean(axis=1)
        assert (sigma >= sigma[0] * (1 - 1e-9)).all(), (ch, sigma)
        sample = buf[row("error", ch)].std(axis=1, ddof=1)
        assert sample[-1] > 0.9 * sample[0], (ch, sample)
    assert (aid["sigma/pos_d"][1:] < 0.1).all()


def test_log_scale_factor_is_the_drawn_one():
    """A forward log with a 1 % per-ship scale factor, trusted by the filter (tiny assumed noise):
    the navigation velocity follows the log, so each ship's along-track velocity error at the end is
    its scale-factor error times the speed (10 m/s), the draw taken independently from the numpy
    Philox twin (domain 7, draw 6, counter 0)."""
    from fleetins.engine.physics import philox
    from fleetins.engine.physics.channels import row

    text = DVL_AIDED.replace('kind = "dvl"', 'kind = "log"').replace(
        'velocity_noise = "0.01 m/s"', 'velocity_noise = "0.001 m/s"'
    )
    sc = cruise(
        text.format(errors='scale_factor_sigma = "1 %"'),
        ships=16,
        duration="120 s",
        output="20 s",
        vertical="free",
    )
    buf = run_epochs(sc)
    course = np.radians(30.0)
    along = (
        np.cos(course) * buf[row("error", "vel_n")][-1]
        + np.sin(course) * buf[row("error", "vel_e")][-1]
    )
    scale, _ = philox.normal_pair(
        sc.seed, np.arange(sc.ships), 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)
    )
    np.testing.assert_allclose(along, 0.01 * scale * 10.0, atol=0.01)
    assert np.corrcoef(along, scale)[0, 1] > 0.95


def _body_velocity(buf, group, e):
    """(ships, 3) velocity in body axes C_n^b v from the stored Euler angles (C_b^n = Rz(heading)
    Ry(pitch) Rx(roll)) and NED velocity at epoch e."""
    from fleetins.engine.physics.channels import row

    r, p, y = (buf[row(group, c)][e] for c in ("roll", "pitch", "heading"))
    v = np.stack([buf[row(group, c)][e] for c in ("vel_n", "vel_e", "vel_d")], axis=-1)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    C = np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )
    return np.einsum("sji,sj->si", C, v)


def test_dvl_misalignment_is_the_drawn_one():
    """A DVL with a 5 mrad per-ship misalignment, trusted by the filter (tiny assumed noise, no
    lever arm): after the fixes the navigated velocity in its own body axes equals what the DVL
    reports, so its difference from the true body velocity is -mu x v_b (the sensor axes turned by
    mu), mu drawn independently from the numpy Philox twin (domain 7: draw 6 second value, draw 7
    both values, counter 0); starboard and down components at the end."""
    from fleetins.engine.physics import philox

    text = DVL_AIDED.replace('velocity_noise = "0.01 m/s"', 'velocity_noise = "0.001 m/s"').replace(
        'lever_arm = ["5 m", "1 m", "3 m"]', ""
    )
    sc = cruise(
        text.format(errors='misalignment_sigma = "5 mrad"'),
        ships=16,
        duration="120 s",
        output="20 s",
        vertical="free",
    )
    buf = run_epochs(sc)
    e = sc.epochs - 1
    diff = _body_velocity(buf, "nav", e) - _body_velocity(buf, "truth", e)
    ships = np.arange(sc.ships)
    _, mu_x = philox.normal_pair(sc.seed, ships, 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6))
    mu_y, mu_z = philox.normal_pair(
        sc.seed, ships, 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 7)
    )
    mu = 5e-3 * np.stack([mu_x, mu_y, mu_z], -1)
    expected = -np.cross(mu, _body_velocity(buf, "truth", e))
    np.testing.assert_allclose(diff[:, 1:], expected[:, 1:], atol=0.005)
    for a in (1, 2):
        assert np.corrcoef(diff[:, a], expected[:, a])[0, 1] > 0.95, (
            a,
            np.c_[diff[:, a], expected[:, a]],
        )


# --- bad input
# -------------------------------------------------------------------------------------------------

BAD_LOG = [
    ('kind = "dvl"', 'kind = "log"\naxes = "xyz"', "aiding[0].axes", "forward axis only"),
    (
        'velocity_noise = "0.01 m/s"',
        'velocity_noise = "-0.01 m/s"',
        "aiding[0].velocity_noise",
        ">= 0",
    ),
    ('velocity_noise = "0.01 m/s"', 'velocity_noise = "0 m/s"', "aiding[0].velocity_noise", "> 0"),
    (
        'velocity_noise = "0.01 m/s"',
        'position_noise = "1 m"',
        "aiding[0].position_noise",
        "not a key of kind",
    ),
    (
        'rate = "1 Hz"\nvelocity_noise',
        'rate = "25 Hz"\nvelocity_noise',
        "aiding[0].rate",
        "propagation interval",
    ),
    (
        'rate = "1 Hz"\nvelocity_noise',
        'rate = "3 Hz"\nvelocity_noise',
        "aiding[0].rate",
        "whole multiple of run.dt",
    ),
    ("{errors}", 'scale_factor_sigma = "-1 %"', "aiding[0].scale_factor_sigma", ">= 0"),
    ("{errors}", 'misalignment_sigma = "-1 mrad"', "aiding[0].misalignment_sigma", ">= 0"),
    (
        "{errors}",
        'outage = [ { start = "10 s", duration = "1 s" } ]',
        "aiding[0].outage",
        "use start and stop",
    ),
    ("{errors}", 'stop = "400 s"', "aiding[0].stop", "after the end of the run"),
    ('depth_noise = "0.1 m"', 'depth_noise = "-0.1 m"', "aiding[1].depth_noise", "> 0"),
    ('depth_noise = "0.1 m"', 'depth_noise = "0 m"', "aiding[1].depth_noise", "> 0"),
    (
        'depth_noise = "0.1 m"',
        'depth_noise = "0.1 m"\nlever_arm = "1 m"',
        "aiding[1].lever_arm",
        "not a key of kind",
    ),
    ("[filter]", '[filter]\nbody_velocity_noise = "0 m/s"', "filter.body_velocity_noise", "> 0"),
    ("[filter]", '[filter]\ndepth_noise = "-1 m"', "filter.depth_noise", ">= 0"),
    (
        "[filter]",
        '[[aiding]]\nkind = "log"\nrate = "1 Hz"\nvelocity_noise = "0.1 m/s"\n[filter]',
        "aiding[2].kind",
        "one log or dvl source at most",
    ),
]


@pytest.mark.parametrize("old, new, key, words", BAD_LOG)
def test_bad_log_input_names_file_and_key(old, new, key, words):
    assert old in DVL_AIDED
    text = DVL_AIDED.replace(old, new).replace("{errors}", "")
    with pytest.raises(ScenarioError) as err:
        cruise(text, duration="300 s", vertical="free")
    assert err.value.key == key and words in err.value.message, str(err.value)
    assert str(err.value).startswith("cruise.toml: " + key)


def test_depth_needs_a_free_vertical_channel():
    with pytest.raises(ScenarioError) as err:
        dvl_cruise(duration="300 s", vertical="truth")
    assert err.value.key == "run.vertical_channel" and "depth" in err.value.message


def test_cli_rejects_a_bad_log_with_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys

    from aided_fixtures import CRUISE

    path = tmp_path / "bad.toml"
    path.write_text(
        CRUISE.format(
            ships=2,
            duration="60 s",
            dt="10 ms",
            output="10 s",
            vertical="free",
            extra=DVL_AIDED.replace('kind = "dvl"', 'kind = "log"\naxes = "xyz"').replace(
                "{errors}", ""
            ),
        )
    )
    out = subprocess.run(
        [sys.executable, "-m", "fleetins.engine.cli", "check", str(path), "--no-estimate"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "aiding[0].axes" in lines[0] and "Traceback" not in out.stderr, (
        out.stderr
    )
