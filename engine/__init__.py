"""fleetins engine: scenario parsing, device choice, chunked fleet launches, RNG seeding, the run store, CLI.

`load_run` needs no Warp; `mechanize` and `run_fleet` import Warp on first use, so the report generator can read
stored runs without it.
"""

from .store import Run, StoreError, load_run

__all__ = ["Run", "StoreError", "load_run", "mechanize", "run_fleet", "truth_profile"]


def __getattr__(name):
    if name == "mechanize":
        from .replay import mechanize
        return mechanize
    if name in ("run_fleet", "truth_profile"):
        from . import runner
        return getattr(runner, name)
    raise AttributeError(f"module 'fleetins.engine' has no attribute {name!r}")
