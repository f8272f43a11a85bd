"""Text without collisions: fit a figure to its contents, then place movable labels.

Every secmarl figure with free-floating text (the switching times of :mod:`secmarl.plots.paths`)
ends with :func:`finish`:

1. the layout engine runs and the figure grows until every text and legend lies inside it
   (nothing clipped at the edges, whatever the scenario's aspect ratio or legend length); then
   the layout is frozen, so saving at another dpi moves nothing;
2. each movable label tries offsets around its anchor (its preferred side first, then the
   other directions, further and further out) and takes the first whose *rendered* box
   (``Text.get_window_extent`` on the Agg renderer) meets no other text and stays inside its
   axes; a label moved further than a few points gets a thin leader line to its anchor.

:func:`text_boxes` and :func:`overlaps` are what the figure tests check.

Examples
--------
>>> from matplotlib.figure import Figure
>>> fig = Figure(figsize=(3, 2), layout="constrained")
>>> ax = fig.add_subplot()
>>> _ = ax.text(0.5, 0.5, "fixed", ha="center", va="center")
>>> moved = ax.annotate("moved", xy=(0.5, 0.5), xytext=(0, 0), textcoords="offset points",
...                     ha="center", va="center")
>>> finish(fig, [(moved, (0.0, 1.0))])
>>> overlaps(text_boxes(fig))
[]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["renderer_of", "text_boxes", "overlaps", "outside", "finish", "LEADER_MIN"]

LEADER_MIN = 11.0  # points: labels further from their anchor get a leader line
_DISTANCES = (6.0, 11.0, 17.0, 25.0, 36.0)  # points from the anchor, tried in this order
_PAD = 1.5  # pixels of clearance between two texts


def renderer_of(fig):
    """The figure's renderer (attaches an Agg canvas when the figure has none that renders)."""
    canvas = fig.canvas
    if not hasattr(canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
    return canvas.get_renderer()


def _visible_texts(fig) -> list:
    """Every text drawn: visible, non-empty, in a visible axes; tick labels only in view."""
    from matplotlib.text import Text

    ticks, skip = [], set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            eps = 1e-9 * max(1.0, hi - lo)
            for tick in [*axis.majorTicks, *axis.minorTicks]:
                skip |= {id(tick.label1), id(tick.label2)}
                loc = tick.get_loc()
                if tick.get_visible() and loc is not None and lo - eps <= loc <= hi + eps:
                    ticks += [tick.label1, tick.label2]
    out = []
    for t in [*ticks, *(t for t in fig.findobj(Text) if id(t) not in skip)]:
        if not t.get_visible() or not t.get_text().strip():
            continue
        if t.axes is not None and not t.axes.get_visible():
            continue
        out.append(t)
    return out


def _box(t, renderer):
    from matplotlib.text import Text

    return Text.get_window_extent(t, renderer)  # the text alone (an annotation's arrow apart)


def text_boxes(fig, renderer=None) -> list[tuple[str, object]]:
    """``(text, window extent)`` of every visible, non-empty ``Text`` of ``fig`` (pixels)."""
    renderer = renderer or renderer_of(fig)
    return [(t.get_text(), _box(t, renderer)) for t in _visible_texts(fig)]


def overlaps(boxes, pad: float = 0.0) -> list[tuple[str, str]]:
    """Pairs of texts of ``boxes`` (from :func:`text_boxes`) whose boxes intersect."""
    out = []
    for a in range(len(boxes)):
        for b in range(a + 1, len(boxes)):
            p, q = boxes[a][1], boxes[b][1]
            if min(p.x1, q.x1) - max(p.x0, q.x0) > pad and min(p.y1, q.y1) - max(p.y0, q.y0) > pad:
                out.append((boxes[a][0], boxes[b][0]))
    return out


def outside(fig, boxes) -> list[str]:
    """Texts of ``boxes`` that do not lie wholly inside the figure."""
    w, h = fig.bbox.width, fig.bbox.height
    return [s for s, b in boxes if b.x0 < -0.5 or b.y0 < -0.5 or b.x1 > w + 0.5 or b.y1 > h + 0.5]


def _fit(fig, renderer, skip=frozenset(), margin: float = 3.0) -> None:
    """Run the layout and grow the figure until every text and legend is inside it."""
    need = 0.0  # a row must be as tall as the legend beside it (flat workspaces, long legends)
    for ax in fig.axes:
        leg, spec = ax.get_legend(), ax.get_subplotspec()
        if leg is not None and spec is not None:
            rows = spec.get_gridspec().nrows
            need = max(need, rows * (leg.get_window_extent(renderer).height / fig.dpi + 0.8))
    wi, hi = fig.get_size_inches()
    if need > hi:
        fig.set_size_inches(wi, need)
    for _ in range(4):
        fig.draw_without_rendering()
        boxes = [_box(t, renderer) for t in _visible_texts(fig) if id(t) not in skip]
        boxes += [
            leg.get_window_extent(renderer)
            for leg in [*(ax.get_legend() for ax in fig.axes), *fig.legends]
            if leg is not None
        ]
        if not boxes:
            return
        x0 = min(b.x0 for b in boxes)
        y0 = min(b.y0 for b in boxes)
        x1 = max(b.x1 for b in boxes)
        y1 = max(b.y1 for b in boxes)
        w, h = fig.bbox.width, fig.bbox.height
        grow_x = max(0.0, margin - x0) + max(0.0, x1 - (w - margin))
        grow_y = max(0.0, margin - y0) + max(0.0, y1 - (h - margin))
        if grow_x < 0.5 and grow_y < 0.5:
            return
        wi, hi = fig.get_size_inches()
        fig.set_size_inches(
            wi + (grow_x + 2 * margin) / fig.dpi, hi + (grow_y + 2 * margin) / fig.dpi
        )


def _directions(first: Sequence[float]) -> list[np.ndarray]:
    """Eight unit directions, ``first`` and its opposite first, then rotating away from it."""
    a = float(np.arctan2(first[1], first[0]))
    order = (0, 180, 45, -45, 135, -135, 90, -90)
    return [np.array([np.cos(a + np.radians(d)), np.sin(a + np.radians(d))]) for d in order]


def _align(d: np.ndarray) -> tuple[str, str]:
    ha = "left" if d[0] > 0.35 else ("right" if d[0] < -0.35 else "center")
    va = "bottom" if d[1] > 0.35 else ("top" if d[1] < -0.35 else "center")
    return ha, va


def _conflict(box, others, limit) -> float:
    """Overlap area of ``box`` with ``others``, plus a penalty for leaving ``limit``."""
    area = 0.0
    for o in others:
        dx = min(box.x1, o.x1) - max(box.x0, o.x0) + _PAD
        dy = min(box.y1, o.y1) - max(box.y0, o.y0) + _PAD
        if dx > 0 and dy > 0:
            area += dx * dy
    if limit is not None:
        out_x = max(0.0, limit.x0 - box.x0) + max(0.0, box.x1 - limit.x1)
        out_y = max(0.0, limit.y0 - box.y0) + max(0.0, box.y1 - limit.y1)
        area += 10.0 * (out_x * box.height + out_y * box.width)
    return area


def _marker_boxes(lines, renderer) -> list:
    """One box per marker of each ``Line2D`` of ``lines`` (pixels; marker size in points)."""
    from matplotlib.transforms import Bbox

    out = []
    for ln in lines:
        half = 0.5 * ln.get_markersize() * ln.figure.dpi / 72.0
        xy = ln.get_transform().transform(np.column_stack(ln.get_data()).astype(float))
        out += [Bbox([[x - half, y - half], [x + half, y + half]]) for x, y in xy]
    return out


def finish(fig, movable: Sequence[tuple[object, Sequence[float]]] = (), avoid=()) -> None:
    """Fit ``fig`` to its contents, freeze its layout and place the ``movable`` labels.

    ``movable`` holds ``(annotation, preferred direction)`` pairs: annotations whose text is
    offset from their anchor (``textcoords="offset points"``), tried on the preferred side first.
    An annotation made with ``arrowprops`` shows its arrow (a leader line) only when placed
    further than :data:`LEADER_MIN` points from its anchor.  ``avoid`` holds marker lines
    (``Line2D``) the labels should not cover either (a lesser fault than text over text).
    """
    renderer = renderer_of(fig)
    movable = list(movable)
    ids = {id(a) for a, _ in movable}
    for ann, _ in movable:
        ann.set_in_layout(False)
    _fit(fig, renderer, ids)
    if fig.get_layout_engine() is not None:
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
    placed = [_box(t, renderer) for t in _visible_texts(fig) if id(t) not in ids]
    scale = fig.dpi / 72.0
    pad = 0.0
    for ann, _ in movable:
        patch = ann.get_bbox_patch()
        if patch is not None:
            pad = max(pad, 0.25 * ann.get_fontsize() * scale)
    marks = _marker_boxes(avoid, renderer)
    order = sorted(movable, key=lambda m: -len(m[0].get_text()))
    for ann, pref in order:
        limit = ann.axes.get_window_extent(renderer) if ann.axes is not None else fig.bbox
        best = None
        for dist in _DISTANCES:
            for d in _directions(pref):
                ha, va = _align(d)
                ann.xyann = tuple(dist * d)
                ann.set_ha(ha)
                ann.set_va(va)
                box = _box(ann, renderer).padded(pad)
                cost = _conflict(box, placed, limit) + 0.3 * _conflict(box, marks, None)
                if best is None or cost < best[0] - 1e-9:
                    best = (cost, dist, d, ha, va)
                if cost == 0.0:
                    break
            if best[0] == 0.0:
                break
        _, dist, d, ha, va = best
        ann.xyann = tuple(dist * d)
        ann.set_ha(ha)
        ann.set_va(va)
        if ann.arrow_patch is not None:
            ann.arrow_patch.set_visible(dist >= LEADER_MIN)
        placed.append(_box(ann, renderer).padded(pad))
