"""Matplotlib drawings of a scenario's partition (reused by every secmarl figure).

:func:`draw_partition` draws the regions on an ``Axes`` in the style of :mod:`secmarl.plots.style`:
the intruder's observation symbol as the fill, secret regions hatched, obstacles (label
``obs``) grey all over as in the paper (its observation written in its label; every
outline is drawn over every fill, so contacts between regions stay visible, down to a single
point), and the initial regions as a green start marker -- so all four properties of a region
show at once.  With ``agent=i`` the
observations, secrets and initial regions are agent ``i``'s own (Definition 1 as extended in
Section 3.1: ``H_i``, ``Q_S^i``, ``Q_0^i``); without it, the scenario's defaults and every agent's
start.  Each region shows its name and its propositions (``L(q)``) away from the centroid, where
paths start and end.  If WTSs are given, the feasible transitions are drawn as arrows between
centroids and the self-loops as small loops under the centroids, both in the legend.  Abstract
scenarios are drawn as a graph with the regions on a circle.  Only
``matplotlib.figure.Figure`` is used (no pyplot), so no GUI backend is needed.

Examples
--------
>>> from secmarl.scenario import load_scenario
>>> fig = figure_of(load_scenario("two_drones"))
>>> len(fig.axes)
1
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from secmarl.abstraction.wts import WTS
from secmarl.plots import style
from secmarl.scenario import Scenario
from secmarl.util.atomic import atomic_path

__all__ = [
    "draw_partition",
    "figure_of",
    "save_figure",
    "region_style",
    "transition_handles",
    "handler_map",
    "partition_handles",
    "region_positions",
    "observation_of",
    "secret_of",
    "OBSTACLE_LABEL",
]

OBSTACLE_LABEL = "obs"
_ARROW_COLOUR = "#333333"


def observation_of(scenario: Scenario, agent: int | None = None) -> list[str]:
    """Observation symbol per region: agent ``agent``'s ``H_i``, or the scenario default."""
    if agent is None:
        return [r.observation for r in scenario.regions]
    return [scenario.agents[agent].observation[r.name] for r in scenario.regions]


def secret_of(scenario: Scenario, agent: int | None = None) -> list[bool]:
    """Secret flag per region: agent ``agent``'s ``Q_S^i``, or secret for any agent."""
    agents = scenario.agents if agent is None else [scenario.agents[agent]]
    secret = {q for a in agents for q in a.secret} | (
        {r.name for r in scenario.regions if r.secret} if agent is None else set()
    )
    return [r.name in secret for r in scenario.regions]


def _symbols(scenario: Scenario) -> list[str]:
    """Every observation symbol of the scenario (all agents), sorted."""
    out = {r.observation for r in scenario.regions}
    for a in scenario.agents:
        out |= set(a.observation.values())
    return sorted(out)


def region_style(scenario: Scenario) -> list[str | None]:
    """Per region: ``"obstacle"``, ``"secret"``, ``"initial"`` or ``None`` (first that applies)."""
    initial = {q for a in scenario.agents for q in a.initial}
    secret = secret_of(scenario)
    out: list[str | None] = []
    for k, r in enumerate(scenario.regions):
        if OBSTACLE_LABEL in r.labels:
            out.append("obstacle")
        elif secret[k]:
            out.append("secret")
        elif r.name in initial:
            out.append("initial")
        else:
            out.append(None)
    return out


def region_positions(scenario: Scenario) -> np.ndarray:
    """Where paths go through each region: the centroid (2-D) or a point on a circle (abstract)."""
    if scenario.workspace is not None and scenario.workspace.dim == 2:
        return np.array([r.polytope.centroid for r in scenario.regions])
    p = len(scenario.regions)
    ang = np.pi / 2 - 2 * np.pi * np.arange(p) / max(p, 1)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _label_point(poly, fraction: float = 0.55) -> np.ndarray:
    """A point inside ``poly`` towards its top-left vertex: labels clear of the centroid."""
    c = np.asarray(poly.centroid, dtype=float)
    v = np.asarray(poly.vertices, dtype=float)
    top = v[np.lexsort((v[:, 0], -v[:, 1]))[0]]  # highest vertex, leftmost among ties
    left = v[np.lexsort((-v[:, 1], v[:, 0]))[0]]  # leftmost vertex, highest among ties
    corner = top if top[0] - c[0] <= 1e-9 else left
    return c + fraction * (corner - c)


def _corner_point(poly, fraction: float = 0.85) -> np.ndarray:
    """A point inside ``poly`` towards its bottom-left vertex (the start marker's place)."""
    c = np.asarray(poly.centroid, dtype=float)
    v = np.asarray(poly.vertices, dtype=float)
    return c + fraction * (v[np.argmin(v[:, 0] + v[:, 1])] - c)


def _shape(scenario, k, pos, radius, **kw):
    from matplotlib.patches import Circle, Polygon

    if scenario.workspace is not None:
        return Polygon(scenario.regions[k].polytope.vertices, closed=True, **kw)
    return Circle(pos[k], radius, **kw)


def draw_partition(
    ax,
    scenario: Scenario,
    wts: Sequence[WTS] | None = None,
    *,
    agent: int | None = None,
    arrows: bool = True,
    names: bool = True,
    legend: bool = True,
    title: str | None = None,
    start: bool = True,
):
    """Draw ``scenario`` on the matplotlib ``ax``; returns ``ax``.

    Parameters
    ----------
    ax
        A matplotlib ``Axes``.
    scenario
        Geometric 2-D or abstract scenario (others raise ``ValueError``).
    wts
        If given, feasible transitions (of ``agent``, or of any agent if ``None``) are drawn as
        arrows between centroids, self-loops as small loops under the centroid.
    agent
        Draw agent ``agent``'s observations, secrets and initial regions (default: the
        scenario's, and every agent's start).
    arrows, names
        Draw the transitions (needs ``wts``) / the region names and propositions.
    legend
        Put the region legend (:func:`partition_handles`) right of the axes.
    title
        Axes title (default: the scenario's name).
    start
        Mark the initial regions with the start marker.
    """
    import matplotlib.patheffects as pe
    from matplotlib.patches import FancyArrowPatch

    geometric = scenario.workspace is not None
    if geometric and scenario.workspace.dim != 2:
        raise ValueError("only 2-D workspaces can be drawn")
    tint = style.observation_colours(_symbols(scenario))
    obs = observation_of(scenario, agent)
    secret = secret_of(scenario, agent)
    pos = region_positions(scenario)
    radius = 0.14
    halo = [pe.withStroke(linewidth=2.5, foreground="white")]
    extra_handles: list = []
    for k, r in enumerate(scenario.regions):
        obstacle = OBSTACLE_LABEL in r.labels
        fill = style.OBSTACLE_COLOUR if obstacle else tint[obs[k]]  # grey all over, as the paper
        ax.add_patch(_shape(scenario, k, pos, radius, facecolor=fill, edgecolor="none"))
        if secret[k]:
            ax.add_patch(
                _shape(
                    scenario,
                    k,
                    pos,
                    radius,
                    fill=False,
                    hatch=style.SECRET_HATCH,
                    edgecolor=style.SECRET_COLOUR,
                    linewidth=0.0,
                    alpha=0.55,
                )
            )
    for k, r in enumerate(scenario.regions):  # outlines over every fill: contacts stay visible
        ax.add_patch(
            _shape(scenario, k, pos, radius, fill=False, edgecolor="black", lw=1.0, zorder=1.5)
        )
        if names:
            obstacle = OBSTACLE_LABEL in r.labels
            props = sorted(r.labels)
            text = r.name + ("\n" + ", ".join(props) if props else "")
            if obstacle:  # the fill is grey: say what the intruder observes here
                text += f"\nobservation {obs[k]}"
            where = pos[k]
            if geometric and obstacle:  # its longer label about the centre, above its self-loop
                where = pos[k] + np.array([0.0, 0.05 * float(np.ptp(scenario.workspace.bbox[1]))])
            elif geometric:
                where = _label_point(r.polytope)
            if not geometric:
                where = pos[k] * (1.0 + 1.9 * radius)  # outside the node, away from the centre
            ax.text(
                *where,
                text,
                ha="center",
                va="center",
                fontsize=style.FONT_SIZE - 1,
                weight="bold",
                color="black",
                linespacing=1.0,
                zorder=6,
                path_effects=halo,
            )
    if start:
        chosen = scenario.agents if agent is None else [scenario.agents[agent]]
        initial = sorted({scenario.region_index(q) for a in chosen for q in a.initial})
        where = np.array(
            [
                _corner_point(scenario.regions[k].polytope) if geometric else pos[k] * 0.8
                for k in initial
            ]
        ).reshape(-1, 2)
        ax.plot(
            where[:, 0],
            where[:, 1],
            ls="none",
            marker="s",
            ms=9,
            mfc=style.INITIAL_COLOUR,
            mec="white",
            mew=1.2,
            zorder=4.5,
        )
    if arrows and wts is not None:
        pairs, loops = set(), set()
        for i, w in enumerate(wts):
            if agent is None or agent == i:
                pairs |= {(t.source, t.target) for t in w.transitions if t.source != t.target}
                loops |= {t.source for t in w.transitions if t.source == t.target}
        extent = float(np.ptp(pos, axis=0).max()) if len(pos) > 1 else 1.0
        arrow = {"color": _ARROW_COLOUR, "linewidth": 0.6, "alpha": 0.7, "shrinkA": 0, "shrinkB": 0}
        for s, t in sorted(pairs):
            a, b = pos[s], pos[t]
            length = max(float(np.linalg.norm(b - a)), 1e-12)
            d = (b - a) / length
            gap = min(0.035 * extent, 0.2 * length) if geometric else radius * 1.05
            ax.add_patch(
                FancyArrowPatch(
                    a + gap * d,
                    b - gap * d,
                    arrowstyle="-|>",
                    mutation_scale=8,
                    connectionstyle="arc3,rad=0.12",
                    **arrow,
                )
            )
        for k in sorted(loops):  # a self-loop: a small circle hanging under the centroid
            r = (0.02 * extent) if geometric else 0.5 * radius
            c = pos[k] + (np.array([0.0, -1.9 * r]) if geometric else pos[k] * 2.2 * radius)
            ax.add_patch(
                FancyArrowPatch(path=_loop_path(c, r), arrowstyle="-|>", mutation_scale=7, **arrow)
            )
        if legend:
            extra_handles = transition_handles(bool(pairs), bool(loops))
    if geometric:
        lo, hi = scenario.workspace.bbox[:, 0], scenario.workspace.bbox[:, 1]
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("$x_1$")
        ax.set_ylabel("$x_2$")
    else:
        ax.set_xlim(-1.5, 1.5)
        ax.set_ylim(-1.5, 1.5)
        ax.set_axis_off()
    ax.set_aspect("equal")
    if legend:
        ax.legend(
            handles=partition_handles(scenario, agent) + extra_handles,
            handler_map=handler_map(extra_handles),
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=style.FONT_SIZE - 1,
            frameon=False,
        )
    ax.set_title(scenario.name if title is None else title, fontsize=style.FONT_SIZE + 1)
    return ax


def partition_handles(scenario: Scenario, agent: int | None = None) -> list:
    """Legend handles of :func:`draw_partition`: observations, secret, obstacle, start."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    tint = style.observation_colours(_symbols(scenario))
    used = sorted(set(observation_of(scenario, agent)))
    who = "" if agent is None else f" of {scenario.agents[agent].name}"
    handles = [
        Patch(facecolor=tint[s], edgecolor="black", lw=0.5, label=f"observation {s}") for s in used
    ]
    if any(secret_of(scenario, agent)):
        handles.append(
            Patch(
                facecolor="white",
                hatch=style.SECRET_HATCH,
                edgecolor=style.SECRET_COLOUR,
                lw=0.5,
                label=f"secret{who}",
            )
        )
    if any(OBSTACLE_LABEL in r.labels for r in scenario.regions):
        handles.append(
            Patch(
                facecolor=style.OBSTACLE_COLOUR,
                edgecolor="black",
                lw=0.5,
                label=f"obstacle ({OBSTACLE_LABEL})",
            )
        )
    handles.append(
        Line2D(
            [],
            [],
            ls="none",
            marker="s",
            ms=8,
            mfc=style.INITIAL_COLOUR,
            mec="white",
            label=f"initial region{who}",
        )
    )
    return handles


def _loop_path(centre: np.ndarray, r: float):
    """A circle of radius ``r`` about ``centre``, open at its top right (where the arrow ends)."""
    from matplotlib.path import Path

    ang = np.radians(np.linspace(60.0, 60.0 - 300.0, 40))
    return Path(centre + r * np.stack([np.cos(ang), np.sin(ang)], axis=1))


def transition_handles(moves: bool = True, loops: bool = True) -> list:
    """Legend handles of the drawn transitions: moves between regions and self-loops."""
    from matplotlib.legend_handler import HandlerPatch
    from matplotlib.patches import FancyArrowPatch

    class _Arrow(HandlerPatch):
        def __init__(self, rad: float) -> None:
            super().__init__()
            self.rad = rad

        def create_artists(self, legend, orig, x0, y0, width, height, fontsize, trans):
            y = y0 + height / 2
            kw = {"arrowstyle": "-|>", "mutation_scale": 8, "color": _ARROW_COLOUR}
            kw |= {"linewidth": 0.8, "transform": trans}
            if self.rad:
                r = 0.42 * height
                p = FancyArrowPatch(path=_loop_path(np.array([x0 + width / 2, y]), r), **kw)
            else:
                p = FancyArrowPatch((x0, y), (x0 + width, y), shrinkA=0, shrinkB=0, **kw)
            return [p]

    out = []
    if moves:
        h = FancyArrowPatch((0, 0), (1, 0), label="transition (feasibility proven by a QP)")
        out.append((h, _Arrow(0.0)))
    if loops:
        h = FancyArrowPatch((0, 0), (1, 0), label="self-loop: may stay (QP-checked)")
        out.append((h, _Arrow(-1.6)))
    for h, handler in out:
        h.secmarl_handler = handler  # read by handler_map
    return [h for h, _ in out]


def handler_map(handles) -> dict:
    """The legend ``handler_map`` for ``handles`` (the transition arrows draw as arrows)."""
    return {h: h.secmarl_handler for h in handles if hasattr(h, "secmarl_handler")}


def figure_of(scenario: Scenario, wts: Sequence[WTS] | None = None, **kwargs):
    """A new ``Figure`` with :func:`draw_partition` on one axes."""
    from matplotlib.figure import Figure

    if scenario.workspace is not None:
        w, h = np.ptp(scenario.workspace.bbox, axis=1)[:2]
        size = (7.0 + 2.2, 7.0 * h / w + 0.8)
    else:
        size = (7.5, 5.5)
    fig = Figure(figsize=size, layout="constrained")
    draw_partition(fig.add_subplot(), scenario, wts, **kwargs)
    from secmarl.plots.labels import finish

    finish(fig)  # the legend inside the figure, the layout frozen
    return fig


def save_figure(fig, path: str | os.PathLike, dpi: int = 120) -> None:
    """Save ``fig`` atomically (temporary file in the same directory, then ``os.replace``)."""
    path = Path(path)
    suffix = path.suffix or ".png"
    with atomic_path(path, suffix=suffix) as tmp:
        fig.savefig(tmp, dpi=dpi, format=suffix.lstrip("."))
