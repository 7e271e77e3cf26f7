"""A lean fused reference step, to state how far the product's fleet kernels are from a minimal one.

One thread per ship, the time loop inside the kernel, state in registers, nothing stored but the
final state:
- truth: a moored ship (fixed position) swaying with one sinusoid on each of roll, pitch and yaw
  (the seed's eq. 2 amplitudes and periods); body rate from the Euler-angle rates plus the earth
  rate, specific force C_n^b (-g^n); increments by 2-point Gauss-Legendre quadrature over each 1 ms
  sub-interval;
- IMU: error-free (no noise, no constants);
- strapdown: the two-sample update (coning 2/3 dtheta1 x dtheta2, rotation compensation, two-sample
  sculling), earth rate and constant gravity at the fixed latitude, navigation-frame rotation,
  velocity and position.

What it leaves out against the product kernel, on purpose: the WGS-84 radii and Somigliana gravity
per step, the transport rate, the Lobatto position truth with compensated summation, segments,
Philox noise, the sensor model, recording and epoch output. The ratio product / lean is therefore
the price of those.

    python benchmarks/lean_reference.py [--device cuda:0] [--ships 131072] [--steps 2000]
"""

import argparse
import json
import math
import time

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})

F64 = wp.float64
EARTH_RATE = wp.constant(F64(7.292115e-5))
GRAVITY = wp.constant(F64(9.7946))
TWO_THIRDS = wp.constant(F64(2.0 / 3.0))
GAUSS_OFFSET = wp.constant(F64(0.5 / math.sqrt(3.0)))  # 2-point Gauss nodes at 1/2 -+ 1/(2 sqrt 3)
RADIUS = wp.constant(F64(6371000.0))


@wp.struct
class LeanState:
    q: wp.quatd
    v: wp.vec3d
    lat: wp.float64
    lon: wp.float64


@wp.func
def euler_dcm(r: F64, p: F64, y: F64):
    """C_b^n of roll r, pitch p, yaw y (ZYX)."""
    cr, sr = wp.cos(r), wp.sin(r)
    cp, sp = wp.cos(p), wp.sin(p)
    cy, sy = wp.cos(y), wp.sin(y)
    return wp.mat33d(
        cp * cy,
        sr * sp * cy - cr * sy,
        cr * sp * cy + sr * sy,
        cp * sy,
        sr * sp * sy + cr * cy,
        cr * sp * sy - sr * cy,
        -sp,
        sr * cp,
        cr * cp,
    )


@wp.func
def truth_rates(t: F64, phase: F64, lat: F64):
    """Body rate and specific force of the swaying moored ship at time t."""
    w_r = F64(math.pi / 4.0)
    w_p = F64(math.pi / 6.0)
    w_y = F64(math.pi / 3.0)
    a_r = F64(math.radians(5.0))
    a_p = F64(math.radians(15.0))
    a_y = F64(math.radians(10.0))
    r = a_r * wp.sin(w_r * t + phase)
    p = a_p * wp.sin(w_p * t + phase)
    y = a_y * wp.sin(w_y * t + phase)
    rd = a_r * w_r * wp.cos(w_r * t + phase)
    pd = a_p * w_p * wp.cos(w_p * t + phase)
    yd = a_y * w_y * wp.cos(w_y * t + phase)
    cr, sr = wp.cos(r), wp.sin(r)
    cp, sp = wp.cos(p), wp.sin(p)
    w_nb = wp.vec3d(rd - yd * sp, pd * cr + yd * sr * cp, -pd * sr + yd * cr * cp)
    c_bn = wp.transpose(euler_dcm(r, p, y))
    w_ie = wp.vec3d(EARTH_RATE * wp.cos(lat), F64(0.0), -EARTH_RATE * wp.sin(lat))
    return w_nb + c_bn * w_ie, c_bn * wp.vec3d(F64(0.0), F64(0.0), -GRAVITY)


@wp.func
def sub_increments(t0: F64, hs: F64, phase: F64, lat: F64):
    half = F64(0.5) * hs
    w1, f1 = truth_rates(t0 + (F64(0.5) - GAUSS_OFFSET) * hs, phase, lat)
    w2, f2 = truth_rates(t0 + (F64(0.5) + GAUSS_OFFSET) * hs, phase, lat)
    return (w1 + w2) * half, (f1 + f2) * half


@wp.func
def rotvec_quat(phi: wp.vec3d):
    a = wp.length(phi)
    s = F64(0.5)
    if a > F64(1.0e-12):
        s = wp.sin(F64(0.5) * a) / a
    return wp.quatd(phi[0] * s, phi[1] * s, phi[2] * s, wp.cos(F64(0.5) * a))


@wp.kernel
def lean_advance(
    states: wp.array(dtype=LeanState),
    phases: wp.array(dtype=F64),
    step0: wp.int64,
    n_steps: wp.int32,
    dt: F64,
):
    i = wp.tid()
    s = states[i]
    phase = phases[i]
    hs = F64(0.5) * dt
    half = F64(0.5)
    for j in range(n_steps):
        t = F64(step0 + wp.int64(j)) * dt
        th1, v1 = sub_increments(t, hs, phase, s.lat)
        th2, v2 = sub_increments(t + hs, hs, phase, s.lat)
        th = th1 + th2
        dv = v1 + v2
        phi = th + TWO_THIRDS * wp.cross(th1, th2)
        dv_b = dv + half * wp.cross(th, dv) + TWO_THIRDS * (wp.cross(th1, v2) + wp.cross(v1, th2))
        w_ie = wp.vec3d(EARTH_RATE * wp.cos(s.lat), F64(0.0), -EARTH_RATE * wp.sin(s.lat))
        zeta = w_ie * dt
        dv_n = wp.quat_rotate(s.q, dv_b)
        dv_n = dv_n - half * wp.cross(zeta, dv_n)
        v_new = (
            s.v
            + dv_n
            + (wp.vec3d(F64(0.0), F64(0.0), GRAVITY) - wp.cross(F64(2.0) * w_ie, s.v)) * dt
        )
        s.q = wp.normalize(rotvec_quat(-zeta) * s.q * rotvec_quat(phi))
        v_avg = half * (s.v + v_new)
        s.lat = s.lat + dt * v_avg[0] / RADIUS
        s.lon = s.lon + dt * v_avg[1] / (RADIUS * wp.cos(s.lat))
        s.v = v_new
    states[i] = s


def initial_states(ships, phases, lat):
    """The INS starts at the truth of t = 0 (attitude of the sway, at rest)."""
    from scipy.spatial.transform import Rotation

    out = {}

    angles = np.stack(
        [
            np.radians(5.0) * np.sin(phases),
            np.radians(15.0) * np.sin(phases),
            np.radians(10.0) * np.sin(phases),
        ],
        axis=1,
    )
    out["q"] = Rotation.from_euler("ZYX", angles[:, ::-1]).as_quat()  # scalar last
    out["lat"] = np.full(ships, lat)
    return out


def rate(device, ships, steps, repeats=3):
    wp.init()
    phases = np.linspace(0.0, 2.0 * math.pi, ships, endpoint=False)
    init = initial_states(ships, phases, math.radians(36.0))
    with wp.ScopedDevice(device):
        ph = wp.array(phases, dtype=F64)
        flat = np.zeros((ships, 9))
        flat[:, 0:4], flat[:, 7] = init["q"], init["lat"]
        states = _states_from(flat, device)
        wp.load_module(lean_advance.module, device=device)
        times = []
        for r in range(repeats + 1):
            wp.synchronize_device(device)
            t = time.perf_counter()
            wp.launch(lean_advance, dim=ships, inputs=[states, ph, r * steps, steps, 0.002])
            wp.synchronize_device(device)
            times.append(time.perf_counter() - t)
        final = states.numpy()
    velocity = float(np.max(np.abs(final["v"][:64])))
    return ships * steps / float(np.median(times[1:])), velocity


def _states_from(flat, device):
    """LeanState array from rows (qx, qy, qz, qw, vn, ve, vd, lat, lon)."""

    @wp.kernel
    def fill(rows: wp.array2d(dtype=F64), out: wp.array(dtype=LeanState)):
        i = wp.tid()
        s = LeanState()
        s.q = wp.quatd(rows[i, 0], rows[i, 1], rows[i, 2], rows[i, 3])
        s.v = wp.vec3d(rows[i, 4], rows[i, 5], rows[i, 6])
        s.lat = rows[i, 7]
        s.lon = rows[i, 8]
        out[i] = s

    out = wp.empty(flat.shape[0], dtype=LeanState, device=device)
    wp.launch(
        fill,
        dim=flat.shape[0],
        inputs=[wp.array(flat, dtype=F64, device=device), out],
        device=device,
    )
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--ships", default="131072")
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args()
    for ships in (int(s) for s in a.ships.split(",")):
        r, v = rate(a.device, ships, a.steps)
        print(
            json.dumps(
                {
                    "kernel": "lean-reference",
                    "device": a.device,
                    "ships": ships,
                    "steps": a.steps,
                    "ship_steps_per_s": r,
                    "max_velocity_error_m_s": v,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
