"""Single-thread kernel-only costs on the CPU: fused per-ship kernel, shared-truth per-ship kernel,
and one trajectory truth update (`truth_chunk`). Seed scenario with noise; then the same kernels
with the full sensor model (every term of kernels/imu.py on: the tactical preset plus random walks,
asymmetry and quantization).

    python benchmarks/cpu_kernel_rates.py
"""

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, kernel_rate  # noqa: E402
from fleetins.engine.fleet import SharedTruthSource  # noqa: E402
from fleetins.engine.scenario import load_scenario, parse_scenario  # noqa: E402

EVERY_TERM = {
    "[imu.gyro]": '[imu]\ngrade = "tactical"\n[imu.gyro]\nrandom_walk = "0.01 deg/h/sqrt(h)"\n'
    'scale_factor_asymmetry_sigma = "100 ppm"\nresolution = "0.1 urad"',
    "[imu.accel]": '[imu.accel]\nrandom_walk = "1 ug/sqrt(h)"\nscale_factor_asymmetry_sigma = '
    '"100 ppm"\n'
    'resolution = "0.01 mm/s"',
}


def truth_ns_per_update(sc, steps=20000):
    source = SharedTruthSource(sc, "cpu", steps, steps // sc.output_every)
    source.fill(0, 100)
    t = time.perf_counter()
    source.fill(100, steps)
    return (time.perf_counter() - t) / steps * 1e9


if __name__ == "__main__":
    sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=8, duration=20)
    print(
        f"fused per-ship kernel : {kernel_rate(sc, 'cpu', 64, 4000, repeats=3):.3g} ship-steps/s "
        "(1 thread)"
    )
    print(
        f"shared-truth kernel   : {kernel_rate(sc, 'cpu', 64, 4000, repeats=3, shared=True):.3g} "
        "ship-steps/s"
    )
    print(f"truth_chunk           : {truth_ns_per_update(sc):.0f} ns per update")
    text = (ROOT / "scenarios/seed-paper.toml").read_text()
    for table, replacement in EVERY_TERM.items():
        text = text.replace(table, replacement)
    full = parse_scenario(text, "seed-paper-every-term.toml", ships=8, duration=20)
    print(
        f"full sensor model, fused : {kernel_rate(full, 'cpu', 64, 4000, repeats=3):.3g} "
        "ship-steps/s"
    )
    print(
        "full sensor model, shared: "
        f"{kernel_rate(full, 'cpu', 64, 4000, repeats=3, shared=True):.3g} ship-steps/s"
    )
