"""Philox4x32-10 counter-based random numbers in vectorized numpy.

Bit-identical twin of ``fleetins.kernels.rng``: used on the host (per-ship constants,
fleet dispersion) and as the reference the Warp kernels are tested against.
All word arithmetic is done in uint64 holding 32-bit values, so products are exact.
"""

import numpy as np

from .streams import DOMAINS, DRAWS_PER_DOMAIN

PHILOX_M0 = np.uint64(0xD2511F53)
PHILOX_M1 = np.uint64(0xCD9E8D57)
PHILOX_W0 = np.uint64(0x9E3779B9)
PHILOX_W1 = np.uint64(0xBB67AE85)
LOW32 = np.uint64(0xFFFFFFFF)
SHIFT32 = np.uint64(32)
SHIFT12 = np.uint64(12)
TWO_POW_M52 = 2.0**-52
TWO_PI = 6.283185307179586

# the domains of the stream words (what each stream of a domain is: engine/physics/streams.py)
DOMAIN_SENSOR_NOISE = DOMAINS["sensor_noise"]
DOMAIN_SHIP_CONSTANTS = DOMAINS["ship_constants"]
DOMAIN_FLEET_DISPERSION = DOMAINS["fleet_dispersion"]
DOMAIN_OSCILLATION_PHASE = DOMAINS["oscillation_phase"]
DOMAIN_SENSOR_TERMS = DOMAINS["sensor_terms"]
DOMAIN_SENSOR_PROCESS = DOMAINS["sensor_process"]
DOMAIN_SEA_PHASE = DOMAINS["sea_phase"]
DOMAIN_AIDING_NOISE = DOMAINS["aiding"]
DOMAIN_INITIAL_ERROR = DOMAINS["initial_error"]
DOMAIN_TRANSFER = DOMAINS["transfer"]


def _words(a: np.ndarray, n: int) -> list[np.ndarray]:
    a = np.asarray(a)
    if a.shape[-1:] != (n,):
        raise ValueError(f"last axis must have length {n}, got shape {a.shape}")
    return [a[..., i].astype(np.uint64) for i in range(n)]


def _mulhilo32(a: np.ndarray, m: np.uint64) -> tuple[np.ndarray, np.ndarray]:
    p = a * m
    return p >> SHIFT32, p & LOW32


def _philox_round(c, k):
    hi0, lo0 = _mulhilo32(c[0], PHILOX_M0)
    hi1, lo1 = _mulhilo32(c[2], PHILOX_M1)
    return [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0]


def _philox_bump_key(k):
    return [(k[0] + PHILOX_W0) & LOW32, (k[1] + PHILOX_W1) & LOW32]


def philox4x32_10(ctr: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Philox4x32-10 of counters (..., 4) under keys (..., 2) or (2,); returns (..., 4) uint32."""
    c = _words(ctr, 4)
    k = _words(key, 2)
    for _ in range(9):
        c = _philox_round(c, k)
        k = _philox_bump_key(k)
    c = _philox_round(c, k)
    return np.stack(np.broadcast_arrays(*c), axis=-1).astype(np.uint32)


def seed_key(seed: int) -> np.ndarray:
    """Split a 64-bit run seed into the Philox key (seed & 0xffffffff, seed >> 32)."""
    seed = int(seed)
    if not 0 <= seed < 1 << 64:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return np.array([seed & 0xFFFFFFFF, seed >> 32], dtype=np.uint32)


def uniform_open01(lo, hi) -> np.ndarray:
    """Uniform in (0, 1) on the grid (x + 1/2) 2^-52, x the top 52 bits of (hi, lo).

    52 rather than 53 bits: (x + 1/2) 2^-53 is not representable for x >= 2^52 and the
    largest x would round to exactly 1.0; on the 52-bit grid every value is exact.
    """
    lo = np.asarray(lo).astype(np.uint64)
    hi = np.asarray(hi).astype(np.uint64)
    x = ((hi << SHIFT32) | lo) >> SHIFT12
    return (x.astype(np.float64) + 0.5) * TWO_POW_M52


def stream_id(domain, draw):
    """Stream word: high 16 bits the domain, low 16 bits the draw index."""
    domain = np.asarray(domain, dtype=np.int64)
    draw = np.asarray(draw, dtype=np.int64)
    if np.any((domain < 0) | (domain >= 1 << 16)) or np.any(
        (draw < 0) | (draw >= DRAWS_PER_DOMAIN)
    ):
        raise ValueError("domain and draw index must each fit in 16 bits")
    return ((domain << 16) | draw).astype(np.uint32)


def draw_counter(ship, step, stream) -> np.ndarray:
    """Counter (step lo32, stream, ship lo32, ship hi32), broadcast over the inputs.

    Only the low 32 bits of step are used: steps 2^32 apart share their numbers.
    """
    ship, step, stream = np.broadcast_arrays(
        np.asarray(ship, dtype=np.int64),
        np.asarray(step, dtype=np.int64),
        np.asarray(stream, dtype=np.uint32),
    )
    low = np.int64(0xFFFFFFFF)
    return np.stack(
        [
            (step & low).astype(np.uint32),
            stream,
            (ship & low).astype(np.uint32),
            ((ship >> 32) & low).astype(np.uint32),
        ],
        axis=-1,
    )


def uniform_pair(seed: int, ship, step, stream) -> tuple[np.ndarray, np.ndarray]:
    """Two independent U(0, 1) arrays for broadcast (ship, step, stream): the words of one Philox
    draw."""
    w = philox4x32_10(draw_counter(ship, step, stream), seed_key(seed))
    return uniform_open01(w[..., 0], w[..., 1]), uniform_open01(w[..., 2], w[..., 3])


def box_muller(u1: np.ndarray, u2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = np.sqrt(-2.0 * np.log(u1))
    theta = TWO_PI * u2
    return r * np.cos(theta), r * np.sin(theta)


def normal_pair(seed: int, ship, step, stream) -> tuple[np.ndarray, np.ndarray]:
    """Two independent N(0,1) arrays for broadcast (ship, step, stream): the Warp kernels' normals
    (kernels/rng.py, a library-free log and angle) to a few units in the last place (numpy's log,
    cos and sin here)."""
    w = philox4x32_10(draw_counter(ship, step, stream), seed_key(seed))
    return box_muller(uniform_open01(w[..., 0], w[..., 1]), uniform_open01(w[..., 2], w[..., 3]))


def standard_normals(seed: int, ships: np.ndarray, domain: int, n: int) -> np.ndarray:
    """Per-ship N(0,1) constants, shape (len(ships), n).

    Draw j uses step 0, stream (domain << 16) | (j // 2), component j % 2 of the pair, so
    asking for more draws later never changes the earlier ones.
    """
    ships = np.asarray(ships, dtype=np.int64).reshape(-1)
    if not 0 <= n <= 2 * DRAWS_PER_DOMAIN:
        raise ValueError(f"n must be in [0, {2 * DRAWS_PER_DOMAIN}], got {n}")
    pairs = np.arange((n + 1) // 2)
    z0, z1 = normal_pair(seed, ships[:, None], 0, stream_id(domain, pairs)[None, :])
    out = np.stack([z0, z1], axis=-1).reshape(len(ships), 2 * len(pairs))
    return out[:, :n]
