"""Strapdown solver: quaternion attitude, velocity and position update from two sub-sample
increments per update.

`two-sample` is the seed's algorithm (eq. 13-16), kept bit for bit: rotation vector dtheta1 +
dtheta2 + 2/3 dtheta1 x dtheta2 for the body rotation, the navigation-frame rotation w_in^n T at
mid-interval, velocity with rotation compensation 1/2 dtheta x dv and two-sample sculling 2/3
(dtheta1 x dv2 + dv1 x dtheta2), gravity and Coriolis at mid-interval (the state extrapolated by
half the last velocity change), trapezoidal position. The body and navigation-frame rotations are
applied as two quaternions, q_k = q(-zeta) (x) q_{k-1} (x) q(Phi), instead of folding C_n^b w_in T
into Phi as eq. 15 does. Its error-free floor is O(T^2): the omitted second-order velocity term 1/6
dtheta x (dtheta x dv) acts as a specific-force error -(T^2/6) w x (w x f), and on a track with jerk
the linear extrapolation (-3/8 T^2 dv/dt' in the mid-interval velocity) and the trapezoid add O(T^2)
terms of their own.

`high-order` (alias `three-sample`, its former name) integrates the body and the navigation-frame
terms alike to fourth order (the error falls 16x when T halves), with t measured from t_{k-1},
sub-samples dtheta0 (the previous update's second), dtheta1, dtheta2 and dv0, dv1, dv2 over [-T/2,
0], [0, T/2], [T/2, T]:
  * body rotation: Ignagni's coning 7/10 dtheta1 x dtheta2 + 1/30 dtheta0 x (dtheta1 - dtheta2)
    (classical-coning drift Omega sin^2(a) (Omega T)^6 / 17920 instead of (Omega T)^4 / 960); for
    smooth motion it equals the exact rotation vector (Bortz equation) through T^4 per update;
  * body velocity increment: rotation compensation, Ignagni's sculling (same coefficients), the
    second-order term 1/6 dtheta x (dtheta x dv) and the T^4 terms of the exact series int
    C_b(t)^b(0) f dt for a rate a + b t and a specific force F + G t, T^4/24 [a x (a x G) - b x (a x
    F) - |a|^2 a x F], estimated from the sub-samples as 1/6 dtheta x (dtheta x (dv2 - dv1)) - 1/6
    (dtheta2 - dtheta1) x (dtheta x dv) - 1/24 |dtheta|^2 dtheta x dv: exact through T^4 per update;
  * mid-interval velocity from the first sub-sample, no extrapolation: v + C (dv1 + 1/2 dtheta1 x
    dv1 + 1/12 (dtheta1 x dv2 + dv1 x dtheta2) + 1/6 dtheta1 x (dtheta1 x dv1) + the T^4 terms of
    the half interval) - 1/4 T w_in x (...) + trapezoid of gravity and Coriolis over the half
    interval; the body part is exact through T^4 (the curvature terms use the previous sub-sample);
  * navigation frame over [t_{k-1}, t_k] by Simpson's rule on start, mid-interval and a predicted
    end point: gravity and Coriolis; the frame rotation zeta = Simpson(w_in) + T^2/12 w_in0 x w_in1
    (its Bortz term); the position; and the coupling of the rotating frame with the body increment,
    by parts, -int zeta(t) x dv(t) dt = -(T/6) (w_in0 + 4 w_inm) x dv_T + (2T/3) w_inm x dv_half,
    plus its second-order part 1/6 zeta x (zeta x dv_T) (the rectified Earth-rate term that the
    two-sample update leaves as a bias of ~2e-14 m/s^2 at rest);
  * quaternion, velocity, latitude, longitude and height carried with Kahan-compensated summation of
    their small per-update changes (as the truth carries its position): q_k = q + (a q + q b + a q
    b) with a = q(-zeta) - 1, b = q(phi) - 1 computed without cancellation, pulled back to unit norm
    to first order, never rounded as a whole; so the per-update rounding of a state that hardly
    changes does not accumulate (the two-sample attitude drifts by 2e-14 rad/s of rounding at rest),
    and position increments far below an ulp of the latitude (a 1e-8 m/s velocity moves it by 3e-18
    rad per 2 ms update) reach the stored position. A vertical channel that replaces h and v_D voids
    their residues.
Its first update, having no previous sample, uses the two-sample coning and sculling and leaves out
the curvature terms of the mid-interval velocity."""

import warp as wp

from fleetins.engine.physics.choices import Algorithm

from .attitude import (
    INV_8,
    INV_48,
    INV_384,
    INV_3840,
    INV_46080,
    INV_645120,
    dcm_from_quat,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
)
from .earth import (
    EarthPoint,
    earth_point,
    earth_rate_ned,
    gravity_ned,
    position_rate,
    shifted_trig,
    transport_rate_ned,
)
from .compensated import compensated_add
from .imu import Increments

wp.set_module_options({"enable_backward": False})

# Exact float64 constants: a division written inside a kernel function would be evaluated in
# float32.
INV_30 = wp.constant(wp.float64(1.0 / 30.0))
INV_12 = wp.constant(wp.float64(1.0 / 12.0))
INV_24 = wp.constant(wp.float64(1.0 / 24.0))
INV_6 = wp.constant(wp.float64(1.0 / 6.0))
TWO_THIRDS = wp.constant(wp.float64(2.0 / 3.0))
SEVEN_TENTHS = wp.constant(wp.float64(0.7))


@wp.struct
class NavState:
    q: wp.quatd  # body-to-NED
    v: wp.vec3d  # NED velocity
    lat: wp.float64
    lon: wp.float64
    h: wp.float64
    dv_prev: (
        wp.vec3d
    )  # velocity change of the last update, to extrapolate to mid-interval (two-sample)
    dtheta_prev: wp.vec3d  # last sub-sample of the previous update (high-order)
    dv_sub_prev: wp.vec3d
    has_prev: wp.int32
    h_hold: wp.float64  # height held by the "hold" vertical channel
    lat_c: (
        wp.float64
    )  # compensated-summation residues of lat, lon, h (high-order; 0 for two-sample)
    lon_c: wp.float64
    h_c: wp.float64
    h_sum: (
        wp.float64
    )  # the h that h_c belongs to: a vertical channel that replaces h voids the residue
    q_c: wp.quatd  # compensated-summation residues of q and v (high-order)
    v_c: wp.vec3d
    v_d_sum: wp.float64  # the v_D that v_c[2] belongs to


@wp.func
def without_residues(nav: NavState):
    """The state with no compensated-summation residue pending (what the two-sample update and the
    start carry)."""
    zero = wp.float64(0.0)
    out = nav
    out.lat_c = zero
    out.lon_c = zero
    out.h_c = zero
    out.h_sum = nav.h
    out.q_c = wp.quatd(zero, zero, zero, zero)
    out.v_c = wp.vec3d(zero, zero, zero)
    out.v_d_sum = nav.v[2]
    return out


# ---------------------------------------------------------------------------- two-sample (the seed)
@wp.func(inline=True)
def two_sample_update(nav: NavState, inc: Increments, T: wp.float64):
    """The seed's algorithm, unchanged (its results are bit-identical to every earlier version)."""
    half = wp.float64(0.5)
    dtheta = inc.dtheta1 + inc.dtheta2
    dv = inc.dv1 + inc.dv2
    phi = dtheta + TWO_THIRDS * wp.cross(inc.dtheta1, inc.dtheta2)
    dv_body = (
        dv
        + half * wp.cross(dtheta, dv)
        + TWO_THIRDS * (wp.cross(inc.dtheta1, inc.dv2) + wp.cross(inc.dv1, inc.dtheta2))
    )

    # navigation-frame rates, gravity and Coriolis at mid-interval from the extrapolated state
    v_mid = nav.v + half * nav.dv_prev
    p0 = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    dlat_half = half * T * v_mid[0] * p0.inv_r_meridian
    trig_mid = shifted_trig(p0.sin_lat, p0.cos_lat, dlat_half)
    pm = earth_point(trig_mid[0], trig_mid[1], nav.h - half * T * v_mid[2])
    w_ie = earth_rate_ned(pm)
    w_en = transport_rate_ned(pm, v_mid)
    zeta = (w_ie + w_en) * T

    dv_nav = dcm_from_quat(nav.q) * dv_body
    dv_sf = dv_nav - half * wp.cross(zeta, dv_nav)
    dv_gc = (gravity_ned(pm) - wp.cross(wp.float64(2.0) * w_ie + w_en, v_mid)) * T
    v_new = nav.v + dv_sf + dv_gc

    q_body = quat_mul(nav.q, quat_from_rotvec(phi))
    q_new = quat_normalize(quat_mul(quat_from_rotvec(-zeta), q_body))

    v_avg = half * (nav.v + v_new)
    out = NavState()
    out.q = q_new
    out.v = v_new
    rate = position_rate(pm, v_avg)
    out.lat = nav.lat + T * rate[0]
    out.lon = nav.lon + T * rate[1]
    out.h = nav.h + T * rate[2]
    out.dv_prev = v_new - nav.v
    out.dtheta_prev = inc.dtheta2
    out.dv_sub_prev = inc.dv2
    out.has_prev = 1
    out.h_hold = nav.h_hold
    return without_residues(out)


# ----------------------------------------------------------------------------------------------
# high-order
@wp.struct
class NavRates:
    """Navigation-frame quantities at one instant: w_in = w_ie + w_en, gravity minus Coriolis,
    d(lat, lon, h)/dt."""

    w_in: wp.vec3d
    accel: wp.vec3d
    pos_rate: wp.vec3d


@wp.func
def nav_rates(p: EarthPoint, v: wp.vec3d):
    w_ie = earth_rate_ned(p)
    r = NavRates()
    r.w_in = w_ie + transport_rate_ned(p, v)
    r.accel = gravity_ned(p) - wp.cross(w_ie + r.w_in, v)
    r.pos_rate = position_rate(p, v)
    return r


@wp.func
def rotvec_quat_minus_one(phi: wp.vec3d):
    """exp(phi) - 1 as a quaternion (x, y, z, w - 1): the small part, without the cancellation of w
    - 1."""
    n2 = wp.dot(phi, phi)
    cm1 = wp.float64(0.0)
    s = wp.float64(0.0)
    if n2 < wp.float64(1.0e-6):
        cm1 = -n2 * (INV_8 - n2 * (INV_384 - n2 * INV_46080))
        s = wp.float64(0.5) - n2 * (INV_48 - n2 * (INV_3840 - n2 * INV_645120))
    else:
        n = wp.sqrt(n2)
        sq = wp.sin(wp.float64(0.25) * n)
        cm1 = wp.float64(-2.0) * sq * sq
        s = wp.sin(wp.float64(0.5) * n) / n
    return wp.quatd(s * phi[0], s * phi[1], s * phi[2], cm1)


@wp.func
def quat_add(a: wp.quatd, b: wp.quatd):
    return wp.quatd(a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3])


@wp.func
def simpson(a: wp.vec3d, m: wp.vec3d, b: wp.vec3d, T: wp.float64):
    return (T * INV_6) * (a + wp.float64(4.0) * m + b)


@wp.func(inline=False)
def high_order_update(nav: NavState, inc: Increments, T: wp.float64):
    half = wp.float64(0.5)
    hs = half * T
    th1 = inc.dtheta1
    th2 = inc.dtheta2
    u1 = inc.dv1
    u2 = inc.dv2
    dtheta = th1 + th2
    dv = u1 + u2

    # body frame: rotation vector and velocity increment over the update, and over its first half
    # (both exact through T^4 for smooth motion: the series terms of the module docstring)
    coning = TWO_THIRDS * wp.cross(th1, th2)
    scull = TWO_THIRDS * (wp.cross(th1, u2) + wp.cross(u1, th2))
    if nav.has_prev != 0:
        th0 = nav.dtheta_prev
        u0 = nav.dv_sub_prev
        coning = SEVEN_TENTHS * wp.cross(th1, th2) + INV_30 * wp.cross(th0, th1 - th2)
        previous = wp.cross(th0, u1) + wp.cross(u0, th1) - wp.cross(th0, u2) - wp.cross(u0, th2)
        scull = SEVEN_TENTHS * (wp.cross(th1, u2) + wp.cross(u1, th2)) + INV_30 * previous
    phi = dtheta + coning
    dtheta_x_dv = wp.cross(dtheta, dv)
    dv_body = (
        dv
        + half * dtheta_x_dv
        + scull
        + INV_6 * wp.cross(dtheta, dtheta_x_dv)
        + INV_6 * (wp.cross(dtheta, wp.cross(dtheta, u2 - u1)) - wp.cross(th2 - th1, dtheta_x_dv))
        - (INV_24 * wp.dot(dtheta, dtheta)) * dtheta_x_dv
    )
    th1_x_u1 = wp.cross(th1, u1)
    dv_body1 = (
        u1
        + half * th1_x_u1
        + INV_12 * (wp.cross(th1, u2) + wp.cross(u1, th2))
        + INV_6 * wp.cross(th1, th1_x_u1)
        + INV_24
        * (
            wp.cross(th1, wp.cross(th1, u2 - u1))
            - wp.dot(th1, th1) * th1_x_u1
            - wp.cross(th2 - th1, th1_x_u1)
        )
    )
    if nav.has_prev != 0:
        two = wp.float64(2.0)
        dv_body1 = dv_body1 + INV_24 * (
            wp.cross(th2 - two * th1 + nav.dtheta_prev, u1)
            - wp.cross(th1, u2 - two * u1 + nav.dv_sub_prev)
        )
    c0 = dcm_from_quat(nav.q)
    dv_t = c0 * dv_body  # in the navigation frame of t_{k-1}
    dv_h = c0 * dv_body1

    # start of the interval
    p0 = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    r0 = nav_rates(p0, nav.v)

    # mid-interval: velocity from the first sub-sample, position by the trapezoid over the half
    # interval
    dv_sf1 = dv_h - (half * hs) * wp.cross(r0.w_in, dv_h)
    v_m0 = nav.v + dv_sf1 + hs * r0.accel
    rate_m0 = position_rate(p0, v_m0)
    trig_m = shifted_trig(p0.sin_lat, p0.cos_lat, (half * hs) * (r0.pos_rate[0] + rate_m0[0]))
    pm = earth_point(trig_m[0], trig_m[1], nav.h + (half * hs) * (r0.pos_rate[2] + rate_m0[2]))
    v_m = nav.v + dv_sf1 + (half * hs) * (r0.accel + nav_rates(pm, v_m0).accel)
    rm = nav_rates(pm, v_m)

    # whole interval: nav-frame coupling by parts, gravity and Coriolis by Simpson with a predicted
    # end point
    four = wp.float64(4.0)
    zeta_m = T * rm.w_in
    dv_sf = (
        dv_t
        - (T * INV_6) * wp.cross(r0.w_in + four * rm.w_in, dv_t)
        + (TWO_THIRDS * T) * wp.cross(rm.w_in, dv_h)
        + INV_6 * wp.cross(zeta_m, wp.cross(zeta_m, dv_t))
    )
    v_1p = nav.v + dv_sf + T * rm.accel
    incr_p = simpson(r0.pos_rate, rm.pos_rate, position_rate(pm, v_1p), T)
    trig_1 = shifted_trig(p0.sin_lat, p0.cos_lat, incr_p[0])
    p1 = earth_point(trig_1[0], trig_1[1], nav.h + incr_p[2])
    dvt = dv_sf + simpson(r0.accel, rm.accel, nav_rates(p1, v_1p).accel, T)
    vc_d = nav.v_c[2]
    if nav.v[2] != nav.v_d_sum:  # the vertical channel replaced v_D
        vc_d = wp.float64(0.0)
    vn0, vc0 = compensated_add(nav.v[0], nav.v_c[0], dvt[0])
    vn1, vc1 = compensated_add(nav.v[1], nav.v_c[1], dvt[1])
    vn2, vc2 = compensated_add(nav.v[2], vc_d, dvt[2])
    v_new = wp.vec3d(vn0, vn1, vn2)
    r1 = nav_rates(p1, v_new)

    zeta = simpson(r0.w_in, rm.w_in, r1.w_in, T) + (T * T * INV_12) * wp.cross(r0.w_in, r1.w_in)
    # q_k = (1 + a) (x) q (x) (1 + b), a = q(-zeta) - 1, b = q(phi) - 1: the small change a q + q b
    # + a q b is added to q with compensated summation, so q is never rounded as a whole; a
    # first-order pull of the norm back to 1 (|q|^2 - 1 is rounding, ~1e-16, with the residue
    # counted) scales q without turning it
    qa = rotvec_quat_minus_one(-zeta)
    qb = rotvec_quat_minus_one(phi)
    q_b = quat_mul(nav.q, qb)
    q_hi = wp.vec4d(nav.q[0], nav.q[1], nav.q[2], nav.q[3])
    q_lo = wp.vec4d(nav.q_c[0], nav.q_c[1], nav.q_c[2], nav.q_c[3])
    norm_err = wp.dot(q_hi, q_hi) - wp.float64(1.0) - wp.float64(2.0) * wp.dot(q_hi, q_lo)
    dq = quat_add(quat_add(quat_mul(qa, nav.q), q_b), quat_mul(qa, q_b)) - (half * norm_err) * nav.q
    q0_, qc0 = compensated_add(nav.q[0], nav.q_c[0], dq[0])
    q1_, qc1 = compensated_add(nav.q[1], nav.q_c[1], dq[1])
    q2_, qc2 = compensated_add(nav.q[2], nav.q_c[2], dq[2])
    q3_, qc3 = compensated_add(nav.q[3], nav.q_c[3], dq[3])
    q_new = wp.quatd(q0_, q1_, q2_, q3_)

    incr = simpson(r0.pos_rate, rm.pos_rate, r1.pos_rate, T)
    h_c = nav.h_c
    if nav.h != nav.h_sum:  # the vertical channel replaced h: the residue belonged to the old value
        h_c = wp.float64(0.0)
    out = NavState()
    out.q = q_new
    out.v = v_new
    lat, lat_c = compensated_add(nav.lat, nav.lat_c, incr[0])
    lon, lon_c = compensated_add(nav.lon, nav.lon_c, incr[1])
    h, h_c_new = compensated_add(nav.h, h_c, incr[2])
    out.lat = lat
    out.lon = lon
    out.h = h
    out.lat_c = lat_c
    out.lon_c = lon_c
    out.h_c = h_c_new
    out.h_sum = h
    out.q_c = wp.quatd(qc0, qc1, qc2, qc3)
    out.v_c = wp.vec3d(vc0, vc1, vc2)
    out.v_d_sum = vn2
    out.dv_prev = v_new - nav.v
    out.dtheta_prev = th2
    out.dv_sub_prev = u2
    out.has_prev = 1
    out.h_hold = nav.h_hold
    return out


@wp.func(inline=True)
def strapdown_update(nav: NavState, inc: Increments, T: wp.float64, algorithm: wp.int32):
    if algorithm == Algorithm.HIGH_ORDER:
        return high_order_update(nav, inc, T)
    return two_sample_update(nav, inc, T)


# each algorithm's update, for kernels built for one algorithm (wp.static picks it at compile time,
# so a kernel carries only the update it runs: the two-sample kernels do not pay the high-order
# update's registers)
UPDATES = {Algorithm.TWO_SAMPLE: two_sample_update, Algorithm.HIGH_ORDER: high_order_update}
