"""Layout faults of a drawn report page (matplotlib window extents): a text artist that extends
beyond its figure, or two text artists that overlap. Tick labels count as matplotlib draws them
(only the ticks inside the view); text of invisible axes or artists does not count."""

from __future__ import annotations

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

TOLERANCE_PX = 1.0  # at the figure's 100 dpi: anti-aliasing, not layout


def drawn_texts(fig) -> list:
    """(artist, window extent) of every text the page shows."""
    FigureCanvasAgg(fig)
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    ticks, shown = set(), []
    for ax in fig.axes:
        if not ax.get_visible():  # nothing of a hidden axes is drawn, its labels included
            ticks.update(id(t) for t in ax.findobj(Text))
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.majorTicks + axis.minorTicks:
                ticks.update((id(tick.label1), id(tick.label2)))
            if ax.get_visible() and ax.axison and axis.get_visible():
                # the ticks matplotlib draws: those inside the view (Axis._update_ticks, which
                # Axis.draw itself calls; the public lists hold the ticks beyond it too)
                for tick in axis._update_ticks():
                    shown += [label for label in (tick.label1, tick.label2) if label.get_visible()]
    texts = [t for t in fig.findobj(Text) if id(t) not in ticks] + shown
    out, seen = [], set()
    for t in texts:
        if id(t) in seen or not t.get_visible() or not t.get_text().strip():
            continue
        seen.add(id(t))
        if t.axes is not None and not t.axes.get_visible():
            continue
        box = t.get_window_extent(renderer)
        if box.width > 0 and box.height > 0:
            out.append((t, box))
    return out


def faults(name: str, fig, tol: float = TOLERANCE_PX) -> list[str]:
    texts = drawn_texts(fig)
    width, height = fig.bbox.width, fig.bbox.height
    out = []
    for t, b in texts:
        if b.x0 < -tol or b.y0 < -tol or b.x1 > width + tol or b.y1 > height + tol:
            out.append(f"{name}: beyond the page: {t.get_text()[:50]!r}")
    for i, (ti, a) in enumerate(texts):
        for tj, b in texts[i + 1 :]:
            w = min(a.x1, b.x1) - max(a.x0, b.x0)
            h = min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > tol and h > tol:
                out.append(f"{name}: overlap: {ti.get_text()[:40]!r} / {tj.get_text()[:40]!r}")
    return out
