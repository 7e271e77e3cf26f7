"""Per-core rate of the aided fleet kernel (15-state filter, 10 Hz propagation, 1 Hz GNSS) against
the free-inertial kernel on the same scenario (scenarios/cruise-gnss-aided.toml by default, per-ship
truth), kernel only, one thread.

    WARP_CACHE_PATH=... python benchmarks/aided_rate.py [--ships 64] [--seconds 20] [--device cpu]
        [--scenario scenarios/cruise-gnss-mast.toml] [--scale-factor-states accel,gyro]

Prints ship-updates per second of both and their ratio. The free-inertial run is the same scenario
with its [initial_error], [[aiding]] and [filter] tables removed (the kernels any scenario without
them runs). `--scale-factor-states` sets the filter's filter.scale_factor_states (their sigmas: the
scenario's, else 100 ppm; "log" only on a scenario with a log or DVL)."""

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
    ap.add_argument(
        "--scenario",
        default=os.path.join(
            os.path.dirname(__file__), "..", "scenarios", "cruise-gnss-aided.toml"
        ),
    )
    ap.add_argument("--scale-factor-states", default=None, help="comma-separated: gyro, accel, log")
    args = ap.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from fleetins.engine.devices import warp
    from fleetins.engine.fleet import Fleet
    from fleetins.engine.scenario import load_scenario

    wp = warp()
    aided = load_scenario(args.scenario, ships=args.ships, duration=max(args.seconds, 3600.0))
    if args.scale_factor_states is not None:
        chosen = tuple(
            s for s in ("gyro", "accel", "log") if s in args.scale_factor_states.split(",")
        )
        f = aided.filter
        sigma = lambda v: v if all(x > 0 for x in v) else (1e-4,) * 3  # noqa: E731
        aided = dataclasses.replace(
            aided,
            filter=dataclasses.replace(
                f,
                scale_factor_states=chosen,
                gyro_scale_factor_sigma=sigma(f.gyro_scale_factor_sigma),
                accel_scale_factor_sigma=sigma(f.accel_scale_factor_sigma),
            ),
        )
        print(f"filter states: {aided.filter.n_states} ({', '.join(chosen) or 'no scale factors'})")
    free = dataclasses.replace(aided, initial_error=None, aiding=(), filter=None)
    steps = int(round(args.seconds / aided.dt))
    rates = {}
    for label, sc in (("free-inertial", free), ("aided", aided)):
        fleet = Fleet(
            sc, 0, sc.ships, args.device, truth="per-ship", chunk_epochs=int(args.seconds) + 1
        )
        fleet.start()
        fleet.advance(0, sc.output_every)  # compile and warm up
        wp.synchronize_device(args.device)
        saved = fleet.checkpoint()
        best = float("inf")
        for _ in range(args.repeat):
            fleet.restore(saved)
            t0 = time.perf_counter()
            fleet.advance(sc.output_every, steps)
            wp.synchronize_device(args.device)
            best = min(best, time.perf_counter() - t0)
        rates[label] = sc.ships * steps / best
        print(
            f"{label:>14}: {rates[label]:.4g} ship-updates/s ({sc.ships} ships x {steps} updates "
            f"in {best:.3f} s)"
        )
    print(f"aided / free-inertial: {rates['aided'] / rates['free-inertial']:.3f}")


if __name__ == "__main__":
    main()
