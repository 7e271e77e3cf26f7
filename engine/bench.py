"""`fleetins bench`: ship-steps per second of the full pipeline (kernels, transfers, store
writes)."""

from __future__ import annotations

import json
import resource
import shutil
import tempfile
import time
from pathlib import Path

from . import runner
from .devices import cpu_threads, load_kernels, resolve_devices
from .scenario import load_scenario

SEED_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "seed-paper.toml"
CPU_SIZES = (2, 16, 128)
GPU_SIZES = (16384, 131072, 262144)


def bench_command(
    device="auto", as_json=False, sizes=None, duration=None, scenario=None, truth="auto"
) -> int:
    devices = resolve_devices(device)
    gpu = devices[0] != "cpu"
    sizes = tuple(int(s) for s in sizes.split(",")) if sizes else (GPU_SIZES if gpu else CPU_SIZES)
    duration = float(duration or (20.0 if gpu else 10.0))
    threads = len(devices) if gpu else cpu_threads()
    if not as_json:
        print(
            f"{'device':<16}{'truth':>9}{'ships':>9}{'threads':>9}{'steps':>9}{'seconds':>10}{'ship-steps/s':>15}"
        )
    # one small untimed run first: one-off costs (kernel loads, first pinned allocation, thread
    # pools) stay out
    measure(
        load_scenario(scenario or SEED_SCENARIO, ships=min(sizes), duration=min(duration, 2.0)),
        device,
        threads,
        truth,
    )
    for ships in sizes:
        sc = load_scenario(scenario or SEED_SCENARIO, ships=ships, duration=duration)
        result = measure(sc, device, threads, truth)
        if as_json:
            print(json.dumps(result), flush=True)
        else:
            print(
                f"{result['device']:<16}{result['truth']:>9}{ships:>9}{threads:>9}{result['steps']:>9}{result['seconds']:>10.3f}"
                f"{result['ship_steps_per_s']:>15.4g}",
                flush=True,
            )
    return 0


def measure(sc, device: str, threads: int, truth: str = "auto") -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="fleetins-bench-"))
    try:
        writer = runner.create_run(sc, tmp / "run", runner.RunRequest(truth=truth), device=device)
        load_kernels(resolve_devices(device))
        start = time.perf_counter()
        infos = runner.run_shards(writer, sc, device, threads=threads)
        seconds = time.perf_counter() - start
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    phases = {}
    for info in infos:
        for k, v in info.get("phases_s", {}).items():
            phases[k] = round(phases.get(k, 0.0) + v, 4)
    return {
        "device": writer.meta["device"],
        "truth": writer.meta["truth_mode"],
        "ships": sc.ships,
        "threads": threads,
        "steps": sc.steps,
        "seconds": round(seconds, 4),
        "ship_steps_per_s": sc.ships * sc.steps / seconds,
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "shards": len(infos),
        "phases_s": phases,
    }
