"""Alignment at the mooring ([alignment]): the coarse step integrates the body attitude and the
specific force in the body-inertial frame of t = 0 (`inertial_sums`) and solves the attitude
analytically (`coarse_alignment`, TRIAD of the integrals at T/2 and T against their values in the
navigation-inertial frame), so the hull's sway averages out; the fine step is the estimator with
zero-velocity and known-position measurements (`moored_update`)."""

import warp as wp

from .aiding import position_velocity_update
from .attitude import dcm_from_quat, quat_from_rotvec, quat_mul, quat_normalize
from .earth import EARTH_RATE, earth_point
from .estimator import EstimatorModel, FilterArrays, FilterState, skew_mat
from .strapdown import TWO_THIRDS, NavState, without_residues

wp.set_module_options({"enable_backward": False})


@wp.struct
class AlignmentModel:
    """The alignment's schedule and variances (engine/build/navigation.py build_alignment)."""

    coarse: wp.int64  # update count that ends the coarse alignment (0: none)
    end: (
        wp.int64
    )  # last update count of the fine alignment's zero-velocity / fixed-position updates
    r_position: wp.vec3d  # their assumed variances
    r_velocity: wp.vec3d
    p0_att: wp.vec3d  # variances after the coarse alignment: phi N, E, D; velocity; position (m^2)
    p0_vel: wp.vec3d
    p0_pos: wp.vec3d


@wp.struct
class AlignmentState:
    """What one ship's coarse alignment carries."""

    q: wp.quatd  # body attitude in the body-inertial frame b0 of t = 0
    v: wp.vec3d  # integrated specific force in b0 since t = 0
    v_half: wp.vec3d  # the same at half the coarse alignment


@wp.func
def initial_alignment_state():
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    a = AlignmentState()
    a.q = wp.quatd(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    a.v = zero
    a.v_half = zero
    return a


@wp.func
def half_way(als: AlignmentState):
    """The specific-force integral at half the coarse alignment, kept for the TRIAD."""
    out = als
    out.v_half = als.v
    return out


@wp.func
def inertial_sums(
    als: AlignmentState, dtheta1: wp.vec3d, dtheta2: wp.vec3d, dv1: wp.vec3d, dv2: wp.vec3d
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
    out = als
    out.v = als.v + dcm_from_quat(als.q) * dv_body
    out.q = quat_normalize(
        quat_mul(als.q, quat_from_rotvec(dtheta + TWO_THIRDS * wp.cross(dtheta1, dtheta2)))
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
    als: AlignmentState,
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
    c_b0_n0 = triad(b1, b2) * wp.transpose(triad(als.v_half, als.v))
    c_bn = wp.transpose(earth_rotation(u, EARTH_RATE * t2)) * c_b0_n0 * dcm_from_quat(als.q)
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
def moored_update(
    arr: FilterArrays,
    i: wp.int32,
    est: EstimatorModel,
    align: AlignmentModel,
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
        est,
        nav,
        fs,
        lat,
        lon,
        h,
        zero,
        zero,
        zero,
        align.r_position,
        align.r_velocity,
        1,
        1,
    )
