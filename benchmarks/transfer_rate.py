"""Per-core rate of transfer alignment against the 15-state aided fleet kernel, kernel only, one
thread (a CPU launch is a serial loop: one launch is one core).

    WARP_CACHE_PATH=... python benchmarks/transfer_rate.py [--ships 64] [--seconds 20]
        [--scenario scenarios/carrier-transfer-alignment.toml]
        [--aided scenarios/cruise-gnss-aided.toml]

Times, from the same carried state each repeat (best of --repeat): the transfer scenario's master
kernel with its link stage, its slave kernel (one slave: truth of the deck point, flexure, slave
sensors and INS, the 21-state filter at 10 Hz), and the aided cruise's kernel (15 states, 10 Hz
propagation, 1 Hz GNSS). Prints ship-updates per second: the slave alone, the whole transfer ship
(master + slave, what one ship costs) and the aided kernel, and the ratios."""

from __future__ import annotations

import argparse
import os
import time

ROOT = os.path.join(os.path.dirname(__file__), "..", "scenarios")


def timed(fleet, sc, steps, repeat, wp, device, part):
    """Best wall time of `part` over updates [output_every, output_every + steps) from one saved
    state (the slaves' state is rebuilt by a fresh start each repeat)."""
    best = float("inf")
    for _ in range(repeat):
        fleet.start()
        fleet.advance(0, sc.output_every)
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        part(sc.output_every, steps)
        wp.synchronize_device(device)
        best = min(best, time.perf_counter() - t0)
    return best


def carried(slave) -> tuple:
    """A slave's state carried from one launch to the next."""
    a = slave.arrays
    return (a.truth, a.nav, a.sensor, a.flex, a.est, a.filt.cov)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", type=int, default=64)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--scenario", default=os.path.join(ROOT, "carrier-transfer-alignment.toml"))
    ap.add_argument("--aided", default=os.path.join(ROOT, "cruise-gnss-aided.toml"))
    args = ap.parse_args()
    from fleetins.engine.devices import warp
    from fleetins.engine.fleet import Fleet
    from fleetins.engine.scenario import load_scenario

    wp = warp()
    steps = None
    rates = {}
    for label, path in (("transfer", args.scenario), ("aided", args.aided)):
        sc = load_scenario(path, ships=args.ships, duration=3600.0)
        steps = int(round(args.seconds / sc.dt))
        fleet = Fleet(
            sc, 0, sc.ships, args.device, truth="per-ship", chunk_epochs=int(args.seconds) + 2
        )
        if label == "transfer":
            slaves = fleet.slaves

            def master(s0, n, fleet=fleet):
                saved, fleet.slaves = fleet.slaves, None
                fleet.advance(s0, n)
                fleet.slaves = saved

            t_master = timed(fleet, sc, steps, args.repeat, wp, args.device, master)
            fleet.start()
            fleet.advance(0, sc.output_every)
            master(sc.output_every, steps)  # the link messages of the timed updates
            wp.synchronize_device(args.device)
            best = float("inf")
            for _ in range(args.repeat):
                saved = [[wp.clone(a) for a in carried(s)] for s in slaves.slaves]
                t0 = time.perf_counter()
                slaves.advance(sc.output_every, steps)
                wp.synchronize_device(args.device)
                best = min(best, time.perf_counter() - t0)
                for s, arrays in zip(slaves.slaves, saved):
                    for dst, src in zip(carried(s), arrays):
                        wp.copy(dst, src)
            rates["master with link"] = sc.ships * steps / t_master
            rates["slave"] = sc.ships * steps / best
            rates["transfer ship (master + slave)"] = sc.ships * steps / (t_master + best)
        else:
            t = timed(fleet, sc, steps, args.repeat, wp, args.device, fleet.advance)
            rates["aided (15 states)"] = sc.ships * steps / t
    for label, r in rates.items():
        print(f"{label:>32}: {r:.4g} ship-updates/s ({args.ships} ships x {steps} updates)")
    aided = rates["aided (15 states)"]
    print(f"slave / aided: {rates['slave'] / aided:.3f}")
    print(f"transfer ship / aided: {rates['transfer ship (master + slave)'] / aided:.3f}")


if __name__ == "__main__":
    main()
