"""Register-cap / block-size / constants-reloading variants of the two fleet kernels on one GPU,
kernel only.

    python benchmarks/gpu_variants.py [--ships 131072] [--steps 2000]

Every variant comes from the cached factory `fleetins.kernels.fleet.advance_kernel` (the product
kernel's body recompiled with a CUDA register cap, ``__maxnreg__``, and/or the per-ship constants
reloaded every update) and is launched at several block sizes from the same initial state; the rate
is ship-steps/s, median of 3 launches after a warm-up, and `identical_to_first` says whether it
computed the same bits as the first variant of its family. Prints one JSON line per (kernel, cap,
block)."""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, median_rate, started_fleet  # noqa: E402
from fleetins.engine.devices import warp  # noqa: E402
from fleetins.engine.build.imu import build_imu  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", type=int, default=131072)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--shared-caps", default="none,168,128,96")
    ap.add_argument("--fused-caps", default="none,128")
    ap.add_argument("--reload-caps", default="none,128")
    ap.add_argument("--blocks", default="64,128,256")
    ap.add_argument("--device", default="cuda:0")
    a = ap.parse_args()
    wp = warp()
    from fleetins.kernels.fleet import advance_kernel

    caps = lambda s: [None if c == "none" else int(c) for c in s.split(",") if c]  # noqa: E731
    blocks = [int(b) for b in a.blocks.split(",")]
    sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=a.ships, duration=20)
    ships, steps, device = a.ships, a.steps, a.device
    fleets = {shared: started_fleet(sc, device, ships, steps, shared) for shared in (False, True)}
    truth = fleets[True].shared.fill(0, steps)
    saved = {shared: f.checkpoint() for shared, f in fleets.items()}

    def launch(kernel, shared, block, imu=None):
        f = fleets[shared]
        inputs = f.launch_inputs(0, steps, truth if shared else None)
        inputs[1] = imu or f.imu
        wp.launch(kernel, dim=ships, block_dim=block, inputs=inputs, device=device)

    # cost split of the default shared kernel: without white noise (no Philox, no Box-Muller)
    quiet = build_imu(fleets[True].sc, fleets[True].sensors, device)
    quiet.gyro_noise_on = 0
    quiet.accel_noise_on = 0
    for block in (128, 256):
        rate = median_rate(
            lambda r: launch(advance_kernel(True), True, block, quiet),
            ships,
            steps,
            3,
            lambda: fleets[True].restore(saved[True]),
        )
        print(
            json.dumps(
                {
                    "kernel": "shared",
                    "noise": False,
                    "block": block,
                    "ships": ships,
                    "steps": steps,
                    "ship_steps_per_s": rate,
                }
            ),
            flush=True,
        )
    reference = {}
    for name, shared, reload, cap_list in (
        ("shared", True, False, caps(a.shared_caps)),
        ("shared-reload", True, True, caps(a.reload_caps)),
        ("per-ship", False, False, caps(a.fused_caps)),
    ):
        for cap in cap_list:
            t = time.perf_counter()
            k = advance_kernel(
                shared,
                reload_constants=reload,
                max_registers=cap,
                motion=fleets[shared].motion_kind,
            )
            wp.load_module(k.module, device=device)
            compile_s = time.perf_counter() - t
            for block in blocks:
                rate = median_rate(
                    lambda r: launch(k, shared, block),
                    ships,
                    steps,
                    3,
                    lambda: fleets[shared].restore(saved[shared]),
                )
                result = fleets[shared].output.epochs.numpy()
                family = "shared" if shared else "per-ship"
                same = (
                    bool(np.array_equal(result, reference[family])) if family in reference else None
                )
                reference.setdefault(family, result)
                print(
                    json.dumps(
                        {
                            "kernel": name,
                            "max_registers": cap,
                            "block": block,
                            "ships": ships,
                            "steps": steps,
                            "compile_s": round(compile_s, 2),
                            "ship_steps_per_s": rate,
                            "identical_to_first": same,
                        }
                    ),
                    flush=True,
                )


if __name__ == "__main__":
    main()
