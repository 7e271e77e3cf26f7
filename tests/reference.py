"""Independent textbook references for the tests, written once and sharing nothing with the product
code.

WGS-84 from NIMA TR8350.2 (a, 1/f, omega), Somigliana normal gravity with the second-order height
term (docs/CONVENTIONS.md), Hamilton quaternions stored (x, y, z, w). Every function broadcasts over
leading axes and is complex-step safe (no casts to float), so tests can differentiate through it.
"""

import numpy as np

A_WGS = 6378137.0  # m
F_WGS = 1.0 / 298.257223563
E2 = F_WGS * (2.0 - F_WGS)
OMEGA_E = 7.292115e-5  # rad/s
GM_RATIO = 0.00344978650684  # m = omega^2 a^2 b / GM
GAMMA_EQUATOR = 9.7803253359  # m/s^2
K_SOMIGLIANA = 0.00193185265241


# ------------------------------------------------------------------------------------------
# quaternions
def qmul(a, b):
    """Hamilton product a (x) b."""
    a, b = np.asarray(a), np.asarray(b)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return np.concatenate(
        [aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=-1, keepdims=True)],
        axis=-1,
    )


def qconj(q):
    q = np.asarray(q)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def q_axis(angle, axis):
    """Elementary rotation by `angle` about coordinate axis 0, 1 or 2."""
    half = 0.5 * np.asarray(angle)
    parts = [np.zeros_like(half)] * 3
    parts[axis] = np.sin(half)
    return np.stack(parts + [np.cos(half)], axis=-1)


def qexp(phi):
    """Unit quaternion of rotation vector phi (rotation by |phi| about phi)."""
    phi = np.asarray(phi, dtype=float)
    n = np.linalg.norm(phi, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(n > 0, np.sin(0.5 * n) / np.where(n > 0, n, 1.0), 0.5)
    return np.concatenate([s * phi, np.cos(0.5 * n)], axis=-1)


def qlog(q):
    """Rotation vector of a unit quaternion (shorter rotation)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:] < 0, -q, q)
    v = q[..., :3]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    k = np.where(n > 1e-300, 2.0 * np.arctan2(n, q[..., 3:]) / np.where(n > 1e-300, n, 1.0), 2.0)
    return k * v


def qrot(q, v):
    """q (x) v (x) q*: the body vector v in navigation axes."""
    v = np.asarray(v)
    qv = np.concatenate([v, np.zeros(v.shape[:-1] + (1,), dtype=v.dtype)], axis=-1)
    return qmul(qmul(q, qv), qconj(q))[..., :3]


def dcm(q):
    """C_b^n of a body-to-nav quaternion, built column by column from rotated unit vectors."""
    q = np.asarray(q)
    cols = [qrot(q, np.broadcast_to(e, q.shape[:-1] + (3,))) for e in np.eye(3)]
    return np.stack(cols, axis=-1)


def quat_from_rpy(roll, pitch, heading):
    """C_b^n = Rz(heading) Ry(pitch) Rx(roll) as the product of the three elementary quaternions."""
    return qmul(qmul(q_axis(heading, 2), q_axis(pitch, 1)), q_axis(roll, 0))


def rpy_dcm(roll, pitch, heading):
    """Rz(heading) Ry(pitch) Rx(roll) from the elementary rotation matrices."""
    cr, sr, cp, sp, ch, sh = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(heading),
        np.sin(heading),
    )
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


# ---------------------------------------------------------------------------------------- the Earth
def radii(lat, h):
    """(R_M + h, R_N + h): meridian and normal radii of curvature plus height."""
    w = 1.0 - E2 * np.sin(lat) ** 2
    return A_WGS * (1.0 - E2) / w**1.5 + h, A_WGS / np.sqrt(w) + h


def gamma(lat, h):
    """Somigliana normal gravity with the second-order height term."""
    s2 = np.sin(lat) ** 2
    g0 = GAMMA_EQUATOR * (1.0 + K_SOMIGLIANA * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (
        1.0 - 2.0 * h / A_WGS * (1.0 + F_WGS + GM_RATIO - 2.0 * F_WGS * s2) + 3.0 * h * h / A_WGS**2
    )


def earth_rate(lat):
    """w_ie in NED."""
    lat = np.asarray(lat)
    return OMEGA_E * np.stack([np.cos(lat), np.zeros_like(lat), -np.sin(lat)], axis=-1)


def transport_rate(lat, h, v):
    """w_en in NED for NED velocity v."""
    rm, rn = radii(lat, h)
    v = np.asarray(v)
    return np.stack([v[..., 1] / rn, -v[..., 0] / rm, -v[..., 1] * np.tan(lat) / rn], axis=-1)
