"""Warp start-up and device policy: which devices a run uses, how many CPU threads, kernels loaded
once.

A CPU launch is a serial loop in the calling thread that releases the GIL, so a fleet uses every
core by running shards from a thread pool (one thread per core); on GPUs, one shard stream per
device."""

from __future__ import annotations

import os
import sys
import tempfile
import threading

from .errors import RunError

_warp_lock = threading.Lock()
_warp_ready = False


def warp():
    """Import and initialise Warp once, quietly."""
    global _warp_ready
    import warp as wp

    with _warp_lock:
        if not _warp_ready:
            wp.config.quiet = True
            wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
            _init_without_driver_warning(wp)
            _warp_ready = True
    return wp


def _init_without_driver_warning(wp) -> None:
    """wp.init() from native code warns on stderr when a host has no NVIDIA driver; that is the
    normal CPU case, so the line is dropped and anything else is passed on."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        lines = captured.read().decode(errors="replace").splitlines()
    for line in lines:
        if "Could not find or load the NVIDIA CUDA driver" not in line:
            print(line, file=sys.stderr)


def cuda_devices() -> list[str]:
    return [str(d) for d in warp().get_cuda_devices()]


def resolve_devices(device: str | None) -> list[str]:
    """auto -> every CUDA device if present else cpu; cuda -> every CUDA device; cuda:K; cpu. None
    is auto; an empty or blank name is refused (it is no device, not a request for the default)."""
    if device is None:
        device = "auto"
    elif not str(device).strip():
        raise RunError(f"--device {device!r}: empty (give auto, cpu, cuda or cuda:K)")
    cuda = cuda_devices()
    if device == "auto":
        return cuda or ["cpu"]
    if device == "cpu":
        return ["cpu"]
    if device == "cuda":
        if not cuda:
            raise RunError("--device cuda: no CUDA device is available (use --device cpu or auto)")
        return cuda
    if device.startswith("cuda:"):
        if device not in cuda:
            raise RunError(
                f"--device {device}: not available (CUDA devices: {', '.join(cuda) or 'none'})"
            )
        return [device]
    raise RunError(f"--device {device}: expected auto, cpu, cuda or cuda:K")


def cpu_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def load_kernels(devices: list[str]) -> None:
    """Compile/load the fleet module once before threads launch it concurrently (the shared truth
    always runs on the CPU, so the CPU is loaded too)."""
    wp = warp()
    from fleetins.kernels import fleet

    for d in dict.fromkeys(["cpu", *devices]):
        wp.load_module(fleet, device=d)


_kernel_lock = threading.Lock()


def load_kernel(kernel, device: str) -> None:
    """Compile/load the module of one kernel (a variant in a module of its own) once, whichever
    shard thread asks first; the others wait for it instead of compiling it again concurrently."""
    wp = warp()
    with _kernel_lock:
        wp.load_module(kernel.module, device=device)
