"""Error-state (indirect) Kalman filter of one ship, closed loop, as building blocks of the aided
fleet kernels.

States (15), the first 15 of engine/physics/linear_error.py (the one host-side home of the model,
whose docstring derives every entry of F used here), and the optional scale-factor states of
[filter] scale_factor_states after them, in this order where chosen (FilterModel.sf_gyro, sf_accel,
sf_log: their first index, 0 when absent)::

    x = [phi(3) | dv(3) | dL, dlam, dh | eps(3) | nabla(3) | dKg(3) | dKa(3) | dk_log | dmu_log(3)]
         0:3      3:6     6    7    8    9:12     12:15     (15 + ..., as chosen)

dKg, dKa: linear_error's gyro and accelerometer scale-factor states (F columns -C diag(w_ib^b) on
phi and C diag(f^b) on dv; the sensor is (1 + k)(true + bias + noise), kernels/imu.py); dk_log: the
log / DVL's. Each is the residual (1 + k) / (1 + k_est) - 1 of a random constant (no process noise,
P0 from filter.*_scale_factor_sigma); dmu_log: the residual mu - mu_est of the log / DVL
misalignment (a random constant, P0 from filter.log_misalignment_sigma). P is stored with the stride
N_MAX (every optional state) whatever n_states is, and every loop runs over the runtime n_states, so
the 15-state filter's arithmetic is that without the options.

phi: C_b^n(nav) = (I - [phi x]) C_b^n(true); dv, dL, dlam, dh (up) = nav minus truth; eps, nabla:
the gyro and accelerometer biases left after the filter's own bias estimates are removed from the
increments. Closed loop: after every fix the estimate corrects the INS (q <- q(phi) q, v -= dv, lat,
lon, h -= dL, dlam, dh), the bias estimates (b += eps, nabla) and the scale-factor estimates (1 + k
<- (1 + k)(1 + dk): the INS divides the increments by 1 + k before removing the biases,
`bias_corrected` in fleet.py; the log's prediction is multiplied by it), and the error state
restarts at zero, so only P is carried between fixes.

Covariance (float64, per ship in a global slice [N_MAX * N_MAX, ship] so that a GPU warp reads it
coalesced):
* propagation every `prop_every` updates (the sub-rate, 10 Hz by default) with F evaluated at the
  navigation solution (lat, h, v, C_b^n) and the mean specific force of the interval (sum of the
  corrected dv over it), by the discrete transition Phi = I + F T + (F T)^2 / 2 and the trapezoidal
  process noise P <- Phi (P + Qc T/2) Phi^T + Qc T/2, Qc = blockdiag(C N_g^2 C^T, C N_a^2 C^T,
  Q_eps, Q_nabla, 0) from the IMU model the filter assumes (the mean body rate of the interval, from
  the corrected angle increments, enters the gyro scale-factor columns);
* measurement updates one scalar at a time in Joseph form, P <- (I - K H) P (I - K H)^T + K R K^T,
  symmetrised after each fix: P stays symmetric positive semi-definite however the gains round;
* a vertical channel replaced by the truth ("truth") keeps no dv_D, dh uncertainty: their rows and
  columns of F and P are zero, as in linear_error.

GNSS fixes are the truth plus white noise from the counter RNG (DOMAIN_AIDING_NOISE, streams 0..2 at
the fix's update index), so a ship's fixes do not depend on its shard or launch. A log (forward
axis) or DVL (three body axes) measures the velocity over ground of its own point in its axes, with
a per-ship scale factor and misalignment (`body_velocity_fix`, streams 3..4 for the noise, 6..7 at
index 0 for the ship's constants); a depth sensor the depth of the IMU point (`depth_fix`, stream
5). The scale factor is a filter state only with "log", the misalignment only with
"log_misalignment". A GNSS antenna on a lever arm, or a GNSS position bias, takes `antenna_update`
instead: the fix is the antenna's position and velocity, the filter's h(x) carries its own lever arm
(C_b^n l and its attitude Jacobian). The bias (`gnss_bias_advance`: first-order Gauss-Markov or
random walk per ship, streams 8..11) and a heading reference's constant bias (`heading_fix`, streams
12..13) are not filter states: the filter is told them as white noise through an inflated R (the
default of filter.position_noise and filter.heading_noise), which keeps the state a fixed state
vector and every other scenario's kernel path unchanged, at the price the NEES shows when the bias
is correlated over many fixes (tests/test_aided_gnss.py). Outage windows are per ship ([outage,
ship] update counts; drawn ones from engine/parameters.py draw_outages).

Alignment at the mooring ([alignment]): the coarse step integrates the body attitude and the
specific force in the body-inertial frame of t = 0 (`inertial_sums`) and solves the attitude
analytically (`coarse_alignment`, TRIAD of the integrals at T/2 and T against their values in the
navigation-inertial frame), so the hull's sway averages out; the fine step is this filter with
zero-velocity and known-position measurements (`moored_update`)."""

import warp as wp

from fleetins.engine.physics import philox

from fleetins.engine.physics.channels import (
    AIDED_GROUP_CHANNELS,
    N_AIDED_CHANNELS,
    N_OUTPUT_CHANNELS,
    aided_block,
)

from .attitude import dcm_from_quat, quat_from_euler, quat_from_rotvec, quat_mul, quat_normalize
from .error import attitude_error
from .earth import (
    EARTH_RATE,
    GAMMA_E,
    GRAVITY_M,
    SOMIGLIANA_K,
    WGS84_A,
    WGS84_E2,
    WGS84_F,
    EarthPoint,
    earth_point,
)
from .rng import normal_pair
from .strapdown import TWO_THIRDS, NavState, without_residues
from .trajectory import TruthState

wp.set_module_options({"enable_backward": False})

N_STATES = 15  # the base states, at the fixed offsets below
N_MAX = (
    N_STATES + 3 + 3 + 1 + 3
)  # with every optional state (gyro, accel, log scale factors, log misalignment)
N_ENTRIES = (
    N_MAX * N_MAX
)  # the stride of P is N_MAX whatever the count: the 15-state arithmetic is unchanged
NS = wp.constant(N_MAX)
BASE = wp.constant(N_STATES)
VD = wp.constant(5)
DL = wp.constant(6)
DLAM = wp.constant(7)
DH = wp.constant(8)
EPS = wp.constant(9)
NABLA = wp.constant(12)
AIDING_STREAM = wp.constant(
    wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 0)))
)  # +0..+2
# log / DVL white noise +3..+4 and depth noise +5 at the fix's update index; the per-ship scale
# factor and misalignment of the log / DVL +6..+7 at index 0 (a constant of the ship)
BODY_VELOCITY_STREAM = wp.constant(wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 3))))
DEPTH_STREAM = wp.constant(wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 5))))
BODY_VELOCITY_ERROR_STREAM = wp.constant(
    wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 6)))
)
# the GNSS position bias: its start +8..+9 at index 0, its driving noise +10..+11 at the update of
# each fix slot; the heading reference's white noise +12 at the fix's update, its per-ship bias +13
# at index 0
GNSS_BIAS_START_STREAM = wp.constant(
    wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 8)))
)
GNSS_BIAS_STEP_STREAM = wp.constant(
    wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 10)))
)
HEADING_STREAM = wp.constant(wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 12))))
HEADING_BIAS_STREAM = wp.constant(wp.uint32(int(philox.stream_id(philox.DOMAIN_AIDING_NOISE, 13))))

vecx = wp.types.vector(
    length=N_MAX, dtype=wp.float64
)  # a state-sized vector; entries from n_states on are 0
mat39 = wp.types.matrix(shape=(3, 9), dtype=wp.float64)


@wp.struct
class FilterModel:
    """What the filter assumes and when it is aided (engine/parameters.py build_filter)."""

    n_states: (
        wp.int32
    )  # 15 + the scale-factor states (a runtime count: Warp would unroll loops over a
    # constant range)
    sf_gyro: wp.int32  # first state of the gyro scale-factor errors (x, y, z); 0: not states
    sf_accel: wp.int32  # ... of the accelerometer scale-factor errors; 0: not states
    sf_log: wp.int32  # the log / DVL scale-factor error; 0: not a state
    sf_mis: wp.int32  # first of the log / DVL misalignment angles (x, y, z); 0: not states
    p0_gyro_scale: wp.vec3d  # their initial variances
    p0_accel_scale: wp.vec3d
    p0_log_scale: wp.float64
    p0_log_mis: wp.float64  # per axis (rad^2)
    prop_every: wp.int32  # updates per covariance propagation
    prop_dt: wp.float64  # s, prop_every * dt
    fix_every: wp.int32  # updates per GNSS fix (a multiple of prop_every)
    fix_first: wp.int64  # first and last update count k (fix at t = k dt) that may carry a fix
    fix_last: wp.int64
    n_outages: wp.int32
    outage_first: wp.array2d(
        dtype=wp.int64
    )  # [outage, ship]: update counts [first, end) without fixes
    outage_end: wp.array2d(dtype=wp.int64)
    measure_pos: wp.int32
    measure_vel: wp.int32
    pos_noise: wp.vec3d  # simulated fix noise, 1-sigma N, E, D (m)
    vel_noise: wp.vec3d  # (m/s)
    r_pos: wp.vec3d  # assumed measurement variances
    r_vel: wp.vec3d
    q_gyro: wp.vec3d  # assumed white-noise PSDs (N^2) of the gyros and accelerometers
    q_accel: wp.vec3d
    q_gyro_bias: wp.vec3d  # assumed random-walk PSDs of the biases
    q_accel_bias: wp.vec3d
    p0_att: wp.vec3d  # initial variances: phi, velocity, position N E D (m^2), biases
    p0_vel: wp.vec3d
    p0_pos: wp.vec3d
    p0_gyro_bias: wp.vec3d
    p0_accel_bias: wp.vec3d
    vertical_free: wp.int32  # 0: dv_D and dh are replaced by the truth (no uncertainty)
    align_coarse: wp.int64  # [alignment]: update count that ends the coarse alignment (0: none)
    align_end: (
        wp.int64
    )  # last update count of the fine alignment's zero-velocity / fixed-position updates
    align_r_pos: wp.vec3d  # their assumed variances
    align_r_vel: wp.vec3d
    align_p0_att: (
        wp.vec3d
    )  # variances after the coarse alignment: phi N, E, D; velocity; position (m^2)
    align_p0_vel: wp.vec3d
    align_p0_pos: wp.vec3d
    bv_every: wp.int32  # updates per log / DVL fix (0: no log or DVL); a multiple of prop_every
    bv_first: wp.int64  # first and last update count that may carry one
    bv_last: wp.int64
    bv_axes: wp.int32  # 1: forward only (log), 3: forward, starboard, down (DVL)
    bv_noise: wp.vec3d  # simulated white noise, 1-sigma per body axis (m/s)
    bv_scale_sigma: wp.float64  # 1-sigma of the per-ship scale-factor error (dimensionless)
    bv_misalign_sigma: wp.float64  # 1-sigma of the per-ship misalignment, per axis (rad)
    bv_lever: wp.vec3d  # sensor from the IMU, body axes (m)
    r_bv: wp.vec3d  # assumed measurement variances per body axis
    depth_every: wp.int32  # updates per depth fix (0: no depth sensor)
    depth_first: wp.int64
    depth_last: wp.int64
    depth_noise: wp.float64  # simulated 1-sigma (m)
    r_depth: wp.float64  # assumed variance (m^2)
    gnss_antenna: (
        wp.int32
    )  # 1: fixes of the antenna (lever arm) and / or with a bias (`antenna_update`)
    gnss_lever: wp.vec3d  # antenna from the IMU, body axes (m): the simulated fixes
    gnss_lever_model: wp.vec3d  # the lever arm of the filter's measurement model
    gnss_bias_on: wp.int32  # 1: a per-ship position bias (`gnss_bias_advance`)
    gnss_bias_start: wp.vec3d  # its 1-sigma at t = 0, N, E, D (m)
    gnss_bias_decay: wp.float64  # exp(-fix interval / correlation time); 1 for a random walk
    gnss_bias_step: wp.vec3d  # 1-sigma of its driving increment per fix interval (m)
    hd_every: wp.int32  # updates per heading fix (0: no heading reference)
    hd_first: wp.int64
    hd_last: wp.int64
    hd_noise: wp.float64  # simulated white noise, 1-sigma (rad)
    hd_bias_sigma: wp.float64  # 1-sigma of the per-ship constant bias (rad)
    r_heading: wp.float64  # assumed variance (rad^2)


@wp.struct
class FilterState:
    """What one ship's filter carries besides P."""

    gyro_bias: wp.vec3d  # bias estimates removed from every increment (rad/s, m/s^2)
    accel_bias: wp.vec3d
    sum_dv: wp.vec3d  # corrected velocity increments since the last propagation
    align_q: wp.quatd  # coarse alignment: body attitude in the body-inertial frame b0 of t = 0
    align_v: wp.vec3d  # integrated specific force in b0 since t = 0
    align_v1: wp.vec3d  # the same at half the coarse alignment
    gnss_bias: wp.vec3d  # the GNSS position bias at the last fix slot, N, E, D (m)
    gyro_scale: wp.vec3d  # scale-factor estimates k: the INS divides the increments by 1 + k
    accel_scale: wp.vec3d
    log_scale: (
        wp.float64
    )  # the log / DVL's: the filter's predicted reading is (1 + k) times the velocity
    sum_dtheta: wp.vec3d  # corrected angle increments since the last propagation
    log_misalignment: (
        wp.vec3d
    )  # the log / DVL's misalignment estimate mu: its predicted reading uses I - [mu x]


@wp.struct
class ScaleFactors:
    """One ship's true scale-factor errors (the drawn constants), for the true errors of the
    filter's states."""

    gyro: wp.vec3d
    accel: wp.vec3d
    log: wp.float64
    log_misalignment: wp.vec3d


@wp.struct
class FilterArrays:
    state: wp.array(dtype=FilterState)
    cov: wp.array2d(dtype=wp.float64)  # P [N_MAX * r + c, ship]
    work_a: wp.array2d(dtype=wp.float64)  # F, then A P; the Cholesky factor of the NEES
    work_b: wp.array2d(dtype=wp.float64)  # A = Phi - I


@wp.func
def ix(r: wp.int32, c: wp.int32):
    return r * NS + c


@wp.func
def skew_mat(a: wp.vec3d):
    zero = wp.float64(0.0)
    return wp.mat33d(zero, -a[2], a[1], a[2], zero, -a[0], -a[1], a[0], zero)


@wp.struct
class EarthDerivatives:
    """d(R_M)/dL, d(R_N)/dL and the normal-gravity derivatives (engine/physics/earth.py
    earth_model)."""

    d_rm: wp.float64
    d_rn: wp.float64
    dgamma_dlat: wp.float64
    dgamma_dh: wp.float64


@wp.func
def earth_derivatives(s: wp.float64, c: wp.float64, h: wp.float64):
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    inv = one / wp.sqrt(one - WGS84_E2 * s * s)
    inv3 = inv * inv * inv
    d = EarthDerivatives()
    d.d_rm = wp.float64(3.0) * WGS84_A * (one - WGS84_E2) * WGS84_E2 * s * c * inv3 * inv * inv
    d.d_rn = WGS84_A * WGS84_E2 * s * c * inv3
    gamma0 = GAMMA_E * (one + SOMIGLIANA_K * s * s) * inv
    dgamma0 = GAMMA_E * (
        two * SOMIGLIANA_K * s * c * inv + (one + SOMIGLIANA_K * s * s) * WGS84_E2 * s * c * inv3
    )
    a = WGS84_A
    height = (
        one
        - two * h / a * (one + WGS84_F + GRAVITY_M - two * WGS84_F * s * s)
        + wp.float64(3.0) * h * h / (a * a)
    )
    d.dgamma_dlat = dgamma0 * height + gamma0 * wp.float64(8.0) * WGS84_F * h * s * c / a
    d.dgamma_dh = gamma0 * (
        -two / a * (one + WGS84_F + GRAVITY_M - two * WGS84_F * s * s)
        + wp.float64(6.0) * h / (a * a)
    )
    return d


@wp.func
def rate_jacobian(p: EarthPoint, d: EarthDerivatives, v: wp.vec3d, ie_weight: wp.float64):
    """ie_weight J_ie + J_en: the Jacobian of ie_weight w_ie + w_en in the 9 navigation-error
    states."""
    J = mat39()
    rm = p.r_meridian
    rn = p.r_normal
    tl = p.sin_lat * p.sec_lat
    vn = v[0]
    ve = v[1]
    J[0, 6] = -ie_weight * EARTH_RATE * p.sin_lat - ve * d.d_rn / (rn * rn)
    J[2, 6] = (
        -ie_weight * EARTH_RATE * p.cos_lat
        - ve * p.sec_lat * p.sec_lat / rn
        + ve * tl * d.d_rn / (rn * rn)
    )
    J[0, 4] = wp.float64(1.0) / rn
    J[0, 8] = -ve / (rn * rn)
    J[1, 3] = -wp.float64(1.0) / rm
    J[1, 6] = vn * d.d_rm / (rm * rm)
    J[1, 8] = vn / (rm * rm)
    J[2, 4] = -tl / rn
    J[2, 8] = ve * tl / (rn * rn)
    return J


@wp.func
def write_error_model(
    F: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    lat: wp.float64,
    h: wp.float64,
    v: wp.vec3d,
    C: wp.mat33d,
    f_b: wp.vec3d,
    w_b: wp.vec3d,
    vertical_free: wp.int32,
    n: wp.int32,
    sf_gyro: wp.int32,
    sf_accel: wp.int32,
):
    """Continuous-time F (n x n) of the linear SINS error model at one navigation state into F[:,
    i]: the 15 and the scale-factor columns -C diag(w_ib^b) (phi) and C diag(f^b) (dv) where they
    are states (sf_gyro, sf_accel > 0; linear_error's DKG, DKA)."""
    zero = wp.float64(0.0)
    for r in range(n):
        for col in range(n):
            F[ix(r, col), i] = zero
    s = wp.sin(lat)
    c = wp.cos(lat)
    p = earth_point(s, c, h)
    d = earth_derivatives(s, c, h)
    w_ie = wp.vec3d(EARTH_RATE * c, zero, -EARTH_RATE * s)
    w_en = wp.vec3d(v[1] / p.r_normal, -v[0] / p.r_meridian, -v[1] * s * p.sec_lat / p.r_normal)
    f_n = C * f_b
    J1 = rate_jacobian(p, d, v, wp.float64(1.0))
    J2 = rate_jacobian(p, d, v, wp.float64(2.0))
    sv = skew_mat(v)
    a_phi = -skew_mat(w_ie + w_en)
    a_dv = -skew_mat(wp.float64(2.0) * w_ie + w_en)
    f_x = skew_mat(f_n)
    for r in range(3):
        for col in range(3):
            F[ix(r, col), i] = a_phi[r, col]
            F[ix(3 + r, col), i] = f_x[r, col]
            F[ix(3 + r, 3 + col), i] = a_dv[r, col]
            F[ix(r, EPS + col), i] = -C[r, col]
            F[ix(3 + r, NABLA + col), i] = C[r, col]
        for col in range(9):
            F[ix(r, col), i] = F[ix(r, col), i] + J1[r, col]
            coupling = sv[r, 0] * J2[0, col] + sv[r, 1] * J2[1, col] + sv[r, 2] * J2[2, col]
            F[ix(3 + r, col), i] = F[ix(3 + r, col), i] + coupling
        if sf_gyro > 0:
            for col in range(3):
                F[ix(r, sf_gyro + col), i] = -C[r, col] * w_b[col]
        if sf_accel > 0:
            for col in range(3):
                F[ix(3 + r, sf_accel + col), i] = C[r, col] * f_b[col]
    F[ix(VD, DL), i] = F[ix(VD, DL), i] + d.dgamma_dlat
    F[ix(VD, DH), i] = F[ix(VD, DH), i] + d.dgamma_dh
    rm = p.r_meridian
    rn = p.r_normal
    sec = p.sec_lat
    F[ix(DL, 3), i] = wp.float64(1.0) / rm
    F[ix(DL, DL), i] = -v[0] * d.d_rm / (rm * rm)
    F[ix(DL, DH), i] = -v[0] / (rm * rm)
    F[ix(DLAM, 4), i] = sec / rn
    F[ix(DLAM, DL), i] = v[1] * s * sec * sec / rn - v[1] * d.d_rn * sec / (rn * rn)
    F[ix(DLAM, DH), i] = -v[1] * sec / (rn * rn)
    F[ix(DH, VD), i] = -wp.float64(1.0)
    if vertical_free == 0:
        for k in range(n):
            F[ix(VD, k), i] = zero
            F[ix(DH, k), i] = zero
            F[ix(k, VD), i] = zero
            F[ix(k, DH), i] = zero


@wp.func
def vertical_kept(k: wp.int32, vertical_free: wp.int32):
    """False for dv_D and dh when the vertical channel is replaced by the truth."""
    return vertical_free != 0 or (k != VD and k != DH)


@wp.func
def add_process_noise(
    P: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    model: FilterModel,
    C: wp.mat33d,
    scale: wp.float64,
):
    """P += Qc * scale (Qc: attitude and velocity blocks rotated to NED, bias random walks
    diagonal)."""
    q_att = C * wp.diag(model.q_gyro) * wp.transpose(C)
    q_vel = C * wp.diag(model.q_accel) * wp.transpose(C)
    for r in range(3):
        for c in range(3):
            P[ix(r, c), i] = P[ix(r, c), i] + q_att[r, c] * scale
            if vertical_kept(3 + r, model.vertical_free) and vertical_kept(
                3 + c, model.vertical_free
            ):
                P[ix(3 + r, 3 + c), i] = P[ix(3 + r, 3 + c), i] + q_vel[r, c] * scale
        P[ix(EPS + r, EPS + r), i] = P[ix(EPS + r, EPS + r), i] + model.q_gyro_bias[r] * scale
        P[ix(NABLA + r, NABLA + r), i] = (
            P[ix(NABLA + r, NABLA + r), i] + model.q_accel_bias[r] * scale
        )


@wp.func
def propagate_covariance(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
    nav: NavState,
    C: wp.mat33d,
    f_b: wp.vec3d,
    w_b: wp.vec3d,
):
    """P <- Phi (P + Qc T/2) Phi^T + Qc T/2 over one propagation interval T (module docstring); f_b,
    w_b: the mean corrected specific force and body rate of the interval."""
    n = model.n_states
    T = model.prop_dt
    half_t2 = wp.float64(0.5) * T * T
    F = arr.work_a
    A = arr.work_b
    P = arr.cov
    write_error_model(
        F,
        i,
        nav.lat,
        nav.h,
        nav.v,
        C,
        f_b,
        w_b,
        model.vertical_free,
        n,
        model.sf_gyro,
        model.sf_accel,
    )
    for r in range(n):
        for c in range(n):
            s = wp.float64(0.0)
            for k in range(n):
                s += F[ix(r, k), i] * F[ix(k, c), i]
            A[ix(r, c), i] = F[ix(r, c), i] * T + s * half_t2
    add_process_noise(P, i, model, C, wp.float64(0.5) * T)
    M = arr.work_a  # F is no longer needed: M = A P
    for r in range(n):
        for c in range(n):
            s = wp.float64(0.0)
            for k in range(n):
                s += A[ix(r, k), i] * P[ix(k, c), i]
            M[ix(r, c), i] = s
    for r in range(n):
        for c in range(r, n):
            s = wp.float64(0.0)
            for k in range(n):
                s += M[ix(r, k), i] * A[ix(c, k), i]
            value = P[ix(r, c), i] + M[ix(r, c), i] + M[ix(c, r), i] + s
            P[ix(r, c), i] = value
            P[ix(c, r), i] = value
    add_process_noise(P, i, model, C, wp.float64(0.5) * T)


@wp.func
def scalar_update(
    P: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    n: wp.int32,
    dx: vecx,
    state: wp.int32,
    h: wp.float64,
    z: wp.float64,
    r: wp.float64,
):
    """One scalar measurement z = h x[state] + noise (variance r) in Joseph form; returns the
    updated estimate."""
    row = vecx()
    for k in range(n):
        row[k] = P[ix(state, k), i]
    S = h * h * row[state] + r
    K = row * (h / S)
    innovation = z - h * dx[state]
    col_a = vecx()  # column `state` of A = (I - K h e_state^T) P
    for k in range(n):
        col_a[k] = row[k] - K[k] * h * row[state]
    for a in range(n):
        for b in range(n):
            A_ab = P[ix(a, b), i] - K[a] * h * row[b]
            P[ix(a, b), i] = A_ab - col_a[a] * h * K[b] + r * K[a] * K[b]
    return dx + K * innovation


@wp.func
def symmetrize(P: wp.array2d(dtype=wp.float64), i: wp.int32, n: wp.int32):
    for r in range(n):
        for c in range(r + 1, n):
            m = wp.float64(0.5) * (P[ix(r, c), i] + P[ix(c, r), i])
            P[ix(r, c), i] = m
            P[ix(c, r), i] = m


@wp.func
def fix_due(model: FilterModel, k: wp.int64, i: wp.int32):
    """True when update count k (time k dt) carries a GNSS fix for ship i (its own outage
    windows)."""
    due = (
        k % wp.int64(model.fix_every) == wp.int64(0)
        and k >= model.fix_first
        and k <= model.fix_last
    )
    for o in range(model.n_outages):
        if k >= model.outage_first[o, i] and k < model.outage_end[o, i]:
            due = False
    return due


@wp.func
def gnss_bias_advance(
    model: FilterModel, fs: FilterState, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64
):
    """The GNSS position bias at fix slot k (every fix interval from t = 0, outages included, so
    that it does not depend on which fixes are taken): b(k) = a b(k - fix interval) + sigma_step
    w(k), from b(0) = sigma_0 z drawn at index 0; a first-order Gauss-Markov process (sigma_step =
    sigma sqrt(1 - a^2)) or a random walk (a = 1)."""
    out = fs
    if model.gnss_bias_on != 0 and k % wp.int64(model.fix_every) == wp.int64(0):
        prev = fs.gnss_bias
        if k == wp.int64(model.fix_every):
            z1 = normal_pair(key, ship_global, wp.int64(0), GNSS_BIAS_START_STREAM)
            z2 = normal_pair(key, ship_global, wp.int64(0), GNSS_BIAS_START_STREAM + wp.uint32(1))
            prev = wp.cw_mul(wp.vec3d(z1[0], z1[1], z2[0]), model.gnss_bias_start)
        w1 = normal_pair(key, ship_global, k, GNSS_BIAS_STEP_STREAM)
        w2 = normal_pair(key, ship_global, k, GNSS_BIAS_STEP_STREAM + wp.uint32(1))
        out.gnss_bias = prev * model.gnss_bias_decay + wp.cw_mul(
            wp.vec3d(w1[0], w1[1], w2[0]), model.gnss_bias_step
        )
    return out


@wp.func
def gnss_fix(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    truth: TruthState,
    w_ib_nav: wp.vec3d,
):
    """A fix (truth plus noise) through the Joseph updates, then the closed-loop correction of INS
    and biases: of the IMU point (`position_velocity_update`), or of the antenna and / or with a
    bias (`antenna_update`)."""
    n1 = normal_pair(key, ship_global, k, AIDING_STREAM)
    n2 = normal_pair(key, ship_global, k, AIDING_STREAM + wp.uint32(1))
    n3 = normal_pair(key, ship_global, k, AIDING_STREAM + wp.uint32(2))
    pos_noise = wp.cw_mul(wp.vec3d(n1[0], n1[1], n2[0]), model.pos_noise)
    vel_noise = wp.cw_mul(wp.vec3d(n2[1], n3[0], n3[1]), model.vel_noise)
    if model.gnss_antenna != 0:
        return antenna_update(
            arr, i, model, nav, fs, truth, w_ib_nav, pos_noise + fs.gnss_bias, vel_noise
        )
    return position_velocity_update(
        arr,
        i,
        model,
        nav,
        fs,
        truth.lat,
        truth.lon,
        truth.h,
        truth.node.vel,
        pos_noise,
        vel_noise,
        model.r_pos,
        model.r_vel,
        model.measure_pos,
        model.measure_vel,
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
    model: FilterModel,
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
    lever_true = C_true * model.gnss_lever
    vel_true = C_true * wp.cross(w_eb_true, model.gnss_lever)
    C = dcm_from_quat(nav.q)
    lm = model.gnss_lever_model
    w_eb_nav = w_ib_nav - earth_rate_body(wp.transpose(C), nav.lat)
    lever_nav = C * lm
    vel_nav = C * wp.cross(w_eb_nav, lm)
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    to_east = p.r_normal * p.cos_lat
    P = arr.cov
    n = model.n_states
    dx = vecx()
    if model.measure_pos != 0:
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
            if a < 2 or model.vertical_free != 0:
                h = antenna_position_jacobian(C, lm, a, p.r_meridian, to_east)
                dx = row_update(P, i, n, dx, h, z[a], model.r_pos[a])
    if model.measure_vel != 0:
        z = nav.v + vel_nav - truth.node.vel - vel_true - vel_noise
        for a in range(3):
            if a < 2 or model.vertical_free != 0:
                h = antenna_velocity_jacobian(C, w_eb_nav, lm, a)
                if model.vertical_free == 0:
                    h[VD] = wp.float64(0.0)
                dx = row_update(P, i, n, dx, h, z[a], model.r_vel[a])
    symmetrize(P, i, n)
    return closed_loop_correction(nav, fs, dx, model)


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
    model: FilterModel,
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
    bias = normal_pair(key, ship_global, wp.int64(0), HEADING_BIAS_STREAM)[0] * model.hd_bias_sigma
    noise = normal_pair(key, ship_global, k, HEADING_STREAM)[0] * model.hd_noise
    C = dcm_from_quat(nav.q)
    z = wp.atan2(C[1, 0], C[0, 0]) - (true_heading + bias + noise)
    z = wp.atan2(wp.sin(z), wp.cos(z))
    dx = vecx()
    dx = row_update(arr.cov, i, model.n_states, dx, heading_jacobian(C), z, model.r_heading)
    symmetrize(arr.cov, i, model.n_states)
    return closed_loop_correction(nav, fs, dx, model)


@wp.func
def moored_update(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
    nav: NavState,
    fs: FilterState,
    lat: wp.float64,
    lon: wp.float64,
    h: wp.float64,
):
    """Fine alignment at the mooring: zero velocity and the known position as measurements (no
    simulated noise: the ship's own sway is what they leave out), with the assumed variances of
    [alignment]."""
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    return position_velocity_update(
        arr,
        i,
        model,
        nav,
        fs,
        lat,
        lon,
        h,
        zero,
        zero,
        zero,
        model.align_r_pos,
        model.align_r_vel,
        1,
        1,
    )


@wp.func
def position_velocity_update(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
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
    n = model.n_states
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
        if model.vertical_free != 0:
            z_u = (nav.h - true_h) + pos_noise[2]
            dx = scalar_update(P, i, n, dx, DH, wp.float64(1.0), z_u, r_pos[2])
    if measure_vel != 0:
        for a in range(3):
            if a < 2 or model.vertical_free != 0:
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
    return closed_loop_correction(nav, fs, dx, model)


@wp.func
def closed_loop_correction(nav: NavState, fs: FilterState, dx: vecx, model: FilterModel):
    """The estimate corrects the INS, the bias estimates and the scale-factor estimates (the error
    state restarts at zero). A scale-factor state is the residual d = (1 + k) / (1 + k_est) - 1 of
    the increments divided by 1 + k_est, so 1 + k_est <- (1 + k_est) (1 + d_est)."""
    fixed = nav
    fixed.q = quat_normalize(quat_mul(quat_from_rotvec(wp.vec3d(dx[0], dx[1], dx[2])), nav.q))
    fixed.v = nav.v - wp.vec3d(dx[3], dx[4], dx[5])
    fixed.lat = nav.lat - dx[6]
    fixed.lon = nav.lon - dx[7]
    fixed.h = nav.h - dx[8]
    fs_out = fs
    fs_out.gyro_bias = fs.gyro_bias + wp.vec3d(dx[9], dx[10], dx[11])
    fs_out.accel_bias = fs.accel_bias + wp.vec3d(dx[12], dx[13], dx[14])
    one = wp.float64(1.0)
    ones = wp.vec3d(one, one, one)
    if model.sf_gyro > 0:
        g = model.sf_gyro
        fs_out.gyro_scale = fs.gyro_scale + wp.cw_mul(
            ones + fs.gyro_scale, wp.vec3d(dx[g], dx[g + 1], dx[g + 2])
        )
    if model.sf_accel > 0:
        s = model.sf_accel
        fs_out.accel_scale = fs.accel_scale + wp.cw_mul(
            ones + fs.accel_scale, wp.vec3d(dx[s], dx[s + 1], dx[s + 2])
        )
    if model.sf_log > 0:
        fs_out.log_scale = fs.log_scale + (one + fs.log_scale) * dx[model.sf_log]
    if model.sf_mis > 0:
        m = model.sf_mis
        fs_out.log_misalignment = fs.log_misalignment + wp.vec3d(dx[m], dx[m + 1], dx[m + 2])
    return without_residues(fixed), fs_out


@wp.func
def initial_covariance(
    arr: FilterArrays, i: wp.int32, model: FilterModel, lat: wp.float64, h: wp.float64
):
    """Diagonal P0 from the assumed initial sigmas (position N, E, D in metres -> dL, dlam, dh);
    zero estimates."""
    reset_covariance(arr, i, model, lat, h, model.p0_att, model.p0_vel, model.p0_pos)
    fs = FilterState()
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    fs.gyro_bias = zero
    fs.accel_bias = zero
    fs.sum_dv = zero
    fs.align_q = wp.quatd(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    fs.align_v = zero
    fs.align_v1 = zero
    fs.gnss_bias = zero
    fs.gyro_scale = zero
    fs.accel_scale = zero
    fs.log_scale = wp.float64(0.0)
    fs.sum_dtheta = zero
    fs.log_misalignment = zero
    arr.state[i] = fs


@wp.func
def reset_covariance(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
    lat: wp.float64,
    h: wp.float64,
    p0_att: wp.vec3d,
    p0_vel: wp.vec3d,
    p0_pos: wp.vec3d,
):
    """Diagonal P from navigation-error variances (position in m^2 N, E, D) and the assumed bias and
    scale-factor variances."""
    P = arr.cov
    n = model.n_states
    for r in range(n):
        for c in range(n):
            P[ix(r, c), i] = wp.float64(0.0)
    p = earth_point(wp.sin(lat), wp.cos(lat), h)
    to_east = p.r_normal * p.cos_lat
    pos = wp.vec3d(
        p0_pos[0] / (p.r_meridian * p.r_meridian), p0_pos[1] / (to_east * to_east), p0_pos[2]
    )
    for a in range(3):
        P[ix(a, a), i] = p0_att[a]
        P[ix(3 + a, 3 + a), i] = p0_vel[a]
        P[ix(DL + a, DL + a), i] = pos[a]
        P[ix(EPS + a, EPS + a), i] = model.p0_gyro_bias[a]
        P[ix(NABLA + a, NABLA + a), i] = model.p0_accel_bias[a]
        if model.sf_gyro > 0:
            P[ix(model.sf_gyro + a, model.sf_gyro + a), i] = model.p0_gyro_scale[a]
        if model.sf_accel > 0:
            P[ix(model.sf_accel + a, model.sf_accel + a), i] = model.p0_accel_scale[a]
    if model.sf_log > 0:
        P[ix(model.sf_log, model.sf_log), i] = model.p0_log_scale
    if model.sf_mis > 0:
        for a in range(3):
            P[ix(model.sf_mis + a, model.sf_mis + a), i] = model.p0_log_mis
    if model.vertical_free == 0:
        P[ix(VD, VD), i] = wp.float64(0.0)
        P[ix(DH, DH), i] = wp.float64(0.0)


@wp.func
def inertial_sums(
    fs: FilterState, dtheta1: wp.vec3d, dtheta2: wp.vec3d, dv1: wp.vec3d, dv2: wp.vec3d
):
    """One update of the inertial-frame coarse alignment: the body attitude in the body-inertial
    frame b0 (the two-sample rotation vector) and the specific force integrated in b0 (rotation and
    sculling compensated), which averages the sway out where a mean body rate would not."""
    dtheta = dtheta1 + dtheta2
    dv = dv1 + dv2
    dv_body = (
        dv
        + wp.float64(0.5) * wp.cross(dtheta, dv)
        + TWO_THIRDS * (wp.cross(dtheta1, dv2) + wp.cross(dv1, dtheta2))
    )
    out = fs
    out.align_v = fs.align_v + dcm_from_quat(fs.align_q) * dv_body
    out.align_q = quat_normalize(
        quat_mul(fs.align_q, quat_from_rotvec(dtheta + TWO_THIRDS * wp.cross(dtheta1, dtheta2)))
    )
    return out


@wp.func
def earth_rotation(u: wp.vec3d, angle: wp.float64):
    """Rotation matrix by `angle` about the unit axis u (Rodrigues)."""
    c = wp.cos(angle)
    s = wp.sin(angle)
    return (
        c * wp.identity(3, dtype=wp.float64)
        + s * skew_mat(u)
        + (wp.float64(1.0) - c) * wp.outer(u, u)
    )


@wp.func
def gravity_integral(u: wp.vec3d, r: wp.vec3d, w: wp.float64, t: wp.float64):
    """int_0^t R(u, w s) r ds: the specific force of a ship at rest integrated in the
    navigation-inertial frame."""
    a = w * t
    return (
        r * (wp.sin(a) / w)
        + wp.cross(u, r) * ((wp.float64(1.0) - wp.cos(a)) / w)
        + u * (wp.dot(u, r) * (t - wp.sin(a) / w))
    )


@wp.func
def triad(a1: wp.vec3d, a2: wp.vec3d):
    """Orthonormal frame (columns) of two non-parallel vectors."""
    t1 = wp.normalize(a1)
    t2 = wp.normalize(wp.cross(a1, a2))
    t3 = wp.cross(t1, t2)
    return wp.matrix_from_cols(t1, t2, t3)


@wp.func
def coarse_alignment(
    nav: NavState,
    fs: FilterState,
    t1: wp.float64,
    t2: wp.float64,
    lat: wp.float64,
    lon: wp.float64,
    h: wp.float64,
):
    """Inertial-frame coarse alignment of a ship at rest (at a known position): the specific-force
    integrals at t1 and t2 in b0 against their analytic values in the navigation-inertial frame n0
    give C_b0^n0 (TRIAD); the attitude at t2 is C_n0^n(t2) C_b0^n0 C_b^b0(t2). At rest, at the known
    position."""
    s = wp.sin(lat)
    c = wp.cos(lat)
    p = earth_point(s, c, h)
    u = wp.vec3d(c, wp.float64(0.0), -s)  # Earth axis in NED
    r = wp.vec3d(wp.float64(0.0), wp.float64(0.0), -p.gravity)
    b1 = gravity_integral(u, r, EARTH_RATE, t1)
    b2 = gravity_integral(u, r, EARTH_RATE, t2)
    c_b0_n0 = triad(b1, b2) * wp.transpose(triad(fs.align_v1, fs.align_v))
    c_bn = wp.transpose(earth_rotation(u, EARTH_RATE * t2)) * c_b0_n0 * dcm_from_quat(fs.align_q)
    out = nav
    out.q = quat_normalize(wp.quat_from_matrix(c_bn))
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    out.v = zero
    out.lat = lat
    out.lon = lon
    out.h = h
    out.h_hold = h
    out.dv_prev = zero
    return without_residues(out)


@wp.func
def nees(arr: FilterArrays, i: wp.int32, n: wp.int32, e: vecx):
    """e^T P^-1 e over the states with nonzero variance, by Cholesky of the correlation form of P
    (scaled to unit diagonal, so the mixed units of the states do not matter); NaN when P is not
    positive definite."""
    P = arr.cov
    L = arr.work_a
    s = vecx()
    y = vecx()
    for r in range(n):
        v = P[ix(r, r), i]
        s[r] = wp.where(v > wp.float64(0.0), wp.sqrt(v), wp.float64(0.0))
    ok = int(1)
    for r in range(n):
        for c in range(r + 1):
            a = wp.float64(0.0)
            if s[r] > wp.float64(0.0) and s[c] > wp.float64(0.0):
                a = P[ix(r, c), i] / (s[r] * s[c])
            elif r == c:
                a = wp.float64(1.0)
            for k in range(c):
                a -= L[ix(r, k), i] * L[ix(c, k), i]
            if r == c:
                if a <= wp.float64(0.0):
                    ok = int(0)
                    a = wp.float64(1.0)
                L[ix(r, r), i] = wp.sqrt(a)
            else:
                L[ix(r, c), i] = a / L[ix(c, c), i]
    total = wp.float64(0.0)
    for r in range(n):
        b = wp.float64(0.0)
        if s[r] > wp.float64(0.0):
            b = e[r] / s[r]
        for k in range(r):
            b -= L[ix(r, k), i] * y[k]
        y[r] = b / L[ix(r, r), i]
        total += y[r] * y[r]
    if ok == 0:
        total = wp.float64(wp.nan)
    return total


# buffer rows of the filter's channels, after the free-inertial ones (engine.physics.channels
# AIDED_CHANNELS)
ROW_ESTIMATE = wp.constant(aided_block("estimate", tuple(AIDED_GROUP_CHANNELS["estimate"])))
ROW_SIGMA = wp.constant(aided_block("sigma", tuple(AIDED_GROUP_CHANNELS["sigma"])))
ROW_NEES = wp.constant(aided_block("consistency", ("nees",)))
# the scale-factor states' estimates, then their sigmas, in state order (engine.physics.channels
# aided_channels)
ROW_SCALE = wp.constant(N_OUTPUT_CHANNELS + N_AIDED_CHANNELS)


@wp.func
def scale_residual(k: wp.float64, k_est: wp.float64):
    """The scale factor left in increments divided by 1 + k_est: (1 + k) / (1 + k_est) - 1."""
    return (k - k_est) / (wp.float64(1.0) + k_est)


@wp.func
def log_scale_truth(model: FilterModel, key: wp.vec2ui, ship_global: wp.int64):
    """The ship's drawn log / DVL scale-factor error (the draw of `body_velocity_fix`)."""
    return (
        model.bv_scale_sigma
        * normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)[0]
    )


@wp.func
def log_misalignment_truth(model: FilterModel, key: wp.vec2ui, ship_global: wp.int64):
    """The ship's drawn log / DVL misalignment (the draws of `body_velocity_fix`)."""
    e1 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)
    e2 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM + wp.uint32(1))
    return wp.vec3d(e1[1], e2[0], e2[1]) * model.bv_misalign_sigma


@wp.func
def true_filter_error(
    nav: NavState,
    truth: TruthState,
    fs: FilterState,
    gyro_bias: wp.vec3d,
    accel_bias: wp.vec3d,
    model: FilterModel,
    sf: ScaleFactors,
):
    """The filter's states as they truly are: navigation minus truth, the biases left after the
    estimates and the scale factors left after theirs (`scale_residual`)."""
    t_rpy = truth.node.rpy
    phi = attitude_error(nav.q, quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2]))
    dv = nav.v - truth.node.vel
    res_g = gyro_bias - fs.gyro_bias
    res_a = accel_bias - fs.accel_bias
    e = vecx()
    for a in range(3):
        e[a] = phi[a]
        e[3 + a] = dv[a]
        e[EPS + a] = res_g[a]
        e[NABLA + a] = res_a[a]
    e[DL] = nav.lat - truth.lat
    e[DLAM] = nav.lon - truth.lon
    e[DH] = nav.h - truth.h
    for a in range(3):
        if model.sf_gyro > 0:
            e[model.sf_gyro + a] = scale_residual(sf.gyro[a], fs.gyro_scale[a])
        if model.sf_accel > 0:
            e[model.sf_accel + a] = scale_residual(sf.accel[a], fs.accel_scale[a])
    if model.sf_log > 0:
        e[model.sf_log] = scale_residual(sf.log, fs.log_scale)
    if model.sf_mis > 0:
        for a in range(3):
            e[model.sf_mis + a] = sf.log_misalignment[a] - fs.log_misalignment[a]
    return e


@wp.func
def write_filter_epoch(
    out: wp.array3d(dtype=wp.float64),
    e: wp.int32,
    i: wp.int32,
    n: wp.int32,
    arr: FilterArrays,
    nav: NavState,
    truth: TruthState,
    fs: FilterState,
    gyro_bias: wp.vec3d,
    accel_bias: wp.vec3d,
    model: FilterModel,
    sf: ScaleFactors,
):
    """Bias (and scale-factor) estimates, sqrt(diag P) in the channel units (position in metres N,
    E, D) and the NEES over all n states at epoch e."""
    P = arr.cov
    for a in range(3):
        out[ROW_ESTIMATE + a, e, i] = fs.gyro_bias[a]
        out[ROW_ESTIMATE + 3 + a, e, i] = fs.accel_bias[a]
        if model.sf_gyro > 0:
            out[ROW_SCALE + model.sf_gyro - BASE + a, e, i] = fs.gyro_scale[a]
        if model.sf_accel > 0:
            out[ROW_SCALE + model.sf_accel - BASE + a, e, i] = fs.accel_scale[a]
    if model.sf_log > 0:
        out[ROW_SCALE + model.sf_log - BASE, e, i] = fs.log_scale
    if model.sf_mis > 0:
        for a in range(3):
            out[ROW_SCALE + model.sf_mis - BASE + a, e, i] = fs.log_misalignment[a]
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    for k in range(n):
        sd = wp.sqrt(wp.max(P[ix(k, k), i], wp.float64(0.0)))
        if k == DL:
            sd = sd * p.r_meridian
        elif k == DLAM:
            sd = sd * p.r_normal * p.cos_lat
        if k < BASE:
            out[ROW_SIGMA + k, e, i] = sd
        else:
            out[ROW_SCALE + n - BASE + k - BASE, e, i] = sd
    out[ROW_NEES, e, i] = nees(
        arr, i, n, true_filter_error(nav, truth, fs, gyro_bias, accel_bias, model, sf)
    )


@wp.func
def aiding_due(every: wp.int32, first: wp.int64, last: wp.int64, k: wp.int64):
    """True when update count k carries a fix of a source every `every` updates in [first, last] (0:
    none)."""
    on = (
        k % wp.int64(wp.max(every, 1)) == wp.int64(0) and k >= first and k <= last
    )  # no modulo by zero
    return every > 0 and on


@wp.func
def row_update(
    P: wp.array2d(dtype=wp.float64),
    i: wp.int32,
    n: wp.int32,
    dx: vecx,
    h: vecx,
    z: wp.float64,
    r: wp.float64,
):
    """One scalar measurement z = h^T x + noise (variance r) in Joseph form, P symmetric on entry: P
    <- (I - K h^T) P (I - K h^T)^T + r K K^T = P - K u^T - w K^T + r K K^T with u = P h, K = u /
    (h^T u + r), w = u - K h^T u; returns the updated estimate."""
    u = vecx()
    for a in range(n):
        s = wp.float64(0.0)
        for b in range(n):
            s += P[ix(a, b), i] * h[b]
        u[a] = s
    hu = wp.float64(0.0)
    hx = wp.float64(0.0)
    for a in range(n):
        hu += h[a] * u[a]
        hx += h[a] * dx[a]
    K = u / (hu + r)
    w = u - K * hu
    for a in range(n):
        for b in range(n):
            P[ix(a, b), i] = P[ix(a, b), i] - K[a] * u[b] - w[a] * K[b] + r * K[a] * K[b]
    return dx + K * (z - hx)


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
def sensor_body_velocity(C_nb: wp.mat33d, v: wp.vec3d, w_eb_b: wp.vec3d, lever: wp.vec3d):
    """Velocity over ground of the sensor's own point in body axes: C_n^b v + w_eb^b x l."""
    return C_nb * v + wp.cross(w_eb_b, lever)


@wp.func
def earth_rate_body(C_nb: wp.mat33d, lat: wp.float64):
    """w_ie in body axes: w_eb^b = w_ib^b - C_n^b w_ie^n (the transport rate, v / R < 2e-6 rad/s at
    10 m/s, is left out: below 2e-5 m/s for a 10 m lever arm)."""
    return C_nb * wp.vec3d(EARTH_RATE * wp.cos(lat), wp.float64(0.0), -EARTH_RATE * wp.sin(lat))


@wp.func
def measured_body_velocity(
    model: FilterModel, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64, truth: TruthState
):
    """What the log / DVL reads at update count k: (1 + s) (I - [mu x]) (C_n^b v + w_eb^b x l) +
    noise, the true velocity of its point in its own axes with the ship's scale-factor error s and
    misalignment mu."""
    t_rpy = truth.node.rpy
    C_nb_true = wp.transpose(dcm_from_quat(quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2])))
    w_eb_true = truth.node.w_ib_b - earth_rate_body(C_nb_true, truth.lat)
    true_point = sensor_body_velocity(C_nb_true, truth.node.vel, w_eb_true, model.bv_lever)
    e1 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM)
    e2 = normal_pair(key, ship_global, wp.int64(0), BODY_VELOCITY_ERROR_STREAM + wp.uint32(1))
    scale = wp.float64(1.0) + model.bv_scale_sigma * e1[0]
    mu = wp.vec3d(e1[1], e2[0], e2[1]) * model.bv_misalign_sigma
    n1 = normal_pair(key, ship_global, k, BODY_VELOCITY_STREAM)
    n2 = normal_pair(key, ship_global, k, BODY_VELOCITY_STREAM + wp.uint32(1))
    noise = wp.cw_mul(wp.vec3d(n1[0], n1[1], n2[0]), model.bv_noise)
    return scale * (true_point - wp.cross(mu, true_point)) + noise


@wp.func
def body_velocity_fix(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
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
    measured = measured_body_velocity(model, key, ship_global, k, truth)
    C = dcm_from_quat(nav.q)
    C_nb = wp.transpose(C)
    predicted = sensor_body_velocity(
        C_nb, nav.v, w_ib_nav - earth_rate_body(C_nb, nav.lat), model.bv_lever
    )
    P = arr.cov
    n = model.n_states
    dx = vecx()
    gain = wp.float64(1.0) + fs.log_scale
    for a in range(model.bv_axes):
        h = body_velocity_jacobian(C, nav.v, a)
        if model.vertical_free == 0:
            h[VD] = wp.float64(0.0)
        z = predicted[a] - measured[a]
        if model.sf_log > 0 or model.sf_mis > 0:
            # (1 + k_est)(I - [mu_est x]) predicted against (1 + k_est)(1 + d)(I - [(mu_est + m) x])
            # true: to first order d on -(1 + k_est) p_a and m on -(1 + k_est) ([p x])[a, :] (p the
            # prediction)
            tilted = predicted - wp.cross(fs.log_misalignment, predicted)
            h = h * gain
            if model.sf_log > 0:
                h[model.sf_log] = -gain * tilted[a]
            if model.sf_mis > 0:
                sp = skew_mat(predicted)
                for c in range(3):
                    h[model.sf_mis + c] = -gain * sp[a, c]
            z = gain * tilted[a] - measured[a]
        dx = row_update(P, i, n, dx, h, z, model.r_bv[a])
    symmetrize(P, i, n)
    return closed_loop_correction(nav, fs, dx, model)


@wp.func
def measured_depth(
    model: FilterModel, key: wp.vec2ui, ship_global: wp.int64, k: wp.int64, true_h: wp.float64
):
    """What the depth sensor reads at update count k: the depth of the IMU point, -h + noise."""
    noise = normal_pair(key, ship_global, k, DEPTH_STREAM)[0] * model.depth_noise
    return -true_h + noise


@wp.func
def depth_fix(
    arr: FilterArrays,
    i: wp.int32,
    model: FilterModel,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    fs: FilterState,
    true_h: wp.float64,
):
    """Depth of the IMU point, -h + noise: z = (-h_nav) - measured = -dh - noise, H = -1 on dh."""
    measured = measured_depth(model, key, ship_global, k, true_h)
    dx = vecx()
    dx = scalar_update(
        arr.cov, i, model.n_states, dx, DH, wp.float64(-1.0), -nav.h - measured, model.r_depth
    )
    symmetrize(arr.cov, i, model.n_states)
    return closed_loop_correction(nav, fs, dx, model)
