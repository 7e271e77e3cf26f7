"""The scenario listing pages: the TOML file as given, wrapped to the page."""

from __future__ import annotations

import textwrap


from ..draw import (
    plain,
)


LISTING_LINES = 78


LISTING_WIDTH = 100


# -- scenario listing ------------------------------------------------------------------------------
def comment_start(line: str) -> int | None:
    """Column of the '#' that starts a TOML comment (outside strings), or None."""
    quote = None
    for k, c in enumerate(line):
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c == "#":
            return k
    return None


def wrap_line(line: str) -> list[str]:
    """One listing line wrapped to LISTING_WIDTH; where the wrap falls inside a comment, the
    continuation lines are comments too ('#' after the indent), so the listing stays TOML."""
    col = comment_start(line)
    if col is None or len(line) <= LISTING_WIDTH:
        return textwrap.wrap(
            line, LISTING_WIDTH, subsequent_indent="    ", drop_whitespace=False
        ) or [""]
    indent = " " * min(col, 40) + "# "
    return textwrap.wrap(line, LISTING_WIDTH, subsequent_indent=indent) or [""]


def listing_chunks(text: str) -> list[list[str]]:
    lines = []
    for line in (text or "").expandtabs(4).splitlines() or ["(no scenario text stored in the run)"]:
        lines += wrap_line(line)
    return [lines[i : i + LISTING_LINES] for i in range(0, len(lines), LISTING_LINES)]


def listing_page(lines: list[str], index: int, total: int):
    def draw(fig, run, stats) -> bool:
        plain(
            fig,
            0.06,
            0.955,
            f"Scenario listing ({index + 1}/{total}): the file as given; --ships, --seed and "
            "--duration override it",
            fontsize=10.5,
            weight="bold",
        )
        plain(
            fig,
            0.06,
            0.93,
            "\n".join(lines),
            family="monospace",
            fontsize=7.2,
            va="top",
            linespacing=1.3,
        )
        return True

    return draw


def scenario_pages(run) -> list:
    chunks = listing_chunks(str(run.meta.get("scenario_text") or ""))
    return [listing_page(chunk, i, len(chunks)) for i, chunk in enumerate(chunks)]
