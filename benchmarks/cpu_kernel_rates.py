"""Single-thread kernel-only costs on the CPU: fused per-ship kernel, shared-truth per-ship kernel, and one
trajectory truth update (`truth_chunk`). Seed scenario with noise.

    python benchmarks/cpu_kernel_rates.py
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, kernel_rate  # noqa: E402
from fleetins.engine import runner  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402


def truth_ns_per_update(sc, steps=20000):
    wp = runner.warp()
    from fleetins.kernels.fleet import SHARED_EPOCH, SHARED_STEP, fleet_init, truth_chunk
    from fleetins.kernels.strapdown import NavState
    from fleetins.kernels.trajectory import TruthState

    m = runner.build_motion(sc, runner.draw_dispersion(sc, np.arange(1)), "cpu")
    ts = wp.empty(1, dtype=TruthState, device="cpu")
    wp.launch(fleet_init, dim=1, device="cpu", inputs=[m, ts, wp.empty(1, dtype=NavState, device="cpu"),
                                                       wp.empty((30, 1, 1), dtype=wp.float64, device="cpu")])
    so = wp.empty((steps, SHARED_STEP), dtype=wp.float64, device="cpu")
    eo = wp.empty((steps // sc.output_every, SHARED_EPOCH), dtype=wp.float64, device="cpu")
    wp.launch(truth_chunk, dim=1, device="cpu", inputs=[m, ts, 0, 100, sc.output_every, 0.5 * sc.dt, so, eo])
    t = time.perf_counter()
    wp.launch(truth_chunk, dim=1, device="cpu", inputs=[m, ts, 100, steps, sc.output_every, 0.5 * sc.dt, so, eo])
    return (time.perf_counter() - t) / steps * 1e9


if __name__ == "__main__":
    sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=8, duration=20)
    print(f"fused per-ship kernel : {kernel_rate(sc, 'cpu', 64, 4000, repeats=3):.3g} ship-steps/s (1 thread)")
    print(f"shared-truth kernel   : {kernel_rate(sc, 'cpu', 64, 4000, repeats=3, shared=True):.3g} ship-steps/s")
    print(f"truth_chunk           : {truth_ns_per_update(sc):.0f} ns per update")
