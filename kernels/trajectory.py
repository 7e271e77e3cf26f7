"""Ship trajectory generator: analytic motion truth in t, integrated position truth, exact IMU
increments.

Attitude = mean + sum of sinusoids on roll, pitch and yaw (seed eq. 2) on top of the segment course;
linear oscillation (surge, sway, heave) adds to the mean motion. A [sea] adds an irregular sea
(engine/physics/sea.py; each ship its own component frequencies, directions and phases): its six
channels are a C2 piecewise quintic Hermite in time through the exact sum of its wave components at
knots every `sea_knot_subs` sub-intervals (value, first and second derivative), and that spline is
the truth. A knot interval's coefficients are a pure function of (ship, knot): each ship keeps those
of its current interval in a cache (`sea_cache_*`, tagged with the knot) and recomputes them when
the interval changes, so any chunking or restart gives the same bits. (Carrying them in TruthState
instead made the per-ship kernel about 1.5x slower on the CPU for every scenario: Warp passes and
returns structs by value, and TruthState goes into and out of every sub-interval.) Two velocity
models: "body" (seed eq. 4, V^n = C_b^n V^b, the track swings with the attitude) and "course"
(velocity along the course over ground in the level track frame).
The mean motion (`mean_at`) is one of: a chain of segments of constant acceleration and turn rate
(STEP, the seed's); the same segments joined by C2 transitions, speed and course polynomials in time
per piece (SMOOTH); or a C2 cubic spline of latitude, longitude and heading in time (TRACK, imported
or waypoint tracks). With a lever arm the truth is that of the IMU point (`lever_arm_point`): the
centre of rotation's velocity plus the lever-arm velocity, and their exact derivative.

Position truth integrates d(lat, lon, h)/dt with 4-point Lobatto IIIA collocation per IMU
sub-interval (order 6) and compensated summation, so it is accurate to rounding. The IMU increments
are the same quadrature of the analytic body rate (seed eq. 6-7) and specific force (seed eq. 10-11)
over each sub-interval, so an error-free IMU carries no generation error. The truth advances one
strapdown update (two sub-intervals, six new nodes) at a time (`truth_update`): the sinusoids' and
the attitude's sin/cos are evaluated at the update's end only, every other node of the update by
exact angle addition (the sinusoids, with per-term constants) or the series shift (the attitude, the
course, sub-interval 1's end latitude) from it, re-anchored every update so rounding does not
accumulate. Where the motion is slow enough (engine/build/motion.py `truth_rule`, a bound on the
rule's error; the seed's sinusoids at 2 ms), a 5-point Lobatto IIIA rule over the whole update
replaces the two 4-point ones (`collocate5`): its middle node is the sub-interval boundary, so four
new nodes per update instead of six give both sub-intervals' increments (the degree-4 interpolant
integrated over each half) and both end states.

The functions that depend on the kind of motion (mean motion, velocity model, sea, lever arm) are
built per `MotionKind` by `truth_model`: a kernel compiled for the scenario's kind holds those
choices as constants; the generic kind reads them from the Motion struct at run time."""

import functools
import math
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import warp as wp

from fleetins.engine.physics.choices import MeanMotion, TruthRule, VelocityModel

from .compensated import compensated_add
from .earth import (
    ONE_MINUS_E2,
    WGS84_A,
    WGS84_E2,
    earth_point,
    earth_rate_ned,
    gravity_ned,
    position_rate,
    shifted_trig,
    transport_rate_ned,
)

wp.set_module_options({"enable_backward": False})

CHANNEL_INDEX = {"roll": 0, "pitch": 1, "yaw": 2, "surge": 3, "sway": 4, "heave": 5}
vec6d = wp.types.vector(length=6, dtype=wp.float64)  # the six channels, in CHANNEL_INDEX order


def _lobatto4():
    """Nodes, weights and Lobatto IIIA matrix of the 4-point Gauss-Lobatto rule on [0, 1]."""
    r5 = math.sqrt(5.0)
    c = np.array([0.0, (5.0 - r5) / 10.0, (5.0 + r5) / 10.0, 1.0])
    # A[i, j] = integral_0^{c_i} l_j(s) ds with l_j the Lagrange basis on the nodes (collocation
    # condition C(4)).
    vander = np.vander(c, 4, increasing=True)  # vander[j, k] = c_j^k
    powers = np.array([[ci ** (k + 1) / (k + 1) for k in range(4)] for ci in c])
    a = np.linalg.solve(vander.T, powers.T).T
    return c, a[3].copy(), a


_C, _B, _A = _lobatto4()
LOBATTO_C = _C


def _lobatto5():
    """Nodes and Lobatto IIIA matrix of the 5-point Gauss-Lobatto rule on [0, 1]; its middle node is
    1/2, so row 2 of the matrix holds the weights of the integral over the first half (of the
    degree-4 interpolant)."""
    r = math.sqrt(3.0 / 7.0)
    c = np.array([0.0, (1.0 - r) / 2.0, 0.5, (1.0 + r) / 2.0, 1.0])
    vander = np.vander(c, 5, increasing=True)
    powers = np.array([[ci ** (k + 1) / (k + 1) for k in range(5)] for ci in c])
    return c, np.linalg.solve(vander.T, powers.T).T


LOBATTO5_C, _A5 = _lobatto5()
_W5_SECOND = _A5[4] - _A5[2]  # weights of the second half's integral
L5_NODE1 = wp.constant(
    wp.float64(2.0 * LOBATTO5_C[1])
)  # interior node times, in sub-intervals from the start
L5_NODE3 = wp.constant(wp.float64(2.0 * LOBATTO5_C[3]))
# A5_ij = _A5[i, j] (i = 1..4; row 4 the full rule's weights, row 2 the first half's); W5_j the
# second half's
for _i in range(1, 5):
    for _j in range(5):
        globals()[f"A5_{_i}{_j}"] = wp.constant(wp.float64(_A5[_i, _j]))
for _j in range(5):
    globals()[f"W5_{_j}"] = wp.constant(wp.float64(_W5_SECOND[_j]))

C2 = wp.constant(wp.float64(_C[1]))
C3 = wp.constant(wp.float64(_C[2]))
B0 = wp.constant(wp.float64(_B[0]))
B1 = wp.constant(wp.float64(_B[1]))
A10 = wp.constant(wp.float64(_A[1, 0]))
A11 = wp.constant(wp.float64(_A[1, 1]))
A12 = wp.constant(wp.float64(_A[1, 2]))
A13 = wp.constant(wp.float64(_A[1, 3]))
A20 = wp.constant(wp.float64(_A[2, 0]))
A21 = wp.constant(wp.float64(_A[2, 1]))
A22 = wp.constant(wp.float64(_A[2, 2]))
A23 = wp.constant(wp.float64(_A[2, 3]))


# columns of Motion.term_par and Motion.ship_start
TERM_AMPLITUDE = wp.constant(0)
TERM_OMEGA = wp.constant(1)
TERM_PHASE = wp.constant(2)
# cos/sin of w d for the distances d back from an update's end to its other nodes (sub-interval 2's
# interior nodes, sub-interval 1's end and interior nodes), as fractions of the sub-interval hs
TERM_BACK2A = wp.constant(3)
TERM_BACK2B = wp.constant(5)
TERM_BACK1E = wp.constant(7)
TERM_BACK1A = wp.constant(9)
TERM_BACK1B = wp.constant(11)
# and for the 5-point rule over the update (TruthRule.LOBATTO5): its nodes 3 and 1 (its node 2 is
# sub-interval 1's end, TERM_BACK1E)
TERM_BACK5_3 = wp.constant(13)
TERM_BACK5_1 = wp.constant(15)
TERM_BACK_DISTANCES = {
    3: 1.0 - _C[1],
    5: 1.0 - _C[2],
    7: 1.0,
    9: 2.0 - _C[1],
    11: 2.0 - _C[2],
    13: 2.0 - 2.0 * LOBATTO5_C[3],
    15: 2.0 - 2.0 * LOBATTO5_C[1],
}
TERM_COLUMNS = 17
SHIP_LAT0 = wp.constant(0)
SHIP_LON0 = wp.constant(1)
SHIP_H0 = wp.constant(2)
SHIP_COURSE0 = wp.constant(3)


@wp.struct
class Motion:
    """Scenario motion shared by the fleet, plus the per-ship initial state and phase offsets."""

    velocity_model: wp.int32
    truth_rule: wp.int32  # TruthRule
    roll_mean: wp.float64
    pitch_mean: wp.float64
    yaw_mean: wp.float64
    n_terms: wp.int32
    n_angle_terms: wp.int32  # terms 0 .. n_angle_terms - 1 drive roll, pitch, yaw; the rest surge,
    # sway, heave Few arrays, packed: Warp passes this struct by value to every @wp.func, and each
    # array descriptor is ~60 B (12 unused arrays more slowed the per-ship kernel by 30% on the CPU,
    # measured)
    term_vec: wp.array2d(
        dtype=wp.vec3d
    )  # [term, 0]: one-hot of roll, pitch, yaw it drives; [term, 1]: surge,
    # sway, heave (or zero)
    term_par: wp.array2d(
        dtype=wp.float64
    )  # [term, TERM_*]: amplitude, omega, phase, cos/sin of w d h for the
    # TERM_BACK_DISTANCES d (an update's end node back to its other nodes)
    n_segments: wp.int32
    seg_t0: wp.array(dtype=wp.float64)
    ship_start: wp.array2d(dtype=wp.float64)  # [launch-local ship, SHIP_*]: lat0, lon0, h0, course0
    ship_phase: wp.array2d(dtype=wp.float64)  # [ship, term] phase offset
    mean_model: wp.int32  # MeanMotion
    poly_degree: wp.int32  # highest power in seg_poly (1 STEP, 6 SMOOTH, 3 TRACK)
    seg_poly: wp.array3d(
        dtype=wp.float64
    )  # [piece, row, power] in t - seg_t0: STEP and SMOOTH rows speed and
    # course change accumulated before the piece (STEP: start value and constant rate); TRACK rows
    # latitude, longitude (offsets from track_lat0/lon0), heading
    track_lat0: wp.float64
    track_lon0: wp.float64
    track_h: wp.float64  # the height the track's velocities are taken at
    lever_on: wp.int32
    lever_arm: wp.vec3d  # IMU position from the centre of rotation, body axes (m)
    sea_on: wp.int32
    sea_n: wp.int32  # wave components
    sea_knot_subs: wp.int64  # sub-intervals per knot interval
    sea_hs: wp.float64  # the sub-interval (knot j at float64(j * sea_knot_subs) * sea_hs)
    sea_knot_dt: wp.float64  # knot interval, s
    sea_inv_knot_dt: wp.float64
    # each ship's own components (engine/physics/sea.py `ship_draws`): [ship, component] encounter
    # frequency and phase, [ship, component, 0 / 1] the six channels' coefficients, channel = sum_j
    # [ship, j, 0] cos(arg) - [ship, j, 1] sin(arg)
    sea_omega: wp.array2d(dtype=wp.float64)
    sea_wave: wp.array3d(dtype=vec6d)
    sea_phase: wp.array2d(dtype=wp.float64)
    sea_cache_knot: wp.array(dtype=wp.int64)  # [ship] knot interval held in the cache (-1: none)
    sea_cache_t0: wp.array(dtype=wp.float64)  # [ship] its start time
    sea_cache: wp.array2d(
        dtype=vec6d
    )  # [ship, k < 6] its coefficients c_k of tau^k; [ship, 6 + 0..2]
    # the exact value, rate, accel at its end knot


@wp.struct
class Kinematics:
    rpy: wp.vec3d  # roll, pitch, heading (rad)
    cbn: wp.mat33d  # C_b^n
    w_nb_b: wp.vec3d  # body rate relative to the navigation frame (seed eq. 6)
    vel: wp.vec3d  # NED ground velocity
    acc: wp.vec3d  # time derivative of the NED velocity components


@wp.struct
class TruthNode:
    """Truth at one quadrature node: what the position quadrature and the IMU increments need."""

    sin_lat: wp.float64
    cos_lat: wp.float64
    h: wp.float64
    r_meridian: wp.float64  # R_M + h
    pos_rate: wp.vec3d  # d(lat, lon, h)/dt
    w_ib_b: wp.vec3d  # true body angular rate w.r.t. inertial space
    f_b: wp.vec3d  # true specific force in body axes
    vel: wp.vec3d
    rpy: wp.vec3d


@wp.struct
class TruthState:
    lat: wp.float64
    lon: wp.float64
    h: wp.float64
    lat_c: wp.float64  # compensated-summation residues
    lon_c: wp.float64
    h_c: wp.float64
    segment: wp.int32
    node: TruthNode  # truth at the current time, start node of the next sub-interval


@wp.func
def segment_at(m: Motion, seg: wp.int32, t: wp.float64):
    """Segment holding time t, searched forward from seg (time only advances)."""
    s = seg
    while s + 1 < m.n_segments and t >= m.seg_t0[s + 1]:
        s = s + 1
    return s


@wp.struct
class Oscillation:
    """Sum of the sinusoids at one instant: angles (roll, pitch, yaw incl. means), their rates,
    linear velocity and acceleration of surge, sway, heave."""

    angle: wp.vec3d
    rate: wp.vec3d
    lin_vel: wp.vec3d
    lin_acc: wp.vec3d


@wp.func
def oscillation_zero(m: Motion):
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    o = Oscillation()
    o.angle = wp.vec3d(m.roll_mean, m.pitch_mean, m.yaw_mean)
    o.rate = zero
    o.lin_vel = zero
    o.lin_acc = zero
    return o


@wp.func
def oscillation_add(
    o: Oscillation,
    w_angle: wp.vec3d,
    w_lin: wp.vec3d,
    amp: wp.float64,
    om: wp.float64,
    c: wp.float64,
    s: wp.float64,
):
    """Add A cos(arg) (cos(arg) = c, sin(arg) = s) to the channel selected by the one-hot weights:
    branch-free."""
    r = o
    r.angle = o.angle + (amp * c) * w_angle
    r.rate = o.rate - (amp * om * s) * w_angle
    r.lin_vel = o.lin_vel - (amp * om * s) * w_lin
    r.lin_acc = o.lin_acc - (amp * om * om * c) * w_lin
    return r


@wp.func
def sea_knot_time(m: Motion, knot: wp.int64):
    return wp.float64(knot * m.sea_knot_subs) * m.sea_hs


@wp.struct
class SeaExact:
    value: vec6d
    rate: vec6d
    accel: vec6d


@wp.func
def sea_exact(m: Motion, ship: wp.int32, t: wp.float64):
    """The exact sum of the sea's components at t: channel values and their first and second
    derivatives."""
    e = SeaExact()
    for j in range(m.sea_n):
        om = m.sea_omega[ship, j]
        arg = om * t + m.sea_phase[ship, j]
        c = wp.cos(arg)
        s = wp.sin(arg)
        wc = m.sea_wave[ship, j, 0]
        ws = m.sea_wave[ship, j, 1]
        v = c * wc - s * ws
        e.value = e.value + v
        e.rate = e.rate - om * (s * wc + c * ws)
        e.accel = e.accel - (om * om) * v
    return e


@wp.func
def sea_ensure(m: Motion, ship: wp.int32, knot: wp.int64):
    """The ship's cache holds knot interval `knot`: the quintic Hermite through the exact values and
    first and second derivatives at its two ends (computed when the cache holds another
    interval)."""
    held = m.sea_cache_knot[ship]
    if held != knot:
        t0 = sea_knot_time(m, knot)
        a = SeaExact()
        if held == knot - wp.int64(1) and held >= wp.int64(
            0
        ):  # the same bits as sea_exact(m, ship, t0)
            a.value = m.sea_cache[ship, 6]
            a.rate = m.sea_cache[ship, 7]
            a.accel = m.sea_cache[ship, 8]
        else:
            a = sea_exact(m, ship, t0)
        b = sea_exact(m, ship, sea_knot_time(m, knot + wp.int64(1)))
        m.sea_cache[ship, 6] = b.value
        m.sea_cache[ship, 7] = b.rate
        m.sea_cache[ship, 8] = b.accel
        h = m.sea_knot_dt
        dq = b.value - a.value
        d0 = h * a.rate
        d1 = h * b.rate
        s0 = (h * h) * a.accel
        s1 = (h * h) * b.accel
        m.sea_cache[ship, 0] = a.value
        m.sea_cache[ship, 1] = d0
        m.sea_cache[ship, 2] = wp.float64(0.5) * s0
        m.sea_cache[ship, 3] = (
            wp.float64(10.0) * dq
            - wp.float64(6.0) * d0
            - wp.float64(4.0) * d1
            - wp.float64(1.5) * s0
            + wp.float64(0.5) * s1
        )
        m.sea_cache[ship, 4] = (
            wp.float64(-15.0) * dq
            + wp.float64(8.0) * d0
            + wp.float64(7.0) * d1
            + wp.float64(1.5) * s0
            - s1
        )
        m.sea_cache[ship, 5] = (
            wp.float64(6.0) * dq
            - wp.float64(3.0) * d0
            - wp.float64(3.0) * d1
            - wp.float64(0.5) * s0
            + wp.float64(0.5) * s1
        )
        m.sea_cache_t0[ship] = t0
        m.sea_cache_knot[ship] = knot


@wp.func
def sea_knot_at(m: Motion, t: wp.float64):
    """Index of the knot interval that starts at or before t and ends after it (t = float64(index) *
    hs gives the knot of sub-interval `index`, by the same float products)."""
    j = wp.int64(t * m.sea_inv_knot_dt)
    while sea_knot_time(m, j + wp.int64(1)) <= t:
        j = j + wp.int64(1)
    while j > wp.int64(0) and sea_knot_time(m, j) > t:
        j = j - wp.int64(1)
    return j


@wp.func
def sea_add(o: Oscillation, m: Motion, ship: wp.int32, t: wp.float64):
    """Add the cached spline's angles and rates (roll, pitch, yaw) and linear velocity and
    acceleration at t."""
    tau = (t - m.sea_cache_t0[ship]) * m.sea_inv_knot_dt
    c1 = m.sea_cache[ship, 1]
    c2 = m.sea_cache[ship, 2]
    c3 = m.sea_cache[ship, 3]
    c4 = m.sea_cache[ship, 4]
    c5 = m.sea_cache[ship, 5]
    v = ((((c5 * tau + c4) * tau + c3) * tau + c2) * tau + c1) * tau + m.sea_cache[ship, 0]
    d = (
        ((wp.float64(5.0) * tau * c5 + wp.float64(4.0) * c4) * tau + wp.float64(3.0) * c3) * tau
        + wp.float64(2.0) * c2
    ) * tau + c1
    dd = (
        (wp.float64(20.0) * tau * c5 + wp.float64(12.0) * c4) * tau + wp.float64(6.0) * c3
    ) * tau + wp.float64(2.0) * c2
    k1 = m.sea_inv_knot_dt
    k2 = k1 * k1
    r = o
    r.angle = o.angle + wp.vec3d(v[0], v[1], v[2])
    r.rate = o.rate + k1 * wp.vec3d(d[0], d[1], d[2])
    r.lin_vel = o.lin_vel + k1 * wp.vec3d(d[3], d[4], d[5])
    r.lin_acc = o.lin_acc + k2 * wp.vec3d(dd[3], dd[4], dd[5])
    return r


@wp.func
def sea_angle_acc(m: Motion, ship: wp.int32, t: wp.float64):
    """Second derivative of the cached spline's roll, pitch and yaw at t (the lever arm's angular
    acceleration)."""
    tau = (t - m.sea_cache_t0[ship]) * m.sea_inv_knot_dt
    dd = (
        (wp.float64(20.0) * tau * m.sea_cache[ship, 5] + wp.float64(12.0) * m.sea_cache[ship, 4])
        * tau
        + wp.float64(6.0) * m.sea_cache[ship, 3]
    ) * tau + wp.float64(2.0) * m.sea_cache[ship, 2]
    k2 = m.sea_inv_knot_dt * m.sea_inv_knot_dt
    return k2 * wp.vec3d(dd[0], dd[1], dd[2])


@wp.struct
class OscillationNodes:
    mid1: Oscillation
    mid2: Oscillation
    end: Oscillation


@wp.struct
class UpdateOscillation:
    first: OscillationNodes  # sub-interval 1 of an update
    second: OscillationNodes


@wp.struct
class TermPhasors:
    """(cos, sin) of one sinusoid's argument at the six new nodes of an update."""

    end2: wp.vec2d  # the update's end
    mid2a: wp.vec2d  # sub-interval 2's interior nodes
    mid2b: wp.vec2d
    end1: wp.vec2d  # sub-interval 1's end
    mid1a: wp.vec2d
    mid1b: wp.vec2d


@wp.struct
class OscillationNodes5:
    """The oscillation at the four new nodes of an update under the 5-point rule
    (TruthRule.LOBATTO5)."""

    n1: Oscillation
    n2: Oscillation  # sub-interval 1's end
    n3: Oscillation
    end: Oscillation


@wp.struct
class TermPhasors5:
    """(cos, sin) of one sinusoid's argument at the four new nodes of an update under the 5-point
    rule."""

    end: wp.vec2d
    n3: wp.vec2d
    n2: wp.vec2d
    n1: wp.vec2d


@wp.func
def rotated_back(p: wp.vec2d, m: Motion, term: wp.int32, column: wp.int32):
    """(cos, sin) of (arg - w d) from those of arg, with cos/sin(w d) for one of the
    TERM_BACK_DISTANCES d."""
    k0 = m.term_par[term, column]
    k1 = m.term_par[term, column + 1]
    return wp.vec2d(p[0] * k0 + p[1] * k1, p[1] * k0 - p[0] * k1)


# the update-end (cos, sin) of the first PHASOR_TERMS sinusoids are evaluated before the node sums
# start: a libm call saves and restores every live register, and inside the sums the four or six
# nodes' accumulators are live
PHASOR_TERMS = 8
vec_phasors = wp.types.vector(length=2 * PHASOR_TERMS, dtype=wp.float64)


@wp.func
def end_phasor(m: Motion, ship: wp.int32, term: wp.int32, t_end: wp.float64):
    """(cos, sin) of one sinusoid's argument at the update's end t_end: one sin/cos per term and
    update, the other nodes by exact angle addition from it (re-anchored every update, so rounding
    does not accumulate)."""
    arg = (
        m.term_par[term, TERM_OMEGA] * t_end
        + m.term_par[term, TERM_PHASE]
        + m.ship_phase[ship, term]
    )
    return wp.vec2d(wp.cos(arg), wp.sin(arg))


@wp.func
def end_phasors(m: Motion, ship: wp.int32, t_end: wp.float64):
    """end_phasor of terms 0 .. min(n_terms, PHASOR_TERMS) - 1, term i at components 2 i, 2 i +
    1."""
    e = vec_phasors()
    for i in range(wp.min(m.n_terms, PHASOR_TERMS)):
        p = end_phasor(m, ship, i, t_end)
        e[2 * i] = p[0]
        e[2 * i + 1] = p[1]
    return e


@wp.func
def phasor_at_end(m: Motion, ship: wp.int32, term: wp.int32, t_end: wp.float64, ends: vec_phasors):
    """A term's end phasor: from `ends` (end_phasors), or evaluated now beyond the first
    PHASOR_TERMS."""
    if term < PHASOR_TERMS:
        return wp.vec2d(ends[2 * term], ends[2 * term + 1])
    return end_phasor(m, ship, term, t_end)


@wp.func
def term_phasors(m: Motion, term: wp.int32, end: wp.vec2d):
    """A term's phasors at the six new nodes of an update from the one at its end."""
    p = TermPhasors()
    p.end2 = end
    p.mid2a = rotated_back(p.end2, m, term, TERM_BACK2A)
    p.mid2b = rotated_back(p.end2, m, term, TERM_BACK2B)
    p.end1 = rotated_back(p.end2, m, term, TERM_BACK1E)
    p.mid1a = rotated_back(p.end2, m, term, TERM_BACK1A)
    p.mid1b = rotated_back(p.end2, m, term, TERM_BACK1B)
    return p


@wp.func
def term_phasors5(m: Motion, term: wp.int32, end: wp.vec2d):
    """term_phasors at the 5-point rule's nodes (the end and sub-interval 1's end by the same
    operations)."""
    p = TermPhasors5()
    p.end = end
    p.n3 = rotated_back(p.end, m, term, TERM_BACK5_3)
    p.n2 = rotated_back(p.end, m, term, TERM_BACK1E)
    p.n1 = rotated_back(p.end, m, term, TERM_BACK5_1)
    return p


@wp.func
def oscillation_add_angle(
    o: Oscillation, w_angle: wp.vec3d, amp: wp.float64, om: wp.float64, p: wp.vec2d
):
    """oscillation_add of a term that drives roll, pitch or yaw ((cos, sin) of its argument in
    p)."""
    r = o
    r.angle = o.angle + (amp * p[0]) * w_angle
    r.rate = o.rate - (amp * om * p[1]) * w_angle
    return r


@wp.func
def oscillation_add_linear(
    o: Oscillation, w_lin: wp.vec3d, amp: wp.float64, om: wp.float64, p: wp.vec2d
):
    """oscillation_add of a term that drives surge, sway or heave."""
    r = o
    r.lin_vel = o.lin_vel - (amp * om * p[1]) * w_lin
    r.lin_acc = o.lin_acc - (amp * om * om * p[0]) * w_lin
    return r


@wp.struct
class Trig:
    """sin/cos of roll, pitch, heading and course."""

    roll: wp.vec2d
    pitch: wp.vec2d
    heading: wp.vec2d
    course: wp.vec2d


@wp.func
def sin_cos(a: wp.float64):
    return wp.vec2d(wp.sin(a), wp.cos(a))


@wp.func
def sin_cos_near(base: wp.vec2d, delta: wp.float64, a: wp.float64):
    """sin/cos of a = base angle + delta: by the series shift when delta is small, else directly."""
    if wp.abs(delta) < wp.float64(0.02):
        return shifted_trig(base[0], base[1], delta)
    return sin_cos(a)


@wp.struct
class Mean:
    """The mean motion at one instant: course (the heading the oscillation's yaw adds to) and its
    first two derivatives; speed along it and its rate (STEP, SMOOTH); or the NED velocity and its
    rate (TRACK)."""

    course: wp.float64
    rate: wp.float64
    rate_dot: wp.float64
    speed: wp.float64
    accel: wp.float64
    vel: wp.vec3d
    acc: wp.vec3d


@wp.func
def poly_at(m: Motion, seg: wp.int32, row: wp.int32, tau: wp.float64):
    """Value, first and second derivative of a piece's polynomial (Horner)."""
    top = m.poly_degree
    p = m.seg_poly[seg, row, top]
    p1 = wp.float64(0.0)
    p2 = wp.float64(0.0)
    for j in range(top - 1, -1, -1):
        p2 = p2 * tau + p1
        p1 = p1 * tau + p
        p = p * tau + m.seg_poly[seg, row, j]
    return wp.vec3d(p, p1, wp.float64(2.0) * p2)


@wp.func
def track_velocity(m: Motion, lat: wp.vec3d, lon: wp.vec3d):
    """NED velocity and its rate of a point following latitude and longitude in time at height
    track_h: v_N = (R_M + h) L', v_E = (R_N + h) cos L l', with the radii's derivatives along L
    (WGS-84)."""
    sl = wp.sin(lat[0])
    cl = wp.cos(lat[0])
    one = wp.float64(1.0)
    w = one - WGS84_E2 * sl * sl
    rn = WGS84_A / wp.sqrt(w)
    rm = rn * ONE_MINUS_E2 / w
    k = WGS84_E2 * sl * cl / w
    drn = rn * k  # dR_N/dL
    drm = wp.float64(3.0) * rm * k  # dR_M/dL
    h = m.track_h
    vel = wp.vec3d((rm + h) * lat[1], (rn + h) * cl * lon[1], wp.float64(0.0))
    acc = wp.vec3d(
        drm * lat[1] * lat[1] + (rm + h) * lat[2],
        (drn * cl - (rn + h) * sl) * lat[1] * lon[1] + (rn + h) * cl * lon[2],
        wp.float64(0.0),
    )
    return vel, acc


@wp.func
def body_rate_derivative(
    o: Oscillation, angle_acc: wp.vec3d, tr: Trig, heading_rate: wp.float64, heading_acc: wp.float64
):
    """d/dt of seed eq. 6's w_nb^b from the Euler angles' first and second derivatives."""
    sr = tr.roll[0]
    cr = tr.roll[1]
    sp = tr.pitch[0]
    cp = tr.pitch[1]
    dr = o.rate[0]
    dp = o.rate[1]
    return wp.vec3d(
        angle_acc[0] - heading_acc * sp - heading_rate * dp * cp,
        angle_acc[1] * cr
        - dp * dr * sr
        + heading_acc * sr * cp
        + heading_rate * (dr * cr * cp - dp * sr * sp),
        -angle_acc[1] * sr
        - dp * dr * cr
        + heading_acc * cr * cp
        - heading_rate * (dr * sr * cp + dp * cr * sp),
    )


@wp.func
def level_rotate(course: wp.vec2d, v: wp.vec3d):
    """R_z(course) v for course = (sin, cos): the rotation about the down axis written out, so its
    zero and unit entries cost no flops (the same bits as the 3x3 product)."""
    return wp.vec3d(course[1] * v[0] - course[0] * v[1], course[0] * v[0] + course[1] * v[1], v[2])


@wp.func
def turn_cross(rate: wp.float64, v: wp.vec3d):
    """(0, 0, rate) x v written out."""
    return wp.vec3d(-(rate * v[1]), rate * v[0], wp.float64(0.0))


@wp.func
def lever_arm_point(k: Kinematics, w_dot: wp.vec3d, lever: wp.vec3d):
    """Kinematics of the IMU point at `lever` (body axes) from those of the centre of rotation:
    velocity plus d/dt (C_b^n l) = C_b^n (w x l), its rate plus C_b^n (w' x l + w x (w x l)), w =
    w_nb^b (NED components)."""
    r = k
    wl = wp.cross(k.w_nb_b, lever)
    r.vel = k.vel + k.cbn * wl
    r.acc = k.acc + k.cbn * (wp.cross(w_dot, lever) + wp.cross(k.w_nb_b, wl))
    return r


@wp.struct
class KinematicsNodes:
    mid1: Kinematics
    mid2: Kinematics
    end: Kinematics


@wp.struct
class KinematicsNodes5:
    """Kinematics at the four new nodes of an update under the 5-point rule."""

    n1: Kinematics
    n2: Kinematics  # sub-interval 1's end
    n3: Kinematics
    end: Kinematics


@wp.struct
class UpdateKinematics:
    first: KinematicsNodes  # sub-interval 1 of an update
    second: KinematicsNodes


@wp.func
def truth_node(k: Kinematics, sin_lat: wp.float64, cos_lat: wp.float64, h: wp.float64):
    """IMU truth at one instant: seed eq. 7 (body rate) and eq. 10-11 (specific force by the
    Coriolis theorem)."""
    p = earth_point(sin_lat, cos_lat, h)
    w_ie = earth_rate_ned(p)
    w_en = transport_rate_ned(p, k.vel)
    cnb = wp.transpose(k.cbn)
    n = TruthNode()
    n.sin_lat = sin_lat
    n.cos_lat = cos_lat
    n.h = h
    n.r_meridian = p.r_meridian
    n.pos_rate = position_rate(p, k.vel)
    n.w_ib_b = k.w_nb_b + cnb * (w_ie + w_en)
    n.f_b = cnb * (k.acc + wp.cross(wp.float64(2.0) * w_ie + w_en, k.vel) - gravity_ned(p))
    n.vel = k.vel
    n.rpy = k.rpy
    return n


@wp.struct
class SubInterval:
    """IMU truth increments over one sub-interval and the truth state at its end."""

    dtheta: wp.vec3d
    dv: wp.vec3d
    state: TruthState


@wp.struct
class UpdateTruth:
    """The two sub-intervals of one strapdown update."""

    first: SubInterval
    second: SubInterval


@wp.func
def advanced_position(st: TruthState, incr: wp.vec3d, s: wp.int32):
    """A TruthState at st's position plus incr (d lat, d lon, d h) by compensated summation, in
    segment s; its node is the caller's to set."""
    new = TruthState()
    lat, lat_c = compensated_add(st.lat, st.lat_c, incr[0])
    lon, lon_c = compensated_add(st.lon, st.lon_c, incr[1])
    h, h_c = compensated_add(st.h, st.h_c, incr[2])
    new.lat = lat
    new.lat_c = lat_c
    new.lon = lon
    new.lon_c = lon_c
    new.h = h
    new.h_c = h_c
    new.segment = s
    return new


@wp.func
def collocate(
    st: TruthState,
    n0: TruthNode,
    k1: Kinematics,
    k2: Kinematics,
    k3: Kinematics,
    s: wp.int32,
    hs: wp.float64,
    anchor: wp.int32,
):
    """One sub-interval of Lobatto IIIA collocation from state `st` (start node n0, in segment s)
    with the kinematics at its interior nodes and end: the truth state at its end and the true
    increments. `anchor`: sin/cos of the end latitude evaluated directly (else by the series shift
    from the start node's)."""
    # collocation heights are exact (dh/dt = -v_D needs no position); latitudes use the start radii
    # in the predictor, an error of 1e-15 rad that moves the node forces by far less than rounding
    h1 = st.h - hs * (A10 * n0.vel[2] + A11 * k1.vel[2] + A12 * k2.vel[2] + A13 * k3.vel[2])
    h2 = st.h - hs * (A20 * n0.vel[2] + A21 * k1.vel[2] + A22 * k2.vel[2] + A23 * k3.vel[2])
    h3 = st.h - hs * (B0 * (n0.vel[2] + k3.vel[2]) + B1 * (k1.vel[2] + k2.vel[2]))
    rm0 = n0.r_meridian - n0.h
    dl1 = hs * (
        A10 * n0.pos_rate[0]
        + A11 * k1.vel[0] / (rm0 + h1)
        + A12 * k2.vel[0] / (rm0 + h2)
        + A13 * k3.vel[0] / (rm0 + h3)
    )
    dl2 = hs * (
        A20 * n0.pos_rate[0]
        + A21 * k1.vel[0] / (rm0 + h1)
        + A22 * k2.vel[0] / (rm0 + h2)
        + A23 * k3.vel[0] / (rm0 + h3)
    )
    dl3 = hs * (
        B0 * (n0.pos_rate[0] + k3.vel[0] / (rm0 + h3))
        + B1 * (k1.vel[0] / (rm0 + h1) + k2.vel[0] / (rm0 + h2))
    )
    t1s = shifted_trig(n0.sin_lat, n0.cos_lat, dl1)
    t2s = shifted_trig(n0.sin_lat, n0.cos_lat, dl2)
    n1 = truth_node(k1, t1s[0], t1s[1], h1)
    n2 = truth_node(k2, t2s[0], t2s[1], h2)

    out = SubInterval()
    out.dtheta = hs * (B0 * (n0.w_ib_b) + B1 * (n1.w_ib_b + n2.w_ib_b))
    out.dv = hs * (B0 * (n0.f_b) + B1 * (n1.f_b + n2.f_b))

    # end node: latitude from the predictor to evaluate its rate, then the final quadrature with all
    # exact rates
    t3s = shifted_trig(n0.sin_lat, n0.cos_lat, dl3)
    p3 = earth_point(t3s[0], t3s[1], h3)
    rate3 = position_rate(p3, k3.vel)
    incr = hs * (B0 * (n0.pos_rate + rate3) + B1 * (n1.pos_rate + n2.pos_rate))
    new = advanced_position(st, incr, s)
    lat_trig = wp.vec2d()
    if anchor != 0:
        lat_trig = sin_cos(new.lat)
    # new.lat - st.lat is exact (Sterbenz; across the equator within an ulp of ~1e-9 rad); the shift
    # is
    else:
        # exact to rounding
        lat_trig = shifted_trig(n0.sin_lat, n0.cos_lat, new.lat - st.lat)
    new.node = truth_node(k3, lat_trig[0], lat_trig[1], new.h)
    out.dv = out.dv + hs * B0 * new.node.f_b
    out.dtheta = out.dtheta + hs * B0 * new.node.w_ib_b
    out.state = new
    return out


@wp.func
def collocate5(st: TruthState, n0: TruthNode, k: KinematicsNodes5, s: wp.int32, hs: wp.float64):
    """The whole update [t0, t0 + 2 hs] (in segment s) by 5-point Lobatto IIIA collocation from
    state `st` (start node n0) with the kinematics at its four new nodes: both sub-intervals'
    increments (the degree-4 interpolant of the body rate and specific force integrated over each
    half: rows 2 and 4 - 2 of the IIIA matrix), the state at sub-interval 1's end (the collocation
    polynomial at the middle node) and at the update's end. The predictor is collocate's, over the
    whole update."""
    big = wp.float64(2.0) * hs
    v0 = n0.vel[2]
    v1 = k.n1.vel[2]
    v2 = k.n2.vel[2]
    v3 = k.n3.vel[2]
    v4 = k.end.vel[2]
    h1 = st.h - big * (A5_10 * v0 + A5_11 * v1 + A5_12 * v2 + A5_13 * v3 + A5_14 * v4)
    h2 = st.h - big * (A5_20 * v0 + A5_21 * v1 + A5_22 * v2 + A5_23 * v3 + A5_24 * v4)
    h3 = st.h - big * (A5_30 * v0 + A5_31 * v1 + A5_32 * v2 + A5_33 * v3 + A5_34 * v4)
    h4 = st.h - big * (A5_40 * v0 + A5_41 * v1 + A5_42 * v2 + A5_43 * v3 + A5_44 * v4)
    rm0 = n0.r_meridian - n0.h
    q0 = n0.pos_rate[0]
    q1 = k.n1.vel[0] / (rm0 + h1)
    q2 = k.n2.vel[0] / (rm0 + h2)
    q3 = k.n3.vel[0] / (rm0 + h3)
    q4 = k.end.vel[0] / (rm0 + h4)
    dl1 = big * (A5_10 * q0 + A5_11 * q1 + A5_12 * q2 + A5_13 * q3 + A5_14 * q4)
    dl2 = big * (A5_20 * q0 + A5_21 * q1 + A5_22 * q2 + A5_23 * q3 + A5_24 * q4)
    dl3 = big * (A5_30 * q0 + A5_31 * q1 + A5_32 * q2 + A5_33 * q3 + A5_34 * q4)
    dl4 = big * (A5_40 * q0 + A5_41 * q1 + A5_42 * q2 + A5_43 * q3 + A5_44 * q4)
    t1s = shifted_trig(n0.sin_lat, n0.cos_lat, dl1)
    t2s = shifted_trig(n0.sin_lat, n0.cos_lat, dl2)
    t3s = shifted_trig(n0.sin_lat, n0.cos_lat, dl3)
    t4s = shifted_trig(n0.sin_lat, n0.cos_lat, dl4)
    n1 = truth_node(k.n1, t1s[0], t1s[1], h1)
    n2 = truth_node(k.n2, t2s[0], t2s[1], h2)
    n3 = truth_node(k.n3, t3s[0], t3s[1], h3)
    rate4 = position_rate(earth_point(t4s[0], t4s[1], h4), k.end.vel)
    incr_mid = big * (
        A5_20 * n0.pos_rate
        + A5_21 * n1.pos_rate
        + A5_22 * n2.pos_rate
        + A5_23 * n3.pos_rate
        + A5_24 * rate4
    )
    incr = big * (
        A5_40 * (n0.pos_rate + rate4) + A5_41 * (n1.pos_rate + n3.pos_rate) + A5_42 * n2.pos_rate
    )

    mid = advanced_position(st, incr_mid, s)
    mid.node = n2  # its latitude the predictor's, within ~1e-15 rad of mid.lat
    new = advanced_position(st, incr, s)
    lat_trig = sin_cos(new.lat)
    new.node = truth_node(k.end, lat_trig[0], lat_trig[1], new.h)
    n4 = new.node
    out = UpdateTruth()
    out.first.dtheta = big * (
        A5_20 * n0.w_ib_b
        + A5_21 * n1.w_ib_b
        + A5_22 * n2.w_ib_b
        + A5_23 * n3.w_ib_b
        + A5_24 * n4.w_ib_b
    )
    out.first.dv = big * (
        A5_20 * n0.f_b + A5_21 * n1.f_b + A5_22 * n2.f_b + A5_23 * n3.f_b + A5_24 * n4.f_b
    )
    out.first.state = mid
    out.second.dtheta = big * (
        W5_0 * n0.w_ib_b + W5_1 * n1.w_ib_b + W5_2 * n2.w_ib_b + W5_3 * n3.w_ib_b + W5_4 * n4.w_ib_b
    )
    out.second.dv = big * (
        W5_0 * n0.f_b + W5_1 * n1.f_b + W5_2 * n2.f_b + W5_3 * n3.f_b + W5_4 * n4.f_b
    )
    out.second.state = new
    return out


class MotionKind(NamedTuple):
    """What a truth kernel is compiled for: each field a value fixed at compile time, or None to
    read it from the Motion struct at run time (the generic kernels). A kernel built for the
    scenario's kind carries no branch on these and no code of the motions it does not run."""

    mean: MeanMotion | None = None
    velocity: VelocityModel | None = None
    sea: bool | None = None
    lever: bool | None = None
    rule: TruthRule | None = None

    @property
    def tag(self) -> str:
        """Part of a kernel name: empty for the generic kind."""
        parts = [] if self.mean is None else [self.mean.name.lower()]
        parts += [] if self.velocity is None else [self.velocity.name.lower()]
        parts += [] if self.sea is None else ["sea" if self.sea else "nosea"]
        parts += [] if self.lever is None else ["lever" if self.lever else "nolever"]
        parts += ["lobatto5"] if self.rule == TruthRule.LOBATTO5 else []
        return "_".join(parts)


GENERIC = MotionKind()


@functools.cache
def truth_model(kind: MotionKind = GENERIC):
    """The truth functions compiled for one MotionKind: `truth_start(m, ship, t, lat, h, seg)` (the
    truth node at an instant) and `truth_update(m, ship, st, step, hs)` (the two sub-intervals of
    one update). The kind's fixed fields are compile-time constants in the switches below (the C++
    compiler drops the branches not taken), so a kernel per kind computes the same bits as the
    generic one."""
    suffix = f"_{kind.tag}" if kind.tag else ""

    def kind_func(f):
        # a kind's functions in modules of their own: registering them in this file's module would
        # change the hash of every module that uses it (the product kernels would be rebuilt for
        # each new kind)
        return wp.func(f, name=f.__name__ + suffix, module="unique")

    @kind_func
    def mean_is(m: Motion, model: wp.int32):
        if wp.static(kind.mean is None):
            return m.mean_model == model
        return wp.static(int(kind.mean or 0)) == model

    @kind_func
    def velocity_is(m: Motion, model: wp.int32):
        if wp.static(kind.velocity is None):
            return m.velocity_model == model
        return wp.static(int(kind.velocity or 0)) == model

    @kind_func
    def sea_on(m: Motion):
        if wp.static(kind.sea is None):
            return m.sea_on != 0
        return wp.static(bool(kind.sea))

    @kind_func
    def lever_on(m: Motion):
        if wp.static(kind.lever is None):
            return m.lever_on != 0
        return wp.static(bool(kind.lever))

    @kind_func
    def rule_is(m: Motion, rule: wp.int32):
        if wp.static(kind.rule is None):
            return m.truth_rule == rule
        return wp.static(int(kind.rule or 0)) == rule

    @kind_func
    def update5_oscillation(m: Motion, ship: wp.int32, index: wp.int64, hs: wp.float64):
        """update_oscillation at the 5-point rule's four new nodes."""
        n = OscillationNodes5()
        n.n1 = oscillation_zero(m)
        n.n2 = oscillation_zero(m)
        n.n3 = oscillation_zero(m)
        n.end = oscillation_zero(m)
        t0 = wp.float64(index) * hs
        t1 = wp.float64(index + wp.int64(1)) * hs
        t_end = wp.float64(index + wp.int64(2)) * hs
        ends = end_phasors(m, ship, t_end)
        for i in range(m.n_angle_terms):
            amp = m.term_par[i, TERM_AMPLITUDE]
            om = m.term_par[i, TERM_OMEGA]
            w = m.term_vec[i, 0]
            p = term_phasors5(m, i, phasor_at_end(m, ship, i, t_end, ends))
            n.end = oscillation_add_angle(n.end, w, amp, om, p.end)
            n.n3 = oscillation_add_angle(n.n3, w, amp, om, p.n3)
            n.n2 = oscillation_add_angle(n.n2, w, amp, om, p.n2)
            n.n1 = oscillation_add_angle(n.n1, w, amp, om, p.n1)
        for i in range(m.n_angle_terms, m.n_terms):
            amp = m.term_par[i, TERM_AMPLITUDE]
            om = m.term_par[i, TERM_OMEGA]
            w = m.term_vec[i, 1]
            p = term_phasors5(m, i, phasor_at_end(m, ship, i, t_end, ends))
            n.end = oscillation_add_linear(n.end, w, amp, om, p.end)
            n.n3 = oscillation_add_linear(n.n3, w, amp, om, p.n3)
            n.n2 = oscillation_add_linear(n.n2, w, amp, om, p.n2)
            n.n1 = oscillation_add_linear(n.n1, w, amp, om, p.n1)
        if sea_on(m):
            n.n1 = sea_add(n.n1, m, ship, t0 + L5_NODE1 * hs)
            n.n2 = sea_add(n.n2, m, ship, t1)
            n.n3 = sea_add(n.n3, m, ship, t0 + L5_NODE3 * hs)
            n.end = sea_add(n.end, m, ship, t_end)
        return n

    @kind_func
    def update5_kinematics(
        m: Motion, ship: wp.int32, seg: wp.int32, index: wp.int64, hs: wp.float64
    ):
        """update_kinematics at the 5-point rule's four new nodes (the update in one segment)."""
        t0 = wp.float64(index) * hs
        t1 = wp.float64(index + wp.int64(1)) * hs
        t_end = wp.float64(index + wp.int64(2)) * hs
        osc = update5_oscillation(m, ship, index, hs)
        course_end = course_at(m, ship, seg, t_end)
        trig_end = direct_trig(m, osc.end, course_end)
        k = KinematicsNodes5()
        k.end = kinematics_from(m, ship, seg, t_end, osc.end, trig_end, course_end)
        k.n3 = nearby_kinematics(
            m, ship, seg, t0 + L5_NODE3 * hs, osc.n3, trig_end, osc.end, course_end
        )
        k.n2 = nearby_kinematics(m, ship, seg, t1, osc.n2, trig_end, osc.end, course_end)
        k.n1 = nearby_kinematics(
            m, ship, seg, t0 + L5_NODE1 * hs, osc.n1, trig_end, osc.end, course_end
        )
        return k

    @kind_func
    def update_oscillation(m: Motion, ship: wp.int32, index: wp.int64, hs: wp.float64):
        """Oscillation at the six new nodes of an update [t0, t0 + 2 hs] (two sub-intervals): one
        sin/cos per term at its end, the other nodes by exact angle addition with the per-term
        constants cos/sin(w d) of their distances d back from it (re-anchored every update, so
        rounding does not accumulate); the sea from its spline on the current knot interval
        (sea_ensure'd by the caller; an update never straddles a knot)."""
        n = UpdateOscillation()
        n.first.mid1 = oscillation_zero(m)
        n.first.mid2 = oscillation_zero(m)
        n.first.end = oscillation_zero(m)
        n.second.mid1 = oscillation_zero(m)
        n.second.mid2 = oscillation_zero(m)
        n.second.end = oscillation_zero(m)
        t0 = wp.float64(index) * hs
        t1 = wp.float64(index + wp.int64(1)) * hs
        t_end = wp.float64(index + wp.int64(2)) * hs
        ends = end_phasors(m, ship, t_end)
        for i in range(m.n_angle_terms):
            amp = m.term_par[i, TERM_AMPLITUDE]
            om = m.term_par[i, TERM_OMEGA]
            w = m.term_vec[i, 0]
            p = term_phasors(m, i, phasor_at_end(m, ship, i, t_end, ends))
            n.second.end = oscillation_add_angle(n.second.end, w, amp, om, p.end2)
            n.second.mid1 = oscillation_add_angle(n.second.mid1, w, amp, om, p.mid2a)
            n.second.mid2 = oscillation_add_angle(n.second.mid2, w, amp, om, p.mid2b)
            n.first.end = oscillation_add_angle(n.first.end, w, amp, om, p.end1)
            n.first.mid1 = oscillation_add_angle(n.first.mid1, w, amp, om, p.mid1a)
            n.first.mid2 = oscillation_add_angle(n.first.mid2, w, amp, om, p.mid1b)
        for i in range(m.n_angle_terms, m.n_terms):
            amp = m.term_par[i, TERM_AMPLITUDE]
            om = m.term_par[i, TERM_OMEGA]
            w = m.term_vec[i, 1]
            p = term_phasors(m, i, phasor_at_end(m, ship, i, t_end, ends))
            n.second.end = oscillation_add_linear(n.second.end, w, amp, om, p.end2)
            n.second.mid1 = oscillation_add_linear(n.second.mid1, w, amp, om, p.mid2a)
            n.second.mid2 = oscillation_add_linear(n.second.mid2, w, amp, om, p.mid2b)
            n.first.end = oscillation_add_linear(n.first.end, w, amp, om, p.end1)
            n.first.mid1 = oscillation_add_linear(n.first.mid1, w, amp, om, p.mid1a)
            n.first.mid2 = oscillation_add_linear(n.first.mid2, w, amp, om, p.mid1b)
        if sea_on(m):
            n.first.mid1 = sea_add(n.first.mid1, m, ship, t0 + C2 * hs)
            n.first.mid2 = sea_add(n.first.mid2, m, ship, t0 + C3 * hs)
            n.first.end = sea_add(n.first.end, m, ship, t1)
            n.second.mid1 = sea_add(n.second.mid1, m, ship, t1 + C2 * hs)
            n.second.mid2 = sea_add(n.second.mid2, m, ship, t1 + C3 * hs)
            n.second.end = sea_add(n.second.end, m, ship, t_end)
        return n

    @kind_func
    def mean_at(m: Motion, ship: wp.int32, seg: wp.int32, t: wp.float64):
        """The SMOOTH or TRACK mean motion (STEP is evaluated inline by course_at and
        kinematics_from, as before)."""
        zero = wp.float64(0.0)
        mean = Mean()
        mean.rate_dot = zero
        mean.vel = wp.vec3d(zero, zero, zero)
        mean.acc = wp.vec3d(zero, zero, zero)
        if mean_is(m, MeanMotion.SMOOTH):
            tau = t - m.seg_t0[seg]
            v = poly_at(m, seg, 0, tau)
            c = poly_at(m, seg, 1, tau)
            mean.course = m.ship_start[ship, SHIP_COURSE0] + c[0]
            mean.rate = c[1]
            mean.rate_dot = c[2]
            mean.speed = v[0]
            mean.accel = v[1]
        else:
            tau = t - m.seg_t0[seg]
            lat = poly_at(m, seg, 0, tau) + wp.vec3d(m.track_lat0, zero, zero)
            lon = poly_at(m, seg, 1, tau)
            c = poly_at(m, seg, 2, tau)
            vel, acc = track_velocity(m, lat, lon)
            mean.course = c[0]
            mean.rate = c[1]
            mean.rate_dot = c[2]
            mean.speed = zero
            mean.accel = zero
            mean.vel = vel
            mean.acc = acc
        return mean

    @kind_func
    def course_at(m: Motion, ship: wp.int32, seg: wp.int32, t: wp.float64):
        if mean_is(m, MeanMotion.STEP):
            return (
                m.ship_start[ship, SHIP_COURSE0]
                + m.seg_poly[seg, 1, 0]
                + m.seg_poly[seg, 1, 1] * (t - m.seg_t0[seg])
            )
        return mean_at(m, ship, seg, t).course

    @kind_func
    def oscillation_angle_acc(m: Motion, ship: wp.int32, t: wp.float64):
        """Second derivative of the oscillation's roll, pitch and yaw at t (the lever arm's angular
        acceleration); its own loop, so that runs without a lever arm carry no extra term in the
        oscillation sums."""
        acc = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        for i in range(m.n_terms):
            om = m.term_par[i, TERM_OMEGA]
            arg = om * t + m.term_par[i, TERM_PHASE] + m.ship_phase[ship, i]
            acc = acc - (m.term_par[i, TERM_AMPLITUDE] * om * om * wp.cos(arg)) * m.term_vec[i, 0]
        if sea_on(m):
            acc = acc + sea_angle_acc(m, ship, t)
        return acc

    @kind_func
    def kinematics_from(
        m: Motion,
        ship: wp.int32,
        seg: wp.int32,
        t: wp.float64,
        o: Oscillation,
        tr: Trig,
        course: wp.float64,
    ):
        zero = wp.float64(0.0)
        accel = m.seg_poly[seg, 0, 1]
        turn_rate = m.seg_poly[seg, 1, 1]
        speed = m.seg_poly[seg, 0, 0] + accel * (t - m.seg_t0[seg])
        rate_dot = zero
        mean_vel = wp.vec3d(zero, zero, zero)
        mean_acc = wp.vec3d(zero, zero, zero)
        if not mean_is(m, MeanMotion.STEP):
            mean = mean_at(m, ship, seg, t)
            accel = mean.accel
            turn_rate = mean.rate
            speed = mean.speed
            rate_dot = mean.rate_dot
            mean_vel = mean.vel
            mean_acc = mean.acc
        sr = tr.roll[0]
        cr = tr.roll[1]
        sp = tr.pitch[0]
        cp = tr.pitch[1]
        sy = tr.heading[0]
        cy = tr.heading[1]
        cbn = wp.mat33d(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        )
        heading_rate = turn_rate + o.rate[2]
        # seed eq. 6
        w_nb_b = wp.vec3d(
            o.rate[0] - heading_rate * sp,
            o.rate[1] * cr + heading_rate * sr * cp,
            -o.rate[1] * sr + heading_rate * cr * cp,
        )
        vel = wp.vec3d()
        acc = wp.vec3d()
        if mean_is(m, MeanMotion.TRACK):
            # the track's velocity plus the linear oscillation in the level frame of the heading
            vel = mean_vel + level_rotate(tr.course, o.lin_vel)
            acc = mean_acc + level_rotate(tr.course, turn_cross(turn_rate, o.lin_vel) + o.lin_acc)
        else:
            v_local = wp.vec3d(speed + o.lin_vel[0], o.lin_vel[1], o.lin_vel[2])
            a_local = wp.vec3d(accel + o.lin_acc[0], o.lin_acc[1], o.lin_acc[2])
            if velocity_is(m, VelocityModel.BODY):
                # seed eq. 4: V^n = C_b^n V^b, so dV^n/dt = C_b^n (w_nb^b x V^b + dV^b/dt)
                vel = cbn * v_local
                acc = cbn * (wp.cross(w_nb_b, v_local) + a_local)
            else:
                vel = level_rotate(tr.course, v_local)
                acc = level_rotate(tr.course, turn_cross(turn_rate, v_local) + a_local)
        k = Kinematics()
        k.rpy = wp.vec3d(o.angle[0], o.angle[1], course + o.angle[2])
        k.cbn = cbn
        k.w_nb_b = w_nb_b
        k.vel = vel
        k.acc = acc
        if lever_on(m):
            angle_acc = oscillation_angle_acc(m, ship, t)
            k = lever_arm_point(
                k,
                body_rate_derivative(o, angle_acc, tr, heading_rate, rate_dot + angle_acc[2]),
                m.lever_arm,
            )
        return k

    @kind_func
    def direct_trig(m: Motion, o: Oscillation, course: wp.float64):
        tr = Trig()
        tr.roll = sin_cos(o.angle[0])
        tr.pitch = sin_cos(o.angle[1])
        tr.heading = sin_cos(course + o.angle[2])
        tr.course = wp.vec2d(wp.float64(0.0), wp.float64(1.0))
        if velocity_is(
            m, VelocityModel.COURSE
        ):  # only the course-over-ground model rotates by the course
            tr.course = sin_cos(course)
        return tr

    @kind_func
    def nearby_trig(
        m: Motion,
        ref: Trig,
        ref_o: Oscillation,
        ref_course: wp.float64,
        o: Oscillation,
        course: wp.float64,
    ):
        tr = Trig()
        tr.roll = sin_cos_near(ref.roll, o.angle[0] - ref_o.angle[0], o.angle[0])
        tr.pitch = sin_cos_near(ref.pitch, o.angle[1] - ref_o.angle[1], o.angle[1])
        heading = course + o.angle[2]
        tr.heading = sin_cos_near(ref.heading, heading - (ref_course + ref_o.angle[2]), heading)
        tr.course = ref.course
        if velocity_is(m, VelocityModel.COURSE):
            tr.course = sin_cos_near(ref.course, course - ref_course, course)
        return tr

    @kind_func
    def ship_kinematics(m: Motion, ship: wp.int32, seg: wp.int32, t: wp.float64):
        """Kinematics at one instant, everything evaluated directly (start nodes, outputs)."""
        o = oscillation_zero(m)
        for i in range(m.n_terms):
            om = m.term_par[i, TERM_OMEGA]
            arg = om * t + m.term_par[i, TERM_PHASE] + m.ship_phase[ship, i]
            o = oscillation_add(
                o,
                m.term_vec[i, 0],
                m.term_vec[i, 1],
                m.term_par[i, TERM_AMPLITUDE],
                om,
                wp.cos(arg),
                wp.sin(arg),
            )
        if sea_on(m):
            sea_ensure(m, ship, sea_knot_at(m, t))
            o = sea_add(o, m, ship, t)
        course = course_at(m, ship, seg, t)
        return kinematics_from(m, ship, seg, t, o, direct_trig(m, o, course), course)

    @kind_func
    def update_kinematics(
        m: Motion, ship: wp.int32, seg1: wp.int32, seg2: wp.int32, index: wp.int64, hs: wp.float64
    ):
        """Kinematics at the six new nodes of the update [t0, t0 + 2 hs] (sub-interval 1 in segment
        seg1, 2 in seg2): transcendental functions only at its end, every other node by exact angle
        shifts from it."""
        t0 = wp.float64(index) * hs
        t1 = wp.float64(index + wp.int64(1)) * hs
        t_end = wp.float64(index + wp.int64(2)) * hs
        osc = update_oscillation(m, ship, index, hs)
        course_end = course_at(m, ship, seg2, t_end)
        trig_end = direct_trig(m, osc.second.end, course_end)
        k = UpdateKinematics()
        k.second.end = kinematics_from(m, ship, seg2, t_end, osc.second.end, trig_end, course_end)
        k.second.mid1 = nearby_kinematics(
            m, ship, seg2, t1 + C2 * hs, osc.second.mid1, trig_end, osc.second.end, course_end
        )
        k.second.mid2 = nearby_kinematics(
            m, ship, seg2, t1 + C3 * hs, osc.second.mid2, trig_end, osc.second.end, course_end
        )
        k.first.end = nearby_kinematics(
            m, ship, seg1, t1, osc.first.end, trig_end, osc.second.end, course_end
        )
        k.first.mid1 = nearby_kinematics(
            m, ship, seg1, t0 + C2 * hs, osc.first.mid1, trig_end, osc.second.end, course_end
        )
        k.first.mid2 = nearby_kinematics(
            m, ship, seg1, t0 + C3 * hs, osc.first.mid2, trig_end, osc.second.end, course_end
        )
        return k

    @kind_func
    def nearby_kinematics(
        m: Motion,
        ship: wp.int32,
        seg: wp.int32,
        t: wp.float64,
        o: Oscillation,
        ref: Trig,
        ref_o: Oscillation,
        ref_course: wp.float64,
    ):
        """Kinematics at t, its sin/cos shifted from those of a nearby node."""
        course = course_at(m, ship, seg, t)
        return kinematics_from(
            m, ship, seg, t, o, nearby_trig(m, ref, ref_o, ref_course, o, course), course
        )

    @kind_func
    def truth_start(
        m: Motion, ship: wp.int32, t: wp.float64, lat: wp.float64, h: wp.float64, seg: wp.int32
    ):
        k = ship_kinematics(m, ship, seg, t)
        return truth_node(k, wp.sin(lat), wp.cos(lat), h)

    @kind_func
    def truth_update(m: Motion, ship: wp.int32, st: TruthState, step: wp.int64, hs: wp.float64):
        """Advance the truth over update `step` (sub-intervals 2 step and 2 step + 1, [index*hs,
        (index+1)*hs]) by Lobatto IIIA collocation: both sub-intervals' increments and end states.
        Under TruthRule.LOBATTO5 an update inside one segment takes the 5-point rule over the whole
        update; one whose sub-intervals lie in different segments (a jump of the turn rate or
        acceleration at its middle) takes the 4-point rule."""
        index = wp.int64(2) * step
        t0 = wp.float64(index) * hs
        t1 = wp.float64(index + wp.int64(1)) * hs
        s1 = segment_at(m, st.segment, (wp.float64(index) + wp.float64(0.5)) * hs)
        s2 = segment_at(m, s1, (wp.float64(index + wp.int64(1)) + wp.float64(0.5)) * hs)
        if sea_on(m):
            sea_ensure(m, ship, index / m.sea_knot_subs)
        if rule_is(m, TruthRule.LOBATTO5) and s1 == s2:
            k5 = update5_kinematics(m, ship, s1, index, hs)
            n5 = st.node
            if s1 != st.segment:
                n5 = truth_start(m, ship, t0, st.lat, st.h, s1)
            return collocate5(st, n5, k5, s1, hs)
        # the 4-point rule per sub-interval (also for an update whose sub-intervals lie in different
        # segments)
        k = update_kinematics(m, ship, s1, s2, index, hs)
        n0 = st.node
        if s1 != st.segment:
            # the start node belongs to the new segment (its acceleration or turn rate jumps here)
            n0 = truth_start(m, ship, t0, st.lat, st.h, s1)
        out = UpdateTruth()
        out.first = collocate(st, n0, k.first.mid1, k.first.mid2, k.first.end, s1, hs, 0)
        mid = out.first.state
        n1 = mid.node
        if s2 != s1:
            n1 = truth_start(m, ship, t1, mid.lat, mid.h, s2)
        out.second = collocate(mid, n1, k.second.mid1, k.second.mid2, k.second.end, s2, hs, 1)
        return out

    return SimpleNamespace(truth_start=truth_start, truth_update=truth_update)


_generic = truth_model(GENERIC)
truth_start = _generic.truth_start
truth_update = _generic.truth_update
