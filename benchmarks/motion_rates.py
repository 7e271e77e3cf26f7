"""Single-thread CPU cost of the mean motions (issue #14, manoeuvres and tracks): one trajectory truth update
(`truth_chunk`, ns per 2 ms update: two sub-intervals of Lobatto truth) and the fused per-ship kernel
(ship-steps/s, 1 thread, noise on), for a scenario of each kind: the step segments of cruise-moderate-sea (STEP),
the smooth zig-zag (SMOOTH), the logged voyage without and with its lever arm (TRACK). `--repeats` interleaved
rounds; printed: the best round (least disturbed by other jobs on a shared machine) and the median.

    python benchmarks/motion_rates.py [--repeats 5]
"""

import argparse
import re
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cpu_kernel_rates import truth_ns_per_update  # noqa: E402
from gpu_check import ROOT, kernel_rate  # noqa: E402
from fleetins.engine.scenario import load_scenario, parse_scenario  # noqa: E402


def scenarios():
    out = {"step (cruise-moderate-sea)": load_scenario(ROOT / "scenarios/cruise-moderate-sea.toml", ships=8,
                                                       duration=20)}
    if (ROOT / "scenarios/zigzag-manoeuvre.toml").exists():
        voyage = ROOT / "scenarios/logged-voyage.toml"
        out["smooth (zigzag-manoeuvre)"] = load_scenario(ROOT / "scenarios/zigzag-manoeuvre.toml", ships=8,
                                                         duration=20)
        no_lever = re.sub(r"^lever_arm = .*$", "", voyage.read_text(), flags=re.M)
        out["track (logged-voyage, no lever arm)"] = parse_scenario(no_lever, str(voyage), ships=8, duration=20)
        out["track + lever arm (logged-voyage)"] = load_scenario(voyage, ships=8, duration=20)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cases = scenarios()
    truth_ns = {name: [] for name in cases}
    fused = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, sc in cases.items():
            truth_ns[name].append(truth_ns_per_update(sc, steps=10000))
            fused[name].append(kernel_rate(sc, "cpu", 64, 2000, repeats=1))
    for name in cases:
        print(f"{name:<38} truth_chunk best {min(truth_ns[name]):5.0f} ns/update (median "
              f"{statistics.median(truth_ns[name]):.0f});  fused per-ship best {max(fused[name]):.3g} ship-steps/s "
              f"(median {statistics.median(fused[name]):.3g})")
