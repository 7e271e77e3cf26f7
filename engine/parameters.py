"""Per-ship parameters: constants drawn from the counter-based RNG by global ship id, and their
packing into the kernels' model structs (Motion, ImuModel, RunConfig).

Every draw is keyed by (seed, global ship id, domain, draw index), so a ship's numbers do not depend
on the shard, thread, worker or launch that computes it."""

from __future__ import annotations

import math
import os

import numpy as np

from .devices import warp
from .physics import philox
from .physics import mean_motion, track as tracks
from .physics import sea as sea_physics
from .physics.choices import MeanMotion, TruthRule, VelocityModel, VerticalChannel
from .physics.earth import earth_model
from .physics.sensor_model import (
    active_terms,
    gauss_markov_coefficients,
    random_walk_coefficients,
    uses_full_model,
)
from .scenario import Scenario

# Per-ship constants of the full sensor model: name -> (first draw of DOMAIN_SENSOR_TERMS, shape,
# spec term, units). A fixed layout: whether a term is on never changes the numbers of another.
SENSOR_TERM_DRAWS = {
    "gyro_asymmetry": (0, (3,), "asymmetry", "1"),
    "accel_asymmetry": (3, (3,), "asymmetry", "1"),
    "gyro_misalignment": (6, (3, 3), "misalignment", "rad"),
    "accel_misalignment": (15, (3, 3), "misalignment", "rad"),
    "gyro_g_sensitivity": (24, (3, 3), "g_sensitivity", "rad/s/(m/s^2)"),
    "gyro_gm_start": (33, (3,), "gauss_markov", "rad/s"),
    "accel_gm_start": (36, (3,), "gauss_markov", "m/s^2"),
}
N_SENSOR_TERM_DRAWS = 39
_TERM_FIELDS = {
    "asymmetry": "scale_factor_asymmetry",
    "misalignment": "misalignment",
    "g_sensitivity": "g_sensitivity",
}


def ship_ids(ship0: int, ship1: int) -> np.ndarray:
    return np.arange(ship0, ship1, dtype=np.int64)


DRAW_BLOCK = 16384  # ships per task when a large fleet's per-ship draws are spread over threads


def drawn_in_blocks(draw, sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """draw(sc, ships) computed over blocks of ships on a thread pool (numpy releases the GIL in the
    Philox rounds) and joined: the same values, since every draw is keyed by its ship alone."""
    if len(ships) <= DRAW_BLOCK:
        return draw(sc, ships)
    from concurrent.futures import ThreadPoolExecutor

    blocks = [ships[k : k + DRAW_BLOCK] for k in range(0, len(ships), DRAW_BLOCK)]
    with ThreadPoolExecutor(max_workers=min(len(blocks), os.cpu_count() or 1)) as pool:
        parts = list(pool.map(lambda b: draw(sc, b), blocks))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def draw_sensors(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Each ship's bias and scale-factor constants: fixed part + sigma N(0, 1), keyed by global ship
    id; and the constants of the full-model terms the scenario uses (`sensor_term_fields`)."""
    z = philox.standard_normals(sc.seed, ships, philox.DOMAIN_SHIP_CONSTANTS, 12)
    out = {}
    for j, (name, spec, field_) in enumerate(
        (
            ("gyro_bias", sc.gyro, "bias"),
            ("gyro_scale", sc.gyro, "scale_factor"),
            ("accel_bias", sc.accel, "bias"),
            ("accel_scale", sc.accel, "scale_factor"),
        )
    ):
        fixed = np.asarray(getattr(spec, field_), dtype=np.float64)
        sigma = np.asarray(getattr(spec, field_ + "_sigma"), dtype=np.float64)
        out[name] = fixed[None, :] + sigma[None, :] * z[:, 3 * j : 3 * j + 3]
    fields = sensor_term_fields(sc)
    if fields:
        zt = philox.standard_normals(
            sc.seed, ships, philox.DOMAIN_SENSOR_TERMS, N_SENSOR_TERM_DRAWS
        )
        for name in fields:
            first, shape, term, _ = SENSOR_TERM_DRAWS[name]
            spec = sc.gyro if name.startswith("gyro") else sc.accel
            zn = zt[:, first : first + int(np.prod(shape))].reshape((len(ships),) + shape)
            if term == "gauss_markov":
                sigma = np.asarray(spec.bias_instability, dtype=np.float64)
                stationary = spec.bias_instability_start == "stationary"
                out[name] = sigma[None, :] * zn if stationary else np.zeros_like(zn)
            else:
                fixed = np.asarray(getattr(spec, _TERM_FIELDS[term]), dtype=np.float64)
                sigma = np.asarray(getattr(spec, _TERM_FIELDS[term] + "_sigma"), dtype=np.float64)
                out[name] = fixed[None] + sigma[None] * zn
    return out


def sensor_term_fields(sc: Scenario) -> dict[str, tuple[tuple[int, ...], str]]:
    """The full-model per-ship constants a scenario draws (and stores): name -> (shape per ship,
    units); for a sweep those of any value (a block whose model leaves a term off stores its
    constant, 0)."""
    if sc.sweep is not None:
        union = {}
        for block in sc.sweep.scenarios:
            union.update(sensor_term_fields(block))
        return {name: union[name] for name in SENSOR_TERM_DRAWS if name in union}
    active = {"gyro": active_terms(sc.gyro), "accel": active_terms(sc.accel)}
    return {
        name: (shape, units)
        for name, (_, shape, term, units) in SENSOR_TERM_DRAWS.items()
        if active[name.split("_", 1)[0]][term]
    }


def draw_dispersion(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Initial position/course of each ship, and its oscillation phase offsets."""
    n = len(ships)
    z = philox.standard_normals(sc.seed, ships, philox.DOMAIN_FLEET_DISPERSION, 4)
    earth = earth_model(sc.latitude, sc.height)
    lat0 = sc.latitude + sc.position_sigma * z[:, 0] / (earth["R_M"] + sc.height)
    lon0 = sc.longitude + sc.position_sigma * z[:, 1] / (
        (earth["R_N"] + sc.height) * math.cos(sc.latitude)
    )
    course0 = sc.course + sc.course_sigma * z[:, 2]
    terms = oscillation_terms(sc)
    phase = np.zeros((n, max(1, len(terms))))
    if sc.sway_phase == "random" and terms:
        draw = np.arange(len(terms), dtype=np.uint32)
        ctr = philox.draw_counter(
            ships[:, None],
            np.zeros((1, 1), dtype=np.int64),
            philox.stream_id(philox.DOMAIN_OSCILLATION_PHASE, draw)[None, :],
        )
        w = philox.philox4x32_10(ctr, philox.seed_key(sc.seed))
        phase[:, : len(terms)] = 2.0 * math.pi * philox.uniform_open01(w[..., 0], w[..., 1])
    out = {
        "lat0": lat0,
        "lon0": lon0,
        "h0": np.full(n, sc.height),
        "course0": course0,
        "phase": phase,
    }
    if sc.sea is not None:
        # "fleet": every ship the sea of ship 0 (one trajectory, so the truth can be shared)
        keyed = ships if sc.sea.phases == "per-ship" else np.zeros_like(ships)
        out.update(sea_physics.ship_draws(sc.sea, sc.seed, keyed))
    return out


def oscillation_terms(sc: Scenario) -> list[tuple[int, float, float, float]]:
    """(channel index, amplitude, angular frequency, phase) of every sinusoid of the scenario."""
    from fleetins.kernels.trajectory import CHANNEL_INDEX

    terms = []
    for name, index in CHANNEL_INDEX.items():
        for s in getattr(sc, name):
            terms.append((index, s.amplitude, s.omega, s.phase))
    return terms


def segment_table(sc: Scenario) -> dict[str, np.ndarray]:
    """Segments as start time, start speed, accumulated course change, acceleration, turn rate; the
    last one extends past the run (a straight continuation when the scenario's segments end
    early)."""
    t0, speed0, course0, accel, rate = [], [], [], [], []
    t, speed, course = 0.0, sc.speed, 0.0
    for seg in sc.segments:
        if t >= sc.duration:
            break
        a = 0.0 if seg.kind == "moored" else seg.acceleration
        r = 0.0 if seg.kind == "moored" else seg.turn_rate
        t0.append(t), speed0.append(speed), course0.append(course), accel.append(a), rate.append(r)
        t, speed, course = t + seg.duration, speed + a * seg.duration, course + r * seg.duration
    if not t0 or t < sc.duration:
        (
            t0.append(t),
            speed0.append(speed),
            course0.append(course),
            accel.append(0.0),
            rate.append(0.0),
        )
    return {
        k: np.asarray(v, dtype=np.float64)
        for k, v in (
            ("t0", t0),
            ("speed0", speed0),
            ("course0", course0),
            ("accel", accel),
            ("rate", rate),
        )
    }


def mean_model(sc: Scenario) -> MeanMotion:
    if sc.track is not None:
        return MeanMotion.TRACK
    return MeanMotion.SMOOTH if sc.transition > 0.0 else MeanMotion.STEP


def piece_table(sc: Scenario) -> dict[str, np.ndarray]:
    """The mean motion's pieces for the kernel: start times t0 and the piece polynomials `poly`
    (pieces, 3, 7) in t - t0: STEP (the segment table) and SMOOTH speed and course change; TRACK
    latitude and longitude offsets and heading."""
    model = mean_model(sc)
    if model == MeanMotion.STEP:
        seg = segment_table(sc)
        poly = np.zeros((len(seg["t0"]), 3, mean_motion.POLY_COEFFS))
        poly[:, 0, 0], poly[:, 0, 1] = seg["speed0"], seg["accel"]
        poly[:, 1, 0], poly[:, 1, 1] = seg["course0"], seg["rate"]
        return {"t0": seg["t0"], "poly": poly}
    if model == MeanMotion.SMOOTH:
        p = mean_motion.smooth_pieces(sc.segments, sc.speed, sc.transition, sc.duration)
        poly = np.zeros((len(p["t0"]), 3, mean_motion.POLY_COEFFS))
        poly[:, 0], poly[:, 1] = p["speed"], p["course"]
        return {"t0": p["t0"], "poly": poly}
    tr = sc.track
    t, lat, lon = (np.asarray(v) for v in (tr.t, tr.lat, tr.lon))
    s_lat, s_lon, s_heading = tracks.splines(
        t, lat, lon, np.asarray(tr.heading) if tr.heading else None
    )
    poly = np.stack([tracks.piece_coefficients(s) for s in (s_lat, s_lon, s_heading)], axis=1)
    return {"t0": t[:-1].copy(), "poly": poly}


def lever_arm_start(sc: Scenario, dispersion: dict, pieces: dict) -> dict:
    """The start of each ship's IMU point: the centre of rotation's start
    (initial.latitude/longitude, or the track's first point) moved by the lever arm C_b^n(0) l in
    the attitude at t = 0."""
    from .physics.attitude import dcm_from_quat, quat_from_euler

    terms = oscillation_terms(sc)
    n = len(dispersion["lat0"])
    rpy = np.tile([sc.roll_mean, sc.pitch_mean, sc.yaw_mean], (n, 1))
    for k, (channel, amplitude, _, phase) in enumerate(terms):
        if channel < 3:
            rpy[:, channel] += amplitude * np.cos(phase + dispersion["phase"][:, k])
    rpy[:, 2] += (
        pieces["poly"][0, 2, 0] if mean_model(sc) == MeanMotion.TRACK else dispersion["course0"]
    )
    d = dcm_from_quat(quat_from_euler(rpy)) @ np.asarray(sc.lever_arm)
    lat, h = dispersion["lat0"], dispersion["h0"]
    earth = earth_model(lat, h)
    return {
        **dispersion,
        "lat0": lat + d[:, 0] / (earth["R_M"] + h),
        "lon0": dispersion["lon0"] + d[:, 1] / ((earth["R_N"] + h) * np.cos(lat)),
        "h0": h - d[:, 2],
    }


def build_motion(sc: Scenario, dispersion: dict, device: str):
    """The trajectory model of the given ships (launch-local order) on a device."""
    wp = warp()
    from fleetins.kernels.trajectory import (
        TERM_AMPLITUDE,
        TERM_BACK_DISTANCES,
        TERM_COLUMNS,
        TERM_OMEGA,
        TERM_PHASE,
        Motion,
    )

    real_terms = oscillation_terms(sc)
    terms = real_terms or [(0, 0.0, 0.0, 0.0)]  # Warp arrays cannot be empty; n_terms = 0 skips it
    seg = piece_table(sc)
    if any(sc.lever_arm):
        dispersion = lever_arm_start(sc, dispersion, seg)
    f64 = lambda values, dtype=wp.float64: wp.array(values, dtype=dtype, device=device)  # noqa: E731
    m = Motion()
    m.velocity_model = int(VelocityModel.from_label(sc.velocity_model))
    m.truth_rule = int(truth_rule(sc))
    m.roll_mean, m.pitch_mean, m.yaw_mean = sc.roll_mean, sc.pitch_mean, sc.yaw_mean
    m.n_terms = len(real_terms)
    m.n_angle_terms = sum(1 for t in real_terms if t[0] < 3)  # oscillation_terms lists them first
    one_hot = np.eye(6)[[t[0] for t in terms]] if real_terms else np.zeros((1, 6))
    m.term_vec = f64(np.ascontiguousarray(one_hot.reshape(-1, 2, 3)), wp.vec3d)
    hs = 0.5 * sc.dt
    par = np.zeros((len(terms), TERM_COLUMNS))
    par[:, TERM_AMPLITUDE] = [t[1] for t in terms]
    par[:, TERM_OMEGA] = [t[2] for t in terms]
    par[:, TERM_PHASE] = [t[3] for t in terms]
    for col, d in TERM_BACK_DISTANCES.items():
        par[:, col : col + 2] = [[math.cos(t[2] * d * hs), math.sin(t[2] * d * hs)] for t in terms]
    m.term_par = f64(par)
    m.n_segments = len(seg["t0"])
    m.seg_t0 = f64(seg["t0"])
    m.mean_model = int(mean_model(sc))
    m.seg_poly = f64(seg["poly"])
    m.poly_degree = {
        MeanMotion.STEP: 1,
        MeanMotion.SMOOTH: mean_motion.POLY_COEFFS - 1,
        MeanMotion.TRACK: 3,
    }[mean_model(sc)]
    m.track_lat0 = sc.track.lat[0] if sc.track is not None else 0.0
    m.track_lon0 = sc.track.lon[0] if sc.track is not None else 0.0
    m.track_h = sc.height
    m.lever_on = int(any(sc.lever_arm))
    m.lever_arm = wp.vec3d(*sc.lever_arm)
    m.ship_start = f64(
        np.ascontiguousarray(
            np.stack([dispersion[k] for k in ("lat0", "lon0", "h0", "course0")], -1)
        )
    )
    m.ship_phase = f64(dispersion["phase"])
    _set_sea(m, sc, dispersion, f64, device)
    return m


def motion_kind(sc: Scenario):
    """The MotionKind the per-ship truth kernels are compiled for (kernels/trajectory.py
    `truth_model`): the same choices build_motion writes into the Motion struct, fixed at compile
    time."""
    from fleetins.kernels.trajectory import MotionKind

    return MotionKind(
        mean=mean_model(sc),
        velocity=VelocityModel.from_label(sc.velocity_model),
        sea=sc.sea is not None,
        lever=any(sc.lever_arm),
        rule=truth_rule(sc),
    )


# The 5-point rule's error in a half-update integral of A cos(w t + phase), relative to A dt / 2:
# about LOBATTO5_ERROR (w dt)^5 (numerically, 80-bit arithmetic, the exact integral in
# cancellation-free form: 6.2e-6 at w dt = 0.006, 0.012 and 0.03, any phase); the rule is taken
# where that is below LOBATTO5_LIMIT, a fifth of the float64 half-ulp.
LOBATTO5_ERROR = 6.3e-6
LOBATTO5_LIMIT = 2.0e-17


def fastest_rate(sc: Scenario) -> float:
    """An upper bound on the angular frequencies in the truth's integrands of a STEP motion without
    a sea: the sum of the sinusoids' (their products reach it) plus the fastest turn rate
    (rad/s)."""
    turn = np.abs(segment_table(sc)["rate"]).max(initial=0.0)
    return sum(abs(t[2]) for t in oscillation_terms(sc)) + float(turn)


def truth_rule(sc: Scenario) -> TruthRule:
    """The truth's quadrature (kernels/trajectory.py `truth_update`): the 5-point rule over each
    update where its error bound LOBATTO5_ERROR (W dt)^5, W = fastest_rate, is below LOBATTO5_LIMIT
    and the mean motion is STEP without a sea or a lever arm (whose spline knots, transitions and
    angular accelerations the bound does not cover); else the 4-point rule per sub-interval. Seed
    case: W = 2.36 rad/s, dt = 2 ms: 1.5e-17."""
    if sc.sea is not None or any(sc.lever_arm) or mean_model(sc) != MeanMotion.STEP:
        return TruthRule.LOBATTO4_PAIR
    if LOBATTO5_ERROR * (fastest_rate(sc) * sc.dt) ** 5 < LOBATTO5_LIMIT:
        return TruthRule.LOBATTO5
    return TruthRule.LOBATTO4_PAIR


def sea_knot_subs(sc: Scenario) -> int:
    """Sub-intervals (T/2) per knot interval of the sea's spline truth."""
    return 2 * round(sc.sea.knot_interval / sc.dt)


def _set_sea(m, sc: Scenario, dispersion: dict, f64, device: str) -> None:
    """Each ship's sea components: encounter frequencies, response coefficients and phases, drawn
    per ship in draw_dispersion (one dummy component when there is no [sea])."""
    wp = warp()
    from fleetins.kernels.trajectory import vec6d

    m.sea_on = int(sc.sea is not None)
    if sc.sea is None:
        m.sea_n, m.sea_knot_subs, m.sea_hs, m.sea_knot_dt, m.sea_inv_knot_dt = 0, 1, 0.0, 0.0, 0.0
        m.sea_omega = f64(np.zeros((1, 1)))
        m.sea_wave = f64(np.zeros((1, 1, 2, 6)), vec6d)
        m.sea_phase = f64(np.zeros((1, 1)))
        _set_sea_cache(m, 1, device)
        return
    subs = sea_knot_subs(sc)
    hs = 0.5 * sc.dt
    m.sea_n = sc.sea.components
    m.sea_knot_subs = subs
    m.sea_hs = hs
    m.sea_knot_dt = float(subs) * hs
    m.sea_inv_knot_dt = 1.0 / m.sea_knot_dt
    m.sea_omega = f64(np.ascontiguousarray(dispersion["sea_encounter"]))
    m.sea_wave = f64(np.ascontiguousarray(dispersion["sea_wave"]), vec6d)
    m.sea_phase = f64(np.ascontiguousarray(dispersion["sea_phase"]), wp.float64)
    _set_sea_cache(m, len(dispersion["sea_phase"]), device)


def _set_sea_cache(m, ships: int, device: str) -> None:
    """Each ship's cache of its current knot interval, empty (knot -1)."""
    wp = warp()
    from fleetins.kernels.trajectory import vec6d

    m.sea_cache_knot = wp.full(ships, -1, dtype=wp.int64, device=device)
    m.sea_cache_t0 = wp.zeros(ships, dtype=wp.float64, device=device)
    m.sea_cache = wp.zeros((ships, 9), dtype=vec6d, device=device)


def build_imu(sc: Scenario, sensors: dict, device: str):
    """The sensor model of the given ships (their drawn constants) on a device."""
    wp = warp()
    from fleetins.kernels.imu import ImuModel

    key = philox.seed_key(sc.seed)
    imu = ImuModel()
    imu.key = wp.vec2ui(int(key[0]), int(key[1]))
    imu.gyro_noise = wp.vec3d(*sc.gyro.noise_density)
    imu.accel_noise = wp.vec3d(*sc.accel.noise_density)
    imu.gyro_noise_on = int(any(v > 0 for v in sc.gyro.noise_density))
    imu.accel_noise_on = int(any(v > 0 for v in sc.accel.noise_density))
    for name in ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale"):
        setattr(imu, name, wp.array(sensors[name], dtype=wp.vec3d, device=device))
    full = uses_full_model(sc.gyro, sc.accel)
    imu.gyro_terms = _sensor_terms(sc.gyro, "gyro", sensors, 0.5 * sc.dt, device, full)
    imu.accel_terms = _sensor_terms(sc.accel, "accel", sensors, 0.5 * sc.dt, device, full)
    return imu


def _sensor_terms(spec, kind: str, sensors: dict, h: float, device: str, full: bool):
    """One triad's SensorTerms: flags, exact process coefficients, LSBs and per-ship constants
    (arrays of length 1 where a term is off)."""
    wp = warp()
    from fleetins.kernels.imu import PROCESS_STREAM_ACCEL, PROCESS_STREAM_GYRO, Process, SensorTerms

    active = active_terms(spec)
    t = SensorTerms()
    gm = gauss_markov_coefficients(
        spec.bias_instability,
        np.where(np.asarray(spec.bias_instability) > 0, spec.bias_correlation_time, 1.0),
        h,
    )
    for name, coeffs in (("gm", gm), ("rw", random_walk_coefficients(spec.random_walk, h))):
        p = Process()
        for field_ in ("phi", "c", "s11", "s21", "s22"):
            setattr(p, field_, wp.vec3d(*(float(v) for v in getattr(coeffs, field_))))
        setattr(t, name, p)
    t.gm_on = int(full and active["gauss_markov"])
    t.rw_on = int(full and active["random_walk"])
    t.misalign_on = int(full and active["misalignment"])
    t.gsens_on = int(full and active["g_sensitivity"])
    t.asym_on = int(full and active["asymmetry"])
    t.quant_on = int(full and active["quantization"])
    t.lsb = wp.vec3d(*(float(v) for v in spec.resolution))
    t.stream = PROCESS_STREAM_GYRO if kind == "gyro" else PROCESS_STREAM_ACCEL
    one_ship = {
        "misalign": np.zeros((1, 3, 3)),
        "gsens": np.zeros((1, 3, 3)),
        "asym": np.zeros((1, 3)),
        "gm_start": np.zeros((1, 3)),
    }
    stored = {
        "misalign": f"{kind}_misalignment",
        "gsens": f"{kind}_g_sensitivity",
        "asym": f"{kind}_asymmetry",
        "gm_start": f"{kind}_gm_start",
    }
    for field_, name in stored.items():
        values = sensors.get(name, one_ship[field_])
        dtype = wp.mat33d if values.ndim == 3 else wp.vec3d
        setattr(t, field_, wp.array(np.ascontiguousarray(values), dtype=dtype, device=device))
    return t


def draw_initial_errors(sc: Scenario, ships: np.ndarray) -> np.ndarray:
    """Each ship's INS initialisation error (ships, 9): phi N, E, D (rad), velocity N, E, D (m/s),
    position N, E, D (m), sigma N(0, 1) per axis from DOMAIN_INITIAL_ERROR (zeros without
    [initial_error])."""
    if sc.initial_error is None:
        return np.zeros((len(ships), 9))
    z = philox.standard_normals(sc.seed, ships, philox.DOMAIN_INITIAL_ERROR, 9)
    e = sc.initial_error
    sigma = np.asarray(e.attitude + e.velocity + e.position, dtype=np.float64)
    return sigma[None, :] * z


def _field(o, name: str):
    return o.get(name) if isinstance(o, dict) else getattr(o, name)


def draw_outages(seed: int, ships: np.ndarray, outages) -> tuple[np.ndarray, np.ndarray]:
    """Each ship's GNSS outage windows (outages, ships), start and stop in seconds: a fixed window
    as given; a drawn one with its start uniform in start_within and its duration fixed or uniform
    in duration_within, the two uniforms of DOMAIN_AIDING_NOISE draw 16 + o at step 0. `outages`:
    scenario Outage objects or their to_dict() form (the report reads them from the store)."""
    ships = np.asarray(ships, dtype=np.int64).reshape(-1)
    start = np.empty((len(outages), len(ships)))
    stop = np.empty_like(start)
    for o, out in enumerate(outages):
        within, length_within = _field(out, "start_within"), _field(out, "duration_within")
        if within is None and length_within is None:
            start[o], stop[o] = float(_field(out, "start")), float(_field(out, "stop"))
            continue
        u_start, u_length = philox.uniform_pair(
            seed, ships, 0, philox.stream_id(philox.DOMAIN_AIDING_NOISE, 16 + o)
        )
        lo, hi = within if within is not None else (float(_field(out, "start")),) * 2
        start[o] = lo + (hi - lo) * u_start
        if length_within is not None:
            stop[o] = start[o] + length_within[0] + (length_within[1] - length_within[0]) * u_length
        else:
            stop[o] = start[o] + float(_field(out, "duration"))
    return start, stop


def build_filter(sc: Scenario, device: str, ships: np.ndarray | None = None):
    """The filter's model (kernels/filter.py FilterModel) for the global ship ids `ships`: rates in
    updates, fix windows and each ship's outages as update counts, the simulated aiding errors and
    the models the filter assumes (variances and PSDs)."""
    wp = warp()
    from fleetins.kernels.filter import FilterModel

    f = sc.filter
    ships = (
        np.arange(sc.ships, dtype=np.int64) if ships is None else np.asarray(ships, dtype=np.int64)
    )
    gnss = next((a for a in sc.aiding if a.kind == "gnss"), None)
    if gnss is None:  # alignment only: no fix is ever due
        from .scenario import Aiding

        gnss = Aiding("gnss", sc.dt, 1, (0.0,) * 3, (0.0,) * 3, False, False, sc.duration, 0.0, ())
    v3 = lambda values, power=1: wp.vec3d(*(float(x) ** power for x in values))  # noqa: E731
    m = FilterModel()
    m.n_states = f.n_states
    m.sf_gyro = m.sf_accel = m.sf_log = m.sf_mis = 0
    first = f.states
    for name, field_, size in (
        ("gyro", "sf_gyro", 3),
        ("accel", "sf_accel", 3),
        ("log", "sf_log", 1),
        ("log_misalignment", "sf_mis", 3),
    ):  # the state order of SCALE_FACTOR_STATES
        if name in f.scale_factor_states:
            setattr(m, field_, first)
            first += size
    m.p0_gyro_scale, m.p0_accel_scale = (
        v3(f.gyro_scale_factor_sigma, 2),
        v3(f.accel_scale_factor_sigma, 2),
    )
    m.p0_log_scale = float(f.log_scale_factor_sigma) ** 2
    m.p0_log_mis = float(f.log_misalignment_sigma) ** 2
    m.prop_every = f.every
    m.prop_dt = f.every * sc.dt
    m.fix_every = gnss.every
    m.fix_first = int(math.ceil(gnss.start / sc.dt - 1e-9))
    m.fix_last = int(math.floor(gnss.stop / sc.dt + 1e-9))
    o_start, o_stop = draw_outages(sc.seed, ships, gnss.outages)
    first = (
        np.ceil(o_start / sc.dt - 1e-9).astype(np.int64)
        if gnss.outages
        else np.zeros((1, len(ships)), np.int64)
    )
    end = (
        np.ceil(o_stop / sc.dt - 1e-9).astype(np.int64)
        if gnss.outages
        else np.zeros((1, len(ships)), np.int64)
    )
    m.n_outages = len(gnss.outages)
    m.outage_first = wp.array(first, dtype=wp.int64, device=device)
    m.outage_end = wp.array(end, dtype=wp.int64, device=device)
    m.gnss_lever, m.gnss_lever_model = v3(gnss.lever_arm), v3(f.gnss_lever_arm)
    m.gnss_bias_on = int(gnss.position_bias)
    m.gnss_antenna = int(any(gnss.lever_arm) or any(f.gnss_lever_arm) or gnss.position_bias)
    m.gnss_bias_start = v3(gnss.position_bias_sigma)
    tau = gnss.position_bias_correlation_time
    if tau > 0.0:  # Gauss-Markov: the stationary sigma is kept
        a = math.exp(-gnss.interval / tau)
        m.gnss_bias_decay = a
        m.gnss_bias_step = v3(tuple(s * math.sqrt(1.0 - a * a) for s in gnss.position_bias_sigma))
    else:  # random walk
        m.gnss_bias_decay = 1.0
        m.gnss_bias_step = v3(
            tuple(q * math.sqrt(gnss.interval) for q in gnss.position_bias_random_walk)
        )
    m.measure_pos, m.measure_vel = int(gnss.measure_position), int(gnss.measure_velocity)
    m.pos_noise, m.vel_noise = v3(gnss.position_noise), v3(gnss.velocity_noise)
    m.r_pos, m.r_vel = v3(f.position_noise, 2), v3(f.velocity_noise, 2)
    m.q_gyro, m.q_accel = v3(f.gyro_noise, 2), v3(f.accel_noise, 2)
    m.q_gyro_bias, m.q_accel_bias = v3(f.gyro_bias_drift, 2), v3(f.accel_bias_drift, 2)
    m.p0_att, m.p0_vel, m.p0_pos = (
        v3(f.attitude_sigma, 2),
        v3(f.velocity_sigma, 2),
        v3(f.position_sigma, 2),
    )
    m.p0_gyro_bias, m.p0_accel_bias = v3(f.gyro_bias_sigma, 2), v3(f.accel_bias_sigma, 2)
    m.vertical_free = int(sc.vertical_channel == VerticalChannel.FREE.label)
    a = sc.alignment
    m.align_coarse = int(round(a.coarse / sc.dt)) if a else 0
    m.align_end = int(round(a.duration / sc.dt)) if a else 0
    zero = (0.0, 0.0, 0.0)
    m.align_r_pos, m.align_r_vel = (
        v3(a.position_noise if a else zero, 2),
        v3(a.velocity_noise if a else zero, 2),
    )
    level, heading = (a.level_sigma, a.heading_sigma) if a else (0.0, 0.0)
    m.align_p0_att = v3((level, level, heading), 2)
    m.align_p0_vel, m.align_p0_pos = m.align_r_vel, m.align_r_pos
    set_reference_sources(m, sc)
    m.r_bv = v3(f.body_velocity_noise, 2)
    m.r_depth = float(f.depth_noise) ** 2
    window = lambda a: (
        int(math.ceil(a.start / sc.dt - 1e-9)),
        int(math.floor(a.stop / sc.dt + 1e-9)),
    )  # noqa: E731
    heading = next((a for a in sc.aiding if a.kind == "heading"), None)
    m.hd_every = heading.every if heading else 0
    m.hd_first, m.hd_last = window(heading) if heading else (0, -1)
    m.hd_noise = float(heading.heading_noise) if heading else 0.0
    m.hd_bias_sigma = float(heading.heading_bias_sigma) if heading else 0.0
    m.r_heading = float(f.heading_noise) ** 2
    return m


def set_reference_sources(m, sc: Scenario) -> None:
    """The log / DVL and depth sources of a FilterModel (rates in updates, windows as update counts,
    the simulated errors), which the filter's fixes and the damping loops read alike."""
    wp = warp()
    zero = (0.0, 0.0, 0.0)
    v3 = lambda values: wp.vec3d(*(float(x) for x in values))  # noqa: E731
    window = lambda a: (
        int(math.ceil(a.start / sc.dt - 1e-9)),
        int(math.floor(a.stop / sc.dt + 1e-9)),
    )  # noqa: E731
    body = next((a for a in sc.aiding if a.kind in ("log", "dvl")), None)
    m.bv_every, m.bv_axes = (body.every, body.axes) if body else (0, 0)
    m.bv_first, m.bv_last = window(body) if body else (0, -1)
    m.bv_noise = v3(body.velocity_noise if body else zero)
    m.bv_scale_sigma = float(body.scale_factor_sigma) if body else 0.0
    m.bv_misalign_sigma = float(body.misalignment_sigma) if body else 0.0
    m.bv_lever = v3(body.lever_arm if body else zero)
    depth = next((a for a in sc.aiding if a.kind == "depth"), None)
    m.depth_every = depth.every if depth else 0
    m.depth_first, m.depth_last = window(depth) if depth else (0, -1)
    m.depth_noise = float(depth.depth_noise) if depth else 0.0


def build_damping(sc: Scenario, device: str):
    """The damping loops (kernels/damping.py DampingModel) and their reference sources (a
    FilterModel of which only the log / DVL and depth fields are read): the vertical gains from the
    time constant (the multiple root at
    -1/tau; the gravity gradient is added in the kernel at the navigated point), the off windows as
    update counts."""
    wp = warp()
    from fleetins.kernels.damping import DampingModel
    from fleetins.kernels.filter import FilterModel

    d = sc.damping
    refs = FilterModel()
    no_window = wp.zeros(
        (1, 1), dtype=wp.int64, device=device
    )  # [outage, ship]: never read without a GNSS
    refs.outage_first = refs.outage_end = no_window
    set_reference_sources(refs, sc)
    m = DampingModel()
    m.horizontal = int(d.horizontal)
    m.damping_ratio = float(d.damping_ratio)
    m.frequency_ratio = float(d.frequency_ratio)
    first = [int(math.ceil(o.start / sc.dt - 1e-9)) for o in d.off] or [0]
    end = [int(math.ceil(o.stop / sc.dt - 1e-9)) for o in d.off] or [0]
    m.n_off = len(d.off)
    m.off_first = wp.array(np.asarray(first, dtype=np.int64), dtype=wp.int64, device=device)
    m.off_end = wp.array(np.asarray(end, dtype=np.int64), dtype=wp.int64, device=device)
    m.vertical = int(d.vertical)
    tau = float(d.vertical_time_constant)
    if d.vertical_order == 3:
        m.k1, m.k2, m.k3 = 3.0 / tau, 3.0 / tau**2, 1.0 / tau**3
    else:
        m.k1, m.k2, m.k3 = 2.0 / tau, 1.0 / tau**2, 0.0
    return refs, m


def build_config(sc: Scenario, ship0: int, recording: bool):
    from fleetins.kernels.fleet import RunConfig

    cfg = RunConfig()
    cfg.ship0 = int(ship0)
    cfg.dt = sc.dt
    cfg.vertical = int(VerticalChannel.from_label(sc.vertical_channel))
    cfg.output_every = sc.output_every
    cfg.record = int(recording)
    return cfg
