"""sha256 (first 16 hex digits) of every stored array of whole runs of the aided and damped
scenarios, 2 ships: the before/after check for changes that touch the aided kernels (store_digest.py
covers the free-inertial scenarios). Each array is hashed as the Python API reads it and as the Zarr
store holds it.

    python benchmarks/aided_digest.py > before.txt   # ... change ... python
                                                     benchmarks/aided_digest.py | diff before.txt -
"""

import hashlib
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from fleetins.engine.runner import run_fleet  # noqa: E402
from fleetins.engine.scenario import load_scenario  # noqa: E402
from store_digest import zarr_arrays  # noqa: E402
from test_engine import store_arrays  # noqa: E402

AIDED = (
    "cruise-gnss-aided.toml",
    "cruise-dvl-aided.toml",
    "moored-alignment.toml",
    "cruise-log-damped.toml",
    "cruise-gnss-mast.toml",
)


def short(a) -> str:
    return hashlib.sha256(a.tobytes()).hexdigest()[:16]


if __name__ == "__main__":
    for name in AIDED:
        sc = load_scenario(ROOT / "scenarios" / name, ships=2)
        with tempfile.TemporaryDirectory() as tmp:
            run_dir = run_fleet(sc, Path(tmp) / "r", device="cpu", progress=False)
            for key, value in sorted(store_arrays(run_dir).items()):
                print(name, key, short(value))
            for key, value in zarr_arrays(Path(run_dir) / "data.zarr"):
                print(name, f"zarr:{key}", short(value))
