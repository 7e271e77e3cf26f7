"""Single-thread CPU cost of the mean motions (issue #14, manoeuvres and tracks): one trajectory
truth update (`truth_chunk`, ns per 2 ms update: two sub-intervals of Lobatto truth) and the fused
per-ship kernel (ship-steps/s, 64 ships, noise on), for a scenario of each kind: the step segments
of cruise-moderate-sea (STEP), the smooth zig-zag (SMOOTH), the logged voyage without and with its
lever arm (TRACK). Timed by the process's CPU time (the CPU launches run in this thread), so that
other jobs on a shared machine inflate it far less than the wall clock; `--repeats` interleaved
rounds, printed: the median and the range.

    python benchmarks/motion_rates.py [--repeats 7]
"""

import argparse
import re
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, started_fleet  # noqa: E402
from fleetins.engine.devices import warp  # noqa: E402
from fleetins.engine.fleet import SharedTruthSource  # noqa: E402
from fleetins.engine.scenario import load_scenario, parse_scenario  # noqa: E402


def scenarios():
    out = {
        "step (cruise-moderate-sea)": load_scenario(
            ROOT / "scenarios/cruise-moderate-sea.toml", duration=20
        )
    }
    if (ROOT / "scenarios/zigzag-manoeuvre.toml").exists():
        voyage = ROOT / "scenarios/logged-voyage.toml"
        out["smooth (zigzag-manoeuvre)"] = load_scenario(
            ROOT / "scenarios/zigzag-manoeuvre.toml", duration=20
        )
        no_lever = re.sub(r"^lever_arm = .*$", "", voyage.read_text(), flags=re.M)
        out["track (logged-voyage, no lever arm)"] = parse_scenario(
            no_lever, str(voyage), duration=20
        )
        out["track + lever arm (logged-voyage)"] = load_scenario(voyage, duration=20)
    return out


def cpu_seconds(fn):
    t = time.process_time()
    fn()
    return time.process_time() - t


def truth_ns(sc, steps=10000):
    source = SharedTruthSource(sc, "cpu", steps, steps // sc.output_every)
    source.fill(0, 100)
    return cpu_seconds(lambda: source.fill(100, steps)) / steps * 1e9


def fused_rate(sc, ships=64, steps=2000):
    fleet = started_fleet(sc, "cpu", ships, steps)
    fleet.advance(0, 10)
    warp().synchronize()
    return ships * steps / cpu_seconds(lambda: (fleet.advance(10, steps), warp().synchronize()))


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    cases = scenarios()
    results = {name: ([], []) for name in cases}
    for _ in range(args.repeats):
        for name, sc in cases.items():
            results[name][0].append(truth_ns(sc))
            results[name][1].append(fused_rate(sc))
    for name, (ns, rate) in results.items():
        print(
            f"{name:<38} truth_chunk {statistics.median(ns):5.0f} ns/update "
            f"({min(ns):.0f}-{max(ns):.0f});  "
            f"fused per-ship {statistics.median(rate):.3g} ship-steps/s "
            f"({min(rate):.3g}-{max(rate):.3g})"
        )
