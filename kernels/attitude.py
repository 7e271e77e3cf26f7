"""Attitude algebra: ZYX Euler angles, direction cosines, Hamilton quaternions stored (x, y, z, w),
rotation vectors.

C_b^n = Rz(heading) Ry(pitch) Rx(roll) maps FRD body vectors into NED.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

# Exact float64 constants: a division written inside a kernel function would be evaluated in
# float32.
INV_384 = wp.constant(wp.float64(1.0 / 384.0))
INV_3840 = wp.constant(wp.float64(1.0 / 3840.0))
INV_46080 = wp.constant(wp.float64(1.0 / 46080.0))
INV_48 = wp.constant(wp.float64(1.0 / 48.0))
INV_645120 = wp.constant(wp.float64(1.0 / 645120.0))
INV_8 = wp.constant(wp.float64(1.0 / 8.0))


@wp.func
def quat_from_euler(roll: wp.float64, pitch: wp.float64, heading: wp.float64):
    half = wp.float64(0.5)
    sr = wp.sin(half * roll)
    cr = wp.cos(half * roll)
    sp = wp.sin(half * pitch)
    cp = wp.cos(half * pitch)
    sy = wp.sin(half * heading)
    cy = wp.cos(half * heading)
    return wp.quatd(
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


@wp.func
def quat_mul(a: wp.quatd, b: wp.quatd):
    """Hamilton product a (x) b."""
    return wp.quatd(
        a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
        a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
        a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
        a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
    )


@wp.func
def quat_conj(q: wp.quatd):
    return wp.quatd(-q[0], -q[1], -q[2], q[3])


@wp.func
def dcm_from_quat(q: wp.quatd):
    x = q[0]
    y = q[1]
    z = q[2]
    w = q[3]
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    return wp.mat33d(
        one - two * (y * y + z * z),
        two * (x * y - w * z),
        two * (x * z + w * y),
        two * (x * y + w * z),
        one - two * (x * x + z * z),
        two * (y * z - w * x),
        two * (x * z - w * y),
        two * (y * z + w * x),
        one - two * (x * x + y * y),
    )


@wp.func
def euler_from_dcm(c: wp.mat33d):
    """(roll, pitch, heading) of C_b^n; heading in (-pi, pi]."""
    s = wp.clamp(-c[2, 0], wp.float64(-1.0), wp.float64(1.0))
    return wp.vec3d(wp.atan2(c[2, 1], c[2, 2]), wp.asin(s), wp.atan2(c[1, 0], c[0, 0]))


@wp.func
def quat_from_rotvec(phi: wp.vec3d):
    """exp of a rotation vector; the series in |phi|^2 avoids sqrt/sin/cos for the small per-update
    rotations."""
    n2 = wp.dot(phi, phi)
    c = wp.float64(0.0)
    s = wp.float64(0.0)
    if n2 < wp.float64(1.0e-6):
        c = wp.float64(1.0) - n2 * (INV_8 - n2 * (INV_384 - n2 * INV_46080))
        s = wp.float64(0.5) - n2 * (INV_48 - n2 * (INV_3840 - n2 * INV_645120))
    else:
        n = wp.sqrt(n2)
        c = wp.cos(wp.float64(0.5) * n)
        s = wp.sin(wp.float64(0.5) * n) / n
    return wp.quatd(s * phi[0], s * phi[1], s * phi[2], c)


@wp.func
def rotvec_from_quat(q: wp.quatd):
    """log of a unit quaternion (the shorter rotation)."""
    v = wp.vec3d(q[0], q[1], q[2])
    w = q[3]
    if w < wp.float64(0.0):
        v = -v
        w = -w
    n = wp.length(v)
    if n < wp.float64(1.0e-12):
        return v * (wp.float64(2.0) / w)
    return v * (wp.float64(2.0) * wp.atan2(n, w) / n)


@wp.func
def quat_normalize(q: wp.quatd):
    """One Newton step toward unit norm: exact to rounding for the 1e-15 drifts of an update."""
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    k = wp.float64(1.5) - wp.float64(0.5) * n2
    if wp.abs(n2 - wp.float64(1.0)) > wp.float64(1.0e-6):
        k = wp.float64(1.0) / wp.sqrt(n2)
    return wp.quatd(q[0] * k, q[1] * k, q[2] * k, q[3] * k)


@wp.func
def wrap_angle(a: wp.float64):
    """a wrapped to (-pi, pi]."""
    two_pi = wp.float64(6.283185307179586)
    pi = wp.float64(3.141592653589793)
    r = a - two_pi * wp.floor((a + pi) / two_pi)
    if r <= -pi:
        r = r + two_pi
    return r
