"""Figures (paper Fig. 2 and the security argument): one palette, one module per figure.

* :mod:`secmarl.plots.style` -- the one palette and set of marks of every figure;
* :mod:`secmarl.plots.partition` -- the partition (observation fill, secret hatch, obstacle);
* :mod:`secmarl.plots.paths` -- real and copy trajectories per agent, plan against plan;
* :mod:`secmarl.plots.timeline` -- the security argument step by step (Defs. 5-6);
* :mod:`secmarl.plots.rollout` -- a logged rollout with its verdict (``verify --plot``);
* :mod:`secmarl.plots.labels` -- every figure ends with its ``finish``: the figure grows until
  nothing is clipped, then movable labels take places where no text overlaps another.

The names below are imported on first use (matplotlib loads only when a figure is drawn).
A new figure is a new module here that draws with :mod:`secmarl.plots.style`.
"""

from __future__ import annotations

import importlib

_WHERE = {
    "draw_partition": "partition",
    "figure_of": "partition",
    "save_figure": "partition",
    "trajectories_figure": "paths",
    "comparison_figure": "paths",
    "timeline_figure": "timeline",
    "rollout_figure": "rollout",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"secmarl.plots.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'secmarl.plots' has no attribute {name!r}")
