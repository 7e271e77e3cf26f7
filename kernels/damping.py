"""Classical marine damping of a ship's INS ([damping]): a velocity-damped Schuler loop with the EM
log (or DVL) velocity as reference, and a damped vertical channel with the depth sensor as height
reference, instead of a Kalman filter. The reference readings are those of the aided kernels
(kernels/aiding.py measured_body_velocity, measured_depth: the same noise, scale factor,
misalignment and lever arm, from the same counter-RNG streams), so a damped and a filtered run of
one scenario see the same sensors.

Horizontal (Schuler) damping: the structure is the classical external-velocity damping of a marine
INS (the velocity difference INS - reference fed back into the velocity and the platform-rate
equations: Qin Yongyuan, Inertial Navigation (Science Press, Beijing, 2006), the chapter on the
damping of the Schuler loop (external horizontal damping); Kayton & Fried, Avionics Navigation
Systems, 2nd ed. (Wiley, 1997), the chapter on inertial navigation, the Doppler-damped Schuler
loop). The sources give the structure; the gains and closed forms below are derived here from the
linear SINS error model (engine/physics/linear_error.py, the F of kernels/estimator.py): with
C_b^n(nav) = (I
- [phi x]) C_b^n, level specific force f = (0, 0, -g) and dv the velocity error, the north channel
  is

    d(dv_N)/dt = g phi_E,      d(phi_E)/dt = -dv_N / R_M          (Schuler: s^2 + g / R_M = 0)

and the east channel the same with phi_N, -g and R_N. With the reference difference D = v_ins -
v_ref (N, E) fed back as

    d(v_N)/dt  += -k_v D_N,    d(phi_E)/dt += -k_p D_N / R_M      (east: d(v_E)/dt += -k_v D_E,
                                                                     d(phi_N)/dt += +k_p D_E / R_N)

an error-free reference (D = dv) closes the loop s^2 + k_v s + (1 + k_p) w_s^2 = 0, w_s^2 = g / R.
The gains are read from the damping ratio zeta (damping.damping_ratio) and the ratio r of the damped
loop's natural frequency to Schuler's (damping.frequency_ratio):

    k_p = r^2 - 1 (dimensionless: the platform-rate path),   k_v = 2 zeta r w_s (1/s: the velocity
    path),

with w_s = sqrt(g / R_M) north and sqrt(g / R_N) east at the navigated position (normal gravity,
radii with height). r = 1, the default, keeps the Schuler frequency (k_p = 0: velocity-rate feedback
only); r > 1 adds the platform path and speeds the loop up. Steady state under a constant reference
error dv_r (log scale factor times speed, misalignment, ...), north: 0 = g phi_E - k_v (dv - dv_r)
and 0 = -(dv + k_p (dv - dv_r)) / R give

    dv -> k_p / (1 + k_p) dv_r = (1 - 1 / r^2) dv_r,    phi_E -> -k_v dv_r / (g (1 + k_p)),

so the position drifts at (1 - 1/r^2) dv_r: with r = 1 the velocity error settles at zero and the
loop holds a level error k_v dv_r / g instead; the larger r, the more the velocity error follows the
reference's. A log reads the forward axis only: the reference velocity of its point is then
(reading, 0, C_n^b v_ins) in body axes, the classical log reference (speed along the heading, no
leeway at the log), and D = C_b^n (predicted - reference) has its horizontal part taken. Damping is
applied at each reference reading as a rectangle-rule step over its interval (k T is checked small
in engine/scenario.py) and can be switched off in windows (damping.horizontal_off: marine INS drop
external damping in manoeuvres, where the log's errors change); the loop is free-inertial there.

Vertical channel damping: the classical third-order (or second-order) loop on the height difference
e = h_ins - h_ref of a baro-inertial or depth-aided channel (Widnall & Sinha, "Optimizing the gains
of the baro-inertial vertical channel", IEEE Trans. Aerospace and Electronic Systems AES-16, 1980;
Savage, Strapdown Analytics, 2nd ed., 2000, sec. 4.4, vertical channel control):

    dh/dt = v_U - k1 e,   d(v_U)/dt = ... - k2 e - a, da/dt = k3 e (a: the up-acceleration error
                          estimate)

whose error equations d(dh)/dt = dv_U - k1 dh, d(dv_U)/dt = w_v^2 dh - k2 dh - a + nabla_U (w_v^2 =
-d(gamma)/dh ~ 2 g / R, the unstable gravity feedback) close as s^3 + k1 s^2 + (k2 - w_v^2) s + k3 =
0. The gains place a triple root at -1/tau (damping.vertical_time_constant): k1 = 3 / tau, k2 =
w_v^2 + 3 / tau^2, k3 = 1 / tau^3; a second-order loop (damping.vertical_order = 2, no integral)
places a double root: k1 = 2 / tau, k2 = w_v^2 + 1 / tau^2. Static gain under a constant
up-acceleration error nabla_U: third order dh -> 0 (a -> nabla_U); second order dh -> nabla_U tau^2,
dv_U -> 2 nabla_U tau. w_v^2 is the normal-gravity gradient at the navigated point
(kernels/estimator.py earth_derivatives), so the closed loop is the stated polynomial."""

import warp as wp

from .aiding import BodyVelocitySource, DepthSource, earth_rate_body, sensor_body_velocity
from .attitude import dcm_from_quat, quat_from_rotvec, quat_mul, quat_normalize
from .earth import earth_point
from .estimator import earth_derivatives
from .strapdown import NavState, without_residues

wp.set_module_options({"enable_backward": False})


@wp.struct
class DampingModel:
    """The loops and their gains (engine/build/navigation.py build_damping)."""

    horizontal: wp.int32  # 1: Schuler damping with the log / DVL velocity
    damping_ratio: wp.float64  # zeta
    frequency_ratio: wp.float64  # r = damped natural frequency / Schuler frequency
    n_off: wp.int32
    off_first: wp.array(
        dtype=wp.int64
    )  # update counts [first, end) with the horizontal damping off
    off_end: wp.array(dtype=wp.int64)
    vertical: wp.int32  # 1: vertical channel damping with the depth sensor
    k1: wp.float64  # 1/s
    k2: wp.float64  # 1/s^2, beyond the gravity gradient w_v^2 (added at the navigated point)
    k3: wp.float64  # 1/s^3 (0: second-order loop)


@wp.struct
class DampingState:
    """What one ship's loops carry between updates."""

    accel_up: wp.float64  # third-order vertical loop: estimated up-acceleration error a (m/s^2)


@wp.struct
class DampingArgs:
    """The damping stage's arguments (kernels/fleet.py): the reference sources, the loops and each
    ship's loop state."""

    body_velocity: BodyVelocitySource
    depth: DepthSource
    model: DampingModel
    state: wp.array(dtype=DampingState)


@wp.func
def horizontal_on(dm: DampingModel, k: wp.int64):
    """False inside a damping.horizontal_off window."""
    on = dm.horizontal != 0
    for o in range(dm.n_off):
        if k >= dm.off_first[o] and k < dm.off_end[o]:
            on = False
    return on


@wp.func
def reference_velocity_difference(
    bv: BodyVelocitySource, nav: NavState, reading: wp.vec3d, w_ib_nav: wp.vec3d
):
    """D = v_ins - v_ref, north and east (down 0): the INS's velocity of the sensor point (C_n^b v +
    w_eb^b x l) minus the reference in body axes, rotated to NED. A log (one axis) has reference
    (reading, 0, INS down)."""
    C = dcm_from_quat(nav.q)
    C_nb = wp.transpose(C)
    predicted = sensor_body_velocity(
        C_nb, nav.v, w_ib_nav - earth_rate_body(C_nb, nav.lat), bv.lever_arm
    )
    diff_b = predicted - reading
    if bv.axes == 1:
        diff_b = wp.vec3d(predicted[0] - reading[0], predicted[1], wp.float64(0.0))
    diff_n = C * diff_b
    return wp.vec3d(diff_n[0], diff_n[1], wp.float64(0.0))


@wp.func
def schuler_damping(nav: NavState, dm: DampingModel, diff: wp.vec3d, T: wp.float64):
    """One rectangle-rule step over T of the velocity-rate (-k_v D) and platform-rate (-k_p D / R)
    feedback (module docstring); the platform step rotates the navigation frame's attitude by
    -d(phi)."""
    p = earth_point(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    r = dm.frequency_ratio
    k_p = r * r - wp.float64(1.0)
    gain = wp.float64(2.0) * dm.damping_ratio * r * T
    k_v_n = gain * wp.sqrt(p.gravity * p.inv_r_meridian)
    k_v_e = gain * wp.sqrt(p.gravity * p.inv_r_normal)
    out = nav
    out.v = wp.vec3d(nav.v[0] - k_v_n * diff[0], nav.v[1] - k_v_e * diff[1], nav.v[2])
    dphi = wp.vec3d(
        k_p * T * diff[1] * p.inv_r_normal, -k_p * T * diff[0] * p.inv_r_meridian, wp.float64(0.0)
    )
    out.q = quat_normalize(quat_mul(quat_from_rotvec(-dphi), nav.q))
    return without_residues(out)


@wp.func
def height_damping(
    nav: NavState, ds: DampingState, dm: DampingModel, h_ref: wp.float64, T: wp.float64
):
    """One rectangle-rule step over T of the vertical loop on e = h_ins - h_ref (module
    docstring)."""
    e = nav.h - h_ref
    d = earth_derivatives(wp.sin(nav.lat), wp.cos(nav.lat), nav.h)
    k2 = dm.k2 - d.dgamma_dh
    ds_out = ds
    ds_out.accel_up = ds.accel_up + dm.k3 * e * T
    out = nav
    out.h = nav.h - dm.k1 * e * T
    out.v = wp.vec3d(nav.v[0], nav.v[1], nav.v[2] + (k2 * e + ds_out.accel_up) * T)  # v_D = -v_U
    return without_residues(out), ds_out
