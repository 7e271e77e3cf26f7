"""Navigation error = solution minus truth: small-angle attitude error, Euler differences, NED velocity and
position errors in metres (docs/CONVENTIONS.md)."""

import warp as wp

from .attitude import dcm_from_quat, euler_from_dcm, quat_conj, quat_from_euler, quat_mul, rotvec_from_quat, wrap_angle
from .earth import earth_point
from .strapdown import NavState
from .trajectory import TruthState

wp.set_module_options({"enable_backward": False})

N_OUTPUT_CHANNELS = 30   # 12 error, 9 truth, 9 nav (engine.store channel order)


@wp.func
def attitude_error(q_nav: wp.quatd, q_true: wp.quatd):
    """phi with C_nav = (I - [phi x]) C_true: C_nav C_true^T is the rotation by -phi."""
    return -rotvec_from_quat(quat_mul(q_nav, quat_conj(q_true)))


@wp.func
def write_state(out: wp.array3d(dtype=wp.float64), base: wp.int32, e: wp.int32, ship: wp.int32,
                lat: wp.float64, lon: wp.float64, h: wp.float64, v: wp.vec3d, rpy: wp.vec3d):
    out[base + 0, e, ship] = lat
    out[base + 1, e, ship] = lon
    out[base + 2, e, ship] = h
    out[base + 3, e, ship] = v[0]
    out[base + 4, e, ship] = v[1]
    out[base + 5, e, ship] = v[2]
    out[base + 6, e, ship] = rpy[0]
    out[base + 7, e, ship] = rpy[1]
    out[base + 8, e, ship] = rpy[2]


@wp.func
def write_epoch(out: wp.array3d(dtype=wp.float64), e: wp.int32, ship: wp.int32, truth: TruthState, nav: NavState):
    """Channels [0, 12) error, [12, 21) truth, [21, 30) nav at local epoch e; ship is the fastest index."""
    t_rpy = truth.node.rpy
    q_true = quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2])
    n_rpy = euler_from_dcm(dcm_from_quat(nav.q))
    phi = attitude_error(nav.q, q_true)
    p = earth_point(truth.node.sin_lat, truth.node.cos_lat, truth.h)
    dvel = nav.v - truth.node.vel
    out[0, e, ship] = phi[0]
    out[1, e, ship] = phi[1]
    out[2, e, ship] = phi[2]
    out[3, e, ship] = wrap_angle(n_rpy[0] - t_rpy[0])
    out[4, e, ship] = wrap_angle(n_rpy[1] - t_rpy[1])
    out[5, e, ship] = wrap_angle(n_rpy[2] - t_rpy[2])
    out[6, e, ship] = dvel[0]
    out[7, e, ship] = dvel[1]
    out[8, e, ship] = dvel[2]
    out[9, e, ship] = (nav.lat - truth.lat) * p.r_meridian
    out[10, e, ship] = (nav.lon - truth.lon) * p.r_normal * p.cos_lat
    out[11, e, ship] = -(nav.h - truth.h)
    write_state(out, 12, e, ship, truth.lat, truth.lon, truth.h, truth.node.vel,
                wp.vec3d(t_rpy[0], t_rpy[1], wrap_angle(t_rpy[2])))
    write_state(out, 21, e, ship, nav.lat, nav.lon, nav.h, nav.v, n_rpy)
