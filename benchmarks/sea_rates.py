"""Single-thread (one core) kernel-only rates of per-ship truth (the fused per-ship kernel, no store): the seed
scenario (three sinusoids, forced per-ship); the same scenario and sensors with its sinusoids replaced by a
32-component sea (sea state 5: 192 sinusoid terms, realised through the knot spline), also with the knot interval
and the component count varied; cruise-moderate-sea (six sinusoids) and cruise-sea-state-5 (the sea with the
navigation-grade preset, i.e. the full sensor model).

    python benchmarks/sea_rates.py [--quick]
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gpu_check import ROOT, kernel_rate  # noqa: E402
from fleetins.engine.scenario import load_scenario, parse_scenario  # noqa: E402

SHIPS, STEPS = 64, 4000


def rate(sc, repeats=3):
    return kernel_rate(sc, "cpu", SHIPS, STEPS, repeats=repeats)


def seed_with_sea(extra: str = ""):
    """seed-paper.toml with its [oscillation] replaced by a sea-state-5 sea (sensors and track unchanged)."""
    text = (ROOT / "scenarios/seed-paper.toml").read_text()
    start, end = text.index("[oscillation]"), text.index("[imu.gyro]")
    text = text[:start] + '[sea]\nsea_state = 5\nrelative_heading = "135 deg"\n' + extra + "\n" + text[end:]
    return parse_scenario(text, "seed-paper-sea-state-5.toml", ships=8, duration=20)


if __name__ == "__main__":
    quick = "--quick" in sys.argv
    cases = [("seed-paper (3 sinusoids), per-ship", load_scenario(ROOT / "scenarios/seed-paper.toml", ships=8,
                                                                    duration=20)),
             ("seed-paper with a sea (32 components)", seed_with_sea()),
             ("cruise-moderate-sea (6 sinusoids)", load_scenario(ROOT / "scenarios/cruise-moderate-sea.toml",
                                                                 ships=8, duration=20)),
             ("cruise-sea-state-5 (sea, 32 components)", load_scenario(ROOT / "scenarios/cruise-sea-state-5.toml",
                                                                       ships=8, duration=20))]
    if not quick:
        cases += [("seed-paper with a sea, knot interval 0.02 s", seed_with_sea('knot_interval = "0.02 s"')),
                  ("seed-paper with a sea, 128 components", seed_with_sea("components = 128"))]
    for name, sc in cases:
        print(f"{name:<44}: {rate(sc):.3g} ship-steps/s (1 thread, {SHIPS} ships)", flush=True)
