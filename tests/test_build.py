"""The build floor (engine/build/) and the tables it shares with the kernels: the one rule of
seconds -> update counts against the grid arithmetic written out, the stream table of
engine/physics/streams.py against the words the kernels are compiled with, the aiding kinds, and
the advance kernels' one naming rule."""

from pathlib import Path

import numpy as np
import pytest

from fleetins.engine.build.config import updates
from fleetins.engine.physics import philox, streams
from fleetins.engine.physics.choices import AidingKind


@pytest.mark.parametrize("dt", [0.002, 0.01, 0.1])
def test_updates_are_the_grid_counts(dt):
    """A window's first update is the first k with k dt >= t and its last the last with k dt <= t
    (exact rationals: t on the grid up to one ulp counts as on it), "nearest" the nearest; arrays
    and scalars alike."""
    k = np.arange(0, 2000)
    on_grid = k * dt  # k dt rounded: within an ulp of the grid
    assert np.array_equal(updates(on_grid, dt, "first"), k)
    assert np.array_equal(updates(on_grid, dt, "last"), k)
    assert np.array_equal(updates(on_grid, dt, "nearest"), k)
    between = (k + 0.3) * dt
    assert np.array_equal(updates(between, dt, "first"), k + 1)
    assert np.array_equal(updates(between, dt, "last"), k)
    assert np.array_equal(updates(between, dt, "nearest"), k)
    assert updates(7 * dt, dt) == 7 and isinstance(updates(7 * dt, dt), int)
    with pytest.raises(ValueError, match="rule"):
        updates(1.0, dt, "up")


def test_stream_table_is_what_kernels_and_twins_read():
    """Every stream word the kernels are compiled with, and every domain the numpy twins draw from,
    is the table's; no two streams of a domain share a draw index."""
    from fleetins.kernels import aiding, imu

    assert imu.NOISE_STREAM_GYRO == streams.word("gyro_noise")
    assert imu.NOISE_STREAM_ACCEL == streams.word("accel_noise")
    assert imu.PROCESS_STREAM_GYRO == streams.word("gyro_process")
    assert imu.PROCESS_STREAM_ACCEL == streams.word("accel_process")
    for constant, name in (
        (aiding.AIDING_STREAM, "gnss_noise"),
        (aiding.BODY_VELOCITY_STREAM, "body_velocity_noise"),
        (aiding.DEPTH_STREAM, "depth_noise"),
        (aiding.BODY_VELOCITY_ERROR_STREAM, "body_velocity_errors"),
        (aiding.GNSS_BIAS_START_STREAM, "gnss_bias_start"),
        (aiding.GNSS_BIAS_STEP_STREAM, "gnss_bias_step"),
        (aiding.HEADING_STREAM, "heading_noise"),
        (aiding.HEADING_BIAS_STREAM, "heading_bias"),
    ):
        assert int(constant) == streams.word(name), name
    domains = {v: k for k, v in vars(philox).items() if k.startswith("DOMAIN_")}
    assert sorted(domains) == sorted(streams.DOMAINS.values())
    used = {}
    for name, s in streams.STREAMS.items():
        for d in range(s.first, s.first + s.count):
            assert (s.domain, d) not in used, (name, used.get((s.domain, d)))
            used[(s.domain, d)] = name
        assert streams.word(name, s.count - 1) == int(philox.stream_id(streams.domain(name), d))
    with pytest.raises(ValueError, match="outside"):
        streams.word("depth_noise", 1)


def test_aiding_kinds_are_the_scenario_labels():
    from fleetins.engine.scenario import load_scenario

    assert AidingKind.labels() == ("gnss", "log", "dvl", "depth", "heading")
    sc = load_scenario(Path(__file__).resolve().parent.parent / "scenarios/cruise-dvl-aided.toml")
    assert {AidingKind.from_label(a.kind) for a in sc.aiding} >= {AidingKind.GNSS, AidingKind.DVL}


def test_kernel_names_follow_one_rule():
    from fleetins.engine.physics.choices import Algorithm
    from fleetins.kernels.fleet import (
        DAMPING,
        ESTIMATOR,
        FULL,
        SHARED,
        Variant,
        kernel_name,
    )
    from fleetins.kernels.trajectory import GENERIC

    assert kernel_name(Variant()) == "fleet_advance"
    assert kernel_name(Variant(truth=SHARED, sense=FULL)) == "fleet_advance_shared_full"
    high = Variant(correct=ESTIMATOR, sense=FULL, algorithm=Algorithm.HIGH_ORDER)
    assert kernel_name(high) == "fleet_advance_aided_full_high_order"
    assert kernel_name(Variant(correct=DAMPING, reload_constants=True)) == (
        "fleet_advance_damped_reload"
    )
    assert Variant(truth=SHARED, motion=GENERIC).product
    with pytest.raises(ValueError, match="per-ship truth"):
        Variant(truth=SHARED, correct=ESTIMATOR)
