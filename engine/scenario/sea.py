"""[sea]: an irregular sea (engine/physics/sea.py: spectrum, sea-state code, response operators)
realised as a sum of sinusoids whose frequencies, directions and phases each ship draws; its
motion adds to [oscillation]'s
(means and explicit sinusoids, which may be given too)."""

from __future__ import annotations

import dataclasses
import math

from ..physics import sea as sea_physics
from . import keys as k
from .keys import Invalid, Table
from .limits import MAX_ACCELERATION, MAX_HEIGHT, MAX_RATE, MIN_UPDATES_PER_PERIOD

MAX_SEA_COMPONENTS = 1024
SEA_PHASES = ("per-ship", "fleet")
MAX_KNOT_INTERVAL = 0.1  # s: the default knot interval of the sea's spline truth (at most)

SEA = k.table(
    "sea",
    "an irregular sea (engine/physics/sea.py: spectra, sea-state codes and response operators "
    "with their sources): a sum of wave components whose frequencies (within equal-energy bins), "
    "directions (spread seas) and phases each ship draws, realised in the "
    "kernels as a C2 quintic spline through the exact sum at knots; its motion adds to "
    "[oscillation]'s (which may be given too)",
    [
        k.string(
            "spectrum",
            (
                "wave spectrum: JONSWAP or Pierson-Moskowitz / ITTC two-parameter (DNV-RP-C205 "
                "sec. 3.5.5), in significant wave height and peak period"
            ),
            default="jonswap",
            choices=sea_physics.SPECTRA,
        ),
        k.integer(
            "sea_state",
            (
                "WMO sea-state code 0-8 (code table 3700): Hs the middle of its range, Tp the "
                "most probable modal period of the NATO North Atlantic table (Bales, Lee & "
                "Voelker 1981; STANAG 4194); give this or significant_wave_height"
            ),
            default=None,
            example=5,
        ),
        k.quantity(
            "significant_wave_height",
            "length",
            "significant wave height Hs = 4 sqrt(m0) (or give sea_state)",
            example="3.25 m",
        ),
        k.quantity(
            "peak_period",
            "time",
            ("peak period Tp (required with significant_wave_height; overrides the sea_state's)"),
            example="9.7 s",
        ),
        k.number(
            "gamma",
            ("JONSWAP peak enhancement factor (1 to 10; 1 is Pierson-Moskowitz)"),
            default=sea_physics.DEFAULT_GAMMA,
            example=3.3,
        ),
        k.quantity(
            "relative_heading",
            "angle",
            (
                "direction the waves travel towards, from the bow, positive to starboard: 180 "
                "deg head seas, 90 deg beam seas from port, 0 following seas (held for the "
                "whole run)"
            ),
            default="180 deg",
            example="135 deg",
        ),
        k.string(
            "spreading",
            (
                "directional spreading about relative_heading: none (long-crested), cos2 (ITTC "
                "2/pi cos^2) or cos-2s (Longuet-Higgins cos^2s of half the angle); each ship "
                "draws its components' directions, so a spread sea's ships scatter more about "
                "the fleet mean"
            ),
            default="none",
            choices=sea_physics.SPREADINGS,
        ),
        k.number(
            "spreading_exponent",
            "s of the cos-2s spreading",
            default=1.0,
            example=2.0,
        ),
        k.integer(
            "components",
            (
                "wave components, one per equal-energy frequency bin, its frequency drawn "
                f"within the bin per ship (1 .. {MAX_SEA_COMPONENTS}); each drives all six "
                "channels"
            ),
            default=sea_physics.DEFAULT_COMPONENTS,
            example=32,
        ),
        k.string(
            "phases",
            (
                "per-ship: each ship draws its sea, frequencies, directions and phases (Philox "
                "domain 6); fleet: every ship takes ship 0's whole sea (one trajectory: the "
                "truth can be shared)"
            ),
            default="per-ship",
            choices=SEA_PHASES,
        ),
        k.quantity(
            "knot_interval",
            "time",
            (
                "knot spacing of the spline truth (a whole multiple of dt, <= 1/8 of the "
                "shortest encounter period any ship can draw); default the largest multiple of "
                "dt within 0.1 s "
                "and that limit"
            ),
            example="0.1 s",
        ),
        k.string(
            "ship",
            (
                "hull preset: frigate (120 m x 14 m x 4.5 m, GM 1.2 m) or small (30 m x 7 m x "
                "2.2 m, GM 0.9 m), roll damping ratio 0.1"
            ),
            default="frigate",
            choices=sea_physics.SHIPS,
        ),
        k.quantity(
            "length",
            "length",
            ("hull length (replaces the preset's): heave, pitch and yaw average the wave over it"),
            example="120 m",
        ),
        k.quantity(
            "beam",
            "length",
            ("beam (replaces the preset's): roll's wave-slope average and the IMO roll period"),
            example="14 m",
        ),
        k.quantity(
            "draft",
            "length",
            ("draft (replaces the preset's): the Smith factor exp(-k T) and the IMO roll period"),
            example="4.5 m",
        ),
        k.quantity(
            "metacentric_height",
            "length",
            ("metacentric height GM (replaces the preset's): the IMO roll period"),
            example="1.2 m",
        ),
        k.quantity(
            "roll_period",
            "time",
            ("natural roll period (default: IMO 2008 IS Code T = 2 C B / sqrt(GM) of the hull)"),
            example="10 s",
        ),
        k.number(
            "roll_damping",
            (
                "roll damping ratio zeta of the one-degree-of-freedom roll oscillator (0 < zeta"
                " <= 1)"
            ),
            default=None,
            example=0.1,
        ),
    ],
)


def read_sea(table: Table, fields: dict):
    """The [sea] table: spectrum and sea state, heading, spreading, realisation and the ship's
    response."""

    spectrum = table.string("spectrum")
    code = table.integer("sea_state")
    hs = table.quantity("significant_wave_height")
    tp = table.quantity("peak_period")
    gamma = table.number("gamma")
    heading = table.quantity("relative_heading")
    spreading = table.string("spreading")
    exponent = table.number("spreading_exponent")
    count = table.integer("components")
    phases = table.string("phases")
    dt = fields["dt"]
    knot = table.quantity("knot_interval")
    ship_name = table.string("ship")
    hull = {
        name: table.quantity(key)
        for name, key in (
            ("length", "length"),
            ("beam", "beam"),
            ("draft", "draft"),
            ("gm", "metacentric_height"),
        )
    }
    roll_period = table.quantity("roll_period")
    roll_damping = table.number("roll_damping")

    if code is not None:
        if table.has("significant_wave_height"):
            raise Invalid(
                table.child("significant_wave_height"),
                "give sea_state or significant_wave_height, not both",
            )
        if not 0 <= code <= 8:
            raise Invalid(
                table.child("sea_state"), f"WMO sea-state code 0 to 8 expected, got {code}"
            )
        hs, tp_code = sea_physics.sea_state(code)
        tp = tp_code if tp is None else tp
    elif hs is None:
        raise Invalid(
            table.child("significant_wave_height"), "missing required key (or give sea_state)"
        )
    elif tp is None:
        raise Invalid(
            table.child("peak_period"), "missing required key (with significant_wave_height)"
        )
    if hs < 0.0:
        raise Invalid(table.child("significant_wave_height"), "must be >= 0")
    if hs > 20.0:
        raise Invalid(
            table.child("significant_wave_height"), f"{hs:g} m is beyond any measured sea (<= 20 m)"
        )
    k.positive(tp, table.child("peak_period"))
    if sea_physics.steepness(hs, tp) > sea_physics.steepness_limit(tp):
        raise Invalid(
            table.child("sea_state" if code is not None else "significant_wave_height"),
            f"Hs {hs:g} m at Tp {tp:g} s is a steepness 2 pi Hs / (g Tp^2) of "
            f"{sea_physics.steepness(hs, tp):.3g}, beyond the limit "
            f"{sea_physics.steepness_limit(tp):.3g} "
            "of DNV-RP-C205 (the sea would break): lengthen peak_period",
        )
    if table.has("gamma"):
        if spectrum != "jonswap":
            raise Invalid(
                table.child("gamma"),
                'the peak enhancement factor applies to spectrum = "jonswap" only',
            )
        if not 1.0 <= gamma <= 10.0:
            raise Invalid(
                table.child("gamma"),
                f"must be between 1 and 10 (1 is Pierson-Moskowitz), got {gamma:g}",
            )
    if table.has("spreading_exponent"):
        if spreading != "cos-2s":
            raise Invalid(table.child("spreading_exponent"), 'applies to spreading = "cos-2s" only')
        if not 0.0 < exponent <= 100.0:
            raise Invalid(
                table.child("spreading_exponent"), f"must be > 0 and <= 100, got {exponent:g}"
            )
    if not 1 <= count <= MAX_SEA_COMPONENTS:
        raise Invalid(
            table.child("components"), f"must be between 1 and {MAX_SEA_COMPONENTS}, got {count}"
        )
    if knot is not None:
        k.positive(knot, table.child("knot_interval"))
        if k.multiple(knot, dt) is None:
            raise Invalid(
                table.child("knot_interval"), f"must be a whole multiple of run.dt ({dt:g} s)"
            )
        if knot > 1.0:
            raise Invalid(table.child("knot_interval"), "must be <= 1 s")
        knot = k.multiple(knot, dt) * dt
    for name, key in (
        ("length", "length"),
        ("beam", "beam"),
        ("draft", "draft"),
        ("gm", "metacentric_height"),
    ):
        if hull[name] is not None:
            k.positive(hull[name], table.child(key))
    if roll_period is not None:
        k.positive(roll_period, table.child("roll_period"))
    if roll_damping is not None and not 0.0 < roll_damping <= 1.0:
        raise Invalid(
            table.child("roll_damping"), f"damping ratio must be > 0 and <= 1, got {roll_damping:g}"
        )
    ship = sea_physics.ship_preset(
        ship_name, roll_period=roll_period, roll_damping=roll_damping, **hull
    )
    if not ship.roll_period > 0.0:
        raise Invalid(
            table.child("metacentric_height" if table.has("metacentric_height") else "beam"),
            f"the IMO roll-period formula gives {ship.roll_period:.3g} s for these dimensions: "
            "give "
            "roll_period",
        )
    if ship.roll_period < MIN_UPDATES_PER_PERIOD * dt * (1.0 - k.MULTIPLE_RTOL):
        # the hull rolls freely at this period (the response operator's resonance): an update that
        # cannot represent it cannot represent the roll the sea excites there either
        raise Invalid(
            table.child(
                "roll_period"
                if roll_period is not None
                else "metacentric_height"
                if table.has("metacentric_height")
                else "beam"
            ),
            f"a natural roll period of {ship.roll_period:.6g} s is shorter than "
            f"{MIN_UPDATES_PER_PERIOD} updates of run.dt ({dt:g} s): the update cannot represent "
            "the hull's roll; lengthen the period or shorten run.dt",
        )
    spec = sea_physics.SeaSpec(
        spectrum=spectrum,
        hs=hs,
        tp=tp,
        gamma=gamma,
        relative_heading=heading,
        spreading=spreading,
        spreading_s=exponent,
        components=count,
        speed=fields["speed"],
        ship=ship,
        phases=phases,
        knot_interval=knot or dt,
    )
    comp = sea_physics.components(spec)
    if (
        knot is None
    ):  # the largest multiple of dt within MAX_KNOT_INTERVAL and 1/8 of the shortest period
        limit = min(MAX_KNOT_INTERVAL, _shortest_period(comp) / 8.0)
        spec = dataclasses.replace(
            spec, knot_interval=max(1, math.floor(limit / dt * (1.0 + k.MULTIPLE_RTOL))) * dt
        )
    _check_sea_motion(table, spec, comp, fields, code is not None)
    return spec


def _shortest_period(comp) -> float:
    """Shortest encounter period of the components that move the ship (inf for none)."""
    moving = (comp.amplitude > 0.0).any(axis=0) & (comp.encounter > 0.0)
    return 2.0 * math.pi / comp.encounter[moving].max() if moving.any() else math.inf


def _check_sea_motion(table: Table, spec, comp, fields: dict, from_code: bool) -> None:
    """The sea's motion, added to [oscillation]'s, within the limits the explicit sinusoids obey
    (bounded by the sums of the component amplitudes)."""

    key = table.child("sea_state" if from_code else "significant_wave_height")
    amp, om = comp.amplitude, comp.encounter
    shortest = _shortest_period(comp)
    if math.isfinite(shortest):
        if shortest < MIN_UPDATES_PER_PERIOD * fields["dt"]:
            raise Invalid(
                key,
                f"the sea's shortest encounter period {shortest:.4g} s is shorter than "
                f"{MIN_UPDATES_PER_PERIOD} updates of run.dt: shorten run.dt",
            )
        if shortest < 8.0 * spec.knot_interval:
            raise Invalid(
                table.child("knot_interval"),
                f"{spec.knot_interval:g} s is longer than 1/8 of the sea's "
                f"shortest encounter period ({shortest:.4g} s)",
            )
    for i, channel in enumerate(sea_physics.CHANNELS):
        explicit = fields[channel]
        if i < 3:
            rate = (amp[i] * om).sum() + sum(t.amplitude * t.omega for t in explicit)
            if rate > MAX_RATE:
                raise Invalid(
                    key,
                    f"peak {channel} rate {rate:.6g} rad/s (sum over the sea's components and "
                    f"[oscillation]) is beyond any vessel (<= {MAX_RATE:g} rad/s)",
                )
        else:
            accel = (amp[i] * om**2).sum() + sum(t.amplitude * t.omega**2 for t in explicit)
            if accel > MAX_ACCELERATION:
                raise Invalid(
                    key,
                    f"peak {channel} acceleration {accel:.6g} m/s^2 is beyond any vessel "
                    f"(<= {MAX_ACCELERATION:g} m/s^2)",
                )
    pitch = abs(fields["pitch_mean"]) + amp[1].sum() + sum(t.amplitude for t in fields["pitch"])
    if pitch >= math.pi / 2:
        raise Invalid(
            key,
            "pitch_mean plus the pitch amplitudes of the sea and [oscillation] reach 90 deg "
            "(Euler-angle singularity)",
        )
    heave = abs(fields["height"]) + amp[5].sum() + sum(t.amplitude for t in fields["heave"])
    if heave > MAX_HEIGHT:
        raise Invalid(
            key,
            f"initial.height plus the heave amplitudes reaches {heave:g} m, beyond the validated "
            f"|height| <= {MAX_HEIGHT:g} m",
        )
