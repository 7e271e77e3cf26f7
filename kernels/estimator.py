"""The error-state (indirect) Kalman filter of one ship, closed loop: its state layout, F, the
covariance propagation, one Joseph-form measurement row, the closed-loop correction, NEES and the
filter's outputs. It knows no sensor: the caller (kernels/aiding.py) brings each row's z, H and R,
as filterpy's `update(z, R, H)`.

States (15), the first 15 of engine/physics/linear_error.py (the one host-side home of the model,
whose docstring derives every entry of F used here), and the optional scale-factor states of
[filter] scale_factor_states after them, in this order where chosen (EstimatorModel.sf_gyro,
sf_accel, sf_log, sf_mis: their first index, 0 when absent)::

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
  Q_eps, Q_nabla, 0) from the IMU model the filter assumes (the mean body rate of the interval,
  from the corrected angle increments, enters the gyro scale-factor columns);
* measurement updates one row at a time in Joseph form, P <- (I - K H) P (I - K H)^T + K R K^T,
  symmetrised after each fix: P stays symmetric positive semi-definite however the gains round
  (`scalar_update` is the row of one state, with its own order of operations);
* a vertical channel replaced by the truth ("truth") keeps no dv_D, dh uncertainty: their rows and
  columns of F and P are zero, as in linear_error."""

import warp as wp

from fleetins.engine.physics.channels import (
    AIDED_GROUP_CHANNELS,
    N_AIDED_CHANNELS,
    N_OUTPUT_CHANNELS,
    aided_block,
)

from .attitude import quat_from_euler, quat_from_rotvec, quat_mul, quat_normalize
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
from .error import attitude_error
from .strapdown import NavState, without_residues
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

vecx = wp.types.vector(
    length=N_MAX, dtype=wp.float64
)  # a state-sized vector; entries from n_states on are 0
mat39 = wp.types.matrix(shape=(3, 9), dtype=wp.float64)


@wp.struct
class EstimatorModel:
    """What the filter assumes: its states, rates and noise models (engine/build/navigation.py
    build_estimator)."""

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


@wp.struct
class FilterState:
    """What one ship's filter carries besides P."""

    gyro_bias: wp.vec3d  # bias estimates removed from every increment (rad/s, m/s^2)
    accel_bias: wp.vec3d
    sum_dv: wp.vec3d  # corrected velocity increments since the last propagation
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
    est: EstimatorModel,
    C: wp.mat33d,
    scale: wp.float64,
):
    """P += Qc * scale (Qc: attitude and velocity blocks rotated to NED, bias random walks
    diagonal)."""
    q_att = C * wp.diag(est.q_gyro) * wp.transpose(C)
    q_vel = C * wp.diag(est.q_accel) * wp.transpose(C)
    for r in range(3):
        for c in range(3):
            P[ix(r, c), i] = P[ix(r, c), i] + q_att[r, c] * scale
            if vertical_kept(3 + r, est.vertical_free) and vertical_kept(3 + c, est.vertical_free):
                P[ix(3 + r, 3 + c), i] = P[ix(3 + r, 3 + c), i] + q_vel[r, c] * scale
        P[ix(EPS + r, EPS + r), i] = P[ix(EPS + r, EPS + r), i] + est.q_gyro_bias[r] * scale
        P[ix(NABLA + r, NABLA + r), i] = (
            P[ix(NABLA + r, NABLA + r), i] + est.q_accel_bias[r] * scale
        )


@wp.func
def propagate_covariance(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    nav: NavState,
    C: wp.mat33d,
    f_b: wp.vec3d,
    w_b: wp.vec3d,
):
    """P <- Phi (P + Qc T/2) Phi^T + Qc T/2 over one propagation interval T (module docstring); f_b,
    w_b: the mean corrected specific force and body rate of the interval."""
    n = est.n_states
    T = est.prop_dt
    half_t2 = wp.float64(0.5) * T * T
    F = arr.work_a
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
        est.vertical_free,
        n,
        est.sf_gyro,
        est.sf_accel,
    )
    transition_minus_identity(arr, i, n, T, half_t2)
    add_process_noise(P, i, est, C, wp.float64(0.5) * T)
    propagate_by_transition(arr, i, n)
    add_process_noise(P, i, est, C, wp.float64(0.5) * T)


@wp.func
def transition_minus_identity(
    arr: FilterArrays, i: wp.int32, n: wp.int32, T: wp.float64, half_t2: wp.float64
):
    """A = Phi - I = F T + (F T)^2 / 2 into work_b, from F in work_a (n x n)."""
    F = arr.work_a
    A = arr.work_b
    for r in range(n):
        for c in range(n):
            s = wp.float64(0.0)
            for k in range(n):
                s += F[ix(r, k), i] * F[ix(k, c), i]
            A[ix(r, c), i] = F[ix(r, c), i] * T + s * half_t2


@wp.func
def propagate_by_transition(arr: FilterArrays, i: wp.int32, n: wp.int32):
    """P <- Phi P Phi^T = P + A P + (A P)^T + A P A^T with A = Phi - I in work_b (work_a is
    overwritten)."""
    A = arr.work_b
    P = arr.cov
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
def closed_loop_correction(nav: NavState, fs: FilterState, dx: vecx, est: EstimatorModel):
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
    if est.sf_gyro > 0:
        g = est.sf_gyro
        fs_out.gyro_scale = fs.gyro_scale + wp.cw_mul(
            ones + fs.gyro_scale, wp.vec3d(dx[g], dx[g + 1], dx[g + 2])
        )
    if est.sf_accel > 0:
        s = est.sf_accel
        fs_out.accel_scale = fs.accel_scale + wp.cw_mul(
            ones + fs.accel_scale, wp.vec3d(dx[s], dx[s + 1], dx[s + 2])
        )
    if est.sf_log > 0:
        fs_out.log_scale = fs.log_scale + (one + fs.log_scale) * dx[est.sf_log]
    if est.sf_mis > 0:
        m = est.sf_mis
        fs_out.log_misalignment = fs.log_misalignment + wp.vec3d(dx[m], dx[m + 1], dx[m + 2])
    return without_residues(fixed), fs_out


@wp.func
def initial_covariance(
    arr: FilterArrays, i: wp.int32, est: EstimatorModel, lat: wp.float64, h: wp.float64
):
    """Diagonal P0 from the assumed initial sigmas (position N, E, D in metres -> dL, dlam, dh);
    zero estimates."""
    reset_covariance(arr, i, est, lat, h, est.p0_att, est.p0_vel, est.p0_pos)
    fs = FilterState()
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    fs.gyro_bias = zero
    fs.accel_bias = zero
    fs.sum_dv = zero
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
    est: EstimatorModel,
    lat: wp.float64,
    h: wp.float64,
    p0_att: wp.vec3d,
    p0_vel: wp.vec3d,
    p0_pos: wp.vec3d,
):
    """Diagonal P from navigation-error variances (position in m^2 N, E, D) and the assumed bias and
    scale-factor variances."""
    P = arr.cov
    n = est.n_states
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
        P[ix(EPS + a, EPS + a), i] = est.p0_gyro_bias[a]
        P[ix(NABLA + a, NABLA + a), i] = est.p0_accel_bias[a]
        if est.sf_gyro > 0:
            P[ix(est.sf_gyro + a, est.sf_gyro + a), i] = est.p0_gyro_scale[a]
        if est.sf_accel > 0:
            P[ix(est.sf_accel + a, est.sf_accel + a), i] = est.p0_accel_scale[a]
    if est.sf_log > 0:
        P[ix(est.sf_log, est.sf_log), i] = est.p0_log_scale
    if est.sf_mis > 0:
        for a in range(3):
            P[ix(est.sf_mis + a, est.sf_mis + a), i] = est.p0_log_mis
    if est.vertical_free == 0:
        P[ix(VD, VD), i] = wp.float64(0.0)
        P[ix(DH, DH), i] = wp.float64(0.0)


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
def true_filter_error(
    nav: NavState,
    truth: TruthState,
    fs: FilterState,
    gyro_bias: wp.vec3d,
    accel_bias: wp.vec3d,
    est: EstimatorModel,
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
        if est.sf_gyro > 0:
            e[est.sf_gyro + a] = scale_residual(sf.gyro[a], fs.gyro_scale[a])
        if est.sf_accel > 0:
            e[est.sf_accel + a] = scale_residual(sf.accel[a], fs.accel_scale[a])
    if est.sf_log > 0:
        e[est.sf_log] = scale_residual(sf.log, fs.log_scale)
    if est.sf_mis > 0:
        for a in range(3):
            e[est.sf_mis + a] = sf.log_misalignment[a] - fs.log_misalignment[a]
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
    est: EstimatorModel,
    sf: ScaleFactors,
):
    """Bias (and scale-factor) estimates, sqrt(diag P) in the channel units (position in metres N,
    E, D) and the NEES over all n states at epoch e."""
    P = arr.cov
    for a in range(3):
        out[ROW_ESTIMATE + a, e, i] = fs.gyro_bias[a]
        out[ROW_ESTIMATE + 3 + a, e, i] = fs.accel_bias[a]
        if est.sf_gyro > 0:
            out[ROW_SCALE + est.sf_gyro - BASE + a, e, i] = fs.gyro_scale[a]
        if est.sf_accel > 0:
            out[ROW_SCALE + est.sf_accel - BASE + a, e, i] = fs.accel_scale[a]
    if est.sf_log > 0:
        out[ROW_SCALE + est.sf_log - BASE, e, i] = fs.log_scale
    if est.sf_mis > 0:
        for a in range(3):
            out[ROW_SCALE + est.sf_mis - BASE + a, e, i] = fs.log_misalignment[a]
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
        arr, i, n, true_filter_error(nav, truth, fs, gyro_bias, accel_bias, est, sf)
    )
