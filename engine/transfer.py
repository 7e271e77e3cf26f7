"""The slaves of one Fleet (transfer alignment, kernels/transfer.py): built with the Fleet, started
after its master and advanced after each master launch, reading the link messages the master wrote
in that launch and writing their rows of the same epoch buffer."""

from __future__ import annotations

from .build.transfer import build_slave, build_transfer_model, slave_arrays, slave_motion
from .build.motion import motion_kind
from .devices import load_kernel, warp
from .physics.channels import transfer_channels
from .physics.choices import Algorithm
from .physics.draws import ship_ids


class Slave:
    """One slave of every ship of the fleet: its models, carried state, kernel and buffer rows."""

    def __init__(self, fleet, s: int, row0: int):
        from fleetins.kernels.transfer import TransferVariant, transfer_kernel_of

        sc = fleet.sc
        spec = sc.transfer.slaves[s]
        self.spec, self.row0 = spec, int(row0)
        ids = ship_ids(fleet.ship0, fleet.ship1)
        self.world, self.scenario, self.sensors, self.full = build_slave(
            sc, spec, s, ids, fleet.device
        )
        self.motion = slave_motion(self.scenario, fleet.dispersion, fleet.device)
        self.model = build_transfer_model(sc, spec)
        self.arrays = slave_arrays(fleet.ships, self.full, fleet.device)
        self.kernel = transfer_kernel_of(
            TransferVariant(
                motion_kind(self.scenario), self.full, Algorithm.from_label(sc.algorithm)
            )
        )
        load_kernel(self.kernel, fleet.device)
        self.rows = len(transfer_channels(spec.flexure_states))


class Slaves:
    def __init__(self, fleet, row0: int):
        wp = warp()
        from fleetins.kernels.fleet import LINK_WIDTH

        self.fleet = fleet
        t = fleet.sc.transfer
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

    def start(self) -> None:
        """t = 0, after the master's start (its solution and truth at t = 0 start the slaves)."""
        wp = warp()
        from fleetins.kernels.transfer import transfer_init

        f = self.fleet
        for s in self.slaves:
            wp.launch(
                transfer_init,
                dim=f.ships,
                device=f.device,
                inputs=[
                    s.motion,
                    s.world,
                    s.model,
                    f.config,
                    s.arrays,
                    f.state.nav,
                    f.state.truth,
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
                ],
                block_dim=f.block_dim,
            )
