"""fleetins engine: scenario parsing, device choice, chunked fleet launches, RNG seeding, the run
store, CLI.

Everything is imported on first use: `load_run` needs no Warp, `mechanize` and `run_fleet` import
Warp, and the host-side physics (`fleetins.engine.physics`) is numpy only, so the kernels and the
reports can import it alone."""

__all__ = ["Run", "StoreError", "load_run", "mechanize", "run_fleet", "truth_profile"]


def __getattr__(name):
    if name in ("Run", "StoreError", "load_run"):
        from . import store

        return getattr(store, name)
    if name == "mechanize":
        from .replay import mechanize

        return mechanize
    if name == "run_fleet":
        from .runner import run_fleet

        return run_fleet
    if name == "truth_profile":
        from .fleet import truth_profile

        return truth_profile
    raise AttributeError(f"module 'fleetins.engine' has no attribute {name!r}")
