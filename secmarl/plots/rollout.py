"""A logged rollout over the partition with its verdict (``secmarl verify ROLLOUT --plot F``).

One panel per agent (:func:`secmarl.plots.paths.draw_agent_paths`: the logged trajectory with
its moves and switching times), the verdict in the title, and, for every requirement that
fails, a red star where it first fails, on the panel of the agent it names:

* Type-A (Definition 5): the first agent and step at which no copy path can exist;
* Type-B (Definition 6): the first step at which a secret agent's observation is shared by no
  other agent (its region and observation in the legend);
* the LTL task: the first step after which the task automaton has no run left (a violated
  safety part such as ``G !obs``; drawn on every panel), when the verdict does not give a step
  itself; a liveness failure (no accepting cycle) has no such step and is named in the title.

Passed logs get the same figure without stars.  Continuous logs of 2-D geometric scenarios only.

Examples
--------
>>> import os, tempfile
>>> from secmarl.scenario import load_scenario
>>> from secmarl.verify import verify, write_rollout
>>> import numpy as np
>>> sc = load_scenario("two_drones")
>>> p = os.path.join(tempfile.mkdtemp(), "r.jsonl")
>>> x = np.array([[[1.5, 1.0], [1.5, 1.0]], [[4.0, 1.0], [1.5, 1.2]]])
>>> write_rollout(p, scenario="two_drones", agents=["drone_1", "drone_2"], dt=0.1,
...               t=np.array([0.0, 0.1]), x=x, u=None, loop=None)
>>> fig = rollout_figure(p, sc, verify(p, sc))
>>> "Type-B" in fig.get_suptitle()
True
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from secmarl.errors import InputError
from secmarl.plots import style
from secmarl.plots.labels import finish
from secmarl.plots.paths import PathSet, draw_agent_paths

__all__ = ["Failure", "failures", "rollout_figure", "ltl_dead_step"]


@dataclass(frozen=True)
class Failure:
    """The first failing step of one requirement (``agent`` ``None``: all agents)."""

    requirement: str
    agent: int | None
    step: int | None
    time: float | None
    detail: str


def ltl_dead_step(scenario, path) -> int | None:
    """First step after which the task automaton has no run (``None`` if it always has one).

    ``path`` is the verdict's global path (region names per agent per step).
    """
    from secmarl.ltl import translate
    from secmarl.ltl.labels import global_letter

    aut = translate(scenario.task.ltl)
    states = frozenset(aut.initial)
    labels = {r.name: r.labels for r in scenario.regions}
    for j, q in enumerate(path):
        states = aut.step(states, global_letter([labels[n] for n in q], restrict=aut.aps))
        if not states:
            return j
    return None


def failures(scenario, verdict) -> list[Failure]:
    """What fails first in ``verdict``, per requirement (empty for a passed verdict)."""
    names = [a.name for a in scenario.agents]

    def index(agent):
        return names.index(agent) if agent in names else None

    out = []
    a, b = verdict.type_a, verdict.type_b
    if a.verdict == "insecure":
        out.append(Failure("Type-A", index(a.agent), a.step, a.time, "no copy path exists"))
    if b.verdict == "insecure":
        detail = f"in secret {b.region}, no other agent shows {b.observation}"
        out.append(Failure("Type-B", index(b.agent), b.step, b.time, detail))
    if verdict.ltl.verdict == "violated":
        step = getattr(verdict.ltl, "step", None)
        if step is None:
            step = ltl_dead_step(scenario, verdict.path)
        if step is None:
            out.append(Failure("LTL", None, None, None, "no accepting cycle (liveness)"))
        else:
            out.append(Failure("LTL", None, step, None, "no run of the task automaton left"))
    return out


def _sample(t: np.ndarray, loop: int | None, dt: float, time: float) -> int:
    """The sample index of ``time`` (times past the log fold back into the lasso's lap)."""
    if loop is not None and time > t[-1]:
        period = float(t[-1] - t[loop] + dt)
        time = float(t[loop]) + (time - float(t[loop])) % period
    return int(np.clip(np.searchsorted(t, time - 1e-9), 0, len(t) - 1))


def _step_times(scenario, ro) -> tuple[np.ndarray, int | None, int]:
    """Switching time of every step of the log's global path, and its loop and length."""
    from secmarl.abstraction import build_wts
    from secmarl.geometry import partition_of
    from secmarl.verify.discretize import discretize

    path = discretize(ro, scenario, build_wts(scenario), partition_of(scenario))
    return np.asarray(path.time, dtype=float), path.loop, len(path.states)


def rollout_figure(rollout, scenario, verdict, *, title: str | None = None):
    """The figure of a continuous rollout (path or :class:`~secmarl.verify.rollout.Rollout`)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from secmarl.verify.rollout import Rollout, read_rollout

    ro = rollout if isinstance(rollout, Rollout) else read_rollout(rollout)
    if ro.kind != "continuous" or scenario.workspace is None or scenario.workspace.dim != 2:
        raise InputError(
            "draws continuous logs of 2-D geometric scenarios only", field="--plot", file=ro.file
        )
    fails = failures(scenario, verdict)
    step_time, loop, n = _step_times(scenario, ro)
    M = ro.x.shape[1]
    labels, markers = [], []
    w, h = np.ptp(scenario.workspace.bbox, axis=1)[:2]
    fig = Figure(figsize=(10.0, M * (6.4 * h / w + 0.7) + 0.6), layout="constrained")
    period = float(ro.t[-1] - ro.t[ro.loop] + ro.dt) if ro.loop is not None else None
    paths = PathSet(os.path.basename(ro.file or "rollout"), ro.t, ro.x, None, ro.loop, period)
    for i in range(M):
        ax = fig.add_subplot(M, 1, i + 1)
        drawn = draw_agent_paths(ax, scenario, i, paths, legend=False)
        labels += drawn["labels"]
        markers += drawn["markers"]
        extra = []
        for f in fails:
            if f.agent not in (None, i) or f.step is None:
                continue
            time = f.time
            if time is None:
                j = f.step
                if j >= n and loop is not None:
                    j = loop + (j - loop) % (n - loop)
                time = float(step_time[min(j, n - 1)])
            k = _sample(ro.t, ro.loop, ro.dt, time)
            mk = {"marker": "*", "ms": 18, "mfc": "#e31a1c", "mec": "white", "mew": 1.2}
            ax.plot(*ro.x[k, i, :2], ls="none", zorder=6.5, **mk)
            who = "" if f.agent is None else f"{scenario.agents[f.agent].name}, "
            extra.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    label=f"{f.requirement} fails first here:\n{who}step {f.step}, "
                    f"t = {time:.3g} s;\n{f.detail}",
                    **mk,
                )
            )
        leg = ax.legend(
            handles=extra + drawn["handles"],
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=style.FONT_SIZE - 1,
            frameon=False,
        )
        leg.set_zorder(10)
        ax.set_title(f"({chr(97 + i)}) {scenario.agents[i].name}", fontsize=style.FONT_SIZE + 1)
    fig.suptitle(title or _title(ro, verdict, fails), fontsize=style.FONT_SIZE + 1)
    finish(fig, labels, markers)  # nothing clipped, no text over text
    return fig


def _title(ro, verdict, fails) -> str:
    name = os.path.basename(ro.file) if ro.file else "rollout"
    head = f"{name}: {'OK' if verdict.ok else 'FAIL'} ({verdict.semantics})"
    parts = [f"LTL {verdict.ltl.verdict}"]
    for kind, res in (("A", verdict.type_a), ("B", verdict.type_b)):
        text = f"Type-{kind} {res.verdict.replace('_', ' ')}"
        if res.verdict == "insecure":
            text += f" ({res.agent} @ step {res.step})"
        parts.append(text)
    live = [f for f in fails if f.requirement == "LTL" and f.step is None]
    if live:
        parts[0] += " (no accepting cycle)"
    return head + ": " + ", ".join(parts)
