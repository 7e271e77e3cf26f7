"""Trajectory truth (kernels/trajectory.py through `run_fleet`) against an independent model written here.

The independent model starts from the Scenario fields only (means, sinusoid terms, segments, initial state, the
ship's drawn phase offsets) and shares no formula with the kernel:
  * attitude: q(t) = q_z(heading) (x) q_y(pitch) (x) q_x(roll) from the Euler angles;
  * body rate w_nb^b = 2 vec(q* (x) dq/dt) with dq/dt by complex-step differentiation of q(t)
    (not the Euler-rate formula, seed eq. 6);
  * velocity V^n(t) from the velocity model ("body": C_b^n (u + surge', sway', heave'), seed eq. 4; "course":
    Rz(course) (u + surge', sway', heave')), its derivative by complex step;
  * position by scipy DOP853 (rtol 1e-13) of d(lat, lon, h)/dt = (v_N/(R_M+h), v_E/((R_N+h) cos lat), -v_D);
  * w_ib^b = w_nb^b + C_n^b (w_ie^n + w_en^n), f^b = C_n^b (dV/dt + (2 w_ie + w_en) x V - g^n), integrated over
    each sub-interval by 16-point Gauss-Legendre.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fleetins.engine.runner import draw_dispersion, run_fleet, warp
from fleetins.engine.scenario import load_scenario, parse_scenario
from fleetins.engine.store import load_run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
DEVICES = ["cpu"] + [str(d) for d in warp().get_cuda_devices()][:1]

A_WGS = 6378137.0
F_WGS = 1.0 / 298.257223563
E2 = F_WGS * (2.0 - F_WGS)
E_WGS = math.sqrt(E2)
OMEGA_E = 7.292115e-5
GM_RATIO = 0.00344978650684
CSTEP = 1e-20                  # complex-step size (s): derivative exact to rounding, no cancellation


# ------------------------------------------------------------------------------ algebra (complex-step safe)
def qmul(a, b):
    """Hamilton product of (x, y, z, w) quaternions (real or complex), broadcasting."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=-1, keepdims=True)],
                          axis=-1)


def qconj(q):
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def q_axis(angle, axis):
    """Elementary rotation by `angle` about coordinate axis 0, 1 or 2."""
    half = 0.5 * np.asarray(angle)
    parts = [np.zeros_like(half)] * 3
    parts[axis] = np.sin(half)
    return np.stack(parts + [np.cos(half)], axis=-1)


def rotate(q, v):
    """q (x) v (x) q*."""
    qv = np.concatenate([v, np.zeros(v.shape[:-1] + (1,), dtype=v.dtype)], axis=-1)
    return qmul(qmul(q, qv), qconj(q))[..., :3]


def radii(lat, h):
    w = 1.0 - E2 * np.sin(lat) ** 2
    return A_WGS * (1.0 - E2) / w ** 1.5 + h, A_WGS / np.sqrt(w) + h


def gamma(lat, h):
    """Somigliana normal gravity with the height term (docs/CONVENTIONS.md)."""
    s2 = np.sin(lat) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 * h / A_WGS * (1.0 + F_WGS + GM_RATIO - 2.0 * F_WGS * s2) + 3.0 * h * h / A_WGS ** 2)


GL16_X, GL16_W = np.polynomial.legendre.leggauss(16)


# --------------------------------------------------------------------------------- the independent model
class IndependentTruth:
    """Truth of one ship from the Scenario fields, valid inside the first motion segment."""

    def __init__(self, sc, ship=0, t_end=None):
        t_end = sc.duration if t_end is None else t_end
        seg = sc.segments[0]
        assert t_end <= seg.duration + 1e-9, "the model covers the first segment only"
        disp = draw_dispersion(sc, np.array([ship], dtype=np.int64))
        self.lat0, self.lon0, self.h0 = disp["lat0"][0], disp["lon0"][0], disp["h0"][0]
        self.course0 = disp["course0"][0]
        self.moored = seg.kind == "moored"
        self.accel = 0.0 if self.moored else seg.acceleration
        self.turn = 0.0 if self.moored else seg.turn_rate
        self.speed0 = sc.speed
        self.body = sc.velocity_model == "body"
        self.means = {"roll": sc.roll_mean, "pitch": sc.pitch_mean, "yaw": sc.yaw_mean}
        # terms with the ship's phase offsets, in the scenario's channel order roll pitch yaw surge sway heave
        self.terms = {}
        k = 0
        for name in ("roll", "pitch", "yaw", "surge", "sway", "heave"):
            self.terms[name] = []
            for s in getattr(sc, name):
                self.terms[name].append((s.amplitude, s.omega, s.phase + disp["phase"][0, k]))
                k += 1
        self.position = self._integrate_position(t_end)

    # -- motion in t (numpy, complex-safe) ----------------------------------------------------------------
    def _sum(self, name, t):
        out = self.means.get(name, 0.0) + 0.0 * t
        for a, w, p in self.terms[name]:
            out = out + a * np.cos(w * t + p)
        return out

    def _rate(self, name, t):         # d/dt of a displacement channel (surge, sway, heave)
        out = 0.0 * t
        for a, w, p in self.terms[name]:
            out = out - a * w * np.sin(w * t + p)
        return out

    def course(self, t):
        return self.course0 + self.turn * t

    def euler(self, t):
        return self._sum("roll", t), self._sum("pitch", t), self.course(t) + self._sum("yaw", t)

    def quat(self, t):
        roll, pitch, heading = self.euler(t)
        return qmul(qmul(q_axis(heading, 2), q_axis(pitch, 1)), q_axis(roll, 0))

    def velocity(self, t):
        t = np.asarray(t)
        u = self.speed0 + self.accel * t + self._rate("surge", t)
        local = np.stack([u, self._rate("sway", t), self._rate("heave", t)], axis=-1)
        if self.body:
            return rotate(self.quat(t), local)
        return rotate(q_axis(self.course(t), 2), local)

    def _cstep(self, fun, t):
        return np.imag(fun(np.asarray(t, dtype=float) + 1j * CSTEP)) / CSTEP

    def w_nb_b(self, t):
        q = self.quat(np.asarray(t, dtype=float))
        return 2.0 * qmul(qconj(q), self._cstep(self.quat, t))[..., :3]

    def acceleration(self, t):
        return self._cstep(self.velocity, t)

    # -- position ---------------------------------------------------------------------------------------------
    def _integrate_position(self, t_end):
        def rhs(t, y):
            v = self.velocity(np.asarray(t, dtype=float))
            lat, h = self.lat0 + y[0], self.h0 + y[2]
            rm, rn = radii(lat, h)
            return [v[0] / rm, v[1] / (rn * np.cos(lat)), -v[2]]

        # state = offsets from the start, so that rtol applies to the displacement, not to |lat| ~ 0.6 rad
        sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-20,
                        dense_output=True)
        assert sol.success
        return sol.sol

    def llh(self, t):
        y = self.position(np.asarray(t, dtype=float))
        return self.lat0 + y[0], self.lon0 + y[1], self.h0 + y[2]

    # -- IMU truth ------------------------------------------------------------------------------------------
    def rates_and_forces(self, t):
        """w_ib^b and f^b at times t (any shape)."""
        t = np.asarray(t, dtype=float)
        lat, _, h = self.llh(t.ravel())
        lat, h = lat.reshape(t.shape), h.reshape(t.shape)
        v = self.velocity(t)
        rm, rn = radii(lat, h)
        w_ie = OMEGA_E * np.stack([np.cos(lat), 0 * lat, -np.sin(lat)], axis=-1)
        w_en = np.stack([v[..., 1] / rn, -v[..., 0] / rm, -v[..., 1] * np.tan(lat) / rn], axis=-1)
        g_n = np.stack([0 * lat, 0 * lat, gamma(lat, h)], axis=-1)
        q_bn = qconj(self.quat(t))                       # nav-to-body
        w_ib = self.w_nb_b(t) + rotate(q_bn, w_ie + w_en)
        f_n = self.acceleration(t) + np.cross(2.0 * w_ie + w_en, v) - g_n
        return w_ib, rotate(q_bn, f_n)

    def increments(self, index, hs):
        """(dtheta, dv) over sub-intervals [k hs, (k+1) hs] for the given k, by 16-point Gauss-Legendre."""
        t0 = np.asarray(index, dtype=float) * hs
        nodes = (t0 + 0.5 * hs)[:, None] + 0.5 * hs * GL16_X
        w, f = self.rates_and_forces(nodes)
        return (0.5 * hs * np.einsum("nkj,k->nj", w, GL16_W), 0.5 * hs * np.einsum("nkj,k->nj", f, GL16_W))
