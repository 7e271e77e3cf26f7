"""Transfer alignment of a slave IMU from the ship's master INS: the slave's truth on a flexing
deck, its sensors and strapdown INS, and its Kalman filter, one thread per ship and slave.

    ship truth at the slave point -> + mounting, flexure -> slave IMU -> slave INS -> filter
                                                                 master's link message ^

**The slave's truth.** The ship is a rigid body (kernels/trajectory.py) but for the deck flexure.
The slave point lies at l = l_m + L + kappa theta_s x L from the centre of rotation (l_m: the
master IMU's arm, L: the slave's nominal arm from the master, theta_s: the static flexure, kappa
the arm factor), so its rigid truth (position, velocity, the specific force f_b and the body rate
w_ib^b at every node, the exact increments of both) is the trajectory's own lever-arm truth at l,
computed by the same functions from a Motion whose lever arm is l. The slave's axes are the ship's
turned by the constant C_c = C(mu) C(theta_s) (mu: the mounting misalignment, a rotation vector
drawn per ship and slave) and by the dynamic flexure R(theta(t)) (kernels/flexure.py, a cubic in
time between the knots of the discrete second-order Gauss-Markov process): C_s^b = C_c R(theta).
The flexure moves the slave point too, by dl = kappa (C_c theta) x L (body axes), so

    w_is^s = R^T C_c^T w_ib^b + J_r(theta) theta'
    f^s    = R^T C_c^T (f_b + dl'' + 2 w x dl' + w' x dl + w x (w x dl)),   w = w_ib^b

(the acceleration of a point moving in the body frame, seen from inertial space; the gravity at the
moving point differs from that at l by the gravity gradient times |dl|, below 1e-7 m/s^2 for the
few centimetres of a deck's flexure, and is left out). The increments over each sub-interval are
C_c^T times the rigid truth's exact increments plus the flexure's part, the integral of
(R^T - I) C_c^T w + J_r theta' (and likewise for f) by 3-point Gauss-Legendre quadrature, with w
and f inside the sub-interval the quadratic through their end values whose integral is the exact
increment: the rigid part is exact and the flexure part, a product with |theta| ~ 1e-3, is accurate
to rounding (its error is |theta| times the quadratic's, O(h^4 w''') h).

**The link.** The master kernel writes a message every `link_every` updates (kernels/fleet.py
`write_link`): its solution (or the truth of the master point), with white noise, and its body rate.

**The filter** (error state, closed loop, the estimator core of kernels/estimator.py: its
transition, Joseph rows and NEES), states in this order::

    x = [phi(3) | dv(3) | eps(3) | nabla(3) | dmu(3) | theta(3) | theta'(3)]
         0:3      3:6     6:9     9:12       12:15    15:18      18:21 (the last 6 when modelled)

phi, dv: the slave INS's attitude (C_nav = (I - [phi x]) C_true, NED) and velocity errors; eps,
nabla: its gyro and accelerometer biases left after the estimates; dmu: the constant misalignment
left after the estimate (C_c = C(mu_est) C(dmu)); theta, theta': the dynamic flexure (slave axes),
whose estimates are propagated by the exact discrete transition and never fed back. F is the
slave's SINS error model without position (phi' = -[w_in x] phi - C eps, dv' = [f^n x] phi - [(2
w_ie + w_en) x] dv + C nabla), the flexure block exact. Measurements at each message, with B the
master's sent attitude, C_p = B C(mu_est) and w_nb^b = w_ib^b(sent) - B^T w_in^n:

    velocity  z_v = v_slave - (v_master + B (w_nb^b x L))
                  = dv - kappa B [L x] C(mu_est) theta' - kappa B [w_nb x][L x] C(mu_est) theta + n
    attitude  z_a = phi of C_slave against C_p = phi - C_p (dmu + theta) + n
    rate      z_w = w_slave - C(mu_est)^T w_ib^b(sent) = eps + [w~ x] (dmu + theta) + theta' + n

(w_slave: the slave's corrected rate at the end of the update, (3 dtheta2 - dtheta1) / dt).

The slave's position is reset to the master's, carried along the arm, at each message (the filter
has no position states)."""

import dataclasses
import functools

import warp as wp

from fleetins.engine.physics.channels import TRANSFER_FLEXURE_CHANNELS, TRANSFER_ROWS
from fleetins.engine.physics.choices import Algorithm

from .attitude import (
    dcm_from_quat,
    quat_conj,
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    rotvec_from_quat,
)
from .earth import EarthPoint, earth_point, earth_rate_ned, transport_rate_ned
from .error import attitude_error
from .estimator import (
    FilterArrays,
    ix,
    nees,
    propagate_by_transition,
    row_update,
    skew_mat,
    symmetrize,
    transition_minus_identity,
    vecx,
)
from .fleet import (
    LINK_LAT,
    LINK_Q,
    LINK_RATE,
    LINK_TRUE_VEL_ERROR,
    LINK_VEL,
    LinkMessage,
    RunConfig,
    initial_truth,
    record_increments,
    recording_slot,
    sent_state,
    write_message,
)
from .flexure import (
    FlexureModel,
    FlexureSample,
    FlexureState,
    flexure_at,
    flexure_next,
    flexure_start,
)
from .imu import (
    ImuModel,
    Increments,
    SensorState,
    initial_sensor_state,
    sense,
    sense_full,
    ship_constants,
    term_constants,
    zero3,
)
from .sea_flexure import SeaFlexure, sea_flexure_at
from .strapdown import UPDATES, NavState, without_residues
from .trajectory import GENERIC, Motion, MotionKind, TruthNode, TruthState, truth_model

wp.set_module_options({"enable_backward": False})

PHI, DV, EPS, NABLA, MU, TH, THD = 0, 3, 6, 9, 12, 15, 18
N_RIGID = 15  # states without the flexure
N_FLEX = 21

# 3-point Gauss-Legendre on [0, 1]
GL_S0 = wp.constant(wp.float64(0.5 - 0.1 * 15.0**0.5))
GL_S2 = wp.constant(wp.float64(0.5 + 0.1 * 15.0**0.5))
GL_W0 = wp.constant(wp.float64(5.0 / 18.0))
GL_W1 = wp.constant(wp.float64(8.0 / 18.0))
INV_6 = wp.constant(wp.float64(1.0 / 6.0))
INV_24 = wp.constant(wp.float64(1.0 / 24.0))
INV_120 = wp.constant(wp.float64(1.0 / 120.0))
INV_720 = wp.constant(wp.float64(1.0 / 720.0))
INV_5040 = wp.constant(wp.float64(1.0 / 5040.0))

# output rows of one slave's block (engine/physics/channels.py TRANSFER_ROWS)
R_EST_MIS = wp.constant(TRANSFER_ROWS["estimate/mis_x"])
R_EST_GB = wp.constant(TRANSFER_ROWS["estimate/gyro_bias_x"])
R_EST_AB = wp.constant(TRANSFER_ROWS["estimate/accel_bias_x"])
R_TRUE_MIS = wp.constant(TRANSFER_ROWS["truth/mis_x"])
R_TRUE_FLEX = wp.constant(TRANSFER_ROWS["truth/flex_x"])
R_TRUE_RATE = wp.constant(TRANSFER_ROWS["truth/flex_rate_x"])
R_ERR_MIS = wp.constant(TRANSFER_ROWS["error/mis_x"])
R_ERR_ATT = wp.constant(TRANSFER_ROWS["error/att_n"])
R_ERR_VEL = wp.constant(TRANSFER_ROWS["error/vel_n"])
R_SIGMA = wp.constant(TRANSFER_ROWS["sigma/att_n"])  # the 15 states' sigmas in state order
R_NEES = wp.constant(TRANSFER_ROWS["consistency/nees"])
R_NEES_MIS = wp.constant(TRANSFER_ROWS["consistency/nees_mis"])
R_EST_FLEX = wp.constant(TRANSFER_ROWS["estimate/flex_x"])  # rows of the modelled flexure
R_EST_FLEX_RATE = wp.constant(TRANSFER_ROWS["estimate/flex_rate_x"])
R_SIGMA_FLEX = wp.constant(TRANSFER_ROWS["sigma/flex_x"])  # then flex_rate_x.., state order
R_EST_MV = wp.constant(TRANSFER_ROWS["estimate/master_vel_n"])  # then its sigma rows
R_MV_SHIFT = wp.constant(len(TRANSFER_FLEXURE_CHANNELS))  # without the flexure rows before it


@wp.struct
class TransferModel:
    """What one slave's filter assumes (engine/build/transfer.py build_transfer_model)."""

    n_states: wp.int32  # 15, + 6 with the flexure modelled, + 3 with the master's velocity error
    flex: wp.int32  # 1: the flexure angle and rate are states 15:21
    mv: wp.int32  # first state of the master's velocity error (N, E, D); 0: not states
    mv_phi: wp.float64  # its first-order Gauss-Markov transition over link_dt
    mv_qd: wp.vec3d  # and driving variance
    p0_mv: wp.vec3d
    attitude: wp.int32  # 1: attitude matching rows after the velocity rows
    rate: wp.int32  # 1: angular-rate matching rows after those
    link_every: wp.int32  # updates per message (and filter step)
    link_dt: wp.float64
    lever: wp.vec3d  # L, master to slave, body axes (nominal)
    arm_factor: wp.float64
    r_vel: wp.vec3d  # measurement variances
    r_att: wp.vec3d
    r_rate: wp.vec3d
    q_gyro: wp.vec3d  # white-noise PSDs of the slave's sensors
    q_accel: wp.vec3d
    q_gyro_bias: wp.vec3d  # random-walk PSDs of its bias states
    q_accel_bias: wp.vec3d
    p0_att: wp.vec3d  # initial variances: the master's attitude (NED) and velocity at t = 0
    p0_vel: wp.vec3d
    p0_gyro_bias: wp.vec3d
    p0_accel_bias: wp.vec3d
    p0_mis: wp.vec3d  # the constant misalignment, per slave axis
    p0_angle: wp.vec3d  # the flexure's stationary variances (also in phi0, dv0 when unmodelled)
    p0_rate: wp.vec3d
    f00: wp.vec3d  # the flexure's transition over link_dt, per axis
    f01: wp.vec3d
    f10: wp.vec3d
    f11: wp.vec3d
    qd00: wp.vec3d  # and its driving covariance
    qd01: wp.vec3d
    qd11: wp.vec3d


@wp.struct
class SlaveWorld:
    """One slave as it is (engine/build/transfer.py build_slave)."""

    imu: ImuModel
    unit0: wp.int64  # the unit id of launch-local ship 0 (engine/physics/streams.py SLAVE_UNIT)
    mounting: wp.array(dtype=wp.quatd)  # per ship: C_c = C(mu) C(theta_s) as a quaternion
    lever: wp.vec3d  # L
    arm: wp.vec3d  # the slave point from the centre of rotation (the deck point's truth), body
    arm_factor: wp.float64
    flexure: FlexureModel  # the Gauss-Markov part
    sea: SeaFlexure  # the sea-driven hull bend (about y)


@wp.struct
class TransferState:
    gyro_bias: wp.vec3d  # bias estimates removed from the slave's increments
    accel_bias: wp.vec3d
    q_mis: wp.quatd  # C(mu_est)
    flex_angle: wp.vec3d  # flexure estimates (modelled flexure)
    flex_rate: wp.vec3d
    master_vel: wp.vec3d  # the master's velocity error estimate (modelled master error)
    sum_dv: wp.vec3d  # corrected velocity increments since the last filter step


@wp.struct
class SlaveArrays:
    truth: wp.array(dtype=TruthState)  # the slave point's rigid truth
    nav: wp.array(dtype=NavState)
    sensor: wp.array(dtype=SensorState)
    flex: wp.array(dtype=FlexureState)
    est: wp.array(dtype=TransferState)
    filt: FilterArrays


@wp.func
def right_jacobian_times(theta: wp.vec3d, rate: wp.vec3d):
    """J_r(theta) rate, with R(theta)^T dR/dt = [J_r theta' x]: J_r = I - a [theta x] + b [theta
    x]^2, a = (1 - cos t) / t^2, b = (t - sin t) / t^3 (series below 0.01 rad)."""
    t2 = wp.dot(theta, theta)
    a = wp.float64(0.0)
    b = wp.float64(0.0)
    if t2 < wp.float64(1.0e-4):
        a = wp.float64(0.5) - t2 * (INV_24 - t2 * INV_720)
        b = INV_6 - t2 * (INV_120 - t2 * INV_5040)
    else:
        t = wp.sqrt(t2)
        a = (wp.float64(1.0) - wp.cos(t)) / t2
        b = (t - wp.sin(t)) / (t2 * t)
    c1 = wp.cross(theta, rate)
    return rate - a * c1 + b * wp.cross(theta, c1)


@wp.func
def flexed_point(
    w: SlaveWorld, Cc: wp.mat33d, fl_angle: wp.vec3d, fl_rate: wp.vec3d, fl_accel: wp.vec3d
):
    """The flexure's displacement of the slave point and its first two derivatives (body axes)."""
    k = w.arm_factor
    d = wp.cross(Cc * fl_angle, w.lever) * k
    d1 = wp.cross(Cc * fl_rate, w.lever) * k
    d2 = wp.cross(Cc * fl_accel, w.lever) * k
    return d, d1, d2


@wp.func
def quadratic_at(y0: wp.vec3d, p: wp.vec3d, q: wp.vec3d, s: wp.float64):
    return y0 + p * s + q * (s * s)


@wp.func
def deck_flexure(w: SlaveWorld, fs: FlexureState, ship: wp.int32, tau: wp.float64, t: wp.float64):
    """The dynamic deck flexure: the Gauss-Markov part at its knot interval's local time tau and
    the sea-driven bend (kernels/sea_flexure.py) at the run's time t."""
    fl = FlexureSample()
    fl.angle = zero3()
    fl.rate = zero3()
    fl.accel = zero3()
    if w.flexure.on != 0:
        fl = flexure_at(w.flexure, fs, tau)
    if w.sea.on != 0:
        sea = sea_flexure_at(w.sea, ship, t)
        fl.angle = fl.angle + sea.angle
        fl.rate = fl.rate + sea.rate
        fl.accel = fl.accel + sea.accel
    return fl


@wp.func
def flexing(w: SlaveWorld):
    return w.flexure.on != 0 or w.sea.on != 0


@wp.func
def flexure_part(
    w: SlaveWorld,
    Cc: wp.mat33d,
    fs: FlexureState,
    ship: wp.int32,
    tau: wp.float64,
    t0: wp.float64,
    s: wp.float64,
    h: wp.float64,
    w0: wp.vec3d,
    pw: wp.vec3d,
    qw: wp.vec3d,
    f0: wp.vec3d,
    pf: wp.vec3d,
    qf: wp.vec3d,
):
    """The flexure's part of the slave's rate and specific force at local time s h of a
    sub-interval that starts at flexure time tau (module docstring)."""
    fl = deck_flexure(w, fs, ship, tau + s * h, t0 + s * h)
    rate = quadratic_at(w0, pw, qw, s)
    rate_dot = (pw + qw * (wp.float64(2.0) * s)) / h
    force = quadratic_at(f0, pf, qf, s)
    R = dcm_from_quat(quat_from_rotvec(fl.angle))
    RT_I = wp.transpose(R) - wp.identity(n=3, dtype=wp.float64)
    CcT = wp.transpose(Cc)
    d, d1, d2 = flexed_point(w, Cc, fl.angle, fl.rate, fl.accel)
    a_flex = d2 + wp.float64(2.0) * wp.cross(rate, d1) + wp.cross(rate_dot, d)
    a_flex = a_flex + wp.cross(rate, wp.cross(rate, d))
    g = RT_I * (CcT * rate) + right_jacobian_times(fl.angle, fl.rate)
    f = RT_I * (CcT * force) + wp.transpose(R) * (CcT * a_flex)
    return g, f


@wp.func
def ned_turn(p: EarthPoint, d_ned: wp.vec3d):
    """delta: the NED frame at a point d_ned (N, E, D metres) away turned against this one's,
    C_b^n(there) = (I - [delta x]) C_b^n(here) (the transport rate's geometry)."""
    return transport_rate_ned(p, d_ned)  # the same geometry: a displacement for a velocity


@wp.func
def rigid_fix(node: TruthNode, arm: wp.vec3d):
    """What the trajectory's lever-arm truth at the slave point leaves out, at one node: it keeps
    the centre's attitude (Euler angles against the centre's NED) and takes the earth and transport
    rates at the point, so its body rate differs from the hull's one angular velocity by C^T
    (w_in(centre) - w_in(point)) (1e-6 rad/s for 100 m and a rolling ship), and its specific force
    is resolved with the attitude against the centre's NED instead of the point's (C^T delta x f,
    delta the NED turn over the arm: g 1.6e-5 rad, 15 ug, at 100 m). Returns (rate, specific
    force) corrections in body axes."""
    rpy = node.rpy
    C = dcm_from_quat(quat_from_euler(rpy[0], rpy[1], rpy[2]))
    p = earth_point(node.sin_lat, node.cos_lat, node.h)
    d = C * arm  # centre to point, NED metres
    w_in_p = earth_rate_ned(p) + transport_rate_ned(p, node.vel)
    w_nb = node.w_ib_b - wp.transpose(C) * w_in_p
    # the centre: d back, its velocity without the lever-arm term (first order in |d| / R)
    d_lat = d[0] * p.inv_r_meridian
    c_pt = earth_point(
        node.sin_lat - node.cos_lat * d_lat, node.cos_lat + node.sin_lat * d_lat, node.h + d[2]
    )
    v_c = node.vel - C * wp.cross(w_nb, arm)
    w_in_c = earth_rate_ned(c_pt) + transport_rate_ned(c_pt, v_c)
    delta_b = wp.transpose(C) * ned_turn(c_pt, d)
    return wp.transpose(C) * (w_in_c - w_in_p), wp.cross(delta_b, node.f_b)


@wp.func
def slave_increment(
    w: SlaveWorld,
    Cc: wp.mat33d,
    fs: FlexureState,
    ship: wp.int32,
    tau: wp.float64,
    t0: wp.float64,
    h: wp.float64,
    a: TruthNode,
    b: TruthNode,
    dtheta: wp.vec3d,
    dv: wp.vec3d,
    fw_a: wp.vec3d,
    ff_a: wp.vec3d,
    fw_b: wp.vec3d,
    ff_b: wp.vec3d,
):
    """The slave's exact increments over one sub-interval [a, b] of the rigid truth at its point
    (module docstring): C_c^T times the rigid increments (with `rigid_fix` of the two nodes,
    fw_*, ff_*, each node's computed once by the caller; trapezoidal: its terms are 1e-6 of the
    whole and smooth) plus the flexure's part by quadrature."""
    CcT = wp.transpose(Cc)
    half_h = wp.float64(0.5) * h
    out_dtheta = CcT * (dtheta + (fw_a + fw_b) * half_h)
    out_dv = CcT * (dv + (ff_a + ff_b) * half_h)
    if flexing(w):
        # y(s) = y0 + p s + q s^2 through y0, y1 with the exact integral h (y0 + p / 2 + q / 3)
        mw = dtheta / h - a.w_ib_b
        dw = b.w_ib_b - a.w_ib_b
        pw = mw * wp.float64(6.0) - dw * wp.float64(2.0)
        qw = (dw - mw * wp.float64(2.0)) * wp.float64(3.0)
        mf = dv / h - a.f_b
        df = b.f_b - a.f_b
        pf = mf * wp.float64(6.0) - df * wp.float64(2.0)
        qf = (df - mf * wp.float64(2.0)) * wp.float64(3.0)
        g0, f0 = flexure_part(w, Cc, fs, ship, tau, t0, GL_S0, h, a.w_ib_b, pw, qw, a.f_b, pf, qf)
        g1, f1 = flexure_part(
            w, Cc, fs, ship, tau, t0, wp.float64(0.5), h, a.w_ib_b, pw, qw, a.f_b, pf, qf
        )
        g2, f2 = flexure_part(w, Cc, fs, ship, tau, t0, GL_S2, h, a.w_ib_b, pw, qw, a.f_b, pf, qf)
        out_dtheta = out_dtheta + ((g0 + g2) * GL_W0 + g1 * GL_W1) * h
        out_dv = out_dv + ((f0 + f2) * GL_W0 + f1 * GL_W1) * h
    return out_dtheta, out_dv


@wp.struct
class SlaveTruth:
    """The slave's truth at one instant: attitude, velocity and position of the flexed point."""

    q: wp.quatd  # C_s^n
    vel: wp.vec3d
    lat: wp.float64
    lon: wp.float64
    h: wp.float64
    flex_angle: wp.vec3d
    flex_rate: wp.vec3d


@wp.func
def slave_truth(
    w: SlaveWorld,
    Cc: wp.mat33d,
    qc: wp.quatd,
    st: TruthState,
    fs: FlexureState,
    ship: wp.int32,
    tau: wp.float64,
    t: wp.float64,
):
    """The slave's truth at the end of the rigid truth state st (flexure time tau, run time t)."""
    rpy = st.node.rpy
    q_b = quat_from_euler(rpy[0], rpy[1], rpy[2])
    out = SlaveTruth()
    out.flex_angle = zero3()
    out.flex_rate = zero3()
    out.vel = st.node.vel
    out.lat = st.lat
    out.lon = st.lon
    out.h = st.h
    # against the slave point's own NED: the centre's attitude turned by the NED turn over the arm
    p0 = earth_point(st.node.sin_lat, st.node.cos_lat, st.h)
    delta = ned_turn(p0, dcm_from_quat(q_b) * w.arm)
    q = quat_mul(quat_mul(quat_from_rotvec(-delta), q_b), qc)
    if flexing(w):
        fl = deck_flexure(w, fs, ship, tau, t)
        out.flex_angle = fl.angle
        out.flex_rate = fl.rate
        q = quat_mul(q, quat_from_rotvec(fl.angle))
        d, d1, d2 = flexed_point(w, Cc, fl.angle, fl.rate, fl.accel)
        C = dcm_from_quat(q_b)
        p = earth_point(st.node.sin_lat, st.node.cos_lat, st.h)
        w_in = earth_rate_ned(p) + transport_rate_ned(p, st.node.vel)
        w_nb = st.node.w_ib_b - wp.transpose(C) * w_in
        out.vel = st.node.vel + C * (d1 + wp.cross(w_nb, d))
        dn = C * d
        out.lat = st.lat + dn[0] * p.inv_r_meridian
        out.lon = st.lon + dn[1] * p.inv_r_normal * p.sec_lat
        out.h = st.h - dn[2]
    out.vel = out.vel - wp.cross(delta, out.vel)
    out.q = q
    return out


@wp.func
def true_error(
    nav: NavState,
    truth: SlaveTruth,
    ts: TransferState,
    qc: wp.quatd,
    gyro_bias: wp.vec3d,
    accel_bias: wp.vec3d,
    model: TransferModel,
    master_error: wp.vec3d,
):
    """The filter's states as they truly are (module docstring); master_error: the master's
    velocity error in the current message (without the link's noise)."""
    e = vecx()
    phi = attitude_error(nav.q, truth.q)
    dv = nav.v - truth.vel
    eps = gyro_bias - ts.gyro_bias
    nab = accel_bias - ts.accel_bias
    dmu = rotvec_from_quat(quat_mul(quat_conj(ts.q_mis), qc))
    for a in range(3):
        e[PHI + a] = phi[a]
        e[DV + a] = dv[a]
        e[EPS + a] = eps[a]
        e[NABLA + a] = nab[a]
        e[MU + a] = dmu[a]
        if model.flex != 0:
            e[TH + a] = truth.flex_angle[a] - ts.flex_angle[a]
            e[THD + a] = truth.flex_rate[a] - ts.flex_rate[a]
        if model.mv > 0:
            e[model.mv + a] = master_error[a] - ts.master_vel[a]
    return e


@wp.func
def block_nees(P: wp.array2d(dtype=wp.float64), i: wp.int32, first: wp.int32, e: vecx):
    """e^T P^-1 e over the 3 states from `first`."""
    M = wp.mat33d()
    v = wp.vec3d()
    for r in range(3):
        v[r] = e[first + r]
        for c in range(3):
            M[r, c] = P[ix(first + r, first + c), i]
    return wp.dot(v, wp.inverse(M) * v)


@wp.func
def write_estimates(
    out: wp.array3d(dtype=wp.float64),
    row0: wp.int32,
    ep: wp.int32,
    i: wp.int32,
    model: TransferModel,
    farr: FilterArrays,
    ts: TransferState,
):
    """The filter's rows at epoch ep: estimates and sqrt(diag P) (what a replay writes too)."""
    P = farr.cov
    mis = rotvec_from_quat(ts.q_mis)
    for a in range(3):
        out[row0 + R_EST_MIS + a, ep, i] = mis[a]
        out[row0 + R_EST_GB + a, ep, i] = ts.gyro_bias[a]
        out[row0 + R_EST_AB + a, ep, i] = ts.accel_bias[a]
    for k in range(N_RIGID):
        out[row0 + R_SIGMA + k, ep, i] = wp.sqrt(wp.max(P[ix(k, k), i], wp.float64(0.0)))
    if model.flex != 0:
        for a in range(3):
            out[row0 + R_EST_FLEX + a, ep, i] = ts.flex_angle[a]
            out[row0 + R_EST_FLEX_RATE + a, ep, i] = ts.flex_rate[a]
        for k in range(N_RIGID, N_FLEX):
            out[row0 + R_SIGMA_FLEX + k - N_RIGID, ep, i] = wp.sqrt(
                wp.max(P[ix(k, k), i], wp.float64(0.0))
            )
    if model.mv > 0:
        # after the flexure's rows when those are there (engine/physics/channels.py)
        r_mv = R_EST_MV - wp.where(model.flex != 0, 0, R_MV_SHIFT)
        for a in range(3):
            out[row0 + r_mv + a, ep, i] = ts.master_vel[a]
            k = model.mv + a
            out[row0 + r_mv + 3 + a, ep, i] = wp.sqrt(wp.max(P[ix(k, k), i], wp.float64(0.0)))


@wp.func
def write_transfer_epoch(
    out: wp.array3d(dtype=wp.float64),
    row0: wp.int32,
    ep: wp.int32,
    i: wp.int32,
    model: TransferModel,
    farr: FilterArrays,
    nav: NavState,
    ts: TransferState,
    truth: SlaveTruth,
    qc: wp.quatd,
    gyro_bias: wp.vec3d,
    accel_bias: wp.vec3d,
    master_error: wp.vec3d,
):
    """Every row of the slave's block at epoch ep: the estimates and sigmas, the truth, the true
    errors and the NEES."""
    n = model.n_states
    P = farr.cov
    write_estimates(out, row0, ep, i, model, farr, ts)
    e = true_error(nav, truth, ts, qc, gyro_bias, accel_bias, model, master_error)
    mis_true = rotvec_from_quat(qc)
    for a in range(3):
        out[row0 + R_TRUE_MIS + a, ep, i] = mis_true[a]
        out[row0 + R_TRUE_FLEX + a, ep, i] = truth.flex_angle[a]
        out[row0 + R_TRUE_RATE + a, ep, i] = truth.flex_rate[a]
        out[row0 + R_ERR_MIS + a, ep, i] = e[MU + a]
        out[row0 + R_ERR_ATT + a, ep, i] = e[PHI + a]
        out[row0 + R_ERR_VEL + a, ep, i] = e[DV + a]
    out[row0 + R_NEES, ep, i] = nees(farr, i, n, e)
    out[row0 + R_NEES_MIS, ep, i] = block_nees(P, i, MU, e)


@wp.func
def initial_transfer_covariance(
    P: wp.array2d(dtype=wp.float64), i: wp.int32, model: TransferModel, B: wp.mat33d, w_nb: wp.vec3d
):
    """P0 = D + G S G^T: the slave starts from the master's message with the nominal mounting, so
    its attitude error is the master's plus B (mu + theta) and its velocity error the master's
    minus the flexure's arm velocity (module docstring); y = (mu, theta, theta') with variances S,
    G its sensitivities, D the independent variances (master, link, biases)."""
    n = model.n_states
    for r in range(n):
        for c in range(n):
            P[ix(r, c), i] = wp.float64(0.0)
    k = model.arm_factor
    Lx = skew_mat(model.lever)
    Gd = B * Lx * k  # dv0 = Gd theta' + Ga theta + the master's
    Ga = B * skew_mat(w_nb) * Lx * k
    # the rows of G in the full 21-state layout: phi <- B (mu + theta), dv <- Ga theta + Gd theta'
    for r in range(3):
        for c in range(3):
            mu_part = wp.float64(0.0)
            th_part = wp.float64(0.0)
            dv_part = wp.float64(0.0)
            cross = wp.float64(0.0)
            for m in range(3):
                mu_part += B[r, m] * model.p0_mis[m] * B[c, m]
                th_part += B[r, m] * model.p0_angle[m] * B[c, m]
                dv_part += Ga[r, m] * model.p0_angle[m] * Ga[c, m]
                dv_part += Gd[r, m] * model.p0_rate[m] * Gd[c, m]
                cross += B[r, m] * model.p0_angle[m] * Ga[c, m]
            P[ix(PHI + r, PHI + c), i] = mu_part + th_part
            P[ix(DV + r, DV + c), i] = dv_part
            P[ix(PHI + r, DV + c), i] = cross
            P[ix(DV + c, PHI + r), i] = cross
            P[ix(PHI + r, MU + c), i] = B[r, c] * model.p0_mis[c]
            P[ix(MU + c, PHI + r), i] = B[r, c] * model.p0_mis[c]
            if model.flex != 0:
                P[ix(PHI + r, TH + c), i] = B[r, c] * model.p0_angle[c]
                P[ix(TH + c, PHI + r), i] = B[r, c] * model.p0_angle[c]
                P[ix(DV + r, TH + c), i] = Ga[r, c] * model.p0_angle[c]
                P[ix(TH + c, DV + r), i] = Ga[r, c] * model.p0_angle[c]
                P[ix(DV + r, THD + c), i] = Gd[r, c] * model.p0_rate[c]
                P[ix(THD + c, DV + r), i] = Gd[r, c] * model.p0_rate[c]
    for a in range(3):
        P[ix(PHI + a, PHI + a), i] = P[ix(PHI + a, PHI + a), i] + model.p0_att[a]
        P[ix(DV + a, DV + a), i] = P[ix(DV + a, DV + a), i] + model.p0_vel[a]
        P[ix(EPS + a, EPS + a), i] = model.p0_gyro_bias[a]
        P[ix(NABLA + a, NABLA + a), i] = model.p0_accel_bias[a]
        P[ix(MU + a, MU + a), i] = model.p0_mis[a]
        if model.flex != 0:
            P[ix(TH + a, TH + a), i] = model.p0_angle[a]
            P[ix(THD + a, THD + a), i] = model.p0_rate[a]
        if model.mv > 0:
            # the slave starts with the master's velocity: its error is the master's
            mv = model.mv + a
            P[ix(DV + a, DV + a), i] = P[ix(DV + a, DV + a), i] + model.p0_mv[a]
            P[ix(DV + a, mv), i] = model.p0_mv[a]
            P[ix(mv, DV + a), i] = model.p0_mv[a]
            P[ix(mv, mv), i] = model.p0_mv[a]


@wp.func
def carried_along_arm(
    nav: NavState, lat: wp.float64, lon: wp.float64, h: wp.float64, d_ned: wp.vec3d
):
    out = nav
    p = earth_point(wp.sin(lat), wp.cos(lat), h)
    out.lat = lat + d_ned[0] * p.inv_r_meridian
    out.lon = lon + d_ned[1] * p.inv_r_normal * p.sec_lat
    out.h = h - d_ned[2]
    return out


@wp.func
def arm_velocity(
    B: wp.mat33d, w_ib: wp.vec3d, lat: wp.float64, h: wp.float64, v: wp.vec3d, lever: wp.vec3d
):
    """B (w_nb^b x L), w_nb^b = w_ib^b - B^T (w_ie + w_en) at the master's solution."""
    p = earth_point(wp.sin(lat), wp.cos(lat), h)
    w_in = earth_rate_ned(p) + transport_rate_ned(p, v)
    w_nb = w_ib - wp.transpose(B) * w_in
    return B * wp.cross(w_nb, lever), w_nb


@wp.func
def in_slave_frame(q: wp.quatd, v: wp.vec3d, lat: wp.float64, h: wp.float64, d_ned: wp.vec3d):
    """An attitude and a velocity of the master's NED in the NED of a point d_ned away: turned by
    the NED turn over the arm (3.3 arcsec at 100 m; `ned_turn`)."""
    delta = ned_turn(earth_point(wp.sin(lat), wp.cos(lat), h), d_ned)
    return quat_mul(quat_from_rotvec(-delta), q), v - wp.cross(delta, v)


@wp.func
def slave_from_master(
    q_m: wp.quatd,
    v_m: wp.vec3d,
    lat: wp.float64,
    lon: wp.float64,
    h: wp.float64,
    w_ib: wp.vec3d,
    lever: wp.vec3d,
):
    """The slave INS started from a master solution with the nominal (zero) mounting, in the
    slave's own NED (`in_slave_frame`)."""
    zero = wp.float64(0.0)
    B = dcm_from_quat(q_m)
    v_arm, w_nb = arm_velocity(B, w_ib, lat, h, v_m, lever)
    q_s, v_s = in_slave_frame(q_m, v_m + v_arm, lat, h, B * lever)
    nav = NavState()
    nav.q = q_s
    nav.v = v_s
    nav.dv_prev = zero3()
    nav.dtheta_prev = zero3()
    nav.dv_sub_prev = zero3()
    nav.has_prev = 0
    nav = carried_along_arm(nav, lat, lon, h, B * lever)
    nav.h_hold = nav.h
    nav.lat_c = zero
    return without_residues(nav), w_nb


@wp.func
def true_biases(w: SlaveWorld, i: wp.int32, sensor: SensorState, full: wp.int32):
    g = w.imu.gyro_bias[i]
    a = w.imu.accel_bias[i]
    if full != 0:
        g = g + sensor.gyro_gm + sensor.gyro_rw
        a = a + sensor.accel_gm + sensor.accel_rw
    return g, a


@wp.func
def read_message(link: wp.array3d(dtype=wp.float64), m: wp.int32, i: wp.int32):
    """Message m of ship i from a link buffer [message, LINK_* component, ship]."""
    msg = LinkMessage()
    msg.lat = link[m, LINK_LAT, i]
    msg.lon = link[m, LINK_LAT + 1, i]
    msg.h = link[m, LINK_LAT + 2, i]
    msg.v = wp.vec3d(link[m, LINK_VEL, i], link[m, LINK_VEL + 1, i], link[m, LINK_VEL + 2, i])
    msg.w_ib = wp.vec3d(link[m, LINK_RATE, i], link[m, LINK_RATE + 1, i], link[m, LINK_RATE + 2, i])
    msg.q = wp.quatd(
        link[m, LINK_Q, i], link[m, LINK_Q + 1, i], link[m, LINK_Q + 2, i], link[m, LINK_Q + 3, i]
    )
    return msg


@wp.func
def master_error(link: wp.array3d(dtype=wp.float64), m: wp.int32, i: wp.int32):
    """The master's true velocity error in message m (the link buffer's unsent columns)."""
    c = LINK_TRUE_VEL_ERROR
    return wp.vec3d(link[m, c, i], link[m, c + 1, i], link[m, c + 2, i])


@wp.kernel
def start_message(
    cfg: RunConfig,
    master_nav: wp.array(dtype=NavState),
    master_truth: wp.array(dtype=TruthState),
    link: wp.array3d(dtype=wp.float64),
):
    """Row 0 of the link buffer at t = 0: what every slave starts from, the master's solution (or
    the truth of its point with link_perfect) and the true body rate, without link noise."""
    i = wp.tid()
    mt = master_truth[i]
    msg = sent_state(cfg, master_nav[i], mt, mt.node.w_ib_b)
    write_message(link, 0, i, msg, msg.v - mt.node.vel)


@wp.func
def filter_start(
    farr: FilterArrays, i: wp.int32, model: TransferModel, msg: LinkMessage, lever: wp.vec3d
):
    """The slave INS from the start message with the nominal mounting, zero estimates and P0."""
    nav, w_nb = slave_from_master(msg.q, msg.v, msg.lat, msg.lon, msg.h, msg.w_ib, lever)
    ts = TransferState()
    ts.gyro_bias = zero3()
    ts.accel_bias = zero3()
    ts.q_mis = wp.quatd(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    ts.flex_angle = zero3()
    ts.flex_rate = zero3()
    ts.master_vel = zero3()
    ts.sum_dv = zero3()
    initial_transfer_covariance(farr.cov, i, model, dcm_from_quat(msg.q), w_nb)
    return nav, ts


@wp.kernel
def transfer_init(
    motion: Motion,
    world: SlaveWorld,
    model: TransferModel,
    arr: SlaveArrays,
    link: wp.array3d(dtype=wp.float64),
    full: wp.int32,
    out: wp.array3d(dtype=wp.float64),
    row0: wp.int32,
):
    """t = 0, after `start_message`: the slave point's truth, the flexure's first knots, the
    sensors' start, the slave INS and its filter."""
    i = wp.tid()
    st = initial_truth(motion, i)
    arr.truth[i] = st
    unit = world.unit0 + wp.int64(i)
    fs = FlexureState()
    if world.flexure.on != 0:
        fs = flexure_start(world.flexure, world.imu.key, unit)
    arr.flex[i] = fs
    sensor = initial_sensor_state(world.imu, i)
    arr.sensor[i] = sensor
    nav, ts = filter_start(arr.filt, i, model, read_message(link, 0, i), world.lever)
    arr.nav[i] = nav
    arr.est[i] = ts
    qc = world.mounting[i]
    truth = slave_truth(world, dcm_from_quat(qc), qc, st, fs, i, wp.float64(0.0), wp.float64(0.0))
    g, a = true_biases(world, i, sensor, full)
    write_transfer_epoch(
        out, row0, 0, i, model, arr.filt, nav, ts, truth, qc, g, a, master_error(link, 0, i)
    )


@wp.func
def write_transfer_model(
    F: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    n: wp.int32,
    nav: NavState,
    C: wp.mat33d,
    f_b: wp.vec3d,
):
    """Continuous-time F of the slave's error states (the flexure block is set in A exactly)."""
    zero = wp.float64(0.0)
    for r in range(n):
        for c in range(n):
            F[ix(r, c), i] = zero
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    w_ie = earth_rate_ned(p)
    w_en = transport_rate_ned(p, nav.v)
    a_phi = -skew_mat(w_ie + w_en)
    a_dv = -skew_mat(wp.float64(2.0) * w_ie + w_en)
    f_x = skew_mat(C * f_b)
    for r in range(3):
        for c in range(3):
            F[ix(PHI + r, PHI + c), i] = a_phi[r, c]
            F[ix(PHI + r, EPS + c), i] = -C[r, c]
            F[ix(DV + r, PHI + c), i] = f_x[r, c]
            F[ix(DV + r, DV + c), i] = a_dv[r, c]
            F[ix(DV + r, NABLA + c), i] = C[r, c]


@wp.func
def add_transfer_noise(
    P: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    model: TransferModel,
    C: wp.mat33d,
    scale: wp.float64,
):
    q_att = C * wp.diag(model.q_gyro) * wp.transpose(C)
    q_vel = C * wp.diag(model.q_accel) * wp.transpose(C)
    for r in range(3):
        for c in range(3):
            P[ix(PHI + r, PHI + c), i] = P[ix(PHI + r, PHI + c), i] + q_att[r, c] * scale
            P[ix(DV + r, DV + c), i] = P[ix(DV + r, DV + c), i] + q_vel[r, c] * scale
        P[ix(EPS + r, EPS + r), i] = P[ix(EPS + r, EPS + r), i] + model.q_gyro_bias[r] * scale
        P[ix(NABLA + r, NABLA + r), i] = (
            P[ix(NABLA + r, NABLA + r), i] + model.q_accel_bias[r] * scale
        )


@wp.func
def block_product(
    X: wp.array2d(dtype=wp.float64),
    A: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    r: wp.int32,
    c: wp.int32,
    transposed: wp.int32,
    mv: wp.int32,
):
    """sum_k X[r, k] A[c, k] (transposed = 1) or sum_k A[r, k] X[k, c] (0) over the nonzero
    columns k of A's row (c or r): the 15 INS states, a flexure axis's angle and rate, or a
    master velocity error alone."""
    row = r
    if transposed != 0:
        row = c
    s = wp.float64(0.0)
    if mv > 0 and row >= mv:
        if transposed != 0:
            s = X[ix(r, row), i] * A[ix(c, row), i]
        else:
            s = A[ix(r, row), i] * X[ix(row, c), i]
    elif row < N_RIGID:
        for k in range(N_RIGID):
            if transposed != 0:
                s += X[ix(r, k), i] * A[ix(c, k), i]
            else:
                s += A[ix(r, k), i] * X[ix(k, c), i]
    else:
        a = (row - N_RIGID) % 3
        for k in range(2):
            col = TH + a + 3 * k
            if transposed != 0:
                s += X[ix(r, col), i] * A[ix(c, col), i]
            else:
                s += A[ix(r, col), i] * X[ix(col, c), i]
    return s


@wp.func
def propagate_by_blocks(farr: FilterArrays, i: wp.int32, n: wp.int32, mv: wp.int32):
    """estimator.propagate_by_transition for the block-diagonal A of the states beyond 15."""
    A = farr.work_b
    P = farr.cov
    M = farr.work_a
    for r in range(n):
        for c in range(n):
            M[ix(r, c), i] = block_product(P, A, i, r, c, 0, mv)
    for r in range(n):
        for c in range(r, n):
            value = P[ix(r, c), i] + M[ix(r, c), i] + M[ix(c, r), i]
            value = value + block_product(M, A, i, r, c, 1, mv)
            P[ix(r, c), i] = value
            P[ix(c, r), i] = value


@wp.func
def propagate_transfer(
    farr: FilterArrays, i: wp.int32, model: TransferModel, nav: NavState, f_b: wp.vec3d
):
    """P <- Phi (P + Qc T/2) Phi^T + Qc T/2 (+ the flexure's exact Qd), as the aided filter's.
    Phi is block diagonal: the slave INS's 15 states (the Taylor transition of their F) and, per
    axis, the flexure's exact 2 x 2 (which nothing else enters), so the products run over the
    blocks alone (`propagate_by_blocks`): the 21-state step costs about a third of the dense
    one."""
    n = model.n_states
    T = model.link_dt
    C = dcm_from_quat(nav.q)
    write_transfer_model(farr.work_a, i, N_RIGID, nav, C, f_b)
    transition_minus_identity(farr, i, N_RIGID, T, wp.float64(0.5) * T * T)
    P = farr.cov
    A = farr.work_b
    if model.flex != 0:
        one = wp.float64(1.0)
        for a in range(3):
            A[ix(TH + a, TH + a), i] = model.f00[a] - one
            A[ix(TH + a, THD + a), i] = model.f01[a]
            A[ix(THD + a, TH + a), i] = model.f10[a]
            A[ix(THD + a, THD + a), i] = model.f11[a] - one
    if model.mv > 0:
        for a in range(3):
            A[ix(model.mv + a, model.mv + a), i] = model.mv_phi - wp.float64(1.0)
    add_transfer_noise(P, i, model, C, wp.float64(0.5) * T)
    if n > N_RIGID:
        propagate_by_blocks(farr, i, n, model.mv)
    else:
        propagate_by_transition(farr, i, n)
    add_transfer_noise(P, i, model, C, wp.float64(0.5) * T)
    if model.flex != 0:
        for a in range(3):
            P[ix(TH + a, TH + a), i] = P[ix(TH + a, TH + a), i] + model.qd00[a]
            P[ix(TH + a, THD + a), i] = P[ix(TH + a, THD + a), i] + model.qd01[a]
            P[ix(THD + a, TH + a), i] = P[ix(THD + a, TH + a), i] + model.qd01[a]
            P[ix(THD + a, THD + a), i] = P[ix(THD + a, THD + a), i] + model.qd11[a]
    if model.mv > 0:
        for a in range(3):
            k = model.mv + a
            P[ix(k, k), i] = P[ix(k, k), i] + model.mv_qd[a]


@wp.func
def transfer_update(
    farr: FilterArrays,
    i: wp.int32,
    model: TransferModel,
    nav: NavState,
    ts: TransferState,
    f_b: wp.vec3d,
    w_s: wp.vec3d,
    link: wp.array3d(dtype=wp.float64),
    m: wp.int32,
):
    """One filter step at message m: propagation over the message interval (f_b: the mean
    corrected specific force of the interval; w_s: the slave's corrected body rate at its end),
    the matching rows, the closed-loop correction and
    the position reset (module docstring)."""
    n = model.n_states
    propagate_transfer(farr, i, model, nav, f_b)
    out_ts = ts
    # the flexure estimates over the interval (the exact discrete transition)
    ang = wp.cw_mul(model.f00, ts.flex_angle) + wp.cw_mul(model.f01, ts.flex_rate)
    rat = wp.cw_mul(model.f10, ts.flex_angle) + wp.cw_mul(model.f11, ts.flex_rate)
    msg = read_message(link, m, i)
    lat = msg.lat
    lon = msg.lon
    h = msg.h
    v_m = msg.v
    w_m = msg.w_ib
    q_m = msg.q
    B = dcm_from_quat(q_m)
    v_arm, w_nb = arm_velocity(B, w_m, lat, h, v_m, model.lever)
    q_m_s, v_pred = in_slave_frame(q_m, v_m + v_arm, lat, h, B * model.lever)
    z_v = nav.v - v_pred
    Cm = dcm_from_quat(ts.q_mis)
    Lx = skew_mat(model.lever)
    Hd = B * Lx * Cm * (-model.arm_factor)
    Ha = B * skew_mat(w_nb) * Lx * Cm * (-model.arm_factor)
    dx = vecx()
    if model.flex != 0:
        for a in range(3):
            dx[TH + a] = ang[a]
            dx[THD + a] = rat[a]
    if model.mv > 0:
        for a in range(3):
            dx[model.mv + a] = model.mv_phi * ts.master_vel[a]
    P = farr.cov
    for r in range(3):
        hv = vecx()
        hv[DV + r] = wp.float64(1.0)
        if model.flex != 0:
            for c in range(3):
                hv[TH + c] = Ha[r, c]
                hv[THD + c] = Hd[r, c]
        if model.mv > 0:
            hv[model.mv + r] = wp.float64(-1.0)  # z_v = dv - dv_master + ...
        dx = row_update(P, i, n, dx, hv, z_v[r], model.r_vel[r])
    if model.attitude != 0:
        q_pred = quat_mul(q_m_s, ts.q_mis)
        Cp = dcm_from_quat(q_pred)
        z_a = attitude_error(nav.q, q_pred)
        for r in range(3):
            ha = vecx()
            ha[PHI + r] = wp.float64(1.0)
            for c in range(3):
                ha[MU + c] = -Cp[r, c]
                if model.flex != 0:
                    ha[TH + c] = -Cp[r, c]
            dx = row_update(P, i, n, dx, ha, z_a[r], model.r_att[r])
    if model.rate != 0:
        # the slave's rate against the master's turned into the slave's axes, w~ = C(mu_est)^T
        # w_ib^b: w_s = w~ + [w~ x] (dmu + theta) + theta' + eps (module docstring)
        w_t = wp.transpose(Cm) * w_m
        Wx = skew_mat(w_t)
        z_w = w_s - w_t
        for r in range(3):
            hw = vecx()
            hw[EPS + r] = wp.float64(1.0)
            for c in range(3):
                hw[MU + c] = Wx[r, c]
                if model.flex != 0:
                    hw[TH + c] = Wx[r, c]
            if model.flex != 0:
                hw[THD + r] = wp.float64(1.0)
            dx = row_update(P, i, n, dx, hw, z_w[r], model.r_rate[r])
    symmetrize(P, i, n)
    fixed = nav
    fixed.q = quat_normalize(quat_mul(quat_from_rotvec(wp.vec3d(dx[0], dx[1], dx[2])), nav.q))
    fixed.v = nav.v - wp.vec3d(dx[DV], dx[DV + 1], dx[DV + 2])
    out_ts.gyro_bias = ts.gyro_bias + wp.vec3d(dx[EPS], dx[EPS + 1], dx[EPS + 2])
    out_ts.accel_bias = ts.accel_bias + wp.vec3d(dx[NABLA], dx[NABLA + 1], dx[NABLA + 2])
    out_ts.q_mis = quat_normalize(
        quat_mul(ts.q_mis, quat_from_rotvec(wp.vec3d(dx[MU], dx[MU + 1], dx[MU + 2])))
    )
    if model.flex != 0:
        out_ts.flex_angle = wp.vec3d(dx[TH], dx[TH + 1], dx[TH + 2])
        out_ts.flex_rate = wp.vec3d(dx[THD], dx[THD + 1], dx[THD + 2])
    if model.mv > 0:
        out_ts.master_vel = wp.vec3d(dx[model.mv], dx[model.mv + 1], dx[model.mv + 2])
    fixed = carried_along_arm(fixed, lat, lon, h, B * model.lever)
    return without_residues(fixed), out_ts


@wp.func
def bias_corrected_slave(ts: TransferState, meas: Increments, hs: wp.float64):
    """The slave's increments less the filter's bias estimates (the slave INS's vertical channel
    is left free: the velocity matching holds it)."""
    g = ts.gyro_bias * hs
    a = ts.accel_bias * hs
    corrected = Increments()
    corrected.dtheta1 = meas.dtheta1 - g
    corrected.dtheta2 = meas.dtheta2 - g
    corrected.dv1 = meas.dv1 - a
    corrected.dv2 = meas.dv2 - a
    return corrected


@wp.struct
class SlaveRecord:
    """A recorded ship's slave data of one launch (the ship's row: FleetOutput.record_slot)."""

    inc: wp.array3d(dtype=wp.float64)  # [row, sub-sample, measured dtheta dv, true dtheta dv]
    flex: wp.array3d(dtype=wp.float64)  # [row, update, flexure angle, rate at its end]


@dataclasses.dataclass(frozen=True)
class TransferVariant:
    """One slave kernel: the kind of motion its truth is compiled for (with the lever arm on), the
    slave's sensor model (full or default) and the strapdown algorithm."""

    motion: MotionKind = GENERIC
    full: bool = False
    algorithm: Algorithm = Algorithm.TWO_SAMPLE

    def __post_init__(self):
        object.__setattr__(self, "motion", MotionKind(*self.motion)._replace(lever=True))
        object.__setattr__(self, "algorithm", Algorithm(self.algorithm))


def transfer_kernel_name(v: TransferVariant) -> str:
    return (
        "transfer_advance"
        + ("_full" if v.full else "")
        + (f"_{v.algorithm.name.lower()}" if v.algorithm != Algorithm.TWO_SAMPLE else "")
        + (f"_{v.motion.tag}" if v.motion.tag else "")
    )


def _transfer_advance(v: TransferVariant):
    update = UPDATES[v.algorithm]
    true_update = truth_model(v.motion).truth_update
    full = v.full

    def transfer_advance(
        motion: Motion,
        world: SlaveWorld,
        model: TransferModel,
        cfg: RunConfig,
        arr: SlaveArrays,
        link: wp.array3d(dtype=wp.float64),
        step0: wp.int64,
        n_steps: wp.int32,
        out: wp.array3d(dtype=wp.float64),
        row0: wp.int32,
        record_slot: wp.array(dtype=wp.int32),
        rec: SlaveRecord,
    ):
        i = wp.tid()
        slot = recording_slot(cfg, record_slot, i)
        st = arr.truth[i]
        nav = arr.nav[i]
        fs = arr.flex[i]
        ts = arr.est[i]
        sensor = arr.sensor[i]
        hs = cfg.dt * wp.float64(0.5)
        unit = world.unit0 + wp.int64(i)
        consts = ship_constants(world.imu, i, hs)
        if wp.static(full):
            kg = term_constants(world.imu.gyro_terms, i)
            ka = term_constants(world.imu.accel_terms, i)
        qc = world.mounting[i]
        Cc = dcm_from_quat(qc)
        knot_every = wp.int64(world.flexure.knot_every)
        sum_dv = ts.sum_dv
        # the rigid-body correction at the update's start node (the last update's end node)
        fw0, ff0 = rigid_fix(st.node, world.arm)
        for j in range(n_steps):
            step = step0 + wp.int64(j)
            tau = wp.float64(0.0)
            if world.flexure.on != 0:
                if step >= (fs.knot + wp.int64(1)) * knot_every:
                    fs = flexure_next(world.flexure, fs, world.imu.key, unit)
                tau = wp.float64(step - fs.knot * knot_every) * cfg.dt
            u = wp.static(true_update)(motion, i, st, step, hs)
            t0 = wp.float64(step) * cfg.dt
            fw1, ff1 = rigid_fix(u.first.state.node, world.arm)
            fw2, ff2 = rigid_fix(u.second.state.node, world.arm)
            dtheta1, dv1 = slave_increment(
                world,
                Cc,
                fs,
                i,
                tau,
                t0,
                hs,
                st.node,
                u.first.state.node,
                u.first.dtheta,
                u.first.dv,
                fw0,
                ff0,
                fw1,
                ff1,
            )
            dtheta2, dv2 = slave_increment(
                world,
                Cc,
                fs,
                i,
                tau + hs,
                t0 + hs,
                hs,
                u.first.state.node,
                u.second.state.node,
                u.second.dtheta,
                u.second.dv,
                fw1,
                ff1,
                fw2,
                ff2,
            )
            fw0 = fw2
            ff0 = ff2
            true_inc = Increments()
            true_inc.dtheta1 = dtheta1
            true_inc.dtheta2 = dtheta2
            true_inc.dv1 = dv1
            true_inc.dv2 = dv2
            st = u.second.state
            if wp.static(full):
                meas, sensor = sense_full(
                    world.imu, consts, kg, ka, sensor, unit, step, true_inc, hs
                )
            else:
                meas = sense(world.imu, consts, unit, step, true_inc, hs)
            corrected = bias_corrected_slave(ts, meas, hs)
            nav = wp.static(update)(nav, corrected, cfg.dt)
            if slot >= 0:
                record_increments(rec.inc, slot, 2 * j, meas, true_inc)
                fl = slave_truth(world, Cc, qc, st, fs, i, tau + cfg.dt, t0 + cfg.dt)
                for c in range(3):
                    rec.flex[slot, j, c] = fl.flex_angle[c]
                    rec.flex[slot, j, 3 + c] = fl.flex_rate[c]
            sum_dv = sum_dv + corrected.dv1 + corrected.dv2
            if (j + 1) % model.link_every == 0:
                nav, ts = transfer_update(
                    arr.filt,
                    i,
                    model,
                    nav,
                    ts,
                    sum_dv / model.link_dt,
                    (wp.float64(3.0) * corrected.dtheta2 - corrected.dtheta1) / cfg.dt,
                    link,
                    (j + 1) / model.link_every - 1,
                )
                sum_dv = zero3()
            if (j + 1) % cfg.output_every == 0:
                truth = slave_truth(world, Cc, qc, st, fs, i, tau + cfg.dt, t0 + cfg.dt)
                gb, ab = true_biases(world, i, sensor, wp.static(int(full)))
                write_transfer_epoch(
                    out,
                    row0,
                    (j + 1) / cfg.output_every - 1,
                    i,
                    model,
                    arr.filt,
                    nav,
                    ts,
                    truth,
                    qc,
                    gb,
                    ab,
                    master_error(link, (j + 1) / model.link_every - 1, i),
                )
        ts.sum_dv = sum_dv
        arr.truth[i] = st
        arr.nav[i] = nav
        arr.flex[i] = fs
        arr.est[i] = ts
        arr.sensor[i] = sensor

    return transfer_advance


@functools.cache
def transfer_kernel_of(v: TransferVariant):
    """The cached builder of slave kernels, each in a module of its own."""
    return wp.kernel(
        _transfer_advance(v), name=transfer_kernel_name(v), module="unique", enable_backward=False
    )


# ------------------------------------------------------------------------------------------------
# Replay: the same filter on recorded or exported data (the slave's measured increments and the
# master's messages), without a truth: engine/transfer.py replay_transfer.


@wp.struct
class TransferReplayInput:
    link: wp.array3d(dtype=wp.float64)  # [message (0: the start message), LINK_* component, ship]
    dtheta: wp.array3d(dtype=wp.float64)  # [ship, sub-sample, axis] measured
    dv: wp.array3d(dtype=wp.float64)


def _transfer_replay(algorithm: Algorithm):
    update = UPDATES[Algorithm(algorithm)]

    def transfer_replay(
        model: TransferModel,
        lever: wp.vec3d,
        inp: TransferReplayInput,
        n_updates: wp.int32,
        dt: wp.float64,
        output_every: wp.int32,
        farr: FilterArrays,
        out: wp.array3d(dtype=wp.float64),
    ):
        """The filter's rows (write_estimates) at every output epoch of a replay, epoch 0 the
        start; the other rows of `out` are left as they are."""
        i = wp.tid()
        nav, ts = filter_start(farr, i, model, read_message(inp.link, 0, i), lever)
        write_estimates(out, 0, 0, i, model, farr, ts)
        hs = dt * wp.float64(0.5)
        sum_dv = zero3()
        for j in range(n_updates):
            meas = Increments()
            meas.dtheta1 = wp.vec3d(
                inp.dtheta[i, 2 * j, 0], inp.dtheta[i, 2 * j, 1], inp.dtheta[i, 2 * j, 2]
            )
            meas.dtheta2 = wp.vec3d(
                inp.dtheta[i, 2 * j + 1, 0],
                inp.dtheta[i, 2 * j + 1, 1],
                inp.dtheta[i, 2 * j + 1, 2],
            )
            meas.dv1 = wp.vec3d(inp.dv[i, 2 * j, 0], inp.dv[i, 2 * j, 1], inp.dv[i, 2 * j, 2])
            meas.dv2 = wp.vec3d(
                inp.dv[i, 2 * j + 1, 0], inp.dv[i, 2 * j + 1, 1], inp.dv[i, 2 * j + 1, 2]
            )
            corrected = bias_corrected_slave(ts, meas, hs)
            nav = wp.static(update)(nav, corrected, dt)
            sum_dv = sum_dv + corrected.dv1 + corrected.dv2
            if (j + 1) % model.link_every == 0:
                nav, ts = transfer_update(
                    farr,
                    i,
                    model,
                    nav,
                    ts,
                    sum_dv / model.link_dt,
                    (wp.float64(3.0) * corrected.dtheta2 - corrected.dtheta1) / dt,
                    inp.link,
                    (j + 1) / model.link_every,
                )
                sum_dv = zero3()
            if (j + 1) % output_every == 0:
                write_estimates(out, 0, (j + 1) / output_every, i, model, farr, ts)

    return transfer_replay


@functools.cache
def transfer_replay_kernel(algorithm: Algorithm = Algorithm.TWO_SAMPLE):
    a = Algorithm(algorithm)
    name = "transfer_replay" + (f"_{a.name.lower()}" if a != Algorithm.TWO_SAMPLE else "")
    return wp.kernel(_transfer_replay(a), name=name, module="unique", enable_backward=False)
