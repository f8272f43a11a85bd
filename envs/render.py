"""Rendering of the drone environment with matplotlib (``rgb_array`` and ``human``).

The picture: the partition as :func:`secmarl.plotting.draw_partition` draws it (initial regions
green, secret red, obstacles grey, the intruder's observation zones tinted), the drones with
their trails, optionally the copy agents (hollow markers, e.g. the reference plan's copy
trajectory passed as ``render_copies``) and the intruder's current
belief (per drone: its observation and the copy states still possible, when the environment is
wrapped in :class:`~secmarl.envs.intruder.IntruderObservationWrapper`).

The static background is drawn once; each frame restores it and draws only the moving artists
(matplotlib blitting), so ``rgb_array`` frames cost a few milliseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Renderer", "DRONE_COLOURS"]

DRONE_COLOURS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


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
        from secmarl.plotting import draw_partition

        self.human = human
        self.trail = int(trail)
        if env.n != 2:
            raise ValueError(f"rendering draws 2-D workspaces; this one has n = {env.n}")
        if human:
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig, self.ax = plt.subplots(figsize=(7, 4))
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(7.2, 3.4), dpi=90)
            FigureCanvasAgg(self.fig)
            self.ax = self.fig.add_subplot(1, 1, 1)
        ax = self.ax
        draw_partition(ax, env.scenario)
        self.fig.tight_layout()
        self._trails = [
            ax.plot([], [], "-", color=DRONE_COLOURS[i % 6], lw=1.2, zorder=3, animated=True)[0]
            for i in range(env.n_agents)
        ]
        self._dots = [
            ax.plot(
                [], [], "o", color=DRONE_COLOURS[i % 6], ms=7, mec="black", zorder=5, animated=True
            )[0]
            for i in range(env.n_agents)
        ]
        self._copies = [
            ax.plot(
                [],
                [],
                "o",
                mfc="none",
                mec=DRONE_COLOURS[i % 6],
                ms=9,
                mew=1.5,
                ls="none",
                zorder=4,
                animated=True,
            )[0]
            for i in range(env.n_agents)
        ]
        self._text = ax.text(
            0.01,
            0.99,
            "",
            transform=ax.transAxes,
            va="top",
            ha="left",
            fontsize=6,
            family="monospace",
            zorder=6,
            animated=True,
            bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none"},
        )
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
                self._copies[i].set_data([copies[j, i, 0]], [copies[j, i, 1]])
            self.ax.draw_artist(self._trails[i])
            self.ax.draw_artist(self._copies[i])
            self.ax.draw_artist(self._dots[i])
        self._text.set_text(self._status(env))
        self.ax.draw_artist(self._text)
        canvas.blit(self.fig.bbox)
        if self.human:
            canvas.flush_events()
            self._plt.pause(1.0 / env.metadata["render_fps"])
            return None
        buf = np.asarray(canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    @staticmethod
    def _status(env: Any) -> str:
        lines = [f"t = {env.t:5.1f} s  NBA {sorted(env.nba)}"]
        view = getattr(env, "intruder_view", None) or {}
        for i, agent in enumerate(env.possible_agents):
            r = int(env.regions[i])
            name = env.region_names[r] if r >= 0 else "-"
            line = f"{agent}: {name}"
            if agent in view:
                v = view[agent]
                line += f"  H={v['observation']} copies {{{','.join(v['copy_states'])}}}"
                if v.get("detected"):
                    line += " DETECTED"
            lines.append(line)
        return "\n".join(lines)

    def close(self) -> None:
        """Close the figure."""
        if self.human:
            self._plt.close(self.fig)
