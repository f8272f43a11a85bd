"""The cells of the timeline figures (:mod:`secmarl.plots.timeline`, ``timeline_mixture``)."""

from __future__ import annotations

from secmarl.plots import style

__all__ = ["cell"]


def cell(ax, x, y, text, fill, *, secret=False, frame=None, bold=False) -> None:
    """A labelled cell of a timeline at ``(x, y)``: filled, hatched when ``secret``, framed in
    ``frame`` (a colour) when given, the text haloed in white so it stays legible."""
    from matplotlib.patches import Rectangle

    ax.add_patch(
        Rectangle((x - 0.45, y - 0.4), 0.9, 0.8, facecolor=fill, edgecolor="#888888", lw=0.5)
    )
    if secret:
        ax.add_patch(
            Rectangle(
                (x - 0.45, y - 0.4),
                0.9,
                0.8,
                fill=False,
                hatch=style.SECRET_HATCH,
                edgecolor=style.SECRET_COLOUR,
                lw=0.0,
                alpha=0.6,
            )
        )
    if frame is not None:
        ax.add_patch(
            Rectangle((x - 0.42, y - 0.37), 0.84, 0.74, fill=False, edgecolor=frame, lw=2.0)
        )
    import matplotlib.patheffects as pe

    ax.text(
        x,
        y,
        text,
        ha="center",
        va="center",
        fontsize=style.FONT_SIZE - 1,
        weight="bold" if bold else "normal",
        path_effects=[pe.withStroke(linewidth=2.2, foreground="white")],
        zorder=5,
    )
