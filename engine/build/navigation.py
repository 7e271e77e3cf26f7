"""The navigation side of a scenario for the kernels: the estimator ([filter]:
kernels/estimator.py EstimatorModel), the alignment ([alignment]: kernels/alignment.py
AlignmentModel) and the damping loops ([damping]: kernels/damping.py DampingModel). The aiding
sources they read come from build/aiding.py."""

from __future__ import annotations

import numpy as np

from ..devices import warp
from ..physics.choices import VerticalChannel
from ..scenario import Scenario
from .config import updates


def _v3(values, power=1):
    wp = warp()
    return wp.vec3d(*(float(x) ** power for x in values))


def build_estimator(sc: Scenario):
    """What the filter assumes (kernels/estimator.py EstimatorModel): its states, the covariance
    propagation rate, the IMU noise models and the initial variances."""
    from fleetins.kernels.estimator import EstimatorModel

    f = sc.filter
    m = EstimatorModel()
    m.n_states = f.n_states
    m.sf_gyro = m.sf_accel = m.sf_log = m.sf_mis = 0
    first = f.states
    for name, field_, size in (
        ("gyro", "sf_gyro", 3),
        ("accel", "sf_accel", 3),
        ("log", "sf_log", 1),
        ("log_misalignment", "sf_mis", 3),
    ):  # the state order of SCALE_FACTOR_STATES
        if name in f.scale_factor_states:
            setattr(m, field_, first)
            first += size
    m.p0_gyro_scale, m.p0_accel_scale = (
        _v3(f.gyro_scale_factor_sigma, 2),
        _v3(f.accel_scale_factor_sigma, 2),
    )
    m.p0_log_scale = float(f.log_scale_factor_sigma) ** 2
    m.p0_log_mis = float(f.log_misalignment_sigma) ** 2
    m.prop_every = f.every
    m.prop_dt = f.every * sc.dt
    m.q_gyro, m.q_accel = _v3(f.gyro_noise, 2), _v3(f.accel_noise, 2)
    m.q_gyro_bias, m.q_accel_bias = _v3(f.gyro_bias_drift, 2), _v3(f.accel_bias_drift, 2)
    m.p0_att, m.p0_vel, m.p0_pos = (
        _v3(f.attitude_sigma, 2),
        _v3(f.velocity_sigma, 2),
        _v3(f.position_sigma, 2),
    )
    m.p0_gyro_bias, m.p0_accel_bias = _v3(f.gyro_bias_sigma, 2), _v3(f.accel_bias_sigma, 2)
    m.vertical_free = int(sc.vertical_channel == VerticalChannel.FREE.label)
    return m


def build_alignment(sc: Scenario):
    """The alignment (kernels/alignment.py AlignmentModel): its schedule as update counts and its
    variances; all zero without [alignment] (coarse 0: none)."""
    from fleetins.kernels.alignment import AlignmentModel

    a = sc.alignment
    m = AlignmentModel()
    m.coarse = updates(a.coarse, sc.dt, "nearest") if a else 0
    m.end = updates(a.duration, sc.dt, "nearest") if a else 0
    zero = (0.0, 0.0, 0.0)
    m.r_position, m.r_velocity = (
        _v3(a.position_noise if a else zero, 2),
        _v3(a.velocity_noise if a else zero, 2),
    )
    level, heading = (a.level_sigma, a.heading_sigma) if a else (0.0, 0.0)
    m.p0_att = _v3((level, level, heading), 2)
    m.p0_vel, m.p0_pos = m.r_velocity, m.r_position
    return m


def build_damping(sc: Scenario, device: str):
    """The damping loops (kernels/damping.py DampingModel): the vertical gains from the time
    constant (the multiple root at -1/tau; the gravity gradient is added in the kernel at the
    navigated point), the off windows as update counts. Their references are the log / DVL and
    depth sources of build/aiding.py."""
    wp = warp()
    from fleetins.kernels.damping import DampingModel

    d = sc.damping
    m = DampingModel()
    m.horizontal = int(d.horizontal)
    m.damping_ratio = float(d.damping_ratio)
    m.frequency_ratio = float(d.frequency_ratio)
    first = [updates(o.start, sc.dt) for o in d.off] or [0]
    end = [updates(o.stop, sc.dt) for o in d.off] or [0]
    m.n_off = len(d.off)
    m.off_first = wp.array(np.asarray(first, dtype=np.int64), dtype=wp.int64, device=device)
    m.off_end = wp.array(np.asarray(end, dtype=np.int64), dtype=wp.int64, device=device)
    m.vertical = int(d.vertical)
    tau = float(d.vertical_time_constant)
    if d.vertical_order == 3:
        m.k1, m.k2, m.k3 = 3.0 / tau, 3.0 / tau**2, 1.0 / tau**3
    else:
        m.k1, m.k2, m.k3 = 2.0 / tau, 1.0 / tau**2, 0.0
    return m
