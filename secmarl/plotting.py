"""Matplotlib drawings of a scenario's partition (reused by the CLI, the environment and demos).

:func:`draw_partition` draws the regions on an ``Axes``: observation zones shaded with one tint
per symbol, initial regions green (hatched ``/``), secret regions red (hatched ``x``), obstacles
(label ``obs``) grey, region
names at the centroids and, if WTSs are given, the feasible transitions as arrows between
centroids.  Abstract scenarios are drawn as a graph with the regions on a circle.
Only ``matplotlib.figure.Figure`` is used (no pyplot), so no GUI backend is needed.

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

from secmarl._atomic import atomic_path
from secmarl.scenario import Scenario
from secmarl.wts import WTS

__all__ = ["draw_partition", "figure_of", "save_figure", "region_style", "OBSTACLE_LABEL"]

OBSTACLE_LABEL = "obs"
COLORS = {"initial": "#2ca02c", "secret": "#d62728", "obstacle": "#7f7f7f"}
HATCH = {"initial": "/", "secret": "x", "obstacle": ""}
_TINTS = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]


def region_style(scenario: Scenario) -> list[str | None]:
    """Per region: ``"obstacle"``, ``"secret"``, ``"initial"`` or ``None`` (first that applies)."""
    initial = {q for a in scenario.agents for q in a.initial}
    secret = {q for a in scenario.agents for q in a.secret}
    out: list[str | None] = []
    for r in scenario.regions:
        if OBSTACLE_LABEL in r.labels:
            out.append("obstacle")
        elif r.name in secret:
            out.append("secret")
        elif r.name in initial:
            out.append("initial")
        else:
            out.append(None)
    return out


def _positions(scenario: Scenario) -> np.ndarray:
    if scenario.workspace is not None and scenario.workspace.dim == 2:
        return np.array([r.polytope.centroid for r in scenario.regions])
    p = len(scenario.regions)
    ang = np.pi / 2 - 2 * np.pi * np.arange(p) / max(p, 1)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1)


def draw_partition(
    ax,
    scenario: Scenario,
    wts: Sequence[WTS] | None = None,
    *,
    agent: int | None = None,
    arrows: bool = True,
    names: bool = True,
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
        arrows between centroids.
    """
    from matplotlib.patches import Circle, FancyArrowPatch, Patch, Polygon

    geometric = scenario.workspace is not None
    if geometric and scenario.workspace.dim != 2:
        raise ValueError("only 2-D workspaces can be drawn")
    symbols = sorted({r.observation for r in scenario.regions})
    tint = {s: _TINTS[k % len(_TINTS)] for k, s in enumerate(symbols)}
    styles = region_style(scenario)
    pos = _positions(scenario)
    radius = 0.12
    for k, r in enumerate(scenario.regions):
        if geometric:

            def shape(r=r, **kw):
                return Polygon(r.polytope.vertices, closed=True, **kw)
        else:

            def shape(k=k, **kw):
                return Circle(pos[k], radius, **kw)

        ax.add_patch(shape(facecolor=tint[r.observation], alpha=0.22, edgecolor="none"))
        style = styles[k]
        if style == "obstacle":
            ax.add_patch(shape(facecolor=COLORS[style], alpha=0.7, edgecolor="none"))
        elif style is not None:
            ax.add_patch(shape(facecolor=COLORS[style], alpha=0.25, edgecolor="none"))
            ax.add_patch(
                shape(
                    fill=False,
                    hatch=HATCH[style],
                    edgecolor=COLORS[style],
                    linewidth=0.0,
                    alpha=0.8,
                )
            )
        ax.add_patch(shape(fill=False, edgecolor="black", linewidth=1.0))
        if names:
            ax.text(*pos[k], r.name, ha="center", va="center", fontsize=9, weight="bold")
    if arrows and wts is not None:
        pairs = set()
        for i, w in enumerate(wts):
            if agent is None or agent == i:
                pairs |= {(t.source, t.target) for t in w.transitions if t.source != t.target}
        extent = float(np.ptp(pos, axis=0).max()) if len(pos) > 1 else 1.0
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
                    color="#333333",
                    linewidth=0.6,
                    alpha=0.7,
                    shrinkA=0,
                    shrinkB=0,
                )
            )
    if geometric:
        lo, hi = scenario.workspace.bbox[:, 0], scenario.workspace.bbox[:, 1]
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xlabel("$x_1$")
        ax.set_ylabel("$x_2$")
    else:
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_axis_off()
    ax.set_aspect("equal")
    handles = [Patch(facecolor=COLORS[k], alpha=0.45, label=k) for k in COLORS if k in styles]
    handles += [Patch(facecolor=tint[s], alpha=0.18, label=f"observation {s}") for s in symbols]
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False
    )
    ax.set_title(scenario.name)
    return ax


def figure_of(scenario: Scenario, wts: Sequence[WTS] | None = None, **kwargs):
    """A new ``Figure`` with :func:`draw_partition` on one axes."""
    from matplotlib.figure import Figure

    if scenario.workspace is not None:
        w, h = np.ptp(scenario.workspace.bbox, axis=1)[:2]
        size = (7.0 + 2.0, 7.0 * h / w + 0.8)
    else:
        size = (7.0, 5.5)
    fig = Figure(figsize=size, layout="constrained")
    draw_partition(fig.add_subplot(), scenario, wts, **kwargs)
    return fig


def save_figure(fig, path: str | os.PathLike, dpi: int = 120) -> None:
    """Save ``fig`` atomically (temporary file in the same directory, then ``os.replace``)."""
    path = Path(path)
    suffix = path.suffix or ".png"
    with atomic_path(path, suffix=suffix) as tmp:
        fig.savefig(tmp, dpi=dpi, format=suffix.lstrip("."))
