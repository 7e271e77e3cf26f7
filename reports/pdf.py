"""The report PDF: pages in order, TrueType (Type 42) fonts embedded, bytes fixed by the run
metadata.

Reproducible bytes: matplotlib writes the PDF Info dates from `metadata` (here the run's `created`
time, so the clock and SOURCE_DATE_EPOCH do not enter), writes no /ID, and subsets fonts
deterministically, so the same run gives the same file."""

from __future__ import annotations

from datetime import datetime, timezone

import matplotlib
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from .draw import A4_LANDSCAPE, A4_PORTRAIT, plain
from .pages import aided, budget, cover, errors, listing, motion, seedpaper, sensors, sweep
from .pages import transfer as transfer_pages
from .pages import theory as theory_pages

RC = {
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "pdf.compression": 6,
    "font.family": "DejaVu Sans",
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "path.simplify": True,
}
FALLBACK_DATE = datetime(1970, 1, 1, tzinfo=timezone.utc)


def run_date(meta: dict) -> datetime:
    """The run's creation time (ISO 8601; naive times are UTC). A run without one gets 1970-01-01,
    so that the PDF bytes stay deterministic."""
    try:
        created = datetime.fromisoformat(str(meta["created"]))
    except (KeyError, ValueError):
        return FALLBACK_DATE
    return created if created.tzinfo else created.replace(tzinfo=timezone.utc)


def pdf_metadata(run) -> dict:
    date = run_date(run.meta)
    return {
        "Title": f"fleetins accuracy report: {cover.scenario_name(run)}",
        "Subject": "Fleet INS error statistics, linear-theory error budget and 95% error-growth "
        "bounds",
        "Creator": "fleetins report",
        "CreationDate": date,
        "ModDate": date,
    }


def report_pages(run, extra_pages=()) -> list:
    """(draw, landscape) in report order; a page that does not apply to the run draws nothing and is
    left out (one-ship runs have no percentile, histogram, worst-ship or chi-square pages). Extra
    pages go before the scenario listing."""
    pages = [
        (cover.title_page, False),
        (motion.trajectory_page, False),
        (sensors.sensor_page, False),
        (errors.position_page, False),
        (errors.velocity_page, False),
        (errors.attitude_page, False),
        (budget.budget_page, False),
        (theory_pages.theory_page, False),
        (sweep.sweep_page, False),
        (aided.consistency_page, False),
        (aided.nees_page, False),
        (aided.outage_page, False),
        (aided.alignment_page, False),
        (errors.summary_page, False),
        (errors.histogram_page, False),
        (errors.scatter_page, False),
        (errors.worst_ships_page, False),
        (sensors.allan_page, False),
        (seedpaper.seed_paper_page, False),
    ]
    after = (
        pages.index((sweep.sweep_page, False)) + 1
    )  # a sweep: each value's theory page after its table
    pages[after:after] = [(page, False) for page in sweep.theory_pages(run)]
    after = pages.index((aided.alignment_page, False)) + 1  # each slave's pages after the aided
    pages[after:after] = [(page, False) for page in transfer_pages.transfer_pages(run)]
    pages += [(page, False) for page in extra_pages]
    pages += [(page, False) for page in listing.scenario_pages(run)]
    return pages


def footer(fig, run, number: int) -> None:
    plain(
        fig,
        0.5,
        0.008,
        f"fleetins accuracy report · {cover.scenario_name(run)} · "
        f"seed {run.meta.get('seed', 'n/a')} · page {number}",
        ha="center",
        fontsize=7,
        color="0.4",
    )


def write_pdf(f, run, stats, extra_pages=(), inspect=None) -> list[str]:
    """Write the report into the binary file object `f`; returns the names of the pages drawn, in
    order. `inspect(name, fig)`, if given, sees each drawn page before it is saved (the layout
    test)."""
    drawn = []
    with matplotlib.rc_context(RC), PdfPages(f, metadata=pdf_metadata(run)) as pdf:
        for draw, landscape in report_pages(run, extra_pages):
            fig = Figure(figsize=A4_LANDSCAPE if landscape else A4_PORTRAIT)
            if draw(fig, run, stats):
                drawn.append(getattr(draw, "__name__", "page"))
                footer(fig, run, len(drawn))
                if inspect is not None:
                    inspect(drawn[-1], fig)
                pdf.savefig(fig)
    return drawn
