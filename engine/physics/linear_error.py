"""Linear free-inertial error model of a strapdown INS (NED, phi-angle form) propagated along a
truth profile.

Pure numpy/scipy, used by `fleetins covariance` and the reports; the reference the fleet Monte Carlo
is checked against (docs/CONVENTIONS.md is binding).

State (21)::

    x = [phi(3) | dv(3) | dL, dlam, dh | eps(3) | nabla(3) | dKg(3) | dKa(3)]
         0:3      3:6     6    7    8    9:12     12:15     15:18    18:21

phi: C_b^n(nav) = (I - [phi x]) C_b^n(true); dv = v_nav - v_true (NED); dL, dlam (rad), dh (m, up) =
nav - truth;
eps, nabla: gyro / accel bias (body axes); dKg, dKa: diagonal scale-factor errors.  With the sensor
model
w~ = (I+dKg)(w + eps + n_g), f~ = (I+dKa)(f + nabla + n_a) the first-order body-axis sensor errors
are

    dw_ib^b = eps + diag(w_ib^b) dKg + n_g,        df^b = nabla + diag(f^b) dKa + n_a.

Error dynamics (C = C_b^n(true), w_in = w_ie + w_en, all evaluated on the truth; d(.) = nav minus
truth)::

    phi'  = -w_in x phi + dw_ie + dw_en - C dw_ib^b
    dv'   =  f^n x phi + C df^b - (2 w_ie + w_en) x dv + v x (2 dw_ie + dw_en) + (0, 0, dg_D)
    dL'   =  dv_N/(R_M+h) - v_N (R_M' dL + dh)/(R_M+h)^2
    dlam' =  dv_E/((R_N+h) cos L) + v_E tan L sec L dL/(R_N+h) - v_E (R_N' dL + dh)/((R_N+h)^2 cos
             L)
    dh'   = -dv_D

with R' = dR/dL,  w_ie = W (cos L, 0, -sin L),  dw_ie = W (-sin L, 0, -cos L) dL,
w_en = (v_E/(R_N+h), -v_N/(R_M+h), -v_E tan L/(R_N+h)) and dw_en its exact differential in dv_N,
dv_E, dL, dh;
dg_D = (d gamma/dL) dL + (d gamma/dh) dh with d gamma/dh ~ -2 gamma/a < 0: a nav height too high (dh
> 0) sees
too little gravity, dv_D' < 0, dh' = -dv_D > 0 -- the unstable vertical channel.  f^n x phi follows
from
C_nav f~ - C f = C df - [phi x] f^n.  Random constants have zero dynamics.

Vertical channel: "free" -- all of the above; "truth" -- h and v_D are reset to the truth, so the
rows and columns of dv_D and dh are removed; "hold" -- h = h(0), v_D = 0 in the mechanization: dh =
h(0) - h_true(t) and dv_D = -v_D,true(t) are known deterministic signals, not driven by the sensors
(0 sigma); they enter the mean as forcing of the horizontal channels through the transport rate,
Coriolis and the position rates.

Discretization: over each sample interval (or each of `substeps` slices of it) F and the white-noise
PSD are held
at the interval midpoint value, obtained by averaging (linearly interpolating) the two end samples;
the transition
matrix is expm(F dt) and the process noise Q_d comes from Van Loan's method on the 9
navigation-error states (the
augmented constants carry no noise).  The covariance propagates the random parts (``*_sigma`` and
                                      the white noise),
the mean propagates the fixed ``gyro_bias``/``accel_bias``/``gyro_scale``/``accel_scale`` parts.

Full sensor model (kernels/imu.py), as states appended after the 21 when a scenario uses the term:

    gyro_gm, accel_gm (3 each)    first-order Gauss-Markov biases: b' = -b/tau + w, PSD 2
                                  sigma^2/tau, P0 = sigma^2 (stationary start) or 0 (zero start);
                                  they enter like eps / nabla
    gyro_rw, accel_rw (3 each)    random walks: b' = w, PSD K^2, P0 = 0
    gyro_asym, accel_asym (3)     scale-factor asymmetry a: dw = diag(|w_ib^b|) a/2, df =
                                  diag(|f^b|) a/2 (random constants; linear in a, with the
                                  instantaneous |w|, |f|)
    gyro_mis, accel_mis (9)       misalignment M (row-major): dw = M w_ib^b, df = M f^b (random
                                  constants)
    gyro_gsens (9)                g-sensitivity G: dw = G f^b (random constants)

The Gauss-Markov and random-walk states carry process noise, so Van Loan's Q_d is computed over the
navigation errors together with them (the random constants carry none). Quantization with its
residual carried is not a linear-theory term: it bounds the error of every accumulated increment by
LSB/2 (an angle and a velocity error that do not grow), which the model leaves out.

Euler angles (ZYX, C = Rz(psi) Ry(theta) Rx(roll)): a small rotation r^n of the attitude, dC C^T =
[r x], maps to Euler-angle increments through r^n = E (d roll, d pitch, d psi), E = [RzRy e_x, Rz
e_y, e_z]; here r^n = -phi so d(roll, pitch, heading) = -M phi with M = E^-1 = [[c psi/c th, s psi/c
th, 0], [-s psi, c psi, 0], [c psi tan th, s psi tan th, 1]] (independent of roll)."""

from __future__ import annotations

import numpy as np

from .attitude import dcm_from_quat, euler_error_jacobian, euler_from_dcm, skew
from .channels import ERROR_CHANNELS as CHANNELS
from .choices import VerticalChannel
from .constants import EARTH_RATE
from .earth import earth_model

__all__ = [
    "CHANNELS",
    "propagate",
    "initial_error_covariance",
    "system_matrices",
    "expm_batched",
    "N_STATES",
    "sensors_from_scenario",
]

N_STATES, N_NAV = 21, 9
PHI, DV, DL, DLAM, DH = slice(0, 3), slice(3, 6), 6, 7, 8
VD = 5
EPS, NABLA, DKG, DKA = slice(9, 12), slice(12, 15), slice(15, 18), slice(18, 21)
VERTICAL_MODES = VerticalChannel.labels()

_CHUNK = 2048  # intervals per batched expm call at 21 states: bounds memory, keeps the batch large
# propagate_sources: its block arrays of 512 intervals stay in cache (30% less CPU than 2048)
_SOURCE_CHUNK = 512

# optional states of the full sensor model, appended in this order when used: name, size, has
# process noise
_OPTIONAL = (
    ("gyro_gm", 3, True),
    ("accel_gm", 3, True),
    ("gyro_rw", 3, True),
    ("accel_rw", 3, True),
    ("gyro_asym", 3, False),
    ("accel_asym", 3, False),
    ("gyro_mis", 9, False),
    ("accel_mis", 9, False),
    ("gyro_gsens", 9, False),
)
# optional block -> (sensors key of the fixed part or None, key of its 1-sigma or None)
_OPTIONAL_KEYS = {
    "gyro_gm": (None, "gyro_bias_instability"),
    "accel_gm": (None, "accel_bias_instability"),
    "gyro_rw": (None, "gyro_random_walk"),
    "accel_rw": (None, "accel_random_walk"),
    "gyro_asym": ("gyro_asym", "gyro_asym_sigma"),
    "accel_asym": ("accel_asym", "accel_asym_sigma"),
    "gyro_mis": ("gyro_misalignment", "gyro_misalignment_sigma"),
    "accel_mis": ("accel_misalignment", "accel_misalignment_sigma"),
    "gyro_gsens": ("gyro_g_sensitivity", "gyro_g_sensitivity_sigma"),
}


class Layout:
    """The state vector of a sensor set: the 21 base states and the optional blocks it uses."""

    def __init__(self, sensors: dict):
        self.blocks, n = {}, N_STATES
        noisy = list(range(N_NAV))
        for name, size, process in _OPTIONAL:
            fixed, sigma = _OPTIONAL_KEYS[name]
            used = any(
                key is not None
                and key in sensors
                and np.any(np.asarray(sensors[key], float) != 0.0)
                for key in (fixed, sigma)
            )
            if used:
                self.blocks[name] = slice(n, n + size)
                if process:
                    noisy += list(range(n, n + size))
                n += size
        self.n = n
        self.noisy = np.asarray(noisy)
        self.noisy_slice = (
            slice(0, N_NAV) if len(noisy) == N_NAV else None
        )  # the 21-state case, as before

    def noisy_block(self, A):
        """A[..., noisy, noisy]"""
        if self.noisy_slice is not None:
            return A[..., :N_NAV, :N_NAV]
        return A[..., self.noisy[:, None], self.noisy[None, :]]


# -- continuous-time model
# ---------------------------------------------------------------------------------------
def _rate_jacobians(lat, h, vel, earth, earth_rate):
    """w_ie, w_en (K,3) and their Jacobians (K,3,9) w.r.t. the navigation-error states."""
    K = lat.shape[0]
    sL, cL, tL = np.sin(lat), np.cos(lat), np.tan(lat)
    rm, rn = earth["R_M"] + h, earth["R_N"] + h
    dRM, dRN = earth["dR_M"], earth["dR_N"]
    vN, vE = vel[:, 0], vel[:, 1]
    w_ie = earth_rate * np.stack([cL, 0.0 * cL, -sL], -1)
    w_en = np.stack([vE / rn, -vN / rm, -vE * tL / rn], -1)
    J_ie = np.zeros((K, 3, N_NAV))
    J_ie[:, 0, DL], J_ie[:, 2, DL] = -earth_rate * sL, -earth_rate * cL
    J_en = np.zeros((K, 3, N_NAV))
    J_en[:, 0, 4], J_en[:, 0, DL], J_en[:, 0, DH] = 1.0 / rn, -vE * dRN / rn**2, -vE / rn**2
    J_en[:, 1, 3], J_en[:, 1, DL], J_en[:, 1, DH] = -1.0 / rm, vN * dRM / rm**2, vN / rm**2
    J_en[:, 2, 4] = -tL / rn
    J_en[:, 2, DL] = -vE / (rn * cL**2) + vE * tL * dRN / rn**2
    J_en[:, 2, DH] = vE * tL / rn**2
    return w_ie, w_en, J_ie, J_en


def _position_rows(lat, h, vel, earth):
    """Rows (K,3,9) of dL', dlam', dh' in the navigation-error states."""
    K = lat.shape[0]
    sL, cL = np.sin(lat), np.cos(lat)
    rm, rn = earth["R_M"] + h, earth["R_N"] + h
    vN, vE = vel[:, 0], vel[:, 1]
    rows = np.zeros((K, 3, N_NAV))
    rows[:, 0, 3], rows[:, 0, DL], rows[:, 0, DH] = (
        1.0 / rm,
        -vN * earth["dR_M"] / rm**2,
        -vN / rm**2,
    )
    rows[:, 1, 4] = 1.0 / (rn * cL)
    rows[:, 1, DL] = vE * sL / (rn * cL**2) - vE * earth["dR_N"] / (rn**2 * cL)
    rows[:, 1, DH] = -vE / (rn**2 * cL)
    rows[:, 2, VD] = -1.0
    return rows


def system_matrices(
    profile: dict,
    sensors: dict,
    *,
    vertical_channel: str = "truth",
    earth_rate: float = EARTH_RATE,
    index=slice(None),
):
    """Continuous-time F (K,n,n) and white-noise PSD Qc (K,m,m) at profile samples: n = 21 plus the
    optional sensor states (`Layout`), m = the 9 navigation errors plus the Gauss-Markov /
    random-walk states."""
    sensors = _sensor_defaults(sensors)
    layout = Layout(sensors)
    lat = np.asarray(profile["lat"], float)[index]
    h = np.asarray(profile["h"], float)[index]
    vel = np.asarray(profile["vel_ned"], float)[index]
    C = dcm_from_quat(np.asarray(profile["quat"], float)[index])
    f_b = np.asarray(profile["f_b"], float)[index]
    w_b = np.asarray(profile["omega_ib_b"], float)[index]
    earth = earth_model(lat, h)
    w_ie, w_en, J_ie, J_en = _rate_jacobians(lat, h, vel, earth, earth_rate)
    f_n = np.einsum("kij,kj->ki", C, f_b)
    K = lat.shape[0]

    F = np.zeros((K, layout.n, layout.n))
    F[:, PHI, PHI] = -skew(w_ie + w_en)
    F[:, PHI, :N_NAV] += J_ie + J_en
    F[:, DV, PHI] = skew(f_n)
    F[:, DV, DV] -= skew(2.0 * w_ie + w_en)
    F[:, DV, :N_NAV] += skew(vel) @ (2.0 * J_ie + J_en)
    F[:, VD, DL] += earth["dgamma_dL"]
    F[:, VD, DH] += earth["dgamma_dh"]
    F[:, 6:9, :N_NAV] = _position_rows(lat, h, vel, earth)
    F[:, PHI, EPS] = -C
    F[:, PHI, DKG] = -C * w_b[:, None, :]
    F[:, DV, NABLA] = C
    F[:, DV, DKA] = C * f_b[:, None, :]

    m = len(layout.noisy)
    Qc = np.zeros((K, m, m))
    C_T = np.swapaxes(C, 1, 2)
    Qc[:, PHI, PHI] = (C * np.asarray(sensors["gyro_noise"], float) ** 2) @ C_T
    Qc[:, DV, DV] = (C * np.asarray(sensors["accel_noise"], float) ** 2) @ C_T
    _sensor_terms(F, Qc, layout, sensors, C, w_b, f_b)

    if vertical_channel != "free":
        F[:, [VD, DH], :] = 0.0  # h and v_D do not evolve by the inertial equations
        Qc[:, VD, :] = Qc[:, :, VD] = 0.0
        if vertical_channel == "truth":
            F[:, :, [VD, DH]] = 0.0
    return F, Qc


def _sensor_terms(F, Qc, layout: Layout, sensors: dict, C, w_b, f_b) -> None:
    """Columns and dynamics of the full sensor model's states (module docstring)."""
    K = C.shape[0]
    q = {int(j): k for k, j in enumerate(layout.noisy)}  # state index -> row of Qc
    for name, sl in layout.blocks.items():
        sensor, term = name.split("_", 1)
        rows = PHI if sensor == "gyro" else DV
        sign = -1.0 if sensor == "gyro" else 1.0
        if term in ("gm", "rw"):
            F[:, rows, sl] = sign * C
            idx = np.arange(sl.start, sl.stop)
            if term == "gm":
                sigma = np.asarray(sensors[f"{sensor}_bias_instability"], float)
                tau = np.asarray(sensors[f"{sensor}_bias_correlation_time"], float)
                on = sigma > 0
                rate = np.where(on, 1.0 / np.where(on, tau, 1.0), 0.0)
                F[:, idx, idx] = -rate
                psd = np.where(on, 2.0 * sigma**2 * rate, 0.0)
            else:
                psd = np.asarray(sensors[f"{sensor}_random_walk"], float) ** 2
            for axis, i in enumerate(idx):
                Qc[:, q[int(i)], q[int(i)]] = psd[axis]
        elif term == "asym":
            F[:, rows, sl] = sign * C * (0.5 * np.abs(w_b if sensor == "gyro" else f_b))[:, None, :]
        else:  # mis, gsens: 9 row-major entries X_ij, d(sensor)_i = X_ij v_j
            v = w_b if (sensor, term) == ("gyro", "mis") else f_b
            F[:, rows, sl] = sign * np.einsum("kai,kj->kaij", C, v).reshape(K, 3, 9)


# -- discretization
# ----------------------------------------------------------------------------------------------
_PADE13 = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
_THETA13 = 5.371920351148152


def expm_batched(A: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack (..., n, n): Higham's [13/13] Pade with scaling and squaring.

    Vectorized over the stack with numpy only; scipy's per-matrix loop stalls under CPU contention
    with threaded
    OpenBLAS.  One scaling exponent serves the whole stack (the largest 1-norm decides).
    """
    A = np.asarray(A, float)
    norm = np.max(np.sum(np.abs(A), axis=-2), axis=-1) if A.size else np.zeros(0)
    s = (
        int(max(0.0, np.ceil(np.log2(np.max(norm) / _THETA13))))
        if norm.size and np.max(norm) > 0
        else 0
    )
    A = A / 2.0**s
    b, eye = _PADE13, np.eye(A.shape[-1])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (
        A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye
    )
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


def _van_loan(F_nav, Qc, dt):
    """Q_d = int_0^dt e^{F s} Qc e^{F^T s} ds for a batch of piecewise-constant (F, Qc)."""
    n = F_nav.shape[-1]
    A = np.zeros(F_nav.shape[:-2] + (2 * n, 2 * n))
    A[..., :n, :n] = -F_nav
    A[..., :n, n:] = Qc
    A[..., n:, n:] = np.swapaxes(F_nav, -1, -2)
    B = expm_batched(A * dt[:, None, None])
    Phi_T = B[..., n:, n:]
    return np.swapaxes(Phi_T, -1, -2) @ B[..., :n, n:]


def _slice_matrices(F, Qc, dt, substeps):
    """Midpoint (F, Qc) of each slice of each interval, interpolated between the two end samples."""
    frac = (np.arange(substeps) + 0.5) / substeps
    F_sub = (1.0 - frac)[None, :, None, None] * F[:-1, None] + frac[None, :, None, None] * F[
        1:, None
    ]
    Q_sub = (1.0 - frac)[None, :, None, None] * Qc[:-1, None] + frac[None, :, None, None] * Qc[
        1:, None
    ]
    dt_sub = np.repeat(dt / substeps, substeps)
    return F_sub.reshape((-1,) + F.shape[1:]), Q_sub.reshape((-1,) + Qc.shape[1:]), dt_sub


def _discretize(F, Qc, dt, substeps, layout: Layout):
    F_sub, Q_sub, dt_sub = _slice_matrices(F, Qc, dt, substeps)
    Phi = expm_batched(F_sub * dt_sub[:, None, None])
    Qd = _van_loan(layout.noisy_block(F_sub), Q_sub, dt_sub)
    return Phi, 0.5 * (Qd + np.swapaxes(Qd, -1, -2))


# -- initial conditions and forcing
# ------------------------------------------------------------------------------
def _initial_state(sensors, layout: Layout):
    x0 = np.zeros(layout.n)
    P0 = np.zeros((layout.n, layout.n))
    for name, sl in (
        ("gyro_bias", EPS),
        ("accel_bias", NABLA),
        ("gyro_scale", DKG),
        ("accel_scale", DKA),
    ):
        x0[sl] = np.asarray(sensors.get(name, np.zeros(3)), float)
        P0[sl, sl] = np.diag(np.asarray(sensors.get(name + "_sigma", np.zeros(3)), float) ** 2)
    for name, sl in layout.blocks.items():
        fixed, sigma = _OPTIONAL_KEYS[name]
        if name.endswith("_rw"):
            continue  # random walks start at 0
        s = np.asarray(sensors.get(sigma, np.zeros(sl.stop - sl.start)), float).reshape(-1)
        if name.endswith("_gm"):
            if (
                sensors.get(name.split("_")[0] + "_bias_instability_start", "stationary")
                == "stationary"
            ):
                P0[sl, sl] = np.diag(s**2)
            continue
        x0[sl] = np.asarray(sensors.get(fixed, np.zeros(sl.stop - sl.start)), float).reshape(-1)
        P0[sl, sl] = np.diag(s**2)
    return x0, P0


def _held_vertical_errors(profile):
    """dv_D, dh (K,) of a mechanization holding h = h(0) and v_D = 0."""
    h = np.asarray(profile["h"], float)
    return -np.asarray(profile["vel_ned"], float)[:, 2], h[0] - h


def _sensor_defaults(sensors):
    out = {k: v if isinstance(v, str) else np.asarray(v, float) for k, v in sensors.items()}
    for name in ("gyro_noise", "accel_noise"):
        out.setdefault(name, np.zeros(3))
    return out


# -- propagation
# -------------------------------------------------------------------------------------------------
def initial_error_covariance(attitude, velocity, position, lat: float, h: float) -> np.ndarray:
    """P0 (9, 9) of the navigation-error states from independent 1-sigmas per axis: phi N, E, D
    (rad), velocity N, E, D (m/s), position N, E, D (m) at latitude `lat`, height `h` (dL =
    dN/(R_M+h), dlam = dE/((R_N+h) cos L), dh = -dD)."""
    earth = earth_model(np.asarray([lat], float), np.asarray([h], float))
    to_rad = np.array(
        [1.0 / (earth["R_M"][0] + h), 1.0 / ((earth["R_N"][0] + h) * np.cos(lat)), 1.0]
    )
    sd = np.concatenate(
        [
            np.asarray(attitude, float),
            np.asarray(velocity, float),
            np.asarray(position, float) * to_rad,
        ]
    )
    return np.diag(sd**2)


def _with_initial_covariance(P, initial_cov, vertical_channel):
    """P0 with its leading block replaced by `initial_cov` (k, k), k <= n; a vertical channel that
    is not free keeps no dv_D, dh uncertainty (they are reset or known)."""
    if initial_cov is None:
        return P
    C = np.asarray(initial_cov, float)
    k = C.shape[0]
    P = P.copy()
    P[:k, :k] = 0.5 * (C + C.T)
    if vertical_channel != "free":
        P[[VD, DH], :] = 0.0
        P[:, [VD, DH]] = 0.0
    return P


def _propagate_states(profile, sensors, vertical_channel, substeps, earth_rate, initial_cov=None):
    """Mean x (K,21) and covariance blocks (phi block (K,3,3), diagonal (K,21)) at every profile
    sample."""
    t = np.asarray(profile["t"], float)
    K = t.shape[0]
    layout = Layout(sensors)
    x, P = _initial_state(sensors, layout)
    P = _with_initial_covariance(P, initial_cov, vertical_channel)
    noisy = (
        (layout.noisy_slice,) * 2
        if layout.noisy_slice is not None
        else np.ix_(layout.noisy, layout.noisy)
    )
    chunk = max(64, int(_CHUNK * (N_STATES / layout.n) ** 2))
    hold = vertical_channel == "hold"
    if hold:
        vd_held, dh_held = _held_vertical_errors(profile)
        x[VD], x[DH] = vd_held[0], dh_held[0]
    x_out, diag_out, phi_out = np.zeros((K, layout.n)), np.zeros((K, layout.n)), np.zeros((K, 3, 3))
    x_out[0], diag_out[0], phi_out[0] = x, np.diag(P), P[PHI, PHI]
    frac = (np.arange(substeps) + 0.5) / substeps
    for k0 in range(0, K - 1, chunk):
        k1 = min(k0 + chunk, K - 1)
        F, Qc = system_matrices(
            profile,
            sensors,
            vertical_channel=vertical_channel,
            earth_rate=earth_rate,
            index=slice(k0, k1 + 1),
        )
        Phi, Qd = _discretize(F, Qc, np.diff(t[k0 : k1 + 1]), substeps, layout)
        for k in range(k0, k1):
            for j in range(substeps):
                s = (k - k0) * substeps + j
                if hold:  # held-vertical errors act as piecewise-constant forcing over the slice
                    x[VD] = (1 - frac[j]) * vd_held[k] + frac[j] * vd_held[k + 1]
                    x[DH] = (1 - frac[j]) * dh_held[k] + frac[j] * dh_held[k + 1]
                x = Phi[s] @ x
                P = Phi[s] @ P @ Phi[s].T
                P[noisy] += Qd[s]
            if hold:
                x[VD], x[DH] = vd_held[k + 1], dh_held[k + 1]
            x_out[k + 1], diag_out[k + 1], phi_out[k + 1] = x, np.diag(P), P[PHI, PHI]
    return x_out, np.clip(diag_out, 0.0, None), phi_out


def _channels(profile, idx, x, var, P_phi):
    """Map states at output epochs to the store's error channels: sigma and mean dicts."""
    lat, h = np.asarray(profile["lat"], float)[idx], np.asarray(profile["h"], float)[idx]
    earth = earth_model(lat, h)
    to_n, to_e = earth["R_M"] + h, (earth["R_N"] + h) * np.cos(lat)
    rpy = euler_from_dcm(dcm_from_quat(np.asarray(profile["quat"], float)[idx]))
    J = euler_error_jacobian(rpy[:, 1], rpy[:, 2])
    euler_var = np.einsum("kij,kjl,kil->ki", J, P_phi, J)
    euler_mean = np.einsum("kij,kj->ki", J, x[:, PHI])
    sd = np.sqrt(var)
    sigma = {
        "att_n": sd[:, 0],
        "att_e": sd[:, 1],
        "att_d": sd[:, 2],
        "vel_n": sd[:, 3],
        "vel_e": sd[:, 4],
        "vel_d": sd[:, 5],
        "pos_n": sd[:, DL] * to_n,
        "pos_e": sd[:, DLAM] * to_e,
        "pos_d": sd[:, DH],
    }
    mean = {
        "att_n": x[:, 0],
        "att_e": x[:, 1],
        "att_d": x[:, 2],
        "vel_n": x[:, 3],
        "vel_e": x[:, 4],
        "vel_d": x[:, 5],
        "pos_n": x[:, DL] * to_n,
        "pos_e": x[:, DLAM] * to_e,
        "pos_d": -x[:, DH],
    }
    for i, ch in enumerate(("roll", "pitch", "heading")):
        sigma[ch] = np.sqrt(np.clip(euler_var[:, i], 0.0, None))
        mean[ch] = euler_mean[:, i]
    return {ch: sigma[ch] for ch in CHANNELS}, {ch: mean[ch] for ch in CHANNELS}


def propagate(
    profile: dict,
    sensors: dict,
    *,
    vertical_channel: str = "truth",
    output_index=None,
    substeps: int = 1,
    earth_rate: float = EARTH_RATE,
    initial_cov=None,
) -> dict:
    """Propagate the linear error model along `profile`; predicted sigma and mean of every error
    channel.

    profile: t (K,), lat, lon (rad), h (m), vel_ned (K,3), quat (K,4) body-to-NED (x,y,z,w), f_b
    (K,3) true specific
    force in body axes, omega_ib_b (K,3) true inertial body rate.  sensors: SI (3,) arrays
    gyro_bias, gyro_bias_sigma,
    gyro_scale, gyro_scale_sigma, gyro_noise (rad/sqrt(s)), accel_bias, accel_bias_sigma,
    accel_scale,
    accel_scale_sigma, accel_noise (m/s/sqrt(s)), and of the full sensor model
    (`sensors_from_scenario`)
    <s>_bias_instability, <s>_bias_correlation_time, <s>_bias_instability_start ("stationary" or
    "zero"),
    <s>_random_walk, <s>_asym, <s>_asym_sigma (3,), <s>_misalignment, <s>_misalignment_sigma,
    gyro_g_sensitivity,
    gyro_g_sensitivity_sigma (3,3); missing entries count as zero.  Initial navigation errors are
    zero unless
    `initial_cov` (k, k) gives the covariance of the first k states at t = 0
    (`initial_error_covariance`; or a
    Kalman filter's P over phi, dv, dL, dlam, dh, eps, nabla, replacing the sensors' bias sigmas
    there).
    output_index: anything that indexes the K samples (default: all).
    Returns {"t": t[output_index], "sigma": {channel: (E,)}, "mean": {channel: (E,)}} in rad, m/s
    and m.
    """
    if vertical_channel not in VERTICAL_MODES:
        raise ValueError(
            f"vertical_channel must be one of {VERTICAL_MODES}, got {vertical_channel!r}"
        )
    if int(substeps) < 1:
        raise ValueError("substeps must be >= 1")
    sensors = _sensor_defaults(sensors)
    t = np.asarray(profile["t"], float)
    x, var, P_phi = _propagate_states(
        profile, sensors, vertical_channel, int(substeps), earth_rate, initial_cov
    )
    idx = np.arange(t.shape[0])[slice(None) if output_index is None else output_index]
    idx = np.atleast_1d(idx)
    sigma, mean = _channels(profile, idx, x[idx], var[idx], P_phi[idx])
    return {"t": t[idx], "sigma": sigma, "mean": mean}


SENSOR_KEYS = {
    "bias": "bias",
    "bias_sigma": "bias_sigma",
    "scale": "scale_factor",
    "scale_sigma": "scale_factor_sigma",
    "noise": "noise_density",
}
# the full sensor model's terms: propagator key suffix -> (scenario summary key, shape)
FULL_MODEL_KEYS = {
    "bias_instability": ("bias_instability", (3,)),
    "bias_correlation_time": ("bias_correlation_time", (3,)),
    "random_walk": ("random_walk", (3,)),
    "asym": ("scale_factor_asymmetry", (3,)),
    "asym_sigma": ("scale_factor_asymmetry_sigma", (3,)),
    "misalignment": ("misalignment", (3, 3)),
    "misalignment_sigma": ("misalignment_sigma", (3, 3)),
    "g_sensitivity": ("g_sensitivity", (3, 3)),
    "g_sensitivity_sigma": ("g_sensitivity_sigma", (3, 3)),
}


def sensors_from_scenario(scenario: dict, perfect: bool = False) -> dict:
    """The propagator's sensor statistics (SI, per axis) from a scenario summary
    (`Scenario.to_dict()`); a summary written before the full sensor model existed has none of its
    terms (zeros)."""
    out = {}
    for sensor in ("gyro", "accel"):
        spec = scenario[sensor]
        for short, key in SENSOR_KEYS.items():
            value = np.zeros(3) if perfect else np.asarray(spec[key], dtype=float)
            out[f"{sensor}_{short}"] = value
        for short, (key, shape) in FULL_MODEL_KEYS.items():
            if sensor == "accel" and key.startswith("g_sensitivity"):
                continue
            value = (
                np.zeros(shape)
                if perfect or key not in spec
                else np.asarray(spec[key], dtype=float)
            )
            out[f"{sensor}_{short}"] = value
        out[f"{sensor}_bias_instability_start"] = spec.get("bias_instability_start", "stationary")
    return out


# -- block-structured exponentials (propagate_sources)
# ------------------------------------------------------------
class _ConstBlock:
    """A batch of [[T, R], [0, c I]]: navigation states (T, n x n) driven by constant states (R, n x
    m) that have no dynamics, c a scalar. Closed under the products, sums and solves of the Pade
    approximant."""

    def __init__(self, T, R, c):
        self.T, self.R, self.c = T, R, c

    def __matmul__(self, o):
        return _ConstBlock(self.T @ o.T, self.T @ o.R + self.R * o.c, self.c * o.c)

    def __add__(self, o):
        return _ConstBlock(self.T + o.T, self.R + o.R, self.c + o.c)

    def __sub__(self, o):
        return _ConstBlock(self.T - o.T, self.R - o.R, self.c - o.c)

    def __rmul__(self, k):
        return _ConstBlock(k * self.T, k * self.R, k * self.c)

    def identity(self):
        return _ConstBlock(
            np.broadcast_to(np.eye(self.T.shape[-1]), self.T.shape), np.zeros_like(self.R), 1.0
        )

    def solve(self, o):
        """self^-1 o."""
        rhs = np.concatenate([o.T, o.R - self.R * (o.c / self.c)], axis=-1)
        x = np.linalg.solve(self.T, rhs)
        n = self.T.shape[-1]
        return _ConstBlock(x[..., :n], x[..., n:], o.c / self.c)


class _TriBlock:
    """A batch of [[X, Y_1 .. Y_k], [0, Z]] (several right-upper blocks sharing the diagonal ones),
    closed under the Pade approximant's operations: the Van Loan matrices of several noise sources
    with one F."""

    def __init__(self, X, Ys, Z):
        self.X, self.Ys, self.Z = X, Ys, Z

    def __matmul__(self, o):
        return _TriBlock(
            self.X @ o.X, [self.X @ yo + ys @ o.Z for ys, yo in zip(self.Ys, o.Ys)], self.Z @ o.Z
        )

    def __add__(self, o):
        return _TriBlock(self.X + o.X, [a + b for a, b in zip(self.Ys, o.Ys)], self.Z + o.Z)

    def __sub__(self, o):
        return _TriBlock(self.X - o.X, [a - b for a, b in zip(self.Ys, o.Ys)], self.Z - o.Z)

    def __rmul__(self, k):
        return _TriBlock(k * self.X, [k * y for y in self.Ys], k * self.Z)

    def identity(self):
        eye = np.broadcast_to(np.eye(self.X.shape[-1]), self.X.shape)
        return _TriBlock(
            eye,
            [np.zeros_like(y) for y in self.Ys],
            np.broadcast_to(np.eye(self.Z.shape[-1]), self.Z.shape),
        )

    def solve(self, o):
        """self^-1 o: Z part first, then X and the Y parts in one solve."""
        z = np.linalg.solve(self.Z, o.Z)
        rhs = np.concatenate([o.X] + [yo - ys @ z for ys, yo in zip(self.Ys, o.Ys)], axis=-1)
        x = np.linalg.solve(self.X, rhs)
        n, m = self.X.shape[-1], self.Z.shape[-1]
        return _TriBlock(
            x[..., :n], [x[..., n + i * m : n + (i + 1) * m] for i in range(len(self.Ys))], z
        )


def _pade13_blocks(A, norm: float):
    """exp(A) of a block batch by the Pade [13/13] approximant of expm_batched (same formula, same
    scaling rule: one exponent for the batch from the largest 1-norm `norm` of the full
    matrices)."""
    s = int(max(0.0, np.ceil(np.log2(norm / _THETA13)))) if norm > 0 else 0
    A = (1.0 / 2.0**s) * A
    b, eye = _PADE13, A.identity()
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (
        A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye
    )
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    R = (V - U).solve(V + U)
    for _ in range(s):
        R = R @ R
    return R


def _expm_with_constants(A: np.ndarray) -> np.ndarray:
    """expm_batched of a stack (K, 21, 21) whose constant-state rows are zero, through the block
    structure."""
    n = N_NAV
    T, R = A[:, :n, :n], A[:, :n, n:]
    norm = float(np.max(np.sum(np.abs(A[:, :n, :]), axis=-2))) if A.size else 0.0
    E = _pade13_blocks(_ConstBlock(T, R, 0.0), norm)
    out = np.zeros_like(A)
    out[:, :n, :n], out[:, :n, n:] = E.T, E.R
    out[:, n:, n:] = np.eye(A.shape[-1] - n) * E.c
    return out


def _van_loan_sources(F_nav: np.ndarray, Qcs: list, dt: np.ndarray) -> list:
    """_van_loan for several white-noise PSDs with one F at once (the diagonal blocks shared)."""
    X = -F_nav * dt[:, None, None]
    Z = np.swapaxes(F_nav, -1, -2) * dt[:, None, None]
    Ys = [Q * dt[:, None, None] for Q in Qcs]
    col_x = np.sum(np.abs(X), axis=-2)
    col_y = np.max([np.sum(np.abs(Y), axis=-2) for Y in Ys], axis=0) + np.sum(np.abs(Z), axis=-2)
    norm = float(max(np.max(col_x), np.max(col_y))) if X.size else 0.0
    B = _pade13_blocks(_TriBlock(X, Ys, Z), norm)
    Phi = np.swapaxes(B.Z, -1, -2)
    return [Phi @ Y for Y in B.Ys]


# -- contribution of each error source
# ----------------------------------------------------------------------------- Error sources of the
# budget: (name, states of the random constant or None for white noise, noise PSD key or None)
SOURCES = (
    ("gyro_bias", EPS, None),
    ("gyro_scale", DKG, None),
    ("gyro_noise", None, "gyro_noise"),
    ("accel_bias", NABLA, None),
    ("accel_scale", DKA, None),
    ("accel_noise", None, "accel_noise"),
)
SOURCE_NAMES = tuple(name for name, _, _ in SOURCES)
_CONSTANTS = slice(N_NAV, N_STATES)


def _channel_map(profile, idx):
    """L (E, 12, 9): every error channel of CHANNELS as a linear function of the navigation-error
    states."""
    lat, h = np.asarray(profile["lat"], float)[idx], np.asarray(profile["h"], float)[idx]
    earth = earth_model(lat, h)
    rpy = euler_from_dcm(dcm_from_quat(np.asarray(profile["quat"], float)[idx]))
    J = euler_error_jacobian(rpy[:, 1], rpy[:, 2])
    L = np.zeros((idx.size, len(CHANNELS), N_NAV))
    row = {ch: i for i, ch in enumerate(CHANNELS)}
    for i, ch in enumerate(("att_n", "att_e", "att_d")):
        L[:, row[ch], i] = 1.0
    L[:, row["roll"] : row["heading"] + 1, PHI] = J
    for i, ch in enumerate(("vel_n", "vel_e", "vel_d")):
        L[:, row[ch], 3 + i] = 1.0
    L[:, row["pos_n"], DL] = earth["R_M"] + h
    L[:, row["pos_e"], DLAM] = (earth["R_N"] + h) * np.cos(lat)
    L[:, row["pos_d"], DH] = -1.0
    return L


def _channel_moments(L, mean_nav, cov_nav):
    """Mean (E, 12), variance (E, 12) and the north-east covariances of velocity and position (E,)
    of the channels from the navigation-error mean (E, 9) and covariance (E, 9, 9)."""
    mean = np.einsum("kci,ki->kc", L, mean_nav)
    LP = np.einsum("kci,kij->kcj", L, cov_nav)
    var = np.clip(np.einsum("kcj,kcj->kc", LP, L), 0.0, None)
    row = {ch: i for i, ch in enumerate(CHANNELS)}
    cov_vel = np.einsum("kj,kj->k", LP[:, row["vel_n"]], L[:, row["vel_e"]])
    cov_pos = np.einsum("kj,kj->k", LP[:, row["pos_n"]], L[:, row["pos_e"]])
    return mean, var, cov_vel, cov_pos


def propagate_sources(
    profile: dict,
    sensors: dict,
    *,
    vertical_channel: str = "truth",
    output_index=None,
    substeps: int = 1,
    earth_rate: float = EARTH_RATE,
) -> dict:
    """The linear error model of `propagate`, split by error source: the same discretization, one
    pass.

    The model is linear in the sensor errors and its initial navigation errors are zero, so the
    error is the sum of the responses to each source: x(t) = sum_s Phi(t, 0)[:, s] c_s +
    (white-noise responses). For each source of SOURCES this returns the mean (its fixed part) and
    the variance (its random part) of every channel, as `propagate` run with that source alone gives
    them (to rounding). Independent random parts add in variance (the sigmas of the sources add in
    quadrature to the all-sources sigma); fixed parts add as signed values, so the all-sources mean
    square is the sum of the sources' (mean^2 + sigma^2) plus the cross terms of the fixed parts
    ("interaction"). With the held vertical channel its known forcing is one more, fixed, source
    ("vertical_hold").

    Returns {"t": (E,), "channels": CHANNELS, "sources": {name: {"mean": (E, 12), "var": (E, 12),
    "cov_vel_ne": (E,), "cov_pos_ne": (E,)}}, "total": the same for all sources together}, SI units.
    """
    if vertical_channel not in VERTICAL_MODES:
        raise ValueError(
            f"vertical_channel must be one of {VERTICAL_MODES}, got {vertical_channel!r}"
        )
    if int(substeps) < 1:
        raise ValueError("substeps must be >= 1")
    substeps = int(substeps)
    sensors = _sensor_defaults(sensors)
    if Layout(sensors).blocks:
        return _with_datasheet_terms(
            profile, sensors, vertical_channel, output_index, substeps, earth_rate
        )
    t = np.asarray(profile["t"], float)
    K = t.shape[0]
    idx = np.atleast_1d(np.arange(K)[slice(None) if output_index is None else output_index])
    noise_keys = [key for _, states, key in SOURCES if key is not None]
    noise_block = {
        "gyro_noise": PHI,
        "accel_noise": DV,
    }  # Qc is block diagonal: gyro on phi, accel on dv

    # transition from t = 0 into the constant states, and one noise covariance per white-noise
    # source
    gain = np.zeros((idx.size, N_NAV, N_STATES - N_NAV))
    noise_cov = {key: np.zeros((idx.size, N_NAV, N_NAV)) for key in noise_keys}
    slot = np.full(K, -1)
    slot[idx] = np.arange(idx.size)
    Phi_acc, P = np.eye(N_STATES), {key: np.zeros((N_NAV, N_NAV)) for key in noise_keys}
    if slot[0] >= 0:
        gain[slot[0]] = Phi_acc[:N_NAV, _CONSTANTS]
    for k0 in range(0, K - 1, _SOURCE_CHUNK):
        k1 = min(k0 + _SOURCE_CHUNK, K - 1)
        F, Qc = system_matrices(
            profile,
            sensors,
            vertical_channel=vertical_channel,
            earth_rate=earth_rate,
            index=slice(k0, k1 + 1),
        )
        F_sub, Q_sub, dt_sub = _slice_matrices(F, Qc, np.diff(t[k0 : k1 + 1]), substeps)
        Phi = _expm_with_constants(F_sub * dt_sub[:, None, None])
        Qd, driven = {}, []
        for key in noise_keys:
            block = noise_block[key]
            Q_only = np.zeros_like(Q_sub)
            Q_only[:, block, block] = Q_sub[:, block, block]
            Qd[key] = Q_only
            if np.any(Q_only):
                driven.append(key)
        if driven:
            for key, Q in zip(
                driven, _van_loan_sources(F_sub[:, :N_NAV, :N_NAV], [Qd[k] for k in driven], dt_sub)
            ):
                Qd[key] = Q
        for key in noise_keys:
            Qd[key] = 0.5 * (Qd[key] + np.swapaxes(Qd[key], -1, -2))
        for k in range(k0, k1):
            for j in range(substeps):
                s = (k - k0) * substeps + j
                Phi_acc = Phi[s] @ Phi_acc
                nav = Phi[s, :N_NAV, :N_NAV]
                for key in noise_keys:
                    P[key] = nav @ P[key] @ nav.T + Qd[key][s]
            if slot[k + 1] >= 0:
                gain[slot[k + 1]] = Phi_acc[:N_NAV, _CONSTANTS]
                for key in noise_keys:
                    noise_cov[key][slot[k + 1]] = P[key]

    L = _channel_map(profile, idx)
    x0, P0 = _initial_state(sensors, Layout(sensors))
    sources, mean_total, cov_total = (
        {},
        np.zeros((idx.size, N_NAV)),
        np.zeros((idx.size, N_NAV, N_NAV)),
    )
    for name, states, key in SOURCES:
        if states is not None:
            rel = slice(states.start - N_NAV, states.stop - N_NAV)
            G = gain[:, :, rel]
            mean_nav = G @ x0[states]
            cov_nav = G @ P0[states, states] @ np.swapaxes(G, -1, -2)
        else:
            mean_nav, cov_nav = np.zeros((idx.size, N_NAV)), noise_cov[key]
        mean_total += mean_nav
        cov_total += cov_nav
        sources[name] = _moments_dict(L, mean_nav, cov_nav)
    if vertical_channel == "hold":
        forced, _, _ = _propagate_states(profile, {}, "hold", substeps, earth_rate)
        forced_nav = forced[idx, :N_NAV]
        mean_total += forced_nav
        sources["vertical_hold"] = _moments_dict(L, forced_nav, np.zeros((idx.size, N_NAV, N_NAV)))
    return {
        "t": t[idx],
        "channels": CHANNELS,
        "sources": sources,
        "total": _moments_dict(L, mean_total, cov_total),
    }


BASE_SENSOR_KEYS = tuple(f"{s}_{k}" for s in ("gyro", "accel") for k in SENSOR_KEYS)


def _with_datasheet_terms(
    profile, sensors, vertical_channel, output_index, substeps, earth_rate
) -> dict:
    """propagate_sources of a full sensor model: the six base sources as usual, and one more,
    "datasheet_terms" (Gauss-Markov bias, random walks, asymmetry, misalignment, g-sensitivity
    together), whose mean and variance per channel are the full model's (`propagate`) less the base
    sources'. Its north-east covariances are not split out (0), so the total's equal the base terms'
    there; every channel's mean and variance is exact."""
    kw = dict(
        vertical_channel=vertical_channel,
        output_index=output_index,
        substeps=substeps,
        earth_rate=earth_rate,
    )
    out = propagate_sources(
        profile, {k: v for k, v in sensors.items() if k in BASE_SENSOR_KEYS}, **kw
    )
    full = propagate(profile, sensors, **kw)
    total = out["total"]
    mean = np.stack([full["mean"][ch] for ch in CHANNELS], -1)
    var = np.stack([full["sigma"][ch] ** 2 for ch in CHANNELS], -1)
    extra_var = np.clip(var - total["var"], 0.0, None)
    zeros = np.zeros_like(total["cov_vel_ne"])
    out["sources"]["datasheet_terms"] = {
        "mean": mean - total["mean"],
        "var": extra_var,
        "cov_vel_ne": zeros,
        "cov_pos_ne": zeros,
    }
    out["total"] = {
        "mean": mean,
        "var": total["var"] + extra_var,
        "cov_vel_ne": total["cov_vel_ne"],
        "cov_pos_ne": total["cov_pos_ne"],
    }
    return out


def _moments_dict(L, mean_nav, cov_nav) -> dict:
    mean, var, cov_vel, cov_pos = _channel_moments(L, mean_nav, cov_nav)
    return {"mean": mean, "var": var, "cov_vel_ne": cov_vel, "cov_pos_ne": cov_pos}
