"""Deck flexure (engine/physics/flexure.py, kernels/flexure.py): kernel knots against the numpy
twin, the knots' statistics, the Hermite path's spectrum and its polynomial, against closed forms
written here (not the code's expm / Van Loan)."""

import math

import numpy as np
import pytest
import warp as wp
from scipy import signal
from scipy.optimize import brentq

from fleetins.engine.physics import flexure as host
from fleetins.engine.physics import philox
from fleetins.engine.physics.streams import SLAVE_UNIT
from fleetins.kernels.flexure import (
    FlexureModel,
    FlexureState,
    flexure_at,
    flexure_next,
    flexure_start,
    model_struct,
)

wp.set_module_options({"enable_backward": False})

SIGMAS = 5.0  # statistical bounds: 5 standard errors
SEED = 0x5EED_F1E7_0000_0002
T = 0.1  # knot interval, s
DT = 0.0125  # strapdown update: 8 per knot
# x critically damped (Kain & Cloutier, tau 2 s), y under-damped (zeta 0.3), z over-damped (zeta 2)
SPEC = host.FlexureSpec(
    sigma=(1e-3, 2e-3, 5e-4), w0=(2.146 / 2.0, 1.0, 2.0), zeta=(1.0, 0.3, 2.0), knot_interval=T
)


# ------------------------------------------------------------------------------------------------
# closed forms (independent of the code): angle autocovariance R, its derivative R', the rate's
# autocovariance -R'', per axis


def closed_forms(spec, t):
    t = np.abs(np.asarray(t, dtype=float))
    R, dR, Rr = (np.zeros(t.shape + (3,)) for _ in range(3))
    for a, (s, w, z) in enumerate(zip(spec.sigma, spec.w0, spec.zeta)):
        s2, c = s * s, z * w
        e = np.exp(-c * t)
        if z == 1.0:  # sigma^2 (1 + beta t) e^{-beta t}
            R[..., a] = s2 * (1.0 + w * t) * e
            dR[..., a] = -s2 * w * w * t * e
            Rr[..., a] = s2 * w * w * (1.0 - w * t) * e
        elif z < 1.0:  # e^{-zeta w0 t} (cos wd t + zeta w0 / wd sin wd t)
            wd = w * math.sqrt(1.0 - z * z)
            cs, sn = np.cos(wd * t), np.sin(wd * t)
            R[..., a] = s2 * e * (cs + c / wd * sn)
            dR[..., a] = -s2 * w * w / wd * e * sn
            Rr[..., a] = s2 * w * w * e * (cs - c / wd * sn)
        else:  # cosh, sinh of wh = w0 sqrt(zeta^2 - 1)
            wh = w * math.sqrt(z * z - 1.0)
            ch, sh = np.cosh(wh * t), np.sinh(wh * t)
            R[..., a] = s2 * e * (ch + c / wh * sh)
            dR[..., a] = -s2 * w * w / wh * e * sh
            Rr[..., a] = s2 * w * w * e * (ch - c / wh * sh)
    return R, dR, Rr


def closed_phi(w, z, t):
    """e^{A t} of theta'' + 2 zeta w0 theta' + w0^2 theta (from the closed-form fundamental
    solutions)."""
    c, e = z * w, math.exp(-z * w * t)
    if z == 1.0:
        return e * np.array([[1.0 + w * t, t], [-w * w * t, 1.0 - w * t]])
    if z < 1.0:
        wd = w * math.sqrt(1.0 - z * z)
        cs, sn = math.cos(wd * t), math.sin(wd * t) / wd
    else:
        wd = w * math.sqrt(z * z - 1.0)
        cs, sn = math.cosh(wd * t), math.sinh(wd * t) / wd
    return e * np.array([[cs + c * sn, sn], [-w * w * sn, cs - c * sn]])


# ------------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def path_kernel(
    m: FlexureModel,
    key: wp.vec2ui,
    units: wp.array(dtype=wp.int64),
    n_knots: wp.int32,
    points: wp.int32,
    derivatives: wp.int32,
    angle: wp.array2d(dtype=wp.vec3d),
    rate: wp.array2d(dtype=wp.vec3d),
    accel: wp.array2d(dtype=wp.vec3d),
):
    """Unit i's path: flexure_at at tau = j T / points of each interval k, at [i, k points + j]
    (points 1: the knots); rate and accel only with derivatives != 0."""
    i = wp.tid()
    u = units[i]
    s = flexure_start(m, key, u)
    for k in range(n_knots):
        for j in range(points):
            tau = m.knot_dt * wp.float64(j) / wp.float64(points)
            f = flexure_at(m, s, tau)
            angle[i, k * points + j] = f.angle
            if derivatives != 0:
                rate[i, k * points + j] = f.rate
                accel[i, k * points + j] = f.accel
        s = flexure_next(m, s, key, u)


@wp.kernel
def hermite_kernel(
    m: FlexureModel,
    a0: wp.array(dtype=wp.vec3d),
    r0: wp.array(dtype=wp.vec3d),
    a1: wp.array(dtype=wp.vec3d),
    r1: wp.array(dtype=wp.vec3d),
    taus: wp.array(dtype=wp.float64),
    angle: wp.array2d(dtype=wp.vec3d),
    rate: wp.array2d(dtype=wp.vec3d),
    accel: wp.array2d(dtype=wp.vec3d),
):
    i, j = wp.tid()
    s = FlexureState()
    s.knot = wp.int64(0)
    s.angle0 = a0[i]
    s.rate0 = r0[i]
    s.angle1 = a1[i]
    s.rate1 = r1[i]
    f = flexure_at(m, s, taus[j])
    angle[i, j] = f.angle
    rate[i, j] = f.rate
    accel[i, j] = f.accel


def warp_key(seed):
    k = philox.seed_key(seed)
    return wp.vec2ui(int(k[0]), int(k[1]))


def run_path(spec, units, n_knots, points=1, derivatives=False, device="cpu"):
    m = model_struct(host.flexure_model(spec, DT))
    units = np.asarray(units, dtype=np.int64)
    n = n_knots * points
    shape = (len(units), n) if derivatives else (1, 1)
    angle = wp.zeros((len(units), n), dtype=wp.vec3d, device=device)
    rate = wp.zeros(shape, dtype=wp.vec3d, device=device)
    accel = wp.zeros(shape, dtype=wp.vec3d, device=device)
    wp.launch(
        path_kernel,
        dim=len(units),
        inputs=[
            m,
            warp_key(SEED),
            wp.array(units, dtype=wp.int64, device=device),
            n_knots,
            points,
            int(derivatives),
            angle,
            rate,
            accel,
        ],
        device=device,
    )
    if derivatives:
        return angle.numpy(), rate.numpy(), accel.numpy()
    return angle.numpy()


def slave_units(n):
    """Unit ids of slaves s = 0, 1, 2 of ships 0 .. n - 1 in turn (i + (s + 1) SLAVE_UNIT)."""
    i = np.arange(n, dtype=np.int64)
    return i + (1 + i % 3) * SLAVE_UNIT


# ------------------------------------------------------------------------------------------------
# 1. kernel knots == the numpy twin


def test_kernel_knots_match_numpy_twin(device):
    units = slave_units(64)
    n_knots = 200
    angle, rate, _ = run_path(SPEC, units, n_knots, derivatives=True, device=device)
    theta_h, rate_h = host.knots(SPEC, SEED, units, n_knots)
    sig = np.array(SPEC.sigma)
    err_a = np.max(np.abs(angle - theta_h) / sig)
    err_r = np.max(np.abs(rate - rate_h) / (sig * np.array(SPEC.w0)))
    print(f"\nknot max |kernel - twin| / sigma: angle {err_a:.2e}, rate {err_r:.2e} ({device})")
    # a few ulp of the normals, carried by a stable recursion
    assert err_a < 1e-14 and err_r < 1e-14
    # off: zeros, nothing drawn
    off = host.FlexureSpec(sigma=0.0, w0=1.0, zeta=1.0, knot_interval=T)
    assert host.flexure_model(off, DT)["on"] == 0
    assert not np.any(run_path(off, units[:4], 5, device=device))
    # an axis with sigma 0 stays 0
    one = host.FlexureSpec(sigma=(1e-3, 0.0, 1e-3), w0=1.0, zeta=1.0, knot_interval=T)
    assert not np.any(run_path(one, units[:4], 20, device=device)[..., 1])


# ------------------------------------------------------------------------------------------------
# 2., 3. stationary variance and autocovariance of the knots (kernel), against closed forms


@pytest.fixture(scope="module")
def long_knots():
    """[unit, knot, axis] angle and rate of 1024 units x 1024 knots (102 s each)."""
    units = np.arange(1024, dtype=np.int64) + SLAVE_UNIT
    a, r, _ = run_path(SPEC, units, 1024, derivatives=True)
    return a, r


def _ratio_band(x2):
    """Mean over units and knots of x2 [unit, knot, axis], and its standard error from the
    independent units' means."""
    per_unit = x2.mean(axis=1)
    return per_unit.mean(axis=0), per_unit.std(axis=0, ddof=1) / math.sqrt(per_unit.shape[0])


def _theory_se(cov, n_units, n_knots):
    """Standard error of the mean of x^2 over n_knots knots (autocovariance cov[lag, axis]) and
    n_units independent units: Var = 2 / (U K^2) sum_ij cov(|i - j|)^2 (Gaussian)."""
    lag = np.arange(n_knots)
    w = np.where(lag == 0, n_knots, 2 * (n_knots - lag))[:, None]
    return np.sqrt(2.0 * np.sum(w * cov**2, axis=0) / (n_units * n_knots**2))


def test_stationary_variance(long_knots):
    a, r = long_knots
    U, K, _ = a.shape
    R, _, Rr = closed_forms(SPEC, np.arange(K) * T)
    sig2 = np.array(SPEC.sigma) ** 2
    rate2 = np.array(SPEC.q) / (4.0 * np.array(SPEC.zeta) * np.array(SPEC.w0))
    assert np.allclose(R[0], sig2, rtol=1e-14) and np.allclose(Rr[0], rate2, rtol=1e-14)
    for name, x, target, cov in (("angle", a, sig2, R), ("rate", r, rate2, Rr)):
        est, se = _ratio_band(x**2)
        se_theory = _theory_se(cov, U, K)
        ratio, band = est / target, SIGMAS * se_theory / target
        print(
            f"\n{name} variance / closed form (critical, zeta 0.3, zeta 2): "
            + ", ".join(f"{v:.4f} +- {b:.4f}" for v, b in zip(ratio, band))
            + f" (5 se; empirical se / theory {np.round(se / se_theory, 2)})"
        )
        assert np.all(np.abs(ratio - 1.0) < band)
        assert np.all(np.abs(se / se_theory - 1.0) < 0.25)  # the band itself is right
        # knot 0 alone (the stationary start): 1024 independent draws, chi-square
        v0 = np.mean(x[:, 0] ** 2, axis=0) / target
        assert np.all(np.abs(v0 - 1.0) < SIGMAS * math.sqrt(2.0 / U))
    # angle and rate uncorrelated at one time
    c = np.mean(a * r, axis=(0, 1)) / np.sqrt(sig2 * rate2)
    assert np.all(np.abs(c) < 0.02)


def test_autocovariance(long_knots):
    a, r = long_knots
    U, K, _ = a.shape
    lags = np.array([1, 5, 10, 20, 40])
    R, _, Rr = closed_forms(SPEC, lags * T)
    # the code's own formula against the closed forms
    aa, rr = host.autocovariance(SPEC, lags * T)
    assert np.allclose(aa, R, rtol=1e-12, atol=1e-12 * SPEC.sigma[1] ** 2)
    assert np.allclose(rr, Rr, rtol=1e-12, atol=1e-12 * (SPEC.sigma[1] * SPEC.w0[1]) ** 2)
    sig2 = np.array(SPEC.sigma) ** 2
    rows = []
    for j, lag in enumerate(lags):
        for x, cov, scale in ((a, R, sig2), (r, Rr, sig2 * np.array(SPEC.w0) ** 2)):
            est, se = _ratio_band(x[:, lag:] * x[:, :-lag])
            assert np.all(np.abs(est - cov[j]) < SIGMAS * se), (lag, est, cov[j], se)
        rows.append(f"lag {lag * T:.1f} s: " + ", ".join(f"{v:+.3f}" for v in est / scale))
    print("\nrate autocorrelation at lags (x, y, z), within 5 se of the closed form:")
    print("\n".join(rows))


def test_discretization_closed_form():
    """Phi against the closed-form e^{A T}; Qd against the stationary identity P - Phi P Phi^T."""
    d = host.discretize(SPEC)
    for a, (s, w, z) in enumerate(zip(SPEC.sigma, SPEC.w0, SPEC.zeta)):
        assert np.allclose(d.phi[a], closed_phi(w, z, T), rtol=0, atol=1e-15)
        P = np.diag([s * s, (s * w) ** 2])
        Q = P - closed_phi(w, z, T) @ P @ closed_phi(w, z, T).T
        assert np.allclose(d.qd[a], Q, rtol=1e-9, atol=0), (d.qd[a], Q)
        L = d.l_drive[a]
        assert L[0, 1] == 0.0 and np.allclose(L @ L.T, Q, rtol=1e-9, atol=0)


# ------------------------------------------------------------------------------------------------
# 4. the Hermite path's spectrum


def test_psd_of_hermite_path():
    points, n_knots = 8, 4000
    units = np.arange(256, dtype=np.int64) + 2 * SLAVE_UNIT
    x = run_path(SPEC, units, n_knots, points=points)  # [unit, sample, axis], 80 Hz, 400 s
    fs = points / T
    f, pu = signal.welch(x, fs=fs, nperseg=8192, axis=1)  # [unit, f, axis], one-sided per Hz
    theory = 2.0 * host.psd(SPEC, 2.0 * np.pi * f)
    # closed form independent of host.psd
    q = np.array(SPEC.q)
    w0, z = np.array(SPEC.w0), np.array(SPEC.zeta)
    om = 2.0 * np.pi * f[:, None]
    assert np.allclose(theory, 2.0 * q / ((w0**2 - om**2) ** 2 + (2 * z * w0 * om) ** 2))

    def band(lo, hi):
        """Ratio of the band's power to the closed form's, and its standard error over the
        independent units."""
        sel = (f >= lo) & (f < hi)
        per_unit = pu[:, sel].sum(axis=1) / theory[sel].sum(axis=0)
        return per_unit.mean(axis=0), per_unit.std(axis=0, ddof=1) / math.sqrt(len(units))

    edges = [2.0 * f[1], 0.08, 0.16, 0.32, 0.64, 1.0 / (8.0 * T)]
    print("\nWelch PSD / closed form per band (x critical, y zeta 0.3, z zeta 2), +- 5 se:")
    for lo, hi in zip(edges[:-1], edges[1:]):
        r, se = band(lo, hi)
        print(
            f"  {lo:.3f}-{hi:.3f} Hz: "
            + ", ".join(f"{v:.3f} +- {b:.3f}" for v, b in zip(r, 5 * se))
        )
        assert np.all(np.abs(r - 1.0) < SIGMAS * se), (lo, hi, r, se)
    # towards the knot Nyquist frequency the cubic path falls below the closed form
    for lo, hi in ((1.0 / (8.0 * T), 1.0 / (4.0 * T)), (1.0 / (4.0 * T), 1.0 / (2.0 * T))):
        r, se = band(lo, hi)
        print(
            f"  {lo:.2f}-{hi:.2f} Hz: "
            + ", ".join(f"{v:.3f} +- {b:.3f}" for v, b in zip(r, 5 * se))
        )

    # variance at mid-interval: the Hermite midpoint (p0 + p1)/2 + T (m0 - m1)/8 in closed form
    R, dR, Rr = closed_forms(SPEC, T)
    sig2 = np.array(SPEC.sigma) ** 2
    mid = (sig2 + R) / 2 + T**2 / 32 * (sig2 * w0**2 - Rr) - T / 4 * dR
    est = np.mean(x[:, points // 2 :: points] ** 2, axis=(0, 1))
    per = np.mean(x[:, points // 2 :: points] ** 2, axis=1)
    se = per.std(axis=0, ddof=1) / math.sqrt(per.shape[0])
    print(
        "  mid-interval variance / sigma^2: closed form "
        + ", ".join(f"{v:.6f}" for v in mid / sig2)
        + "; measured "
        + ", ".join(f"{v:.4f} +- {s:.4f}" for v, s in zip(est / sig2, SIGMAS * se / sig2))
    )
    assert np.all(np.abs(est - mid) < SIGMAS * se)


# ------------------------------------------------------------------------------------------------
# 5. the Hermite cubic


def test_hermite(device):
    rng = np.random.default_rng(5)
    n = 16
    a0, r0, a1, r1 = (rng.normal(size=(n, 3)) * 1e-3 for _ in range(4))
    taus = np.concatenate([[0.0, T], np.linspace(0.0, T, 41)[1:-1]])
    m = model_struct(host.flexure_model(SPEC, DT))

    def hermite(t):
        out = [wp.zeros((n, len(t)), dtype=wp.vec3d, device=device) for _ in range(3)]
        ins = [wp.array(v, dtype=wp.vec3d, device=device) for v in (a0, r0, a1, r1)]
        wp.launch(
            hermite_kernel,
            dim=(n, len(t)),
            inputs=[m, *ins, wp.array(t, dtype=wp.float64, device=device), *out],
            device=device,
        )
        return [o.numpy() for o in out]

    ang, rate, acc = hermite(taus)
    # knot values exactly
    assert np.array_equal(ang[:, 0], a0) and np.array_equal(rate[:, 0], r0)
    assert np.array_equal(ang[:, 1], a1) and np.array_equal(rate[:, 1], r1)
    # the cubic c0 + c1 t + c2 t^2 + c3 t^3 of the four conditions, solved by numpy
    V = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, T, T**2, T**3], [0, 1, 2 * T, 3 * T**2]])
    c = np.linalg.solve(V, np.stack([a0, r0, a1, r1], axis=0).reshape(4, -1)).reshape(4, n, 3)
    t = taus[None, :, None]
    p = c[0][:, None] + t * (c[1][:, None] + t * (c[2][:, None] + t * c[3][:, None]))
    dp = c[1][:, None] + t * (2 * c[2][:, None] + 3 * t * c[3][:, None])
    ddp = 2 * c[2][:, None] + 6 * t * c[3][:, None]
    pairs = ((ang, p), (rate * T, dp * T), (acc * T**2, ddp * T**2))
    errs = [np.max(np.abs(u - v)) / 1e-3 for u, v in pairs]  # relative to the 1e-3 knot scale
    print("\nHermite vs numpy cubic, max error / 1e-3 (angle, rate T, accel T^2): " + str(errs))
    assert max(errs) < 1e-13
    # central differences: for a cubic, (p(t+h) - p(t-h)) / 2h - p' = c3 h^2 exactly; of the rate
    # (a quadratic) exact
    inner = np.linspace(0.2 * T, 0.8 * T, 7)
    out = []
    for h in (1e-3 * T, 5e-4 * T):
        ap, rp, _ = hermite(inner + h)
        am, rm, _ = hermite(inner - h)
        _, r_mid, acc_mid = hermite(inner)
        e_rate = (ap - am) / (2 * h) - r_mid
        e_acc = (rp - rm) / (2 * h) - acc_mid
        assert np.allclose(e_rate, c[3][:, None] * h * h, rtol=1e-3, atol=1e-11)
        out.append((np.max(np.abs(e_rate)), np.max(np.abs(e_acc))))
    print(
        f"central difference: rate error {out[0][0]:.3e} -> {out[1][0]:.3e} rad/s when h halves "
        f"(ratio {out[0][0] / out[1][0]:.3f}); accel error {out[0][1]:.2e}, {out[1][1]:.2e}"
    )
    assert 3.9 < out[0][0] / out[1][0] < 4.1
    assert max(e for _, e in out) < 1e-8  # rounding only: eps |rate| / h


# ------------------------------------------------------------------------------------------------
# 6. the spec


def test_spec_validate():
    ok = host.FlexureSpec(sigma=(1e-3, 0.0, 2e-3), w0=1.0, zeta=(0.3, 1.0, 2.0), knot_interval=0.1)
    assert ok.validate() is ok  # sigma 0: no flexure on that axis
    kc = host.FlexureSpec.from_correlation_time(1e-3, (1.0, 2.0, 4.0), 0.05)
    assert kc.zeta == (1.0, 1.0, 1.0) and np.allclose(kc.w0, 2.146 / np.array([1.0, 2.0, 4.0]))
    bad = [
        (dict(sigma=(-1e-3, 0, 0), w0=1.0, zeta=1.0, knot_interval=0.1), "sigma"),
        (dict(sigma=1e-3, w0=(1.0, 0.0, 1.0), zeta=1.0, knot_interval=0.1), "w0"),
        (dict(sigma=1e-3, w0=-1.0, zeta=1.0, knot_interval=0.1), "w0"),
        (dict(sigma=1e-3, w0=1.0, zeta=0.0, knot_interval=0.1), "zeta"),
        (dict(sigma=1e-3, w0=1.0, zeta=1.0, knot_interval=0.0), "knot_interval"),
        (dict(sigma=1e-3, w0=1.0, zeta=1.0, knot_interval=-0.1), "knot_interval"),
        (dict(sigma=float("nan"), w0=1.0, zeta=1.0, knot_interval=0.1), "sigma"),
        (dict(sigma=(1e-3, 1e-3), w0=1.0, zeta=1.0, knot_interval=0.1), "sigma"),
    ]
    for kwargs, field in bad:
        with pytest.raises(ValueError, match=f"flexure {field}:"):
            host.FlexureSpec(**kwargs).validate()
    for tau in (0.0, -1.0, (1.0, 0.0, 1.0)):
        with pytest.raises(ValueError, match="flexure tau:"):
            host.FlexureSpec.from_correlation_time(1e-3, tau, 0.1)
    with pytest.raises(ValueError, match="flexure knot_interval:"):
        host.FlexureSpec.from_correlation_time(1e-3, 1.0, 0.0).validate()
    with pytest.raises(ValueError, match="flexure knot_interval:"):
        host.flexure_model(ok, 0.03)  # 0.1 s is not a whole number of 0.03 s updates
    assert host.flexure_model(ok, DT)["knot_every"] == 8


# ------------------------------------------------------------------------------------------------
# 7. the 2.146 of Kain & Cloutier


def test_kain_cloutier_constant():
    x = brentq(lambda x: (1.0 + x) * math.exp(-x) - math.exp(-1.0), 1.0, 5.0, xtol=1e-15)
    print(f"\nroot of (1 + x) e^-x = 1/e: {x!r}")
    assert round(x, 3) == host.KAIN_CLOUTIER_BETA_TAU == 2.146
    # so the critically damped R(tau) is sigma^2 / e at tau = 2.146 / beta (to the rounding of
    # 2.146)
    spec = host.FlexureSpec.from_correlation_time(1.0, 3.0, 0.1)
    R, _ = host.autocovariance(spec, 3.0)
    assert abs(R[0] * math.e - (1.0 + 2.146) * math.exp(1.0 - 2.146)) < 1e-14
    assert abs(R[0] * math.e - 1.0) < 2e-4  # 1.3e-4: the rounding of 2.146 (root 2.14619)
    assert abs((1.0 + x) * math.exp(-x) * math.e - 1.0) < 1e-15
