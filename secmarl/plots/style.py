"""One palette and one set of marks for every secmarl figure.

Every picture secmarl draws (``scenario show --plot``, ``plan --plot``, the demo's
``trajectories.png``, ``timeline.png`` and ``episode.gif``, ``verify --plot``) takes its colours
and marks from here, so a reader learns them once:

* **regions**: the intruder's observation symbol is the *fill* (pale tints, one per symbol);
  a secret region is *hatched* in red; an obstacle (label ``obs``) is a *solid* dark inset
  (the observation fill stays visible around it); an agent's initial region carries a green
  *start marker*;
* **agents**: one strong colour per agent (Okabe-Ito colour-blind-safe palette), never used for
  regions; the *real* agent is a solid line / filled marker, its *copy* (Type-A witness,
  Definition 5) a dashed line / hollow marker in a darker shade of the same colour.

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
OBSTACLE_COLOUR = "#4d4d4d"
INITIAL_COLOUR = "#1a9641"
FONT_SIZE = 9

REAL_LINE = {"linestyle": "-", "linewidth": 2.0}
COPY_LINE = {"linestyle": (0, (4, 2)), "linewidth": 1.6}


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
