"""Single-thread (one core) kernel-only rates of per-ship truth (the fused per-ship kernel, no
store): the seed scenario (three sinusoids, forced per-ship); the same scenario and sensors with its
sinusoids replaced by a 32-component sea (sea state 5: 192 sinusoid terms, realised through the knot
spline; each ship its own component frequencies and response coefficients, read per ship, and the
default knot interval within 1/8 of the fastest encounter period any ship may draw), also with the
knot interval and the component count varied; cruise-moderate-sea (six
sinusoids) and cruise-sea-state-5 (the sea with the navigation-grade preset, i.e. the full sensor
model). Each rate is the median over repeats of ship-steps per second of thread CPU time
(time.thread_time: a CPU launch runs in the calling thread), which a machine shared with other jobs
disturbs far less than wall time; the wall-time rate is printed beside it.

    python benchmarks/sea_rates.py [--quick]
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, started_fleet  # noqa: E402
from fleetins.engine.scenario import ScenarioError, load_scenario, parse_scenario  # noqa: E402

SHIPS, STEPS = 64, 4000


def rate(sc, repeats=5):
    """(CPU-time rate, wall-time rate) of the fused per-ship kernel, medians over repeats after a
    warm-up."""
    fleet = started_fleet(sc, "cpu", SHIPS, STEPS)
    cpu, wall = [], []
    for r in range(repeats + 1):
        c, w = time.thread_time(), time.perf_counter()
        fleet.advance(r * STEPS, STEPS)
        cpu.append(time.thread_time() - c)
        wall.append(time.perf_counter() - w)
    return SHIPS * STEPS / np.median(cpu[1:]), SHIPS * STEPS / np.median(wall[1:])


def seed_with_sea(extra: str = ""):
    """seed-paper.toml with its [oscillation] replaced by a sea-state-5 sea (sensors and track
    unchanged)."""
    text = (ROOT / "scenarios/seed-paper.toml").read_text()
    start, end = text.index("[oscillation]"), text.index("[imu.gyro]")
    text = (
        text[:start]
        + '[sea]\nsea_state = 5\nrelative_heading = "135 deg"\n'
        + extra
        + "\n"
        + text[end:]
    )
    return parse_scenario(text, "seed-paper-sea-state-5.toml", ships=8, duration=20)


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    cases = [
        (
            "seed-paper (3 sinusoids), per-ship",
            lambda: load_scenario(ROOT / "scenarios/seed-paper.toml", ships=8, duration=20),
        ),
        ("seed-paper with a sea (32 components)", seed_with_sea),
        (
            "cruise-moderate-sea (6 sinusoids)",
            lambda: load_scenario(
                ROOT / "scenarios/cruise-moderate-sea.toml", ships=8, duration=20
            ),
        ),
        (
            "cruise-sea-state-5 (sea, 32 components)",
            lambda: load_scenario(ROOT / "scenarios/cruise-sea-state-5.toml", ships=8, duration=20),
        ),
    ]
    if not quick:
        cases += [
            (
                "seed-paper with a sea, knot interval 0.02 s",
                lambda: seed_with_sea('knot_interval = "0.02 s"'),
            ),
            ("seed-paper with a sea, 128 components", lambda: seed_with_sea("components = 128")),
        ]
    for name, make in cases:
        try:
            sc = make()
        except ScenarioError as err:  # a tree without [sea] (the baseline of a comparison)
            print(f"{name:<44}: n/a ({err})", flush=True)
            continue
        cpu, wall = rate(sc)
        print(
            f"{name:<44}: {cpu:.3g} ship-steps/s per core (CPU time; wall time {wall:.3g}), "
            f"{SHIPS} ships",
            flush=True,
        )
