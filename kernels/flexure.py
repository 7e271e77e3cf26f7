"""Deck flexure of a slave IMU (transfer alignment): building blocks for the kernels, no I/O.

The flexure angle theta per slave axis is the second-order Gauss-Markov process of
engine/physics/flexure.py (theta'' + 2 zeta w0 theta' + w0^2 theta = w; the classical Kain &
Cloutier model is its critically damped case). Its truth here has two layers:

- Knots: (theta, theta') at t_k = k T (T = knot_dt) is exactly the discretized process, x_0
  stationary ("flexure_start"), x_{k+1} = Phi x_k + L_d n_k ("flexure_drive" at step k), with Phi,
  L_d the exact discrete form over T (host: engine/physics/flexure.py `discretize`, its numpy twin
  `knots`). A filter that samples the flexure at knot times sees exactly the modelled process.
- Between knots: the C1 cubic Hermite through (theta_k, theta'_k) and (theta_{k+1}, theta'_{k+1}),
  `flexure_at`. The path is smooth inside each interval (a cubic: angle, rate and the linear
  angular acceleration are exact polynomials), so the slave's IMU increments of it can be integrated
  by high-order quadrature over sub-intervals that do not straddle a knot (T a whole number,
  knot_every, of strapdown updates); the acceleration jumps at knots, the rate does not.

What the interpolation does: a real GM2 path is not a cubic between its knots. Where w0 T << 1 the
Hermite cubic is nearly the conditional mean of theta(t) given the two knots (exactly so for
theta'' = w, where the conditional variance left out is q s^3 (T - s)^3 / (3 T^3) at s = t - t_k,
largest at mid-interval: zeta (w0 T)^3 / 48 of sigma^2). So between knots the path lacks a small,
high-frequency residual: its PSD matches the closed form S(omega) well below the knot Nyquist
frequency 1/(2T) and falls a few per cent below it near 1/(2T) (tests/test_flexure.py, T = 0.1 s,
w0 T = 0.1 .. 0.2: Welch / closed form within about 1.5 % of 1 below 1/(8T), 0.97 over 1/(4T) ..
1/(2T); mid-interval variance short of sigma^2 by 2e-5 .. 2e-4 in closed form).

Draw order (engine/physics/streams.py, domain "transfer", unit: the slave's unit id): in both
streams axis a takes draw a, stream word + a; its normal_pair (z0, z1), normals 2a and 2a + 1 of the
stream, is that axis's (angle, rate) pair: angle noise L00 z0, rate noise L10 z0 + L11 z1 (and the
stationary start sigma z0, sigma w0 z1)."""

import numpy as np
import warp as wp

from fleetins.engine.physics import streams

from .rng import normal_pair

wp.set_module_options({"enable_backward": False})

# stream words (engine/physics/streams.py): +0..+2, one draw per axis
FLEXURE_START_STREAM = wp.constant(wp.uint32(streams.word("flexure_start")))
FLEXURE_DRIVE_STREAM = wp.constant(wp.uint32(streams.word("flexure_drive")))
assert streams.stream("flexure_start").count == 3 and streams.stream("flexure_drive").count == 3


@wp.struct
class FlexureModel:
    """Per-axis constants of the discretized process (engine/physics/flexure.py flexure_model)."""

    on: wp.int32  # 0: no flexure (every state zero, nothing drawn)
    knot_every: wp.int32  # strapdown updates per knot interval
    knot_dt: wp.float64  # T, s
    phi00: wp.vec3d  # Phi = expm(A T)
    phi01: wp.vec3d
    phi10: wp.vec3d
    phi11: wp.vec3d
    l00: wp.vec3d  # L_d, the lower Cholesky factor of the driving covariance Qd
    l10: wp.vec3d
    l11: wp.vec3d
    s_angle: wp.vec3d  # stationary factors: sigma, sigma w0
    s_rate: wp.vec3d


@wp.struct
class FlexureState:
    """The current knot interval [k T, (k + 1) T]: its knots' angle and rate (rad, rad/s, slave
    axes)."""

    knot: wp.int64  # k
    angle0: wp.vec3d
    rate0: wp.vec3d
    angle1: wp.vec3d
    rate1: wp.vec3d


@wp.struct
class FlexureSample:
    """The flexure at one time: angle, its first and second derivative (slave axes)."""

    angle: wp.vec3d
    rate: wp.vec3d
    accel: wp.vec3d


def model_struct(values: dict) -> FlexureModel:
    """FlexureModel from engine/physics/flexure.py flexure_model's values (host)."""
    m = FlexureModel()
    m.on = wp.int32(int(values["on"]))
    m.knot_every = wp.int32(int(values["knot_every"]))
    m.knot_dt = wp.float64(float(values["knot_dt"]))
    for name in ("phi00", "phi01", "phi10", "phi11", "l00", "l10", "l11", "s_angle", "s_rate"):
        v = np.asarray(values[name], dtype=np.float64).reshape(3)
        setattr(m, name, wp.vec3d(float(v[0]), float(v[1]), float(v[2])))
    return m


@wp.func
def _zero3():
    return wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))


@wp.func
def _draws(key: wp.vec2ui, unit: wp.int64, step: wp.int64, stream0: wp.uint32):
    """(z0, z1) per axis: axis a's normal_pair of draw stream0 + a."""
    p0 = normal_pair(key, unit, step, stream0)
    p1 = normal_pair(key, unit, step, stream0 + wp.uint32(1))
    p2 = normal_pair(key, unit, step, stream0 + wp.uint32(2))
    return wp.vec3d(p0[0], p1[0], p2[0]), wp.vec3d(p0[1], p1[1], p2[1])


@wp.func
def _knot_after(
    m: FlexureModel,
    angle: wp.vec3d,
    rate: wp.vec3d,
    key: wp.vec2ui,
    unit: wp.int64,
    step: wp.int64,
):
    """Knot step + 1 from knot step: Phi x + L_d n, n of "flexure_drive" at `step`."""
    z0, z1 = _draws(key, unit, step, FLEXURE_DRIVE_STREAM)
    a = (wp.cw_mul(m.phi00, angle) + wp.cw_mul(m.phi01, rate)) + wp.cw_mul(m.l00, z0)
    r = (wp.cw_mul(m.phi10, angle) + wp.cw_mul(m.phi11, rate)) + (
        wp.cw_mul(m.l10, z0) + wp.cw_mul(m.l11, z1)
    )
    return a, r


@wp.func
def flexure_start(m: FlexureModel, key: wp.vec2ui, unit: wp.int64):
    """The first interval [0, T]: knot 0 stationary ("flexure_start"), knot 1 driven by
    "flexure_drive" at step 0."""
    s = FlexureState()
    s.knot = wp.int64(0)
    s.angle0 = _zero3()
    s.rate0 = _zero3()
    s.angle1 = _zero3()
    s.rate1 = _zero3()
    if m.on != 0:
        z0, z1 = _draws(key, unit, wp.int64(0), FLEXURE_START_STREAM)
        s.angle0 = wp.cw_mul(m.s_angle, z0)
        s.rate0 = wp.cw_mul(m.s_rate, z1)
        a, r = _knot_after(m, s.angle0, s.rate0, key, unit, wp.int64(0))
        s.angle1 = a
        s.rate1 = r
    return s


@wp.func
def flexure_next(m: FlexureModel, s: FlexureState, key: wp.vec2ui, unit: wp.int64):
    """The next interval [(k + 1) T, (k + 2) T]: knot k + 2 drawn with the drive noise of step
    k + 1."""
    n = FlexureState()
    n.knot = s.knot + wp.int64(1)
    n.angle0 = s.angle1
    n.rate0 = s.rate1
    n.angle1 = _zero3()
    n.rate1 = _zero3()
    if m.on != 0:
        a, r = _knot_after(m, s.angle1, s.rate1, key, unit, n.knot)
        n.angle1 = a
        n.rate1 = r
    return n


@wp.func
def flexure_at(m: FlexureModel, s: FlexureState, tau: wp.float64):
    """The C1 cubic Hermite of the interval at local time tau in [0, knot_dt] (t = knot T + tau):
    angle, rate, angular acceleration. At tau = 0 and tau = T the angle and rate are the knot
    values exactly (the basis weights are exactly 0 and 1 there)."""
    one = wp.float64(1.0)
    two = wp.float64(2.0)
    three = wp.float64(3.0)
    six = wp.float64(6.0)
    T = m.knot_dt
    u = tau / T
    u2 = u * u
    u3 = u2 * u
    # h00 = 2u^3 - 3u^2 + 1, h01 = 3u^2 - 2u^3, h10 = u^3 - 2u^2 + u, h11 = u^3 - u^2
    h00 = two * u3 - three * u2 + one
    h01 = three * u2 - two * u3
    h10 = u3 - two * u2 + u
    h11 = u3 - u2
    out = FlexureSample()
    out.angle = h00 * s.angle0 + h01 * s.angle1 + T * (h10 * s.rate0 + h11 * s.rate1)
    slope = (s.angle1 - s.angle0) / T
    # derivatives: 6(u - u^2) slope + (3u^2 - 4u + 1) rate0 + (3u^2 - 2u) rate1
    out.rate = (
        (six * (u - u2)) * slope
        + (three * u2 - wp.float64(4.0) * u + one) * s.rate0
        + (three * u2 - two * u) * s.rate1
    )
    # second derivative: [(6 - 12u) slope + (6u - 4) rate0 + (6u - 2) rate1] / T
    out.accel = (
        (six - wp.float64(12.0) * u) * slope
        + (six * u - wp.float64(4.0)) * s.rate0
        + (six * u - two) * s.rate1
    ) / T
    return out
