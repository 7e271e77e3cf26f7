"""Earth model: WGS-84 ellipsoid radii, Somigliana normal gravity with the height term, earth and
transport rate.

The same functions serve the trajectory truth and the mechanization, so the simulated INS and its
truth live on one Earth; the constants are those of `fleetins.engine.physics.constants`. NED
navigation frame, latitude/longitude in rad, height in m."""

import warp as wp

from fleetins.engine.physics import constants

wp.set_module_options({"enable_backward": False})

# Exact float64 constants: a division written inside a kernel function would be evaluated in
# float32.
INV_120 = wp.constant(wp.float64(1.0 / 120.0))
INV_24 = wp.constant(wp.float64(1.0 / 24.0))
INV_5040 = wp.constant(wp.float64(1.0 / 5040.0))
INV_6 = wp.constant(wp.float64(1.0 / 6.0))
INV_720 = wp.constant(wp.float64(1.0 / 720.0))

WGS84_A = wp.constant(wp.float64(constants.WGS84_A))
WGS84_F = wp.constant(wp.float64(constants.WGS84_F))
WGS84_E2 = wp.constant(wp.float64(constants.WGS84_E2))
ONE_MINUS_E2 = wp.constant(wp.float64(1.0 - constants.WGS84_E2))
TWO_OVER_A = wp.constant(wp.float64(2.0 / constants.WGS84_A))
THREE_OVER_A2 = wp.constant(wp.float64(3.0 / constants.WGS84_A**2))
EARTH_RATE = wp.constant(wp.float64(constants.EARTH_RATE))
GAMMA_E = wp.constant(wp.float64(constants.GAMMA_E))
SOMIGLIANA_K = wp.constant(wp.float64(constants.SOMIGLIANA_K))
GRAVITY_M = wp.constant(wp.float64(constants.GRAVITY_M))


@wp.struct
class EarthPoint:
    """Earth quantities at one position: trig of latitude, radii and their reciprocals, normal
    gravity.

    The reciprocals are formed once per point and the rates below multiply by them: a point costs
    four float64 divisions (1/sqrt, sec, two radii) instead of one per rate component, and divisions
    dominate the earth model on a GPU."""

    sin_lat: wp.float64
    cos_lat: wp.float64
    sec_lat: wp.float64  # 1 / cos_lat
    r_meridian: wp.float64  # R_M + h
    r_normal: wp.float64  # R_N + h
    inv_r_meridian: wp.float64
    inv_r_normal: wp.float64
    gravity: wp.float64  # normal gravity magnitude, along +down


@wp.func
def earth_point(sin_lat: wp.float64, cos_lat: wp.float64, h: wp.float64):
    one = wp.float64(1.0)
    s2 = sin_lat * sin_lat
    inv_sqrt_w = one / wp.sqrt(one - WGS84_E2 * s2)
    rn = WGS84_A * inv_sqrt_w
    rm = rn * ONE_MINUS_E2 * (inv_sqrt_w * inv_sqrt_w)
    g0 = GAMMA_E * (one + SOMIGLIANA_K * s2) * inv_sqrt_w
    height_term = (
        one
        - h * TWO_OVER_A * (one + WGS84_F + GRAVITY_M - wp.float64(2.0) * WGS84_F * s2)
        + h * h * THREE_OVER_A2
    )
    p = EarthPoint()
    p.sin_lat = sin_lat
    p.cos_lat = cos_lat
    p.sec_lat = one / cos_lat
    p.r_meridian = rm + h
    p.r_normal = rn + h
    p.inv_r_meridian = one / p.r_meridian
    p.inv_r_normal = one / p.r_normal
    p.gravity = g0 * height_term
    return p


@wp.func
def earth_rate_ned(p: EarthPoint):
    return wp.vec3d(EARTH_RATE * p.cos_lat, wp.float64(0.0), -EARTH_RATE * p.sin_lat)


@wp.func
def transport_rate_ned(p: EarthPoint, v: wp.vec3d):
    east = v[1] * p.inv_r_normal
    return wp.vec3d(east, -v[0] * p.inv_r_meridian, -east * p.sin_lat * p.sec_lat)


@wp.func
def gravity_ned(p: EarthPoint):
    return wp.vec3d(wp.float64(0.0), wp.float64(0.0), p.gravity)


@wp.func
def position_rate(p: EarthPoint, v: wp.vec3d):
    """(dlat/dt, dlon/dt, dh/dt) for NED velocity v."""
    return wp.vec3d(v[0] * p.inv_r_meridian, v[1] * p.inv_r_normal * p.sec_lat, -v[2])


@wp.func
def shifted_trig(sin_a: wp.float64, cos_a: wp.float64, delta: wp.float64):
    """sin and cos of (a + delta) for |delta| < 1e-3 from those of a: exact to rounding, no
    transcendental call."""
    d2 = delta * delta
    cos_d = wp.float64(1.0) - d2 * (wp.float64(0.5) - d2 * (INV_24 - d2 * INV_720))
    sin_d = delta * (wp.float64(1.0) - d2 * (INV_6 - d2 * (INV_120 - d2 * INV_5040)))
    return wp.vec2d(sin_a * cos_d + cos_a * sin_d, cos_a * cos_d - sin_a * sin_d)
