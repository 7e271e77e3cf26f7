"""Static resource report of the fleet kernels for Hopper, without a GPU: Warp generates the sm_90
PTX (ahead-of-time), CUDA's ptxas reports registers, stack and spills per kernel.

    python benchmarks/ptxas_report.py [--ptxas /usr/local/cuda/bin/ptxas] [--scenarios]

--scenarios: instead of the kernels module, the advance kernel each shipped scenario runs
(engine/fleet.py advance_kernel_for: aided, damped, or free-inertial per kind of motion; per-ship
truth), each a module of its own; a kernel that fails to compile for sm_90 is reported as such."""

import argparse
import glob
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from fleetins.engine.devices import warp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ptxas", default=shutil.which("ptxas") or "ptxas")
    ap.add_argument("--arch", type=int, default=90)
    ap.add_argument("--scenarios", action="store_true")
    a = ap.parse_args()
    wp = warp()
    if a.scenarios:
        return scenario_kernels(wp, a)
    import fleetins.kernels.fleet as fleet

    out = Path(tempfile.mkdtemp(prefix="fleetins-aot-"))
    wp.compile_aot_module(fleet, device=None, arch=a.arch, use_ptx=True, module_dir=str(out))
    ptx = Path(glob.glob(str(out / f"*fleet*.sm{a.arch}.ptx"))[0])
    return report(a, ptx, out)


def scenario_kernels(wp, a) -> int:
    from fleetins.engine.fleet import advance_kernel_for
    from fleetins.engine.scenario import load_scenario

    root = Path(__file__).resolve().parent.parent / "scenarios"
    seen, worst = {}, 0
    for path in sorted(root.glob("*.toml")):
        kernel = advance_kernel_for(load_scenario(path), "per-ship")
        if kernel.key in seen:
            print(f"{path.name:<32} {kernel.key} (as {seen[kernel.key]})")
            continue
        seen[kernel.key] = path.name
        out = Path(tempfile.mkdtemp(prefix="fleetins-aot-"))
        try:
            wp.compile_aot_module(
                kernel.module, device=None, arch=a.arch, use_ptx=True, module_dir=str(out)
            )
        except Exception as err:  # noqa: BLE001 - the report names the failure and goes on
            print(f"{path.name:<32} {kernel.key}: PTX generation failed: {err}")
            worst = 1
            continue
        print(f"{path.name:<32} {kernel.key}")
        worst = max(worst, report(a, Path(glob.glob(str(out / f"*.sm{a.arch}.ptx"))[0]), out))
    return worst


def report(a, ptx: Path, out: Path) -> int:
    version = subprocess.run([a.ptxas, "--version"], capture_output=True, text=True).stdout
    supported = re.search(r"release (\d+)\.(\d+)", version)
    text = ptx.read_text()
    if (
        supported
    ):  # an older ptxas refuses a newer PTX ISA version header; the code itself is plain sm_90
        isa = {"12": "8", "13": "9"}.get(supported.group(1), "9") + ".0"
        text = re.sub(r"^\.version \d+\.\d+", f".version {isa}", text, count=1, flags=re.M)
    patched = out / "fleet.ptx"
    patched.write_text(text)
    res = subprocess.run(
        [a.ptxas, f"-arch=sm_{a.arch}", "-v", str(patched), "-o", str(out / "fleet.cubin")],
        capture_output=True,
        text=True,
    )
    kernel = None
    for line in res.stderr.splitlines():
        m = re.search(r"Compiling entry function '(\w+?)_[0-9a-f]{8}_cuda_kernel_forward'", line)
        if m:
            kernel = m.group(1)
        elif kernel and ("spill" in line or "registers" in line):
            print(f"{kernel:<22} {line.split(':', 1)[-1].strip()}")
    return res.returncode


if __name__ == "__main__":
    raise SystemExit(main())
