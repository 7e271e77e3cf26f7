"""A short launch of each fleet kernel on cuda:0 for Nsight Compute:

    ncu --kernel-name regex:fleet_advance --metrics
    sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active,\
launch__registers_per_thread,sm__warps_active.avg.pct_of_peak_sustained_active python3
benchmarks/ncu_target.py """

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, kernel_rate  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402

sc = load_scenario(ROOT / "scenarios/seed-paper.toml", ships=8, duration=20)
for shared in (False, True):
    print(
        "shared" if shared else "per-ship",
        kernel_rate(sc, "cuda:0", 131072, 500, repeats=0, shared=shared),
    )
