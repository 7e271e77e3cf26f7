"""The slaves of one Fleet (transfer alignment, kernels/transfer.py): built with the Fleet, started
after its master and advanced after each master launch, reading the link messages the master wrote
in that launch and writing their rows of the same epoch buffer; for the recorded ships, their
increments, flexure and the link messages for the store. `replay_transfer` runs the same filter
on recorded or exported data."""

from __future__ import annotations

import numpy as np

from .build.transfer import build_slave, build_transfer_model, slave_arrays, slave_motion
from .devices import load_kernel, warp
from .errors import RunError
from .physics.channels import TRANSFER_ROWS, transfer_channels
from .physics.choices import Algorithm
from .physics.draws import ship_ids
from .store import TRANSFER_LINK_COLUMNS

LINK_SENT = len(TRANSFER_LINK_COLUMNS)  # the columns a message carries (kernels/fleet.py LINK_SENT)


class Slave:
    """One slave of every ship of the fleet: its models, carried state, kernel and buffer rows."""

    def __init__(self, fleet, s: int, row0: int):
        wp = warp()
        from fleetins.kernels.transfer import SlaveRecord

        from .fleet import transfer_kernels_for

        sc = fleet.sc
        spec = sc.transfer.slaves[s]
        self.spec, self.row0 = spec, int(row0)
        ids = ship_ids(fleet.ship0, fleet.ship1)
        self.world, self.scenario, self.sensors, self.full = build_slave(
            sc, spec, s, ids, fleet.dispersion, fleet.device
        )
        self.motion = slave_motion(self.scenario, fleet.dispersion, fleet.device)
        self.model = build_transfer_model(sc, spec)
        self.arrays = slave_arrays(fleet.ships, fleet.device)
        self.kernel = transfer_kernels_for(sc)[s]
        load_kernel(self.kernel, fleet.device)
        self.rows = len(transfer_channels(spec.flexure_states, sc.transfer.master_states))
        steps = fleet.chunk_epochs * sc.output_every if fleet.record_ships else 1
        rows = max(1, len(fleet.record_ships))
        self.record = SlaveRecord()
        self.record.inc = wp.empty((rows, 2 * steps, 12), dtype=wp.float64, device=fleet.device)
        self.record.flex = wp.empty((rows, steps, 6), dtype=wp.float64, device=fleet.device)


class Slaves:
    def __init__(self, fleet, row0: int):
        wp = warp()
        from fleetins.kernels.fleet import LINK_WIDTH

        self.fleet = fleet
        t = fleet.sc.transfer
        self.every = t.every
        messages = fleet.chunk_epochs * fleet.sc.output_every // t.every
        fleet.output.link = wp.empty(
            (max(1, messages), LINK_WIDTH, fleet.ships), dtype=wp.float64, device=fleet.device
        )
        self.slaves = []
        row = row0
        for s in range(len(t.slaves)):
            slave = Slave(fleet, s, row)
            self.slaves.append(slave)
            row += slave.rows
        self.channels = row - row0
        self.start_messages = None

    def start(self) -> None:
        """t = 0, after the master's start: the start message (row 0 of the link buffer) from the
        master's solution, then each slave from it."""
        wp = warp()
        from fleetins.kernels.transfer import start_message, transfer_init

        f = self.fleet
        wp.launch(
            start_message,
            dim=f.ships,
            device=f.device,
            inputs=[f.config, f.state.nav, f.state.truth, f.output.link],
        )
        if f.record_ships:
            local = [s - f.ship0 for s in f.record_ships]
            self.start_messages = f.output.link.numpy()[0][:LINK_SENT, local].T.copy()
        for s in self.slaves:
            wp.launch(
                transfer_init,
                dim=f.ships,
                device=f.device,
                inputs=[
                    s.motion,
                    s.world,
                    s.model,
                    s.arrays,
                    f.output.link,
                    int(s.full),
                    f.output.epochs,
                    s.row0,
                ],
            )

    def advance(self, step0: int, n_steps: int) -> None:
        """The updates [step0, step0 + n_steps) the master has just run (its link messages of them
        are in fleet.output.link from row 0)."""
        wp = warp()
        f = self.fleet
        for s in self.slaves:
            wp.launch(
                s.kernel,
                dim=f.ships,
                device=f.device,
                inputs=[
                    s.motion,
                    s.world,
                    s.model,
                    f.config,
                    s.arrays,
                    f.output.link,
                    step0,
                    n_steps,
                    f.output.epochs,
                    s.row0,
                    f.output.record_slot,
                    s.record,
                ],
                block_dim=f.block_dim,
            )

    def records(self, n_steps: int):
        """What the last launch recorded, per recorded ship k (the fleet's record rows): the link
        messages [message, 13] and per slave (name, increments [2 n_steps, 12], flexure [n_steps,
        6]). Copies: the next launch reuses the buffers."""
        f = self.fleet
        local = [s - f.ship0 for s in f.record_ships]
        link = f.output.link.numpy()[: n_steps // self.every][:, :LINK_SENT, local]
        per_slave = [
            (s.spec.name, s.record.inc.numpy().copy(), s.record.flex.numpy().copy())
            for s in self.slaves
        ]
        out = []
        for k in range(len(local)):
            out.append(
                (
                    link[:, :, k].copy(),
                    [
                        (name, inc[k, : 2 * n_steps], flex[k, :n_steps])
                        for name, inc, flex in per_slave
                    ],
                )
            )
        return out


def replay_transfer(sc, slave_name: str, link: np.ndarray, dtheta: np.ndarray, dv: np.ndarray):
    """The transfer-alignment filter of `sc`'s slave `slave_name` on recorded or exported data,
    without a truth: link [ship, message, 13] (message 0 the start message, then one every
    transfer.rate interval; columns of kernels/fleet.py LINK_*), the slave's measured increments
    dtheta, dv [ship, sub-sample, 3]. Returns {channel: (ship, epoch)} of the filter's estimate
    and sigma channels (engine/physics/channels.py TRANSFER_CHANNELS) at every output epoch of the
    data, epoch 0 the start."""
    wp = warp()
    from fleetins.kernels.estimator import N_ENTRIES, FilterArrays, FilterState
    from fleetins.kernels.fleet import LINK_WIDTH
    from fleetins.kernels.transfer import TransferReplayInput, transfer_replay_kernel

    if sc.transfer is None:
        raise RunError(f"{sc.path}: no [transfer] table: nothing to replay")
    names = [s.name for s in sc.transfer.slaves]
    if slave_name not in names:
        raise RunError(f"{sc.path}: no slave {slave_name!r} (slaves: {', '.join(names)})")
    spec = sc.transfer.slaves[names.index(slave_name)]
    link = np.ascontiguousarray(link, dtype=np.float64)
    dtheta = np.ascontiguousarray(dtheta, dtype=np.float64)
    dv = np.ascontiguousarray(dv, dtype=np.float64)
    ships, samples = dtheta.shape[:2]
    if dv.shape != dtheta.shape or dtheta.shape[2:] != (3,) or samples % 2:
        raise RunError("replay: dtheta and dv must be [ship, sub-sample, 3] with whole updates")
    steps = samples // 2
    every = sc.transfer.every
    if link.shape != (ships, steps // every + 1, LINK_SENT):
        raise RunError(
            f"replay: link must be [ship, {steps // every + 1}, 13] for {steps} updates (the start "
            f"message and one every {every} updates), got {list(link.shape)}"
        )
    model = build_transfer_model(sc, spec)
    epochs = steps // sc.output_every + 1
    chans = transfer_channels(spec.flexure_states, sc.transfer.master_states)
    with wp.ScopedDevice("cpu"):
        inp = TransferReplayInput()
        full = np.zeros((ships, link.shape[1], LINK_WIDTH))  # the unsent truth columns: 0
        full[:, :, :LINK_SENT] = link
        inp.link = wp.array(np.ascontiguousarray(full.transpose(1, 2, 0)), dtype=wp.float64)
        inp.dtheta = wp.array(dtheta, dtype=wp.float64)
        inp.dv = wp.array(dv, dtype=wp.float64)
        farr = FilterArrays()
        farr.state = wp.zeros(1, dtype=FilterState)
        farr.cov = wp.zeros((N_ENTRIES, ships), dtype=wp.float64)
        farr.work_a = wp.zeros((N_ENTRIES, ships), dtype=wp.float64)
        farr.work_b = wp.zeros((N_ENTRIES, ships), dtype=wp.float64)
        out = wp.array(np.full((len(chans), epochs, ships), np.nan), dtype=wp.float64)
        kernel = transfer_replay_kernel(Algorithm.from_label(sc.algorithm))
        wp.launch(
            kernel,
            dim=ships,
            inputs=[
                model,
                wp.vec3d(*spec.lever_arm),
                inp,
                steps,
                sc.dt,
                sc.output_every,
                farr,
                out,
            ],
        )
        buf = out.numpy()
    return {
        f"{c.group}/{c.name}": buf[TRANSFER_ROWS[f"{c.group}/{c.name}"]].T
        for c in chans
        if c.group in ("estimate", "sigma")
    }
