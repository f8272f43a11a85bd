"""One palette and one set of marks for every secmarl figure.

Every picture secmarl draws (``scenario show --plot``, ``plan --plot``, the demo's
``trajectories.png``, ``timeline.png`` and ``episode.gif``, ``verify --plot``) takes its colours
and marks from here, so a reader learns them once:

* **regions**: the intruder's observation symbol is the *fill* (pale tints, one per symbol);
  a secret region is *hatched* in red; an obstacle (label ``obs``) is *grey* all over, as in
  the paper (its observation is written in its label), so every contact between regions, down
  to a single point, stays visible; an agent's initial region carries a green *start marker*;
* **agents**: one strong colour per agent (Okabe-Ito colour-blind-safe palette), never used for
  regions; the *real* agent is a wide solid line / filled marker, its *copy* (Type-A witness,
  Definition 5) a narrow dashed line with a white outline, drawn on top, and a hollow marker, in a
  darker shade of the same colour: where both paths coincide, the dashes run along the middle of
  the real path and both stay visible.

Examples
--------
>>> agent_colour(0) == AGENT_COLOURS[0]
True
>>> observation_colours(["y2", "y1"])["y1"] == OBSERVATION_TINTS[0]
True
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "AGENT_COLOURS",
    "OBSERVATION_TINTS",
    "SECRET_COLOUR",
    "SECRET_HATCH",
    "OBSTACLE_COLOUR",
    "INITIAL_COLOUR",
    "REAL_LINE",
    "COPY_LINE",
    "COPY_OUTLINE",
    "copy_effects",
    "light",
    "FONT_SIZE",
    "agent_colour",
    "copy_colour",
    "observation_colours",
]

AGENT_COLOURS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
"""Okabe-Ito colours, one per agent (cycled)."""

OBSERVATION_TINTS = ("#d9e6f2", "#fbe9c7", "#dcefd9", "#eadcf0", "#f2dede", "#e4e4e4", "#d6f0f0")
"""Pale fills, one per observation symbol (sorted symbols, cycled)."""

SECRET_COLOUR = "#c0392b"
SECRET_HATCH = "xx"
OBSTACLE_COLOUR = "#a3a3a3"
INITIAL_COLOUR = "#1a9641"
FONT_SIZE = 9

REAL_LINE = {"linestyle": "-", "linewidth": 3.2}
COPY_LINE = {"linestyle": (0, (3.5, 2.0)), "linewidth": 1.3}
COPY_OUTLINE = 2.6  # the copy line's white outline (line width), drawn under its dashes


def agent_colour(i: int) -> str:
    """The colour of agent ``i`` (0-based)."""
    return AGENT_COLOURS[i % len(AGENT_COLOURS)]


def copy_colour(i: int) -> tuple[float, float, float]:
    """The colour of agent ``i``'s copy: the agent's colour, darkened by 45 %."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(agent_colour(i))
    return (0.55 * r, 0.55 * g, 0.55 * b)


def observation_colours(symbols: Iterable[str]) -> dict[str, str]:
    """A fill per observation symbol (in sorted order, so every figure agrees)."""
    return {s: OBSERVATION_TINTS[k % len(OBSERVATION_TINTS)] for k, s in enumerate(sorted(symbols))}


def copy_effects() -> list:
    """Path effects of a copy line: a white outline under the dashes (visible on the real path)."""
    import matplotlib.patheffects as pe

    return [pe.Stroke(linewidth=COPY_OUTLINE, foreground="white", capstyle="butt"), pe.Normal()]


def light(colour, amount: float = 0.6) -> tuple[float, float, float]:
    """``colour`` mixed with ``amount`` of white (the fill of a real agent's wait circle)."""
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(colour)
    return (r + amount * (1 - r), g + amount * (1 - g), b + amount * (1 - b))
