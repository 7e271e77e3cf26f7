"""The slaves of a [transfer] scenario on a device (kernels/transfer.py): each slave's world (its
sensors, mounting, flexure, and the trajectory model of its deck point) and its filter's model."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..devices import warp
from ..physics import philox, streams
from ..physics.attitude import quat_from_rotvec, quat_mul
from ..physics.draws import draw_sensors
from ..physics.flexure import FlexureSpec as FlexureProcess
from ..physics.flexure import discretize, flexure_model
from ..physics.sensor_model import uses_full_model
from ..scenario import Scenario
from ..scenario.estimator import bias_drift, initial_bias_sigma
from ..scenario.transfer import SlaveSpec
from .config import wp_vec
from .imu import build_imu
from .motion import build_motion


def slave_units(ships: np.ndarray, s: int) -> np.ndarray:
    """Unit ids of slave s of the given ships: every stream of the slave is its own."""
    return np.asarray(ships, dtype=np.int64) + (s + 1) * streams.SLAVE_UNIT


def slave_scenario(sc: Scenario, slave: SlaveSpec) -> Scenario:
    """The scenario as the slave's sensors and deck point see it: its triads and its lever arm
    from the centre of rotation (the master's plus the slave's, the static flexure's deflection
    included)."""
    arm = np.asarray(sc.lever_arm) + np.asarray(slave.lever_arm)
    arm = arm + slave.arm_factor * np.cross(np.asarray(slave.static_flexure), slave.lever_arm)
    return dataclasses.replace(
        sc, gyro=slave.gyro, accel=slave.accel, lever_arm=tuple(float(x) for x in arm)
    )


def flexure_process(slave: SlaveSpec) -> FlexureProcess:
    """The Gauss-Markov part of the slave's flexure over its knot interval."""
    f = slave.flexure
    tau = [t if t > 0.0 else 1.0 for t in f.correlation_time]  # axes without flexure: any tau
    return FlexureProcess.from_correlation_time(f.sigma, tau, f.knot_interval)


def flexure_model_process(slave: SlaveSpec, interval: float) -> FlexureProcess:
    """The filter's model of the flexure over the filter step."""
    f = slave.flexure
    return FlexureProcess(f.model_sigma, f.model_frequency, f.model_damping_ratio, interval)


def sea_flexure(sc: Scenario, slave: SlaveSpec, ships: np.ndarray, dispersion: dict, device: str):
    """The sea-driven bend of the slave's section against the master's (kernels/sea_flexure.py):
    the ships' own wave components and phases, the master at imu.lever_arm x from midship."""
    from fleetins.kernels.sea_flexure import sea_flexure_struct

    f = slave.flexure
    if not f.sea_on:
        return sea_flexure_struct(None, device)
    from ..physics.hull_flexure import flexure_amplitudes
    from ..physics.sea import ship_components

    keyed = ships if sc.sea.phases == "per-ship" else np.zeros_like(ships)
    comp = ship_components(sc.sea, sc.seed, keyed)
    x_master = float(sc.lever_arm[0])
    values = flexure_amplitudes(
        sc.sea,
        comp,
        dispersion["sea_phase"],
        x_master,
        x_master + float(slave.lever_arm[0]),
        sigma=f.sea_sigma if f.sea_sigma > 0.0 else None,
        stiffness=f.bending_stiffness if f.sea_sigma <= 0.0 else None,
    )
    return sea_flexure_struct(values, device)


def draw_mounting(sc: Scenario, slave: SlaveSpec, units: np.ndarray) -> np.ndarray:
    """Each unit's mounting misalignment (a rotation vector, rad), drawn from its own stream."""
    z = philox.standard_normals(sc.seed, units, streams.domain("slave_mounting"), 3)
    return z * np.asarray(slave.mounting_sigma)[None, :]


def constant_misalignment(mounting: np.ndarray, slave: SlaveSpec) -> np.ndarray:
    """C_c = C(mu) C(theta_s) as quaternions [unit, 4]."""
    return quat_mul(quat_from_rotvec(mounting), quat_from_rotvec(np.asarray(slave.static_flexure)))


def build_slave(
    sc: Scenario, slave: SlaveSpec, s: int, ships: np.ndarray, dispersion: dict, device: str
):
    """(SlaveWorld, the slave's Motion, its drawn sensor constants, full sensor model) of slave s
    of the given ships."""
    wp = warp()
    from fleetins.kernels.flexure import FlexureModel, model_struct
    from fleetins.kernels.transfer import SlaveWorld

    ssc = slave_scenario(sc, slave)
    units = slave_units(ships, s)
    sensors = draw_sensors(ssc, units)
    world = SlaveWorld()
    world.imu = build_imu(ssc, sensors, device)
    world.unit0 = int(units[0])
    q = constant_misalignment(draw_mounting(sc, slave, units), slave)
    world.mounting = wp.array(np.ascontiguousarray(q), dtype=wp.quatd, device=device)
    world.lever = wp.vec3d(*slave.lever_arm)
    world.arm = wp.vec3d(*ssc.lever_arm)
    world.arm_factor = float(slave.arm_factor)
    world.flexure = (
        model_struct(flexure_model(flexure_process(slave), sc.dt))
        if slave.flexure.on
        else FlexureModel()
    )
    world.sea = sea_flexure(sc, slave, ships, dispersion, device)
    return world, ssc, sensors, uses_full_model(slave.gyro, slave.accel)


def slave_motion(ssc: Scenario, dispersion: dict, device: str):
    """The trajectory model of the slave's deck point (its own sea cache)."""
    return build_motion(ssc, dispersion, device)


def build_transfer_model(sc: Scenario, slave: SlaveSpec):
    """What the slave's filter assumes: the configured sensor terms (as the aided filter's
    defaults: engine/scenario/estimator.py), the link and master errors, the mounting and the
    flexure as the world has them (the filter's flexure model matches the world's)."""
    from fleetins.kernels.transfer import N_FLEX, N_RIGID, TransferModel

    t = sc.transfer
    m = TransferModel()
    m.flex = int(slave.flexure_states)
    n = N_FLEX if slave.flexure_states else N_RIGID
    m.mv = n if t.master_states else 0
    m.n_states = n + (3 if t.master_states else 0)
    m.mv_phi, m.mv_qd, m.p0_mv = 0.0, wp_vec((0.0, 0.0, 0.0)), wp_vec((0.0, 0.0, 0.0))
    if t.master_states:
        phi = float(np.exp(-t.interval / t.master_velocity_correlation_time))
        var = np.square(t.master_velocity_sigma)
        m.mv_phi = phi
        m.mv_qd = wp_vec(var * (1.0 - phi * phi))  # the exact discrete first-order process
        m.p0_mv = wp_vec(var)
    m.attitude = int(t.attitude_matching)
    m.rate = int(t.rate_matching)
    m.link_every = t.every
    m.link_dt = t.interval
    m.lever = wp_vec(slave.lever_arm)
    m.arm_factor = float(slave.arm_factor)
    r_vel, r_att = t.measurement_variances()
    m.r_vel = wp_vec(r_vel)
    m.r_att = wp_vec(r_att)
    # the rate at the end of an update from its two half-increments, (3 dtheta2 - dtheta1) / dt:
    # white noise of variance (9 + 1) N^2 (dt / 2) / dt^2 = 5 N^2 / dt per gyro, slave and master
    master_noise = np.zeros(3) if t.master == "perfect" else np.square(sc.gyro.noise_density)
    m.r_rate = wp_vec(5.0 * (np.square(slave.gyro.noise_density) + master_noise) / sc.dt)
    m.q_gyro = wp_vec(np.square(slave.gyro.noise_density))
    m.q_accel = wp_vec(np.square(slave.accel.noise_density))
    m.q_gyro_bias = wp_vec(np.square(bias_drift(slave.gyro)))
    m.q_accel_bias = wp_vec(np.square(bias_drift(slave.accel)))
    # the start's attitude error is B (mu + theta) to first order; the closed-loop corrections of
    # mu and phi compose (rotation vectors) at second order, |mu|^2 / 2, an independent part the
    # linear model cannot carry: a direction the motion never observes (the vertical on a calm
    # straight course) would otherwise keep a variance of rounding against a true error of
    # arcminutes
    linearisation = (0.5 * float(np.sum(np.square(slave.mounting_sigma)))) ** 2
    m.p0_att = wp_vec(
        np.square(t.link_attitude_noise) + np.square(t.master_attitude_sigma) + linearisation
    )
    m.p0_vel = wp_vec(np.square(t.link_velocity_noise) + np.square(t.initial_velocity_sigma))
    m.p0_gyro_bias = wp_vec(np.square(initial_bias_sigma(slave.gyro)))
    m.p0_accel_bias = wp_vec(np.square(initial_bias_sigma(slave.accel)))
    m.p0_mis = wp_vec(np.square(slave.mounting_sigma))
    zero = (0.0, 0.0, 0.0)
    for name in ("p0_angle", "p0_rate", "f00", "f01", "f10", "f11", "qd00", "qd01", "qd11"):
        setattr(m, name, wp_vec(zero))
    if slave.flexure.on and not slave.flexure_states:
        # an unmodelled Gauss-Markov flexure still enters the start (phi0, dv0) with its
        # stationary variance
        d = discretize(flexure_process(slave))
        m.p0_angle = wp_vec(d.p_stat[:, 0, 0])
        m.p0_rate = wp_vec(d.p_stat[:, 1, 1])
    if slave.flexure_states:
        d = discretize(flexure_model_process(slave, t.interval))
        m.p0_angle = wp_vec(d.p_stat[:, 0, 0])
        m.p0_rate = wp_vec(d.p_stat[:, 1, 1])
        m.f00, m.f01 = wp_vec(d.phi[:, 0, 0]), wp_vec(d.phi[:, 0, 1])
        m.f10, m.f11 = wp_vec(d.phi[:, 1, 0]), wp_vec(d.phi[:, 1, 1])
        m.qd00, m.qd01, m.qd11 = wp_vec(d.qd[:, 0, 0]), wp_vec(d.qd[:, 0, 1]), wp_vec(d.qd[:, 1, 1])
    return m


def slave_arrays(n: int, device: str):
    """A slave's carried state for n ships (kernels/transfer.py SlaveArrays)."""
    wp = warp()
    from fleetins.kernels.estimator import N_ENTRIES, FilterArrays, FilterState
    from fleetins.kernels.flexure import FlexureState
    from fleetins.kernels.imu import SensorState
    from fleetins.kernels.strapdown import NavState
    from fleetins.kernels.trajectory import TruthState
    from fleetins.kernels.transfer import SlaveArrays, TransferState

    with wp.ScopedDevice(device):
        a = SlaveArrays()
        a.truth = wp.empty(n, dtype=TruthState)
        a.nav = wp.empty(n, dtype=NavState)
        a.sensor = wp.zeros(n, dtype=SensorState)
        a.flex = wp.zeros(n, dtype=FlexureState)
        a.est = wp.zeros(n, dtype=TransferState)
        f = FilterArrays()
        f.state = wp.zeros(1, dtype=FilterState)
        f.cov = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
        f.work_a = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
        f.work_b = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
        a.filt = f
    return a
