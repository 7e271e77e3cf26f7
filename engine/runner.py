"""Fleet runs: per-ship constants, device choice, shards, time-chunked launches into the run store.

A shard is a pure function of (scenario, seed, first ship, ship count): it draws its ships' constants from the
counter-based RNG by global ship id, runs the fused kernel in time chunks aligned with the store's epoch chunks,
writes its own store region and then marks itself done. Shards run in parallel threads (Warp's CPU launch
releases the GIL; one thread per core, or one per GPU), or as Dask tasks (engine/distributed.py).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import os
import platform
import queue
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import rng
from .scenario import Scenario, parse_scenario
from .store import CHANNEL_UNITS, ERROR_CHANNELS, GROUP_CHANNELS, RunWriter, load_run

N_CHANNELS = 30
PROFILE_INTERVAL = 0.1          # s, truth profile of ship 0 for the covariance analysis
OUT_BUFFER_BYTES = 256 << 20    # bound on one shard's epoch buffer
TRUTH_MODES = ("auto", "shared", "per-ship")
DISPLAY_UNITS = {"rad": (180 / math.pi * 3600, "arcsec"), "m/s": (1.0, "m/s"), "m": (1.0, "m")}  # factor, label


class RunError(Exception):
    """A run that cannot start or continue: bad options, device, or store."""


# --------------------------------------------------------------------------------------------- warp and devices
_warp_lock = threading.Lock()


def warp():
    """Import and initialise Warp once, quietly."""
    import warp as wp

    with _warp_lock:
        if not getattr(warp, "_ready", False):
            wp.config.quiet = True
            wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
            _init_without_driver_warning(wp)
            warp._ready = True
    return wp


def _init_without_driver_warning(wp) -> None:
    """wp.init() from native code warns on stderr when a host has no NVIDIA driver; that is the normal CPU case,
    so the line is dropped and anything else is passed on."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        lines = captured.read().decode(errors="replace").splitlines()
    for line in lines:
        if "Could not find or load the NVIDIA CUDA driver" not in line:
            print(line, file=sys.stderr)


def resolve_devices(device: str | None) -> list[str]:
    """auto -> every CUDA device if present else cpu; cuda -> every CUDA device; cuda:K; cpu."""
    wp = warp()
    device = device or "auto"
    cuda = [str(d) for d in wp.get_cuda_devices()]
    if device == "auto":
        return cuda or ["cpu"]
    if device == "cpu":
        return ["cpu"]
    if device == "cuda":
        if not cuda:
            raise RunError("--device cuda: no CUDA device is available (use --device cpu or auto)")
        return cuda
    if device.startswith("cuda:"):
        if device not in cuda:
            raise RunError(f"--device {device}: not available (CUDA devices: {', '.join(cuda) or 'none'})")
        return [device]
    raise RunError(f"--device {device}: expected auto, cpu, cuda or cuda:K")


def cpu_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def default_shard_ships(ships: int, devices: list[str]) -> int:
    if devices[0] == "cpu":
        return max(1, min(2048, math.ceil(ships / cpu_threads())))
    # a GPU wants >= 128k threads in flight; several GPUs share the fleet round robin
    return max(1, min(262144, math.ceil(ships / len(devices))))


def default_epoch_chunk(shard_ships: int, epochs: int) -> int:
    per_epoch = N_CHANNELS * 8 * shard_ships
    return int(max(1, min(128, epochs, OUT_BUFFER_BYTES // per_epoch)))


# ------------------------------------------------------------------------------------------ per-ship constants
def ship_ids(ship0: int, ship1: int) -> np.ndarray:
    return np.arange(ship0, ship1, dtype=np.int64)


def draw_sensors(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Each ship's bias and scale-factor constants: fixed part + sigma N(0, 1), keyed by global ship id."""
    z = rng.standard_normals(sc.seed, ships, rng.DOMAIN_SHIP_CONSTANTS, 12)
    out = {}
    for j, (name, spec, field_) in enumerate((
            ("gyro_bias", sc.gyro, "bias"), ("gyro_scale", sc.gyro, "scale_factor"),
            ("accel_bias", sc.accel, "bias"), ("accel_scale", sc.accel, "scale_factor"))):
        fixed = np.asarray(getattr(spec, field_), dtype=np.float64)
        sigma = np.asarray(getattr(spec, field_ + "_sigma"), dtype=np.float64)
        out[name] = fixed[None, :] + sigma[None, :] * z[:, 3 * j:3 * j + 3]
    return out


def draw_dispersion(sc: Scenario, ships: np.ndarray) -> dict[str, np.ndarray]:
    """Initial position/course of each ship, and its oscillation phase offsets."""
    n = len(ships)
    from fleetins.reports.covariance import earth_model

    z = rng.standard_normals(sc.seed, ships, rng.DOMAIN_FLEET_DISPERSION, 4)
    earth = earth_model(sc.latitude, sc.height)
    lat0 = sc.latitude + sc.position_sigma * z[:, 0] / (earth["R_M"] + sc.height)
    lon0 = sc.longitude + sc.position_sigma * z[:, 1] / ((earth["R_N"] + sc.height) * math.cos(sc.latitude))
    course0 = sc.course + sc.course_sigma * z[:, 2]
    terms = oscillation_terms(sc)
    phase = np.zeros((n, max(1, len(terms))))
    if sc.sway_phase == "random" and terms:
        draw = np.arange(len(terms), dtype=np.uint32)
        ctr = rng.draw_counter(ships[:, None], np.zeros((1, 1), dtype=np.int64),
                               rng.stream_id(rng.DOMAIN_OSCILLATION_PHASE, draw)[None, :])
        w = rng.philox4x32_10(ctr, rng.seed_key(sc.seed))
        phase[:, :len(terms)] = 2.0 * math.pi * rng.uniform_open01(w[..., 0], w[..., 1])
    return {"lat0": lat0, "lon0": lon0, "h0": np.full(n, sc.height), "course0": course0, "phase": phase}


def oscillation_terms(sc: Scenario) -> list[tuple[int, float, float, float]]:
    from fleetins.kernels.trajectory import CHANNEL_INDEX

    terms = []
    for name, index in CHANNEL_INDEX.items():
        for s in getattr(sc, name):
            terms.append((index, s.amplitude, s.omega, s.phase))
    return terms


def segment_table(sc: Scenario) -> dict[str, np.ndarray]:
    """Segments as start time, start speed, accumulated course change, acceleration, turn rate; the last one
    extends past the run (a straight continuation when the scenario's segments end early)."""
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
        t0.append(t), speed0.append(speed), course0.append(course), accel.append(0.0), rate.append(0.0)
    return {k: np.asarray(v, dtype=np.float64) for k, v in
            (("t0", t0), ("speed0", speed0), ("course0", course0), ("accel", accel), ("rate", rate))}


# ---------------------------------------------------------------------------------------- kernel parameters
def build_motion(sc: Scenario, dispersion: dict, device: str):
    wp = warp()
    from fleetins.kernels.trajectory import VELOCITY_BODY, VELOCITY_COURSE, Motion

    real_terms = oscillation_terms(sc)
    terms = real_terms or [(0, 0.0, 0.0, 0.0)]   # Warp arrays cannot be empty; n_terms = 0 skips it
    seg = segment_table(sc)
    m = Motion()
    m.velocity_model = VELOCITY_BODY if sc.velocity_model == "body" else VELOCITY_COURSE
    m.roll_mean, m.pitch_mean, m.yaw_mean = sc.roll_mean, sc.pitch_mean, sc.yaw_mean
    m.n_terms = len(real_terms)
    one_hot = np.eye(6)[[t[0] for t in terms]] if real_terms else np.zeros((1, 6))
    m.term_w_angle = wp.array(one_hot[:, :3], dtype=wp.vec3d, device=device)
    m.term_w_lin = wp.array(one_hot[:, 3:], dtype=wp.vec3d, device=device)
    m.term_amplitude = wp.array([t[1] for t in terms], dtype=wp.float64, device=device)
    m.term_omega = wp.array([t[2] for t in terms], dtype=wp.float64, device=device)
    m.term_phase = wp.array([t[3] for t in terms], dtype=wp.float64, device=device)
    from fleetins.kernels.trajectory import LOBATTO_C

    hs = 0.5 * sc.dt
    for name, c in (("term_back1", LOBATTO_C[1]), ("term_back2", LOBATTO_C[2])):
        back = np.array([[math.cos(t[2] * (1.0 - c) * hs), math.sin(t[2] * (1.0 - c) * hs)] for t in terms])
        setattr(m, name, wp.array(back, dtype=wp.vec2d, device=device))
    m.n_segments = len(seg["t0"])
    m.seg_t0 = wp.array(seg["t0"], dtype=wp.float64, device=device)
    m.seg_speed0 = wp.array(seg["speed0"], dtype=wp.float64, device=device)
    m.seg_course0 = wp.array(seg["course0"], dtype=wp.float64, device=device)
    m.seg_accel = wp.array(seg["accel"], dtype=wp.float64, device=device)
    m.seg_rate = wp.array(seg["rate"], dtype=wp.float64, device=device)
    m.ship_lat0 = wp.array(dispersion["lat0"], dtype=wp.float64, device=device)
    m.ship_lon0 = wp.array(dispersion["lon0"], dtype=wp.float64, device=device)
    m.ship_h0 = wp.array(dispersion["h0"], dtype=wp.float64, device=device)
    m.ship_course0 = wp.array(dispersion["course0"], dtype=wp.float64, device=device)
    m.ship_phase = wp.array(dispersion["phase"], dtype=wp.float64, device=device)
    return m


def build_imu(sc: Scenario, sensors: dict, device: str):
    wp = warp()
    from fleetins.kernels.imu import ImuModel

    key = rng.seed_key(sc.seed)
    imu = ImuModel()
    imu.key = wp.vec2ui(int(key[0]), int(key[1]))
    imu.gyro_noise = wp.vec3d(*sc.gyro.noise_density)
    imu.accel_noise = wp.vec3d(*sc.accel.noise_density)
    imu.gyro_noise_on = int(any(v > 0 for v in sc.gyro.noise_density))
    imu.accel_noise_on = int(any(v > 0 for v in sc.accel.noise_density))
    for name in ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale"):
        setattr(imu, name, wp.array(sensors[name], dtype=wp.vec3d, device=device))
    return imu


def build_config(sc: Scenario, ship0: int, recording: bool):
    from fleetins.kernels.fleet import VERTICAL, RunConfig
    from fleetins.kernels.strapdown import ALGORITHMS

    cfg = RunConfig()
    cfg.ship0 = int(ship0)
    cfg.dt = sc.dt
    cfg.algorithm = ALGORITHMS[sc.algorithm]
    cfg.vertical = VERTICAL[sc.vertical_channel]
    cfg.output_every = sc.output_every
    cfg.record = int(recording)
    return cfg


# ------------------------------------------------------------------------------------------------- one shard
def _blocks(buf: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """(30, epochs, ships) kernel buffer -> store blocks of (ships, epochs)."""
    out, c = {}, 0
    for group, channels in GROUP_CHANNELS.items():
        out[group] = {}
        for ch in channels:
            out[group][ch] = np.array(buf[c].T, order="C", copy=True)   # the buffer is reused
            c += 1
    return out


def shared_trajectory(sc: Scenario) -> bool:
    """True when every ship follows the same trajectory (no phase randomisation, no dispersion)."""
    return sc.sway_phase == "fixed" and sc.course_sigma == 0.0 and sc.position_sigma == 0.0


def truth_mode(sc: Scenario, requested: str = "auto") -> str:
    if requested not in TRUTH_MODES:
        raise RunError(f"--truth {requested}: expected one of {', '.join(TRUTH_MODES)}")
    if requested == "auto":
        return "shared" if shared_trajectory(sc) else "per-ship"
    if requested == "shared" and not shared_trajectory(sc):
        raise RunError("--truth shared: ships follow different trajectories (random phases or dispersion)")
    return requested


class FusedAdvance:
    """Every ship thread integrates its own truth inside the fused kernel."""

    def __init__(self, motion, imu, cfg, truth_states, nav_states):
        self.args = (motion, imu, cfg, truth_states, nav_states)

    def __call__(self, step0, n_steps, out, record_slot, record_buf):
        from fleetins.kernels.fleet import fleet_advance

        warp().launch(fleet_advance, dim=self.args[4].shape[0],
                      inputs=[*self.args, step0, n_steps, out, record_slot, record_buf])


class SharedAdvance:
    """One truth for the whole shard, integrated on the CPU (so that every device sees the same truth bits),
    read by every ship thread of the fleet kernel."""

    def __init__(self, sc, imu, cfg, nav_states, device, chunk_steps, chunk_epochs):
        wp = warp()
        from fleetins.kernels.fleet import SHARED_EPOCH, SHARED_STEP, fleet_init
        from fleetins.kernels.strapdown import NavState
        from fleetins.kernels.trajectory import TruthState

        self.sc, self.imu, self.cfg, self.nav_states, self.device = sc, imu, cfg, nav_states, device
        with wp.ScopedDevice("cpu"):
            self.motion = build_motion(sc, draw_dispersion(sc, ship_ids(0, 1)), "cpu")
            self.truth = wp.empty(1, dtype=TruthState)
            wp.launch(fleet_init, dim=1, inputs=[self.motion, self.truth, wp.empty(1, dtype=NavState),
                                                 wp.empty((N_CHANNELS, 1, 1), dtype=wp.float64)])
            self.steps_cpu = wp.empty((chunk_steps, SHARED_STEP), dtype=wp.float64)
            self.epochs_cpu = wp.empty((chunk_epochs, SHARED_EPOCH), dtype=wp.float64)
        self.steps_dev = wp.empty((chunk_steps, SHARED_STEP), dtype=wp.float64, device=device)
        self.epochs_dev = wp.empty((chunk_epochs, SHARED_EPOCH), dtype=wp.float64, device=device)

    def __call__(self, step0, n_steps, out, record_slot, record_buf):
        wp = warp()
        from fleetins.kernels.fleet import fleet_advance_shared, truth_chunk

        wp.launch(truth_chunk, dim=1, device="cpu",
                  inputs=[self.motion, self.truth, step0, n_steps, self.sc.output_every, 0.5 * self.sc.dt,
                          self.steps_cpu, self.epochs_cpu])
        wp.copy(self.steps_dev, self.steps_cpu)
        wp.copy(self.epochs_dev, self.epochs_cpu)
        wp.launch(fleet_advance_shared, dim=self.nav_states.shape[0], device=self.device,
                  inputs=[self.imu, self.cfg, self.nav_states, step0, n_steps, self.steps_dev, self.epochs_dev,
                          out, record_slot, record_buf])


class BackgroundWriter:
    """Store writes (compression, I/O) on a thread of their own, so that the next chunk computes meanwhile.
    The queue holds at most two pending chunks, which keeps memory bounded; errors surface at `close`."""

    def __init__(self):
        self.queue = queue.Queue(maxsize=2)
        self.error = None
        self.thread = threading.Thread(target=self._work, daemon=True)
        self.thread.start()

    def _work(self):
        while True:
            item = self.queue.get()
            if item is None:
                return
            if self.error is None:
                try:
                    item[0](*item[1:])
                except BaseException as exc:  # re-raised in the shard's thread by close()
                    self.error = exc

    def submit(self, fn, *args):
        if self.error is not None:
            raise self.error
        self.queue.put((fn, *args))

    def close(self):
        self.queue.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


def simulate_shard(sc: Scenario, writer: RunWriter, shard: int, device: str, *, progress=None) -> dict:
    """Run ships [ship0, ship1) of the fleet over the whole duration and write their store region."""
    wp = warp()
    from fleetins.kernels.fleet import fleet_init
    from fleetins.kernels.strapdown import NavState
    from fleetins.kernels.trajectory import TruthState

    ship0, ship1 = writer.shards[shard]
    n = ship1 - ship0
    ids = ship_ids(ship0, ship1)
    sensors = draw_sensors(sc, ids)
    record = [s for s in writer.meta.get("record_imu", []) if ship0 <= s < ship1]
    record_slots_global = {s: writer.meta["record_imu"].index(s) for s in record}
    mode = writer.meta.get("truth_mode", "per-ship")
    started = time.perf_counter()
    with wp.ScopedDevice(device):
        motion = build_motion(sc, draw_dispersion(sc, ids), device)
        imu = build_imu(sc, sensors, device)
        cfg = build_config(sc, ship0, bool(record))
        truth_states = wp.empty(n, dtype=TruthState)
        nav_states = wp.empty(n, dtype=NavState)
        epochs, chunk, every = sc.epochs, int(writer.meta["epoch_chunk"]), sc.output_every
        out = wp.empty((N_CHANNELS, chunk, n), dtype=wp.float64)
        slots = np.full(n, -1, dtype=np.int32)
        for k, s in enumerate(record):
            slots[s - ship0] = k
        record_slot = wp.array(slots, dtype=wp.int32)
        record_buf = wp.empty((max(1, len(record)), 2 * chunk * every if record else 1, 12), dtype=wp.float64)
        host = np.empty((N_CHANNELS, chunk, n))

        wp.launch(fleet_init, dim=n, inputs=[motion, truth_states, nav_states, out])
        if mode == "shared":
            advance = SharedAdvance(sc, imu, cfg, nav_states, device, chunk * every, chunk)
        else:
            advance = FusedAdvance(motion, imu, cfg, truth_states, nav_states)
        host[:, 0, :] = out.numpy()[:, 0, :]
        e = 1
        background = BackgroundWriter()
        if epochs == 1 or chunk == 1:
            background.submit(writer.write_epochs, ship0, 0, _blocks(host[:, :1]))
        while e < epochs:
            base = (e // chunk) * chunk
            e_end = min(base + chunk, epochs)
            n_ep = e_end - e
            step0 = (e - 1) * every
            advance(step0, n_ep * every, out, record_slot, record_buf)
            host[:, e - base:e_end - base, :] = out.numpy()[:, :n_ep, :]
            if record:
                rec = record_buf.numpy().copy()   # on the CPU numpy() is a view of the reused buffer
                for k, s in enumerate(record):
                    background.submit(writer.write_imu, record_slots_global[s], 2 * step0, rec[k, :2 * n_ep * every])
            if e_end == base + chunk or e_end == epochs:
                background.submit(writer.write_epochs, ship0, base, _blocks(host[:, :e_end - base]))
            if progress is not None:
                progress(n * n_ep * every)
            e = e_end
        background.close()
    writer.write_sensors(ship0, sensors)
    seconds = time.perf_counter() - started
    info = {"shard": shard, "ships": [ship0, ship1], "device": device, "seconds": seconds, "truth_mode": mode}
    writer.mark_done(shard, info)
    return info


# ------------------------------------------------------------------------------------------- truth profile
def truth_profile(sc: Scenario, interval: float = PROFILE_INTERVAL, ship: int = 0, device: str = "cpu") -> dict:
    """Truth of one ship at a fixed interval from t = 0: t, lat, lon, h, vel_ned, quat (x,y,z,w), f_b, omega_ib_b."""
    wp = warp()
    from fleetins.kernels.fleet import fleet_init, truth_profile as profile_kernel
    from fleetins.kernels.strapdown import NavState
    from fleetins.kernels.trajectory import TruthState

    hs = 0.5 * sc.dt
    every = max(1, int(round(interval / hs)))
    n_sub = 2 * sc.steps
    ids = ship_ids(ship, ship + 1)
    with wp.ScopedDevice(device):
        motion = build_motion(sc, draw_dispersion(sc, ids), device)
        truth_states = wp.empty(1, dtype=TruthState)
        nav_states = wp.empty(1, dtype=NavState)
        wp.launch(fleet_init, dim=1, inputs=[motion, truth_states, nav_states,
                                             wp.empty((N_CHANNELS, 1, 1), dtype=wp.float64)])
        out = wp.empty((1, n_sub // every + 1, 16), dtype=wp.float64)
        wp.launch(profile_kernel, dim=1, inputs=[motion, truth_states, n_sub, every, hs, out])
        v = out.numpy()[0]
    return {"t": np.arange(len(v)) * (every * hs), "lat": v[:, 0], "lon": v[:, 1], "h": v[:, 2],
            "vel_ned": v[:, 3:6], "quat": v[:, 6:10], "f_b": v[:, 10:13], "omega_ib_b": v[:, 13:16]}


# --------------------------------------------------------------------------------------------- whole runs
def versions() -> dict:
    import zarr

    from importlib import metadata

    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {"fleetins": version("fleetins"), "warp": warp().config.version, "numpy": np.__version__,
            "zarr": zarr.__version__, "python": platform.python_version()}


@dataclass
class RunRequest:
    """What a run needs besides the scenario; stored in run.json so that --resume can rebuild it."""

    perfect_imu: bool = False
    record_imu: tuple[int, ...] = ()
    truth: str = "auto"          # "shared": one truth per trajectory; "per-ship": fused in every ship thread
    overrides: dict = field(default_factory=dict)


def scenario_for(meta: dict) -> Scenario:
    """The scenario of a stored run, rebuilt from its TOML text and the command-line overrides."""
    sc = parse_scenario(meta["scenario_text"], meta.get("scenario_path", "<run.json>"), **meta.get("overrides", {}))
    return sc.perfect() if meta.get("perfect_imu") else sc


def create_run(sc: Scenario, out_dir, request: RunRequest, *, device: str, shard_ships: int | None = None,
               epoch_chunk: int | None = None) -> RunWriter:
    devices = resolve_devices(device)
    for s in request.record_imu:
        if not 0 <= s < sc.ships:
            raise RunError(f"--record-imu: ship {s} is not in the fleet (0..{sc.ships - 1})")
    shard = int(shard_ships) if shard_ships is not None else default_shard_ships(sc.ships, devices)
    if shard < 1:
        raise RunError("--shard-ships: must be >= 1")
    # the stored overrides pin ships, seed and duration, so that --resume rebuilds exactly this scenario
    request = dataclasses.replace(request, overrides={**request.overrides, "ships": sc.ships, "seed": sc.seed,
                                                      "duration": sc.duration})
    if request.perfect_imu:
        sc = sc.perfect()
    meta = {
        "ships": sc.ships, "seed": sc.seed, "dt": sc.dt, "duration": sc.duration,
        "output_interval": sc.output_interval, "steps": sc.steps, "output_every": sc.output_every,
        "algorithm": sc.algorithm, "vertical_channel": sc.vertical_channel,
        "scenario": sc.to_dict(), "scenario_text": sc.text, "scenario_path": sc.path,
        "overrides": request.overrides, "perfect_imu": request.perfect_imu,
        "truth_mode": truth_mode(sc, request.truth),
        "device": ",".join(devices), "device_request": device, "versions": versions(),
        "created": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "host": platform.node(),
    }
    t = np.arange(sc.epochs) * sc.output_interval
    profile = truth_profile(sc)
    return RunWriter.create(out_dir, meta, t=t, shard_ships=shard,
                            epoch_chunk=int(epoch_chunk or default_epoch_chunk(shard, sc.epochs)),
                            record_ships=tuple(request.record_imu), imu_samples=2 * sc.steps, profile=profile)


class Progress:
    """A one-line progress bar on stderr (ship-steps done of the total)."""

    def __init__(self, total: int, enabled: bool = True, stream=sys.stderr):
        self.total, self.done, self.enabled, self.stream = max(1, total), 0, enabled, stream
        self.start = time.perf_counter()
        self.lock = threading.Lock()
        self.last = 0.0

    def __call__(self, n: int) -> None:
        with self.lock:
            self.done += n
            now = time.perf_counter()
            if self.enabled and (now - self.last > 0.5 or self.done >= self.total):
                self.last = now
                frac = min(1.0, self.done / self.total)
                rate = self.done / max(now - self.start, 1e-9)
                bar = "#" * int(30 * frac)
                self.stream.write(f"\r[{bar:<30}] {100 * frac:5.1f}%  {rate:.3g} ship-steps/s  {now - self.start:6.1f} s")
                self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def run_shards(writer: RunWriter, sc: Scenario, device: str, *, shards=None, progress: Progress | None = None,
               threads: int | None = None) -> list[dict]:
    """Compute the given (default: all missing) shards with one worker thread per core or per GPU."""
    devices = resolve_devices(device)
    todo = sorted(set(range(len(writer.shards))) - writer.done_shards()) if shards is None else list(shards)
    if not todo:
        return []
    _load_kernels(devices)
    workers = threads or (cpu_threads() if devices == ["cpu"] else len(devices))
    infos = []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(simulate_shard, sc, writer, s, devices[k % len(devices)], progress=progress)
                   for k, s in enumerate(todo)]
        try:
            for f in futures:
                infos.append(f.result())
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return infos


def _load_kernels(devices: list[str]) -> None:
    """Compile/load the fleet module once before threads launch it concurrently."""
    wp = warp()
    from fleetins.kernels import fleet

    for d in dict.fromkeys(["cpu", *devices]):   # the shared truth always runs on the CPU
        wp.load_module(fleet, device=d)


def run_fleet(sc: Scenario, out_dir, *, device: str = "auto", shard_ships: int | None = None,
              perfect_imu: bool = False, record_imu=(), overrides=None, progress: bool = True,
              threads: int | None = None, epoch_chunk: int | None = None, truth: str = "auto") -> Path:
    """Run a whole fleet into a new run directory; returns its path."""
    # the stored overrides pin ships, seed and duration, so --resume rebuilds exactly this scenario
    pinned = {"ships": sc.ships, "seed": sc.seed, "duration": sc.duration, **dict(overrides or {})}
    request = RunRequest(perfect_imu=perfect_imu, record_imu=tuple(record_imu), overrides=pinned, truth=truth)
    writer = create_run(sc, out_dir, request, device=device, shard_ships=shard_ships, epoch_chunk=epoch_chunk)
    return complete_run(writer.run_dir, device=device, progress=progress, threads=threads)


def complete_run(run_dir, *, device: str | None = None, progress: bool = True, threads: int | None = None) -> Path:
    """Compute every missing shard of a run (a new one or an interrupted one) and mark it complete."""
    writer = RunWriter(run_dir)
    sc = scenario_for(writer.meta)
    device = device or writer.meta.get("device_request", "auto")
    missing = len(writer.shards) - len(writer.done_shards())
    shard_ships = [b - a for i, (a, b) in enumerate(writer.shards) if i not in writer.done_shards()]
    bar = Progress(sum(shard_ships) * sc.steps, enabled=progress)
    started = time.perf_counter()
    try:
        run_shards(writer, sc, device, progress=bar)
    finally:
        bar.close()
    writer.finish(wall_seconds=round(time.perf_counter() - started, 3), shards_computed_last=missing)
    return Path(run_dir)


def final_error_summary(run_dir) -> list[tuple[str, str, float, float]]:
    """(channel, unit, median, p95) of the absolute error at the last epoch, in display units."""
    run = load_run(run_dir)
    rows = []
    for ch in ERROR_CHANNELS:
        k, label = DISPLAY_UNITS[CHANNEL_UNITS[ch]]
        last = np.abs(np.asarray(run.root[f"error/{ch}"][:, -1])) * k
        rows.append((ch, label, float(np.median(last)), float(np.percentile(last, 95))))
    pos = np.hypot(run.root["error/pos_n"][:, -1], run.root["error/pos_e"][:, -1])
    rows.append(("horiz", "m", float(np.median(pos)), float(np.percentile(pos, 95))))
    return rows
