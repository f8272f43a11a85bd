"""Real and copy trajectories over the partition, per agent (the paper's Figure 2).

One panel per agent shows the partition as that agent sees it (:func:`secmarl.plots.partition.
draw_partition` with ``agent=i``), its real trajectory (solid, the agent's colour) and, for
Type-A plans, its copy (dashed, darker).  Read along a path:

* an arrowhead where the agent crosses into the next region, with the switching time(s) in
  seconds beside it (several passes of the same move share one label);
* a circle where the agent waits in a region for at least one whole step (a self-loop: a copy
  that never moves would otherwise be invisible); filled for the real agent, hollow for the copy;
* a diamond where the suffix lap starts (the run repeats from there forever);
* a cross where a path is inside an obstacle.  For a copy this is allowed: Definition 5 asks
  the copy only to be a path of ``T_g`` with the real run's observations (and out of the
  secrets when the real agent is in one); the task ``G !obs`` binds the real run alone.

:func:`trajectories_figure` draws one set of paths (the demo's ``trajectories.png``, ``secmarl
plan --plot``); :func:`comparison_figure` draws several side by side (``secmarl plan --plot F
--compare-with PLAN.json``: the paper's plan against the optimum).

Examples
--------
>>> import numpy as np
>>> from secmarl.scenario import load_scenario
>>> sc = load_scenario("two_drones")
>>> q4, q6 = (sc.regions[sc.region_index(q)].polytope.centroid for q in ("q4", "q6"))
>>> t = np.arange(5) * 1.0
>>> line = q4 + np.linspace(0, 1, 5)[:, None] * (q6 - q4)  # centroid to centroid
>>> x = np.stack([line, np.repeat(q4[None], 5, axis=0)], axis=1)  # drone 2 stays
>>> [(e.sample, sc.regions[e.source].name, sc.regions[e.target].name)
...  for e in crossings(sc, x[:, 0])]
[(3, 'q4', 'q6')]
>>> fig = trajectories_figure(sc, PathSet("demo", t, x))
>>> [ax.get_title() for ax in fig.axes]
['(a) drone_1: real', '(b) drone_2: real']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from secmarl.plots import style
from secmarl.plots.labels import finish
from secmarl.plots.partition import OBSTACLE_LABEL, draw_partition, partition_handles
from secmarl.scenario import Scenario

__all__ = [
    "PathSet",
    "Crossing",
    "crossings",
    "locate_path",
    "draw_agent_paths",
    "trajectories_figure",
    "comparison_figure",
    "plan_title",
    "lap_note",
]

_MERGE = 0.06  # crossings of the same move closer than this fraction of the workspace share a label
_MAX_TIMES = 3  # times listed per label before "..."


@dataclass(frozen=True, eq=False)
class PathSet:
    """The trajectories of one plan or rollout.

    Attributes
    ----------
    label : str
        Column title (e.g. ``"optimum, J = 18.8"``).
    t : ndarray, shape (T,)
        Sample times.
    x : ndarray, shape (T, M, n)
        Real agents' states.
    copy_x : ndarray, shape (T, M, n), or None
        Copy agents' states (Type-A).
    loop : int or None
        Sample where the (first) suffix lap starts.
    period : float or None
        Duration of one suffix lap (switching times that repeat every lap are labelled once,
        as ``t + Pk``).
    """

    label: str
    t: np.ndarray
    x: np.ndarray
    copy_x: np.ndarray | None = None
    loop: int | None = None
    period: float | None = None


@dataclass(frozen=True)
class Crossing:
    """The agent enters region ``target`` from ``source`` at sample ``sample``."""

    sample: int
    source: int
    target: int


def locate_path(scenario: Scenario, x: np.ndarray) -> np.ndarray:
    """Region of every sample of one agent's path ``x`` (T, n); ``-1`` outside the workspace.

    A sample on a shared facet keeps the previous sample's region (the rule of
    ``docs/architecture.md``).
    """
    x = np.asarray(x, dtype=float)
    member = np.stack([r.polytope.contains(x, 1e-9) for r in scenario.regions], axis=1)
    first = np.where(member.any(axis=1), member.argmax(axis=1), -1)
    out = first.copy()
    ambiguous = np.nonzero(member.sum(axis=1) > 1)[0]
    for k in ambiguous:
        if k > 0 and out[k - 1] >= 0 and member[k, out[k - 1]]:
            out[k] = out[k - 1]
    return out


def crossings(scenario: Scenario, x: np.ndarray) -> list[Crossing]:
    """Every region switch along one agent's path ``x`` (T, n)."""
    r = locate_path(scenario, x)
    ks = np.nonzero((r[1:] != r[:-1]) & (r[1:] >= 0) & (r[:-1] >= 0))[0] + 1
    return [Crossing(int(k), int(r[k - 1]), int(r[k])) for k in ks]


def _fmt_times(times: list[float], loop_time: float | None, period: float | None) -> str:
    """``"2, 10 s"``; times on the suffix lap once, as ``"30 s + 8k"``."""
    plain, lap = [], []
    for t in sorted(times):
        periodic = period is not None and loop_time is not None and t >= loop_time - 1e-9
        if periodic:
            if not any(abs((t - u) / period - round((t - u) / period)) < 1e-3 for u in lap):
                lap.append(t)
        else:
            plain.append(t)
    parts = [f"{t:.3g}" for t in plain[:_MAX_TIMES]] + (["..."] if len(plain) > _MAX_TIMES else [])
    text = ", ".join(parts) + (" s" if parts else "")
    if lap:
        text += ("; " if parts else "") + ", ".join(f"{t:.3g}" for t in lap) + f" s + {period:.3g}k"
    return text


def _direction(x: np.ndarray, k: int) -> np.ndarray:
    a, b = x[max(k - 1, 0)], x[min(k + 1, len(x) - 1)]
    d = b - a
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-12 else np.array([1.0, 0.0])


def _draw_moves(ax, scenario, paths, x, colour, extent, *, times: bool) -> list:
    """Arrowheads at every crossing; one time label per crossing place.

    Crossings of the same facet (either direction) closer than ``_MERGE * extent`` share a
    label with one line per direction, ``"-> q6: 2, 34 s"``, first put on the side of the first
    move's left that has more room.  Returns the labels with that preferred side, for
    :func:`secmarl.plots.labels.finish` to move clear of every other text.
    """
    t = np.asarray(paths.t, dtype=float)
    loop_time = None if paths.loop is None else float(t[paths.loop])
    names = [r.name for r in scenario.regions]
    groups: list[dict] = []
    for c in crossings(scenario, x):
        p, d = x[c.sample], _direction(x, c.sample)
        on_facet = bool(scenario.regions[c.target].polytope.contains(x[c.sample - 1], 1e-6))
        tc = float(t[c.sample - 1] if on_facet else t[c.sample])  # the sample on the facet
        ax.annotate(
            "",
            xy=p + 0.012 * extent * d,
            xytext=p - 0.012 * extent * d,
            arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 0, "mutation_scale": 13},
            zorder=5,
        )
        pair = frozenset((c.source, c.target))
        for g in groups:
            if g["pair"] == pair and np.linalg.norm(g["at"] - p) < _MERGE * extent:
                g["times"].setdefault(c.target, []).append(tc)
                break
        else:
            groups.append({"pair": pair, "at": p, "dir": d, "times": {c.target: [tc]}})
    if not times:
        return []
    lo, hi = scenario.workspace.bbox[:2, 0], scenario.workspace.bbox[:2, 1]
    labels = []
    for g in groups:
        p, d = g["at"], g["dir"]
        lines = [
            (f"\u2192{names[q]}: " if len(g["times"]) > 1 else "")
            + _fmt_times(ts, loop_time, paths.period)
            for q, ts in sorted(g["times"].items(), key=lambda kv: min(kv[1]))
        ]
        width = 0.0125 * extent * max(len(line) for line in lines)  # a rough text width
        normal = np.array([-d[1], d[0]])  # left of the direction of travel
        room_left, room_right = p[0] - lo[0], hi[0] - p[0]
        if (normal[0] < 0 and room_left < width and room_right > room_left) or (
            normal[0] > 0 and room_right < width and room_left > room_right
        ):
            normal = -normal  # no room on that side of the map: the other side
        if abs(normal[0]) >= abs(normal[1]):
            ha, va = ("left" if normal[0] > 0 else "right"), "center"
        else:
            ha, va = "center", ("bottom" if normal[1] > 0 else "top")
        ann = ax.annotate(
            "\n".join(lines),
            xy=p,
            xytext=tuple(7 * normal),
            textcoords="offset points",
            ha=ha,
            va=va,
            fontsize=style.FONT_SIZE - 2,
            color=colour,
            zorder=7,
            linespacing=1.1,
            bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.85},
            arrowprops={"arrowstyle": "-", "color": colour, "lw": 0.7, "shrinkA": 0, "shrinkB": 2},
        )
        ann.arrow_patch.set_visible(False)  # a leader line only if the label moves away
        labels.append((ann, tuple(normal)))
    return labels


def _waits(scenario, t, x, min_wait: float) -> list[tuple[int, int]]:
    """``(sample, steps)`` where the path stays in one region longer than ``min_wait`` s."""
    r = locate_path(scenario, x)
    cuts = [0] + [c.sample for c in crossings(scenario, x)] + [len(x)]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b - a < 2 or r[a] < 0:
            continue
        dur = float(t[b - 1] - t[a]) + (float(t[1] - t[0]) if len(t) > 1 else 0.0)
        if dur >= min_wait:
            c = scenario.regions[r[a]].polytope.centroid
            k = a + int(np.argmin(np.linalg.norm(x[a:b] - c, axis=1)))
            out.append((k, dur))
    return out


_COPY_IN_OBSTACLE = (
    "copy in the obstacle: allowed\n(Def. 5 asks the copy only for\nequal observations;"
    " G !obs\nbinds the real run)"
)
_COPY_IN_SECRET = (
    "copy in a secret region: allowed\n(Def. 5 keeps the copy out of\nthe secrets only while"
    " the\nreal agent is in one)"
)


def draw_agent_paths(ax, scenario: Scenario, agent: int, paths: PathSet, *, legend: bool = True):
    """One agent's panel: partition, real and copy path, moves, waits, lap start, obstacles.

    Returns
    -------
    dict
        ``{"copy_in_obstacle": bool, "real_in_obstacle": bool, "copy_in_secret": bool,
        "handles": list, "labels": list, "markers": list}``: what the panel had to mark, its
        legend handles, its switching-time labels (``(annotation, preferred direction)``) and
        its marker lines (for :func:`secmarl.plots.labels.finish` to keep the labels off).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from secmarl.plots.partition import secret_of

    draw_partition(ax, scenario, agent=agent, arrows=False, legend=False, title="")
    lo, hi = scenario.workspace.bbox[:2, 0], scenario.workspace.bbox[:2, 1]
    extent = float(np.max(hi - lo))
    colour, ccolour = style.agent_colour(agent), style.copy_colour(agent)
    t = np.asarray(paths.t, dtype=float)
    x = np.asarray(paths.x, dtype=float)[:, agent, :2]
    cx = None if paths.copy_x is None else np.asarray(paths.copy_x, dtype=float)[:, agent, :2]
    step = scenario.control.horizon if scenario.control is not None else 1.0
    obstacle = [OBSTACLE_LABEL in r.labels for r in scenario.regions]
    secret = secret_of(scenario, agent)
    handles = []
    name = scenario.agents[agent].name
    flags = {"copy_in_obstacle": False, "real_in_obstacle": False, "copy_in_secret": False}
    labels: list = []
    markers: list = []
    for who, xs, col, line, fill in (
        ("real", x, colour, style.REAL_LINE, style.light(colour)),
        ("copy", cx, ccolour, style.COPY_LINE, "none"),
    ):
        if xs is None:
            continue
        copy = who == "copy"
        effects = style.copy_effects() if copy else None
        # the copy on top of the real path: narrow dashes along the middle of the wide line
        ax.plot(
            xs[:, 0], xs[:, 1], color=col, zorder=3.5 if copy else 3, path_effects=effects, **line
        )
        handles.append(
            Line2D([], [], color=col, label=f"{name} {who}", path_effects=effects, **line)
        )
        labels += _draw_moves(ax, scenario, paths, xs, col, extent, times=not copy)
        waits = _waits(scenario, t, xs, 1.5 * step)
        if waits:
            k = [w[0] for w in waits]
            mk = {"marker": "o", "ms": 15 if copy else 12, "mec": col, "mew": 1.8}
            z = 4.4 if copy else 4.3
            markers += ax.plot(xs[k, 0], xs[k, 1], ls="none", mfc=fill, zorder=z, **mk)
            handles.append(
                Line2D([], [], ls="none", mfc=fill, label=f"{who} waits (self-loop)", **mk)
            )
        region = locate_path(scenario, xs)
        inside = np.array([r >= 0 and obstacle[r] for r in region])
        if inside.any():
            flags[f"{who}_in_obstacle"] = True
            enter = np.nonzero(inside & ~np.concatenate([[False], inside[:-1]]))[0]
            mk = {"marker": "X", "ms": 10, "mfc": "white" if copy else "#e31a1c"}
            markers += ax.plot(xs[enter, 0], xs[enter, 1], ls="none", mec=col, zorder=4.7, **mk)
            text = _COPY_IN_OBSTACLE if copy else "real run in the obstacle"
            handles.append(Line2D([], [], ls="none", mec=col, label=text, **mk))
        if copy and any(r >= 0 and secret[r] for r in region):
            flags["copy_in_secret"] = True
            handles.append(
                Patch(
                    facecolor="white",
                    hatch=style.SECRET_HATCH,
                    edgecolor=col,
                    linestyle=style.COPY_LINE["linestyle"],
                    lw=1.2,
                    label=_COPY_IN_SECRET,
                )
            )
    start = {"marker": "^", "ms": 9, "mfc": colour, "mec": "black", "mew": 1.0}
    markers += ax.plot(*x[0], ls="none", zorder=4.8, **start)
    handles.append(Line2D([], [], ls="none", label="start (t = 0)", **start))
    if paths.loop is not None and 0 < paths.loop < len(x):
        mk = {"marker": "D", "ms": 7, "mfc": "white", "mec": colour, "mew": 1.8}
        markers += ax.plot(*x[paths.loop], ls="none", zorder=4.9, **mk)
        handles.append(Line2D([], [], ls="none", label="suffix lap starts (repeats forever)", **mk))
    handles.append(
        Line2D(
            [],
            [],
            ls="none",
            marker=r"$\rightarrow$",
            ms=12,
            color=colour,
            label="move, at the switching time"
            + ("" if paths.period is None else "\n(+ Pk: on every suffix lap)"),
        )
    )
    flags["handles"] = handles + partition_handles(scenario, agent)
    flags["labels"] = labels
    flags["markers"] = markers
    if legend:
        ax.legend(
            handles=flags["handles"],
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=style.FONT_SIZE - 1,
            frameon=False,
        )
    return flags


def _panel_size(scenario: Scenario, width: float) -> float:
    w, h = np.ptp(scenario.workspace.bbox, axis=1)[:2]
    return width * h / w


def lap_note(paths: PathSet) -> str:
    """``"lap from t = 28 s, every 8 s"`` (empty without a loop)."""
    if paths.loop is None:
        return ""
    note = f"lap from t = {float(paths.t[paths.loop]):.3g} s"
    return note + ("" if paths.period is None else f", every {paths.period:.3g} s")


def trajectories_figure(scenario: Scenario, paths: PathSet, *, title: str | None = None):
    """One panel per agent with :func:`draw_agent_paths`; a ``Figure``."""
    from matplotlib.figure import Figure

    _check(scenario)
    M = paths.x.shape[1]
    fig = Figure(figsize=(10.0, M * (_panel_size(scenario, 6.4) + 0.7) + 0.4), layout="constrained")
    labels, markers = [], []
    for i in range(M):
        ax = fig.add_subplot(M, 1, i + 1)
        drawn = draw_agent_paths(ax, scenario, i, paths)
        labels += drawn["labels"]
        markers += drawn["markers"]
        kind = "real and copy" if paths.copy_x is not None else "real"
        note = lap_note(paths)
        ax.set_title(
            f"({chr(97 + i)}) {scenario.agents[i].name}: {kind}" + (f"; {note}" if note else ""),
            fontsize=style.FONT_SIZE + 1,
        )
    if title:
        fig.suptitle(title, fontsize=style.FONT_SIZE + 2)
    finish(fig, labels, markers)
    return fig


def comparison_figure(scenario: Scenario, columns: Sequence[PathSet], *, title: str | None = None):
    """Several :class:`PathSet` side by side (one column each, one row per agent)."""
    from matplotlib.figure import Figure

    _check(scenario)
    M, C = columns[0].x.shape[1], len(columns)
    width = 5.6
    fig = Figure(
        figsize=(C * width + 2.8, M * (_panel_size(scenario, width) + 0.8) + 0.5),
        layout="constrained",
    )
    labels, markers = [], []
    for i in range(M):
        union: dict[str, object] = {}  # the row's legend: every mark of any column, once
        for j, paths in enumerate(columns):
            ax = fig.add_subplot(M, C, i * C + j + 1)
            drawn = draw_agent_paths(ax, scenario, i, paths, legend=False)
            labels += drawn["labels"]
            markers += drawn["markers"]
            for h in drawn["handles"]:
                union.setdefault(h.get_label(), h)
            ax.set_title(
                f"({chr(97 + i * C + j)}) {scenario.agents[i].name}, {paths.label}"
                + (f"\n{lap_note(paths)}" if paths.loop is not None else ""),
                fontsize=style.FONT_SIZE + 1,
            )
            if j:
                ax.set_ylabel("")
        ax.legend(
            handles=list(union.values()),
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=style.FONT_SIZE - 1,
            frameon=False,
        )
    if title:
        fig.suptitle(title, fontsize=style.FONT_SIZE + 2)
    finish(fig, labels, markers)
    return fig


def plan_title(name: str, plan) -> str:
    """``"name: security AB, J = ... = beta J_prefix + (1 - beta) J_suffix"`` of a plan."""
    b = plan.beta
    return (
        f"{name}: security {plan.security}, J = {plan.cost:.4g} = {b:g} x {plan.prefix_cost:.4g}"
        f" (prefix) + {1 - b:g} x {plan.suffix_cost:.4g} (suffix lap)"
    )


def _check(scenario: Scenario) -> None:
    if scenario.workspace is None or scenario.workspace.dim != 2:
        raise ValueError("trajectories can be drawn for 2-D geometric scenarios only")
