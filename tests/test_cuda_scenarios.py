"""Every shipped scenario on CUDA against the CPU: the same store layout and the same numbers to
rounding level.

tests/test_engine.py explains why CPU and CUDA are not bit-identical (host libm against CUDA's
libdevice, FMA contraction; integer Philox words identical) and checks the cruise scenario channel
by channel. Here each shipped scenario runs a short stretch on both devices: the sea state's spline
truth, manoeuvres and tracks, the lever arm, sweeps, the datasheet sensor model, and the aided
kernels with their Kalman filter. The aided scenarios are cut to 60 s by moving their outage and
alignment phase inside it (the text edits are listed in `SHORTENED`). Skipped without CUDA."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import zarr

from fleetins.engine.runner import run_fleet
from fleetins.engine.scenario import load_scenario, parse_scenario

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"
DURATION = 60
SHIPS = 3

# scenario -> (pattern, replacement) edits that fit its timed events into DURATION
SHORTENED = {
    "cruise-gnss-aided.toml": [
        (
            r'outage = \[ \{ start = "2400 s", duration = "300 s" \} \]',
            'outage = [ { start = "30 s", duration = "15 s" } ]',
        )
    ],
    "cruise-dvl-aided.toml": [
        (
            r'outage = \[ \{ start = "1200 s", duration = "1200 s" \} \]',
            'outage = [ { start = "20 s", duration = "30 s" } ]',
        )
    ],
    "cruise-log-damped.toml": [
        (
            r'horizontal_off = \[ \{ start = "1800 s", duration = "180 s" \} \]',
            'horizontal_off = [ { start = "20 s", duration = "20 s" } ]',
        )
    ],
    "moored-alignment.toml": [
        (r'(\[alignment\]\nduration = )"900 s"\ncoarse = "60 s"', r'\1"40 s"\ncoarse = "10 s"')
    ],
}

# Bound on |cpu - cuda| per store group and channel kind after DURATION s; each well above the
# measured difference (printed with -s) and far below any physical signal. Filter channels
# (estimate, sigma, NEES) are relative.
ABS_TOLERANCE = {"pos": 1e-6, "vel": 1e-8, "att": 1e-11}
REL_TOLERANCE = 1e-6


def scenario(name: str):
    path = SCENARIOS / name
    if name not in SHORTENED:
        return load_scenario(path, ships=SHIPS, duration=DURATION)
    text = path.read_text()
    for pattern, replacement in SHORTENED[name]:
        text, n = re.subn(pattern, replacement, text)
        assert n == 1, f"{name}: the edit {pattern!r} no longer matches the shipped file"
    return parse_scenario(text, path, ships=SHIPS, duration=DURATION)


def stored_arrays(run_dir: Path) -> dict[str, np.ndarray]:
    root = zarr.open_group(run_dir / "data.zarr", mode="r")
    return {
        name: np.asarray(a[...])
        for name, a in root.members(max_depth=None)
        if isinstance(a, zarr.Array)
    }


def kind(name: str) -> str:
    group, _, ch = name.partition("/")
    if group == "transfer":  # transfer/<slave>/<group>/<channel>, the link, recorded data
        parts = name.split("/")
        group, ch = (parts[2], parts[3]) if len(parts) == 4 else ("", parts[-1])
    if group in ("estimate", "sigma", "consistency"):
        return "rel"
    if ch in ("pos_n", "pos_e", "pos_d", "h", "horiz", "lat", "lon") or ch.startswith("pos"):
        return "pos"
    if ch.startswith("vel") or ch in ("speed",):
        return "vel"
    return "att"


@pytest.mark.parametrize("name", sorted(p.name for p in SCENARIOS.glob("*.toml")))
def test_shipped_scenario_on_cuda_matches_cpu(name, cuda_device, tmp_path):
    sc = scenario(name)
    cpu = stored_arrays(run_fleet(sc, tmp_path / "cpu", device="cpu", progress=False))
    gpu = stored_arrays(run_fleet(sc, tmp_path / "gpu", device=cuda_device, progress=False))
    assert sorted(cpu) == sorted(gpu)
    worst = {}
    for key in sorted(cpu):
        a, b = cpu[key], gpu[key]
        assert a.shape == b.shape and a.dtype == b.dtype, key
        if not np.issubdtype(a.dtype, np.floating):
            assert np.array_equal(a, b), key
            continue
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), f"{key}: NaN/inf differ"
        if key.startswith("sensors/") or key in ("t",):
            assert np.array_equal(a, b), f"{key}: host-drawn values differ"
            continue
        fin = np.isfinite(a)
        diff = np.abs(a[fin] - b[fin])
        if diff.size == 0:
            continue
        k = kind(key)
        if key.split("/")[-1] in ("roll", "pitch", "heading", "lon"):
            diff = np.minimum(diff, 2 * np.pi - diff)
        if key.split("/")[-1] in ("lat", "lon"):
            diff = diff * 6.4e6  # rad -> m, a tolerance-sized Earth radius
        if k == "rel":
            scale = np.maximum(np.abs(a[fin]), np.abs(b[fin]))
            rel = diff / np.where(scale > 0, scale, 1.0)
            worst[key] = float(rel.max())
            assert rel.max() <= REL_TOLERANCE, f"{key}: CPU/CUDA differ by {rel.max():.3g} relative"
        else:
            worst[key] = float(diff.max())
            assert diff.max() <= ABS_TOLERANCE[k], f"{key}: CPU/CUDA differ by {diff.max():.3g}"
    top = sorted(worst.items(), key=lambda kv: -kv[1])[:5]
    print(
        f"{name}: largest |cpu - cuda| after {DURATION} s:",
        ", ".join(f"{k} {v:.2g}" for k, v in top),
    )
