"""Counter-based random numbers for Warp kernels: Philox4x32-10 (Salmon et al., SC'11; Random123).

A draw is a pure function of (key, counter), so any (ship, step, stream) value can be
recomputed anywhere, in any launch, on any device, without carried RNG state.
The numpy twin in ``fleetins.engine.physics.philox`` (which also declares the random-number domains) is the
reference: its Philox words and uniforms are bit-identical to these; its normals (numpy's log, sin, cos) agree with
`normal_pair` to a few units in the last place.

Normals: Box-Muller, r = sqrt(-2 log u1) and the angle 2 pi u2: the angle library-free (`SIN_COS_TURNS_CPP`), the
log library-free on the CPU and CUDA's own on a GPU (`LOG_GRID_CPP`). They are native C++ (`wp.func_native`) so
that a sensor's several streams of one update (`normal_lanes6`) are real loops: on the CPU the compiler runs the
Philox rounds and the Box-Muller of the lanes as SIMD instructions (the six white-noise streams of an update:
148 -> 70 ns on the dev VM, BENCHMARKS.md); on CUDA each thread runs the lanes one after the other, as before.
Every draw, alone (`normal_pair`) or in lanes, is the same code and the same bits on one device.
"""

import math

import warp as wp

from fleetins.engine.physics import philox

wp.set_module_options({"enable_backward": False})

vec4u = wp.types.vector(length=4, dtype=wp.uint32)

PHILOX_M0 = wp.constant(wp.uint64(int(philox.PHILOX_M0)))
PHILOX_M1 = wp.constant(wp.uint64(int(philox.PHILOX_M1)))
PHILOX_W0 = wp.constant(wp.uint32(int(philox.PHILOX_W0)))
PHILOX_W1 = wp.constant(wp.uint32(int(philox.PHILOX_W1)))

LOW32 = wp.constant(wp.uint64(0xFFFFFFFF))
SHIFT32 = wp.constant(wp.uint64(32))
SHIFT12 = wp.constant(wp.uint64(12))
TWO_POW_M52 = wp.constant(wp.float64(2.0**-52))
@wp.func
def mulhilo32(a: wp.uint32, m: wp.uint64) -> wp.vec2ui:
    """Exact 32x32->64 product, returned as (lo, hi)."""
    p = wp.uint64(a) * m
    return wp.vec2ui(wp.uint32(p & LOW32), wp.uint32(p >> SHIFT32))


@wp.func
def philox_round(ctr: vec4u, key: wp.vec2ui) -> vec4u:
    p0 = mulhilo32(ctr[0], PHILOX_M0)
    p1 = mulhilo32(ctr[2], PHILOX_M1)
    return vec4u(p1[1] ^ ctr[1] ^ key[0], p1[0], p0[1] ^ ctr[3] ^ key[1], p0[0])


@wp.func
def philox_bump_key(key: wp.vec2ui) -> wp.vec2ui:
    return wp.vec2ui(key[0] + PHILOX_W0, key[1] + PHILOX_W1)


@wp.func
def philox4x32_10(ctr: vec4u, key: wp.vec2ui) -> vec4u:
    c = ctr
    k = key
    for _r in range(9):
        c = philox_round(c, k)
        k = philox_bump_key(k)
    return philox_round(c, k)


@wp.func
def uniform_open01(lo: wp.uint32, hi: wp.uint32) -> wp.float64:
    """Uniform in (0, 1) on the grid (x + 1/2) 2^-52, x the top 52 bits of (hi, lo).

    52 rather than 53 bits: (x + 1/2) 2^-53 is not representable for x >= 2^52 and the
    largest x would round to exactly 1.0; on the 52-bit grid every value is exact and
    the range is [2^-53, 1 - 2^-53].
    """
    x = ((wp.uint64(hi) << SHIFT32) | wp.uint64(lo)) >> SHIFT12
    return (wp.float64(x) + wp.float64(0.5)) * TWO_POW_M52


@wp.func
def stream_id(domain: wp.uint32, draw: wp.uint32) -> wp.uint32:
    return (domain << wp.uint32(16)) | (draw & wp.uint32(0xFFFF))


@wp.func
def draw_counter(ship: wp.int64, step: wp.int64, stream: wp.uint32) -> vec4u:
    # only the low 32 bits of step are used: steps 2^32 apart share their numbers
    return vec4u(
        wp.uint32(step & wp.int64(0xFFFFFFFF)),
        stream,
        wp.uint32(ship & wp.int64(0xFFFFFFFF)),
        wp.uint32(ship >> wp.int64(32)),
    )


# -------------------------------------------------------------------------------------------------------------
# Native normals. Fragments of C++ that `_normals_cpp` composes (per lane: Philox words w0..w3 in uint64 lanes,
# then Box-Muller); the tested entry points `log_grid` and `sin_cos_turns` are the same fragments alone.

LOG_GRID_CPP = """
        // lg = log(u1), u1 = (2x + 1) 2^-53 the open-grid uniform of (hi, lo) (uniform_open01).
#if defined(__CUDA_ARCH__)
        // CUDA: the device's log (inline code; the CPU's series below would add a double division per normal)
        double lg = log(((double)((((hi) << 32) | (lo)) >> 12) + 0.5) * 2.220446049250313e-16);
#else
        // CPU, library-free so that the lanes vectorize: n = 2x + 1 < 2^53 converts exactly; its exponent e and
        // mantissa m in [1, 2) are read from the bits, m moved into [sqrt(1/2), sqrt(2)), and log m = 2 atanh(s),
        // s = (m - 1)/(m + 1), |s| <= 0.172, by its series to s^21 (the first omitted term is below 2^-54 of the
        // sum); log 2 in fdlibm's two parts
        uint64_t n = (((((hi) << 32) | (lo)) >> 12) << 1) | 1ull;
        uint64_t bits = __builtin_bit_cast(uint64_t, (double)n);
        int64_t e = (int64_t)(bits >> 52) - 1023;
        double m = __builtin_bit_cast(double, (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull);
        bool big = m > 1.4142135623730951;
        m = big ? 0.5 * m : m;
        double k = (double)(big ? e - 52 : e - 53);
        double s = (m - 1.0) / (m + 1.0);
        double z = s * s;
        double p = %(log_poly)s;
        double lg = k * 6.93147180369123816490e-01 + ((2.0 * s + s * (z * p)) + k * 1.90821492927058770002e-10);
#endif
"""

SIN_COS_TURNS_CPP = """
        // (sin_v, cos_v) of 2 pi u, branch-free: the nearest quarter turn q is removed exactly (4u - q is exact),
        // the remainder |a| <= pi/4 goes through Taylor polynomials (truncated below 1e-19), and the quarter turns
        // come back as a swap and signs
        double x4 = 4.0 * (u);
        double q = floor(x4 + 0.5);
        double ang = (x4 - q) * 1.5707963267948966;
        double a2 = ang * ang;
        double sp = %(sin_poly)s;
        double cp = %(cos_poly)s;
        double sv = ang + ang * (a2 * sp);
        double cv = 1.0 + a2 * cp;
        int kq = ((int)q) & 3;
        bool swap = (kq & 1) == 1;
        double flip = kq >= 2 ? -1.0 : 1.0;
        double sin_v = flip * (swap ? cv : sv);
        double cos_v = flip * (swap ? -sv : cv);
"""


def _horner(coefficients, x):
    text = repr(coefficients[-1])
    for c in reversed(coefficients[:-1]):
        text = f"{c!r} + {x} * ({text})"
    return text


_POLYS = {
    "log_poly": _horner([2.0 / (2 * k + 1) for k in range(1, 11)], "z"),
    "sin_poly": _horner([(-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 9)], "a2"),
    "cos_poly": _horner([(-1.0) ** k / math.factorial(2 * k) for k in range(1, 10)], "a2"),
}
LOG_GRID_CPP = LOG_GRID_CPP % _POLYS
SIN_COS_TURNS_CPP = SIN_COS_TURNS_CPP % _POLYS

_ROUND_CPP = f"""
            uint64_t p0 = (W0 & LO) * {int(philox.PHILOX_M0)}ull;
            uint64_t p1 = (W2 & LO) * {int(philox.PHILOX_M1)}ull;
            W0 = (p1 >> 32) ^ W1 ^ ka;
            W1 = p1 & LO;
            W2 = (p0 >> 32) ^ W3 ^ kb;
            W3 = p0 & LO;"""
_BUMP_CPP = f"""
        ka = (ka + {int(philox.PHILOX_W0)}ull) & LO;
        kb = (kb + {int(philox.PHILOX_W1)}ull) & LO;"""


def _normals_cpp(lanes: int) -> str:
    """C++ body of the normals of `lanes` consecutive streams. Philox4x32-10 with each 32-bit word in a uint64 (the products are
    32 x 32 -> 64 bits, so the CPU's vector multiply takes them), rounds over all lanes on the CPU (word arrays,
    the lane loop innermost, so it is vectorized), one lane at a time on CUDA (registers)."""
    box_muller = (LOG_GRID_CPP.replace("(hi)", "W1").replace("(lo)", "W0")
                  + "        uint64_t x2 = ((W3 << 32) | W2) >> 12;\n"
                  + "        double u2 = ((double)x2 + 0.5) * 2.220446049250313e-16;\n"
                  + SIN_COS_TURNS_CPP.replace("(u)", "u2")
                  + "        double rad = sqrt(-2.0 * lg);\n"
                  + "        out.c[2 * j] = rad * cos_v;\n        out.c[2 * j + 1] = rad * sin_v;\n")
    start = """
        uint64_t W0 = (uint64_t)step & LO;
        uint64_t W1 = (uint64_t)(uint32_t)(stream0 + (uint32_t)j);
        uint64_t W2 = (uint64_t)ship & LO;
        uint64_t W3 = ((uint64_t)ship >> 32) & LO;"""
    arrays = {f"W{i}": f"w{i}[j]" for i in range(4)}
    padded = 1 if lanes == 1 else 4 * ((lanes + 3) // 4)   # whole 256-bit vectors of lanes (the extra ones unused)

    def on_arrays(text):
        for a, b in arrays.items():
            text = text.replace(a, b)
        return text

    return f"""
    const int N = {lanes};
    const uint64_t LO = 0xFFFFFFFFull;
    wp::vec_t<{2 * lanes}, wp::float64> out;
#if defined(__CUDA_ARCH__)
    for (int j = 0; j < N; ++j) {{{start}
        uint64_t ka = (uint64_t)key.c[0], kb = (uint64_t)key.c[1];
        for (int r = 0; r < 10; ++r) {{{_ROUND_CPP.replace(chr(10) + "    ", chr(10))}{_BUMP_CPP.replace(chr(10), chr(10) + "    ")}
        }}
{box_muller}    }}
#else
    const int P = {padded};
    uint64_t w0[P], w1[P], w2[P], w3[P];
    double z1[P], z2[P];
    for (int j = 0; j < P; ++j) {{{on_arrays(start.replace("uint64_t ", ""))}
    }}
    uint64_t ka = (uint64_t)key.c[0], kb = (uint64_t)key.c[1];
    for (int r = 0; r < 10; ++r) {{
        for (int j = 0; j < P; ++j) {{{on_arrays(_ROUND_CPP)}
        }}{_BUMP_CPP}
    }}
    for (int j = 0; j < P; ++j) {{
        uint64_t W0 = w0[j], W1 = w1[j], W2 = w2[j], W3 = w3[j];
{box_muller.replace("out.c[2 * j]", "z1[j]").replace("out.c[2 * j + 1]", "z2[j]")}    }}
    for (int j = 0; j < N; ++j) {{
        out.c[2 * j] = z1[j];
        out.c[2 * j + 1] = z2[j];
    }}
#endif
    return out;
"""


vec12d = wp.types.vector(length=12, dtype=wp.float64)


@wp.func_native(_normals_cpp(1))
def normal_pair(key: wp.vec2ui, ship: wp.int64, step: wp.int64, stream0: wp.uint32) -> wp.vec2d:
    """Two independent N(0, 1) draws for one (ship, step, stream0)."""
    ...


@wp.func_native(_normals_cpp(6))
def normal_lanes6(key: wp.vec2ui, ship: wp.int64, step: wp.int64, stream0: wp.uint32) -> vec12d:
    """normal_pair of the six streams stream0 .. stream0 + 5 of one (ship, step): stream0 + j's pair at components
    2 j, 2 j + 1."""
    ...


@wp.func_native(f"""
    uint64_t hi_ = (uint64_t)hi, lo_ = (uint64_t)lo;
{LOG_GRID_CPP.replace("(hi)", "hi_").replace("(lo)", "lo_")}
    return lg;
""")
def log_grid(lo: wp.uint32, hi: wp.uint32) -> wp.float64:
    """log(uniform_open01(lo, hi)) as the normals compute it (tests)."""
    ...


@wp.func_native(f"""
{SIN_COS_TURNS_CPP}
    return wp::vec_t<2, wp::float64>(sin_v, cos_v);
""")
def sin_cos_turns(u: wp.float64) -> wp.vec2d:
    """(sin, cos) of 2 pi u for u in [0, 1) as the normals compute it (tests)."""
    ...
