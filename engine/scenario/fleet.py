"""[fleet] (the ships, their seed and dispersion) and [initial] (where and how they start)."""

from __future__ import annotations

import math
from typing import Any

from ..physics.earth import earth_model
from . import keys as k
from .keys import Invalid, Table
from .limits import MAX_HEIGHT, MAX_SPEED, POLE_LIMIT_DEG

MAX_SHIPS = 2**31 - 1
SEED_LIMIT = 2**64  # exclusive
SWAY_PHASES = ("fixed", "random")
DISPERSION_SIGMAS = 6.0  # dispersed starts: |latitude| + 6 sigma must stay within POLE_LIMIT_DEG

FLEET = k.table(
    "fleet",
    "the ships and their randomness",
    [
        k.integer(
            "ships",
            "number of ships (1 .. 2**31 - 1); `--ships` overrides it",
            default=1,
            example=400,
        ),
        k.integer(
            "seed",
            (
                "64-bit run seed of every random number (noise, constants, dispersion); "
                "`--seed` overrides it"
            ),
            default=0,
            example=20140313,
        ),
        k.string(
            "sway_phase",
            (
                "[oscillation] phases: as written for every ship, or drawn uniformly per ship "
                "(a [sea]'s phases: sea.phases)"
            ),
            default="fixed",
            choices=SWAY_PHASES,
        ),
        k.quantity(
            "course_sigma",
            "angle",
            "1-sigma of each ship's initial course about initial.course",
            default="0 rad",
            example="2 deg",
        ),
        k.quantity(
            "position_sigma",
            "length",
            (
                "1-sigma of each ship's initial north and east position about "
                "initial.latitude/longitude"
            ),
            default="0 m",
            example="100 m",
        ),
    ],
)

INITIAL = k.table(
    "initial",
    "where and how the fleet starts",
    [
        k.quantity(
            "latitude",
            "angle",
            (
                f"initial latitude (|latitude| <= {POLE_LIMIT_DEG:g} deg: the NED mechanization "
                "breaks down at "
                "the poles)"
            ),
            required=True,
            example="36 deg",
        ),
        k.quantity(
            "longitude",
            "angle",
            "initial longitude (-180 deg to 360 deg)",
            required=True,
            example="120 deg",
        ),
        k.quantity(
            "height",
            "length",
            f"initial height above the WGS-84 ellipsoid (|h| <= {MAX_HEIGHT / 1e3:g} km)",
            default="0 m",
            example="0 m",
        ),
        k.quantity(
            "course",
            "angle",
            "initial course over ground (0 = north, 90 deg = east)",
            default="0 rad",
            example="90 deg",
        ),
        k.quantity(
            "speed",
            "speed",
            "initial speed over ground",
            default="0 m/s",
            example="16 kn",
        ),
    ],
)


def read_fleet(fleet: Table, ships, seed) -> dict[str, Any]:
    """The [fleet] fields; ``ships`` and ``seed`` (`--ships`, `--seed`) replace the file's where
    given."""
    return {
        "ships": override_ships(ships)
        if ships is not None
        else check_ships(fleet.integer("ships"), fleet.child("ships")),
        "seed": override_seed(seed)
        if seed is not None
        else check_seed(fleet.integer("seed"), fleet.child("seed")),
        "sway_phase": fleet.string("sway_phase"),
        "course_sigma": k.at_least(
            fleet.quantity("course_sigma"), 0.0, fleet.child("course_sigma")
        ),
        "position_sigma": k.at_least(
            fleet.quantity("position_sigma"), 0.0, fleet.child("position_sigma")
        ),
    }


def check_ships(ships: int, key: str) -> int:
    if not 1 <= ships <= MAX_SHIPS:
        raise Invalid(key, f"must be between 1 and 2**31 - 1, got {ships}")
    return ships


def check_seed(seed: int, key: str) -> int:
    if not 0 <= seed < SEED_LIMIT:
        raise Invalid(key, f"must be between 0 and 2**64 - 1, got {seed}")
    return seed


def override_ships(ships) -> int:
    return check_ships(k.integer_value(ships, "--ships"), "--ships")


def override_seed(seed) -> int:
    return check_seed(k.integer_value(seed, "--seed"), "--seed")


def ships_per_value(ships: int, count: int, key: str) -> int:
    """The ships of each of a sweep's ``count`` values (they must split evenly)."""
    if ships % count:
        raise Invalid(
            key,
            f"{ships} ships do not split evenly into the sweep's {count} values: give a multiple "
            "of "
            f"{count}",
        )
    return ships // count


def read_initial(initial: Table, on_track: bool = False) -> dict[str, float]:
    if on_track:  # the track gives the start, its course and speed
        for name in ("latitude", "longitude", "course", "speed"):
            if initial.has(name):
                raise Invalid(
                    initial.child(name),
                    "not allowed with motion.track or motion.waypoint (the track "
                    "gives the start position, course and speed)",
                )
        initial = initial.with_data({**initial.data, "latitude": "0 deg", "longitude": "0 deg"})
    latitude = initial.quantity("latitude")
    if abs(math.degrees(latitude)) > 90.0 + 1e-9:
        raise Invalid(initial.child("latitude"), "out of range (|latitude| <= 90 deg)")
    if abs(math.degrees(latitude)) > POLE_LIMIT_DEG:
        raise Invalid(
            initial.child("latitude"),
            f"too close to the pole for the NED mechanization (|latitude| <= {POLE_LIMIT_DEG:g} "
            "deg)",
        )
    longitude = initial.quantity("longitude")
    if not -180.0 - 1e-9 <= math.degrees(longitude) <= 360.0 + 1e-9:
        raise Invalid(initial.child("longitude"), "out of range (-180 deg to 360 deg)")
    height = initial.quantity("height")
    if abs(height) > MAX_HEIGHT:
        raise Invalid(initial.child("height"), "out of range (|height| <= 10 km)")
    return {
        "latitude": latitude,
        "longitude": longitude,
        "height": height,
        "course": initial.quantity("course"),
        "speed": k.at_most(
            k.at_least(initial.quantity("speed"), 0.0, initial.child("speed")),
            MAX_SPEED,
            initial.child("speed"),
            "m/s",
            "beyond any vessel",
        ),
    }


def check_dispersion(fields: dict, fleet: Table) -> None:
    """Dispersed starts (DISPERSION_SIGMAS sigma) must stay inside the validated latitude band."""
    sigma = fields["position_sigma"]
    if sigma == 0.0:
        return
    radius = float(earth_model(fields["latitude"], fields["height"])["R_M"]) + fields["height"]
    reach = math.degrees(abs(fields["latitude"]) + DISPERSION_SIGMAS * sigma / radius)
    if reach > POLE_LIMIT_DEG:
        raise Invalid(
            fleet.child("position_sigma"),
            f"{sigma:g} m of dispersion at latitude {math.degrees(fields['latitude']):g} deg "
            "would start "
            f"ships up to {reach:.3g} deg ({DISPERSION_SIGMAS:g} sigma), beyond the validated "
            f"+-{POLE_LIMIT_DEG:g} deg; reduce it or start further from the pole",
        )
