"""Rendering of the drone environment with matplotlib (``rgb_array`` and ``human``).

The picture (colours and marks of :mod:`secmarl.plots.style`): on the left the partition as
:func:`secmarl.plots.partition.draw_partition` draws it (observation as fill, secret hatched,
obstacle solid, start marked), the drones as filled dots with their trails and, optionally, the copy
agents (hollow circles with dashed trails, e.g. the reference plan's copy trajectory passed as
``render_copies``); on the right, outside the map, the legend (one colour per drone, real vs
copy marks, region kinds) and the status box, in words: the time, the task's progress (accepting
visits of the task automaton so far; which of the propositions the task asks for have held at
some time so far and which not yet), each drone's region and its copy's region (``copy = real`` when
they coincide) and -- when the environment is wrapped in
:class:`~secmarl.envs.intruder.IntruderObservationWrapper` -- what the intruder sees and its
candidate regions for the copy (the regions a copy could be in, given everything it saw).  The
title names the scenario, the time and the online security verdict so far.  Markers that would
sit on one point (both drones at the start) are drawn a few points apart, and the status box
says so.  ``rgb_array`` frames are ``1160 x 460`` pixels.

The static background is drawn once; each frame restores it and draws only the moving artists
(matplotlib blitting), so ``rgb_array`` frames cost a few milliseconds.
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

from secmarl.plots import style

__all__ = ["Renderer", "DRONE_COLOURS", "FRAME_SIZE", "task_goals"]

DRONE_COLOURS = style.AGENT_COLOURS
FRAME_SIZE = (11.6, 4.6)  # inches; at 100 dpi: 1160 x 460 pixels
SPREAD = 5.0  # points: markers on one point are drawn this far from it, around a circle
_WIDTH = 42  # characters per status line (the side panel's width in the monospace font)


def task_goals(ltl: str) -> list[str]:
    """The propositions the task asks for: those with a positive occurrence in its NNF.

    >>> task_goals("G F (scan_1 & F encode_1) & G !obs")
    ['scan_1', 'encode_1']
    """
    from secmarl.ltl.formula import nnf
    from secmarl.ltl.parser import parse

    f = nnf(parse(ltl))
    out = {f.name} if f.op == "ap" else set()
    for g in f.subformulas():
        out |= {a.name for a in g.args if a.op == "ap" and g.op != "not"}
    return sorted(out, key=lambda a: (ltl.find(a), a))  # in the task's order


class Renderer:
    """Draws frames of a ``secure_drones`` environment.

    Parameters
    ----------
    env : raw_env
        The (unwrapped) environment.
    human : bool
        Show the frames in a window instead of returning arrays.
    trail : int
        Number of past samples drawn as each drone's trail.
    """

    def __init__(self, env: Any, *, human: bool = False, trail: int = 200) -> None:
        from secmarl.plots.partition import draw_partition, partition_handles

        self.human = human
        self.trail = int(trail)
        if env.n != 2:
            raise ValueError(f"rendering draws 2-D workspaces; this one has n = {env.n}")
        if human:
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig = plt.figure(figsize=FRAME_SIZE)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=FRAME_SIZE, dpi=100)
            FigureCanvasAgg(self.fig)
        grid = self.fig.add_gridspec(
            1, 2, width_ratios=(2.6, 1.0), left=0.05, right=0.99, bottom=0.11, top=0.93, wspace=0.04
        )
        self.ax = ax = self.fig.add_subplot(grid[0, 0])
        side = self.fig.add_subplot(grid[0, 1])
        side.set_axis_off()
        draw_partition(ax, env.scenario, legend=False, title="")
        self._title = ax.set_title(" ", fontsize=style.FONT_SIZE + 1, animated=True)
        self._goals = task_goals(env.scenario.task.ltl) if env.scenario.task else []
        self._seen: set[str] = set()
        self._seen_upto = 0
        M = env.n_agents
        names = list(env.possible_agents)
        self._trails, self._dots, self._copies, self._copy_trails = [], [], [], []
        for i in range(M):
            c, cc = style.agent_colour(i), style.copy_colour(i)
            self._trails.append(ax.plot([], [], "-", color=c, lw=1.6, zorder=3, animated=True)[0])
            self._copy_trails.append(
                ax.plot([], [], color=cc, lw=1.2, ls=(0, (3, 2)), zorder=3, animated=True)[0]
            )
            self._dots.append(
                ax.plot([], [], "o", color=c, ms=9, mec="black", zorder=6, animated=True)[0]
            )
            self._copies.append(
                ax.plot(
                    [],
                    [],
                    "o",
                    mfc="none",
                    mec=cc,
                    ms=13,
                    mew=2.0,
                    ls="none",
                    zorder=5,
                    animated=True,
                )[0]
            )
        from matplotlib.lines import Line2D

        handles = []
        for i in range(M):
            c, cc = style.agent_colour(i), style.copy_colour(i)
            handles.append(
                Line2D(
                    [],
                    [],
                    color=c,
                    marker="o",
                    mec="black",
                    ms=7,
                    lw=1.6,
                    label=f"{names[i]} (real)",
                )
            )
            if env.render_copies is not None:
                handles.append(
                    Line2D(
                        [],
                        [],
                        color=cc,
                        marker="o",
                        mfc="none",
                        mec=cc,
                        ms=9,
                        mew=1.6,
                        lw=1.2,
                        ls=(0, (3, 2)),
                        label=f"{names[i]} copy",
                    )
                )
        handles += partition_handles(env.scenario)
        side.legend(
            handles=handles, loc="upper left", fontsize=8, frameon=False, ncols=1, borderaxespad=0.0
        )
        self._side = side
        self._names = list(names)
        self.fig.canvas.draw()
        renderer = self.fig.canvas.get_renderer()
        below = side.get_legend().get_window_extent(renderer).y0 - 8  # pixels: under the legend
        x0 = side.get_window_extent(renderer).x0
        text = {"ha": "left", "va": "top", "fontsize": 8, "family": "monospace", "animated": True}
        self._clock = self.fig.text(
            x0 / self.fig.bbox.width, below / self.fig.bbox.height, "", **text
        )
        line = 8 * 1.2 * self.fig.dpi / 72  # one line of the status font, pixels
        self._text = self.fig.text(
            x0 / self.fig.bbox.width, (below - line) / self.fig.bbox.height, "", **text
        )
        self._cache: tuple[str, Any] | None = None  # the status text drawn last, and its pixels
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    @property
    def status(self) -> str:
        """The status box's text as last drawn (clock line first)."""
        return self._clock.get_text() + "\n" + self._text.get_text()

    def draw(self, env: Any) -> np.ndarray | None:
        """Draw the current state of ``env``; an ``(H, W, 3)`` uint8 array unless ``human``."""
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        trail = np.asarray(env.trail[-self.trail :])
        copies = env.render_copies
        copy_at = None
        if copies is not None and len(copies):
            copy_at = np.asarray(copies[min(env.cycles, len(copies) - 1)], dtype=float)
        shift = self._spread(np.asarray(env.x, dtype=float), copy_at)
        for i in range(env.n_agents):
            self._trails[i].set_data(trail[:, i, 0], trail[:, i, 1])
            self._dots[i].set_data([env.x[i, 0]], [env.x[i, 1]])
            self._dots[i].set_transform(self._offset(shift[i]))
            if copy_at is not None:
                j = min(env.cycles, len(copies) - 1)
                past = copies[max(0, j - self.trail) : j + 1, i]
                self._copy_trails[i].set_data(past[:, 0], past[:, 1])
                self._copies[i].set_data([copy_at[i, 0]], [copy_at[i, 1]])
                same = np.allclose(copy_at[i, :2], env.x[i, :2], atol=1e-9)
                self._copies[i].set_transform(self._offset(shift[i] if same else (0.0, 0.0)))
                self.ax.draw_artist(self._copy_trails[i])
            self.ax.draw_artist(self._trails[i])
        for i in range(env.n_agents):
            if copy_at is not None:
                self.ax.draw_artist(self._copies[i])
            self.ax.draw_artist(self._dots[i])
        self._title.set_text(self._headline(env))
        self.ax.draw_artist(self._title)
        clock, _, rest = self._status(env, self._progress(env), copy_at).partition("\n")
        self._clock.set_text(clock)
        self.fig.draw_artist(self._clock)
        self._text.set_text(rest)
        if self._cache is not None and self._cache[0] == rest:
            canvas.restore_region(self._cache[1])  # the same words: their pixels, not glyphs
        else:
            self.fig.draw_artist(self._text)
            box = self._text.get_window_extent(canvas.get_renderer()).padded(2)
            self._cache = (rest, canvas.copy_from_bbox(box))
        canvas.blit(self.fig.bbox)
        if self.human:
            canvas.flush_events()
            self._plt.pause(1.0 / env.metadata["render_fps"])
            return None
        buf = np.asarray(canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def _offset(self, d):
        from matplotlib.transforms import ScaledTranslation

        return self.ax.transData + ScaledTranslation(d[0] / 72, d[1] / 72, self.fig.dpi_scale_trans)

    def _spread(self, x: np.ndarray, copy_at: np.ndarray | None) -> list[tuple[float, float]]:
        """Per drone, a display offset (points) that draws drones on one point apart."""
        lo, hi = self.ax.get_xlim(), self.ax.get_ylim()
        tol = 0.01 * max(hi[1] - hi[0], lo[1] - lo[0])
        out = [(0.0, 0.0)] * len(x)
        done: set[int] = set()
        for i in range(len(x)):
            if i in done:
                continue
            group = [j for j in range(len(x)) if np.linalg.norm(x[j, :2] - x[i, :2]) < tol]
            done |= set(group)
            if len(group) > 1:
                for k, j in enumerate(group):
                    a = np.pi * (0.75 + 2.0 * k / len(group))
                    out[j] = (SPREAD * np.cos(a), SPREAD * np.sin(a))
        return out

    def _progress(self, env: Any) -> tuple[list[str], list[str]]:
        """The task's goals that held at some sample so far, and those not yet."""
        trail = env.trail
        if len(trail) < self._seen_upto:  # a new episode
            self._seen, self._seen_upto = set(), 0
        if self._goals and len(trail) > self._seen_upto:
            from secmarl.ltl.labels import global_letter

            regions = env.scenario.regions
            goals = frozenset(self._goals)
            for x in trail[self._seen_upto :]:
                labels = []
                for p in np.asarray(x)[:, :2]:
                    k = next((k for k, r in enumerate(regions) if r.polytope.contains(p, 1e-9)), -1)
                    labels.append(regions[k].labels if k >= 0 else frozenset())
                self._seen |= global_letter(labels, restrict=goals)
        self._seen_upto = len(trail)
        return [g for g in self._goals if g in self._seen], [
            g for g in self._goals if g not in self._seen
        ]

    @staticmethod
    def _headline(env: Any) -> str:
        """The title: scenario, time and the online security verdict so far."""
        view = getattr(env, "intruder_view", None) or {}
        head = f"{env.scenario.name} at t = {env.t:.1f} s"
        if not view:
            return head + " (no intruder watching)"
        a = all(v.get("type_a_ok", True) for v in view.values())
        b = all(v.get("type_b_ok", True) for v in view.values())

        def word(ok: bool) -> str:
            return "secure so far" if ok else "VIOLATED"

        return f"{head}; the intruder's verdict: Type-A {word(a)}, Type-B {word(b)}"

    @staticmethod
    def _status(env: Any, progress=None, copy_at=None) -> str:
        """The status box, in words (see the module docstring)."""
        wrap = textwrap.TextWrapper(width=_WIDTH, subsequent_indent="    ", break_on_hyphens=False)
        lines = [f"t = {env.t:5.1f} s"]
        laps = int(getattr(env, "laps", 0))
        lines.append(f"task: {laps} accepting visit{'' if laps == 1 else 's'} so far")
        if progress is not None:
            done, todo = progress
            lines += wrap.wrap("  held so far: " + (", ".join(done) or "none"))
            if todo:
                lines += wrap.wrap("  not yet:     " + ", ".join(todo))
        view = getattr(env, "intruder_view", None) or {}
        names = env.region_names
        x = np.asarray(env.x, dtype=float)
        for i, agent in enumerate(env.possible_agents):
            r = int(env.regions[i])
            line = f"{agent} in {names[r] if r >= 0 else '-'}"
            v = view.get(agent)
            if v is not None:
                line += f", intruder sees {v['observation']}"
                if v.get("detected"):
                    line += " DETECTED"
            lines.append(line)
            if copy_at is not None:
                if np.allclose(copy_at[i, :2], x[i, :2], atol=1e-9):
                    lines.append("  copy = real (same point)")
                else:
                    at = [
                        names[k]
                        for k, q in enumerate(env.scenario.regions)
                        if q.polytope.contains(copy_at[i, :2], 1e-9)
                    ]
                    where = "in " + at[0] if len(at) == 1 else "on the border " + " | ".join(at)
                    lines.append(f"  copy {where if at else 'outside the workspace'}")
            if v is not None:
                lines += wrap.wrap(
                    "  intruder's candidates for the copy: " + ", ".join(v["copy_states"])
                )
        together = [
            (a, b)
            for a in range(len(x))
            for b in range(a + 1, len(x))
            if np.allclose(x[a, :2], x[b, :2], atol=1e-9)
        ]
        for a, b in together:
            lines += wrap.wrap(
                f"{env.possible_agents[a]} and {env.possible_agents[b]} on one point"
                " (markers drawn apart)"
            )
        return "\n".join(lines)

    def close(self) -> None:
        """Close the figure."""
        if self.human:
            self._plt.close(self.fig)
