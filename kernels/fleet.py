"""Fused fleet kernels: one thread per ship, the time loop inside, state in registers, decimated
outputs.

    trajectory generator -> gyro / accelerometer simulators -> strapdown solver -> error vs truth

Kernel parameters are grouped as model (Motion, ImuModel, RunConfig), data in/out (FleetState: what
is carried between launches) and data out (FleetOutput: the epoch buffer and recorded increments).

`fleet_init` sets every ship at t = 0 (truth and an exactly initialised INS) and writes epoch 0;
the advance kernel runs `n_steps` updates from `step0`, carrying the state across launches
bit-exactly, so any time-chunking gives identical results. The per-ship time loop is written once
(`_advance`), composed of stages chosen at compile time by `Variant` (mujoco_warp forward.py's named
stages, variants from one cached builder, `advance_kernel_of`, named by one rule, `kernel_name`):

- truth: "per-ship" (each thread integrates its ship's truth, compiled for the scenario's kind of
  motion, kernels/trajectory.py `MotionKind`), "shared" (every ship reads one truth chunk,
  `truth_chunk`) or "precomputed" (each ship reads its own truth, integrated by another kernel:
  benchmarks/gpu_split.py);
- sense: "default" (scale factor, bias, white noise) or "full" (kernels/imu.py `sense_full`:
  Gauss-Markov and random-walk biases, misalignment, g-sensitivity, scale-factor asymmetry,
  quantization, its state carried in `FleetState.sensor`, set by `sensor_init`);
- correct: "none" (free inertial), "estimator" (the per-ship Kalman filter of kernels/estimator.py
  with the aiding sources of kernels/aiding.py and the alignment of kernels/alignment.py, started
  by `filter_init`) or "damping" (the loops of kernels/damping.py).

The advance kernel's parameters are (truth source, imu, cfg, state, step0, n_steps, out,
correction): the truth source a Motion (per-ship), a SharedTruth or a ShipTruth, the correction's
arguments a NoCorrection, EstimatorArgs or DampingArgs struct. Every variant, the generic two-sample
free-inertial kernels too, compiles into a module of its own on first use, so this module (the init,
truth and replay kernels every run loads) never carries a kernel the run does not launch. Benchmark
variants (register caps, constants reloaded every update) come from the same builder. `truth_init`
starts the truth alone (shared truth, truth profile); `mechanize_replay` runs the same strapdown on
user increments. A scenario with
[initial_error] perturbs each ship's INS after `fleet_init` (`apply_initial_error`)."""

import dataclasses
import functools

import warp as wp

from fleetins.engine.physics.choices import Algorithm, VerticalChannel
from fleetins.engine.physics.streams import word as stream_word

from .aiding import (
    Aiding,
    AidingState,
    aiding_due,
    body_velocity_fix,
    depth_fix,
    fix_due,
    gnss_bias_advance,
    gnss_fix,
    heading_fix,
    log_misalignment_truth,
    log_scale_truth,
)
from .alignment import (
    AlignmentModel,
    AlignmentState,
    coarse_alignment,
    half_way,
    initial_alignment_state,
    inertial_sums,
    moored_update,
)
from .attitude import (
    dcm_from_quat,
    euler_from_dcm,
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
)
from .damping import (
    DampingArgs,
    height_damping,
    horizontal_on,
    reference_velocity_difference,
    schuler_damping,
)
from .aiding import BodyVelocitySource, measured_body_velocity, measured_depth
from .earth import earth_point
from .error import write_epoch
from .estimator import (
    EstimatorModel,
    FilterArrays,
    FilterState,
    ScaleFactors,
    initial_covariance,
    propagate_covariance,
    reset_covariance,
    write_filter_epoch,
)
from .rng import normal_pair
from .imu import (
    ImuModel,
    Increments,
    SensorConstants,
    SensorState,
    TermConstants,
    initial_sensor_state,
    sense,
    sense_full,
    ship_constants,
    term_constants,
)
from .strapdown import UPDATES, NavState, strapdown_update, without_residues
from .trajectory import (
    GENERIC,
    SHIP_H0,
    SHIP_LAT0,
    SHIP_LON0,
    Motion,
    MotionKind,
    TruthState,
    segment_at,
    truth_model,
    truth_start,
    truth_update,
)

wp.set_module_options({"enable_backward": False})


@wp.struct
class RunConfig:
    ship0: wp.int64  # global id of launch-local ship 0 (noise key)
    dt: wp.float64  # update interval T; sub-interval T/2 (the strapdown algorithm is compiled in)
    vertical: wp.int32
    output_every: wp.int32  # updates per output epoch
    record: wp.int32  # 1 when some ship records its increments
    # the master's link to its slaves (transfer alignment; read by the "link" stage alone): a
    # message every `link_every` updates, the navigation solution (or with `link_perfect` the
    # truth of the master point) plus white noise of these sigmas (velocity N E D, attitude N E D)
    link_every: wp.int32
    link_perfect: wp.int32
    link_sigma_vel: wp.vec3d
    link_sigma_att: wp.vec3d


@wp.struct
class FleetState:
    """What every ship carries from one launch to the next."""

    truth: wp.array(dtype=TruthState)  # unused (length 1) when the truth is shared
    nav: wp.array(dtype=NavState)
    sensor: wp.array(dtype=SensorState)  # full sensor model only (length 1, unused, otherwise)


@wp.struct
class FleetOutput:
    """What a launch writes."""

    epochs: wp.array3d(
        dtype=wp.float64
    )  # [channel, local epoch, ship], channels of engine.physics.channels
    record_slot: wp.array(dtype=wp.int32)  # each ship's row in `record`, or -1
    record: wp.array3d(
        dtype=wp.float64
    )  # [row, sub-sample of the launch, measured dtheta dv, true dtheta dv]
    link: wp.array3d(dtype=wp.float64)  # [message of the launch, LINK_* component, ship]


@wp.func
def hold_vertical(nav: NavState, vertical: wp.int32, h_true: wp.float64, vd_true: wp.float64):
    """The vertical channel: replaced by the truth (external height reference), held, or left
    free."""
    out = nav
    if vertical == VerticalChannel.TRUTH:
        out.h = h_true
        out.v = wp.vec3d(nav.v[0], nav.v[1], vd_true)
    elif vertical == VerticalChannel.HOLD:
        out.h = nav.h_hold
        out.v = wp.vec3d(nav.v[0], nav.v[1], wp.float64(0.0))
    return out


@wp.func
def record_increments(
    record: wp.array3d(dtype=wp.float64),
    slot: wp.int32,
    r: wp.int32,
    meas: Increments,
    true_inc: Increments,
):
    """Sub-samples r, r+1 of a recorded ship: measured dtheta, dv, then the true dtheta, dv."""
    for a in range(3):
        record[slot, r, a] = meas.dtheta1[a]
        record[slot, r, a + 3] = meas.dv1[a]
        record[slot, r + 1, a] = meas.dtheta2[a]
        record[slot, r + 1, a + 3] = meas.dv2[a]
        record[slot, r, a + 6] = true_inc.dtheta1[a]
        record[slot, r, a + 9] = true_inc.dv1[a]
        record[slot, r + 1, a + 6] = true_inc.dtheta2[a]
        record[slot, r + 1, a + 9] = true_inc.dv2[a]


# one link message: position, NED velocity, attitude quaternion (body to NED, x y z w) and the body
# rate w_ib^b, in this order (kernels/transfer.py reads it); then, not sent, the master's true
# velocity error without the link's noise (the truth a slave filter's master-error states are
# judged against)
LINK_SENT = 13  # engine/store.py TRANSFER_LINK_COLUMNS, asserted in tests/test_transfer.py
LINK_WIDTH = 16
LINK_LAT, LINK_VEL, LINK_Q, LINK_RATE, LINK_TRUE_VEL_ERROR = 0, 3, 6, 10, 13
LINK_NOISE_STREAM = wp.constant(stream_word("link_noise"))


@wp.struct
class LinkMessage:
    """One message of the master's link (the LINK_* columns)."""

    lat: wp.float64
    lon: wp.float64
    h: wp.float64
    v: wp.vec3d
    q: wp.quatd
    w_ib: wp.vec3d


@wp.func
def sent_state(cfg: RunConfig, nav: NavState, st: TruthState, w_ib: wp.vec3d):
    """What the master sends before the link's noise: its solution and body rate, or with
    `link_perfect` the truth of its point."""
    msg = LinkMessage()
    msg.q = nav.q
    msg.v = nav.v
    msg.lat = nav.lat
    msg.lon = nav.lon
    msg.h = nav.h
    msg.w_ib = w_ib
    if cfg.link_perfect != 0:
        rpy = st.node.rpy
        msg.q = quat_from_euler(rpy[0], rpy[1], rpy[2])
        msg.v = st.node.vel
        msg.lat = st.lat
        msg.lon = st.lon
        msg.h = st.h
        msg.w_ib = st.node.w_ib_b
    return msg


@wp.func
def write_message(
    link: wp.array3d(dtype=wp.float64),
    m: wp.int32,
    i: wp.int32,
    msg: LinkMessage,
    true_vel_error: wp.vec3d,
):
    """Message m of ship i into a link buffer [message, LINK_* component, ship], with the unsent
    truth column (the master's velocity error without the link's noise)."""
    link[m, LINK_LAT, i] = msg.lat
    link[m, LINK_LAT + 1, i] = msg.lon
    link[m, LINK_LAT + 2, i] = msg.h
    for a in range(3):
        link[m, LINK_VEL + a, i] = msg.v[a]
        link[m, LINK_RATE + a, i] = msg.w_ib[a]
        link[m, LINK_TRUE_VEL_ERROR + a, i] = true_vel_error[a]
    for a in range(4):
        link[m, LINK_Q + a, i] = msg.q[a]


@wp.func
def write_link(
    link: wp.array3d(dtype=wp.float64),
    m: wp.int32,
    i: wp.int32,
    cfg: RunConfig,
    key: wp.vec2ui,
    ship_global: wp.int64,
    k: wp.int64,
    nav: NavState,
    st: TruthState,
    w_ib: wp.vec3d,
):
    """Message m of the launch at update count k: what the master sends (`sent_state`), with the
    link's white noise: the velocity plus n_v, the attitude rotated by n_a (C = (I - [n_a x])
    C_sent, as an attitude error)."""
    msg = sent_state(cfg, nav, st, w_ib)
    true_vel_error = msg.v - st.node.vel
    z1 = normal_pair(key, ship_global, k, wp.uint32(LINK_NOISE_STREAM))
    z2 = normal_pair(key, ship_global, k, wp.uint32(LINK_NOISE_STREAM + 1))
    z3 = normal_pair(key, ship_global, k, wp.uint32(LINK_NOISE_STREAM + 2))
    n_v = wp.cw_mul(cfg.link_sigma_vel, wp.vec3d(z1[0], z1[1], z2[0]))
    n_a = wp.cw_mul(cfg.link_sigma_att, wp.vec3d(z2[1], z3[0], z3[1]))
    msg.q = quat_normalize(quat_mul(quat_from_rotvec(-n_a), msg.q))
    msg.v = msg.v + n_v
    write_message(link, m, i, msg, true_vel_error)


@wp.func
def recording_slot(cfg: RunConfig, record_slot: wp.array(dtype=wp.int32), i: wp.int32):
    """Row of this ship in the increment recording, or -1."""
    if cfg.record != 0:
        return record_slot[i]
    return wp.int32(-1)


@wp.func
def measure(
    imu: ImuModel,
    consts: SensorConstants,
    cfg: RunConfig,
    ship_global: wp.int64,
    step: wp.int64,
    true_inc: Increments,
    slot: wp.int32,
    record: wp.array3d(dtype=wp.float64),
    j: wp.int32,
):
    """The sensors measure one update's true increments (and a recorded ship keeps both)."""
    meas = sense(imu, consts, ship_global, step, true_inc, cfg.dt * wp.float64(0.5))
    if slot >= 0:
        record_increments(record, slot, 2 * j, meas, true_inc)
    return meas


@wp.func
def measure_full(
    imu: ImuModel,
    consts: SensorConstants,
    kg: TermConstants,
    ka: TermConstants,
    sensor: SensorState,
    cfg: RunConfig,
    ship_global: wp.int64,
    step: wp.int64,
    true_inc: Increments,
    slot: wp.int32,
    record: wp.array3d(dtype=wp.float64),
    j: wp.int32,
):
    """`measure` with the full sensor model; returns the measured increments and the sensor state
    after them."""
    meas, sensor_out = sense_full(
        imu, consts, kg, ka, sensor, ship_global, step, true_inc, cfg.dt * wp.float64(0.5)
    )
    if slot >= 0:
        record_increments(record, slot, 2 * j, meas, true_inc)
    return meas, sensor_out


@functools.cache
def true_update_for(kind: MotionKind = GENERIC):
    """`true_update(motion, i, st, step, hs)` for one MotionKind (kernels/trajectory.py
    `truth_model`): the truth over update `step` (its two sub-intervals), the state at its end and
    the true increments."""
    update = truth_model(kind).truth_update

    def true_update(motion: Motion, i: wp.int32, st: TruthState, step: wp.int64, hs: wp.float64):
        u = wp.static(update)(motion, i, st, step, hs)
        inc = Increments()
        inc.dtheta1 = u.first.dtheta
        inc.dtheta2 = u.second.dtheta
        inc.dv1 = u.first.dv
        inc.dv2 = u.second.dv
        return u.second.state, inc

    return wp.func(
        true_update, name="true_update" + (f"_{kind.tag}" if kind.tag else ""), module="unique"
    )


true_update = true_update_for(GENERIC)


@wp.func
def initial_truth(motion: Motion, i: wp.int32):
    zero = wp.float64(0.0)
    st = TruthState()
    st.lat = motion.ship_start[i, SHIP_LAT0]
    st.lon = motion.ship_start[i, SHIP_LON0]
    st.h = motion.ship_start[i, SHIP_H0]
    st.lat_c = zero
    st.lon_c = zero
    st.h_c = zero
    st.segment = segment_at(motion, 0, zero)
    st.node = truth_start(motion, i, zero, st.lat, st.h, st.segment)
    return st


@wp.func
def initial_nav(st: TruthState):
    """The INS initialised exactly at the truth of t = 0."""
    zero = wp.float64(0.0)
    nav = NavState()
    rpy = st.node.rpy
    nav.q = quat_from_euler(rpy[0], rpy[1], rpy[2])
    nav.v = st.node.vel
    nav.lat = st.lat
    nav.lon = st.lon
    nav.h = st.h
    nav.dv_prev = wp.vec3d(zero, zero, zero)
    nav.dtheta_prev = wp.vec3d(zero, zero, zero)
    nav.dv_sub_prev = wp.vec3d(zero, zero, zero)
    nav.has_prev = 0
    nav.h_hold = st.h
    return without_residues(nav)


@wp.kernel
def sensor_init(imu: ImuModel, sensor_states: wp.array(dtype=SensorState)):
    """The full sensor model's state at t = 0 (Gauss-Markov start, zero random walks and
    residuals)."""
    i = wp.tid()
    sensor_states[i] = initial_sensor_state(imu, i)


@wp.kernel
def truth_init(motion: Motion, truth_states: wp.array(dtype=TruthState)):
    i = wp.tid()
    truth_states[i] = initial_truth(motion, i)


@wp.kernel
def fleet_init(motion: Motion, state: FleetState, out: FleetOutput):
    i = wp.tid()
    st = initial_truth(motion, i)
    nav = initial_nav(st)
    state.truth[i] = st
    state.nav[i] = nav
    write_epoch(out.epochs, 0, i, st, nav)


@wp.func
def perturbed_nav(nav: NavState, st: TruthState, att: wp.vec3d, vel: wp.vec3d, pos: wp.vec3d):
    """The INS initialised with errors: C_nav = (I - [phi x]) C_true (q_nav = q(-phi) q_true), v +
    dv, and the position moved by north, east, down metres at the true point's radii."""
    out = nav
    out.q = quat_normalize(quat_mul(quat_from_rotvec(-att), nav.q))
    out.v = nav.v + vel
    p = earth_point(st.node.sin_lat, st.node.cos_lat, st.h)
    out.lat = nav.lat + pos[0] * p.inv_r_meridian
    out.lon = nav.lon + pos[1] * p.inv_r_normal * p.sec_lat
    out.h = nav.h - pos[2]
    out.h_hold = out.h
    return without_residues(out)


@wp.kernel
def apply_initial_error(state: FleetState, errors: wp.array2d(dtype=wp.float64), out: FleetOutput):
    """After `fleet_init`: each ship's drawn initialisation error [ship, 9] (engine/physics/draws.py
    draw_initial_errors) applied to its INS, and epoch 0 written again."""
    i = wp.tid()
    st = state.truth[i]
    nav = perturbed_nav(
        state.nav[i],
        st,
        wp.vec3d(errors[i, 0], errors[i, 1], errors[i, 2]),
        wp.vec3d(errors[i, 3], errors[i, 4], errors[i, 5]),
        wp.vec3d(errors[i, 6], errors[i, 7], errors[i, 8]),
    )
    state.nav[i] = nav
    write_epoch(out.epochs, 0, i, st, nav)


# ------------------------------------------------------------------------------------------------
# The estimator stage (kernels/estimator.py, aiding.py, alignment.py): per-ship truth, the IMU
# increments corrected by the filter's bias estimates, covariance propagation every `prop_every`
# updates, the aiding sources' fixes with closed-loop feedback. Scenarios without a [filter] never
# run it.


@wp.struct
class EstimatorArgs:
    """The estimator stage's arguments: the filter's model, its sources, the alignment and the
    per-ship filter arrays."""

    model: EstimatorModel
    aiding: Aiding
    alignment: AlignmentModel
    arrays: FilterArrays
    aiding_state: wp.array(dtype=AidingState)
    alignment_state: wp.array(dtype=AlignmentState)


@wp.struct
class NoCorrection:
    """The arguments of the free-inertial stage: none."""


@wp.func
def scale_divisor(k: wp.vec3d):
    one = wp.float64(1.0)
    return wp.vec3d(one / (one + k[0]), one / (one + k[1]), one / (one + k[2]))


@wp.func
def bias_corrected(meas: Increments, fs: FilterState, hs: wp.float64, est: EstimatorModel):
    """The increments less the bias estimates, divided first by 1 + the scale-factor estimates where
    those are filter states (the sensor model is (1 + k) (true + bias h + noise),
    kernels/imu.py)."""
    out = Increments()
    g = fs.gyro_bias * hs
    a = fs.accel_bias * hs
    out.dtheta1 = meas.dtheta1 - g
    out.dtheta2 = meas.dtheta2 - g
    out.dv1 = meas.dv1 - a
    out.dv2 = meas.dv2 - a
    if est.sf_gyro > 0:
        s = scale_divisor(fs.gyro_scale)
        out.dtheta1 = wp.cw_mul(meas.dtheta1, s) - g
        out.dtheta2 = wp.cw_mul(meas.dtheta2, s) - g
    if est.sf_accel > 0:
        s = scale_divisor(fs.accel_scale)
        out.dv1 = wp.cw_mul(meas.dv1, s) - a
        out.dv2 = wp.cw_mul(meas.dv2, s) - a
    return out


@wp.func
def true_scale_factors(
    bv: BodyVelocitySource, key: wp.vec2ui, ship_global: wp.int64, gyro: wp.vec3d, accel: wp.vec3d
):
    sf = ScaleFactors()
    sf.gyro = gyro
    sf.accel = accel
    sf.log = log_scale_truth(bv, key, ship_global)
    sf.log_misalignment = log_misalignment_truth(bv, key, ship_global)
    return sf


@wp.kernel
def filter_init(
    imu: ImuModel,
    cfg: RunConfig,
    corr: EstimatorArgs,
    state: FleetState,
    out: FleetOutput,
):
    """After `fleet_init` (and the initial errors): P0 and zero estimates; epoch 0 of the filter's
    channels."""
    i = wp.tid()
    model = corr.model
    farr = corr.arrays
    nav = state.nav[i]
    initial_covariance(farr, i, model, nav.lat, nav.h)
    corr.aiding_state[i] = AidingState()
    corr.alignment_state[i] = initial_alignment_state()
    sf = true_scale_factors(
        corr.aiding.body_velocity,
        imu.key,
        cfg.ship0 + wp.int64(i),
        imu.gyro_scale[i],
        imu.accel_scale[i],
    )
    gyro_true = imu.gyro_bias[i]
    accel_true = imu.accel_bias[i]
    # a Gauss-Markov bias that starts stationary is part of the world's bias at t = 0 (as in
    # kernels/imu.py initial_sensor_state)
    if imu.gyro_terms.gm_on != 0:
        gyro_true = gyro_true + imu.gyro_terms.gm_start[i]
    if imu.accel_terms.gm_on != 0:
        accel_true = accel_true + imu.accel_terms.gm_start[i]
    write_filter_epoch(
        out.epochs,
        0,
        i,
        model.n_states,
        farr,
        nav,
        state.truth[i],
        farr.state[i],
        gyro_true,
        accel_true,
        model,
        sf,
    )


@wp.struct
class ReplayOutput:
    """Navigation solution of a replay at every `decimate`-th update: [ship, epoch, component]."""

    pos: wp.array3d(dtype=wp.float64)  # lat, lon (rad), h (m)
    vel: wp.array3d(dtype=wp.float64)  # NED, m/s
    q: wp.array3d(dtype=wp.float64)  # body-to-NED (x, y, z, w)
    rpy: wp.array3d(dtype=wp.float64)  # roll, pitch, heading (rad)


@wp.struct
class ReplayInput:
    """What a replay integrates: sub-sample increments [ship, 2*update + sub, axis], and the height
    and down velocity of a reference at the end of each update [ship, update] (read by the "truth"
    vertical channel only)."""

    dtheta: wp.array3d(dtype=wp.float64)
    dv: wp.array3d(dtype=wp.float64)
    h_ref: wp.array2d(dtype=wp.float64)
    vd_ref: wp.array2d(dtype=wp.float64)


@wp.kernel
def mechanize_replay(
    inp: ReplayInput,
    nav_states: wp.array(dtype=NavState),
    update0: wp.int32,
    n_updates: wp.int32,
    dt: wp.float64,
    algorithm: wp.int32,
    vertical: wp.int32,
    decimate: wp.int32,
    out: ReplayOutput,
):
    """Strapdown on user increments; outputs at every `decimate`-th update."""
    i = wp.tid()
    nav = nav_states[i]
    for j in range(n_updates):
        u = update0 + j
        inc = Increments()
        inc.dtheta1 = wp.vec3d(
            inp.dtheta[i, 2 * u, 0], inp.dtheta[i, 2 * u, 1], inp.dtheta[i, 2 * u, 2]
        )
        inc.dtheta2 = wp.vec3d(
            inp.dtheta[i, 2 * u + 1, 0], inp.dtheta[i, 2 * u + 1, 1], inp.dtheta[i, 2 * u + 1, 2]
        )
        inc.dv1 = wp.vec3d(inp.dv[i, 2 * u, 0], inp.dv[i, 2 * u, 1], inp.dv[i, 2 * u, 2])
        inc.dv2 = wp.vec3d(
            inp.dv[i, 2 * u + 1, 0], inp.dv[i, 2 * u + 1, 1], inp.dv[i, 2 * u + 1, 2]
        )
        nav = strapdown_update(nav, inc, dt, algorithm)
        h_ref = nav.h
        vd_ref = nav.v[2]
        if vertical == VerticalChannel.TRUTH:
            h_ref = inp.h_ref[i, u]
            vd_ref = inp.vd_ref[i, u]
        nav = hold_vertical(nav, vertical, h_ref, vd_ref)
        if (u + 1) % decimate == 0:
            e = (u + 1) / decimate
            out.pos[i, e, 0] = nav.lat
            out.pos[i, e, 1] = nav.lon
            out.pos[i, e, 2] = nav.h
            rpy = euler_from_dcm(dcm_from_quat(nav.q))
            for a in range(3):
                out.vel[i, e, a] = nav.v[a]
                out.rpy[i, e, a] = rpy[a]
                out.q[i, e, a] = nav.q[a]
            out.q[i, e, 3] = nav.q[3]
    nav_states[i] = nav


TRUTH_SAMPLE = 19  # lat lon h, vel(3), quat(4), f_b(3), w_ib_b(3), rpy(3) of one truth sample


@wp.func
def write_truth_sample(out: wp.array3d(dtype=wp.float64), i: wp.int32, e: wp.int32, st: TruthState):
    n = st.node
    q = quat_from_euler(n.rpy[0], n.rpy[1], n.rpy[2])
    out[i, e, 0] = st.lat
    out[i, e, 1] = st.lon
    out[i, e, 2] = st.h
    for a in range(3):
        out[i, e, 3 + a] = n.vel[a]
        out[i, e, 10 + a] = n.f_b[a]
        out[i, e, 13 + a] = n.w_ib_b[a]
        out[i, e, 16 + a] = n.rpy[a]
    for a in range(4):
        out[i, e, 6 + a] = q[a]


@wp.kernel
def truth_profile(
    motion: Motion,
    truth_states: wp.array(dtype=TruthState),
    sub0: wp.int64,
    n_sub: wp.int32,
    every: wp.int32,
    e0: wp.int64,
    last: wp.int32,
    hs: wp.float64,
    out: wp.array3d(dtype=wp.float64),
):
    """Truth at the sub-interval boundaries sub0 .. sub0 + n_sub - 1 that are multiples of `every`
    (row boundary / every - e0), advancing the carried truth by n_sub sub-intervals (sub0 and n_sub
    even: whole updates); `last` adds the end boundary."""
    i = wp.tid()
    st = truth_states[i]
    for j in range(n_sub / 2):
        b = sub0 + wp.int64(2 * j)
        if b % wp.int64(every) == wp.int64(0):
            write_truth_sample(out, i, wp.int32(b / wp.int64(every) - e0), st)
        u = truth_update(motion, i, st, b / wp.int64(2), hs)
        if (b + wp.int64(1)) % wp.int64(every) == wp.int64(0):
            write_truth_sample(
                out, i, wp.int32((b + wp.int64(1)) / wp.int64(every) - e0), u.first.state
            )
        st = u.second.state
    b_end = sub0 + wp.int64(n_sub)
    if last != 0 and b_end % wp.int64(every) == wp.int64(0):
        write_truth_sample(out, i, wp.int32(b_end / wp.int64(every) - e0), st)
    truth_states[i] = st


# ------------------------------------------------------------------------------------------------
# Shared truth: when every ship follows one trajectory (a sensor Monte Carlo), the truth is computed
# once per time chunk by `truth_chunk` and every ship thread of `fleet_advance_shared` reads the
# same increments. Per ship: noise, sensor model, strapdown and errors only. Each ship's results
# equal those of the fused kernel to rounding (the truth is the same function, compiled in another
# kernel).

SHARED_STEP = 14  # true dtheta1, dtheta2, dv1, dv2 of one update, then truth h and v_D at its end
SHARED_EPOCH = 11  # lat, lon, h, sin_lat, cos_lat, vel(3), rpy(3) at an output epoch


@wp.struct
class SharedTruth:
    """One time chunk of the truth shared by every ship."""

    steps: wp.array2d(dtype=wp.float64)  # [update of the chunk, SHARED_STEP]
    epochs: wp.array2d(dtype=wp.float64)  # [epoch of the chunk, SHARED_EPOCH]


@wp.kernel
def truth_chunk(
    motion: Motion,
    truth_states: wp.array(dtype=TruthState),
    step0: wp.int64,
    n_steps: wp.int32,
    output_every: wp.int32,
    hs: wp.float64,
    shared: SharedTruth,
):
    i = wp.tid()
    steps_out = shared.steps
    epochs_out = shared.epochs
    st = truth_states[i]
    for j in range(n_steps):
        st, inc = true_update(motion, i, st, step0 + wp.int64(j), hs)
        for a in range(3):
            steps_out[j, a] = inc.dtheta1[a]
            steps_out[j, 3 + a] = inc.dtheta2[a]
            steps_out[j, 6 + a] = inc.dv1[a]
            steps_out[j, 9 + a] = inc.dv2[a]
        steps_out[j, 12] = st.h
        steps_out[j, 13] = st.node.vel[2]
        if (j + 1) % output_every == 0:
            e = (j + 1) / output_every - 1
            epochs_out[e, 0] = st.lat
            epochs_out[e, 1] = st.lon
            epochs_out[e, 2] = st.h
            epochs_out[e, 3] = st.node.sin_lat
            epochs_out[e, 4] = st.node.cos_lat
            for a in range(3):
                epochs_out[e, 5 + a] = st.node.vel[a]
                epochs_out[e, 8 + a] = st.node.rpy[a]
    truth_states[i] = st


@wp.func
def shared_truth_at_epoch(epochs: wp.array2d(dtype=wp.float64), e: wp.int32):
    st = TruthState()
    st.lat = epochs[e, 0]
    st.lon = epochs[e, 1]
    st.h = epochs[e, 2]
    st.node.sin_lat = epochs[e, 3]
    st.node.cos_lat = epochs[e, 4]
    st.node.vel = wp.vec3d(epochs[e, 5], epochs[e, 6], epochs[e, 7])
    st.node.rpy = wp.vec3d(epochs[e, 8], epochs[e, 9], epochs[e, 10])
    return st


@wp.func
def shared_increments(steps: wp.array2d(dtype=wp.float64), j: wp.int32):
    inc = Increments()
    inc.dtheta1 = wp.vec3d(steps[j, 0], steps[j, 1], steps[j, 2])
    inc.dtheta2 = wp.vec3d(steps[j, 3], steps[j, 4], steps[j, 5])
    inc.dv1 = wp.vec3d(steps[j, 6], steps[j, 7], steps[j, 8])
    inc.dv2 = wp.vec3d(steps[j, 9], steps[j, 10], steps[j, 11])
    return inc


@wp.struct
class ShipTruth:
    """Each ship's truth of one launch, integrated beforehand by another kernel (the split
    variant of benchmarks/gpu_split.py), in the shared layout with the ship the fastest index; the
    launch starts `to_epoch` updates before epoch row `epoch0`."""

    steps: wp.array3d(dtype=wp.float64)  # [update of the launch, SHARED_STEP, ship]
    epochs: wp.array3d(dtype=wp.float64)  # [epoch, SHARED_EPOCH, ship]
    epoch0: wp.int32
    to_epoch: wp.int32


@wp.func
def ship_truth_at_epoch(epochs: wp.array3d(dtype=wp.float64), e: wp.int32, i: wp.int32):
    st = TruthState()
    st.lat = epochs[e, 0, i]
    st.lon = epochs[e, 1, i]
    st.h = epochs[e, 2, i]
    st.node.sin_lat = epochs[e, 3, i]
    st.node.cos_lat = epochs[e, 4, i]
    st.node.vel = wp.vec3d(epochs[e, 5, i], epochs[e, 6, i], epochs[e, 7, i])
    st.node.rpy = wp.vec3d(epochs[e, 8, i], epochs[e, 9, i], epochs[e, 10, i])
    return st


@wp.func
def ship_increments(steps: wp.array3d(dtype=wp.float64), j: wp.int32, i: wp.int32):
    inc = Increments()
    inc.dtheta1 = wp.vec3d(steps[j, 0, i], steps[j, 1, i], steps[j, 2, i])
    inc.dtheta2 = wp.vec3d(steps[j, 3, i], steps[j, 4, i], steps[j, 5, i])
    inc.dv1 = wp.vec3d(steps[j, 6, i], steps[j, 7, i], steps[j, 8, i])
    inc.dv2 = wp.vec3d(steps[j, 9, i], steps[j, 10, i], steps[j, 11, i])
    return inc


# ------------------------------------------------------------------------------------------------
# The advance kernel: the per-ship time loop, written once. Each stage is chosen at compile time
# (`wp.static`), so a variant's code is its stages' alone.

PER_SHIP, SHARED, PRECOMPUTED = "per-ship", "shared", "precomputed"
DEFAULT, FULL = "default", "full"
NONE, ESTIMATOR, DAMPING = "none", "estimator", "damping"


@dataclasses.dataclass(frozen=True)
class Variant:
    """One advance kernel: its stages, the strapdown algorithm, the kind of motion its per-ship
    truth is compiled for (GENERIC reads the choices from the Motion struct at run time; ignored
    with shared truth) and the benchmark options (the per-ship sensor constants reloaded every
    update instead of once per launch; a CUDA register cap)."""

    truth: str = PER_SHIP  # PER_SHIP | SHARED | PRECOMPUTED
    sense: str = DEFAULT  # DEFAULT | FULL
    correct: str = NONE  # NONE | ESTIMATOR | DAMPING
    algorithm: Algorithm = Algorithm.TWO_SAMPLE
    motion: MotionKind = GENERIC
    reload_constants: bool = False
    max_registers: int | None = None
    link: bool = False  # the master's link messages to its slaves (transfer alignment)

    def __post_init__(self):
        if self.truth not in (PER_SHIP, SHARED, PRECOMPUTED):
            raise ValueError(f"Variant: truth must be {PER_SHIP!r}, {SHARED!r} or {PRECOMPUTED!r}")
        if self.sense not in (DEFAULT, FULL):
            raise ValueError(f"Variant: sense must be {DEFAULT!r} or {FULL!r}")
        if self.correct not in (NONE, ESTIMATOR, DAMPING):
            raise ValueError(f"Variant: correct must be {NONE!r}, {ESTIMATOR!r} or {DAMPING!r}")
        if self.truth != PER_SHIP and self.correct != NONE:
            raise ValueError("Variant: the estimator and damping stages need per-ship truth")
        if self.truth != PER_SHIP and self.link:
            raise ValueError("Variant: the link stage needs per-ship truth")
        object.__setattr__(self, "algorithm", Algorithm(self.algorithm))
        object.__setattr__(
            self, "motion", MotionKind(*self.motion) if self.truth == PER_SHIP else GENERIC
        )

    @property
    def product(self) -> bool:
        """A generic two-sample free-inertial kernel without benchmark options (the product's
        module-level kernels `fleet_advance` ...)."""
        return (
            self.correct == NONE
            and self.algorithm == Algorithm.TWO_SAMPLE
            and self.motion == GENERIC
            and not self.reload_constants
            and self.max_registers is None
            and not self.link
        )


def kernel_name(v: Variant) -> str:
    """The one naming rule: fleet_advance, then _shared, _aided or _damped, _full, the algorithm
    other than two-sample, the motion's tag, then the benchmark options."""
    return (
        "fleet_advance"
        + ("" if v.truth == PER_SHIP else f"_{v.truth}")
        + {NONE: "", ESTIMATOR: "_aided", DAMPING: "_damped"}[v.correct]
        + ("_full" if v.sense == FULL else "")
        + (f"_{v.algorithm.name.lower()}" if v.algorithm != Algorithm.TWO_SAMPLE else "")
        + (f"_{v.motion.tag}" if v.motion.tag else "")
        + ("_link" if v.link else "")
        + ("_reload" if v.reload_constants else "")
        + (f"_r{v.max_registers}" if v.max_registers else "")
    )


def _advance(v: Variant):
    """The advance body of one variant (the module docstring lists the stages)."""
    update = UPDATES[v.algorithm]
    true_update = true_update_for(v.motion)
    per_ship = v.truth == PER_SHIP
    shared = v.truth == SHARED
    precomputed = v.truth == PRECOMPUTED
    full = v.sense == FULL
    estimator = v.correct == ESTIMATOR
    damping = v.correct == DAMPING
    correcting = v.correct != NONE
    reload_constants = v.reload_constants
    link = v.link

    def fleet_advance(src, imu, cfg, state, step0, n_steps, out, corr):
        i = wp.tid()
        if wp.static(per_ship):
            st = state.truth[i]
        nav = state.nav[i]
        if wp.static(estimator):
            model = corr.model
            aid = corr.aiding
            align = corr.alignment
            farr = corr.arrays
            fs = farr.state[i]
            ais = corr.aiding_state[i]
            als = corr.alignment_state[i]
            sum_dv = fs.sum_dv
            sum_dtheta = fs.sum_dtheta
        if wp.static(damping):
            ds = corr.state[i]
        hs = cfg.dt * wp.float64(0.5)
        ship_global = cfg.ship0 + wp.int64(i)
        consts = ship_constants(imu, i, hs)
        if wp.static(estimator):
            sf = true_scale_factors(
                aid.body_velocity, imu.key, ship_global, consts.gyro_scale, consts.accel_scale
            )
        slot = recording_slot(cfg, out.record_slot, i)
        if wp.static(damping):
            t_bv = wp.float64(corr.body_velocity.schedule.every) * cfg.dt
            t_depth = wp.float64(corr.depth.schedule.every) * cfg.dt
        if wp.static(full):
            sensor = state.sensor[i]
            kg = term_constants(imu.gyro_terms, i)
            ka = term_constants(imu.accel_terms, i)
        if wp.static(not correcting):
            to_epoch = cfg.output_every
            epoch = wp.int32(0)
        if wp.static(precomputed):
            to_epoch = src.to_epoch
            epoch = src.epoch0
        for j in range(n_steps):
            if wp.static(reload_constants):
                consts = ship_constants(imu, i, hs)
            step = step0 + wp.int64(j)
            # truth
            if wp.static(shared):
                true_inc = shared_increments(src.steps, j)
            elif wp.static(precomputed):
                true_inc = ship_increments(src.steps, j, i)
            else:
                st, true_inc = wp.static(true_update)(src, i, st, step, hs)
            # sense
            if wp.static(full):
                meas, sensor = measure_full(
                    imu,
                    consts,
                    kg,
                    ka,
                    sensor,
                    cfg,
                    ship_global,
                    step,
                    true_inc,
                    slot,
                    out.record,
                    j,
                )
            else:
                meas = measure(imu, consts, cfg, ship_global, step, true_inc, slot, out.record, j)
            # navigate and correct
            if wp.static(estimator):
                corrected = bias_corrected(meas, fs, hs, model)
                nav = hold_vertical(
                    wp.static(update)(nav, corrected, cfg.dt), cfg.vertical, st.h, st.node.vel[2]
                )
                sum_dv = sum_dv + corrected.dv1 + corrected.dv2
                sum_dtheta = sum_dtheta + corrected.dtheta1 + corrected.dtheta2
                k = step + wp.int64(1)
                if k <= align.coarse:
                    als = inertial_sums(als, meas.dtheta1, meas.dtheta2, meas.dv1, meas.dv2)
                    if k == align.coarse / wp.int64(2):
                        als = half_way(als)
                    if k == align.coarse:
                        nav = coarse_alignment(
                            nav,
                            als,
                            wp.float64(align.coarse / wp.int64(2)) * cfg.dt,
                            wp.float64(k) * cfg.dt,
                            src.ship_start[i, SHIP_LAT0],
                            src.ship_start[i, SHIP_LON0],
                            src.ship_start[i, SHIP_H0],
                        )
                        nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                        reset_covariance(
                            farr,
                            i,
                            model,
                            nav.lat,
                            nav.h,
                            align.p0_att,
                            align.p0_vel,
                            align.p0_pos,
                        )
                        sum_dv = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
                        sum_dtheta = sum_dv
                if k % wp.int64(model.prop_every) == wp.int64(0):
                    propagate_covariance(
                        farr,
                        i,
                        model,
                        nav,
                        dcm_from_quat(nav.q),
                        sum_dv / model.prop_dt,
                        sum_dtheta / model.prop_dt,
                    )
                    sum_dv = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
                    sum_dtheta = sum_dv
                    if k > align.coarse and k <= align.end:
                        nav, fs = moored_update(
                            farr,
                            i,
                            model,
                            align,
                            nav,
                            fs,
                            src.ship_start[i, SHIP_LAT0],
                            src.ship_start[i, SHIP_LON0],
                            src.ship_start[i, SHIP_H0],
                        )
                        nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                    # the aiding sources, dispatched here alone (kernels/aiding.py); the body rate
                    # at the end of the update from its two corrected half-increments (a linear
                    # rate)
                    w_ib = (wp.float64(3.0) * corrected.dtheta2 - corrected.dtheta1) / cfg.dt
                    ais = gnss_bias_advance(aid.gnss, ais, imu.key, ship_global, k)
                    if fix_due(aid.gnss, k, i):
                        nav, fs = gnss_fix(
                            farr,
                            i,
                            model,
                            aid.gnss,
                            imu.key,
                            ship_global,
                            k,
                            nav,
                            fs,
                            ais.gnss_bias,
                            st,
                            w_ib,
                        )
                        nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                    bv = aid.body_velocity.schedule
                    if aiding_due(bv.every, bv.first, bv.last, k):
                        nav, fs = body_velocity_fix(
                            farr,
                            i,
                            model,
                            aid.body_velocity,
                            imu.key,
                            ship_global,
                            k,
                            nav,
                            fs,
                            st,
                            w_ib,
                        )
                        nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                    dp = aid.depth.schedule
                    if aiding_due(dp.every, dp.first, dp.last, k):
                        nav, fs = depth_fix(
                            farr, i, model, aid.depth, imu.key, ship_global, k, nav, fs, st.h
                        )
                    hd = aid.heading.schedule
                    if aiding_due(hd.every, hd.first, hd.last, k):
                        nav, fs = heading_fix(
                            farr,
                            i,
                            model,
                            aid.heading,
                            imu.key,
                            ship_global,
                            k,
                            nav,
                            fs,
                            st.node.rpy[2],
                        )
                        nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
            elif wp.static(shared):
                nav = hold_vertical(
                    wp.static(update)(nav, meas, cfg.dt),
                    cfg.vertical,
                    src.steps[j, 12],
                    src.steps[j, 13],
                )
            elif wp.static(precomputed):
                nav = hold_vertical(
                    wp.static(update)(nav, meas, cfg.dt),
                    cfg.vertical,
                    src.steps[j, 12, i],
                    src.steps[j, 13, i],
                )
            else:
                nav = hold_vertical(
                    wp.static(update)(nav, meas, cfg.dt), cfg.vertical, st.h, st.node.vel[2]
                )
            if wp.static(damping):
                k = step + wp.int64(1)
                bv = corr.body_velocity.schedule
                # the off windows are looked up only at a reading (`and` short-circuits in Warp)
                if aiding_due(bv.every, bv.first, bv.last, k) and horizontal_on(corr.model, k):
                    # body rate at the end of the update from its two half-increments (a linear
                    # rate)
                    w_ib = (wp.float64(3.0) * meas.dtheta2 - meas.dtheta1) / cfg.dt
                    reading = measured_body_velocity(
                        corr.body_velocity, imu.key, ship_global, k, st
                    )
                    nav = schuler_damping(
                        nav,
                        corr.model,
                        reference_velocity_difference(corr.body_velocity, nav, reading, w_ib),
                        t_bv,
                    )
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                dp = corr.depth.schedule
                if corr.model.vertical != 0 and aiding_due(dp.every, dp.first, dp.last, k):
                    h_ref_depth = -measured_depth(corr.depth, imu.key, ship_global, k, st.h)
                    nav, ds = height_damping(nav, ds, corr.model, h_ref_depth, t_depth)
            # the link to the slaves: the master's message at the end of every link_every-th update
            # (a launch starts on a message boundary: engine/transfer.py)
            if wp.static(link):
                if (j + 1) % cfg.link_every == 0:
                    if wp.static(estimator):
                        w_link = (wp.float64(3.0) * corrected.dtheta2 - corrected.dtheta1) / cfg.dt
                    else:
                        w_link = (wp.float64(3.0) * meas.dtheta2 - meas.dtheta1) / cfg.dt
                    write_link(
                        out.link,
                        (j + 1) / cfg.link_every - 1,
                        i,
                        cfg,
                        imu.key,
                        ship_global,
                        step + wp.int64(1),
                        nav,
                        st,
                        w_link,
                    )
            # outputs: the free-inertial stages count down to the next epoch; the correcting ones
            # keep their modulo test (fewer live values across their corrections on sm_90)
            if wp.static(correcting):
                if (j + 1) % cfg.output_every == 0:
                    e = (j + 1) / cfg.output_every - 1
                    write_epoch(out.epochs, e, i, st, nav)
                    if wp.static(estimator):
                        # the world's bias as the filter's bias state sees it: the ship's constant,
                        # and with the full sensor model its Gauss-Markov and random-walk states
                        gyro_true = consts.gyro_bias
                        accel_true = consts.accel_bias
                        if wp.static(full):
                            gyro_true = consts.gyro_bias + sensor.gyro_gm + sensor.gyro_rw
                            accel_true = consts.accel_bias + sensor.accel_gm + sensor.accel_rw
                        write_filter_epoch(
                            out.epochs,
                            e,
                            i,
                            model.n_states,
                            farr,
                            nav,
                            st,
                            fs,
                            gyro_true,
                            accel_true,
                            model,
                            sf,
                        )
            else:
                to_epoch -= 1
                if to_epoch == 0:  # (j + 1) % output_every == 0 without an integer division
                    if wp.static(shared):
                        write_epoch(
                            out.epochs, epoch, i, shared_truth_at_epoch(src.epochs, epoch), nav
                        )
                    elif wp.static(precomputed):
                        write_epoch(
                            out.epochs, epoch, i, ship_truth_at_epoch(src.epochs, epoch, i), nav
                        )
                    else:
                        write_epoch(out.epochs, epoch, i, st, nav)
                    epoch += 1
                    to_epoch = cfg.output_every
        if wp.static(per_ship):
            state.truth[i] = st
        state.nav[i] = nav
        if wp.static(estimator):
            fs.sum_dv = sum_dv
            fs.sum_dtheta = sum_dtheta
            farr.state[i] = fs
            corr.aiding_state[i] = ais
            corr.alignment_state[i] = als
        if wp.static(damping):
            corr.state[i] = ds
        if wp.static(full):
            state.sensor[i] = sensor

    fleet_advance.__annotations__ = {
        "src": {PER_SHIP: Motion, SHARED: SharedTruth, PRECOMPUTED: ShipTruth}[v.truth],
        "imu": ImuModel,
        "cfg": RunConfig,
        "state": FleetState,
        "step0": wp.int64,
        "n_steps": wp.int32,
        "out": FleetOutput,
        "corr": {NONE: NoCorrection, ESTIMATOR: EstimatorArgs, DAMPING: DampingArgs}[v.correct],
    }
    return fleet_advance


@functools.cache
def advance_kernel_of(v: Variant):
    """The cached builder of advance kernels (mujoco_warp warp_util.py `cache_kernel`): every
    variant in a module of its own, the generic ones too, so that this module keeps only the small
    init, truth and replay kernels that every run loads (a CUDA build compiles a module whole: with
    the four generic advance kernels in it, it did not finish in 450 s on an H100 host, against
    35-130 s for the one advance kernel a run launches; BENCHMARKS.md)."""
    return wp.kernel(
        _advance(v),
        name=kernel_name(v),
        module="unique",
        cuda_max_registers=v.max_registers,
        enable_backward=False,
    )


fleet_advance = advance_kernel_of(Variant())
fleet_advance_full = advance_kernel_of(Variant(sense=FULL))
fleet_advance_shared = advance_kernel_of(Variant(truth=SHARED))
fleet_advance_shared_full = advance_kernel_of(Variant(truth=SHARED, sense=FULL))


def advance_kernel(
    shared: bool,
    reload_constants: bool = False,
    max_registers: int | None = None,
    full: bool = False,
    algorithm: Algorithm = Algorithm.TWO_SAMPLE,
    motion: MotionKind = GENERIC,
):
    """The free-inertial advance kernel for one strapdown algorithm (shared truth or per-ship;
    `full`: with the full sensor model; `motion`: the per-ship truth compiled for that MotionKind,
    ignored with shared truth), or a benchmark variant of it (`Variant`)."""
    return advance_kernel_of(
        Variant(
            truth=SHARED if shared else PER_SHIP,
            sense=FULL if full else DEFAULT,
            algorithm=Algorithm(algorithm),
            motion=motion,
            reload_constants=bool(reload_constants),
            max_registers=max_registers,
        )
    )


def aided_kernel(
    full: bool = False, algorithm: Algorithm = Algorithm.TWO_SAMPLE, motion: MotionKind = GENERIC
):
    """The estimator's advance kernel (per-ship truth; `full`: the full sensor model; `motion`: the
    truth compiled for that MotionKind)."""
    return advance_kernel_of(
        Variant(
            correct=ESTIMATOR, sense=FULL if full else DEFAULT, algorithm=algorithm, motion=motion
        )
    )


def damped_kernel(
    full: bool = False, algorithm: Algorithm = Algorithm.TWO_SAMPLE, motion: MotionKind = GENERIC
):
    """The damping loops' advance kernel (per-ship truth; `full`, `motion` as `aided_kernel`)."""
    return advance_kernel_of(
        Variant(
            correct=DAMPING, sense=FULL if full else DEFAULT, algorithm=algorithm, motion=motion
        )
    )
