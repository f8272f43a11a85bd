"""Rendering of the drone environment with matplotlib (``rgb_array`` and ``human``).

The picture (colours and marks of :mod:`secmarl.plots.style`): on the left the partition as
:func:`secmarl.plots.partition.draw_partition` draws it (observation as fill, secret hatched,
obstacle solid, start marked), the drones as filled dots with their trails and, optionally, the copy
agents (hollow circles with dashed trails, e.g. the reference plan's copy trajectory passed as
``render_copies``); on the right, outside the map, the legend (one colour per drone, real vs
copy marks, region kinds) and the status box: time, tracked automaton states, each drone's
region and -- when the environment is wrapped in
:class:`~secmarl.envs.intruder.IntruderObservationWrapper` -- the intruder's view (observation
and the copy states still possible).  ``rgb_array`` frames are ``1160 x 460`` pixels.

The static background is drawn once; each frame restores it and draws only the moving artists
(matplotlib blitting), so ``rgb_array`` frames cost a few milliseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from secmarl.plots import style

__all__ = ["Renderer", "DRONE_COLOURS", "FRAME_SIZE"]

DRONE_COLOURS = style.AGENT_COLOURS
FRAME_SIZE = (11.6, 4.6)  # inches; at 100 dpi: 1160 x 460 pixels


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
        draw_partition(ax, env.scenario, legend=False, title=env.scenario.name)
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
        self._text = side.text(
            0.0,
            0.0,
            "",
            transform=side.transAxes,
            va="bottom",
            ha="left",
            fontsize=8,
            family="monospace",
            animated=True,
        )
        self._side = side
        self.fig.canvas.draw()
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def draw(self, env: Any) -> np.ndarray | None:
        """Draw the current state of ``env``; an ``(H, W, 3)`` uint8 array unless ``human``."""
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        trail = np.asarray(env.trail[-self.trail :])
        copies = env.render_copies
        for i in range(env.n_agents):
            self._trails[i].set_data(trail[:, i, 0], trail[:, i, 1])
            self._dots[i].set_data([env.x[i, 0]], [env.x[i, 1]])
            if copies is not None and len(copies):
                j = min(env.cycles, len(copies) - 1)
                past = copies[max(0, j - self.trail) : j + 1, i]
                self._copy_trails[i].set_data(past[:, 0], past[:, 1])
                self._copies[i].set_data([copies[j, i, 0]], [copies[j, i, 1]])
                self.ax.draw_artist(self._copy_trails[i])
            self.ax.draw_artist(self._trails[i])
        for i in range(env.n_agents):
            if copies is not None and len(copies):
                self.ax.draw_artist(self._copies[i])
            self.ax.draw_artist(self._dots[i])
        self._text.set_text(self._status(env))
        self._side.draw_artist(self._text)
        canvas.blit(self.fig.bbox)
        if self.human:
            canvas.flush_events()
            self._plt.pause(1.0 / env.metadata["render_fps"])
            return None
        buf = np.asarray(canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    @staticmethod
    def _status(env: Any) -> str:
        lines = [f"t = {env.t:5.1f} s", f"automaton states {sorted(env.nba)}"]
        view = getattr(env, "intruder_view", None) or {}
        for i, agent in enumerate(env.possible_agents):
            r = int(env.regions[i])
            name = env.region_names[r] if r >= 0 else "-"
            line = f"{agent}: in {name}"
            if agent in view:
                v = view[agent]
                copies = ",".join(v["copy_states"])
                line += f"\n  intruder sees {v['observation']}, copy in {{{copies}}}"
                if v.get("detected"):
                    line += " DETECTED"
            lines.append(line)
        return "\n".join(lines)

    def close(self) -> None:
        """Close the figure."""
        if self.human:
            self._plt.close(self.fig)
