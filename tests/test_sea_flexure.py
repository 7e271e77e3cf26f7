"""Sea-driven deck flexure (engine/physics/hull_flexure.py, kernels/sea_flexure.py): the quadrature
transfer against closed forms derived here by hand (a cosine load on a uniform free-free beam, and
its long-wave limit), the free ends and the balance, the kernel against the numpy sum and its own
central differences, the fleet's realised variance and spectrum against sigma^2 and |H|^2 S, and
the stiffness option's 1/EI."""

import math
from dataclasses import replace

import numpy as np
import pytest
import warp as wp

from fleetins.engine.physics import hull_flexure as hf
from fleetins.engine.physics import sea
from fleetins.kernels.sea_flexure import SeaFlexure, sea_flexure_at, sea_flexure_struct

wp.set_module_options({"enable_backward": False})

SIGMAS = 5.0  # statistical bounds: 5 standard errors
SEED = 0x5EED_F1E7_0000_0003
SHIPS = 256
G = 9.80665
RHO = 1025.0
ARCMIN = math.pi / (180.0 * 60.0)
SIGMA = 2.0 * ARCMIN  # rms flexure asked for
# the carrier of scenarios/carrier-transfer-alignment.toml in WMO sea state 5 (JONSWAP, Hs 3.25 m,
# Tp 9.7 s) met 45 deg off the port bow (head-quartering) at 15 kn; the slave 100 m forward
CARRIER = sea.ship_preset("frigate", length=330.0, beam=40.0, draft=11.0, gm=3.0)
HS, TP = sea.sea_state(5)
SPEC = sea.SeaSpec(
    spectrum="jonswap",
    hs=HS,
    tp=TP,
    relative_heading=math.radians(135.0),
    components=32,
    speed=15.0 * 1852.0 / 3600.0,
    ship=CARRIER,
)
X_MASTER, X_SLAVE = 0.0, 100.0


# ------------------------------------------------------------------------------------------------
# closed forms (independent of the code). The net load per unit rho g B kappa a is f(s) = e^{-ibs}
# - h + i b p s, h = sin q / q, p = 3 (sin q - q cos q) / q^3, q = b L / 2. With u = x + L/2 and e0
# = e^{i b L / 2}, the iterated integrals from the aft end (each zero there) are
#   of e^{-ibs}: I1 = (i/b)(e^{-ibx} - e0), I2 = (i/b)^2 (e^{-ibx} - e0) - (i/b) e0 u,
#                I3 = (i/b)^3 (e^{-ibx} - e0) - (i/b)^2 e0 u - (i/b) e0 u^2 / 2;
#   of 1: u, u^2/2, u^3/6; of s = u - L/2: u^2/2 - L u/2, u^3/6 - L u^2/4, u^4/24 - L u^3/12;
# so M(x) = I2 - h u^2/2 + i b p (u^3/6 - L u^2/4), Theta(x) = int M = I3 - h u^3/6 + i b p (u^4/24
# - L u^3/12), and int_{x_m}^{x_s} M dx = Theta(x_s) - Theta(x_m).


def closed_beam_integral(b, length, x_master, x_slave):
    b = np.asarray(b, dtype=float)
    q = 0.5 * b * length
    h = np.sin(q) / q
    p = 3.0 * (np.sin(q) - q * np.cos(q)) / q**3
    e0 = np.exp(0.5j * b * length)
    ib = 1j / b

    def theta(x):
        u = x + 0.5 * length
        i3 = ib**3 * (np.exp(-1j * b * x) - e0) - ib**2 * e0 * u - ib * e0 * u**2 / 2.0
        return i3 - h * u**3 / 6.0 + 1j * b * p * (u**4 / 24.0 - length * u**3 / 12.0)

    return theta(x_slave) - theta(x_master)


def closed_moment(b, length, x):
    q = 0.5 * b * length
    h = np.sin(q) / q
    p = 3.0 * (np.sin(q) - q * np.cos(q)) / q**3
    e0 = np.exp(0.5j * b * length)
    ib = 1j / b
    u = x + 0.5 * length
    i2 = ib**2 * (np.exp(-1j * b * x) - e0) - ib * e0 * u
    return i2 - h * u**2 / 2.0 + 1j * b * p * (u**3 / 6.0 - length * u**2 / 4.0)


def long_wave_limit(length, x_master, x_slave):
    """lim G / b^2 as b L -> 0: f = -(b^2 / 2)(s^2 - L^2 / 12) + O(b^3) (the rigid heave and pitch
    take the constant and linear parts), whose triple integral from the aft end is -(b^2 / 2)(u^5 /
    60 - L u^4 / 24 + L^2 u^3 / 36)."""

    def theta(x):
        u = x + 0.5 * length
        return -0.5 * (u**5 / 60.0 - length * u**4 / 24.0 + length**2 * u**3 / 36.0)

    return theta(x_slave) - theta(x_master)


CASES = [  # (L, x_master, x_slave): the carrier's aircraft, a frigate's weapon, a slave aft
    (330.0, 0.0, 100.0),
    (120.0, -20.0, 40.0),
    (120.0, 30.0, -50.0),
    (30.0, -15.0, 15.0),
]
BL = np.array([1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0])  # b L


# ------------------------------------------------------------------------------------------------
# 1. the transfer


@pytest.mark.parametrize("length, x_master, x_slave", CASES)
def test_transfer_matches_closed_form(length, x_master, x_slave):
    b = np.concatenate([BL, -BL]) / length
    g = hf.beam_integral(b, length, x_master, x_slave)
    ref = closed_beam_integral(b, length, x_master, x_slave)
    rel = np.abs(g - ref) / np.abs(ref)
    print(f"L {length} x {x_master}..{x_slave}: quadrature / closed form, rel {rel.max():.1e}")
    # rounding-limited: the phase b s (up to 1500 rad at bL 3000) rounds to ~1e-13 in both; the
    # realised waves have bL <= 600 (the Smith cut k T <= 20 at the presets)
    tol = np.where(np.concatenate([BL, BL]) <= 1000.0, 1e-11, 1e-10)
    assert np.all(rel < tol)
    # the slave on the other side of the master: the opposite rotation
    assert np.allclose(hf.beam_integral(b, length, x_slave, x_master), -g, rtol=1e-12, atol=0.0)
    # the spline table of |G|^2 the variance integral uses, between its points
    table = hf._TransferTable(sea.ship_preset("frigate", length=length), x_master, x_slave, 3.0)
    bb = np.linspace(0.0, 3.0, 5001)[1:] + 0.37 / length * hf.TABLE_STEP
    g2 = np.abs(hf.beam_integral(bb, length, x_master, x_slave)) ** 2
    err = np.abs(table(bb) - g2).max() / g2.max()
    print(f"  |G|^2 table: max error {err:.1e} of its peak")
    assert err < 1e-6


def test_head_seas_transfer():
    """H of a head sea (beta = 180 deg, omega_e = omega + k U > 0: b = -k) is rho g B e^{-kT} times
    the closed form; a following sea overtaken (omega_e < 0) mirrors b (sea.py's sign)."""
    ship = CARRIER
    omega = np.linspace(0.2, 3.0, 57)
    k = omega**2 / G
    h = hf.bending_transfer((omega, k, np.full_like(k, math.pi)), ship, 0.0, 100.0, speed=8.0)
    ref = (
        RHO * G * ship.beam * np.exp(-k * ship.draft) * closed_beam_integral(-k, 330.0, 0.0, 100.0)
    )
    assert np.abs(h - ref).max() < 1e-11 * np.abs(ref).max()
    # following sea at 8 m/s: omega_e = omega - k U < 0 above g / U = 1.23 rad/s
    hf_ = hf.bending_transfer((omega, k, np.zeros_like(k)), ship, 0.0, 100.0, speed=8.0)
    b = np.where(omega - k * 8.0 >= 0.0, k, -k)
    ref = RHO * G * ship.beam * np.exp(-k * ship.draft) * closed_beam_integral(b, 330.0, 0.0, 100.0)
    assert np.abs(hf_ - ref).max() < 1e-11 * np.abs(ref).max()
    # beam seas: the load is uniform along the hull, a pure heave: nothing bends
    hb = hf.bending_transfer((omega, k, np.full_like(k, 0.5 * math.pi)), ship, 0.0, 100.0)
    assert np.abs(hb).max() < 1e-12 * np.abs(h).max()


@pytest.mark.parametrize("length, x_master, x_slave", CASES[:2])
def test_long_wave_bends_nothing(length, x_master, x_slave):
    """b L -> 0: G = O(b^2) with Re G / b^2 -> the closed-form limit (error O((bL)^2)) and Im G =
    O(b^3): a long wave heaves and pitches the hull rigidly."""
    lim = long_wave_limit(length, x_master, x_slave)
    for bl in (3e-2, 1e-2, 3e-3, 1e-3):
        b = bl / length
        g = complex(hf.beam_integral(np.array([b]), length, x_master, x_slave)[0])
        rel_re = abs(g.real / b**2 - lim) / abs(lim)
        rel_im = abs(g.imag / b**2) / abs(lim)
        print(f"bL {bl:.0e}: |G| / (b^2 |lim|) - 1 = {rel_re:.1e}, Im / Re {rel_im:.1e}")
        assert rel_re < max(bl**2, 1e-6)
        assert rel_im < bl
    assert abs(hf.beam_integral(np.array([0.0]), length, x_master, x_slave)[0]) == 0.0


@pytest.mark.parametrize("length", [330.0, 120.0])
def test_free_ends_and_balance(length):
    """M(-L/2) = M(L/2) = 0 (free ends), the net load's force and moment zero, and M itself the
    closed form."""
    b = np.concatenate([BL, -BL]) / length
    x = np.linspace(-0.5 * length, 0.5 * length, 9)
    m = hf.bending_moment(b, length, x)
    ref = closed_moment(b[:, None], length, x[None, :])
    peak = np.abs(ref).max(axis=1)
    assert np.all(np.abs(m - ref).max(axis=1) < 1e-11 * peak)
    ends = np.abs(m[:, [0, -1]]).max(axis=1) / peak
    force, moment = hf.net_load(b, length)
    # scale: the load's magnitude integrated, |f| <= 3 over the length
    f_rel = np.abs(force).max() / (3.0 * length)
    m_rel = np.abs(moment).max() / (3.0 * length**2 / 4.0)
    print(
        f"L {length}: |M(+-L/2)| / max |M| {ends.max():.1e}, force {f_rel:.1e}, moment {m_rel:.1e}"
    )
    assert ends.max() < 1e-11
    assert f_rel < 1e-13 and m_rel < 1e-13


# ------------------------------------------------------------------------------------------------
# 2. the kernel


@wp.kernel
def sample_kernel(
    sf: SeaFlexure,
    times: wp.array(dtype=wp.float64),
    angle: wp.array2d(dtype=wp.vec3d),
    rate: wp.array2d(dtype=wp.vec3d),
    accel: wp.array2d(dtype=wp.vec3d),
):
    ship, i = wp.tid()
    s = sea_flexure_at(sf, wp.int32(ship), times[i])
    angle[ship, i] = s.angle
    rate[ship, i] = s.rate
    accel[ship, i] = s.accel


def run_kernel(values, times, ships, device):
    sf = sea_flexure_struct(values, device)
    shape = (ships, len(times))
    out = [wp.zeros(shape, dtype=wp.vec3d, device=device) for _ in range(3)]
    t = wp.array(np.asarray(times, dtype=np.float64), dtype=wp.float64, device=device)
    wp.launch(sample_kernel, dim=shape, inputs=[sf, t] + out, device=device)
    return [o.numpy() for o in out]


def fleet(spec, ships, **scale):
    ids = np.arange(ships)
    comp = sea.ship_components(spec, SEED, ids)
    phase = sea.phases(SEED, ids, spec.components)
    return hf.flexure_amplitudes(spec, comp, phase, X_MASTER, X_SLAVE, **scale)


def test_kernel_matches_numpy(device):
    amp, psi, omega = fleet(SPEC, 4, sigma=SIGMA)
    h = 1e-3
    t0 = np.linspace(0.0, 600.0, 41)
    times = np.concatenate([t0, t0 - h, t0 + h])
    angle, rate, accel = run_kernel((amp, psi, omega), times, 4, device)
    assert np.all(angle[..., [0, 2]] == 0.0) and np.all(rate[..., [0, 2]] == 0.0)
    assert np.all(accel[..., [0, 2]] == 0.0)
    a, r, c = (v[..., 1] for v in (angle, rate, accel))
    na, nr, nc = hf.realise(amp, psi, omega, times)
    scale = [(amp * omega**p).sum(axis=1, keepdims=True) for p in range(5)]
    errs = [np.abs(x - y) / s for x, y, s in zip((a, r, c), (na, nr, nc), scale)]
    print(f"{device}: kernel - numpy, of sum A Omega^p: {[f'{e.max():.1e}' for e in errs]}")
    assert max(e.max() for e in errs) < 1e-13
    n = len(t0)
    mid, lo, hi = slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n)
    d_rate = (a[:, hi] - a[:, lo]) / (2.0 * h)
    d_accel = (r[:, hi] - r[:, lo]) / (2.0 * h)
    # central difference: truncation h^2 / 6 sum A Omega^3 (rate) and sum A Omega^4 (accel), and
    # the rounding of the angle's sum, 1e-15 sum A / h
    bound_r = h * h / 6.0 * scale[3] + 1e-15 * scale[0] / h
    bound_c = h * h / 6.0 * scale[4] + 1e-15 * scale[1] / h
    er = np.abs(d_rate - r[:, mid]) / bound_r
    ec = np.abs(d_accel - c[:, mid]) / bound_c
    print(f"  central differences / their bound: rate {er.max():.2f}, accel {ec.max():.2f}")
    assert er.max() <= 1.0 and ec.max() <= 1.0
    # off: zero, and a struct with zero amplitudes is off
    off = run_kernel(None, t0, 1, device)
    assert all(np.all(v == 0.0) for v in off)
    assert int(sea_flexure_struct((0.0 * amp, psi, omega), device).on) == 0


# ------------------------------------------------------------------------------------------------
# 3. the fleet's statistics


@pytest.mark.parametrize("spreading", ["none", "cos2"])
def test_fleet_variance_is_sigma_squared(spreading):
    """Over 256 ships of 32 components each ship's realised variance sum A^2 / 2 has the fleet mean
    sigma^2 within 5 standard errors; the time-average of the realised angle^2 over 1800 s agrees
    with it."""
    spec = replace(SPEC, spreading=spreading)
    amp, psi, omega = fleet(spec, SHIPS, sigma=SIGMA)
    var = 0.5 * (amp**2).sum(axis=1)
    mean, se = var.mean(), var.std(ddof=1) / math.sqrt(SHIPS)
    t = np.arange(0.0, 1800.0, 0.25)
    ms = np.concatenate(
        [
            (hf.realise(amp[i : i + 32], psi[i : i + 32], omega[i : i + 32], t)[0] ** 2).mean(
                axis=1
            )
            for i in range(0, SHIPS, 32)
        ]
    )
    mt, set_ = ms.mean(), ms.std(ddof=1) / math.sqrt(SHIPS)
    print(
        f"{spreading}: fleet mean of sum A^2/2 / sigma^2 = {mean / SIGMA**2:.4f} +- "
        f"{se / SIGMA**2:.4f} (se); time-domain mean square {mt / SIGMA**2:.4f} +- "
        f"{set_ / SIGMA**2:.4f}; ship scatter {var.std() / SIGMA**2:.3f}"
    )
    assert abs(mean - SIGMA**2) < SIGMAS * se
    assert abs(mt - SIGMA**2) < SIGMAS * set_
    # the closed-form PSD integrates to the same variance (the encounter mapping's Jacobian)
    top = 2.0 * hf._top_frequency(spec, "realised")
    om = np.linspace(0.0, top + top**2 * spec.speed / G, 200_001)
    scale = SIGMA / math.sqrt(hf.flexure_variance_integral(spec, X_MASTER, X_SLAVE))
    psd = hf.flexure_psd(spec, X_MASTER, X_SLAVE, om, scale=scale) if spreading == "none" else None
    if psd is not None:
        v = float(np.sum(0.5 * (psd[1:] + psd[:-1]) * np.diff(om)))
        print(f"  int PSD dOmega / sigma^2 = {v / SIGMA**2:.6f}")
        assert abs(v / SIGMA**2 - 1.0) < 1e-4


def test_fleet_spectrum_is_h2_s():
    """Fleet-averaged Hann periodograms of the realised angle (256 ships, 1638.4 s at 0.2 s), power
    in bands of 0.05 rad/s where the closed-form encounter PSD |H|^2 S / |d omega_e / d omega|
    exceeds 20 % of its peak: within 5 standard errors (the ships' scatter) of the closed form's
    band integral."""
    amp, psi, omega = fleet(SPEC, SHIPS, sigma=SIGMA)
    dt, n = 0.2, 8192
    t = np.arange(n) * dt
    win = np.hanning(n)
    freq = 2.0 * math.pi * np.fft.rfftfreq(n, dt)  # rad/s
    d_omega = freq[1] - freq[0]
    per = []
    for i in range(0, SHIPS, 32):
        x = hf.realise(amp[i : i + 32], psi[i : i + 32], omega[i : i + 32], t)[0]
        spec_ = np.abs(np.fft.rfft(x * win, axis=1)) ** 2
        # one-sided PSD per rad/s: 2 dt |X|^2 / (sum w^2) / (2 pi)
        per.append(2.0 * dt * spec_ / (win**2).sum() / (2.0 * math.pi))
    per = np.concatenate(per)
    scale = SIGMA / math.sqrt(hf.flexure_variance_integral(SPEC, X_MASTER, X_SLAVE))
    fine = np.linspace(0.0, 3.0, 30_001)
    ref = hf.flexure_psd(SPEC, X_MASTER, X_SLAVE, fine, scale=scale)
    peak = fine[np.argmax(ref)]
    nb = round(0.05 / d_omega)  # FFT bins per band: band i is bins [i nb, (i + 1) nb)
    worst, checked = 0.0, 0
    for i in range(int(3.0 / (nb * d_omega))):
        lo, hi = (i * nb - 0.5) * d_omega, ((i + 1) * nb - 0.5) * d_omega  # the bins' own cells
        sel = (fine >= lo) & (fine <= hi)
        r = float(np.sum(0.5 * (ref[sel][1:] + ref[sel][:-1]) * np.diff(fine[sel])))
        if r < 0.2 * ref.max() * (hi - lo):
            continue
        band = per[:, i * nb : (i + 1) * nb].sum(axis=1) * d_omega
        m, se = band.mean(), band.std(ddof=1) / math.sqrt(SHIPS)
        worst = max(worst, abs(m - r) / se)
        checked += 1
        print(f"  {lo:.3f}-{hi:.3f} rad/s: periodogram / closed form {m / r:.3f} (se {se / r:.3f})")
    print(f"peak {peak:.3f} rad/s, {checked} bands, worst {worst:.2f} se")
    assert checked >= 6
    assert worst < SIGMAS


# ------------------------------------------------------------------------------------------------
# 4. the stiffness option


def test_stiffness_scales_as_inverse_ei():
    """EI given: no scaling, A = a |H| / EI. Doubling EI halves every amplitude (sigma ~ 1/EI); the
    fleet's variance is the variance integral / EI^2; sigma's scaling is the stiffness option at
    EI = sqrt(integral) / sigma."""
    ei = 1.2e14  # N m^2: an order of a large hull's girder (E 206 GPa, I ~ 600 m^4), not a ship's
    a1, p1, o1 = fleet(SPEC, SHIPS, stiffness=ei)
    a2, p2, o2 = fleet(SPEC, SHIPS, stiffness=2.0 * ei)
    assert np.allclose(a2, 0.5 * a1, rtol=1e-15, atol=0.0)
    assert np.array_equal(p1, p2) and np.array_equal(o1, o2)
    v = hf.flexure_variance_integral(SPEC, X_MASTER, X_SLAVE)
    var = 0.5 * (a1**2).sum(axis=1)
    mean, se = var.mean(), var.std(ddof=1) / math.sqrt(SHIPS)
    sig = math.sqrt(v) / ei
    rms2 = math.sqrt(0.5 * (a2**2).sum(axis=1).mean())
    print(
        f"EI {ei:.1e} N m^2: sigma = sqrt(integral) / EI = {sig / ARCMIN:.3f} arcmin, fleet rms "
        f"{math.sqrt(mean) / ARCMIN:.3f} arcmin; at 2 EI {rms2 / ARCMIN:.3f} arcmin"
    )
    assert abs(mean - v / ei**2) < SIGMAS * se
    a3, p3, _ = fleet(SPEC, SHIPS, sigma=sig)
    assert np.allclose(a3, a1, rtol=1e-12, atol=0.0) and np.array_equal(p3, p1)
    with pytest.raises(ValueError, match="exactly one"):
        fleet(SPEC, 2, sigma=SIGMA, stiffness=ei)
    with pytest.raises(ValueError, match="bends nothing"):
        fleet(replace(SPEC, hs=0.0), 2, sigma=SIGMA)
    with pytest.raises(ValueError, match="x_slave"):
        hf.bending_transfer((np.ones(1), np.ones(1), np.zeros(1)), CARRIER, 0.0, 200.0)
