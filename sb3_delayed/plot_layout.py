"""
Readable figures: the checks every figure of the package passes, and the few helpers that make it pass.

A figure reads on its own when no two of its text boxes overlap (titles, axis labels, tick labels,
legends, annotations, colour-bar labels) and a row holds at most :data:`MAX_PANELS_PER_ROW` panels.
:func:`overlapping_texts` lists the overlapping pairs of a matplotlib figure from the window extents of
the texts an Agg draw actually renders (a legend counts as one box); :func:`panels_per_row` counts the
panels of its widest row. ``tests/test_figure_layout.py`` draws every figure function of the package on
small synthetic data and fails on either.

:func:`wrapped` breaks a long title into lines and :func:`groups` splits many arms into rows of at most
:data:`MAX_PANELS_PER_ROW`, so that the figures with many arms or long arm names stay within the rules.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NamedTuple, TypeVar

#: The most panels a figure puts side by side in one row
MAX_PANELS_PER_ROW = 6

T = TypeVar("T")


class TextBox(NamedTuple):
    """One text box of a drawn figure: what it is (``"title 'Hopper-v5'"``) and its window extent in
    pixels ``(x0, y0, x1, y1)``."""

    name: str
    extent: tuple[float, float, float, float]


def wrapped(text: str, width: int = 40) -> str:
    """``text`` broken into lines of at most ``width`` characters (at spaces; existing line breaks kept)."""
    return "\n".join(textwrap.fill(line, width, break_on_hyphens=False) for line in text.split("\n"))


def groups(items: Sequence[T], size: int = MAX_PANELS_PER_ROW) -> list[list[T]]:
    """``items`` in consecutive groups of nearly equal length, at most ``size`` each (``[]`` for none):
    14 arms in rows of 5, 5 and 4 rather than 6, 6 and 2."""
    if size < 1:
        raise ValueError(f"size must be at least 1, got {size}")
    items = list(items)
    if not items:
        return []
    count = -(-len(items) // size)
    base, extra = divmod(len(items), count)
    bounds = [0]
    for index in range(count):
        bounds.append(bounds[-1] + base + (index < extra))
    return [items[start:end] for start, end in zip(bounds[:-1], bounds[1:], strict=True)]


@contextmanager
def _drawn_texts() -> Iterator[list[Any]]:
    """The :class:`matplotlib.text.Text` artists that render a visible, non-empty string while the block
    runs (tick labels outside the view and annotations clipped away are not drawn, so not listed)."""
    from matplotlib.text import Text

    drawn: list[Any] = []
    original = Text.draw

    def draw(self: Any, renderer: Any) -> None:
        original(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn.append(self)

    Text.draw = draw
    try:
        yield drawn
    finally:
        Text.draw = original


def _short(text: str, width: int = 48) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _roles(fig: Any) -> dict[int, str]:
    """``id(text) -> role`` for the texts of ``fig`` whose role is known (titles, labels, tick labels)."""
    roles: dict[int, str] = {}
    for text in fig.texts:
        roles[id(text)] = "figure text"
    for index, ax in enumerate(fig.axes):
        panel = "colour bar" if _is_colorbar(ax) else f"panel {index + 1}"
        for title in (ax.title, getattr(ax, "_left_title", None), getattr(ax, "_right_title", None)):
            if title is not None:
                roles[id(title)] = f"title of {panel}"
        for letter, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            roles[id(axis.label)] = f"{letter} label of {panel}"
            roles[id(axis.get_offset_text())] = f"{letter} offset of {panel}"
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                roles[id(tick.label1)] = roles[id(tick.label2)] = f"{letter} tick label of {panel}"
        for text in ax.texts:
            roles[id(text)] = f"annotation of {panel}"
    return roles


def _legends(fig: Any) -> list[Any]:
    from matplotlib.legend import Legend

    found = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    found += [legend for legend in fig.findobj(Legend) if legend not in found]
    return found


def _renderer(fig: Any) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    return canvas.get_renderer()


def text_boxes(fig: Any) -> list[TextBox]:
    """
    The text boxes of ``fig`` after a draw with the Agg renderer: one per drawn text (titles, axis and
    tick labels, annotations, figure texts), and one per legend (its frame, entries and title together).

    :param fig: a matplotlib figure (drawn again here, at its own dpi; layout engines run as they do on
        saving)
    :return: the boxes, in drawing order
    """
    renderer = _renderer(fig)
    with _drawn_texts() as drawn:
        fig.draw(renderer)
    legends = _legends(fig)
    owner = {id(text): legend for legend in legends for text in (*legend.texts, legend.get_title())}
    roles = _roles(fig)
    boxes: list[TextBox] = []
    seen: set[int] = set()
    for text in drawn:
        legend = owner.get(id(text))
        artist = legend if legend is not None else text
        if id(artist) in seen:
            continue
        seen.add(id(artist))
        extent = artist.get_window_extent(renderer)
        if legend is not None:
            entries = ", ".join(_short(t.get_text(), 24) for t in legend.texts[:2])
            name = f"legend ({entries}{', ...' if len(legend.texts) > 2 else ''})"
        else:
            name = f"{roles.get(id(text), 'text')} {_short(text.get_text())!r}"
        boxes.append(TextBox(name, (extent.x0, extent.y0, extent.x1, extent.y1)))
    return boxes


def overlapping_texts(fig: Any, tolerance: float = 0.5) -> list[tuple[str, str]]:
    """
    The pairs of text boxes of ``fig`` (:func:`text_boxes`) that overlap by more than ``tolerance``
    pixels both across and down; empty when the figure's texts are all apart.

    :param fig: a matplotlib figure
    :param tolerance: overlap (pixels) let through, so that boxes which only touch do not count
    :return: ``(name, name)`` per overlapping pair
    """
    boxes = text_boxes(fig)
    pairs = []
    for i, (name_a, (ax0, ay0, ax1, ay1)) in enumerate(boxes):
        for name_b, (bx0, by0, bx1, by1) in boxes[i + 1 :]:
            across = min(ax1, bx1) - max(ax0, bx0)
            down = min(ay1, by1) - max(ay0, by0)
            if across > tolerance and down > tolerance:
                pairs.append((name_a, name_b))
    return pairs


def _is_colorbar(ax: Any) -> bool:
    return ax.get_label() == "<colorbar>"


def panels_per_row(fig: Any, draw: bool = True) -> int:
    """The number of panels in the widest row of ``fig``: of the visible axes other than colour bars, the
    most whose vertical middles lie within one axes' height (0 for a figure without axes).

    :param draw: lay the figure out first (its layout engine places the axes); ``False`` when it was just
        drawn
    """
    if draw:
        fig.draw_without_rendering()
    spans = [
        (position.y0, position.y1)
        for position in (ax.get_position() for ax in fig.axes if ax.get_visible() and not _is_colorbar(ax))
    ]
    return max((sum(y0 <= (b0 + b1) / 2 <= y1 for b0, b1 in spans) for y0, y1 in spans), default=0)


def layout_problems(fig: Any, max_per_row: int = MAX_PANELS_PER_ROW) -> list[str]:
    """What makes ``fig`` hard to read, one line each: overlapping text boxes (both named) and a row of more
    than ``max_per_row`` panels; empty for a readable figure."""
    problems = [f"{a} overlaps {b}" for a, b in overlapping_texts(fig)]
    widest = panels_per_row(fig, draw=False)  # laid out by the draw of overlapping_texts
    if widest > max_per_row:
        problems.append(f"{widest} panels in a row (at most {max_per_row})")
    return problems
