"""The Fleet: one shard's ships on one device, the object every run, benchmark, test and the truth
profile use.

    fleet = Fleet(sc, ship0, ship1, device, truth="per-ship", chunk_epochs=8, record_ships=(3,))
    fleet.start()                   # t = 0: truth, the INS initialised at the truth, epoch 0 in the
                                    buffer
    fleet.advance(step0, n_steps)   # n_steps updates from step0; epochs land in fleet.output.epochs

It owns the device arrays: the model structs (Motion, ImuModel, RunConfig), the carried FleetState
and the FleetOutput buffers, plus, in shared-truth mode, the CPU truth that every ship thread reads.
Chunking the time loop into advances changes nothing: the state is carried bit-exactly."""

from __future__ import annotations

import numpy as np

from .devices import load_kernel, warp
from .errors import RunError
from .build.config import build_config
from .build.imu import build_imu
from .build.motion import build_motion, motion_kind
from .physics.channels import N_OUTPUT_CHANNELS, aided_channels
from .physics.choices import Algorithm
from .physics.draws import (
    draw_dispersion,
    draw_initial_errors,
    draw_sensors,
    drawn_in_blocks,
    ship_ids,
)
from .physics.sensor_model import uses_full_model
from .scenario import Scenario

PROFILE_INTERVAL = 0.1  # s, truth profile of ship 0 for the covariance analysis
TRUTH_MODES = ("auto", "shared", "per-ship")


def shared_trajectory(sc: Scenario) -> bool:
    """True when every ship follows the same trajectory (no phase randomisation, no dispersion, a
    sea with the same phases for the fleet) and no filter or damping runs (the aided and damped
    kernels read each ship's own truth at its fixes); for a sweep, when that holds within every
    value's block (each block then has one truth of its own)."""
    if sc.sweep is not None:
        return all(shared_trajectory(block) for block in sc.sweep.scenarios)
    same_sea = sc.sea is None or sc.sea.phases == "fleet"
    return (
        sc.sway_phase == "fixed"
        and sc.course_sigma == 0.0
        and sc.position_sigma == 0.0
        and same_sea
        and not sc.aided
        and sc.damping is None
        and sc.transfer is None
    )


def truth_mode(sc: Scenario, requested: str = "auto") -> str:
    if requested not in TRUTH_MODES:
        raise RunError(f"--truth {requested}: expected one of {', '.join(TRUTH_MODES)}")
    if requested == "auto":
        return "shared" if shared_trajectory(sc) else "per-ship"
    if requested == "shared" and (sc.aided or sc.damping is not None or sc.transfer is not None):
        raise RunError(
            "--truth shared: the aided and damped kernels integrate each ship's truth (use "
            "per-ship or "
            "auto)"
        )
    if requested == "shared" and not shared_trajectory(sc):
        raise RunError(
            "--truth shared: ships follow different trajectories (random phases or dispersion)"
        )
    return requested


class SharedTruthSource:
    """One truth for the whole shard, integrated on the CPU (so that every device sees the same
    truth bits) one time chunk at a time and copied to the fleet's device."""

    def __init__(self, sc: Scenario, device: str, chunk_steps: int, chunk_epochs: int):
        wp = warp()
        from fleetins.kernels.fleet import SHARED_EPOCH, SHARED_STEP, SharedTruth, truth_init
        from fleetins.kernels.trajectory import TruthState

        self.sc = sc
        with wp.ScopedDevice("cpu"):
            self.motion = build_motion(sc, draw_dispersion(sc, ship_ids(0, 1)), "cpu")
            self.truth = wp.empty(1, dtype=TruthState)
            wp.launch(truth_init, dim=1, inputs=[self.motion, self.truth])
        self.host, self.device = SharedTruth(), SharedTruth()
        for chunk, dev in ((self.host, "cpu"), (self.device, device)):
            chunk.steps = wp.empty((chunk_steps, SHARED_STEP), dtype=wp.float64, device=dev)
            chunk.epochs = wp.empty((chunk_epochs, SHARED_EPOCH), dtype=wp.float64, device=dev)

    def fill(self, step0: int, n_steps: int):
        """Integrate updates [step0, step0 + n_steps) and return the chunk on the fleet's device."""
        wp = warp()
        from fleetins.kernels.fleet import truth_chunk

        wp.launch(
            truth_chunk,
            dim=1,
            device="cpu",
            inputs=[
                self.motion,
                self.truth,
                step0,
                n_steps,
                self.sc.output_every,
                0.5 * self.sc.dt,
                self.host,
            ],
        )
        wp.copy(self.device.steps, self.host.steps)
        wp.copy(self.device.epochs, self.host.epochs)
        return self.device


def advance_kernel_for(sc: Scenario, truth: str):
    """The advance kernel of a scenario, the one place its variant is chosen (kernels/fleet.py
    `Variant`): the estimator, damping or no correction, the scenario's strapdown algorithm and
    sensor model and, with per-ship truth, its kind of motion."""
    from fleetins.kernels.fleet import (
        DAMPING,
        DEFAULT,
        ESTIMATOR,
        FULL,
        NONE,
        PER_SHIP,
        SHARED,
        Variant,
        advance_kernel_of,
    )

    correct = ESTIMATOR if sc.aided else DAMPING if sc.damping is not None else NONE
    return advance_kernel_of(
        Variant(
            truth=(
                SHARED
                if truth == "shared" and correct == NONE and sc.transfer is None
                else PER_SHIP
            ),
            sense=FULL if uses_full_model(sc.gyro, sc.accel) else DEFAULT,
            correct=correct,
            algorithm=Algorithm.from_label(sc.algorithm),
            motion=motion_kind(sc),
            link=sc.transfer is not None,
        )
    )


def transfer_kernels_for(sc: Scenario) -> list:
    """The slave kernels of a [transfer] scenario, one per slave (kernels/transfer.py
    `TransferVariant`): what a run launches after each master launch."""
    if sc.transfer is None:
        return []
    from fleetins.kernels.transfer import TransferVariant, transfer_kernel_of

    from .build.transfer import slave_scenario

    out = []
    for slave in sc.transfer.slaves:
        ssc = slave_scenario(sc, slave)
        out.append(
            transfer_kernel_of(
                TransferVariant(
                    motion_kind(ssc),
                    uses_full_model(slave.gyro, slave.accel),
                    Algorithm.from_label(sc.algorithm),
                )
            )
        )
    return out


class Fleet:
    """Ships [ship0, ship1) of a scenario on one device (see the module docstring)."""

    def __init__(
        self,
        sc: Scenario,
        ship0: int,
        ship1: int,
        device: str = "cpu",
        *,
        truth: str = "per-ship",
        chunk_epochs: int = 1,
        record_ships=(),
    ):
        wp = warp()
        from fleetins.kernels.fleet import LINK_WIDTH, FleetOutput, FleetState, NoCorrection
        from fleetins.kernels.imu import SensorState
        from fleetins.kernels.strapdown import NavState
        from fleetins.kernels.trajectory import TruthState

        if truth not in ("shared", "per-ship"):
            raise RunError(f"Fleet: truth must be 'shared' or 'per-ship', got {truth!r}")
        try:
            sc = sc.for_ships(ship0, ship1)  # a sweep: the one value's scenario these ships run
        except ValueError as exc:
            raise RunError(f"Fleet: {exc}; give one Fleet per value") from None
        if truth == "shared" and (sc.aided or sc.damping is not None or sc.transfer is not None):
            raise RunError("Fleet: the aided, damped and transfer kernels need per-ship truth")
        self.sc, self.ship0, self.ship1, self.device, self.truth = (
            sc,
            int(ship0),
            int(ship1),
            device,
            truth,
        )
        self.ships = n = self.ship1 - self.ship0
        self.chunk_epochs = int(chunk_epochs)
        self.record_ships = tuple(int(s) for s in record_ships)
        ids = ship_ids(self.ship0, self.ship1)
        self.sensors = drawn_in_blocks(draw_sensors, sc, ids)
        self.full_sensor_model = uses_full_model(
            sc.gyro, sc.accel
        )  # the kernels with kernels/imu.py sense_full
        every = sc.output_every
        with wp.ScopedDevice(device):
            self.dispersion = drawn_in_blocks(draw_dispersion, sc, ids)
            self.motion = build_motion(sc, self.dispersion, device)
            self.imu = build_imu(sc, self.sensors, device)
            self.config = build_config(sc, self.ship0, bool(self.record_ships))
            self.state = FleetState()
            self.state.truth = wp.empty(n, dtype=TruthState)
            self.state.nav = wp.empty(n, dtype=NavState)
            self.state.sensor = wp.zeros(n if self.full_sensor_model else 1, dtype=SensorState)
            slots = np.full(n, -1, dtype=np.int32)
            for k, s in enumerate(self.record_ships):
                slots[s - self.ship0] = k
            self.output = FleetOutput()
            channels = N_OUTPUT_CHANNELS + (
                len(aided_channels(sc.filter.scale_factor_states)) if sc.aided else 0
            )
            # the slaves of transfer alignment (engine/transfer.py), their rows after the master's
            self.slaves = None
            self.output.link = wp.empty((1, LINK_WIDTH, 1), dtype=wp.float64)
            if sc.transfer is not None:
                from .transfer import Slaves

                self.slaves = Slaves(self, channels)
                channels += self.slaves.channels
            self.output.epochs = wp.empty((channels, self.chunk_epochs, n), dtype=wp.float64)
            # the correction stage's arguments (kernels/fleet.py EstimatorArgs, DampingArgs)
            self.filter = None
            self.correction = NoCorrection()
            if sc.aided:
                from fleetins.kernels.aiding import AidingState
                from fleetins.kernels.alignment import AlignmentState
                from fleetins.kernels.estimator import N_ENTRIES, FilterArrays, FilterState
                from fleetins.kernels.fleet import EstimatorArgs

                from .build.aiding import build_aiding
                from .build.navigation import build_alignment, build_estimator

                self.filter = FilterArrays()
                self.filter.state = wp.zeros(n, dtype=FilterState)
                self.filter.cov = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
                self.filter.work_a = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
                self.filter.work_b = wp.zeros((N_ENTRIES, n), dtype=wp.float64)
                self.correction = EstimatorArgs()
                self.correction.model = build_estimator(sc)
                self.correction.aiding = build_aiding(sc, device, ids)
                self.correction.alignment = build_alignment(sc)
                self.correction.arrays = self.filter
                self.correction.aiding_state = wp.zeros(n, dtype=AidingState)
                self.correction.alignment_state = wp.zeros(n, dtype=AlignmentState)
            self.damping_state = None
            if sc.damping is not None:
                from fleetins.kernels.damping import DampingArgs, DampingState

                from .build.aiding import build_body_velocity, build_depth
                from .build.navigation import build_damping

                self.damping_state = wp.zeros(n, dtype=DampingState)
                self.correction = DampingArgs()
                self.correction.body_velocity = build_body_velocity(sc)
                self.correction.depth = build_depth(sc)
                self.correction.model = build_damping(sc, device)
                self.correction.state = self.damping_state
            self.output.record_slot = wp.array(slots, dtype=wp.int32)
            samples = 2 * self.chunk_epochs * every if self.record_ships else 1
            self.output.record = wp.empty(
                (max(1, len(self.record_ships)), samples, 12), dtype=wp.float64
            )
        self.shared = (
            SharedTruthSource(sc, device, self.chunk_epochs * every, self.chunk_epochs)
            if truth == "shared"
            else None
        )
        # benchmarks may swap in a variant
        self.motion_kind = motion_kind(sc)
        self.kernel = advance_kernel_for(sc, truth)
        load_kernel(self.kernel, device)
        # measured on an H100: shared kernel 8.96e9 vs 7.56e9 ship-steps/s at 256, same bits
        self.block_dim = 128

    def start(self) -> None:
        """Every ship at t = 0 (truth, INS at the truth); epoch 0 is written to row 0 of the epoch
        buffer."""
        wp = warp()
        from fleetins.kernels.fleet import fleet_init

        wp.launch(
            fleet_init,
            dim=self.ships,
            device=self.device,
            inputs=[self.motion, self.state, self.output],
        )
        if self.sc.initial_error is not None:
            from fleetins.kernels.fleet import apply_initial_error

            errors = wp.array(
                draw_initial_errors(self.sc, ship_ids(self.ship0, self.ship1)),
                dtype=wp.float64,
                device=self.device,
            )
            wp.launch(
                apply_initial_error,
                dim=self.ships,
                device=self.device,
                inputs=[self.state, errors, self.output],
            )
        if self.full_sensor_model:
            from fleetins.kernels.fleet import sensor_init

            wp.launch(
                sensor_init,
                dim=self.ships,
                device=self.device,
                inputs=[self.imu, self.state.sensor],
            )
        if self.filter is not None:
            from fleetins.kernels.fleet import filter_init

            wp.launch(
                filter_init,
                dim=self.ships,
                device=self.device,
                inputs=[self.imu, self.config, self.correction, self.state, self.output],
            )
        if self.slaves is not None:
            self.slaves.start()

    def advance(self, step0: int, n_steps: int) -> None:
        """Updates [step0, step0 + n_steps): epoch e of the launch lands in row e of the epoch
        buffer, the recorded ships' sub-samples in `output.record` from row 0."""
        wp = warp()
        wp.launch(
            self.kernel,
            dim=self.ships,
            device=self.device,
            inputs=self.launch_inputs(step0, n_steps),
            block_dim=self.block_dim,
        )
        if self.slaves is not None:
            self.slaves.advance(step0, n_steps)

    def launch_inputs(self, step0: int, n_steps: int, truth=None) -> list:
        """The advance kernel's arguments for updates [step0, step0 + n_steps) (kernels/fleet.py
        `_advance`): in shared-truth mode the truth chunk `truth`, or the shard's own filled for
        them."""
        if self.shared is not None:
            src = self.shared.fill(step0, n_steps) if truth is None else truth
        else:
            src = self.motion
        return [
            src,
            self.imu,
            self.config,
            self.state,
            step0,
            n_steps,
            self.output,
            self.correction,
        ]

    def copy_epochs(
        self, dest, col0: int, n_epochs: int, ship_offset: int = 0, width: int | None = None
    ):
        """Copy rows [0, n_epochs) of the epoch buffer into epochs [col0, col0 + n_epochs) and ships
        [ship_offset, ship_offset + ships) of `dest`, a host array (channels, chunk_epochs, width),
        queued after the last launch: on a GPU asynchronously into pinned memory, returning the
        event that marks its completion (None on the CPU, where it is done on return)."""
        wp = warp()
        src = self.output.epochs
        width = self.ships if width is None else int(width)
        rows = self.chunk_epochs
        if ship_offset == 0 and width == self.ships:
            if col0 == 0 and n_epochs == rows:
                wp.copy(dest, src)
            else:
                for c in range(src.shape[0]):
                    wp.copy(
                        dest,
                        src,
                        dest_offset=(c * rows + col0) * width,
                        src_offset=c * rows * self.ships,
                        count=n_epochs * self.ships,
                    )
        else:  # a part of the shard's ships (a sweep value): one copy per channel and epoch
            for c in range(src.shape[0]):
                for k in range(n_epochs):
                    wp.copy(
                        dest,
                        src,
                        dest_offset=(c * rows + col0 + k) * width + ship_offset,
                        src_offset=(c * rows + k) * self.ships,
                        count=self.ships,
                    )
        return wp.get_stream(self.device).record_event() if self.device != "cpu" else None

    def checkpoint(self):
        """Copies of the carried state (benchmarks start every timed launch from the same state)."""
        wp = warp()
        saved = (wp.clone(self.state.truth), wp.clone(self.state.nav), wp.clone(self.state.sensor))
        if self.filter is not None:
            saved += (
                wp.clone(self.filter.state),
                wp.clone(self.filter.cov),
                wp.clone(self.correction.aiding_state),
                wp.clone(self.correction.alignment_state),
            )
        if self.damping_state is not None:
            saved += (wp.clone(self.damping_state),)
        return saved

    def restore(self, saved) -> None:
        wp = warp()
        wp.copy(self.state.truth, saved[0])
        wp.copy(self.state.nav, saved[1])
        wp.copy(self.state.sensor, saved[2])
        if self.filter is not None:
            wp.copy(self.filter.state, saved[3])
            wp.copy(self.filter.cov, saved[4])
            wp.copy(self.correction.aiding_state, saved[5])
            wp.copy(self.correction.alignment_state, saved[6])
        if self.damping_state is not None:
            wp.copy(self.damping_state, saved[-1])


def truth_blocks(
    sc: Scenario, ship: int = 0, every: int = 1, block: int = 1 << 18, device: str = "cpu"
):
    """The truth of one ship at every `every`-th sub-interval boundary (sub-interval T/2) from t = 0
    to the end of the run, in blocks of at most `block` samples (one more when `every` and `block`
    are odd): yields dicts of t, lat, lon, h, vel_ned, quat (x,y,z,w), f_b, omega_ib_b, rpy. Memory
    is bounded by the block, not by the run."""
    wp = warp()
    from fleetins.kernels.fleet import TRUTH_SAMPLE, truth_profile as profile_kernel

    hs = 0.5 * sc.dt
    every = max(1, int(every))
    n_sub = 2 * sc.steps
    fleet = Fleet(sc, ship, ship + 1, device)
    fleet.start()
    samples = n_sub // every + 1
    block = max(1, int(block))
    block += (
        block % 2 * (every % 2)
    )  # every block starts at an even sub-interval (the kernel steps whole updates)
    out = wp.empty((1, min(block, samples), TRUTH_SAMPLE), dtype=wp.float64, device=device)
    for e0 in range(0, samples, block):
        e1 = min(samples, e0 + block)
        sub0, sub1 = (
            e0 * every,
            min(n_sub, e1 * every),
        )  # the block ends where the next one's first sample is
        last = int(e1 == samples)
        wp.launch(
            profile_kernel,
            dim=1,
            device=device,
            inputs=[fleet.motion, fleet.state.truth, sub0, sub1 - sub0, every, e0, last, hs, out],
        )
        v = out.numpy()[0, : e1 - e0].copy()
        yield {
            "t": np.arange(e0, e1) * (every * hs),
            "lat": v[:, 0],
            "lon": v[:, 1],
            "h": v[:, 2],
            "vel_ned": v[:, 3:6],
            "quat": v[:, 6:10],
            "f_b": v[:, 10:13],
            "omega_ib_b": v[:, 13:16],
            "rpy": v[:, 16:19],
        }


def truth_profile(
    sc: Scenario, interval: float = PROFILE_INTERVAL, ship: int = 0, device: str = "cpu"
) -> dict:
    """Truth of one ship at a fixed interval from t = 0: t, lat, lon, h, vel_ned, quat (x,y,z,w),
    f_b, omega_ib_b."""
    every = max(1, int(round(interval / (0.5 * sc.dt))))
    blocks = list(truth_blocks(sc, ship, every, block=2 * sc.steps // every + 1, device=device))
    return {k: v for k, v in blocks[0].items() if k != "rpy"}
