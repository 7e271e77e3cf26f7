"""Where a cold CUDA build of the fleet kernels spends its time, and a build that needs no GPU.

Every kernel module a run of a shipped scenario loads (the fleet module and each scenario's advance
kernel in both truth modes, engine/fleet.py `advance_kernel_for`) is built in its own process, and
each module's time is printed as soon as that module finishes (not in submission order).

    python benchmarks/cuda_build.py aot --cache DIR [--arch 90] [--ptx] [--jobs 2] [--only NAME]
        no GPU needed: NVRTC builds sm_ARCH CUBINs (PTX with --ptx) into DIR in the layout of Warp's
        kernel cache, so a process with WARP_CACHE_PATH=DIR and Warp's `config.cuda_output =
        "cubin"` on a device of that architecture loads them without compiling (`load` below).
    python benchmarks/cuda_build.py stages --device cuda:0 [--jobs 8] [--only NAME]
        on a GPU, each module in a fresh cache, two processes per module: (1) NVRTC to PTX for the
        architecture Warp's default path picks (the lower of the device's and Warp's default PTX
        target, sm_75 unless configured), then the driver's JIT of that PTX when the module is
        loaded; (2) NVRTC straight to a CUBIN for the device's own architecture.
    python benchmarks/cuda_build.py load --device cuda:0 --cache DIR
        on a GPU: each module loaded from a cache built by `aot` (expected: milliseconds).

--only NAME keeps the modules of scenarios whose file name contains NAME (and the fleet module,
unless --no-fleet-module).
"""

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def modules(only: list[str], fleet_module: bool = True) -> list[tuple[str, str]]:
    """(scenario path or "", truth mode) of each distinct module; "" is the fleet module."""
    from fleetins.engine.fleet import advance_kernel_for
    from fleetins.engine.scenario import load_scenario

    seen, jobs = set(), [("", "")] if fleet_module else []
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if only and not any(o in path.name for o in only):
            continue
        sc = load_scenario(path)
        for truth in ("per-ship", "shared"):
            key = advance_kernel_for(sc, truth).key
            if key not in seen:
                seen.add(key)
                jobs.append((str(path), truth))
    return jobs


def module_of(job: tuple[str, str]):
    """(name, warp Module) of a job, importing Warp in this (worker) process."""
    if not job[0]:
        from fleetins.kernels import fleet

        return "fleetins.kernels.fleet", fleet
    from fleetins.engine.fleet import advance_kernel_for
    from fleetins.engine.scenario import load_scenario

    kernel = advance_kernel_for(load_scenario(job[0]), job[1])
    return kernel.key, kernel.module


def aot(job, cache: str, arch: int, ptx: bool) -> str:
    os.environ["WARP_CACHE_PATH"] = cache
    from fleetins.engine.devices import warp

    wp = warp()
    name, module = module_of(job)
    t = time.perf_counter()
    wp.compile_aot_module(module, device=None, arch=arch, use_ptx=ptx)
    kind = "PTX" if ptx else "CUBIN"
    return f"{name:<58} NVRTC -> sm_{arch} {kind} {time.perf_counter() - t:7.1f} s"


def stages(job, device: str, cubin: bool) -> str:
    """One module in a fresh cache: NVRTC to PTX at Warp's default PTX target and the driver's JIT
    of it at load, or (cubin) NVRTC straight to a CUBIN of the device's architecture."""
    os.environ["WARP_CACHE_PATH"] = tempfile.mkdtemp(prefix="fleetins-cold-")
    os.environ["CUDA_CACHE_DISABLE"] = "1"  # no driver JIT cache: every JIT is cold
    from fleetins.engine.devices import warp

    wp = warp()
    name, module = module_of(job)
    dev = wp.get_device(device)
    if cubin:
        t = time.perf_counter()
        wp.compile_aot_module(module, device=None, arch=dev.arch, use_ptx=False)
        return f"{name:<58} NVRTC -> sm_{dev.arch} CUBIN {time.perf_counter() - t:7.1f} s"
    default_ptx = getattr(wp._src.context.runtime, "default_ptx_arch", None) or 75
    ptx_arch = min(dev.arch, wp.config.ptx_target_arch or default_ptx)
    t = time.perf_counter()
    wp.compile_aot_module(module, device=None, arch=ptx_arch, use_ptx=True)
    nvrtc = time.perf_counter() - t
    wp.config.cuda_output = "ptx"
    t = time.perf_counter()
    wp.load_module(module, device=device)
    return (
        f"{name:<58} NVRTC -> sm_{ptx_arch} PTX {nvrtc:7.1f} s, driver JIT to sm_{dev.arch} "
        f"{time.perf_counter() - t:7.1f} s"
    )


def load(job, device: str, cache: str) -> str:
    os.environ["WARP_CACHE_PATH"] = cache
    from fleetins.engine.devices import warp

    wp = warp()
    wp.config.cuda_output = "cubin"
    name, module = module_of(job)
    t = time.perf_counter()
    wp.load_module(module, device=device)
    return f"{name:<58} load {1e3 * (time.perf_counter() - t):8.1f} ms"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("aot", "stages", "load"))
    ap.add_argument("--cache", default=None)
    ap.add_argument("--arch", type=int, default=90)
    ap.add_argument("--ptx", action="store_true")
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--no-fleet-module", action="store_true", help="the advance kernels only")
    a = ap.parse_args()
    if a.mode in ("aot", "load") and not a.cache:
        ap.error(f"{a.mode} needs --cache DIR")
    jobs = modules(a.only, not a.no_fleet_module)
    print(f"{len(jobs)} modules, {a.jobs} processes", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        if a.mode == "aot":
            cache = str(Path(a.cache).resolve())
            futures = [pool.submit(aot, j, cache, a.arch, a.ptx) for j in jobs]
        elif a.mode == "stages":
            futures = [pool.submit(stages, j, a.device, c) for j in jobs for c in (False, True)]
        else:
            cache = str(Path(a.cache).resolve())
            futures = [pool.submit(load, j, a.device, cache) for j in jobs]
        for f in as_completed(futures):
            try:
                line = f.result()
            except Exception as err:  # noqa: BLE001 - one module's failure is reported, the rest go on
                line = f"FAILED: {type(err).__name__}: {err}"
            print(f"[+{time.perf_counter() - t0:6.1f} s] {line}", flush=True)
    print(f"{len(jobs)} modules in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
