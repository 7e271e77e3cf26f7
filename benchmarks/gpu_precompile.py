"""Compile every kernel module a device session needs into the kernel cache, several modules at a
time, before any timed stage: the fleet module (init, shared-truth and generic kernels) and the
advance kernel of every shipped scenario in both truth modes (engine/fleet.py advance_kernel_for)
and the slave kernels of the transfer scenarios (transfer_kernels_for). A
cold CUDA compile of one module takes tens of seconds, one module per process; on 2026-12-15 the
first stages of a device call spent their whole time limits compiling (benchmarks/BENCHMARKS.md).
Later stages then only load from the cache (WARP_CACHE_PATH).

    python benchmarks/gpu_precompile.py [--device cuda:0] [--jobs 8]
"""

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def modules_to_build() -> list[tuple[str, str]]:
    """(scenario file or "", truth mode) of each distinct module; "" stands for the fleet module."""
    from fleetins.engine.fleet import advance_kernel_for
    from fleetins.engine.scenario import load_scenario

    seen, jobs = set(), [("", "")]
    from fleetins.engine.fleet import transfer_kernels_for

    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        sc = load_scenario(path)
        for truth in ("per-ship", "shared"):
            key = advance_kernel_for(sc, truth).key
            if key not in seen:
                seen.add(key)
                jobs.append((str(path), truth))
        for s, kernel in enumerate(transfer_kernels_for(sc)):  # the slaves' kernels
            if kernel.key not in seen:
                seen.add(kernel.key)
                jobs.append((str(path), f"slave:{s}"))
    return jobs


def build(job: tuple[str, str], device: str) -> str:
    from fleetins.engine.devices import warp

    wp = warp()
    t = time.perf_counter()
    if not job[0]:
        from fleetins.kernels import fleet

        wp.load_module(fleet, device=device)
        name = "fleetins.kernels.fleet"
    else:
        from fleetins.engine.fleet import advance_kernel_for, transfer_kernels_for
        from fleetins.engine.scenario import load_scenario

        sc = load_scenario(job[0])
        if job[1].startswith("slave:"):
            kernel = transfer_kernels_for(sc)[int(job[1].split(":")[1])]
        else:
            kernel = advance_kernel_for(sc, job[1])
        wp.load_module(kernel.module, device=device)
        name = kernel.key
    return f"{name:<60} {time.perf_counter() - t:7.1f} s"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--jobs", type=int, default=8)
    a = ap.parse_args()
    jobs = modules_to_build()
    t = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        # each module as it finishes: in submission order the slow fleet module hid all the others
        futures = [pool.submit(build, job, a.device) for job in jobs]
        for future in as_completed(futures):
            print(future.result(), flush=True)
    print(
        f"{len(jobs)} modules in {time.perf_counter() - t:.1f} s ({a.jobs} processes)", flush=True
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
