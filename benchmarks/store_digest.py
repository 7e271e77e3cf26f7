"""sha256 of every stored array of short runs of every shipped scenario: the before/after check that
a change leaves stored results bit-identical.

    python benchmarks/store_digest.py > before.txt   # ... change ... python
                                                     benchmarks/store_digest.py | diff before.txt -

Each case hashes the arrays as the Python API reads them (`store_arrays`) and, independently of that
API, every array of the Zarr store walked group by group, so a restructuring of the reader cannot
hide a change. `--only NAME` (repeatable) restricts the cases to scenarios whose file name contains
NAME."""

import argparse
import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np
import zarr

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fleetins.engine.runner import run_fleet  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402
from test_engine import store_arrays  # noqa: E402

CASES = (  # scenario, ships, duration (s), recorded ships, truth mode
    ("seed-paper.toml", 2, 60, (0, 1), "auto"),
    ("seed-paper.toml", 2, 20, (1,), "per-ship"),
    ("seed-paper-eq4-literal.toml", 2, 20, (0,), "auto"),
    ("cruise-moderate-sea.toml", 4, 30, (0, 3), "auto"),
    ("cruise-sea-state-5.toml", 3, 20, (2,), "auto"),
    ("cruise-tactical-mems.toml", 3, 20, (1,), "auto"),
    ("moored.toml", 4, 30, (1,), "auto"),
    ("sweep-gyro-grade.toml", 6, 20, (0, 5), "auto"),
    ("zigzag-manoeuvre.toml", 2, 120, (), "auto"),
    ("logged-voyage.toml", 2, 60, (0,), "auto"),
)


def zarr_arrays(store: Path):
    """(path, array) of every array under a Zarr group, depth first in sorted order."""
    root = zarr.open_group(store, mode="r", use_consolidated=False)

    def walk(group, prefix):
        for name in sorted(k for k, _ in group.arrays()):
            yield f"{prefix}{name}", np.asarray(group[name][...])
        for name in sorted(k for k, _ in group.groups()):
            yield from walk(group[name], f"{prefix}{name}/")

    yield from walk(root, "")


def digest(a) -> str:
    a = np.ascontiguousarray(a)
    return f"{a.dtype} {a.shape} {hashlib.sha256(a.tobytes()).hexdigest()}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[])
    args = ap.parse_args()
    n = 0
    for name, ships, duration, record, truth in CASES:
        if args.only and not any(o in name for o in args.only):
            continue
        sc = load_scenario(ROOT / "scenarios" / name, ships=ships, duration=duration)
        tag = f"{name}[{truth}]"
        with tempfile.TemporaryDirectory() as tmp:
            run_dir = run_fleet(
                sc, Path(tmp) / "run", device="cpu", record_imu=record, progress=False, truth=truth
            )
            arrays = store_arrays(run_dir)
            for key in sorted(arrays):
                print(f"{tag} api:{key} {digest(arrays[key])}")
                n += 1
            for key, a in zarr_arrays(Path(run_dir) / "data.zarr"):
                print(f"{tag} zarr:{key} {digest(a)}")
                n += 1
    print(f"{n} arrays", file=sys.stderr)


if __name__ == "__main__":
    main()
