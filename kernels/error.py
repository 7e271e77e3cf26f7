"""Navigation error = solution minus truth: small-angle attitude error, Euler differences, NED
velocity and position errors in metres (docs/CONVENTIONS.md)."""

import warp as wp

from fleetins.engine.physics.channels import STATE_CHANNELS, block

from .attitude import (
    dcm_from_quat,
    euler_from_dcm,
    quat_conj,
    quat_from_euler,
    quat_mul,
    rotvec_from_quat,
    wrap_angle,
)
from .earth import earth_point
from .strapdown import NavState
from .trajectory import TruthState

wp.set_module_options({"enable_backward": False})

# buffer rows of the blocks written below, from the one channel table
ROW_ATTITUDE = wp.constant(block("error", ("att_n", "att_e", "att_d")))
ROW_EULER = wp.constant(block("error", ("roll", "pitch", "heading")))
ROW_VELOCITY = wp.constant(block("error", ("vel_n", "vel_e", "vel_d")))
ROW_POSITION = wp.constant(block("error", ("pos_n", "pos_e", "pos_d")))
ROW_TRUTH = wp.constant(block("truth", STATE_CHANNELS))
ROW_NAV = wp.constant(block("nav", STATE_CHANNELS))


@wp.func
def attitude_error(q_nav: wp.quatd, q_true: wp.quatd):
    """phi with C_nav = (I - [phi x]) C_true: C_nav C_true^T is the rotation by -phi."""
    return -rotvec_from_quat(quat_mul(q_nav, quat_conj(q_true)))


@wp.func
def write_state(
    out: wp.array3d(dtype=wp.float64),
    base: wp.int32,
    e: wp.int32,
    ship: wp.int32,
    lat: wp.float64,
    lon: wp.float64,
    h: wp.float64,
    v: wp.vec3d,
    rpy: wp.vec3d,
):
    """A state block in the order of STATE_CHANNELS: lat, lon, h, vel_n, vel_e, vel_d, roll, pitch,
    heading."""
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
def write_epoch(
    out: wp.array3d(dtype=wp.float64), e: wp.int32, ship: wp.int32, truth: TruthState, nav: NavState
):
    """Every output channel (engine.physics.channels) at local epoch e; ship is the fastest
    index."""
    t_rpy = truth.node.rpy
    q_true = quat_from_euler(t_rpy[0], t_rpy[1], t_rpy[2])
    n_rpy = euler_from_dcm(dcm_from_quat(nav.q))
    phi = attitude_error(nav.q, q_true)
    p = earth_point(truth.node.sin_lat, truth.node.cos_lat, truth.h)
    dvel = nav.v - truth.node.vel
    for a in range(3):
        out[ROW_ATTITUDE + a, e, ship] = phi[a]
        out[ROW_EULER + a, e, ship] = wrap_angle(n_rpy[a] - t_rpy[a])
        out[ROW_VELOCITY + a, e, ship] = dvel[a]
    out[ROW_POSITION + 0, e, ship] = (nav.lat - truth.lat) * p.r_meridian
    out[ROW_POSITION + 1, e, ship] = (nav.lon - truth.lon) * p.r_normal * p.cos_lat
    out[ROW_POSITION + 2, e, ship] = -(nav.h - truth.h)
    write_state(
        out,
        ROW_TRUTH,
        e,
        ship,
        truth.lat,
        truth.lon,
        truth.h,
        truth.node.vel,
        wp.vec3d(t_rpy[0], t_rpy[1], wrap_angle(t_rpy[2])),
    )
    write_state(out, ROW_NAV, e, ship, nav.lat, nav.lon, nav.h, nav.v, n_rpy)
