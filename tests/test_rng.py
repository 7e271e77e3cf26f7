"""Philox4x32-10 random numbers: known answers, Warp == numpy, statistics, random access."""

import numpy as np
import pytest
import warp as wp
from scipy import stats

from fleetins.engine.physics import philox as host
from fleetins.kernels.rng import (
    log_grid,
    normal_lanes6,
    normal_pair,
    philox4x32_10,
    sin_cos_turns,
    uniform_open01,
    vec4u,
    vec12d,
)

wp.set_module_options({"enable_backward": False})

SIGMAS = 5.0  # every statistical bound below is 5 sigma of its sampling error
SEED = 0x5EED_F1EE_7000_0001

# Random123 examples/kat_vectors, "philox4x32 10" lines: counter[4], key[2], expected[4].
# The first three are the current upstream file; the rest come from the generated
# vectors shipped with the Random123 manual (girving/random123-manual examples/kat_vectors).
KAT = [
    (
        (0x00000000, 0x00000000, 0x00000000, 0x00000000),
        (0x00000000, 0x00000000),
        (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8),
    ),
    (
        (0xFFFFFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0xFFFFFFFF),
        (0xFFFFFFFF, 0xFFFFFFFF),
        (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD),
    ),
    (
        (0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344),
        (0xA4093822, 0x299F31D0),
        (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1),
    ),
    (
        (0x00000001, 0x00000000, 0x00000000, 0x00000000),
        (0x00000001, 0x00000000),
        (0xAC08141B, 0xDFC5CCBE, 0x79C07A47, 0xA7F66093),
    ),
    (
        (0x00000000, 0x00000000, 0x00000000, 0x00000001),
        (0x00000001, 0x00000000),
        (0x127BEE41, 0x1E047488, 0x48842B20, 0x0A393496),
    ),
    (
        (0xA4093822, 0x299F31D0, 0x082EFA98, 0xEC4E6C89),
        (0x00000000, 0x00000001),
        (0x1C28FA3F, 0x8C5BF977, 0xBB989783, 0x0C1A3737),
    ),
    (
        (0x00000000, 0x00000000, 0x00000000, 0x80000000),
        (0x00000000, 0xFFFFFFFF),
        (0x2A460458, 0x0A2709E5, 0x47BC9115, 0x0F96D8AF),
    ),
    (
        (0x452821E6, 0x38D01377, 0xBE5466CF, 0x34E90C6C),
        (0x00000000, 0x80000000),
        (0x94CA5566, 0x14924B2F, 0x28214292, 0x59FAEAEE),
    ),
]


@wp.kernel
def philox_kernel(
    ctr: wp.array(dtype=vec4u), key: wp.array(dtype=wp.vec2ui), out: wp.array(dtype=vec4u)
):
    i = wp.tid()
    out[i] = philox4x32_10(ctr[i], key[i])


@wp.kernel
def uniform_kernel(
    lo: wp.array(dtype=wp.uint32), hi: wp.array(dtype=wp.uint32), out: wp.array(dtype=wp.float64)
):
    i = wp.tid()
    out[i] = uniform_open01(lo[i], hi[i])


@wp.kernel
def sin_cos_turns_kernel(u: wp.array(dtype=wp.float64), out: wp.array(dtype=wp.vec2d)):
    i = wp.tid()
    out[i] = sin_cos_turns(u[i])


@wp.kernel
def log_grid_kernel(
    lo: wp.array(dtype=wp.uint32), hi: wp.array(dtype=wp.uint32), out: wp.array(dtype=wp.float64)
):
    i = wp.tid()
    out[i] = log_grid(lo[i], hi[i])


@wp.kernel
def lanes_kernel(
    key: wp.vec2ui,
    ship: wp.array(dtype=wp.int64),
    step: wp.array(dtype=wp.int64),
    stream: wp.array(dtype=wp.uint32),
    lanes: wp.array(dtype=vec12d),
    pairs: wp.array2d(dtype=wp.vec2d),
):
    i = wp.tid()
    lanes[i] = normal_lanes6(key, ship[i], step[i], stream[i])
    for j in range(6):
        pairs[i, j] = normal_pair(key, ship[i], step[i], stream[i] + wp.uint32(j))


@wp.kernel
def normal_kernel(
    key: wp.vec2ui,
    ship: wp.array(dtype=wp.int64),
    step: wp.array(dtype=wp.int64),
    stream: wp.array(dtype=wp.uint32),
    out: wp.array(dtype=wp.vec2d),
):
    i = wp.tid()
    out[i] = normal_pair(key, ship[i], step[i], stream[i])


@wp.kernel
def normal_block_kernel(
    key: wp.vec2ui,
    ship0: wp.int64,
    step0: wp.int64,
    stream0: wp.uint32,
    out: wp.array3d(dtype=wp.vec2d),
):
    i, j, k = wp.tid()
    out[i, j, k] = normal_pair(
        key, ship0 + wp.int64(i), step0 + wp.int64(j), stream0 + wp.uint32(k)
    )


def warp_key(seed: int) -> wp.vec2ui:
    k = host.seed_key(seed)
    return wp.vec2ui(int(k[0]), int(k[1]))


def warp_philox(ctr: np.ndarray, key: np.ndarray, device) -> np.ndarray:
    out = wp.empty(len(ctr), dtype=vec4u, device=device)
    wp.launch(
        philox_kernel,
        dim=len(ctr),
        inputs=[
            wp.array(ctr, dtype=vec4u, device=device),
            wp.array(key, dtype=wp.vec2ui, device=device),
            out,
        ],
        device=device,
    )
    return out.numpy()


def warp_normals(seed: int, ship, step, stream, device) -> np.ndarray:
    n = len(ship)
    out = wp.empty(n, dtype=wp.vec2d, device=device)
    arrays = [
        wp.array(np.asarray(ship, np.int64), dtype=wp.int64, device=device),
        wp.array(np.asarray(step, np.int64), dtype=wp.int64, device=device),
        wp.array(np.asarray(stream, np.uint32), dtype=wp.uint32, device=device),
    ]
    wp.launch(normal_kernel, dim=n, inputs=[warp_key(seed), *arrays, out], device=device)
    return out.numpy()


def warp_block(seed: int, ship0: int, step0: int, stream0: int, shape, device) -> np.ndarray:
    out = wp.empty(shape, dtype=wp.vec2d, device=device)
    wp.launch(
        normal_block_kernel,
        dim=shape,
        inputs=[warp_key(seed), ship0, step0, stream0, out],
        device=device,
    )
    return out.numpy()


def kat_arrays():
    ctr = np.array([c for c, _, _ in KAT], dtype=np.uint32)
    key = np.array([k for _, k, _ in KAT], dtype=np.uint32)
    expected = np.array([e for _, _, e in KAT], dtype=np.uint32)
    return ctr, key, expected


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def assert_uncorrelated(a: np.ndarray, b: np.ndarray):
    r = corr(a, b)
    assert abs(r) < SIGMAS / np.sqrt(a.size), r


# ---------------------------------------------------------------- 1. known answers


def test_known_answers_numpy():
    ctr, key, expected = kat_arrays()
    np.testing.assert_array_equal(host.philox4x32_10(ctr, key), expected)
    for c, k, e in zip(ctr, key, expected):
        np.testing.assert_array_equal(host.philox4x32_10(c, k), e)


def test_known_answers_warp(device):
    ctr, key, expected = kat_arrays()
    np.testing.assert_array_equal(warp_philox(ctr, key, device), expected)


def test_seed_key_split():
    np.testing.assert_array_equal(host.seed_key(0x0123456789ABCDEF), [0x89ABCDEF, 0x01234567])
    with pytest.raises(ValueError):
        host.seed_key(-1)
    with pytest.raises(ValueError):
        host.seed_key(1 << 64)


def test_uniform_open_interval_ends():
    lo = np.array([0, 0xFFFFFFFF, 0, 0x00000FFF], dtype=np.uint32)
    hi = np.array([0, 0xFFFFFFFF, 0x80000000, 0], dtype=np.uint32)
    u = host.uniform_open01(lo, hi)
    np.testing.assert_array_equal(u, [2.0**-53, 1.0 - 2.0**-53, 0.5 + 2.0**-53, 2.0**-53])
    assert np.all((u > 0.0) & (u < 1.0))


# ---------------------------------------------------------------- 2. Warp == numpy


def test_warp_matches_numpy_bits(device):
    gen = np.random.default_rng(1)
    n = 100_000
    ctr = gen.integers(0, 1 << 32, size=(n, 4), dtype=np.uint32)
    key = gen.integers(0, 1 << 32, size=(n, 2), dtype=np.uint32)
    ctr[:4] = [
        [0] * 4,
        [0xFFFFFFFF] * 4,
        [0xFFFFFFFF, 0, 0xFFFFFFFF, 0],
        [0, 0xFFFFFFFF, 0, 0xFFFFFFFF],
    ]
    key[:4] = [[0, 0], [0xFFFFFFFF, 0xFFFFFFFF], [0, 0xFFFFFFFF], [0xFFFFFFFF, 0]]
    expected = host.philox4x32_10(ctr, key)
    np.testing.assert_array_equal(warp_philox(ctr, key, device), expected)

    out = wp.empty(n, dtype=wp.float64, device=device)
    lo, hi = expected[:, 0], expected[:, 1]
    wp.launch(
        uniform_kernel,
        dim=n,
        inputs=[wp.array(lo, device=device), wp.array(hi, device=device), out],
        device=device,
    )
    np.testing.assert_array_equal(bits(out.numpy()), bits(host.uniform_open01(lo, hi)))


@pytest.mark.skipif(
    np.finfo(np.longdouble).eps > 1e-18, reason="needs an extended-precision long double"
)
def test_box_muller_angle_to_an_ulp(device):
    """The branch-free sin/cos of 2 pi u against long-double libm, with exact values at whole
    octants."""
    u = np.concatenate(
        [
            np.random.default_rng(7).random(200_000),
            np.arange(64) / 64.0,
            [2.0**-53, 0.125 - 2.0**-55, 0.125 + 2.0**-55, 1.0 - 2.0**-53],
        ]
    )
    out = wp.zeros(u.size, dtype=wp.vec2d, device=device)
    wp.launch(
        sin_cos_turns_kernel,
        dim=u.size,
        inputs=[wp.array(u, dtype=wp.float64, device=device), out],
        device=device,
    )
    got = out.numpy()
    angle = np.longdouble("6.28318530717958647692528676655900577") * u.astype(np.longdouble)
    assert np.abs(got[:, 0] - np.sin(angle)).max() <= 2.3e-16  # ~1 ulp of values near 1
    assert np.abs(got[:, 1] - np.cos(angle)).max() <= 2.3e-16
    quarters = got[200_000:200_064:16]  # u = 0, 1/4, 1/2, 3/4
    np.testing.assert_array_equal(np.abs(quarters), [[0, 1], [1, 0], [0, 1], [1, 0]])


@pytest.mark.skipif(
    np.finfo(np.longdouble).eps > 1e-18, reason="needs an extended-precision long double"
)
def test_box_muller_log_to_two_ulp(device):
    """The library-free log of the open-grid uniform against long-double libm, over random words and
    both ends of the grid (u = 2^-53 and 1 - 2^-53) and the powers of two between."""
    gen = np.random.default_rng(8)
    lo = gen.integers(0, 1 << 32, size=300_000, dtype=np.uint64).astype(np.uint32)
    hi = gen.integers(0, 1 << 32, size=300_000, dtype=np.uint64).astype(np.uint32)
    lo[:64], hi[:64] = 0, 0  # u = 2^-53
    lo[64:128], hi[64:128] = 0xFFFFFFFF, 0xFFFFFFFF  # u = 1 - 2^-53
    bit = np.arange(52, dtype=np.uint64) + np.uint64(12)  # x = 2^k: u just above each power of two
    word = np.uint64(1) << bit
    lo[128:180] = (word & np.uint64(0xFFFFFFFF)).astype(np.uint32)
    hi[128:180] = (word >> np.uint64(32)).astype(np.uint32)
    out = wp.zeros(lo.size, dtype=wp.float64, device=device)
    wp.launch(
        log_grid_kernel,
        dim=lo.size,
        inputs=[wp.array(lo, device=device), wp.array(hi, device=device), out],
        device=device,
    )
    u = host.uniform_open01(lo, hi)
    exact = np.log(u.astype(np.longdouble))
    ulps = np.abs((out.numpy() - exact) / np.spacing(np.abs(exact.astype(np.float64))))
    assert ulps.max() <= 2.0, ulps.max()


def test_lanes_are_the_pairs(device):
    """Six streams drawn at once (the SIMD path on the CPU) are normal_pair of each stream, bit for
    bit, also where the stream word wraps."""
    gen = np.random.default_rng(9)
    n = 20_000
    ship = gen.integers(0, 1 << 40, size=n, dtype=np.int64)
    step = gen.integers(0, 1 << 32, size=n, dtype=np.int64)
    stream = gen.integers(0, 1 << 32, size=n, dtype=np.uint32)
    stream[:8] = 0xFFFFFFFF - np.arange(8, dtype=np.uint32)
    lanes = wp.zeros(n, dtype=vec12d, device=device)
    pairs = wp.zeros((n, 6), dtype=wp.vec2d, device=device)
    arrays = [wp.array(a, device=device) for a in (ship, step, stream)]
    wp.launch(lanes_kernel, dim=n, inputs=[warp_key(SEED), *arrays, lanes, pairs], device=device)
    np.testing.assert_array_equal(lanes.numpy().reshape(n, 6, 2), pairs.numpy())


@pytest.mark.parametrize("seed", [0, SEED, (1 << 64) - 1])
def test_warp_matches_numpy_normals(device, seed):
    gen = np.random.default_rng(2)
    n = 100_000
    ship = gen.integers(0, 1 << 40, size=n, dtype=np.int64)
    step = gen.integers(0, 1 << 32, size=n, dtype=np.int64)
    stream = gen.integers(0, 1 << 32, size=n, dtype=np.uint32)
    z0, z1 = host.normal_pair(seed, ship, step, stream)
    z = warp_normals(seed, ship, step, stream, device)
    np.testing.assert_allclose(z[:, 0], z0, rtol=0.0, atol=1e-14)
    np.testing.assert_allclose(z[:, 1], z1, rtol=0.0, atol=1e-14)


# ---------------------------------------------------------------- 3. statistics


@pytest.fixture(scope="module")
def fleet_draws():
    """(ships, steps, streams, 2) normals; ships straddle 2^32 so both ship words vary."""
    ships = np.concatenate([np.arange(250), (1 << 32) - 125 + np.arange(250)]).astype(np.int64)
    steps = np.arange(200, dtype=np.int64)
    streams = host.stream_id(host.DOMAIN_SENSOR_NOISE, np.arange(10))
    z0, z1 = host.normal_pair(
        SEED, ships[:, None, None], steps[None, :, None], streams[None, None, :]
    )
    return np.stack([z0, z1], axis=-1)


def test_moments(fleet_draws):
    z = fleet_draws.ravel()
    n = z.size
    assert n == 2_000_000
    assert abs(z.mean()) < SIGMAS * np.sqrt(1.0 / n)
    assert abs(z.var() - 1.0) < SIGMAS * np.sqrt(2.0 / n)
    assert abs(stats.skew(z)) < SIGMAS * np.sqrt(6.0 / n)
    assert abs(stats.kurtosis(z)) < SIGMAS * np.sqrt(24.0 / n)


def test_kolmogorov_smirnov(fleet_draws):
    assert stats.kstest(fleet_draws.ravel(), "norm").pvalue > 1e-3


def test_tail_beyond_4_sigma(fleet_draws):
    z = fleet_draws.ravel()
    expected = z.size * 2.0 * stats.norm.sf(4.0)  # 6.33e-5 per draw
    count = np.count_nonzero(np.abs(z) > 4.0)
    assert abs(count - expected) < SIGMAS * np.sqrt(expected)
    assert np.abs(z).max() <= np.sqrt(-2.0 * np.log(2.0**-53))


def test_no_correlation_between_neighbours(fleet_draws):
    z = fleet_draws
    assert_uncorrelated(z[:-1], z[1:])  # adjacent ships (incl. across the 2^32 boundary)
    assert_uncorrelated(z[:, :-1], z[:, 1:])  # adjacent steps
    assert_uncorrelated(z[:, :, :-1], z[:, :, 1:])  # adjacent streams
    assert_uncorrelated(z[..., 0], z[..., 1])  # the two halves of a pair


def test_no_correlation_across_domains_and_seeds(fleet_draws):
    ships = np.arange(1000, dtype=np.int64)[:, None]
    steps = np.arange(500, dtype=np.int64)[None, :]
    stream = host.stream_id(host.DOMAIN_SENSOR_NOISE, 3)
    base = np.stack(host.normal_pair(SEED, ships, steps, stream))
    other_domain = np.stack(
        host.normal_pair(SEED, ships, steps, host.stream_id(host.DOMAIN_SHIP_CONSTANTS, 3))
    )
    assert_uncorrelated(base, other_domain)
    for seed in (SEED + 1, SEED ^ (1 << 32)):  # flip the low and the high key word
        assert_uncorrelated(base, np.stack(host.normal_pair(seed, ships, steps, stream)))


# ---------------------------------------------------------------- 4. random access


def test_random_access_across_launches(device):
    ship0, step0, stream0 = (1 << 32) - 3, 999_990, host.stream_id(host.DOMAIN_SENSOR_NOISE, 0)
    shape = (8, 16, 4)
    full = warp_block(SEED, ship0, step0, int(stream0), shape, device)
    for i, j, k, sub in [
        (0, 0, 0, (1, 1, 1)),
        (5, 11, 3, (1, 1, 1)),
        (2, 3, 1, (3, 5, 2)),
        (4, 0, 0, (4, 16, 4)),
    ]:
        part = warp_block(SEED, ship0 + i, step0 + j, int(stream0) + k, sub, device)
        expected = full[i : i + sub[0], j : j + sub[1], k : k + sub[2]]
        np.testing.assert_array_equal(bits(part), bits(expected))

    ship, step, stream = np.meshgrid(
        ship0 + np.arange(shape[0]),
        step0 + np.arange(shape[1]),
        stream0 + np.arange(shape[2]),
        indexing="ij",
    )
    order = np.random.default_rng(3).permutation(ship.size)
    shuffled = warp_normals(
        SEED, ship.ravel()[order], step.ravel()[order], stream.ravel()[order], device
    )
    np.testing.assert_array_equal(bits(shuffled), bits(full.reshape(-1, 2)[order]))

    z0, z1 = host.normal_pair(SEED, ship, step, stream)
    np.testing.assert_allclose(full, np.stack([z0, z1], axis=-1), rtol=0.0, atol=1e-14)


def test_random_access_numpy():
    ships = np.array([7, 1 << 33, 3], dtype=np.int64)
    many = host.standard_normals(SEED, ships, host.DOMAIN_SHIP_CONSTANTS, 11)
    np.testing.assert_array_equal(
        bits(host.standard_normals(SEED, ships, host.DOMAIN_SHIP_CONSTANTS, 4)), bits(many[:, :4])
    )
    np.testing.assert_array_equal(
        bits(host.standard_normals(SEED, ships[1:2], host.DOMAIN_SHIP_CONSTANTS, 11)),
        bits(many[1:2]),
    )
    z0, z1 = host.normal_pair(SEED, 1 << 33, 0, host.stream_id(host.DOMAIN_SHIP_CONSTANTS, 5))
    np.testing.assert_array_equal(bits(many[1, 10:11]), bits(z0))
    assert np.shape(z0) == () and np.shape(z1) == ()


def test_standard_normals_layout():
    ships = np.arange(4)
    z = host.standard_normals(SEED, ships, host.DOMAIN_FLEET_DISPERSION, 5)
    assert z.shape == (4, 5)
    z0, z1 = host.normal_pair(
        SEED, ships[:, None], 0, (host.DOMAIN_FLEET_DISPERSION << 16) | np.arange(3)
    )
    np.testing.assert_array_equal(bits(z[:, 0::2]), bits(z0))
    np.testing.assert_array_equal(bits(z[:, 1::2]), bits(z1[:, :2]))
    assert host.standard_normals(SEED, ships, host.DOMAIN_FLEET_DISPERSION, 0).shape == (4, 0)
    with pytest.raises(ValueError):
        host.standard_normals(
            SEED, ships, host.DOMAIN_FLEET_DISPERSION, 2 * host.DRAWS_PER_DOMAIN + 1
        )


def test_draws_in_ship_blocks_equal_one_draw():
    """A large fleet's per-ship draws run over blocks of ships on threads; the values are those of
    one draw."""
    from fleetins.engine.physics.draws import (
        DRAW_BLOCK,
        draw_dispersion,
        draw_sensors,
        drawn_in_blocks,
    )
    from fleetins.engine.scenario import load_scenario

    from pathlib import Path

    sc = load_scenario(
        Path(__file__).resolve().parent.parent / "scenarios" / "cruise-tactical-mems.toml"
    )
    ships = np.arange(5, 5 + 2 * DRAW_BLOCK + 77, dtype=np.int64)
    for draw in (draw_sensors, draw_dispersion):
        whole, blocks = draw(sc, ships), drawn_in_blocks(draw, sc, ships)
        assert whole.keys() == blocks.keys()
        for k in whole:
            np.testing.assert_array_equal(blocks[k], whole[k], err_msg=k)
