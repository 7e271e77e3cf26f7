"""Fused fleet kernels: one thread per ship, the time loop inside, state in registers, decimated
outputs.

    trajectory generator -> gyro / accelerometer simulators -> strapdown solver -> error vs truth

Kernel parameters are grouped as model (Motion, ImuModel, RunConfig), data in/out (FleetState: what
is carried between launches) and data out (FleetOutput: the epoch buffer and recorded increments).

`fleet_init` sets every ship at t = 0 (truth and an exactly initialised INS) and writes epoch 0;
`fleet_advance` runs `n_steps` updates from `step0`, carrying the state across launches bit-exactly,
so any time-chunking gives identical results. The `_full` kernels run the full sensor model
(kernels/imu.py `sense_full`: Gauss-Markov and random-walk biases, misalignment, g-sensitivity,
scale-factor asymmetry, quantization) and carry its state in `FleetState.sensor` (set by
`sensor_init`); a scenario without those terms runs the default kernels, whose code is the same as
before the full model existed. `truth_init` starts the truth alone (shared truth, truth profile);
`mechanize_replay` runs the same strapdown on user increments. The per-ship advance kernels a run
uses are compiled for its kind of motion (`advance_kernel(..., motion=...)`, `aided_kernel`;
kernels/trajectory.py `MotionKind`): same bits as the generic kernels of this module, without their
run-time switches. Variants of the advance kernels for benchmarks (register caps, constants reloaded
every update) come from the same cached factory. A scenario with [initial_error] perturbs each
ship's INS after `fleet_init` (`apply_initial_error`); one with a [filter] runs the aided kernels of
`aided_kernel` instead (per-ship truth, the Kalman filter of kernels/filter.py, GNSS, log / DVL and
depth fixes, alignment), each in a module of its own, started by `filter_init`."""

import functools

import warp as wp

from fleetins.engine.physics.choices import Algorithm, VerticalChannel

from .attitude import (
    dcm_from_quat,
    euler_from_dcm,
    quat_from_euler,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
)
from .earth import earth_point
from .error import write_epoch
from .filter import (
    FilterArrays,
    FilterModel,
    FilterState,
    ScaleFactors,
    aiding_due,
    body_velocity_fix,
    coarse_alignment,
    depth_fix,
    fix_due,
    gnss_bias_advance,
    gnss_fix,
    heading_fix,
    inertial_sums,
    initial_covariance,
    log_misalignment_truth,
    log_scale_truth,
    moored_update,
    propagate_covariance,
    reset_covariance,
    write_filter_epoch,
)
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
    """After `fleet_init`: each ship's drawn initialisation error [ship, 9] (engine/parameters.py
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


def _fleet_advance(
    reload_constants: bool,
    full: bool = False,
    algorithm: Algorithm = Algorithm.TWO_SAMPLE,
    motion_kind: MotionKind = GENERIC,
):
    update = UPDATES[algorithm]
    true_update = true_update_for(motion_kind)

    def fleet_advance(
        motion: Motion,
        imu: ImuModel,
        cfg: RunConfig,
        state: FleetState,
        step0: wp.int64,
        n_steps: wp.int32,
        out: FleetOutput,
    ):
        i = wp.tid()
        st = state.truth[i]
        nav = state.nav[i]
        hs = cfg.dt * wp.float64(0.5)
        ship_global = cfg.ship0 + wp.int64(i)
        consts = ship_constants(imu, i, hs)
        slot = recording_slot(cfg, out.record_slot, i)
        if wp.static(full):
            sensor = state.sensor[i]
            kg = term_constants(imu.gyro_terms, i)
            ka = term_constants(imu.accel_terms, i)
        to_epoch = cfg.output_every
        epoch = wp.int32(0)
        for j in range(n_steps):
            if wp.static(reload_constants):
                consts = ship_constants(imu, i, hs)
            step = step0 + wp.int64(j)
            st, true_inc = wp.static(true_update)(motion, i, st, step, hs)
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
            nav = hold_vertical(
                wp.static(update)(nav, meas, cfg.dt), cfg.vertical, st.h, st.node.vel[2]
            )
            to_epoch -= 1
            if to_epoch == 0:  # (j + 1) % output_every == 0, without an integer division per update
                write_epoch(out.epochs, epoch, i, st, nav)
                epoch += 1
                to_epoch = cfg.output_every
        state.truth[i] = st
        state.nav[i] = nav
        if wp.static(full):
            state.sensor[i] = sensor

    return fleet_advance


fleet_advance = wp.kernel(_fleet_advance(False), name="fleet_advance")
fleet_advance_full = wp.kernel(_fleet_advance(False, True), name="fleet_advance_full")


# ------------------------------------------------------------------------------------------------------------
# Aided kernels (kernels/filter.py): per-ship truth, the IMU increments corrected by the filter's
# bias estimates, covariance propagation every `prop_every` updates, GNSS fixes with closed-loop
# feedback. Scenarios without a [filter] never run them.


@wp.func
def scale_divisor(k: wp.vec3d):
    one = wp.float64(1.0)
    return wp.vec3d(one / (one + k[0]), one / (one + k[1]), one / (one + k[2]))


@wp.func
def bias_corrected(meas: Increments, fs: FilterState, hs: wp.float64, model: FilterModel):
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
    if model.sf_gyro > 0:
        s = scale_divisor(fs.gyro_scale)
        out.dtheta1 = wp.cw_mul(meas.dtheta1, s) - g
        out.dtheta2 = wp.cw_mul(meas.dtheta2, s) - g
    if model.sf_accel > 0:
        s = scale_divisor(fs.accel_scale)
        out.dv1 = wp.cw_mul(meas.dv1, s) - a
        out.dv2 = wp.cw_mul(meas.dv2, s) - a
    return out


@wp.func
def true_scale_factors(
    model: FilterModel, key: wp.vec2ui, ship_global: wp.int64, gyro: wp.vec3d, accel: wp.vec3d
):
    sf = ScaleFactors()
    sf.gyro = gyro
    sf.accel = accel
    sf.log = log_scale_truth(model, key, ship_global)
    sf.log_misalignment = log_misalignment_truth(model, key, ship_global)
    return sf


@wp.func
def half_way(fs: FilterState):
    out = fs
    out.align_v1 = fs.align_v
    return out


@wp.kernel
def filter_init(
    imu: ImuModel,
    cfg: RunConfig,
    model: FilterModel,
    state: FleetState,
    farr: FilterArrays,
    out: FleetOutput,
):
    """After `fleet_init` (and the initial errors): P0 and zero estimates; epoch 0 of the filter's
    channels."""
    i = wp.tid()
    nav = state.nav[i]
    initial_covariance(farr, i, model, nav.lat, nav.h)
    sf = true_scale_factors(
        model, imu.key, cfg.ship0 + wp.int64(i), imu.gyro_scale[i], imu.accel_scale[i]
    )
    write_filter_epoch(
        out.epochs,
        0,
        i,
        model.n_states,
        farr,
        nav,
        state.truth[i],
        farr.state[i],
        imu.gyro_bias[i],
        imu.accel_bias[i],
        model,
        sf,
    )


def _fleet_advance_aided(
    full: bool = False,
    algorithm: Algorithm = Algorithm.TWO_SAMPLE,
    motion_kind: MotionKind = GENERIC,
):
    update = UPDATES[algorithm]
    true_update = true_update_for(motion_kind)

    def fleet_advance_aided(
        motion: Motion,
        imu: ImuModel,
        cfg: RunConfig,
        state: FleetState,
        step0: wp.int64,
        n_steps: wp.int32,
        out: FleetOutput,
        model: FilterModel,
        farr: FilterArrays,
    ):
        i = wp.tid()
        st = state.truth[i]
        nav = state.nav[i]
        fs = farr.state[i]
        sum_dv = fs.sum_dv
        sum_dtheta = fs.sum_dtheta
        hs = cfg.dt * wp.float64(0.5)
        ship_global = cfg.ship0 + wp.int64(i)
        consts = ship_constants(imu, i, hs)
        sf = true_scale_factors(model, imu.key, ship_global, consts.gyro_scale, consts.accel_scale)
        slot = recording_slot(cfg, out.record_slot, i)
        if wp.static(full):
            sensor = state.sensor[i]
            kg = term_constants(imu.gyro_terms, i)
            ka = term_constants(imu.accel_terms, i)
        for j in range(n_steps):
            step = step0 + wp.int64(j)
            st, true_inc = wp.static(true_update)(motion, i, st, step, hs)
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
            corrected = bias_corrected(meas, fs, hs, model)
            nav = hold_vertical(
                wp.static(update)(nav, corrected, cfg.dt), cfg.vertical, st.h, st.node.vel[2]
            )
            sum_dv = sum_dv + corrected.dv1 + corrected.dv2
            sum_dtheta = sum_dtheta + corrected.dtheta1 + corrected.dtheta2
            k = step + wp.int64(1)
            if k <= model.align_coarse:
                fs = inertial_sums(fs, meas.dtheta1, meas.dtheta2, meas.dv1, meas.dv2)
                if k == model.align_coarse / wp.int64(2):
                    fs = half_way(fs)
                if k == model.align_coarse:
                    nav = coarse_alignment(
                        nav,
                        fs,
                        wp.float64(model.align_coarse / wp.int64(2)) * cfg.dt,
                        wp.float64(k) * cfg.dt,
                        motion.ship_start[i, SHIP_LAT0],
                        motion.ship_start[i, SHIP_LON0],
                        motion.ship_start[i, SHIP_H0],
                    )
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                    reset_covariance(
                        farr,
                        i,
                        model,
                        nav.lat,
                        nav.h,
                        model.align_p0_att,
                        model.align_p0_vel,
                        model.align_p0_pos,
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
                if k > model.align_coarse and k <= model.align_end:
                    nav, fs = moored_update(
                        farr,
                        i,
                        model,
                        nav,
                        fs,
                        motion.ship_start[i, SHIP_LAT0],
                        motion.ship_start[i, SHIP_LON0],
                        motion.ship_start[i, SHIP_H0],
                    )
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                # body rate at the end of the update from its two corrected half-increments (a
                # linear rate)
                w_ib = (wp.float64(3.0) * corrected.dtheta2 - corrected.dtheta1) / cfg.dt
                fs = gnss_bias_advance(model, fs, imu.key, ship_global, k)
                if fix_due(model, k, i):
                    nav, fs = gnss_fix(farr, i, model, imu.key, ship_global, k, nav, fs, st, w_ib)
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                if aiding_due(model.bv_every, model.bv_first, model.bv_last, k):
                    nav, fs = body_velocity_fix(
                        farr, i, model, imu.key, ship_global, k, nav, fs, st, w_ib
                    )
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
                if aiding_due(model.depth_every, model.depth_first, model.depth_last, k):
                    nav, fs = depth_fix(farr, i, model, imu.key, ship_global, k, nav, fs, st.h)
                if aiding_due(model.hd_every, model.hd_first, model.hd_last, k):
                    nav, fs = heading_fix(
                        farr, i, model, imu.key, ship_global, k, nav, fs, st.node.rpy[2]
                    )
                    nav = hold_vertical(nav, cfg.vertical, st.h, st.node.vel[2])
            if (j + 1) % cfg.output_every == 0:
                e = (j + 1) / cfg.output_every - 1
                write_epoch(out.epochs, e, i, st, nav)
                write_filter_epoch(
                    out.epochs,
                    e,
                    i,
                    model.n_states,
                    farr,
                    nav,
                    st,
                    fs,
                    consts.gyro_bias,
                    consts.accel_bias,
                    model,
                    sf,
                )
        state.truth[i] = st
        state.nav[i] = nav
        fs.sum_dv = sum_dv
        fs.sum_dtheta = sum_dtheta
        farr.state[i] = fs
        if wp.static(full):
            state.sensor[i] = sensor

    return fleet_advance_aided


@functools.cache
def aided_kernel(
    full: bool = False, algorithm: Algorithm = Algorithm.TWO_SAMPLE, motion: MotionKind = GENERIC
):
    """The aided advance kernel of one strapdown algorithm (per-ship truth; `full`: the full sensor
    model; `motion`: the truth compiled for that MotionKind), each in a module of its own so the
    free-inertial kernels' module is never rebuilt."""
    algorithm = Algorithm(algorithm)
    name = (
        "fleet_advance_aided"
        + ("_full" if full else "")
        + (f"_{algorithm.name.lower()}" if algorithm != Algorithm.TWO_SAMPLE else "")
        + (f"_{motion.tag}" if motion.tag else "")
    )
    return wp.kernel(
        _fleet_advance_aided(full, algorithm, motion),
        name=name,
        module="unique",
        enable_backward=False,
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


# ------------------------------------------------------------------------------------------------------------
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


def _fleet_advance_shared(
    reload_constants: bool, full: bool = False, algorithm: Algorithm = Algorithm.TWO_SAMPLE
):
    update = UPDATES[algorithm]

    def fleet_advance_shared(
        imu: ImuModel,
        cfg: RunConfig,
        state: FleetState,
        step0: wp.int64,
        n_steps: wp.int32,
        truth: SharedTruth,
        out: FleetOutput,
    ):
        i = wp.tid()
        nav = state.nav[i]
        hs = cfg.dt * wp.float64(0.5)
        ship_global = cfg.ship0 + wp.int64(i)
        consts = ship_constants(imu, i, hs)
        slot = recording_slot(cfg, out.record_slot, i)
        if wp.static(full):
            sensor = state.sensor[i]
            kg = term_constants(imu.gyro_terms, i)
            ka = term_constants(imu.accel_terms, i)
        to_epoch = cfg.output_every
        epoch = wp.int32(0)
        for j in range(n_steps):
            if wp.static(reload_constants):
                consts = ship_constants(imu, i, hs)
            step = step0 + wp.int64(j)
            true_inc = shared_increments(truth.steps, j)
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
            nav = hold_vertical(
                wp.static(update)(nav, meas, cfg.dt),
                cfg.vertical,
                truth.steps[j, 12],
                truth.steps[j, 13],
            )
            to_epoch -= 1
            if to_epoch == 0:  # as in fleet_advance
                write_epoch(out.epochs, epoch, i, shared_truth_at_epoch(truth.epochs, epoch), nav)
                epoch += 1
                to_epoch = cfg.output_every
        state.nav[i] = nav
        if wp.static(full):
            state.sensor[i] = sensor

    return fleet_advance_shared


fleet_advance_shared = wp.kernel(_fleet_advance_shared(False), name="fleet_advance_shared")
fleet_advance_shared_full = wp.kernel(
    _fleet_advance_shared(False, True), name="fleet_advance_shared_full"
)


def advance_kernel(
    shared: bool,
    reload_constants: bool = False,
    max_registers: int | None = None,
    full: bool = False,
    algorithm: Algorithm = Algorithm.TWO_SAMPLE,
    motion: MotionKind = GENERIC,
):
    """The advance kernel for one strapdown algorithm (shared truth or per-ship; `full`: with the
    full sensor model; `motion`: the per-ship truth compiled for that MotionKind, ignored with
    shared truth), or a benchmark variant of it: the per-ship sensor constants reloaded every update
    instead of once per launch, and/or a CUDA register cap. The generic two-sample kernels live in
    this module; every other one compiles into a module of its own, on first use, so the product
    module is never rebuilt."""
    return _advance_kernel(
        bool(shared),
        reload_constants,
        max_registers,
        bool(full),
        Algorithm(algorithm),
        GENERIC if shared else MotionKind(*motion),
    )


@functools.cache
def _advance_kernel(
    shared: bool,
    reload_constants: bool,
    max_registers: int | None,
    full: bool,
    algorithm: Algorithm,
    motion: MotionKind,
):
    if (
        not reload_constants
        and max_registers is None
        and algorithm == Algorithm.TWO_SAMPLE
        and motion == GENERIC
    ):
        if full:
            return fleet_advance_shared_full if shared else fleet_advance_full
        return fleet_advance_shared if shared else fleet_advance
    body = (
        _fleet_advance_shared(reload_constants, full, algorithm)
        if shared
        else _fleet_advance(reload_constants, full, algorithm, motion)
    )
    name = (
        ("fleet_advance_shared" if shared else "fleet_advance")
        + ("_full" if full else "")
        + (f"_{algorithm.name.lower()}" if algorithm != Algorithm.TWO_SAMPLE else "")
        + (f"_{motion.tag}" if motion.tag else "")
        + ("_reload" if reload_constants else "")
        + (f"_r{max_registers}" if max_registers else "")
    )
    return wp.kernel(
        body, name=name, module="unique", cuda_max_registers=max_registers, enable_backward=False
    )
