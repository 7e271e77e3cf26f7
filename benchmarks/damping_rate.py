"""Per-core rate of the damped fleet kernel (kernels/damping.py: log Schuler damping, depth vertical
damping at 1 Hz) against the free-inertial kernel on the same scenario
(scenarios/cruise-log-damped.toml, per-ship truth), kernel only, one thread.

    WARP_CACHE_PATH=... python benchmarks/damping_rate.py [--ships 64] [--seconds 20] [--device cpu]

Prints ship-updates per second of both and their ratio for `--rounds` rounds in alternation (free,
damped, free, damped, ...; each the best of `--repeat` launches), then the median ratio: on a shared
machine the load changes between rounds, and the median of back-to-back pairs is the figure of
merit. The free-inertial run is the same scenario with its [[aiding]] and [damping] tables removed
(the kernel any scenario without them runs, per-ship truth)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", type=int, default=64)
    ap.add_argument(
        "--seconds", type=float, default=20.0, help="simulated seconds per timed launch"
    )
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from fleetins.engine.devices import warp
    from fleetins.engine.fleet import Fleet
    from fleetins.engine.scenario import load_scenario

    wp = warp()
    path = os.path.join(os.path.dirname(__file__), "..", "scenarios", "cruise-log-damped.toml")
    damped = load_scenario(path, ships=args.ships, duration=max(args.seconds, 2000.0))
    free = dataclasses.replace(damped, aiding=(), damping=None)
    steps = int(round(args.seconds / damped.dt))
    fleets = {}
    for label, sc in (("free-inertial", free), ("damped", damped)):
        fleet = Fleet(
            sc, 0, sc.ships, args.device, truth="per-ship", chunk_epochs=int(args.seconds) + 1
        )
        fleet.start()
        fleet.advance(0, sc.output_every)  # compile and warm up
        wp.synchronize_device(args.device)
        fleets[label] = (sc, fleet, fleet.checkpoint())
    ratios = []
    for round_ in range(args.rounds):
        rates = {}
        for label, (sc, fleet, saved) in fleets.items():
            best = float("inf")
            for _ in range(args.repeat):
                fleet.restore(saved)
                t0 = time.perf_counter()
                fleet.advance(sc.output_every, steps)
                wp.synchronize_device(args.device)
                best = min(best, time.perf_counter() - t0)
            rates[label] = sc.ships * steps / best
            print(
                f"round {round_ + 1} {label:>14}: {rates[label]:.4g} ship-updates/s ({sc.ships} "
                f"ships x {steps} "
                f"updates in {best:.3f} s)"
            )
        ratios.append(rates["damped"] / rates["free-inertial"])
        print(f"round {round_ + 1} damped / free-inertial: {ratios[-1]:.3f}")
    print(
        f"median damped / free-inertial over {len(ratios)} rounds: "
        f"{sorted(ratios)[len(ratios) // 2]:.3f}"
    )


if __name__ == "__main__":
    main()
