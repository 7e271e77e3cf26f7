"""Attitude algebra in numpy: the host twin of `kernels/attitude.py` (docs/CONVENTIONS.md is
binding).

C_b^n = Rz(heading) Ry(pitch) Rx(roll) maps FRD body vectors into NED; Hamilton quaternions stored
(x, y, z, w)."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def dcm_from_quat(q: np.ndarray) -> np.ndarray:
    """C_b^n from Hamilton body-to-NED quaternions (..., 4) stored (x, y, z, w)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def euler_from_dcm(C: np.ndarray) -> np.ndarray:
    """(roll, pitch, heading) (..., 3) of C_b^n = Rz(heading) Ry(pitch) Rx(roll)."""
    roll = np.arctan2(C[..., 2, 1], C[..., 2, 2])
    pitch = -np.arcsin(np.clip(C[..., 2, 0], -1.0, 1.0))
    heading = np.arctan2(C[..., 1, 0], C[..., 0, 0])
    return np.stack([roll, pitch, heading], -1)


def euler_error_jacobian(pitch, heading) -> np.ndarray:
    """J = -M (..., 3, 3) with d(roll, pitch, heading) = J phi for the phi of
    docs/CONVENTIONS.md."""
    pitch, heading = np.asarray(pitch, float), np.asarray(heading, float)
    cp, sp = np.cos(heading), np.sin(heading)
    ct, tt = np.cos(pitch), np.tan(pitch)
    zero, one = np.zeros_like(cp), np.ones_like(cp)
    M = np.stack(
        [
            np.stack([cp / ct, sp / ct, zero], -1),
            np.stack([-sp, cp, zero], -1),
            np.stack([cp * tt, sp * tt, one], -1),
        ],
        -2,
    )
    return -M


def quat_from_euler(rpy: np.ndarray) -> np.ndarray:
    """Body-to-NED quaternions (..., 4) stored (x, y, z, w) of (roll, pitch, heading) (..., 3)."""
    rpy = np.asarray(rpy, float)
    r, p, y = (0.5 * rpy[..., k] for k in range(3))
    sr, cr, sp, cp, sy, cy = np.sin(r), np.cos(r), np.sin(p), np.cos(p), np.sin(y), np.cos(y)
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def quat_from_rotvec(phi: np.ndarray) -> np.ndarray:
    """exp of rotation vectors (..., 3) as quaternions (..., 4) stored (x, y, z, w)."""
    phi = np.asarray(phi, float)
    n = np.linalg.norm(phi, axis=-1, keepdims=True)
    small = n < 1e-8
    s = np.where(small, 0.5 - n * n / 48.0, np.sin(0.5 * n) / np.where(small, 1.0, n))
    return np.concatenate([s * phi, np.cos(0.5 * n)], axis=-1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b of quaternions (..., 4) stored (x, y, z, w): C(a b) = C(a) C(b)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    ax, ay, az, aw = (a[..., k] for k in range(4))
    bx, by, bz, bw = (b[..., k] for k in range(4))
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )
