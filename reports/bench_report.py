"""Time `generate_report` on a synthetic 10,000-ship x 1,451-epoch run: `python3 -m
fleetins.reports.bench_report`.

The run is written to a temporary directory (about 1.4 GB, removed afterwards). Errors per ship are
a Schuler oscillation plus a linear drift with per-ship random amplitudes, plus white noise; sensor
constants are random. Target: under 30 s on a 2-core machine."""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from fleetins.engine.physics.channels import ERROR_CHANNELS
from fleetins.engine.physics.constants import SCHULER_RATE
from fleetins.engine.store import RunWriter

from .generate import generate_report

SCALE = {"att": 1e-5, "rol": 1e-5, "pit": 1e-5, "hea": 3e-5, "vel": 0.05, "pos": 300.0}
SCENARIO_TEXT = '[scenario]\nname = "bench-10k"\ndescription = "synthetic benchmark run"\n'


def synthetic_meta(ships: int, t: np.ndarray, seed: int) -> dict:
    return {
        "ships": ships,
        "seed": seed,
        "dt": 0.002,
        "duration": float(t[-1]),
        "scenario": {"name": "bench-10k", "description": "synthetic benchmark run"},
        "scenario_text": SCENARIO_TEXT,
        "device": "cpu",
        "algorithm": "two-sample",
        "created": "2026-12-14T12:00:00+00:00",
        "versions": {"fleetins": "bench"},
    }


def synthetic_errors(rng, n: int, t: np.ndarray) -> dict[str, np.ndarray]:
    schuler, drift = 1.0 - np.cos(SCHULER_RATE * t), t / t[-1]
    blocks = {}
    for ch in ERROR_CHANNELS:
        scale = SCALE[ch[:3]]
        a, b = rng.standard_normal((2, n, 1)) * scale
        blocks[ch] = a * schuler + b * drift + 0.01 * scale * rng.standard_normal((n, t.size))
    return blocks


def synthetic_sensors(rng, n: int) -> dict[str, np.ndarray]:
    return {
        "gyro_bias": 1e-8 * rng.standard_normal((n, 3)),
        "gyro_scale": 1e-5 * rng.standard_normal((n, 3)),
        "accel_bias": 1e-4 * rng.standard_normal((n, 3)),
        "accel_scale": 1e-5 * rng.standard_normal((n, 3)),
    }


def build_run(
    run_dir: Path, ships: int, epochs: int, *, seed: int = 1, shard_ships: int = 1000
) -> Path:
    t = np.arange(epochs) * 10.0
    writer = RunWriter.create(
        run_dir, synthetic_meta(ships, t, seed), t=t, shard_ships=shard_ships, epoch_chunk=epochs
    )
    rng = np.random.default_rng(seed)
    for shard, (a, b) in enumerate(writer.shards):
        writer.write_epochs(a, 0, {"error": synthetic_errors(rng, b - a, t)})
        writer.write_sensors(a, synthetic_sensors(rng, b - a))
        writer.mark_done(shard, {})
    writer.finish()
    return run_dir


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ships", type=int, default=10_000)
    parser.add_argument("--epochs", type=int, default=1451)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fleetins-bench-") as tmp:
        start = time.perf_counter()
        run_dir = build_run(Path(tmp) / "run", args.ships, args.epochs)
        print(
            f"built {args.ships} ships x {args.epochs} epochs in "
            f"{time.perf_counter() - start:.1f} s"
        )
        start = time.perf_counter()
        generate_report(run_dir, log=lambda msg: None)
        print(
            f"generate_report: {time.perf_counter() - start:.2f} s "
            "(peak RSS of the process "
            f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
