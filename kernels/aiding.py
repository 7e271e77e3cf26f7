"""The aiding sources of the per-ship filter and of the damping loops, one struct per source (its
schedule, its errors in the world, the filter's R for it) and, per source, what it measures
(`measured_*`, from the counter-RNG streams of engine/physics/streams.py at the fix's update count,
so a ship's fixes do not depend on its shard or launch) and its rows (z, H, R) through the
estimator's `row_update` / `scalar_update` (kernels/estimator.py). The fleet kernel dispatches the
sources in one place (kernels/fleet.py `aiding_fixes`).

GNSS fixes are the truth plus white noise ("gnss_noise"). A log (forward axis) or DVL (three body
axes) measures the velocity over ground of its own point in its axes, with a per-ship scale factor
and misalignment (`body_velocity_fix`, "body_velocity_noise" and "body_velocity_errors"); a depth
sensor the depth of the IMU point (`depth_fix`, "depth_noise"). The scale factor is a filter state
only with "log", the misalignment only with "log_misalignment". A GNSS antenna on a lever arm, or a
GNSS position bias, takes `antenna_update` instead: the fix is the antenna's position and velocity,
the filter's h(x) carries its own lever arm (C_b^n l and its attitude Jacobian). The bias
(`gnss_bias_advance`: first-order Gauss-Markov or random walk per ship, "gnss_bias_start" and
"gnss_bias_step") and a heading reference's constant bias (`heading_fix`, "heading_noise" and
"heading_bias") are not filter states: the filter is told them as white noise through an inflated R
(the default of filter.position_noise and filter.heading_noise), which keeps the state a fixed
state vector and every other scenario's kernel path unchanged, at the price the NEES shows when the
bias is correlated over many fixes (tests/test_aided_gnss.py). Outage windows are per ship
([outage, ship] update counts; drawn ones from engine/physics/draws.py draw_outages)."""

import warp as wp

from fleetins.engine.physics import streams

from .attitude import dcm_from_quat, quat_from_euler
from .earth import EARTH_RATE, earth_point
from .estimator import (
    DH,
    DL,
    DLAM,
    EPS,
    VD,
    EstimatorModel,
    FilterArrays,
    FilterState,
    closed_loop_correction,
    row_update,
    scalar_update,
    skew_mat,
    symmetrize,
    vecx,
)
from .rng import normal_pair
from .strapdown import NavState
from .trajectory import TruthState

wp.set_module_options({"enable_backward": False})

# the first stream word of each source's draws (engine/physics/streams.py)
AIDING_STREAM = wp.constant(wp.uint32(streams.word("gnss_noise")))  # +0..+2
BODY_VELOCITY_STREAM = wp.constant(wp.uint32(streams.word("body_velocity_noise")))  # +0..+1
DEPTH_STREAM = wp.constant(wp.uint32(streams.word("depth_noise")))
BODY_VELOCITY_ERROR_STREAM = wp.constant(wp.uint32(streams.word("body_velocity_errors")))  # +0..+1
GNSS_BIAS_START_STREAM = wp.constant(wp.uint32(streams.word("gnss_bias_start")))  # +0..+1
GNSS_BIAS_STEP_STREAM = wp.constant(wp.uint32(streams.word("gnss_bias_step")))  # +0..+1
HEADING_STREAM = wp.constant(wp.uint32(streams.word("heading_noise")))
HEADING_BIAS_STREAM = wp.constant(wp.uint32(streams.word("heading_bias")))


@wp.struct
class Schedule:
    """When a source is due: update count k (a fix at t = k dt) with k % every == 0 and first <= k
    <= last (every 0: never; engine/build/config.py `updates`)."""

    every: wp.int32
    first: wp.int64
    last: wp.int64


@wp.struct
class GnssSource:
    """A GNSS receiver: its fixes, its antenna and bias, and the filter's model of it."""

    schedule: Schedule
    n_outages: wp.int32
    outage_first: wp.array2d(
        dtype=wp.int64
    )  # [outage, ship]: update counts [first, end) without fixes
    outage_end: wp.array2d(dtype=wp.int64)
    measure_position: wp.int32
    measure_velocity: wp.int32
    position_noise: wp.vec3d  # simulated fix noise, 1-sigma N, E, D (m)
    velocity_noise: wp.vec3d  # (m/s)
    r_position: wp.vec3d  # assumed measurement variances
    r_velocity: wp.vec3d
    antenna: wp.int32  # 1: fixes of the antenna (lever arm) and / or with a bias (`antenna_update`)
    lever_arm: wp.vec3d  # antenna from the IMU, body axes (m): the simulated fixes
    lever_arm_model: wp.vec3d  # the lever arm of the filter's measurement model
    bias_on: wp.int32  # 1: a per-ship position bias (`gnss_bias_advance`)
    bias_start: wp.vec3d  # its 1-sigma at t = 0, N, E, D (m)
    bias_decay: wp.float64  # exp(-fix interval / correlation time); 1 for a random walk
    bias_step: wp.vec3d  # 1-sigma of its driving increment per fix interval (m)


@wp.struct
class BodyVelocitySource:
    """A log (forward axis) or a DVL (three axes): the velocity over ground of its own point."""

    schedule: Schedule
    axes: wp.int32  # 1: forward only (log), 3: forward, starboard, down (DVL)
    noise: wp.vec3d  # simulated white noise, 1-sigma per body axis (m/s)
    scale_factor_sigma: wp.float64  # 1-sigma of the per-ship scale-factor error (dimensionless)
    misalignment_sigma: wp.float64  # 1-sigma of the per-ship misalignment, per axis (rad)
    lever_arm: wp.vec3d  # sensor from the IMU, body axes (m)
    r: wp.vec3d  # assumed measurement variances per body axis


@wp.struct
class DepthSource:
    """A depth sensor: the depth of the IMU point."""

    schedule: Schedule
    noise: wp.float64  # simulated 1-sigma (m)
    r: wp.float64  # assumed variance (m^2)


@wp.struct
class HeadingSource:
    """A heading reference (gyrocompass): white noise and a per-ship constant bias."""

    schedule: Schedule
    noise: wp.float64  # simulated white noise, 1-sigma (rad)
    bias_sigma: wp.float64  # 1-sigma of the per-ship constant bias (rad)
    r: wp.float64  # assumed variance (rad^2)


@wp.struct
class AidingState:
    """What one ship's sources carry between updates."""

    gnss_bias: wp.vec3d  # the GNSS position bias at the last fix slot, N, E, D (m)


@wp.struct
class Aiding:
    """Every source of a scenario (one that is absent has schedule.every 0 and is never due)."""

    gnss: GnssSource
    body_velocity: BodyVelocitySource
    depth: DepthSource
    heading: HeadingSource


@wp.func
def aiding_due(every: wp.int32, first: wp.int64, last: wp.int64, k: wp.int64):
    """True when update count k carries a fix of a source every `every` updates in [first, last] (0:
    none)."""
    on = (
        k % wp.int64(wp.max(every, 1)) == wp.int64(0) and k >= first and k <= last
    )  # no modulo by zero
    return every > 0 and on


@wp.func
def fix_due(gnss: GnssSource, k: wp.int64, i: wp.int32):
    """True when update count k (time k dt) carries a GNSS fix for ship i (its own outage
    windows)."""
    due = (
        k % wp.int64(gnss.schedule.every) == wp.int64(0)
        and k >= gnss.schedule.first
        and k <= gnss.schedule.last
    )
    for o in range(gnss.n_outages):
        if k >= gnss.outage_first[o, i] and k < gnss.outage_end[o, i]:
            due = False
    return due


@wp.func
def sensor_body_velocity(C_nb: wp.mat33d, v: wp.vec3d, w_eb_b: wp.vec3d, lever: wp.vec3d):
    """Velocity over ground of the sensor's own point in body axes: C_n^b v + w_eb^b x l."""
    return C_nb * v + wp.cross(w_eb_b, lever)


@wp.func
def earth_rate_body(C_nb: wp.mat33d, lat: wp.float64):
    """w_ie in body axes: w_eb^b = w_ib^b - C_n^b w_ie^n (the transport rate, v / R < 2e-6 rad/s at
    10 m/s, is left out: below 2e-5 m/s for a 10 m lever arm)."""
    return C_nb * wp.vec3d(EARTH_RATE * wp.cos(lat), wp.float64(0.0), -EARTH_RATE * wp.sin(lat))


@wp.func
def log_scale_truth(bv: BodyVelocitySource, key: wp.vec2ui, ship_global: wp.int64):
    """The ship's drawn log / DVL scale-factor error (the draw of `body_velocity_fix`)."""
    return (
        bv.scale_factor_sigma
        * normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)[0]
    )


@wp.func
def log_misalignment_truth(bv: BodyVelocitySource, key: wp.vec2ui, ship_global: wp.int64):
    """The ship's drawn log / DVL misalignment (the draws of `body_velocity_fix`)."""
    e1 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)
    e2 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM + wp.uint32(1))
    return wp.vec3d(e1[1], e2[0], e2[1]) * bv.misalignment_sigma


@wp.func
def position_velocity_update(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    nav: NavState,
    fs: FilterState,
    ref_lat: wp.float64,
    ref_lon: wp.float64,
    ref_h: wp.float64,
    ref_vel: wp.vec3d,
    pos_noise: wp.vec3d,
    vel_noise: wp.vec3d,
    r_pos: wp.vec3d,
    r_vel: wp.vec3d,
    measure_pos: wp.int32,
    measure_vel: wp.int32,
):
    """Measured position and velocity (reference plus noise N, E, D) through the Joseph updates,
    then the closed-loop correction of INS and biases."""
    P = arr.cov
    n = est.n_states
    true_lat = ref_lat
    true_lon = ref_lon
    true_h = ref_h
    true_vel = ref_vel
    dx = vecx()
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    to_east = p.r_normal * p.cos_lat
    if measure_pos != 0:
        z_n = (nav.lat - true_lat) * p.r_meridian - pos_noise[0]
        z_e = (nav.lon - true_lon) * to_east - pos_noise[1]
        dx = scalar_update(P, i, n, dx, DL, p.r_meridian, z_n, r_pos[0])
        dx = scalar_update(P, i, n, dx, DLAM, to_east, z_e, r_pos[1])
        if est.vertical_free != 0:
            z_u = (nav.h - true_h) + pos_noise[2]
            dx = scalar_update(P, i, n, dx, DH, wp.float64(1.0), z_u, r_pos[2])
    if measure_vel != 0:
        for a in range(3):
            if a < 2 or est.vertical_free != 0:
                dx = scalar_update(
                    P,
                    i,
                    n,
                    dx,
                    3 + a,
                    wp.float64(1.0),
                    nav.v[a] - true_vel[a] - vel_noise[a],
                    r_vel[a],
                )
    symmetrize(P, i, n)
    return closed_loop_correction(nav, fs, dx, est)


@wp.func
def gnss_bias_advance(
    gnss: GnssSource, ais: AidingState, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64
):
    """The GNSS position bias at fix slot k (every fix interval from t = 0, outages included, so
    that it does not depend on which fixes are taken): b(k) = a b(k - fix interval) + sigma_step
    w(k), from b(0) = sigma_0 z drawn at index 0; a first-order Gauss-Markov process (sigma_step =
    sigma sqrt(1 - a^2)) or a random walk (a = 1)."""
    out = ais
    if gnss.bias_on != 0 and k % wp.int64(gnss.schedule.every) == wp.int64(0):
        prev = ais.gnss_bias
        if k == wp.int64(gnss.schedule.every):
            z1 = normal_pair(key, ship_global, wp.int64(0), GNSS_BIAS_START_STREAM)
            z2 = normal_pair(key, ship_global, wp.int64(0), GNSS_BIAS_START_STREAM + wp.uint32(1))
            prev = wp.cw_mul(wp.vec3d(z1[0], z1[1], z2[0]), gnss.bias_start)
        w1 = normal_pair(key, ship_global, k, GNSS_BIAS_STEP_STREAM)
        w2 = normal_pair(key, ship_global, k, GNSS_BIAS_STEP_STREAM + wp.uint32(1))
        out.gnss_bias = prev * gnss.bias_decay + wp.cw_mul(
            wp.vec3d(w1[0], w1[1], w2[0]), gnss.bias_step
        )
    return out


@wp.func
def gnss_fix(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    gnss: GnssSource,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    gnss_bias: wp.vec3d,
    truth: TruthState,
    w_ib_nav: wp.vec3d,
):
    """A fix (truth plus noise) through the Joseph updates, then the closed-loop correction of INS
    and biases: of the IMU point (`position_velocity_update`), or of the antenna and / or with a
    bias (`antenna_update`)."""
    n1 = normal_pair(key, ship_global, k, AIDING_STREAM)
    n2 = normal_pair(key, ship_global, k, AIDING_STREAM + wp.uint32(1))
    n3 = normal_pair(key, ship_global, k, AIDING_STREAM + wp.uint32(2))
    pos_noise = wp.cw_mul(wp.vec3d(n1[0], n1[1], n2[0]), gnss.position_noise)
    vel_noise = wp.cw_mul(wp.vec3d(n2[1], n3[0], n3[1]), gnss.velocity_noise)
    if gnss.antenna != 0:
        return antenna_update(
            arr, i, est, gnss, nav, fs, truth, w_ib_nav, pos_noise + gnss_bias, vel_noise
        )
    return position_velocity_update(
        arr,
        i,
        est,
        nav,
        fs,
        truth.lat,
        truth.lon,
        truth.h,
        truth.node.vel,
        pos_noise,
        vel_noise,
        gnss.r_position,
        gnss.r_velocity,
        gnss.measure_position,
        gnss.measure_velocity,
    )


@wp.func
def antenna_position_jacobian(
    C: wp.mat33d, lever: wp.vec3d, axis: wp.int32, r_meridian: wp.float64, to_east: wp.float64
):
    """Row `axis` (N, E, D) of the Jacobian of the antenna position p + C_b^n(nav) l in the error
    states: with C_b^n(nav) = (I - [phi x]) C_b^n, C_b^n(nav) l = C_b^n l + [(C_b^n l) x] phi,
    beside R_M dL, R_N cos L dlam,
    -dh (up)."""
    h = vecx()
    sl = skew_mat(C * lever)
    for c in range(3):
        h[c] = sl[axis, c]
    if axis == 0:
        h[DL] = r_meridian
    elif axis == 1:
        h[DLAM] = to_east
    else:
        h[DH] = wp.float64(-1.0)
    return h


@wp.func
def antenna_velocity_jacobian(C: wp.mat33d, w_eb_b: wp.vec3d, lever: wp.vec3d, axis: wp.int32):
    """Row `axis` of the Jacobian of the antenna velocity v + C_b^n(nav) (w_eb^b x l): [u_n x] on
    phi with u_n = C_b^n (w_eb^b x l), 1 on dv, and -C_b^n [l x] on the gyro-bias residual eps
    (w_eb^b comes from the corrected increments, which carry it)."""
    h = vecx()
    su = skew_mat(C * wp.cross(w_eb_b, lever))
    se = C * skew_mat(lever)
    for c in range(3):
        h[c] = su[axis, c]
        h[EPS + c] = -se[axis, c]
    h[3 + axis] = wp.float64(1.0)
    return h


@wp.func
def antenna_update(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    gnss: GnssSource,
    nav: NavState,
    fs: FilterState,
    truth: TruthState,
    w_ib_nav: wp.vec3d,
    pos_error: wp.vec3d,
    vel_noise: wp.vec3d,
):
    """A fix of the antenna at l (body axes) from the IMU: the receiver sees p + C_b^n l plus
    `pos_error` (noise and bias, N, E, D, m) and v + C_b^n (w_eb^b x l) plus noise. The filter
    predicts the same with the navigation solution and its own lever arm l' (filter.gnss_lever_arm)
    and updates on z = predicted - measured, one NED axis at a time (`antenna_position_jacobian`,
    `antenna_velocity_jacobian`)."""
    t_rpy = truth.node.rpy
    C_true = dcm_from_quat(quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2]))
    w_eb_true = truth.node.w_ib_b - earth_rate_body(wp.transpose(C_true), truth.lat)
    lever_true = C_true * gnss.lever_arm
    vel_true = C_true * wp.cross(w_eb_true, gnss.lever_arm)
    C = dcm_from_quat(nav.q)
    lm = gnss.lever_arm_model
    w_eb_nav = w_ib_nav - earth_rate_body(wp.transpose(C), nav.lat)
    lever_nav = C * lm
    vel_nav = C * wp.cross(w_eb_nav, lm)
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    to_east = p.r_normal * p.cos_lat
    P = arr.cov
    n = est.n_states
    dx = vecx()
    if gnss.measure_position != 0:
        z = (
            wp.vec3d(
                (nav.lat - truth.lat) * p.r_meridian,
                (nav.lon - truth.lon) * to_east,
                truth.h - nav.h,
            )
            + lever_nav
            - lever_true
            - pos_error
        )
        for a in range(3):
            if a < 2 or est.vertical_free != 0:
                h = antenna_position_jacobian(C, lm, a, p.r_meridian, to_east)
                dx = row_update(P, i, n, dx, h, z[a], gnss.r_position[a])
    if gnss.measure_velocity != 0:
        z = nav.v + vel_nav - truth.node.vel - vel_true - vel_noise
        for a in range(3):
            if a < 2 or est.vertical_free != 0:
                h = antenna_velocity_jacobian(C, w_eb_nav, lm, a)
                if est.vertical_free == 0:
                    h[VD] = wp.float64(0.0)
                dx = row_update(P, i, n, dx, h, z[a], gnss.r_velocity[a])
    symmetrize(P, i, n)
    return closed_loop_correction(nav, fs, dx, est)


@wp.func
def body_velocity_jacobian(C: wp.mat33d, v: wp.vec3d, axis: wp.int32):
    """Row `axis` of the Jacobian of the predicted body velocity C_n^b(nav) v_nav in the error
    states.

    With C_b^n(nav) = (I - [phi x]) C_b^n and v_nav = v + dv: C_n^b(nav) = C_n^b (I + [phi x]), so
    to first order C_n^b(nav) v_nav = C_n^b v + C_n^b dv + C_n^b (phi x v) = C_n^b v + C_n^b dv -
    C_n^b [v x] phi: the row is d/d(phi) = -(C^T [v x])[axis, :], d/d(dv) = C^T[axis, :] = C[:,
    axis] (C = C_b^n of the navigation solution, v = v_nav: the difference is second order). The
    lever-arm term w_eb^b x l does not depend on these states (its gyro-bias dependence eps x l,
    below 1e-6 m/s for l = 10 m, is left out)."""
    h = vecx()
    m = wp.transpose(C) * skew_mat(v)
    for c in range(3):
        h[c] = -m[axis, c]
        h[3 + c] = C[c, axis]
    return h


@wp.func
def measured_body_velocity(
    bv: BodyVelocitySource, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64, truth: TruthState
):
    """What the log / DVL reads at update count k: (1 + s) (I - [mu x]) (C_n^b v + w_eb^b x l) +
    noise, the true velocity of its point in its own axes with the ship's scale-factor error s and
    misalignment mu."""
    t_rpy = truth.node.rpy
    C_nb_true = wp.transpose(dcm_from_quat(quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2])))
    w_eb_true = truth.node.w_ib_b - earth_rate_body(C_nb_true, truth.lat)
    true_point = sensor_body_velocity(C_nb_true, truth.node.vel, w_eb_true, bv.lever_arm)
    e1 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)
    e2 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM + wp.uint32(1))
    scale = wp.float64(1.0) + bv.scale_factor_sigma * e1[0]
    mu = wp.vec3d(e1[1], e2[0], e2[1]) * bv.misalignment_sigma
    n1 = normal_pair(key, ship_global, k, BODY_VELOCITY_STREAM)
    n2 = normal_pair(key, ship_global, k, BODY_VELOCITY_STREAM + wp.uint32(1))
    noise = wp.cw_mul(wp.vec3d(n1[0], n1[1], n2[0]), bv.noise)
    return scale * (true_point - wp.cross(mu, true_point)) + noise


@wp.func
def body_velocity_fix(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    bv: BodyVelocitySource,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    truth: TruthState,
    w_ib_nav: wp.vec3d,
):
    """A log (forward axis) or DVL (three axes) fix: the sensor sees the true velocity of its point
    in its own axes, (1 + s) (I - [mu x]) (C_n^b v + w_eb^b x l) + noise, with the per-ship
    scale-factor error s and misalignment mu; the filter predicts C_n^b(nav) v_nav + w_eb^b(nav) x l
    (w_ib from the corrected gyro increments, see the kernel) and updates on z = predicted -
    measured, one body axis at a time (`body_velocity_jacobian`). With the "log" scale-factor state
    the prediction is (1 + s_est) times that and the state d = (1 + s) / (1 + s_est) - 1 takes the
    row -(1 + s_est) predicted; with "log_misalignment" the prediction is rotated by I - [mu_est x]
    and the residual mu - mu_est takes the row -(1 + s_est) [p x]; otherwise neither is a state
    (only the assumed noise covers them)."""
    measured = measured_body_velocity(bv, key, ship_global, k, truth)
    C = dcm_from_quat(nav.q)
    C_nb = wp.transpose(C)
    predicted = sensor_body_velocity(
        C_nb, nav.v, w_ib_nav - earth_rate_body(C_nb, nav.lat), bv.lever_arm
    )
    P = arr.cov
    n = est.n_states
    dx = vecx()
    gain = wp.float64(1.0) + fs.log_scale
    for a in range(bv.axes):
        h = body_velocity_jacobian(C, nav.v, a)
        if est.vertical_free == 0:
            h[VD] = wp.float64(0.0)
        z = predicted[a] - measured[a]
        if est.sf_log > 0 or est.sf_mis > 0:
            # (1 + k_est)(I - [mu_est x]) predicted against (1 + k_est)(1 + d)(I - [(mu_est + m) x])
            # true: to first order d on -(1 + k_est) p_a and m on -(1 + k_est) ([p x])[a, :] (p the
            # prediction)
            tilted = predicted - wp.cross(fs.log_misalignment, predicted)
            h = h * gain
            if est.sf_log > 0:
                h[est.sf_log] = -gain * tilted[a]
            if est.sf_mis > 0:
                sp = skew_mat(predicted)
                for c in range(3):
                    h[est.sf_mis + c] = -gain * sp[a, c]
            z = gain * tilted[a] - measured[a]
        dx = row_update(P, i, n, dx, h, z, bv.r[a])
    symmetrize(P, i, n)
    return closed_loop_correction(nav, fs, dx, est)


@wp.func
def measured_depth(
    depth: DepthSource, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64, true_h: wp.float64
):
    """What the depth sensor reads at update count k: the depth of the IMU point, -h + noise."""
    noise = normal_pair(key, ship_global, k, DEPTH_STREAM)[0] * depth.noise
    return -true_h + noise


@wp.func
def depth_fix(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    depth: DepthSource,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    true_h: wp.float64,
):
    """Depth of the IMU point, -h + noise: z = (-h_nav) - measured = -dh - noise, H = -1 on dh."""
    measured = measured_depth(depth, key, ship_global, k, true_h)
    dx = vecx()
    dx = scalar_update(
        arr.cov, i, est.n_states, dx, DH, wp.float64(-1.0), -nav.h - measured, depth.r
    )
    symmetrize(arr.cov, i, est.n_states)
    return closed_loop_correction(nav, fs, dx, est)


@wp.func
def heading_jacobian(C: wp.mat33d):
    """The row of psi = atan2(C_10, C_00) (C = C_b^n(nav)) on phi: with dC = -[phi x] C, (c_0 c_2,
    c_1 c_2,
    -(c_0^2 + c_1^2)) / (c_0^2 + c_1^2), c = C[:, 0] the forward axis in NED: -phi_D when level, the
    tilt terms in proportion to the pitch."""
    c0 = C[0, 0]
    c1 = C[1, 0]
    c2 = C[2, 0]
    d = c0 * c0 + c1 * c1
    h = vecx()
    h[0] = c0 * c2 / d
    h[1] = c1 * c2 / d
    h[2] = wp.float64(-1.0)
    return h


@wp.func
def heading_fix(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    heading: HeadingSource,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    true_heading: wp.float64,
):
    """A heading reference (gyrocompass or magnetic compass): the true heading plus a per-ship
    constant bias and white noise; z = psi(nav) - measured, wrapped to (-pi, pi], through
    `heading_jacobian`."""
    bias = normal_pair(key, ship_global, wp.int64(0), HEADING_BIAS_STREAM)[0] * heading.bias_sigma
    noise = normal_pair(key, ship_global, k, HEADING_STREAM)[0] * heading.noise
    C = dcm_from_quat(nav.q)
    z = wp.atan2(C[1, 0], C[0, 0]) - (true_heading + bias + noise)
    z = wp.atan2(wp.sin(z), wp.cos(z))
    dx = vecx()
    dx = row_update(arr.cov, i, est.n_states, dx, heading_jacobian(C), z, heading.r)
    symmetrize(arr.cov, i, est.n_states)
    return closed_loop_correction(nav, fs, dx, est)
