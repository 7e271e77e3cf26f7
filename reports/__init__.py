"""fleetins accuracy reports: fleet statistics, 95% error-growth bounds (cvxpy LP), CSV tables and
the PDF.

`generate_report` and `main` are imported on first use so that `import fleetins.reports.<module>`
stays light (no matplotlib or cvxpy) and `python3 -m fleetins.reports.generate` runs cleanly."""

__all__ = ["generate_report", "main"]


def __getattr__(name):
    if name in __all__:
        from . import generate

        return getattr(generate, name)
    raise AttributeError(f"module 'fleetins.reports' has no attribute {name!r}")
