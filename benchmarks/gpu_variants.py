"""Register-cap / block-size variants of the two fleet kernels on one GPU, kernel only (no transfers, no store).

    python benchmarks/gpu_variants.py [--ships 131072] [--steps 2000]

Each variant recompiles the unchanged kernel body with a CUDA register cap (``cuda_max_registers``, i.e.
``__maxnreg__``) and is launched at several block sizes; the rate is ship-steps/s, median of 3 launches after a
warm-up. Prints one JSON line per (kernel, cap, block).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, fleet_setup, median_rate  # noqa: E402
from fleetins.engine import runner  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402


def variant(kernel, cap):
    import warp as wp

    if cap is None:
        return kernel
    return wp.kernel(kernel.func, module="unique", name=f"{kernel.key}_r{cap}", cuda_max_registers=cap)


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
    wp = runner.warp()
    from fleetins.kernels.fleet import fleet_advance, fleet_advance_shared
    from variant_kernels import fleet_advance_shared_reload

    caps = lambda s: [None if c == "none" else int(c) for c in s.split(",") if c]  # noqa: E731
    blocks = [int(b) for b in a.blocks.split(",")]
    sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=a.ships, duration=20)
    ships, steps, device = a.ships, a.steps, a.device
    f = fleet_setup(sc, device, ships, steps)
    with wp.ScopedDevice(device):
        ts0, ns0 = wp.clone(f.ts), wp.clone(f.ns)
        adv = runner.SharedAdvance(f.sc, f.imu, f.cfg, f.ns, device, steps, steps // f.sc.output_every)
        adv(0, steps, f.out, f.rs, f.rb)

        def reset():
            """Every launch from the same initial state, so that every variant computes the same numbers."""
            wp.copy(f.ns, ns0)
            wp.copy(f.ts, ts0)

        def launch(kernel, shared, imu, block):
            if shared:
                inputs = [imu, f.cfg, f.ns, 0, steps, adv.steps_dev, adv.epochs_dev, f.out, f.rs, f.rb]
            else:
                inputs = [f.motion, imu, f.cfg, f.ts, f.ns, 0, steps, f.out, f.rs, f.rb]
            wp.launch(kernel, dim=ships, block_dim=block, inputs=inputs)

        # cost split of the default shared kernel: without white noise (no Philox, no Box-Muller)
        quiet = runner.build_imu(f.sc, runner.draw_sensors(f.sc, f.ids), device)
        quiet.gyro_noise_on = 0
        quiet.accel_noise_on = 0
        for block in (128, 256):
            rate = median_rate(lambda r: launch(fleet_advance_shared, True, quiet, block), ships, steps, 3,
                               reset)
            print(json.dumps({"kernel": "shared", "noise": False, "block": block, "ships": ships, "steps": steps,
                              "ship_steps_per_s": rate}), flush=True)
        reference = {}
        for name, base, cap_list in (("shared", fleet_advance_shared, caps(a.shared_caps)),
                                     ("shared-reload", fleet_advance_shared_reload, caps(a.reload_caps)),
                                     ("per-ship", fleet_advance, caps(a.fused_caps))):
            for cap in cap_list:
                t = time.perf_counter()
                k = variant(base, cap)
                wp.load_module(k.module, device=device)
                compile_s = time.perf_counter() - t
                for block in blocks:
                    rate = median_rate(lambda r: launch(k, name.startswith("shared"), f.imu, block), ships, steps, 3,
                                       reset)
                    result = f.out.numpy()
                    family = name.split("-")[0]
                    same = bool(np.array_equal(result, reference[family])) if family in reference else None
                    reference.setdefault(family, result)
                    print(json.dumps({"kernel": name, "max_registers": cap, "block": block, "ships": ships,
                                      "steps": steps, "compile_s": round(compile_s, 2), "ship_steps_per_s": rate,
                                      "identical_to_first": same}), flush=True)


if __name__ == "__main__":
    main()
