"""Gyro and accelerometer simulators (seed eq. 8, 9, 12): scale factor, constant bias and white
noise per axis, and the datasheet terms of a full triad model.

Measured increment over a sub-interval h (the default model, `sense`):

    d~ = (I + dK) (d + b h + n),  n ~ N(0, N^2 h) per axis,

with N the white-noise density (angle / velocity random walk). Noise is Philox4x32-10 keyed by (run
seed) and counted by (global ship, step, stream), so every value is reproducible in any launch
order, chunking or sharding.

The full model (`sense_full`, used when a scenario sets any term beyond those; `sense` is then not
compiled into the kernel that runs, and the default kernels are unchanged), per triad and
sub-interval [t_k, t_k + h]:

    raw  = (I + M) d + b h + n  [+ G dv, gyros]  + int b_GM dt + int b_RW dt
    out  = (1 + dK) raw + (a / 2) |raw|
    y    = LSB round((out + r) / LSB),  r <- out + r - y

out: per axis, scale 1 + dK + a/2 for positive and 1 + dK - a/2 for negative input, with the
scale-factor asymmetry a = (K+ - K-) / K. y: the quantized output; the residual r below one LSB is
carried, so sum y tracks sum out within LSB / 2.

M: small-angle misalignment / non-orthogonality (row: sensor axis, column: body axis), G: gyro
g-sensitivity (rad/s per m/s^2) applied to the true velocity increment dv = int f^b dt of the same
sub-interval (exact: G is constant). The asymmetry acts on the sub-interval increment: exact when
the rate keeps its sign over the sub-interval, otherwise |int w dt| < int |w| dt (a sign change
inside 1 ms is a zero crossing of the rate, where the asymmetry term itself is of the order of a/2
|w| h).

Stochastic bias states, exact in distribution (`Process`): the Gauss-Markov bias b' = -b/tau + w
(stationary sigma) and the random walk b' = w (density K) are linear Gaussian; over h the pair
(state at t_k + h, integral of the state over the sub-interval) given the state at t_k is jointly
Gaussian, and it is sampled exactly from two N(0, 1) per axis:

    x_{k+1} = phi x_k + s11 z1,      int_k = c x_k + s21 z1 + s22 z2,

    Gauss-Markov: phi = exp(-h/tau), c = tau (1 - phi), Var x_{k+1} = sigma^2 (1 - phi^2),
                  Var int = 2 sigma^2 tau^2 (h/tau - 2 (1 - phi) + (1 - phi^2)/2), Cov = sigma^2 tau
                  (1 - phi)^2;
    random walk:  phi = 1, c = h, s11 = K sqrt(h), s21 = K h^1.5 / 2, s22 = K h^1.5 / sqrt(12).

(s11, s21, s22 the Cholesky factor of that covariance, computed on the host in 40-digit decimal
arithmetic, engine/physics/sensor_model.py.) So the state is the exact discrete form b_{k+1} =
exp(-h/tau) b_k + sigma sqrt(1 - exp(-2h/tau)) w_k, and the increment is its exact integral, not a
mid-point or trapezoid value: there is no discretisation error of any order. The driving normals
come from the "gyro_process" and "accel_process" streams (engine/physics/streams.py), the
Gauss-Markov start (stationary: N(0, sigma^2), or zero) from the per-ship constants; the states and
the quantization residuals are carried between launches in `SensorState`."""

import warp as wp

from fleetins.engine.physics import streams

from .rng import normal_lanes6, vec12d

wp.set_module_options({"enable_backward": False})

# stream words (engine/physics/streams.py) of the sensor noise: 3 pairs of normals per sensor and
# update (both sub-samples), streams +0..+2 of each triad
NOISE_STREAM_GYRO = streams.word("gyro_noise")
NOISE_STREAM_ACCEL = streams.word("accel_noise")
# white_noise draws both triads' six streams in one normal_lanes6 from NOISE_STREAM_GYRO (the table
# asserts NOISE_STREAM_ACCEL == NOISE_STREAM_GYRO + 3)
# ... of the process noise: per triad 6 pairs (2 sub-samples x 3 axes, (z1, z2) each) for the
# Gauss-Markov state from +0, 6 for the random walk from +6
PROCESS_STREAM_GYRO = streams.word("gyro_process")  # +0..+11
PROCESS_STREAM_ACCEL = streams.word("accel_process")  # +0..+11
PROCESS_STREAM_RW = 6
assert streams.stream("gyro_process").count == 2 * PROCESS_STREAM_RW


@wp.struct
class Process:
    """One linear Gaussian state per axis with its exact integral over a sub-interval h (module
    docstring): x_{k+1} = phi x_k + s11 z1, increment = c x_k + s21 z1 + s22 z2."""

    phi: wp.vec3d
    c: wp.vec3d
    s11: wp.vec3d
    s21: wp.vec3d
    s22: wp.vec3d


@wp.struct
class SensorTerms:
    """One triad's terms of the full model: flags and per-run values, per-ship constants (arrays of
    length 1 where a term is off)."""

    gm: Process  # Gauss-Markov bias (bias instability)
    rw: Process  # rate / acceleration random walk
    gm_on: wp.int32
    rw_on: wp.int32
    misalign_on: wp.int32
    gsens_on: wp.int32
    asym_on: wp.int32
    quant_on: wp.int32
    lsb: wp.vec3d  # LSB of an output increment per axis (0: that axis not quantized)
    stream: wp.uint32  # first process-noise stream word of this triad
    misalign: wp.array(dtype=wp.mat33d)  # M, per launch-local ship
    gsens: wp.array(dtype=wp.mat33d)  # G (gyros), rad/s per m/s^2
    asym: wp.array(dtype=wp.vec3d)  # a = (K+ - K-) / K
    gm_start: wp.array(dtype=wp.vec3d)  # Gauss-Markov state at t = 0


@wp.struct
class ImuModel:
    key: wp.vec2ui
    gyro_noise: wp.vec3d  # rad/sqrt(s)
    accel_noise: wp.vec3d  # m/s/sqrt(s)
    gyro_noise_on: wp.int32
    accel_noise_on: wp.int32
    gyro_bias: wp.array(dtype=wp.vec3d)  # rad/s, per launch-local ship
    gyro_scale: wp.array(dtype=wp.vec3d)
    accel_bias: wp.array(dtype=wp.vec3d)  # m/s^2
    accel_scale: wp.array(dtype=wp.vec3d)
    gyro_terms: SensorTerms  # the full model (read by sense_full only)
    accel_terms: SensorTerms


@wp.struct
class Increments:
    dtheta1: wp.vec3d
    dtheta2: wp.vec3d
    dv1: wp.vec3d
    dv2: wp.vec3d


@wp.func
def triad_draws(z: vec12d, first: wp.int32):
    """Components first .. first + 2 of six lanes of normals (three pairs: one sub-sample of a
    triad's noise)."""
    return wp.vec3d(z[first], z[first + 1], z[first + 2])


@wp.func
def sensor_output(
    true_inc: wp.vec3d, bias: wp.vec3d, scale: wp.vec3d, noise: wp.vec3d, h: wp.float64
):
    one = wp.float64(1.0)
    raw = true_inc + bias * h + noise
    return wp.vec3d((one + scale[0]) * raw[0], (one + scale[1]) * raw[1], (one + scale[2]) * raw[2])


@wp.struct
class SensorConstants:
    """One ship's drawn constants, loaded once per launch rather than every update."""

    gyro_bias: wp.vec3d
    gyro_scale: wp.vec3d
    accel_bias: wp.vec3d
    accel_scale: wp.vec3d
    gyro_sigma: wp.vec3d  # noise sigma of one sub-sample increment, N sqrt(h)
    accel_sigma: wp.vec3d


@wp.func
def ship_constants(imu: ImuModel, ship: wp.int32, h: wp.float64):
    c = SensorConstants()
    c.gyro_bias = imu.gyro_bias[ship]
    c.gyro_scale = imu.gyro_scale[ship]
    c.accel_bias = imu.accel_bias[ship]
    c.accel_scale = imu.accel_scale[ship]
    sqrt_h = wp.sqrt(h)
    c.gyro_sigma = imu.gyro_noise * sqrt_h
    c.accel_sigma = imu.accel_noise * sqrt_h
    return c


@wp.func
def white_noise(imu: ImuModel, k: SensorConstants, ship_global: wp.int64, step: wp.int64):
    """White noise of one update: gyro sub-samples 1, 2, then accelerometer sub-samples 1, 2 (zero
    when off)."""
    zero = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    g1 = zero
    g2 = zero
    a1 = zero
    a2 = zero
    if imu.gyro_noise_on != 0 or imu.accel_noise_on != 0:
        # streams +0..+2 of the gyro, +3..+5 of the accelerometer (NOISE_STREAM_ACCEL, asserted
        # above); the pairs of a triad's three streams give sub-sample 1's x, y, z, then sub-sample
        # 2's
        z = normal_lanes6(imu.key, ship_global, step, wp.uint32(NOISE_STREAM_GYRO))
        if imu.gyro_noise_on != 0:
            g1 = wp.cw_mul(triad_draws(z, 0), k.gyro_sigma)
            g2 = wp.cw_mul(triad_draws(z, 3), k.gyro_sigma)
        if imu.accel_noise_on != 0:
            a1 = wp.cw_mul(triad_draws(z, 6), k.accel_sigma)
            a2 = wp.cw_mul(triad_draws(z, 9), k.accel_sigma)
    return g1, g2, a1, a2


@wp.func
def sense(
    imu: ImuModel,
    k: SensorConstants,
    ship_global: wp.int64,
    step: wp.int64,
    truth: Increments,
    h: wp.float64,
):
    g1, g2, a1, a2 = white_noise(imu, k, ship_global, step)
    out = Increments()
    out.dtheta1 = sensor_output(truth.dtheta1, k.gyro_bias, k.gyro_scale, g1, h)
    out.dtheta2 = sensor_output(truth.dtheta2, k.gyro_bias, k.gyro_scale, g2, h)
    out.dv1 = sensor_output(truth.dv1, k.accel_bias, k.accel_scale, a1, h)
    out.dv2 = sensor_output(truth.dv2, k.accel_bias, k.accel_scale, a2, h)
    return out


# ------------------------------------------------------------------------------------------------
# The full model (module docstring).


@wp.struct
class SensorState:
    """What a ship's sensors carry from one sub-interval (and launch) to the next."""

    gyro_gm: wp.vec3d
    gyro_rw: wp.vec3d
    accel_gm: wp.vec3d
    accel_rw: wp.vec3d
    gyro_residual: wp.vec3d  # quantization residuals, |r| <= LSB / 2
    accel_residual: wp.vec3d


@wp.struct
class TermConstants:
    """One ship's full-model constants of one triad, loaded once per launch."""

    misalign: wp.mat33d
    gsens: wp.mat33d
    half_asym: wp.vec3d


@wp.func
def zero3():
    return wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))


@wp.func
def term_constants(t: SensorTerms, ship: wp.int32):
    k = TermConstants()
    k.misalign = wp.mat33d()
    k.gsens = wp.mat33d()
    k.half_asym = zero3()
    if t.misalign_on != 0:
        k.misalign = t.misalign[ship]
    if t.gsens_on != 0:
        k.gsens = t.gsens[ship]
    if t.asym_on != 0:
        k.half_asym = t.asym[ship] * wp.float64(0.5)
    return k


@wp.func
def initial_sensor_state(imu: ImuModel, ship: wp.int32):
    s = SensorState()
    s.gyro_gm = zero3()
    s.gyro_rw = zero3()
    s.accel_gm = zero3()
    s.accel_rw = zero3()
    s.gyro_residual = zero3()
    s.accel_residual = zero3()
    if imu.gyro_terms.gm_on != 0:
        s.gyro_gm = imu.gyro_terms.gm_start[ship]
    if imu.accel_terms.gm_on != 0:
        s.accel_gm = imu.accel_terms.gm_start[ship]
    return s


@wp.func
def process_step(p: Process, x: wp.vec3d, z: vec12d, first: wp.int32):
    """One sub-interval of the three axes (the normal pairs of streams first/2 .. first/2 + 2 of z
    hold (z1, z2) of x, y, z): the integral of the state over the sub-interval and the state at its
    end."""
    z1 = wp.vec3d(z[first], z[first + 2], z[first + 4])
    z2 = wp.vec3d(z[first + 1], z[first + 3], z[first + 5])
    integral = wp.cw_mul(p.c, x) + wp.cw_mul(p.s21, z1) + wp.cw_mul(p.s22, z2)
    return integral, wp.cw_mul(p.phi, x) + wp.cw_mul(p.s11, z1)


@wp.func
def quantize(out: wp.vec3d, residual: wp.vec3d, lsb: wp.vec3d):
    """Output counts (times the LSB) and the carried residual below one LSB, per axis (lsb 0: passed
    through)."""
    total = out + residual
    y = total
    for a in range(3):
        if lsb[a] > wp.float64(0.0):
            y[a] = lsb[a] * wp.round(total[a] / lsb[a])
    return y, total - y


@wp.func
def triad_output(
    t: SensorTerms,
    k: TermConstants,
    true_inc: wp.vec3d,
    dv_true: wp.vec3d,
    bias: wp.vec3d,
    scale: wp.vec3d,
    noise: wp.vec3d,
    stochastic: wp.vec3d,
    residual: wp.vec3d,
    h: wp.float64,
):
    """One sub-sample of one triad in the full model; with every term off it is `sensor_output` bit
    for bit."""
    one = wp.float64(1.0)
    d = true_inc
    if t.misalign_on != 0:
        d = true_inc + k.misalign * true_inc
    raw = d + bias * h + noise
    if t.gsens_on != 0:
        raw = raw + k.gsens * dv_true
    if t.gm_on != 0 or t.rw_on != 0:
        raw = raw + stochastic
    out = wp.vec3d((one + scale[0]) * raw[0], (one + scale[1]) * raw[1], (one + scale[2]) * raw[2])
    if t.asym_on != 0:
        out = out + wp.cw_mul(k.half_asym, wp.vec3d(wp.abs(raw[0]), wp.abs(raw[1]), wp.abs(raw[2])))
    r = residual
    if t.quant_on != 0:
        out, r = quantize(out, residual, t.lsb)
    return out, r


@wp.func
def stochastic_pair(
    t: SensorTerms, gm: wp.vec3d, rw: wp.vec3d, key: wp.vec2ui, ship: wp.int64, step: wp.int64
):
    """Integrals of the Gauss-Markov and random-walk states over both sub-intervals of an update,
    and the states at its end."""
    s1 = zero3()
    s2 = zero3()
    gm_end = gm
    rw_end = rw
    if t.gm_on != 0:
        z = normal_lanes6(key, ship, step, t.stream)
        i1, x1 = process_step(t.gm, gm, z, 0)
        i2, x2 = process_step(t.gm, x1, z, 6)
        s1 = s1 + i1
        s2 = s2 + i2
        gm_end = x2
    if t.rw_on != 0:
        z = normal_lanes6(key, ship, step, t.stream + wp.uint32(PROCESS_STREAM_RW))
        j1, y1 = process_step(t.rw, rw, z, 0)
        j2, y2 = process_step(t.rw, y1, z, 6)
        s1 = s1 + j1
        s2 = s2 + j2
        rw_end = y2
    return s1, s2, gm_end, rw_end


@wp.func
def sense_full(
    imu: ImuModel,
    k: SensorConstants,
    kg: TermConstants,
    ka: TermConstants,
    state: SensorState,
    ship_global: wp.int64,
    step: wp.int64,
    truth: Increments,
    h: wp.float64,
):
    """One update of the full model: the measured increments and the sensor state after it."""
    g1, g2, a1, a2 = white_noise(imu, k, ship_global, step)
    sg1, sg2, gyro_gm, gyro_rw = stochastic_pair(
        imu.gyro_terms, state.gyro_gm, state.gyro_rw, imu.key, ship_global, step
    )
    sa1, sa2, accel_gm, accel_rw = stochastic_pair(
        imu.accel_terms, state.accel_gm, state.accel_rw, imu.key, ship_global, step
    )
    dtheta1, rg1 = triad_output(
        imu.gyro_terms,
        kg,
        truth.dtheta1,
        truth.dv1,
        k.gyro_bias,
        k.gyro_scale,
        g1,
        sg1,
        state.gyro_residual,
        h,
    )
    dtheta2, rg2 = triad_output(
        imu.gyro_terms, kg, truth.dtheta2, truth.dv2, k.gyro_bias, k.gyro_scale, g2, sg2, rg1, h
    )
    dv1, ra1 = triad_output(
        imu.accel_terms,
        ka,
        truth.dv1,
        truth.dv1,
        k.accel_bias,
        k.accel_scale,
        a1,
        sa1,
        state.accel_residual,
        h,
    )
    dv2, ra2 = triad_output(
        imu.accel_terms, ka, truth.dv2, truth.dv2, k.accel_bias, k.accel_scale, a2, sa2, ra1, h
    )
    out = Increments()
    out.dtheta1 = dtheta1
    out.dtheta2 = dtheta2
    out.dv1 = dv1
    out.dv2 = dv2
    s = SensorState()
    s.gyro_gm = gyro_gm
    s.gyro_rw = gyro_rw
    s.accel_gm = accel_gm
    s.accel_rw = accel_rw
    s.gyro_residual = rg2
    s.accel_residual = ra2
    return out, s
