"""Sea-driven deck flexure of transfer alignment, host side (numpy/scipy): the hull's quasi-static
vertical bending under the same wave components that move the ship (engine/physics/sea.py), as a
sum of sinusoids the kernels evaluate exactly (kernels/sea_flexure.py).

What is modelled
----------------
The hull is a uniform free-free beam of length L (the sea's `Ship`: length L, beam B, draft T),
x forward from midship (-L/2 aft end, +L/2 forward end), deflection v(x) up. Its load is the
Froude-Krylov pressure of each wave component taken at the draft, balanced by the buoyancy change
of the quasi-static heave and pitch the component causes; the beam's weight is taken uniform and
equal to its still-water buoyancy (a box hull), so still water bends nothing (a static bend is the
scenario's `static_flexure`). Only vertical bending, the deck's rotation about the body y axis
(starboard; a positive rotation turns the bow up, FRD axes), is modelled.

The wave along the hull (the sea module's realisation, read off `response_coefficients`)
--------------------------------------------------------------------------------------------
Component j of ship s has the wave frequency omega_j, wave number k_j = omega_j^2 / g (deep water),
direction beta_j (from the bow to where the waves travel, positive to starboard; 180 deg head
seas), encounter frequency omega_e = omega - k U cos(beta), Omega_j = |omega_e|, sign sigma_j =
sign(omega_e), amplitude a (the same for every component, `equal_energy_bins`) and phase phi_sj
(`sea.phases`, what the kernels read as sea_phase). The sea realises the elevation at midship as
a cos(Omega t + phi); at the hull's section x it is

    zeta(x, t) = a cos(Omega t + phi - sigma k_x x) = Re(a e^{i (Omega t + phi)} e^{-i b x}),
    k_x = k cos(beta),  b = sigma k_x

(a wave a cos(omega t - k.r + phi') met by a ship at speed U is a cos(omega_e t - k_x x + phi') at
its section x; for omega_e < 0 the sea mirrors the phase, phi = -phi'). This is the brief's form
cos(k cos(beta) x - omega_e t + phase) with phase = -phi (and sigma carried for omega_e < 0).
The sea's heave and pitch are exactly the least-squares straight line through kappa zeta(x, t) over
the length, kappa = e^{-k T} the Smith factor: heave (up) z = kappa H(q) a cos(Omega t + phi), pitch
(bow up) theta = sigma kappa k_x P(q) a sin(Omega t + phi), q = k_x L / 2, H(q) = sin q / q, P(q) =
3 (sin q - q cos q) / q^3 (sea.py: 12 / L^3 int x e^{-ibx} dx = -i b P(q), the mean is H(q)). So the
net upward load per unit length of component j, per unit wave amplitude, is

    w(x, t) = rho g B kappa Re(f(x) e^{i (Omega t + phi)}),  f(x) = e^{-i b x} - H(q) + i b P(q) x,

the Froude-Krylov load rho g B kappa zeta less the buoyancy rho g B (z + x theta) the hull loses
by rising z + x theta at x under the rigid heave and pitch (the brief's z - x theta with pitch
positive bow down); the same load the sea's heave and pitch operators balance, and like them not
averaged across the beam (k_y enters nothing). f is orthogonal to 1 and x over the
length: the net force and moment vanish, the hull in quasi-static equilibrium (inertia of the
heave and pitch accelerations left out, as the sea's operators leave it out).

Bending and the slave's relative rotation
-----------------------------------------
Shear V(x) = int_{-L/2}^x w, bending moment M(x) = int_{-L/2}^x (x - s) w(s) ds (M'' = w, sagging
positive: EI v'' = M); M(-L/2) = 0 by construction and M(L/2) = 0 because the net force and moment
vanish (free ends). The slave's section turns against the master's by

    Delta theta_y(t) = v'(x_slave) - v'(x_master) = (1 / EI) int_{x_master}^{x_slave} M(x) dx,

independent of the rigid-body convention. The ship's realised motion (the sea's channels) is read
as that of the master's section; the slave's section turns by Delta theta_y relative to it. Per
component, swapping the order of the integrals,

    int_{x_m}^{x_s} M dx = rho g B kappa a Re(G(b) e^{i (Omega t + phi)}),
    G(b) = int_{-L/2}^{L/2} f(s) K(s) ds,  K(s) = ((x_s - s)_+^2 - (x_m - s)_+^2) / 2,

and the transfer per 1/EI, `bending_transfer`, is H_j = rho g B kappa_j G(b_j) (N m^2 per metre
of wave amplitude; times 1/EI: rad per metre of wave amplitude): Delta theta_j(t) = (a / EI)
Re(H_j e^{i (Omega_j t + phi_j)}) = A_j cos(Omega_j t + psi_j), A_j = a |H_j| / EI, psi_j = phi_j +
arg H_j. K is a polynomial on [-L/2, min(x_m, x_s)] and on [min, max] (zero beyond), so G is
integrated by Gauss-Legendre (GAUSS_POINTS nodes per panel, panels of at most PANEL_PHASE rad of
the wave's phase b s: within 6e-13 of the closed form up to b L = 1000, rounding-limited by the
phase b s itself, tests/test_sea_flexure.py),
vectorised over ships and components (grouped by panel count). G(-b) = conj G(b). A wave long
against the hull (b L -> 0) only heaves and pitches it: G = O(b^2), no bending. Waves with k T >
SMITH_LIMIT (kappa^2 <= e^-40) are given H = 0 (not integrated), in the realisation and in the
variance integral alike.

Scale
-----
- sigma given (rad, the rms flexure angle in that sea): 1/EI is set so that the continuous-spectrum
  variance (`flexure_variance_integral`)

      V = (1 / EI)^2 int_0^omega_c int S(omega) D(theta) |H(omega, beta + theta)|^2 dtheta domega

  is sigma^2, S and D the sea spec's spectrum and spreading, omega_c the sea's cut-off (the band its
  components are drawn from, sea.py: a ship's realised variance sum_j A_j^2 / 2 then has the fleet
  expectation sigma^2 exactly, and the fleet mean converges to it as 1/sqrt(ships), as the sea's
  channels do). `upper="full"` integrates to SPECTRUM_EXTENT wp instead (as sea.channel_variance).
  |H|^2 depends on the direction only through b, so it is tabulated once on |b| in [0, b_max]
  (TABLE_STEP / L apart, a cubic spline of |G|^2: relative error ~1e-7) and integrated by the
  trapezoid on OMEGA_POINTS frequencies and DIRECTION_POINTS directions over the spreading's
  support.
- stiffness EI (N m^2) given: the physical flexure, A_j = a |H_j| / EI, no scaling (rho =
  RHO_SEAWATER, g = standard gravity).

The flexure spectrum (`flexure_psd`) is one-sided in the encounter frequency: S_theta(Omega) =
(1/EI)^2 sum over directions and over the wave frequencies omega met at Omega (one root for
cos(beta) U <= 0, up to three in following seas) of S(omega) |H|^2 / |d omega_e / d omega|.

Limitations (named)
-------------------
- Torsion (about x) and horizontal bending (about z) are not modelled: the sea flexure has only the
  y component.
- Quasi-static: springing and whipping (the hull girder's 2-node vertical mode, about 1 Hz for
  large hulls, 0.5 Hz for the largest) are not modelled; valid well below the first bending mode,
  where the wave frequencies of the sea states that bend a hull lie. Hydrodynamic (diffraction,
  radiation) loads and the hull's mass distribution are left out with the inertia.
- One wave spectrum: the sea module has a single JONSWAP or Pierson-Moskowitz spectrum per sea, no
  bimodal (swell plus wind sea) spectrum, so the flexure spectrum |H|^2 S has one peak; the
  double-peaked flexure spectra of mixed seas are not produced.
- The deflection's translation of the slave (v(x_s) - v(x_m) - (x_s - x_m) v'(x_m)) is not
  provided; only the angle, its rate and its acceleration.
- Positions: x_master and x_slave on the hull's centre line from midship (the slave at x_master +
  its lever arm forward), within [-L/2, L/2].
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from .constants import G0
from .sea import (
    SPECTRUM_EXTENT,
    SeaComponents,
    SeaSpec,
    Ship,
    _h,
    _p,
    _spreading_density,
    cutoff_frequency,
    spectrum,
    spreading_support,
)

RHO_SEAWATER = 1025.0  # kg/m^3, a conventional sea-water density (only the stiffness option)
GAUSS_POINTS = 8  # Gauss-Legendre nodes per panel
PANEL_PHASE = 2.0  # rad: a panel spans at most this much of the wave's phase b s
SMITH_LIMIT = 20.0  # k T beyond which a wave's load is dropped (kappa^2 = e^-40)
TABLE_STEP = 0.05  # spacing of the |G(b)|^2 table in b L
OMEGA_POINTS = 20_001
DIRECTION_POINTS = 361
_CHUNK = 1 << 20  # complex elements per quadrature block

_GL_X, _GL_W = np.polynomial.legendre.leggauss(GAUSS_POINTS)


def _positions(ship: Ship, x_master: float, x_slave: float) -> tuple[float, float]:
    half = 0.5 * ship.length
    out = []
    for name, x in (("x_master", x_master), ("x_slave", x_slave)):
        x = float(x)
        if not (math.isfinite(x) and abs(x) <= half * (1.0 + 1e-12)):
            raise ValueError(f"hull flexure {name}: {x} m must lie on the hull, within +-{half} m")
        out.append(min(max(x, -half), half))
    return out[0], out[1]


def _gauss(lo: float, hi: float, panels: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of `panels` equal Gauss-Legendre panels over [lo, hi]."""
    edges = np.linspace(lo, hi, panels + 1)
    mid, half = 0.5 * (edges[1:] + edges[:-1]), 0.5 * np.diff(edges)
    nodes = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    weights = (half[:, None] * _GL_W[None, :]).ravel()
    return nodes, weights


def _kernel(s, x_master: float, x_slave: float):
    """K(s) = ((x_s - s)_+^2 - (x_m - s)_+^2) / 2: int_{x_m}^{x_s} M dx = int f K ds."""
    s = np.asarray(s, dtype=np.float64)
    return 0.5 * (np.maximum(x_slave - s, 0.0) ** 2 - np.maximum(x_master - s, 0.0) ** 2)


def _levels(b, length: float) -> np.ndarray:
    """Panel-count level per wave: 2^level panels over the length, each <= PANEL_PHASE rad."""
    need = np.maximum(np.abs(b) * length / PANEL_PHASE, 1.0)
    return np.ceil(np.log2(need)).astype(np.int64)


def _integrate(b, length: float, pieces, weight) -> np.ndarray:
    """int f_b(s) weight(s) ds over the pieces [(lo, hi)] of the hull, f_b(s) = e^{-ibs} - H(q) +
    i b P(q) s (q = b L / 2), by Gauss-Legendre, vectorised over the waves b (any shape)."""
    b = np.asarray(b, dtype=np.float64)
    flat = b.reshape(-1)
    out = np.zeros(flat.shape, dtype=np.complex128)
    pieces = [(lo, hi) for lo, hi in pieces if hi > lo]
    if not pieces:
        return out.reshape(b.shape)
    level = _levels(flat, length)
    for lev in np.unique(level):
        total = 2 ** int(lev)
        parts = [_gauss(lo, hi, max(1, math.ceil(total * (hi - lo) / length))) for lo, hi in pieces]
        s = np.concatenate([p[0] for p in parts])
        ws = np.concatenate([p[1] for p in parts]) * weight(s)
        m0, m1 = ws.sum(), (ws * s).sum()  # the fit's parts, exact for these polynomials
        rows = np.flatnonzero(level == lev)
        step = max(1, _CHUNK // len(s))
        for i in range(0, len(rows), step):
            r = rows[i : i + step]
            bb = flat[r]
            q = 0.5 * bb * length
            arg = bb[:, None] * s[None, :]
            wave = np.cos(arg) @ ws - 1j * (np.sin(arg) @ ws)
            out[r] = wave - _h(q) * m0 + 1j * bb * _p(q) * m1
    return out.reshape(b.shape)


def beam_integral(b, length: float, x_master: float, x_slave: float) -> np.ndarray:
    """G(b) = int_{x_m}^{x_s} M dx per unit (rho g B kappa a), M the bending moment of the net load
    f_b (module docstring): complex, the shape of b."""
    half = 0.5 * length
    lo, hi = min(x_master, x_slave), max(x_master, x_slave)
    return _integrate(b, length, [(-half, lo), (lo, hi)], lambda s: _kernel(s, x_master, x_slave))


def bending_moment(b, length: float, x) -> np.ndarray:
    """M(x) = int_{-L/2}^x (x - s) f_b(s) ds per unit (rho g B kappa a): complex, shape b.shape +
    x.shape (M(-L/2) = 0 by construction, M(L/2) = 0 by the balance)."""
    b = np.asarray(b, dtype=np.float64)
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    out = np.stack(
        [_integrate(b, length, [(-0.5 * length, xi)], lambda s, xi=xi: xi - s) for xi in x],
        axis=-1,
    )
    return out


def net_load(b, length: float) -> tuple[np.ndarray, np.ndarray]:
    """(int f_b ds, int s f_b ds) over the hull per unit (rho g B kappa a): the net force and the
    moment about midship of the load, both zero (quasi-static balance)."""
    half = 0.5 * length
    force = _integrate(b, length, [(-half, half)], np.ones_like)
    moment = _integrate(b, length, [(-half, half)], lambda s: s)
    return force, moment


def _waves(waves, speed: float):
    """(k, b = sigma k cos(beta)) of SeaComponents or an (omega, k, beta) triple."""
    if isinstance(waves, SeaComponents):
        omega = np.asarray(waves.omega, dtype=np.float64)
        k = omega**2 / G0
        beta = np.asarray(waves.direction, dtype=np.float64)
    else:
        omega, k, beta = (np.asarray(v, dtype=np.float64) for v in waves)
    omega_e = omega - k * speed * np.cos(beta)
    sigma = np.where(omega_e >= 0.0, 1.0, -1.0)  # the sea's mirror sign (response_coefficients)
    return np.broadcast_arrays(k, sigma * k * np.cos(beta))


def bending_transfer(
    waves, ship: Ship, x_master: float, x_slave: float, speed: float = 0.0
) -> np.ndarray:
    """H = rho g B kappa G(b) per (ship, component) (or any shape): the slave's rotation about y
    against the master's, per metre of wave amplitude and per 1/EI (N m^2 per m), in the sea's
    convention Delta theta = (a / EI) Re(H e^{i (Omega t + phi)}). `waves`: SeaComponents (k =
    omega^2 / g, beta its directions) or a triple (omega, k, beta); `speed` (m/s) sets the sign
    sigma of the encounter frequency (the sea spec's speed). Waves with k T > SMITH_LIMIT: 0."""
    xm, xs = _positions(ship, x_master, x_slave)
    k, b = _waves(waves, float(speed))
    keep = k * ship.draft <= SMITH_LIMIT
    out = np.zeros(k.shape, dtype=np.complex128)
    g = beam_integral(b[keep], ship.length, xm, xs)
    out[keep] = RHO_SEAWATER * G0 * ship.beam * np.exp(-k[keep] * ship.draft) * g
    return out


def _top_frequency(spec: SeaSpec, upper: str) -> float:
    if upper == "realised":
        top = cutoff_frequency(spec.spectrum, spec.tp, spec.gamma)
    elif upper == "full":
        top = SPECTRUM_EXTENT * 2.0 * math.pi / spec.tp
    else:
        raise ValueError(f"hull flexure upper: 'realised' or 'full', got {upper!r}")
    return min(top, math.sqrt(G0 * SMITH_LIMIT / spec.ship.draft))


def _directions(spec: SeaSpec) -> tuple[np.ndarray, np.ndarray]:
    """Direction offsets theta and their trapezoidal weights of D (summing to 1)."""
    if spec.spreading == "none":
        return np.zeros(1), np.ones(1)
    lo, hi = spreading_support(spec.spreading)
    theta = np.linspace(lo, hi, DIRECTION_POINTS)
    d = _spreading_density(spec.spreading, theta, spec.spreading_s)
    w = d * np.gradient(theta)
    w[0] *= 0.5  # trapezoid: half weights at the ends (np.gradient's end spacing is one step)
    w[-1] *= 0.5
    return theta, w / w.sum()


class _TransferTable:
    """|G(b)|^2 on |b| in [0, b_max], a cubic spline (TABLE_STEP / L apart)."""

    def __init__(self, ship: Ship, x_master: float, x_slave: float, b_max: float):
        n = max(16, math.ceil(b_max * ship.length / TABLE_STEP) + 1)
        b = np.linspace(0.0, max(b_max, 1e-9), n)
        self.spline = CubicSpline(b, np.abs(beam_integral(b, ship.length, x_master, x_slave)) ** 2)

    def __call__(self, b):
        return self.spline(np.abs(b))


def flexure_variance_integral(
    spec: SeaSpec, x_master: float, x_slave: float, upper: str = "realised"
) -> float:
    """int int S(omega) D(theta) |H(omega, beta + theta)|^2 dtheta domega per (1/EI)^2 (rad^2 (N
    m^2)^2): the continuous-spectrum variance of the flexure angle at EI = 1 N m^2, to the sea's
    cut-off omega_c (`upper="realised"`, what the components are drawn from) or to
    SPECTRUM_EXTENT wp (`"full"`); module docstring."""
    ship = spec.ship
    xm, xs = _positions(ship, x_master, x_slave)
    if spec.hs <= 0.0:
        return 0.0
    top = _top_frequency(spec, upper)
    w = np.linspace(0.0, top, OMEGA_POINTS)
    k = w**2 / G0
    weight = spectrum(spec.spectrum, w, spec.hs, spec.tp, spec.gamma)
    weight = weight * (RHO_SEAWATER * G0 * ship.beam) ** 2 * np.exp(-2.0 * k * ship.draft)
    theta, dw = _directions(spec)
    cos = np.cos(spec.relative_heading + theta)
    table = _TransferTable(ship, xm, xs, float(k[-1] * np.abs(cos).max()))
    dx = np.diff(w)
    total = 0.0
    for c, wt in zip(cos, dw):
        y = weight * table(k * c)
        total += wt * float(np.sum(0.5 * (y[1:] + y[:-1]) * dx))
    return total


def _scale(spec: SeaSpec, x_master: float, x_slave: float, sigma, stiffness) -> float:
    """1/EI: from sigma (the variance integral) or from the stiffness."""
    if (sigma is None) == (stiffness is None):
        raise ValueError("hull flexure: give exactly one of sigma (rad) and stiffness (N m^2)")
    if stiffness is not None:
        stiffness = float(stiffness)
        if not (math.isfinite(stiffness) and stiffness > 0.0):
            raise ValueError(f"hull flexure stiffness: must be > 0 N m^2, got {stiffness}")
        return 1.0 / stiffness
    sigma = float(sigma)
    if not (math.isfinite(sigma) and sigma >= 0.0):
        raise ValueError(f"hull flexure sigma: must be >= 0 rad, got {sigma}")
    if sigma == 0.0:
        return 0.0
    v = flexure_variance_integral(spec, x_master, x_slave)
    if not v > 0.0:
        raise ValueError(
            "hull flexure sigma: this sea bends nothing between the master and the slave (calm "
            "sea, beam seas, or the two at one section), so no stiffness gives the rms asked for"
        )
    return sigma / math.sqrt(v)


def flexure_amplitudes(
    spec: SeaSpec,
    comp: SeaComponents,
    phase,
    x_master: float,
    x_slave: float,
    sigma: float | None = None,
    stiffness: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, psi, Omega), each [ship, comp]: the flexure angle about y of each ship is sum_j A_j
    cos(Omega_j t + psi_j), with the ships' own wave components (`sea.ship_components`, Omega
    their encounter frequencies, the kernels' sea_omega) and phases (`sea.phases`, the kernels'
    sea_phase). A = a |H| / EI, psi = phi + arg H (mod 2 pi); 1/EI from `sigma` (rad, the rms in
    this sea: the continuous variance integral made sigma^2) or `stiffness` EI (N m^2)."""
    scale = _scale(spec, x_master, x_slave, sigma, stiffness)
    h = bending_transfer(comp, spec.ship, x_master, x_slave, spec.speed)
    amp = scale * comp.wave_amplitude * np.abs(h)
    psi = np.mod(np.asarray(phase, dtype=np.float64) + np.angle(h), 2.0 * math.pi)
    omega = np.array(comp.encounter, dtype=np.float64)
    amp, psi, omega = np.broadcast_arrays(amp, psi, omega)
    return tuple(np.ascontiguousarray(v, dtype=np.float64) for v in (amp, psi, omega))


def _wave_roots(big_omega, c):
    """[(omega, |d omega_e / d omega|)] of the wave frequencies met at the encounter frequency
    Omega (|omega - c omega^2| = Omega, c = U cos(beta) / g); nan where a root does not exist."""
    om = np.asarray(big_omega, dtype=np.float64)
    r1 = np.sqrt(np.maximum(1.0 - 4.0 * c * om, 0.0))
    ok1 = 1.0 - 4.0 * c * om >= 0.0
    roots = [(np.where(ok1, 2.0 * om / (1.0 + r1), np.nan), r1)]
    if c > 0.0:
        roots.append((np.where(ok1, (1.0 + r1) / (2.0 * c), np.nan), r1))
        r3 = np.sqrt(1.0 + 4.0 * c * om)
        roots.append(((1.0 + r3) / (2.0 * c), r3))
    return roots


def flexure_psd(
    spec: SeaSpec,
    x_master: float,
    x_slave: float,
    omega,
    scale: float = 1.0,
    encounter: bool = True,
    upper: str = "realised",
) -> np.ndarray:
    """One-sided PSD of the flexure angle (rad^2 per rad/s), scale^2 sum_directions D dtheta
    sum_roots S(omega) |H|^2 / |d omega_e / d omega| at the encounter frequencies `omega` (or
    S |H|^2 at wave frequencies, encounter=False); scale = 1/EI. Long-crested: H by quadrature at
    every point; spread: the |G|^2 table. Zero above the cut-off (`upper`, as the variance)."""
    ship = spec.ship
    xm, xs = _positions(ship, x_master, x_slave)
    om = np.asarray(omega, dtype=np.float64)
    top = _top_frequency(spec, upper)
    theta, dw = _directions(spec)
    table = None
    if spec.spreading != "none":
        table = _TransferTable(ship, xm, xs, top**2 / G0)
    out = np.zeros(om.shape)
    for th, wt in zip(theta, dw):
        beta = spec.relative_heading + th
        c = spec.speed * math.cos(beta) / G0 if encounter else 0.0
        for w, jac in _wave_roots(om, c):
            ok = np.isfinite(w) & (w > 0.0) & (w <= top) & (jac > 0.0)
            wk = w[ok]
            k = wk**2 / G0
            if table is None:
                h2 = np.abs(bending_transfer((wk, k, np.full_like(wk, beta)), ship, xm, xs)) ** 2
            else:
                h2 = (RHO_SEAWATER * G0 * ship.beam) ** 2 * np.exp(-2.0 * k * ship.draft)
                h2 = h2 * table(k * math.cos(beta))
            s = spectrum(spec.spectrum, wk, spec.hs, spec.tp, spec.gamma)
            out[ok] += wt * s * h2 / jac[ok]
    return scale**2 * out


def realise(amp, phase, omega, t):
    """Angle, rate and angular acceleration of sum_j A_j cos(Omega_j t + psi_j): arrays [...,
    len(t)] for A, psi, Omega [..., comp] (the kernel's sea_flexure_at, in numpy)."""
    amp, phase, omega = (np.asarray(v, dtype=np.float64)[..., None] for v in (amp, phase, omega))
    t = np.asarray(t, dtype=np.float64)
    arg = omega * t + phase
    c, s = np.cos(arg), np.sin(arg)
    angle = (amp * c).sum(axis=-2)
    rate = -(amp * omega * s).sum(axis=-2)
    accel = -(amp * omega**2 * c).sum(axis=-2)
    return angle, rate, accel
