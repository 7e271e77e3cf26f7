"""Irregular seas and a ship's response to them, host side (numpy): spectra, sea-state codes,
response amplitude operators (RAOs), and the sum of sinusoids a ship's motion is realised as.

Conventions
-----------
- Wave frequency omega (rad/s) in deep water, wave number k = omega^2 / g (g = standard gravity).
- Relative heading beta: the angle from the ship's bow to the direction the waves travel *towards*,
  positive to
  starboard: beta = 0 following seas, 90 deg waves travelling to starboard (a sea on the port beam),
  180 deg head seas (the convention of Fossen, Handbook of Marine Craft Hydrodynamics and Motion
  Control, 2011, ch. 8).
- Encounter frequency (Fossen 2011, ch. 8; Lloyd, Seakeeping: Ship Behaviour in Rough Weather,
  1989):
  omega_e = omega - omega^2 U cos(beta) / g, U the ship's speed. A component met with omega_e < 0 (a
  following sea overtaken by the ship) is the same sinusoid at |omega_e| with its phase mirrored,
  which the formulas below carry by the sign sigma = sign(omega_e).
- Wave elevation at the ship's reference point, component j of ship s: zeta_sj(t) = a cos(Omega_sj
  t + phi_sj), Omega_sj = |omega_e| at the ship's drawn frequency omega_sj and direction, phi_sj
  uniform in [0, 2 pi) from the counter RNG (domain DOMAIN_SEA_PHASE; "Each ship's own sea" below).
  One phase per (ship, wave component): the six degrees of freedom respond coherently to the same
  waves.
- The motion channels are those of the scenario's [oscillation]: roll, pitch, yaw (rad; FRD body
  axes, roll
  positive starboard down, pitch bow up, yaw bow to starboard) and surge, sway, heave (m; forward,
  starboard, down).

Spectra (single-sided, in omega)
--------------------------------
- "pierson-moskowitz": the two-parameter ITTC / Bretschneider form in (Hs, Tp), DNV-RP-C205 (2010)
  sec. 3.5.5:
  S(w) = 5/16 Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4), wp = 2 pi / Tp; its zeroth moment is Hs^2 / 16
  exactly.
- "jonswap": DNV-RP-C205 (2010) sec. 3.5.5, S_J(w) = A S_PM(w) gamma^exp(-(w - wp)^2 / (2 sigma^2
  wp^2)), sigma
  0.07 below wp and 0.09 above, gamma 3.3 by default (Hasselmann et al. 1973, the mean JONSWAP
  value). A is computed numerically so that 4 sqrt(m0) = Hs exactly (DNV's A = 1 - 0.287 ln gamma is
  within 1 % of it).

A sea steeper than DNV-RP-C205's limiting average steepness (`steepness_limit`) is refused: it would
break.

Directional spreading (optional): "cos2", D(theta) = 2/pi cos^2(theta) for |theta| < pi/2 (ITTC; the
cos^n spreading of DNV-RP-C205 sec. 3.5.8 with n = 2); "cos-2s", D(theta) proportional to
cos^(2s)(theta / 2) (Longuet-Higgins et al. 1963), s given; theta the offset from beta.

Each ship's own sea (a random-frequency scheme)
-----------------------------------------------
The realised spectrum is S below the cut-off omega_c above which S holds TAIL_FRACTION = 1e-4 of its
energy (of the energy to 50 wp on a fine grid, beyond which PM has 1.25 (1/50)^4 = 2e-7 of m0; PM:
omega_c = (1.25e4)^(1/4) wp = 10.6 wp, JONSWAP at gamma 3.3: 9.5 wp). It is cut into N =
`components` bins of equal energy M / N, M = (1 - 1e-4) m0, and component j of ship s has
- its frequency omega_sj = F^-1((j + u_sj) / N), F the fraction of M below omega: drawn within bin j
  with the density N S(omega) / M there;
- in a spread sea its direction beta + theta_sj, theta_sj = D^-1((pi_s(j) + v_sj) / N), D the
  spreading's CDF and pi_s a random permutation of the N direction strata (the order of N uniform
  keys w_sj): every stratum once per ship, paired with the frequency bins as a Latin hypercube;
- the amplitude a = sqrt(2 M / N), the same for every component, and the phase phi_sj;
u, v, w, phi uniform from the ship's own stream. Unbiased: over random phases, a channel with the
operator R(omega, theta) has the variance V_s = sum_j a^2 / 2 |R(omega_sj, beta + theta_sj)|^2. Over
ships omega_sj has the density N S / M on bin j, and theta_sj, independent of it, lies in stratum k
with probability 1/N for every k (pi_s(j) is uniform over the strata) with the density N D there,
i.e. it has the density D over all directions. So
    E V_s = sum_j (M / N) int_bin j (N S / M) int D |R|^2 dtheta domega
          = int_0^omega_c int S(omega) D(theta) |R(omega, beta + theta)|^2 dtheta domega,
the continuous spectrum-times-RAO integral short of the tail above omega_c, at any N, long-crested
(D a point mass) or spread, for all six channels at once (one draw drives them all); the fleet mean
of V_s converges to it as 1/sqrt(ships). The tail costs a channel at most 1e-4 m0 max |R|^2 above
omega_c (|R| <= 1 for heave, surge and sway; the presets at codes 2-8 have |R|^2 < 3e-3 at omega_c,
the Smith factor exp(-2 k T)). Both draws are stratified, so each ship stays near the integral: with
256 ships of 32 components, 4 standard errors of the fleet mean are 0.2-0.4 % of pitch, yaw and
heave and 0.6-1.6 % of roll in a long-crested sea, 8-10 % of roll in a spread sea, where it scatters
most (tests/test_sea.py). (The alternative with a uniform draw in a bin of width dw and a^2 / 2 =
S(omega) dw is unbiased too, but lets the amplitudes vary with the draw.) Before, every ship had
the same frequencies (the bins' energy centroids) and directions (a fixed lattice), and the sum's
quadrature error was a bias of the whole fleet: roll +5.9 % in cruise-sea-state-5's sea, -11.5 % in
a PM following-quartering sea, 0.37 of the integral in a near-head cos2 sea.

Draws (engine/physics/philox.py): domain DOMAIN_SEA_PHASE (6), draw j = component j, counted by the
global ship id: step 0 the phase phi_sj (the numbers of before), step 1 u_sj and v_sj (the draw's
two uniforms), step 2 w_sj; no other draw uses domain 6. `phases = "fleet"` gives every ship the
whole sea of ship 0, its frequencies, directions and phases (one trajectory, so the truth can be
shared): such a fleet samples one sea, and its variances are that ship's, not the integral.

Scenario validation checks the sea against `envelope`: per component the fastest encounter frequency
and the largest response of each channel that any ship's draw can take (`components` is the same
function, by the name validation calls).

Sea-state codes
---------------
WMO sea-state code (WMO code table 3700, WMO-No. 306 Manual on Codes) gives Hs ranges: 0 calm glassy
0 m, 1 calm rippled 0-0.1, 2 smooth 0.1-0.5, 3 slight 0.5-1.25, 4 moderate 1.25-2.5, 5 rough 2.5-4,
6 very rough 4-6, 7 high 6-9, 8 very high 9-14. A code is read as Hs = the middle of its range
(codes 1-8), and for codes 2-8 the "most probable" modal period Tp of the open-ocean North Atlantic
sea-state table (Bales, Lee & Voelker 1981, "Standardized wave and wind environments for NATO
operational areas", DTNSRDC/SPD-0919-01, the table NATO STANAG 4194 uses; Hs
0.3/0.88/1.88/3.25/5.0/7.5/11.5 m with Tp 7.5/7.5/8.8/9.7/12.4/15.0/16.4 s for codes 2-8, its Hs the
same range middles). Code 1 (ripples, no period in that table) takes the fully developed Pierson-
Moskowitz relation Hs = 0.21 U^2 / g, wp = 0.877 g / U (U the wind speed at 19.5 m; Pierson &
Moskowitz 1964), i.e. Tp = 2 pi / 0.877 sqrt(Hs / (0.21 g)) = 1.12 s at 0.05 m; code 0 is a calm sea
(no motion).

Ship response (RAOs)
--------------------
A wall-sided box-shaped hull of length L, beam B and draft T in a long-crested wave, the
quasi-static (Froude- Krylov) limit of Jensen, Mansour & Olsen (2004), "Estimation of ship motions
using closed-form expressions", Ocean Engineering 31, 61-85: the hull follows the wave surface
averaged over its waterplane, the pressure taken at the draft (Smith factor kappa = exp(-k T)). With
k_x = k cos(beta), k_y = k sin(beta), q = k_x L / 2, H(q) = sin(q) / q (mean of the wave over the
length) and P(q) = 3 (sin q - q cos q) / q^3 (the least-squares slope of the wave over the length,
over its long-wave value; H(0) = P(0) = 1):
- heave (down):  -kappa H(q) a cos(Omega t + phi)
- pitch:          sigma kappa k_x P(q) a sin(Omega t + phi)
- surge, sway:    sigma kappa H(q) cos(beta) a sin(...), sigma kappa H(q) sin(beta) a sin(...)
                  (the water-particle displacement of the wave, a sin along its travel, averaged
                  over the length; a body small against the wavelength follows the particles)
- yaw:           -kappa k_x P(q) sin(beta) a cos(Omega t + phi) (the same length fit applied to the
                  sway displacement along the hull)
- roll: one-degree-of-freedom damped oscillator driven by the transverse wave slope (Lloyd 1989,
  ch. 10; Fossen 2011, sec. 8.2), phi'' + 2 zeta w_n phi' + w_n^2 phi = w_n^2 phi_w, phi_w = -sigma
  kappa k_y P(k_y B/2) a sin(Omega t + phi) the static heel on the wave slope (effective wave-slope
  coefficient 1), so H_roll(Omega) = w_n^2 / (w_n^2 - Omega^2 + 2 i zeta w_n Omega), w_n = 2 pi /
  roll_period.
Heave and pitch carry no resonance here: their natural periods (about 5-6 s for a 120 m hull) lie
below the wave periods of the sea states that move a ship, where heave and pitch follow the
quasi-static operators.

Ship presets (generic hulls of the stated size; not a particular ship):
- "frigate": L 120 m, B 14 m, T 4.5 m, GM 1.2 m (L/B 8.6 and B/T 3.1, the proportions of frigates of
  this length);
- "small":   L 30 m,  B 7 m,  T 2.2 m, GM 0.9 m (a patrol-boat/work-boat hull).
Natural roll period by the IMO 2008 Intact Stability Code, Part A 2.3.4 (weather criterion):
T_r = 2 C B / sqrt(GM), C = 0.373 + 0.023 B/T - 0.043 L/100 (frigate 10.04 s, small ship 6.39 s).
Roll damping ratio zeta = 0.1 for both: a chosen typical value for a hull with bilge keels and no
active stabilisation (equivalent linear damping ratios of 0.05 to 0.15 are the usual range; Himeno
1981, "Prediction of ship roll damping - state of the art", Univ. of Michigan report 239).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import philox
from .constants import G0

CHANNELS = ("roll", "pitch", "yaw", "surge", "sway", "heave")
SPECTRA = ("jonswap", "pierson-moskowitz")
SPREADINGS = ("none", "cos2", "cos-2s")
DEFAULT_COMPONENTS = 32
DEFAULT_GAMMA = 3.3
SPECTRUM_EXTENT = 50.0  # the spectrum is integrated to this multiple of the peak frequency
GRID_POINTS = 200_001
TAIL_FRACTION = 1e-4  # of the spectrum's energy, above omega_c: not realised
# Counter steps of DOMAIN_SEA_PHASE (draw j = component j): step 0 the phase (`phases`), step 1 the
# frequency within bin j and the direction within its stratum, step 2 the key that orders the
# direction strata (`ship_components`)
STEP_PHASE, STEP_FREQUENCY_DIRECTION, STEP_DIRECTION_ORDER = 0, 1, 2
ENVELOPE_POINTS = 8193  # frequency grid of the bounds (`envelope`) over [0, omega_c]
ENVELOPE_DIRECTIONS = 181  # direction grid of the bounds over the spreading's support

# WMO code 3700 Hs ranges (m)
WMO_HS_RANGE = {
    0: (0.0, 0.0),
    1: (0.0, 0.1),
    2: (0.1, 0.5),
    3: (0.5, 1.25),
    4: (1.25, 2.5),
    5: (2.5, 4.0),
    6: (4.0, 6.0),
    7: (6.0, 9.0),
    8: (9.0, 14.0),
}
# most probable modal periods (s) of the NATO open-ocean North Atlantic table (Bales, Lee & Voelker
# 1981), codes 2-8
MODAL_PERIOD = {2: 7.5, 3: 7.5, 4: 8.8, 5: 9.7, 6: 12.4, 7: 15.0, 8: 16.4}


@dataclass(frozen=True)
class Ship:
    length: float  # m
    beam: float  # m
    draft: float  # m
    gm: float  # m, metacentric height
    roll_damping: float  # damping ratio zeta
    roll_period: float  # s, natural roll period


def imo_roll_period(length: float, beam: float, draft: float, gm: float) -> float:
    """IMO 2008 IS Code Part A 2.3.4: T_r = 2 C B / sqrt(GM), C = 0.373 + 0.023 B/d - 0.043
    L/100."""
    c = 0.373 + 0.023 * beam / draft - 0.043 * length / 100.0
    return 2.0 * c * beam / math.sqrt(gm)


SHIP_DIMENSIONS = {  # L, B, T, GM (m), roll damping ratio (see the module docstring)
    "frigate": (120.0, 14.0, 4.5, 1.2, 0.1),
    "small": (30.0, 7.0, 2.2, 0.9, 0.1),
}
SHIPS = tuple(SHIP_DIMENSIONS)


def ship_preset(name: str, **overrides) -> Ship:
    """The preset hull with any of length, beam, draft, gm, roll_damping, roll_period replaced; the
    roll period follows the IMO formula from the (overridden) dimensions unless given."""
    length, beam, draft, gm, zeta = SHIP_DIMENSIONS[name]
    d = {"length": length, "beam": beam, "draft": draft, "gm": gm, "roll_damping": zeta}
    d.update({k: v for k, v in overrides.items() if v is not None and k != "roll_period"})
    period = overrides.get("roll_period")
    if period is None:
        period = imo_roll_period(d["length"], d["beam"], d["draft"], d["gm"])
    return Ship(roll_period=period, **d)


def sea_state(code: int) -> tuple[float, float]:
    """(Hs, Tp) of a WMO sea-state code 0-8 (read as the module docstring says)."""
    lo, hi = WMO_HS_RANGE[code]
    hs = 0.5 * (lo + hi)
    if code == 0:
        return 0.0, MODAL_PERIOD[2]  # no waves; the period is irrelevant
    if code == 1:
        u = math.sqrt(hs * G0 / 0.21)
        return hs, 2.0 * math.pi * u / (0.877 * G0)
    return hs, MODAL_PERIOD[code]


def steepness_limit(tp: float) -> float:
    """Largest average steepness S_p = 2 pi Hs / (g Tp^2) of a sea, DNV-RP-C205 (2010) sec. 3.5.5
    (limiting steepness of a wind sea): 1/15 for Tp <= 8 s, 1/25 for Tp >= 15 s, linear in
    between."""
    if tp <= 8.0:
        return 1.0 / 15.0
    if tp >= 15.0:
        return 1.0 / 25.0
    return 1.0 / 15.0 + (tp - 8.0) / 7.0 * (1.0 / 25.0 - 1.0 / 15.0)


def steepness(hs: float, tp: float) -> float:
    return 2.0 * math.pi * hs / (G0 * tp * tp)


def pierson_moskowitz(omega, hs: float, tp: float):
    w = np.asarray(omega, dtype=np.float64)
    wp = 2.0 * math.pi / tp
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = 5.0 / 16.0 * hs**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (wp / w) ** 4)
    return np.where(w > 0.0, s, 0.0)


def _jonswap_shape(omega, tp: float, gamma: float):
    w = np.asarray(omega, dtype=np.float64)
    wp = 2.0 * math.pi / tp
    sigma = np.where(w <= wp, 0.07, 0.09)
    return gamma ** np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))


@functools.lru_cache(maxsize=64)
def jonswap_normalisation(tp: float, gamma: float) -> float:
    """A such that the JONSWAP m0 is Hs^2 / 16 (on the grid the bins use)."""
    w = _grid(tp)
    base = pierson_moskowitz(w, 1.0, tp)
    return _trapezoid(base, w) / _trapezoid(base * _jonswap_shape(w, tp, gamma), w)


def jonswap(omega, hs: float, tp: float, gamma: float = DEFAULT_GAMMA):
    return (
        jonswap_normalisation(tp, gamma)
        * pierson_moskowitz(omega, hs, tp)
        * _jonswap_shape(omega, tp, gamma)
    )


def spectrum(name: str, omega, hs: float, tp: float, gamma: float = DEFAULT_GAMMA):
    if name == "jonswap":
        return jonswap(omega, hs, tp, gamma)
    if name == "pierson-moskowitz":
        return pierson_moskowitz(omega, hs, tp)
    raise ValueError(f"unknown spectrum {name!r}")


def _grid(tp: float) -> np.ndarray:
    wp = 2.0 * math.pi / tp
    return np.linspace(0.0, SPECTRUM_EXTENT * wp, GRID_POINTS)


def _trapezoid(y, x) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


@functools.lru_cache(maxsize=64)
def _frequency_table(name: str, tp: float, gamma: float):
    """(grid, cumulative energy of the unit-Hs spectrum on it, the energy to the cut-off omega_c):
    the inverse-CDF table the frequency draws and the bins read."""
    w = _grid(tp)
    s = spectrum(name, w, 1.0, tp, gamma)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(w))])
    kept = (1.0 - TAIL_FRACTION) * cum[-1]
    top = int(np.searchsorted(cum, kept)) + 1  # the grid up to the first point past omega_c
    w, cum = w[:top].copy(), cum[:top].copy()
    w.flags.writeable = cum.flags.writeable = False
    return w, cum, kept


def frequency_quantile(name: str, tp: float, p, gamma: float = DEFAULT_GAMMA):
    """omega at which the spectrum below omega_c holds the fraction p of its energy (p in [0, 1];
    p = 1 gives omega_c): the exact inverse of the trapezoidal cumulative on the grid, so a uniform
    p draws omega from the density that is constant between grid points with the trapezoidal
    energy of each interval."""
    w, cum, kept = _frequency_table(name, float(tp), float(gamma))
    return np.interp(np.asarray(p, dtype=np.float64) * kept, cum, w)


def cutoff_frequency(name: str, tp: float, gamma: float = DEFAULT_GAMMA) -> float:
    """omega_c, above which the spectrum holds TAIL_FRACTION of its energy."""
    return float(frequency_quantile(name, tp, 1.0, gamma))


def equal_energy_bins(name: str, hs: float, tp: float, n: int, gamma: float = DEFAULT_GAMMA):
    """(energy centroids, amplitude a = sqrt(2 (1 - TAIL_FRACTION) m0 / n), edges) of the n
    equal-energy bins of the spectrum below omega_c (edges[-1] = omega_c). A ship's component j
    is drawn within bin j (`ship_components`); the centroids are the bins' mean frequencies."""
    w, cum, kept = _frequency_table(name, float(tp), float(gamma))
    s = spectrum(name, w, 1.0, tp, gamma)
    first = np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] * w[1:] + s[:-1] * w[:-1]) * np.diff(w))])
    levels = kept * np.arange(n + 1) / n
    edges = np.interp(levels, cum, w)
    omega = np.diff(np.interp(edges, w, first)) / (kept / n)
    m0 = hs**2 / 16.0
    return omega, math.sqrt(2.0 * (1.0 - TAIL_FRACTION) * m0 / n), edges


def _spreading_density(kind: str, theta, s: float):
    theta = np.asarray(theta, dtype=np.float64)
    if kind == "cos2":
        return np.where(np.abs(theta) < 0.5 * math.pi, np.cos(theta) ** 2, 0.0)
    if kind == "cos-2s":
        return np.cos(0.5 * theta) ** (2.0 * s)
    raise ValueError(f"unknown spreading {kind!r}")


def spreading_support(kind: str) -> tuple[float, float]:
    """The interval of direction offsets where the spreading function is positive."""
    if kind == "none":
        return 0.0, 0.0
    return (-0.5 * math.pi, 0.5 * math.pi) if kind == "cos2" else (-math.pi, math.pi)


@functools.lru_cache(maxsize=64)
def _direction_table(kind: str, s: float):
    theta = np.linspace(-math.pi, math.pi, 20001)
    d = _spreading_density(kind, theta, s)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (d[1:] + d[:-1]) * np.diff(theta))])
    cdf /= cdf[-1]
    theta.flags.writeable = cdf.flags.writeable = False
    return theta, cdf


def spreading_quantile(kind: str, p, s: float = 1.0):
    """Direction offset theta (rad) below which the spreading function holds the fraction p (the
    inverse of its trapezoidal CDF on a 20001-point grid); 0 for a long-crested sea."""
    p = np.asarray(p, dtype=np.float64)
    if kind == "none":
        return np.zeros_like(p)
    theta, cdf = _direction_table(kind, float(s))
    return np.interp(p, cdf, theta)


@dataclass(frozen=True)
class SeaSpec:
    spectrum: str = "jonswap"
    hs: float = 0.0
    tp: float = 9.7
    gamma: float = DEFAULT_GAMMA
    relative_heading: float = math.pi  # rad
    spreading: str = "none"
    spreading_s: float = 1.0
    components: int = DEFAULT_COMPONENTS
    speed: float = 0.0  # m/s, the ship's speed through the waves
    ship: Ship = ship_preset("frigate")
    phases: str = "per-ship"  # "fleet": every ship takes the sea of ship 0 (module docstring)
    knot_interval: float = 0.1  # s, knot spacing of the kernels' spline truth


@dataclass(frozen=True)
class SeaComponents:
    """A ship's realised sea: channel c = sum_j C[c, j] cos(Omega_j t + phi_j) - S[c, j] sin(...)
    (the arrays of several ships carry a leading ship axis: `ship_components`, `ship`)."""

    omega: np.ndarray  # (n,) wave frequency
    encounter: np.ndarray  # (n,) Omega = |omega_e|
    direction: np.ndarray  # (n,) beta + theta_j
    wave_amplitude: float
    cos_coef: np.ndarray  # (6, n) amplitude x cos(response phase)
    sin_coef: np.ndarray  # (6, n) amplitude x sin(response phase)

    @property
    def amplitude(self) -> np.ndarray:
        return np.hypot(self.cos_coef, self.sin_coef)

    def ship(self, i: int) -> "SeaComponents":
        """Ship i of components drawn for several ships (a leading ship axis on every array)."""
        return SeaComponents(
            self.omega[i],
            self.encounter[i],
            self.direction[i],
            self.wave_amplitude,
            self.cos_coef[i],
            self.sin_coef[i],
        )


def roll_response(omega_e, period: float, damping: float):
    """H_roll(Omega) = w_n^2 / (w_n^2 - Omega^2 + 2 i zeta w_n Omega)."""
    wn = 2.0 * math.pi / period
    om = np.asarray(omega_e, dtype=np.float64)
    return wn**2 / (wn**2 - om**2 + 2j * damping * wn * om)


def _h(q):
    q = np.asarray(q, dtype=np.float64)
    small = np.abs(q) < 1e-3
    qs = np.where(small, 1.0, q)
    return np.where(small, 1.0 - q**2 / 6.0, np.sin(qs) / qs)


def _p(q):
    q = np.asarray(q, dtype=np.float64)
    small = np.abs(q) < 1e-2
    qs = np.where(small, 1.0, q)
    return np.where(small, 1.0 - q**2 / 10.0, 3.0 * (np.sin(qs) - qs * np.cos(qs)) / qs**3)


def response_coefficients(omega, direction, speed: float, ship: Ship):
    """Per component: Omega = |omega_e| and the complex response c_d of each channel to a unit wave,
    such that the channel is Re(c_d exp(i (Omega t + phi)))."""
    w = np.asarray(omega, dtype=np.float64)
    beta = np.asarray(direction, dtype=np.float64)
    k = w**2 / G0
    omega_e = w - k * speed * np.cos(beta)
    sigma = np.where(omega_e >= 0.0, 1.0, -1.0)
    big_omega = np.abs(omega_e)
    kappa = np.exp(-k * ship.draft)
    kx, ky = k * np.cos(beta), k * np.sin(beta)
    hq, pq = _h(0.5 * kx * ship.length), _p(0.5 * kx * ship.length)
    sin_ = -1j  # Re(-i e^{i x}) = sin x
    heave = -kappa * hq + 0j
    pitch = sigma * kappa * kx * pq * sin_
    surge = sigma * kappa * hq * np.cos(beta) * sin_
    sway = sigma * kappa * hq * np.sin(beta) * sin_
    yaw = -kappa * kx * pq * np.sin(beta) + 0j
    heel = -sigma * kappa * ky * _p(0.5 * ky * ship.beam) * sin_
    roll = roll_response(big_omega, ship.roll_period, ship.roll_damping) * heel
    return big_omega, np.stack([roll, pitch, yaw, surge, sway, heave])


def _uniforms(seed: int, ships, n: int, step: int):
    """The two uniforms of (domain DOMAIN_SEA_PHASE, draw j, `step`) per (ship, component j)."""
    ships = np.asarray(ships, dtype=np.int64).reshape(-1)
    stream = philox.stream_id(philox.DOMAIN_SEA_PHASE, np.arange(n, dtype=np.int64))
    return philox.uniform_pair(seed, ships[:, None], step, stream[None, :])


def phases(seed: int, ships, n: int) -> np.ndarray:
    """Uniform phases in (0, 2 pi) per (ship, component), keyed by global ship id: shape
    (len(ships), n)."""
    return 2.0 * math.pi * _uniforms(seed, ships, n, STEP_PHASE)[0]


def ship_frequencies_directions(spec: SeaSpec, seed: int, ships):
    """(omega, theta) of every (ship, component): (len(ships), n) each, keyed by global ship id.

    omega_sj = F^-1((j + u_sj) / n), F the energy fraction of the spectrum below omega_c: drawn
    within equal-energy bin j with the spectrum's own density there. theta_sj = D^-1((pi_s(j) +
    v_sj) / n), D the spreading's CDF and pi_s a permutation of the n direction strata (the order
    of the ship's keys w_sj): every stratum once per ship (a Latin hypercube over frequency and
    direction), and over ships each component's direction drawn from the whole spreading function
    (pi_s(j) is uniform over the strata). u, v, w from the ship's stream (module docstring)."""
    n = spec.components
    u, v = _uniforms(seed, ships, n, STEP_FREQUENCY_DIRECTION)
    bins = np.arange(n, dtype=np.float64)
    omega = frequency_quantile(spec.spectrum, spec.tp, (bins + u) / n, spec.gamma)
    if spec.spreading == "none":
        return omega, np.zeros_like(omega)
    key = _uniforms(seed, ships, n, STEP_DIRECTION_ORDER)[0]
    stratum = np.argsort(key, axis=1, kind="stable").astype(np.float64)
    theta = spreading_quantile(spec.spreading, (stratum + v) / n, spec.spreading_s)
    return omega, theta


def ship_components(spec: SeaSpec, seed: int, ships) -> SeaComponents:
    """The realised sea of the given ships (global ids; `phases = "fleet"` ships pass id 0): a
    leading ship axis on every array (`SeaComponents.ship`)."""
    omega, theta = ship_frequencies_directions(spec, seed, ships)
    _, a, _ = equal_energy_bins(spec.spectrum, spec.hs, spec.tp, spec.components, spec.gamma)
    direction = spec.relative_heading + theta
    big_omega, c = response_coefficients(omega, direction, spec.speed, spec.ship)
    c = a * np.moveaxis(c, 0, -2)  # (ships, 6, n)
    return SeaComponents(
        omega, big_omega, direction, a, np.ascontiguousarray(c.real), np.ascontiguousarray(c.imag)
    )


def ship_draws(spec: SeaSpec, seed: int, ships) -> dict[str, np.ndarray]:
    """What the kernels take of each ship's sea (per ship, so blocks of ships join by
    concatenation): phases (ships, n), encounter frequencies (ships, n) and the response
    coefficients (ships, n, 2, 6) as [cos, sin] rows of the six channels."""
    comp = ship_components(spec, seed, ships)
    wave = np.stack([comp.cos_coef, comp.sin_coef], axis=1)  # (ships, 2, 6, n)
    return {
        "sea_phase": phases(seed, ships, spec.components),
        "sea_encounter": comp.encounter,
        "sea_wave": np.ascontiguousarray(np.moveaxis(wave, 3, 1)),
    }


def _cos_range(x0: float, x1: float) -> tuple[float, float]:
    """min and max of cos over [x0, x1] (the ends, or -1 / 1 where a multiple of pi lies within)."""
    ends = (math.cos(x0), math.cos(x1))
    turn = 2.0 * math.pi
    hi = 1.0 if math.ceil(x0 / turn) <= math.floor(x1 / turn) else max(ends)
    lo = (
        -1.0 if math.ceil((x0 - math.pi) / turn) <= math.floor((x1 - math.pi) / turn) else min(ends)
    )
    return lo, hi


@functools.lru_cache(maxsize=64)
def envelope(spec: SeaSpec) -> SeaComponents:
    """Bounds of what any ship's draw of component j can be: `encounter` the largest Omega over bin
    j's frequencies and every direction of the spreading (exact: Omega = |omega - c omega^2|, c = U
    cos(beta + theta) / g, is convex in c and a quadratic in omega, so its maximum over the bin and
    the range of c lies at an end of both or at the vertex omega = 1 / (2 c)); `cos_coef` the
    largest amplitude of each channel on a grid (a |RAO| at ENVELOPE_POINTS frequencies over [0,
    omega_c] plus the bin edges, and ENVELOPE_DIRECTIONS directions over the spreading's support:
    a draw between grid points may exceed it slightly, by 1e-5 in a long-crested sea and up to 0.8
    % for the roll of a spread sea over 4000 ships); `sin_coef` zero, `omega` the bin's upper edge
    and `direction` the mean one. Scenario validation checks the sea's shortest period, knot
    interval, peak rates, accelerations and amplitudes with these (computed once per spec: every
    shard asks again)."""
    _, a, edges = equal_energy_bins(spec.spectrum, spec.hs, spec.tp, spec.components, spec.gamma)
    lo_t, hi_t = spreading_support(spec.spreading)
    beta = spec.relative_heading
    cos_lo, cos_hi = _cos_range(beta + lo_t, beta + hi_t)
    n = spec.components
    lo_w, hi_w = edges[:-1], edges[1:]
    fastest = np.zeros(n)
    for c in (spec.speed * cos_lo / G0, spec.speed * cos_hi / G0):
        candidates = [lo_w, hi_w]
        if c > 0.0:
            candidates.append(np.clip(0.5 / c, lo_w, hi_w))
        for w in candidates:
            fastest = np.maximum(fastest, np.abs(w - c * w * w))
    grid = np.union1d(np.linspace(0.0, edges[-1], ENVELOPE_POINTS), edges)
    thetas = (
        np.zeros(1) if spec.spreading == "none" else np.linspace(lo_t, hi_t, ENVELOPE_DIRECTIONS)
    )
    largest = np.zeros((6, len(grid)))
    for theta in thetas:
        _, c = response_coefficients(grid, np.full_like(grid, beta + theta), spec.speed, spec.ship)
        largest = np.maximum(largest, np.abs(c))
    first = np.searchsorted(grid, lo_w, side="left")
    last = np.searchsorted(grid, hi_w, side="right")
    amplitude = a * np.stack([largest[:, i:k].max(axis=1) for i, k in zip(first, last)], axis=1)
    return SeaComponents(
        hi_w.copy(),
        fastest,
        np.full(n, beta),
        a,
        np.ascontiguousarray(amplitude),
        np.zeros_like(amplitude),
    )


# scenario validation (engine/scenario.py `_sea`) asks for the sea's bounds by this name
components = envelope


def realise(comp: SeaComponents, phase, t):
    """Channel values, first and second time derivatives of one ship: three arrays (6, len(t))."""
    t = np.asarray(t, dtype=np.float64)
    arg = comp.encounter[:, None] * t[None, :] + np.asarray(phase)[:, None]
    c, s = np.cos(arg), np.sin(arg)
    value = comp.cos_coef @ c - comp.sin_coef @ s
    rate = -(comp.cos_coef * comp.encounter) @ s - (comp.sin_coef * comp.encounter) @ c
    accel = -(comp.cos_coef * comp.encounter**2) @ c + (comp.sin_coef * comp.encounter**2) @ s
    return value, rate, accel


def channel_variance(spec: SeaSpec, points: int = 20_001, directions: int = 181) -> np.ndarray:
    """Variance of each channel, the integral of S(omega) |RAO|^2 over omega (and over the spreading
    function's directions): the continuous-spectrum value a realisation is compared with.
    Trapezoidal on `points` to SPECTRUM_EXTENT wp (the roll resonance, half-width zeta w_n, spans >=
    8 points at the presets)."""
    w = np.linspace(0.0, SPECTRUM_EXTENT * 2.0 * math.pi / spec.tp, points)[1:]
    s = spectrum(spec.spectrum, w, spec.hs, spec.tp, spec.gamma)
    if spec.spreading == "none":
        dirs, weights = np.array([0.0]), np.array([1.0])
    else:
        theta = np.linspace(-math.pi, math.pi, directions)
        d = _spreading_density(spec.spreading, theta, spec.spreading_s)
        dirs, weights = theta[d > 0], (d / d.sum())[d > 0]
    out = np.zeros(6)
    for theta_j, wt in zip(dirs, weights):
        _, c = response_coefficients(
            w, np.full_like(w, spec.relative_heading + theta_j), spec.speed, spec.ship
        )
        out += wt * np.array([_trapezoid(s * np.abs(c[d]) ** 2, w) for d in range(6)])
    return out


def hermite_error_bound(comp: SeaComponents, knot_interval: float) -> np.ndarray:
    """Bound of |quintic Hermite - exact sum| per channel, for the value, first and second
    derivative: (3, 6).

    The quintic through value, slope and curvature at both ends of [0, h] leaves e = f - p with
    zeros of order 3 at both ends, so |e| <= M6 |t (t - h)|^3 / 6! <= M6 (h/2)^6 / 720; by Rolle e'
    vanishes at 5 points of [0, h] (counted with multiplicity) and e'' at 4, and p^(6) = 0, so |e'|
    <= M6 h^5 / 5! and |e''| <= M6 h^4 / 4! (the interpolation-error bound for that many nodes). M6
    = max |f^(6)| <= sum_j A_j Omega_j^6."""
    a = comp.amplitude
    m6 = (a * comp.encounter[None, :] ** 6).sum(axis=1)
    h = knot_interval
    return np.stack([m6 * (0.5 * h) ** 6 / 720.0, m6 * h**5 / 120.0, m6 * h**4 / 24.0])


def hermite_coefficients(q0, d0, s0, q1, d1, s1, h: float):
    """Coefficients c0..c5 (in tau = (t - t0) / h) of the quintic with value q, first derivative d
    and second derivative s (per unit time) at tau = 0 and 1: the kernels' spline, written once more
    for the tests."""
    dq = q1 - q0
    a0, a1 = d0 * h, d1 * h
    b0, b1 = s0 * h * h, s1 * h * h
    return np.stack(
        [
            q0,
            a0,
            0.5 * b0,
            10.0 * dq - 6.0 * a0 - 4.0 * a1 - 1.5 * b0 + 0.5 * b1,
            -15.0 * dq + 8.0 * a0 + 7.0 * a1 + 1.5 * b0 - b1,
            6.0 * dq - 3.0 * a0 - 3.0 * a1 - 0.5 * b0 + 0.5 * b1,
        ]
    )
