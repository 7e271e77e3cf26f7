"""Counter-based random numbers for Warp kernels: Philox4x32-10 (Salmon et al., SC'11; Random123).

A draw is a pure function of (key, counter), so any (ship, step, stream) value can be recomputed
anywhere, in any launch, on any device, without carried RNG state. The numpy twin in
``fleetins.engine.physics.philox`` (which also declares the random-number domains) is the reference:
its Philox words and uniforms are bit-identical to these; its normals (numpy's log, sin, cos) agree
with `normal_pair` to a few units in the last place.

Normals: Box-Muller, r = sqrt(-2 log u1) and the angle 2 pi u2: the angle library-free
(`SIN_COS_TURNS_CPP`), the log library-free on the CPU and CUDA's own on a GPU (`LOG_GRID_CPP`).
They are native C++ (`wp.func_native`) so that a sensor's several streams of one update
(`normal_lanes6`) are real loops: on the CPU the compiler runs the Philox rounds and the Box-Muller
of the lanes as SIMD instructions (the six white-noise streams of an update: 148 -> 70 ns on the dev
VM, BENCHMARKS.md); on CUDA each thread runs the lanes one after the other, as before. Every draw,
alone (`normal_pair`) or in lanes, is the same code and the same bits on one device."""

import math

import warp as wp

from fleetins.engine.physics import philox

wp.set_module_options({"enable_backward": False})

vec4u = wp.types.vector(length=4, dtype=wp.uint32)

# Fragments of C++ that `_normals_cpp` composes (per lane: Philox words W0..W3 in uint64 lanes, then
# Box-Muller); the tested entry points `philox4x32_10`, `uniform_open01`, `log_grid` and
# `sin_cos_turns` are the same fragments.

UNIFORM_CPP = """
        // u = uniform_open01(lo, hi): (x + 1/2) 2^-52, x the top 52 bits of (hi, lo)
        double u = ((double)((((hi) << 32) | (lo)) >> 12) + 0.5) * 2.220446049250313e-16;
"""

LOG_GRID_CPP = """
        // lg = log(u1), u1 = (2x + 1) 2^-53 the open-grid uniform of (hi, lo) (uniform_open01).
#if defined(__CUDA_ARCH__)
        // CUDA: the device's log (inline code; the CPU's series below would add a double division
        // per normal)
%(uniform)s        double lg = log(u);
#else
        // CPU, library-free so that the lanes vectorize: n = 2x + 1 < 2^53 converts exactly; its
        // exponent e and mantissa m in [1, 2) are read from the bits, m moved into [sqrt(1/2),
        // sqrt(2)), and log m = 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.172, by its series to
        // s^21 (the first omitted term is below 2^-54 of the sum); log 2 in fdlibm's two parts
        uint64_t n = (((((hi) << 32) | (lo)) >> 12) << 1) | 1ull;
        uint64_t bits = __builtin_bit_cast(uint64_t, (double)n);
        int64_t e = (int64_t)(bits >> 52) - 1023;
        double m = __builtin_bit_cast(double,
                                      (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull);
        bool big = m > 1.4142135623730951;
        m = big ? 0.5 * m : m;
        double k = (double)(big ? e - 52 : e - 53);
        double s = (m - 1.0) / (m + 1.0);
        double z = s * s;
        double p = %(log_poly)s;
        double lg = k * 6.93147180369123816490e-01
                    + ((2.0 * s + s * (z * p)) + k * 1.90821492927058770002e-10);
#endif
"""

SIN_COS_TURNS_CPP = """
        // (sin_v, cos_v) of 2 pi u, branch-free: the nearest quarter turn q is removed exactly (4u
        // - q exact), the remainder |a| <= pi/4 goes through Taylor polynomials (truncated below
        // 1e-19), and the quarter turns come back as a swap and signs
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
    "uniform": UNIFORM_CPP.lstrip("\n"),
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
    """C++ body of the normals of `lanes` consecutive streams. Philox4x32-10 with each 32-bit word
    in a uint64 (the products are 32 x 32 -> 64 bits, so the CPU's vector multiply takes them),
    rounds over all lanes on the CPU (word arrays, the lane loop innermost, so it is vectorized),
    one lane at a time on CUDA (registers)."""
    box_muller = (
        LOG_GRID_CPP.replace("(hi)", "W1").replace("(lo)", "W0")
        + "        {   // the angle's uniform in a scope of its own (CUDA's log above declares "
        "one)\n"
        + UNIFORM_CPP.replace("(hi)", "W3").replace("(lo)", "W2")
        + SIN_COS_TURNS_CPP
        + "        double rad = sqrt(-2.0 * lg);\n"
        + "        out.c[2 * j] = rad * cos_v;\n        out.c[2 * j + 1] = rad * sin_v;\n"
        + "        }\n"
    )
    start = """
        uint64_t W0 = (uint64_t)step & LO;
        uint64_t W1 = (uint64_t)(uint32_t)(stream0 + (uint32_t)j);
        uint64_t W2 = (uint64_t)ship & LO;
        uint64_t W3 = ((uint64_t)ship >> 32) & LO;"""
    arrays = {f"W{i}": f"w{i}[j]" for i in range(4)}
    padded = (
        1 if lanes == 1 else 4 * ((lanes + 3) // 4)
    )  # whole 256-bit vectors of lanes (the extra ones unused)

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
        for (int r = 0; r < 10; ++r) {{{_ROUND_CPP}{_BUMP_CPP}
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
    """normal_pair of the six streams stream0 .. stream0 + 5 of one (ship, step): stream0 + j's pair
    at components 2 j, 2 j + 1."""
    ...


@wp.func_native(f"""
    const uint64_t LO = 0xFFFFFFFFull;
    uint64_t W0 = ctr.c[0], W1 = ctr.c[1], W2 = ctr.c[2], W3 = ctr.c[3];
    uint64_t ka = (uint64_t)key.c[0], kb = (uint64_t)key.c[1];
    for (int r = 0; r < 10; ++r) {{{_ROUND_CPP}{_BUMP_CPP}
    }}
    return wp::vec_t<4, wp::uint32>((wp::uint32)W0, (wp::uint32)W1, (wp::uint32)W2, (wp::uint32)W3);
""")
def philox4x32_10(ctr: vec4u, key: wp.vec2ui) -> vec4u:
    """Philox4x32-10 of one counter (ctr[0] the lowest word) under `key`, as the normals compute it
    (tests)."""
    ...


@wp.func_native(f"""
    uint64_t hi_ = (uint64_t)hi, lo_ = (uint64_t)lo;
{UNIFORM_CPP.replace("(hi)", "hi_").replace("(lo)", "lo_")}
    return u;
""")
def uniform_open01(lo: wp.uint32, hi: wp.uint32) -> wp.float64:
    """Uniform in (0, 1) on the grid (x + 1/2) 2^-52, x the top 52 bits of (hi, lo), as the normals
    compute it.

    52 rather than 53 bits: (x + 1/2) 2^-53 is not representable for x >= 2^52 and the
    largest x would round to exactly 1.0; on the 52-bit grid every value is exact and
    the range is [2^-53, 1 - 2^-53].
    """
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
